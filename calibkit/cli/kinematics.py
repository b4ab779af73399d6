"""``calibkit fk`` and ``calibkit ik``."""

from __future__ import annotations

import click
import numpy as np

from calibkit.api.kinematics import marker_offsets_of, read_joint_gains
from calibkit.api.prediction import (
    MarkerPrediction,
    marker_prediction_at_use,
    own_tool_std_at_use,
    recorded_covariance,
    tool_std_at_use,
    warn_of_uncertain_rows,
    warn_of_unexplained_error,
    with_registration_std,
    with_unexplained_std,
)
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import payload_options
from calibkit.cli.errors import echo_warning
from calibkit.cli.frame_warnings import echo_calibration_frame_warnings
from calibkit.cli.options import (
    NEW_STD_COLUMN,
    PREDICTED_STD_COLUMN,
    input_files,
    joint_compliance_of,
    length_unit_option,
    load_robot_and_values,
    parameters_option,
    read_seed_joints,
    robot_options,
)
from calibkit.dynamics.joint_compliance import warn_of_unmodelled_load
from calibkit.errors import InputError, NumericalError
from calibkit.io.atomic import refuse_overwriting_inputs, write_text_atomic
from calibkit.io.columns import (
    POSE_COLUMNS,
    joint_cells,
    pose_cells,
    read_joints,
    read_poses,
)
from calibkit.io.csv_table import CsvTable, format_csv, format_number
from calibkit.io.orientation_columns import QUATERNION_COLUMNS
from calibkit.io.parameters_record import read_record
from calibkit.kinematics.best_fit import warn_of_best_fits
from calibkit.kinematics.closed_form import TARGET_UNITS
from calibkit.kinematics.compliant import calibrated_model
from calibkit.kinematics.inverse import described_solutions, inverse_kinematics
from calibkit.kinematics.payload_transfer import warn_of_payload_transfer
from calibkit.kinematics.reach import check_target_units
from calibkit.model.joint_range import check_prismatic_units, warn_of_extrapolation
from calibkit.units import length_scale_to_m, m_to_mm

# fk's output keeps an input column named as a pose column under this prefix
INPUT_PREFIX = "input_"
# fk's predicted position of marker k, and its standard error (mm): a measurement file's
# x<k>, y<k>, z<k> (a validation file's, which fk keeps as they are) are the measured ones
MARKER_PREDICTED = "{axis}{k}_predicted"
MARKER_STD = PREDICTED_STD_COLUMN + "_{k}"
MARKER_NEW_STD = NEW_STD_COLUMN + "_{k}"
# ik's last columns: how far each solution's tool frame, on the model in use (calibrated,
# deflected), is from the target: the tool points' distance (mm) and the orientations' angle
# (mrad); an arm of fewer than 6 joints' best fits miss the orientation by milliradians
IK_ERROR_COLUMNS = ("position_error_mm", "rotation_error_mrad")
# and the row's arm configuration (0-based per pose; its whole-turn rows share it)
IK_CONFIGURATION_COLUMN = "configuration"
# an arm of more joints than a pose has degrees of freedom is redundant
REDUNDANT_AFTER_JOINTS = 6


def joint_gains_of(robot, parameters_path: str | None) -> np.ndarray | None:
    """The joint gains k (N,) of a parameters file's gain1..gainN rows (since 0.2.26; None
    without a file or without gain rows): fk, ik, correct and view apply them, the joints
    moving (1 + k) q for the commanded q."""
    if parameters_path is None:
        return None
    return read_joint_gains(parameters_path, robot)  # the API's: rows lost in editing too


@click.command("fk", cls=CalibkitCommand)
@robot_options
@parameters_option
@length_unit_option
@click.option("--joints", "joints_path", required=True, type=click.Path(dir_okay=False),
              help="Joints CSV (q1..qN in rad, prismatic in the length unit).")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="Pose CSV to write: the tool frame's x, y, z in the length unit and gx, gy, "
                   "gz in rad (and predicted_std_mm with a calibration that records its "
                   "covariance, then new_measurement_std_mm where it records the error its "
                   "fit left); for a marker calibration each marker's predicted "
                   "x<k>_predicted, y<k>_predicted, z<k>_predicted (and predicted_std_mm_<k>, "
                   "new_measurement_std_mm_<k>).")
@payload_options
def fk_command(robot_spec, base, tip, parameters_path, length_unit, ignore_joint_limits,
               joints_path, out_path, payload_text, gravity_text):
    """Forward kinematics of every row of a joints CSV (input columns kept)."""
    inputs = input_files(robot_spec, joints_path, parameters=parameters_path)
    refuse_overwriting_inputs({"out": out_path}, inputs)
    robot, values = load_robot_and_values(robot_spec, base, tip, parameters_path)
    table = CsvTable.read(joints_path)
    q = read_joints(table, robot.chain, length_unit, not ignore_joint_limits)
    record = read_record(parameters_path, robot.chain.joint_names)
    if not ignore_joint_limits:
        check_prismatic_units(record.joint_range, q, robot.chain.joint_names,
                              robot.chain.joint_types, joints_path, length_unit)
    covariance = recorded_covariance(record, robot)
    compliance = joint_compliance_of(robot, parameters_path, payload_text, gravity_text,
                                     record)[0]
    gains = joint_gains_of(robot, parameters_path)
    model = calibrated_model(robot.chain, values, compliance, gains)
    warn_of_unmodelled_load(compliance, q)
    marker_ids, offsets = marker_offsets_of(parameters_path, robot) if parameters_path \
        else ((), np.zeros((0, 3)))
    marker_columns = [MARKER_PREDICTED.format(axis=axis, k=k) for k in marker_ids
                      for axis in "xyz"]
    adds_new_std = covariance is not None and covariance.unexplained_position_rms_m is not None
    marker_std_columns = [] if covariance is None else \
        [column.format(k=k) for k in marker_ids
         for column in (MARKER_STD, MARKER_NEW_STD)[:1 + adds_new_std]]
    std_columns = [] if covariance is None else \
        [PREDICTED_STD_COLUMN, NEW_STD_COLUMN][:1 + adds_new_std]
    # every input column is kept; one named as a pose column or a quaternion's (a
    # measurement file's measured pose), or as a computed column, under the prefix
    # INPUT_PREFIX, beside the computed one
    kept = [INPUT_PREFIX + c if c in (*POSE_COLUMNS, *QUATERNION_COLUMNS, PREDICTED_STD_COLUMN,
                                      NEW_STD_COLUMN, *marker_columns, *marker_std_columns)
            else c
            for c in table.header]
    if len(set(kept)) < len(kept):
        twice = next(c for c in kept if kept.count(c) > 1)
        raise InputError(f"column '{twice}' would appear twice in the output: its pose columns "
                         f"are kept as {INPUT_PREFIX}x, ... (rename it)", file=joints_path)
    # the inputs checked: the poses will be written
    echo_calibration_frame_warnings(parameters_path, record, "poses", "written")
    lines = tuple(table.line_number(i) for i in range(len(table)))
    warn_of_extrapolation(record.joint_range, q, robot.chain.joint_names,
                          robot.chain.joint_types, joints_path, "joint rows", lines, length_unit)
    std, new_std = None, None
    if covariance is not None:
        own = own_tool_std_at_use(robot, values, covariance, q, compliance, gains)
        warn_of_uncertain_rows(robot, values, covariance, q, compliance, own, joints_path,
                               "joint rows", lines, gains)
        std = with_registration_std(robot, values, covariance, q, compliance, own,
                                    joint_gains=gains)
        new_std = with_unexplained_std(covariance, std)
        warn_of_unexplained_error(covariance)
    warn_of_payload_transfer(robot.chain, values, compliance, q, std, "poses")
    markers = marker_prediction_at_use(robot, values, covariance, q, compliance, marker_ids,
                                       offsets, joint_gains=gains) if marker_ids else None
    scale = 1.0 / length_scale_to_m(length_unit)
    if markers is not None:
        warn_of_measured_markers_in_another_unit(table, markers, scale, length_unit,
                                                 joints_path)
    rows = []
    for i, qi in enumerate(q):
        cells = [format_number(v) for v in pose_cells(model.fk(qi), length_unit)]
        predicted = [] if std is None else [format_number(m_to_mm(std[i]))]
        if new_std is not None:
            predicted.append(format_number(m_to_mm(new_std[i])))
        if markers is not None:
            predicted += [format_number(v * scale) for v in markers.positions_m[i].ravel()]
            if markers.std_m is not None:
                spreads = markers.std_m[i] if markers.new_measurement_std_m is None else \
                    np.column_stack([markers.std_m[i], markers.new_measurement_std_m[i]])
                predicted += [format_number(m_to_mm(v)) for v in np.ravel(spreads)]
        rows.append(list(table.rows[i]) + cells + predicted)
    header = kept + list(POSE_COLUMNS) + std_columns + marker_columns + marker_std_columns
    write_text_atomic(out_path, format_csv(header, rows), inputs=inputs)


# a file's measured marker columns spread over this factor more or less than fk's predicted
# ones (the same markers at the same joints): another length unit, not a calibration's error
UNIT_MISMATCH_FACTOR = 30.0
MIN_SPREAD_M = 1e-6  # predictions spread less than this (m): the same configuration repeated


def warn_of_measured_markers_in_another_unit(table: CsvTable, markers: MarkerPrediction,
                                             scale: float, length_unit: str,
                                             source: str) -> None:
    """A warning when the joints file holds a calibrated marker's measured x<k>, y<k>, z<k>
    (a validation file) whose spread over the rows is UNIT_MISMATCH_FACTOR times more or
    less than fk's predictions of them in ``length_unit`` (``scale``: that unit per m): a
    metres file read in mm wrote x1_predicted in mm beside the file's metres, silently."""
    for k, marker in enumerate(markers.marker_ids):
        names = [f"{axis}{marker}" for axis in "xyz"]
        if len(table) < 2 or not all(table.has(n) for n in names):
            continue
        try:
            measured = table.numbers(names)
        except InputError:  # an empty or NaN cell: this marker's columns judge nothing
            continue
        predicted = markers.positions_m[:, k] * scale
        spread_measured = float(np.linalg.norm(np.std(measured, axis=0)))
        spread_predicted = float(np.linalg.norm(np.std(predicted, axis=0)))
        # rows at one configuration: both spreads are round-off
        if spread_measured <= 0.0 or spread_predicted <= MIN_SPREAD_M * scale:
            continue
        ratio = spread_predicted / spread_measured
        if 1.0 / UNIT_MISMATCH_FACTOR <= ratio <= UNIT_MISMATCH_FACTOR:
            continue
        echo_warning(f"{source}: its measured {', '.join(names)} spread over "
                     f"{spread_measured:.4g} and fk's {names[0]}_predicted over "
                     f"{spread_predicted:.4g} {length_unit}, {ratio:.3g} times as much: is the "
                     f"file in another length unit than --length-unit {length_unit}?")
        return


@click.command("ik", cls=CalibkitCommand)
@robot_options
@parameters_option
@length_unit_option
@click.option("--poses", "poses_path", required=True, type=click.Path(dir_okay=False),
              help="Pose CSV (x, y, z in the length unit; gx, gy, gz in rad, Z-Y-X, or a unit "
                   "quaternion qw, qx, qy, qz).")
@click.option("--seed-joints", "seed_path", default=None, type=click.Path(dir_okay=False),
              help="Joints CSV, one row per pose: return only the branch nearest each seed.")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="Joints CSV to write: pose (0-based input row), branch, q1..qN (and "
                   "predicted_std_mm with a calibration that records its covariance), then "
                   "position_error_mm and rotation_error_mrad: how far the solution's tool "
                   "frame on the model is from the pose, and configuration: the row's arm "
                   "configuration (0-based per pose; its whole turns share it).")
@payload_options
def ik_command(robot_spec, base, tip, parameters_path, length_unit, ignore_joint_limits,
               poses_path, seed_path, out_path, payload_text, gravity_text):
    """Inverse kinematics: all branches inside the joint limits, or the one nearest a seed.

    Robots with a closed form (irb6600) get every branch; the others get the distinct
    configurations that numerical IK finds (branch -1) from the nominal arm's analytic
    solutions (UR arms, spherical wrists) and from 24 starts, a search that for other arms
    can miss some: give --seed-joints for a chosen one. A redundant arm (7 joints, such as
    the Panda) reaches a pose in a continuum of configurations: a warning says the rows are
    a few of them. An arm of fewer than 6 joints gets best fits: the tool point on the pose,
    the orientation the nearest it reaches, named in a warning (refused past 10 mrad where
    the nominal arm misses it too)."""
    inputs = input_files(robot_spec, poses_path, seed_path, parameters=parameters_path)
    refuse_overwriting_inputs({"out": out_path}, inputs)
    robot, values = load_robot_and_values(robot_spec, base, tip, parameters_path)
    table = CsvTable.read(poses_path)
    targets = read_poses(table, length_unit)
    check_target_units(targets, robot.chain, length_unit, poses_path,
                       [table.line_number(i) for i in range(len(table))])
    seeds = read_seed_joints(seed_path, robot.chain, len(targets), length_unit,
                             not ignore_joint_limits)
    record = read_record(parameters_path, robot.chain.joint_names)
    if seeds is not None and not ignore_joint_limits:  # as correct's seeds (review r221d)
        check_prismatic_units(record.joint_range, seeds, robot.chain.joint_names,
                              robot.chain.joint_types, seed_path, length_unit)
    covariance = recorded_covariance(record, robot)
    compliance = joint_compliance_of(robot, parameters_path, payload_text, gravity_text,
                                     record)[0]
    # after the inputs' checks, before the targets are solved: a target out of reach is
    # often one in the other frame
    gains = joint_gains_of(robot, parameters_path)
    echo_calibration_frame_warnings(parameters_path, record, "targets", "read")
    model = calibrated_model(robot.chain, values, compliance, gains)
    rows, solved, solved_lines, misses = [], [], [], []
    pose_misses = []  # each row's position (mm) and rotation (mrad) errors
    for i, target in enumerate(targets):
        seed = None if seeds is None else seeds[i]
        try:
            solutions = inverse_kinematics(robot, model, target, seed, seed_option="seeds")
        except NumericalError as exc:
            message = str(exc).replace(TARGET_UNITS, f"the target's units ({length_unit})")
            raise NumericalError(f"{poses_path}, line {table.line_number(i)}: {message}") \
                from None
        solved.extend(q for _, q in solutions)
        solved_lines.extend(table.line_number(i) for _ in solutions)
        for solution in described_solutions(model, target, solutions):
            misses.append(solution.rotation_error_rad)
            pose_misses.append([format_number(m_to_mm(solution.position_error_m)),
                                format_number(solution.rotation_error_rad * 1e3),
                                str(solution.configuration)])
            rows.append([str(i), str(solution.branch)]
                        + [format_number(v)
                           for v in joint_cells(solution.q, robot.chain, length_unit)])
    if seeds is None and robot.chain.n_joints > REDUNDANT_AFTER_JOINTS:
        echo_warning(f"robot '{robot.name}' has {robot.chain.n_joints} joints: it reaches a pose "
                     "in a continuum of configurations, of which the rows are the distinct "
                     "ones numerical IK found from its starts, not all; give --seed-joints for "
                     "the one nearest a configuration you choose")
    warn_of_best_fits(misses, [str(line) for line in solved_lines], robot.chain.n_joints,
                      poses_path, "solutions", ("on line", "on lines"))
    warn_of_unmodelled_load(compliance, np.array(solved))
    warn_of_extrapolation(record.joint_range, np.array(solved), robot.chain.joint_names,
                          robot.chain.joint_types, poses_path, "targets", tuple(solved_lines),
                          length_unit, per_line=True)
    header = ["pose", "branch"] + [f"q{k}" for k in range(1, robot.chain.n_joints + 1)]
    std = None
    if covariance is not None and solved:  # each solution's, no warning: the branches differ
        std = tool_std_at_use(robot, values, covariance, np.array(solved), compliance, gains)
    warn_of_payload_transfer(robot.chain, values, compliance, np.array(solved), std,
                             "solutions")
    if std is not None:
        header.append(PREDICTED_STD_COLUMN)
        rows = [row + [format_number(m_to_mm(s))] for row, s in zip(rows, std)]
    header += [*IK_ERROR_COLUMNS, IK_CONFIGURATION_COLUMN]
    rows = [row + misses_of_row for row, misses_of_row in zip(rows, pose_misses)]
    write_text_atomic(out_path, format_csv(header, rows), inputs=inputs)

