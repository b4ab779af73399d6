"""``calibkit correct``: compensated joint targets that keep each target's arm configuration
(``calibkit.workflows.correct``), the nominal-controller Cartesian targets, an ABB RAPID
module."""

from __future__ import annotations

import re
import warnings

import click

from calibkit.api.correction import MARKER_PLACEMENT_WARNING, correct, read_targets
from calibkit.api.prediction import recorded_covariance
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import payload_options
from calibkit.cli.frame_warnings import echo_calibration_frame_warnings
from calibkit.cli.kinematics import joint_gains_of
from calibkit.cli.options import (
    NEW_STD_COLUMN,
    PREDICTED_STD_COLUMN,
    input_files,
    joint_compliance_of,
    length_unit_option,
    parse_triple,
    read_seed_joints,
    robot_options,
    warn_of_options_without_effect,
)
from calibkit.cli.types import POSITIVE, integer_range
from calibkit.errors import CalibkitWarning, InputError
from calibkit.export.rapid import RapidSettings, check_rapid_robot, rapid_module_of
from calibkit.io.atomic import refuse_overwriting_inputs, write_files
from calibkit.io.columns import joint_cells, joint_columns, pose_cells
from calibkit.io.csv_table import CsvTable, format_csv, format_number
from calibkit.io.parameters_csv import read_parameters
from calibkit.io.parameters_record import read_record
from calibkit.io.target_configuration import CONFDATA_COLUMNS
from calibkit.kinematics.arm_configuration import gives_confdata
from calibkit.model.joint_range import check_prismatic_units
from calibkit.robots.registry import Robot, load_robot
from calibkit.units import m_to_mm
from calibkit.workflows.correct import Correction, JumpLimit

# the options that only shape the RAPID module (--rapid)
RAPID_OPTIONS = ("rapid_module", "rapid_proc", "rapid_tool", "rapid_nominal_tool",
                 "rapid_motion", "speed", "zone", "tool_mass", "tool_cog")


@click.command("correct", cls=CalibkitCommand)
@robot_options
@click.option("--parameters", "parameters_path", required=True, type=click.Path(dir_okay=False),
              help="parameters.csv of the calibrated robot.")
@click.option("--targets", "targets_path", required=True, type=click.Path(dir_okay=False),
              help="Desired poses x, y, z (mm), gx, gy, gz (rad; or qw, qx, qy, qz) in the "
                   "parameters' reference frame (the robot frame after --registration or "
                   "--base-known; the measurement frame when identify found the base); each "
                   "target's arm "
                   "configuration in an optional 'branch' (0..7) or ABB 'cf1,cf4,cf6,cfx' "
                   "columns.")
@click.option("--seed-joints", "seed_path", default=None, type=click.Path(dir_okay=False),
              help="Joints CSV, one row per target: keep each seed's configuration, stay "
                   "within --max-jump of it.")
@click.option("--branch", type=integer_range(0, 7), default=None,
              help="One closed-form branch (4 shoulder + 2 elbow + wrist) for all targets.")
@click.option("--max-jump", type=POSITIVE, default=10.0, show_default=True,
              help="Largest change of a joint from its seed (or, without seeds, from the "
                   "nominal solution of its configuration): deg, mm for prismatic joints.")
@click.option("--rapid", "rapid_path", default=None, type=click.Path(dir_okay=False),
              help="Also write an ABB RAPID module (.mod); the built-in ABB irb6600 and "
                   "irb120 only.")
@click.option("--rapid-module", default="CalibkitTargets", show_default=True)
@click.option("--rapid-proc", default="CalibkitPath", show_default=True)
@click.option("--rapid-tool", default="Tool_TMac", show_default=True,
              help="The tooldata of the calibrated tool frame (the calibrated model's, in "
                   "tool0): the jointtargets' (MoveAbsJ).")
@click.option("--rapid-nominal-tool", default="Tool_Nominal", show_default=True,
              help="The tooldata of the nominal tool frame (in tool0): the one the "
                   "nominal-controller targets x_nominal..gz_nominal and the robtargets "
                   "belong to.")
@click.option("--rapid-motion", type=click.Choice(["absj", "linear", "joint"]),
              default="absj", show_default=True,
              help="absj: MoveAbsJ to jointtargets (the compensated joints); linear, joint: "
                   "MoveL, MoveJ to robtargets (the nominal-controller targets with the "
                   "compensated joints' confdata) with the nominal tool, for a controller "
                   "with the nominal model (linear: straight paths between targets).")
@click.option("--speed", default="v80", show_default=True)
@click.option("--zone", default="fine", show_default=True)
@click.option("--tool-mass", type=POSITIVE, default=None,
              help="The tooldata's load, kg (default: the --payload mass, else a 1 kg "
                   "placeholder, warned of).")
@click.option("--tool-cog", default=None,
              help="The tooldata's centre of gravity, X,Y,Z mm in tool0 (ABB's wrist frame; "
                   "default: the --payload centre of mass carried into tool0, else 0,0,0).")
@length_unit_option
@payload_options
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False),
              help="Joints CSV to write: pose, branch (ABB: cf1, cf4, cf6, cfx), q1..qN, the "
                   "nominal-controller targets x_nominal..gz_nominal (the nominal FK of the "
                   "joints: of the NOMINAL tool frame, to command with the nominal tool), "
                   "position_error_mm, rotation_error_rad, and predicted_std_mm (the "
                   "parameters' uncertainty only) and new_measurement_std_mm (with the error "
                   "the calibration's fit left unexplained) where parameters.json records "
                   "them.")
def correct_command(robot_spec, base, tip, parameters_path, targets_path, seed_path, branch,
                    max_jump, rapid_path, rapid_module, rapid_proc, rapid_tool,
                    rapid_nominal_tool, rapid_motion, speed, zone, tool_mass, tool_cog,
                    length_unit, ignore_joint_limits, payload_text, gravity_text, out_path):
    """Compensated joint targets (and nominal-controller Cartesian targets) for desired poses,
    each in the arm configuration it asks for."""
    inputs = input_files(robot_spec, targets_path, seed_path, parameters=parameters_path)
    refuse_overwriting_inputs({"out": out_path, "rapid": rapid_path}, inputs)
    robot = load_robot(robot_spec, base, tip)
    settings = None
    if rapid_path is None:
        warn_of_options_without_effect(RAPID_OPTIONS, "without --rapid (the RAPID module's "
                                       "file)")
    else:
        check_rapid_robot(robot)
        settings = RapidSettings(module=rapid_module, procedure=rapid_proc,
                                 tool=rapid_tool, nominal_tool=rapid_nominal_tool,
                                 motion=rapid_motion, speed=speed, zone=zone,
                                 tool_mass_kg=tool_mass,
                                 tool_cog_mm=None if tool_cog is None else
                                 tuple(parse_triple(tool_cog, "--tool-cog")))
    jump = JumpLimit.from_degrees_mm(max_jump)
    values = read_parameters(parameters_path, robot.chain.table)
    targets = read_targets(targets_path, robot, length_unit)
    if seed_path is None and branch is None and targets.configurations is None:
        refuse_targets_without_configuration(targets_path, robot)
    seeds = read_seed_joints(seed_path, robot.chain, len(targets.poses), length_unit,
                             not ignore_joint_limits)
    record = read_record(parameters_path, robot.chain.joint_names)
    if seeds is not None and not ignore_joint_limits:
        check_prismatic_units(record.joint_range, seeds, robot.chain.joint_names,
                              robot.chain.joint_types, seed_path, length_unit)
    covariance = recorded_covariance(record, robot)
    compliance, setup = joint_compliance_of(robot, parameters_path, payload_text, gravity_text,
                                            record)
    gains = joint_gains_of(robot, parameters_path)
    # after the inputs' checks, before the targets are solved: a target out of reach is
    # often one in the other frame
    echo_calibration_frame_warnings(parameters_path, record, "targets", "read")
    with warnings.catch_warnings():  # said above of the parameters file, by its name
        warnings.filterwarnings("ignore", re.escape(MARKER_PLACEMENT_WARNING), CalibkitWarning)
        corrections = correct(robot, values, targets, seeds=seeds, branch=branch,
                              max_jump=jump, compliance=compliance,
                              joint_range=record.joint_range, covariance=covariance,
                              joint_gains=gains)
    outputs = {"out": (out_path, corrections_csv(corrections, robot, length_unit))}
    if settings is not None:
        outputs["rapid"] = (rapid_path, rapid_module_of(
            robot, values, corrections, settings, compliance, setup, covariance, gains))
    write_files(outputs, inputs)
    click.echo(f"corrected {len(corrections)} target{'' if len(corrections) == 1 else 's'}; "
               f"wrote {out_path}"
               + (f" and {rapid_path}" if settings is not None else ""))


def corrections_csv(corrections: list[Correction], robot, length_unit: str = "mm") -> str:
    """pose, branch, (ABB: cf1, cf4, cf6, cfx), q1..qN, the nominal-controller pose (of
    the nominal tool frame; lengths in ``length_unit``, the files' unit), errors (mm, rad:
    named so), and the predicted standard error (mm) when every correction has one, then the
    new-measurement spread (mm) when every correction has that."""
    abb = gives_confdata(robot)
    n = robot.chain.n_joints
    header = ["pose", "branch", *(CONFDATA_COLUMNS if abb else ()),
              *(f"q{k}" for k in range(1, n + 1)),
              "x_nominal", "y_nominal", "z_nominal", "gx_nominal", "gy_nominal", "gz_nominal",
              "position_error_mm", "rotation_error_rad"]
    predicted = all(c.predicted_std_m is not None for c in corrections)
    if predicted:  # a calibration whose parameters.json records the covariance
        header.append(PREDICTED_STD_COLUMN)
    # and the error its fit left (as fk's; review r222 F3)
    spread = predicted and all(c.new_measurement_std_m is not None for c in corrections)
    if spread:
        header.append(NEW_STD_COLUMN)
    rows = []
    for c in corrections:
        confdata = [str(v) for v in (*c.confdata.quadrants, c.confdata.cfx)] \
            if abb and c.confdata is not None else []
        rows.append([str(c.pose_row), str(c.branch), *confdata,
                     *(format_number(v) for v in joint_cells(c.q, robot.chain, length_unit)),
                     *(format_number(v) for v in pose_cells(c.nominal_target, length_unit)),
                     format_number(m_to_mm(c.position_error_m)),
                     format_number(c.rotation_error_rad)]
                    + ([format_number(m_to_mm(c.predicted_std_m))] if predicted else [])
                    + ([format_number(m_to_mm(c.new_measurement_std_m))] if spread else []))
    return format_csv(header, rows)


def refuse_targets_without_configuration(targets_path: str, robot: Robot) -> None:
    """An InputError for targets that give no arm configuration where their file holds joint
    columns (an fk output, whose joints fk computed the poses from): those are the seeds, if
    the file is also given as --seed-joints (it exited 2 asking for a configuration, the
    joints beside each target unread); where it has none, the library's message listing every
    way, naming the file (it named none, review r222 hostile 8), or nothing for a robot
    without closed-form IK (the library's message asks for seeds)."""
    try:
        columns = joint_columns(CsvTable.read(targets_path), robot.chain)
    except InputError:
        if robot.closed_form_ik is None:
            return  # the library's message: such a robot takes seeds only
        # the library's, naming the file (review r222 hostile 8)
        raise InputError("each target needs its arm configuration: give --seed-joints "
                         "(joint values near each target), a 'branch' (0..7) or ABB "
                         "'cf1,cf4,cf6,cfx' columns in the targets file, or one --branch for "
                         "all targets; calibkit does not choose one",
                         file=targets_path) from None
    raise InputError(f"each target needs its arm configuration, and the targets file has "
                     f"joint columns ({', '.join(columns[:2])}, ...: fk's output?): give it "
                     "as --seed-joints too to keep those joints' configuration, or a 'branch' "
                     "column, ABB 'cf1,cf4,cf6,cfx' columns or one --branch",
                     file=targets_path)

