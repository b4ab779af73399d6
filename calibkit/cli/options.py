"""Options shared by several commands, and loading what they name."""

from __future__ import annotations

import os
import warnings
from pathlib import Path

import click
import numpy as np

from calibkit.cli.compliance_options import compliance_setup_of
from calibkit.cli.errors import CONFIG_KEYS, echo_warning
from calibkit.cli.types import POSITIVE, number_range
from calibkit.dynamics.joint_compliance import JointCompliance, warn_of_compliances_at_use
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning, InputError
from calibkit.identification.tip_orientation import recorded_tip_orientation_warning
from calibkit.io.columns import read_joints
from calibkit.io.csv_table import CsvTable
from calibkit.io.marker_copies import COINCIDENT_MARKERS_M, coincident_markers
from calibkit.io.parameters_csv import read_compliance_rows, read_parameters
from calibkit.io.parameters_record import (
    CalibrationRecord,
    gravity_change_deg,
    read_record,
    record_path,
)
from calibkit.measurements import SIGMA_POSITION_RANGE_MM, SIGMA_ROTATION_RANGE_MRAD
from calibkit.model.chain import KinematicChain
from calibkit.robots.registry import Robot, load_robot
from calibkit.selection.candidates import TOOL_Z
from calibkit.selection.workcell import FLOOR_FARTHEST_M
from calibkit.units import mm_to_m

# --sigma-pos (mm) and --sigma-rot (mrad): the measurement sigmas the library accepts
SIGMA_POSITION_MM = number_range(*SIGMA_POSITION_RANGE_MM)
SIGMA_ROTATION_MRAD = number_range(*SIGMA_ROTATION_RANGE_MRAD)


# the calibrated tool position's standard error at each row's joints (mm): fk and correct
# write it when the parameters.json beside the parameters file records the covariance
PREDICTED_STD_COLUMN = "predicted_std_mm"
# the spread (mm) of a new measurement's error about the predicted position (the standard
# error with the position error the fit left per point added in quadrature), after each
# standard error where parameters.json records that error: fk and correct
NEW_STD_COLUMN = "new_measurement_std_mm"


def robot_options(function):
    """--robot, --base, --tip."""
    function = click.option("--tip", default=None, help="Tip frame of a URDF chain.")(function)
    function = click.option("--base", default=None, help="Base link of a URDF chain.")(function)
    return click.option("--robot", "robot_spec", default="irb6600", show_default=True,
                        help="Built-in robot (irb6600, irb120, ur5, ur10, panda) or a .urdf file.")(
        function)


def parameters_option(function):
    """--parameters FILE (a parameters.csv; nominal when absent)."""
    return click.option("--parameters", "parameters_path", default=None,
                        type=click.Path(dir_okay=False),
                        help="parameters.csv of a calibrated model (default: nominal).")(function)


def workcell_options(function):
    """--floor MM, --self-collision, --beam-radius MM (candidate poses, WorkcellConstraint)."""
    function = click.option(
        "--beam-radius", "beam_radius_mm", type=POSITIVE, default=None,
        help="Reject poses where the robot blocks the sensor's beam to the tool, the beam a "
             "capsule of this radius (mm).")(function)
    function = click.option("--self-collision/--no-self-collision", default=False,
                            help="Reject self-colliding poses (the URDF's collision "
                                 "geometry).")(function)
    return click.option("--floor", "floor_mm", type=number_range(-1000 * FLOOR_FARTHEST_M,
                                                                 1000 * FLOOR_FARTHEST_M),
                        default=None,
                        help="Height (mm, reference frame) that every joint frame origin and "
                             "the tool must stay above.")(function)


def measure_options(function):
    """--measure pose|position and --marker X,Y,Z (repeatable), read by
    ``marker_offsets_m``."""
    function = click.option(
        "--marker", "marker_offsets", multiple=True,
        help="X,Y,Z (mm, in frame L) of a measured point (reflector) for --measure position; "
             "repeat for several markers (default: the origin of L). candidates' "
             "X,Y,Z:NX,NY,NZ is taken too (the normal does not change the selection).")(function)
    return click.option("--measure", type=click.Choice(["pose", "position"]), default="pose",
                        show_default=True)(function)


def joint_compliance_of(robot: Robot, parameters_path: str | None, payload_text: str | None,
                        gravity_text: str | None, record: CalibrationRecord | None = None,
                        orientations: bool = True
                        ) -> tuple[JointCompliance | None, ComplianceSetup]:
    """The compliances of a parameters file (None when it has none) under --payload and
    --gravity, and that set-up (the payload at use; gravity by default along the direction
    they were identified with, which parameters.json beside the file records); a warning when
    --payload is given without them, when they were identified with a payload and no
    --payload is given (a payload forgotten deflects nothing), or when --gravity is given
    more than GRAVITY_CHANGE_DEG (:mod:`calibkit.io.parameters_record`) from the identified
    direction; and, for a command that computes ``orientations`` (fk, ik, correct; not
    view), when parameters.json records that position data left the tip frame's orientation
    loose. ``record``: parameters.json's (:func:`read_record`), if the caller has read it
    already."""
    if record is None:
        record = read_record(parameters_path, robot.chain.joint_names)  # once
    loose = recorded_tip_orientation_warning(record.tip_orientation_std_rad,
                                             str(parameters_path),
                                             record.tip_orientation_turns)
    if loose is not None and orientations:
        warnings.warn(loose, CalibkitWarning, stacklevel=2)
    setup = compliance_setup_of(payload_text, gravity_at_use(gravity_text, record.gravity))
    return _compliance_under(robot, parameters_path, payload_text, gravity_text, record,
                             setup), setup


def _compliance_under(robot: Robot, parameters_path: str | None, payload_text: str | None,
                      gravity_text: str | None, record: CalibrationRecord,
                      setup: ComplianceSetup) -> JointCompliance | None:
    recorded = record.gravity
    rows = None if parameters_path is None else read_compliance_rows(parameters_path,
                                                                      robot.chain)
    if rows is None or parameters_path is None:
        given = [flag for flag, text in (("--payload", payload_text),
                                         ("--gravity", gravity_text)) if text is not None]
        if given:
            echo_warning(f"{' and '.join(given)} deflect{'s' if len(given) == 1 else ''}"
                         " nothing: the parameters carry no joint compliances (c1..cN)")
        return None
    warn_of_compliances_at_use(rows.values, robot.chain.joint_types, parameters_path,
                               record.gravity is not None, gravity_text is not None,
                               rows.std_errors)
    if gravity_text is not None and recorded is not None:
        angle = gravity_change_deg(recorded, setup.gravity_direction_base)
        if angle is not None:
            echo_warning(f"--gravity {gravity_text} is {angle:.3g} deg from the "
                         f"direction the compliances were identified with ({_vector(recorded)} "
                         "in the base frame, parameters.json beside the parameters file): the "
                         "robot's mount changed, or --gravity is wrong")
    calibrated_with = record.payload_kg
    if payload_text is None and calibrated_with:
        echo_warning(f"the compliances were identified with a payload of "
                     f"{calibrated_with:g} kg (parameters.json beside the parameters file) and "
                     "no --payload is given: the deflection is that of the arm's own links "
                     "alone; give the payload at use (--payload KG,X,Y,Z)")
    elif payload_text is None and any(record.payload_sessions_kg):
        masses = ", ".join(f"{m:g}" for m in record.payload_sessions_kg)
        echo_warning(f"the compliances were identified from poses with payloads of {masses} "
                     "kg (parameters.json beside the parameters file) and no --payload is "
                     "given: the deflection is that of the arm's own links alone; give the "
                     "payload at use (--payload KG,X,Y,Z)")
    return record.compliance(robot, parameters_path, rows, setup)


def gravity_at_use(gravity_text: str | None, recorded: np.ndarray | None) -> str | None:
    """The --gravity of a command that uses identified compliances: as given, else the
    ``recorded`` direction they were identified with (``read_record`` of
    :mod:`calibkit.io.parameters_record`), else None (floor)."""
    if gravity_text is not None or recorded is None:
        return gravity_text
    return _vector(recorded)


def _vector(direction: np.ndarray) -> str:
    return ",".join(f"{float(v):.12g}" for v in direction)


def marker_offsets_m(measure: str, marker_offsets: tuple[str, ...]) -> list[np.ndarray]:
    """The --marker points (m, in the tip frame); an input error with --measure pose. A
    normal after ':' (candidates' syntax, :func:`parse_marker_normals`) is read and checked,
    and has no effect on the selection (since 0.2.25: markers copied from candidates had
    been refused)."""
    if marker_offsets and measure != "position":
        raise InputError("--marker goes with --measure position")
    return parse_marker_normals(marker_offsets)[0]


def parse_marker_normals(texts: tuple[str, ...]
                         ) -> tuple[list[np.ndarray], list[np.ndarray] | None]:
    """--marker X,Y,Z[:NX,NY,NZ] (candidates and select) as points (m, tip frame) and normals
    (None when no marker gives one; the tool z-axis for those that do not). An InputError for
    a zero or empty normal, and for two markers closer than COINCIDENT_MARKERS_M (one
    reflector given twice: counted twice, it met --min-markers and raised the design's
    indices; since 0.2.25)."""
    markers, normals, given = [], [], False
    for text in texts:
        point_text, colon, normal_text = text.partition(":")
        markers.append(mm_to_m(parse_triple(point_text, "--marker")))
        if colon:
            given = True
            if not normal_text.strip():
                raise InputError(f"--marker '{text}': nothing after ':'; give the reflector's "
                                 "normal NX,NY,NZ (tip frame) after it, or leave out the ':' "
                                 "for the tool z-axis")
            normal = parse_triple(normal_text, "--marker")
            if not np.linalg.norm(normal) > 0:
                raise InputError(f"--marker {text}: the normal NX,NY,NZ after ':' is zero; "
                                 "give the reflector's direction in the tip frame")
            normals.append(normal)
        else:
            normals.append(np.array(TOOL_Z))
    pair = coincident_markers(markers)
    if pair is not None:
        first, copy = pair
        gap = 1000.0 * float(np.linalg.norm(markers[copy] - markers[first]))
        raise InputError(f"--marker {texts[first]} and --marker {texts[copy]} (markers "
                         f"{first + 1} and {copy + 1}) are {gap:.3g} mm apart, one point "
                         f"(closer than {1000.0 * COINCIDENT_MARKERS_M:g} mm): one reflector "
                         "given twice counts twice (in the design's indices, and towards "
                         "candidates' --min-markers); give each reflector once")
    return markers, normals if given else None


def check_file_or_word(text: str, flag: str, words: tuple[str, ...], file: str) -> None:
    """An InputError for an option that takes one of ``words`` or the path of a ``file``
    when ``text`` is neither: no such file, and no suffix or folder that would make it a
    path (a mistyped word was reported as a file not found). A value of the ``--config``
    file names a file beside that file (which the config's reading has made a path), never
    one in the current folder."""
    config = CONFIG_KEYS.get()
    from_config = config is not None and flag in config.keys
    if text in words or Path(text).suffix or "/" in text or (
            not from_config and os.path.lexists(text)):
        return
    raise InputError(f"{flag} takes {', '.join(words)} or the path of {file}, got '{text}'")


def input_files(robot_spec: str | None, *paths: str | None,
                parameters: str | None = None) -> list[str]:
    """The files a command reads: the given paths, the ``parameters`` file and the
    parameters.json beside it (the calibration's record, :mod:`calibkit.io.parameters_record`),
    the robot's URDF when ``--robot`` is a file, and the ``--config`` file (outputs may never
    replace any of them)."""
    files = [p for p in paths if p is not None]
    if parameters is not None:
        files.append(parameters)
        record = record_path(parameters)
        if record.exists():
            files.append(str(record))
    if robot_spec is not None and robot_spec.lower().endswith(".urdf"):
        files.append(robot_spec)
    context = click.get_current_context(silent=True)
    config = None if context is None else context.find_root().meta.get("calibkit.config")
    if config is not None:
        files.append(config)
    return files


def length_unit_option(function):
    """--length-unit mm|m and --ignore-joint-limits (how joint and position files are read)."""
    function = click.option(
        "--ignore-joint-limits/--check-joint-limits", default=False,
        help="Accept joint values farther than 5 % of a joint's range outside its limits "
             "(otherwise an error: degrees read as radians, or the wrong robot).")(function)
    return click.option("--length-unit", type=click.Choice(["mm", "m"]), default="mm",
                        show_default=True, help="Length unit of the input files.")(function)


def load_robot_and_values(robot_spec: str, base: str | None, tip: str | None,
                          parameters_path: str | None) -> tuple[Robot, np.ndarray]:
    """The robot and its chain parameter values (m, rad): nominal, or those of the parameters file
    when one is given."""
    robot = load_robot(robot_spec, base, tip)
    if parameters_path is None:
        return robot, robot.chain.table.nominal()
    return robot, read_parameters(parameters_path, robot.chain.table)


def parse_triple(text: str, option: str) -> np.ndarray:
    """X,Y,Z of an option as three finite numbers."""
    try:
        values = np.array([float(v) for v in text.split(",")])
    except ValueError:
        values = np.array([])
    if values.shape != (3,) or not np.all(np.isfinite(values)):
        raise InputError(f"{option} takes X,Y,Z (three numbers), got '{text}'")
    return values


def read_seed_joints(path: str | None, chain: KinematicChain, count: int,
                     length_unit: str, check_limits: bool = True) -> np.ndarray | None:
    """--seed-joints: one row of joint values per pose (or target)."""
    if path is None:
        return None
    seeds = read_joints(CsvTable.read(path), chain, length_unit, check_limits)
    if len(seeds) != count:
        raise InputError(f"{len(seeds)} seed rows for {count} poses; expected one seed per "
                         "pose", file=path)
    return seeds


def warn_of_options_without_effect(names: tuple[str, ...], reason: str) -> None:
    """A warning naming the options of ``names`` (parameter names of the running command)
    typed on the command line, which have no effect ``reason`` ("without --rapid"): a
    value that changes nothing had passed in silence. One a config file sets is not named
    (the file may serve several runs)."""
    context = click.get_current_context(silent=True)
    if context is None:
        return
    typed = {click.core.ParameterSource.COMMANDLINE, click.core.ParameterSource.ENVIRONMENT}
    flags = [parameter.opts[0] for parameter in context.command.params
             if parameter.name in names and context.get_parameter_source(str(parameter.name))
             in typed]
    if flags:
        echo_warning(f"{', '.join(flags)} {'has' if len(flags) == 1 else 'have'} no effect "
                     f"{reason}")


def option_stated(name: str) -> bool:
    """Whether the option of parameter ``name`` of the running command was given (typed,
    from the environment or set by the ``--config`` file), not left at its default: a value
    the user stated (False outside a command)."""
    context = click.get_current_context(silent=True)
    if context is None:
        return False
    source = context.get_parameter_source(name)
    return source is not None and source is not click.core.ParameterSource.DEFAULT


def parse_markers(text: str | None) -> list[int] | None:
    """--markers text such as ``1,2,3`` as marker numbers (None when not given); an InputError
    unless they are distinct integers >= 1."""
    if text is None:
        return None
    try:
        ids = [int(part) for part in text.split(",") if part.strip()]
    except ValueError:
        raise InputError(f"--markers takes marker numbers like 1,2,3, got '{text}'") from None
    if not ids or any(k < 1 for k in ids) or len(set(ids)) != len(ids):
        raise InputError(f"--markers takes distinct marker numbers >= 1, got '{text}'")
    return ids
