"""``calibkit candidates`` and ``calibkit select``."""

from __future__ import annotations

import json
import warnings
from dataclasses import asdict
from pathlib import Path

import click
import numpy as np

from calibkit.api.poses import candidate_poses, design_bounds, select_poses
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import (
    compliance_options,
    compliance_options_of,
    joint_error_prior_option,
    joint_error_prior_rad,
    joint_gains_option,
)
from calibkit.cli.options import (
    SIGMA_POSITION_MM,
    SIGMA_ROTATION_MRAD,
    input_files,
    length_unit_option,
    marker_offsets_m,
    measure_options,
    parse_marker_normals,
    parse_triple,
    robot_options,
    warn_of_options_without_effect,
    workcell_options,
)
from calibkit.cli.progress import progress_bar
from calibkit.cli.types import INTEGER, integer_range, number_range
from calibkit.errors import CalibkitWarning, InputError
from calibkit.identification.models import MODELS
from calibkit.identification.summary import load_record
from calibkit.io.atomic import refuse_overwriting_inputs, write_files
from calibkit.io.columns import joint_cells, read_joints
from calibkit.io.csv_table import CsvTable, format_csv, format_number
from calibkit.io.json_files import json_text
from calibkit.measurements import MeasurementKind
from calibkit.model.chain import KinematicChain
from calibkit.robots.registry import load_robot
from calibkit.selection.candidates import (
    DEFAULT_SENSOR_MM,
    MAX_CANDIDATES,
    joint_bounds,
)
from calibkit.selection.criteria import INDICES
from calibkit.selection.detmax import DEFAULT_METHOD, INITS, METHODS
from calibkit.selection.robust import NEGLIGIBLE_POTENTIAL_SHARE
from calibkit.selection.select import SelectionSettings
from calibkit.selection.workcell import (
    FLOOR_FARTHEST_M,
    RANGE_FARTHEST_M,
    WorkcellConstraint,
)
from calibkit.simulation.sensor import check_sensor_location
from calibkit.units import m_to_mm, mm_to_m, mrad_to_rad, rad_to_mrad


def _to_si(values, revolute: bool) -> np.ndarray:
    """Joint values as the command line takes them (deg, or mm for a prismatic joint) in
    rad or m."""
    return np.deg2rad(values) if revolute else mm_to_m(np.asarray(values, dtype=float))


def _unit_words(revolute: bool) -> str:
    return "in degrees" if revolute else "in mm (a prismatic joint)"


def parse_pair(text: str | None, option: str, revolute: bool = True):
    """LOW,HIGH in degrees (mm for a prismatic joint) as two joint values (rad, m), None when
    not given; an InputError unless both are finite and LOW <= HIGH."""
    if text is None:
        return None
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        values = []
    if len(values) != 2 or not all(np.isfinite(values)) or values[0] > values[1]:
        raise InputError(f"{option} takes LOW,HIGH {_unit_words(revolute)}, got '{text}'")
    return _to_si(values, revolute)


# a --joint1-range end past joint 1's limits by more than this share of their width is named
# (a warning): -30,30 mm on a 0...6000 mm track drew 0...30 mm without a word (review r221);
# less is the rounding of limits given in rad (-170,170 deg against 2.967 rad)
JOINT1_CLIP_SHARE = 1e-3


def joint1_range_of(text: str | None, chain: KinematicChain):
    """--joint1-range (:func:`parse_pair`) as two joint values (rad, m), None when not given;
    an InputError in the option's unit (deg, mm for a prismatic joint) where it misses joint
    1's limits, and a warning naming the range drawn where it reaches past them."""
    revolute = bool(chain.joints.revolute[0])
    pair = parse_pair(text, "--joint1-range", revolute)
    if pair is None:
        return None
    lower, upper = joint_bounds(chain)
    low, high = float(lower[0]), float(upper[0])
    unit = "deg" if revolute else "mm"

    def shown(value: float) -> str:
        return f"{np.rad2deg(value) if revolute else m_to_mm(value):g}"

    limits = f"joint 1 ({chain.joint_names[0]})'s limits {shown(low)},{shown(high)} {unit}"
    if pair[1] < low or pair[0] > high:
        raise InputError(f"--joint1-range {text} ({unit}) lies outside {limits}: no pose can "
                         f"be drawn (a range within {shown(low)},{shown(high)} expected)")
    tolerance = JOINT1_CLIP_SHARE * (high - low)
    if pair[0] < low - tolerance or pair[1] > high + tolerance:
        warnings.warn(f"--joint1-range {text} ({unit}) reaches past {limits}: poses are drawn "
                      f"over {shown(max(pair[0], low))},{shown(min(pair[1], high))} {unit} "
                      "only", CalibkitWarning, stacklevel=2)
    return pair


def parse_bounds(text: str | None, chain: KinematicChain):
    """--bounds LOW:HIGH,... (deg; mm for a prismatic joint) as (lower, upper) in rad and m,
    or (None, None)."""
    if text is None:
        return None, None
    parts = text.split(",")
    if len(parts) != chain.n_joints:
        raise InputError(f"--bounds needs {chain.n_joints} LOW:HIGH pairs, got {len(parts)}")
    pairs = []
    for k, (part, revolute) in enumerate(zip(parts, chain.joints.revolute), start=1):
        low, sep, high = part.partition(":")
        try:
            pair = (float(low), float(high))
        except ValueError:
            pair = None
        if not sep or pair is None or not np.all(np.isfinite(pair)) or pair[0] > pair[1]:
            raise InputError(f"--bounds: joint {k} needs LOW:HIGH {_unit_words(revolute)}, "
                             f"got '{part}'")
        pairs.append(_to_si(pair, revolute))
    values = np.array(pairs)
    return values[:, 0], values[:, 1]


def sidecar_path(out_path: str) -> str:
    """The settings JSON written beside the CSV ``out_path``: its name with .csv replaced by .json
    (or .json appended). An ``out_path`` ending in .json is an InputError: the CSV would be
    written under that name and the record beside it as NAME.json.json."""
    if out_path.lower().endswith(".json"):
        raise InputError(f"--out {out_path}: the joints are written as CSV, and the record "
                         "beside them as the same name with .json; give a .csv name")
    return (out_path[:-4] if out_path.endswith(".csv") else out_path) + ".json"


# the keys by which an existing .json beside --out is known as an earlier run's record (and
# may be replaced): those that each command has always written
SIDECAR_KEYS = {"candidates": ("robot", "count", "seed"), "select": ("rows", "settings")}
def sidecar_name(out_path: str) -> str:
    """How messages name the .json beside --out (no API option sets it): with --out's own
    name, so that the .json's path after it is not taken for --out's (review r225 L3: "the
    .json beside --out s2.json is a folder" of --out s2.csv)."""
    return f"--out {out_path}'s record"


def check_sidecar(command: str, out_path: str) -> str:
    """The .json written beside ``out_path``, after checking that it may be replaced: an
    existing file there must be a record of ``command`` (a user's own notes.json beside
    notes.csv had been replaced in silence), and not a symbolic link (one had made the record
    overwrite the file it pointed to)."""
    shown = sidecar_path(out_path)
    path = Path(shown)
    if path.is_symlink():
        raise InputError(f"--out {out_path}: {shown} beside it is a symbolic link, and calibkit "
                         f"{command} writes its record there only as a file of its own; remove "
                         "the link or choose another --out")
    if not path.is_file():
        return shown  # absent, or what check_output_file refuses
    try:
        document = json.loads(path.read_bytes().decode("utf-8-sig"))
    except (OSError, ValueError):
        document = None
    if not isinstance(document, dict) or not all(k in document for k in SIDECAR_KEYS[command]):
        raise InputError(f"--out {out_path}: {shown} beside it exists and is no record of "
                         f"calibkit {command}, and the record would replace it; move it or "
                         "choose another --out")
    return shown


INCLINE_DEFINITION_TIP = ("angle (deg) between the tool z-axis and the direction from the "
                          "tip frame's origin to the sensor")
INCLINE_DEFINITION = ("the min_markers-th smallest of the markers' angles (deg) between a "
                      "marker's normal and the direction from the marker to the sensor (the "
                      "worst marker's when all are required)")


@click.command("candidates", cls=CalibkitCommand)
@robot_options
@click.option("--count", required=True, type=integer_range(1, MAX_CANDIDATES))
@click.option("--sensor", default=None,
              help="Sensor location X,Y,Z in mm (robot reference frame; default: where "
                   "simulate puts it, " + ",".join(f"{v:g}" for v in DEFAULT_SENSOR_MM)
                   + " for the irb6600, else 1.25 R, 0, 0.5 R by the robot's reach R).")
@click.option("--max-incline", "max_incline_deg", type=number_range(0, 180), default=30.0,
              show_default=True, help="Largest angle (deg) between tool z (each --marker's "
                                      "normal) and the direction to the sensor.")
@click.option("--joint1-range", "joint1_range", default=None,
              help="LOW,HIGH (deg; mm for a prismatic joint) work-cell bound on joint 1, "
                   "e.g. -60,60.")
@click.option("--bounds", default=None,
              help="Joint bounds in degrees (mm for a prismatic joint), LOW:HIGH per joint "
                   "separated by commas (default: the robot's limits).")
@click.option("--path/--no-path", "as_path", default=False,
              help="Order the poses as a path that keeps the line of sight between them.")
@click.option("--path-steps", type=integer_range(1, 1000), default=20, show_default=True,
              help="With --path: joint-space points, evenly spaced, at which each segment "
                   "between consecutive poses is checked (line of sight and the work-cell "
                   "checks); the check is sampled, not continuous: between two points a "
                   "segment may leave the cone (more steps, a finer check).")
@workcell_options
@click.option("--max-z", "max_z_mm", type=number_range(-1000 * FLOOR_FARTHEST_M,
                                                       1000 * FLOOR_FARTHEST_M),
              default=None,
              help="Height (mm, reference frame) that every joint frame origin and the tool "
                   "must stay below: a low ceiling, or the floor of a robot hung from the "
                   "ceiling (its base frame's z points down).")
@click.option("--max-range", "max_range_mm",
              type=number_range(0, 1000 * RANGE_FARTHEST_M, min_open=True), default=None,
              help="Longest beam (mm) from the sensor to the tool, or to each --marker (a "
                   "laser tracker's range).")
@click.option("--marker", "marker_texts", multiple=True,
              help="X,Y,Z (mm, tip frame) of a reflector, as select's --marker, optionally "
                   "with its normal, X,Y,Z:NX,NY,NZ (default: the tool z-axis); repeat for "
                   "several: --max-incline, --beam-radius and --max-range then hold per "
                   "marker.")
@click.option("--min-markers", "min_markers", type=integer_range(1, 10_000), default=None,
              help="With --marker: poses where at least K markers are in their cone, in "
                   "range and in line of sight (default: all).")
@click.option("--seed", type=INTEGER, default=0, show_default=True)
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False))
def candidates_command(robot_spec, base, tip, count, sensor, max_incline_deg, joint1_range,
                       bounds, as_path, path_steps, floor_mm, self_collision, beam_radius_mm,
                       max_z_mm, max_range_mm, marker_texts, min_markers, seed, out_path):
    """Random poses inside the joint limits whose tool z-axis faces the sensor."""
    inputs = input_files(robot_spec)
    refuse_overwriting_inputs({"out": out_path,
                               sidecar_name(out_path): sidecar_path(out_path)}, inputs)
    settings_path = check_sidecar("candidates", out_path)
    robot = load_robot(robot_spec, base, tip)
    user_lower, user_upper = parse_bounds(bounds, robot.chain)
    if not as_path:
        warn_of_options_without_effect(("path_steps",), "without --path")
    sensor_m = None if sensor is None else mm_to_m(parse_triple(sensor, "--sensor"))
    if sensor_m is not None:  # named as typed (in mm), not as the API's metres
        check_sensor_location(robot, sensor_m, "sensor_mm", sensor)
    markers_m, normals = parse_marker_normals(marker_texts)
    total = count * (11 if as_path else 1)  # drawn (ten times as many for a path), joined
    workcell = WorkcellConstraint.from_mm(floor_mm, self_collision, beam_radius_mm,
                                          max_range_mm, max_z_mm)
    joint1_range_rad = joint1_range_of(joint1_range, robot.chain)
    with progress_bar("candidates", total, "pose") as advance, \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        poses = candidate_poses(
            robot, count, sensor_m=sensor_m,
            max_incline_rad=np.deg2rad(max_incline_deg), lower=user_lower, upper=user_upper,
            joint1_range_rad=joint1_range_rad, workcell=workcell,
            seed=seed, path=as_path, path_steps=path_steps, progress=advance,
            check_joint_limits=False,  # degrees here: a box wider than the limits is fine
            markers_m=markers_m, marker_normals=normals, min_markers=min_markers)
    noted = []  # the library's warnings of the run (links without collision geometry)
    for warning in caught:
        if issubclass(warning.category, CalibkitWarning):
            noted.append(str(warning.message))
        warnings.warn(warning.message, warning.category, stacklevel=1)  # shown as always
    header = [f"q{k}" for k in range(1, robot.chain.n_joints + 1)] + ["incline_deg"]
    rows = [[format_number(v) for v in joint_cells(q, robot.chain)] + [format_number(a)]
            for q, a in zip(poses.joints, np.rad2deg(poses.inclinations_rad))]
    settings = {"robot": robot.name, "count": count,
                "sensor_mm": ",".join(f"{v:g}" for v in m_to_mm(poses.sensor_m)),
                "max_incline_deg": max_incline_deg, "joint1_range_deg": joint1_range,
                "bounds_deg": bounds,
                "path": as_path, "path_steps": path_steps, "floor_mm": floor_mm,
                "max_z_mm": max_z_mm,
                "self_collision": self_collision, "beam_radius_mm": beam_radius_mm,
                "max_range_mm": max_range_mm, "markers_mm": list(marker_texts),
                "min_markers": min_markers if min_markers is not None else max(
                    len(marker_texts), 1),
                "incline_deg_definition": INCLINE_DEFINITION if marker_texts else
                INCLINE_DEFINITION_TIP, "seed": seed, "warnings": noted}
    write_files({"out": (out_path, format_csv(header, rows)),
                 sidecar_name(out_path): (settings_path, json_text(settings))}, inputs)
    click.echo(f"wrote {count} candidates to {out_path} and their settings to {settings_path}")


@click.command("select", cls=CalibkitCommand)
@robot_options
@click.option("--candidates", "candidates_path", required=True, type=click.Path(dir_okay=False))
@click.option("--count", required=True, type=integer_range(1, 10_000_000))
@click.option("--index", type=click.Choice(INDICES), default="O1", show_default=True)
@click.option("--method", type=click.Choice(METHODS), default=DEFAULT_METHOD.value,
              show_default=True,
              help="exchange: the thesis's decreasing, then the best swap over all pairs until "
                   "none improves; modified-detmax and detmax: the thesis's (Sec. 4.3).")
@click.option("--init", type=click.Choice(INITS), default=None,
              help="Initial set (default: decreased, random for detmax).")
@click.option("--model", type=click.Choice(MODELS), default="thesis", show_default=True)
@measure_options
@click.option("--sigma-pos", "sigma_pos", type=SIGMA_POSITION_MM, default=0.05, show_default=True,
              help="Position sigma of the measurement system (mm), for the weights.")
@click.option("--sigma-rot", "sigma_rot", type=SIGMA_ROTATION_MRAD, default=0.25, show_default=True,
              help="Orientation sigma (mrad).")
@click.option("--removal-fraction", type=number_range(0, 1), default=None,
              help="Share of the excess poses removed at once while decreasing (0: one by one; "
                   "default: one by one from 10 x --count poses down, 0.1 above).")
@click.option("--restarts", type=integer_range(0, 10_000), default=0, show_default=True,
              help="Extra runs from random initial sets; the best set is kept.")
@click.option("--seed", type=INTEGER, default=0, show_default=True)
@click.option("--bound/--no-bound", default=False,
              help="Also certify how close the set is to the best any set of --count of these "
                   "candidates could be, on I and on O1 (design_bound in the JSON).")
@length_unit_option
@compliance_options
@joint_gains_option
@joint_error_prior_option
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False))
def select_command(robot_spec, base, tip, candidates_path, count, index, method, init, model,
                   measure, marker_offsets, sigma_pos, sigma_rot, removal_fraction, restarts,
                   seed, bound, length_unit, ignore_joint_limits, compliance_text, payload_text,
                   gravity_text, joint_gains_text, joint_error_prior_mrad, out_path):
    """Optimal pose selection (thesis Sec. 4.3): writes the selected rows and a JSON."""
    inputs = input_files(robot_spec, candidates_path)
    refuse_overwriting_inputs({"out": out_path,
                               sidecar_name(out_path): sidecar_path(out_path)}, inputs)
    record_path = check_sidecar("select", out_path)
    robot = load_robot(robot_spec, base, tip)
    table = CsvTable.read(candidates_path)
    joints = read_joints(table, robot.chain, length_unit, not ignore_joint_limits)
    if measure == "position":
        warn_of_options_without_effect(("sigma_rot",), "with --measure position (no "
                                       "orientations)")
    init = init or ("random" if method == "detmax" else "decreased")
    if init == "random":
        warn_of_options_without_effect(("removal_fraction",), "with a random initial set "
                                       "(it shapes the decreasing one: --init decreased)")
    elif restarts == 0:
        warn_of_options_without_effect(("seed",), "with the decreased initial set and "
                                       "--restarts 0 (nothing is drawn at random)")
    compliance = compliance_options_of(compliance_text, payload_text, gravity_text)
    settings = SelectionSettings(count=count, index=index, method=method, init=init,
                                 seed=seed, removal_fraction=removal_fraction, model=model,
                                 restarts=restarts, compliance=compliance.joints,
                                 joint_error_prior_rad=joint_error_prior_rad(
                                     joint_error_prior_mrad), joint_gains=joint_gains_text)
    selection = select_poses(robot, joints, settings, kind=MeasurementKind(measure),
                             markers_m=marker_offsets_m(measure, marker_offsets),
                             sigma_position_m=mm_to_m(sigma_pos),
                             sigma_rotation_rad=mrad_to_rad(sigma_rot),
                             compliance=compliance,
                             check_joint_limits=not ignore_joint_limits)  # read_joints's
    rows = selection.run.rows
    selected_csv = format_csv(list(table.header), [list(table.rows[i]) for i in rows])
    report = {"rows": rows, "index": selection.indices,
              "history": [asdict(step) for step in selection.run.history],
              "seconds": selection.seconds, "seconds_definition": SECONDS_DEFINITION,
              "parameters": list(selection.design.names),
              "settings": {"robot": robot.name, "candidates": candidates_path,
                           **settings.record(), "measure": measure,
                           # false also where the prior was negligible (skipped)
                           "robust_refinement": selection.robust is not None,
                           "markers_mm": list(marker_offsets), "sigma_pos_mm": sigma_pos,
                           "sigma_rot_mrad": sigma_rot,
                           # the load the compliance columns were taken under (None: none)
                           **load_record(compliance.setup if compliance.enabled else None)},
              "robust": selection.robust}
    if bound:
        report["design_bound"] = design_bounds(selection)
        gap = certified_gap_warning(report["design_bound"], index, count, restarts)
        if gap is not None:
            warnings.warn(gap, CalibkitWarning, stacklevel=2)
            report["warnings"] = [gap]
    write_files({"out": (out_path, selected_csv), sidecar_name(out_path): (record_path,
                                                                  json_text(report))},
                inputs)
    click.echo(f"selected {len(rows)} of {len(joints)} candidates, {index} = "
               f"{selection.indices[index]:.6g}"
               f"{refinement_words(selection.robust, index, method, settings.robust_prior_rad)}"
               f"; wrote {out_path} and {record_path}")


def refinement_words(robust: dict | None, index: str, method: str,
                     prior_rad: float = 0.0) -> str:
    """What the echo line adds after the index when the model-robust refinement ran (the
    index is then not the method's optimum): its prior and the method's set's index; where
    a prior ``prior_rad`` (rad) above 0 was skipped as negligible, that it was (review r225c
    L1: sel.json alone had said so); empty otherwise."""
    if robust is None:
        if prior_rad <= 0.0:
            return ""
        return (f" (model-robust refinement skipped: the prior {rad_to_mrad(prior_rad):g} mrad "
                f"adds under {100 * NEGLIGIBLE_POTENTIAL_SHARE:g} % to the set's predicted "
                "variance)")
    return (f" (model-robust refinement, prior {rad_to_mrad(robust['joint_error_prior_rad']):g}"
            f" mrad; the {method}'s set had {index} {robust['index_before']:.6g}; "
            "--joint-error-prior 0 for that set)")


# a selected set whose index is more than this factor from its certified bound (I over
# I_lower_bound, O1_upper_bound over O1) is warned of: the exchange may have stopped at a
# single-swap local optimum (12 candidates, 5 poses: I 87.7 where the best set has 50.3, the
# bound 5.1; --restarts 5 found 50.3)
CERTIFIED_GAP_WARNING = 2.0


def certified_gap_warning(bounds: dict, index: str, count: int, restarts: int) -> str | None:
    """The warning of --bound when the selected ``index`` (I or O1; the others have no
    bound) is more than CERTIFIED_GAP_WARNING times from its certified bound; None
    otherwise."""
    if index == "I":
        selected, bound = bounds["I_selected"], bounds["I_lower_bound"]
        gap = selected / bound if bound > 0 else float("inf")
        side = "lower"
    elif index == "O1":
        selected, bound = bounds["O1_selected"], bounds["O1_upper_bound"]
        gap = bound / selected if selected > 0 else float("inf")
        side = "upper"
    else:
        return None
    if not gap > CERTIFIED_GAP_WARNING:
        return None
    return (f"--bound: the selected set's {index} = {selected:.4g} is {gap:.3g} times from "
            f"its certified {side} bound {bound:.4g} (no set of {count} candidates is better "
            "than the bound): the bound may be loose, or the selection stopped at a local "
            f"optimum; select again with --restarts {max(5, 2 * restarts)} (random initial "
            "sets, the best kept) and compare")


SECONDS_DEFINITION = (
    "wall-clock seconds: jacobian = identification Jacobian of all candidates; initial, "
    "detmax, swaps, exchange, restarts = the selection's phases (0 when not run); indices = "
    "the selected set's indices and identifiability check; total = all of it, the Jacobian "
    "included")
