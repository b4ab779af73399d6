"""The arguments that the functions of the Python API share, checked once at the door: the
robot, its chain's parameter values, joint configurations, the measurement kind and marker
offsets (SI units; the sigmas' check is ``measurements.measurement_sigmas``, which reading a
file applies too). Each check returns the argument in its plain form or raises
:class:`calibkit.errors.InvalidOption` naming it (``calibkit.arguments``)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibkit.arguments import file_path, instance, joint_rows, number, point, points, vector
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import MAX_PAYLOAD_COM_DISTANCE_M, MAX_PAYLOAD_KG
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.compliance import ComplianceOptions
from calibkit.io.columns import joint_columns, outside_limits
from calibkit.io.files import check_input_file
from calibkit.io.marker_copies import (
    COINCIDENT_MARKERS_M,
    coincident_markers,
    copied_markers,
    copied_markers_message,
)
from calibkit.io.parameters_csv import read_parameters
from calibkit.io.parameters_record import CalibrationRecord, read_record
from calibkit.measurements import (
    MAX_MARKER_OFFSET_M,
    MeasurementKind,
    MeasurementSet,
    far_marker,
)
from calibkit.model.joint_range import JointRange
from calibkit.model.parameters import LINK_DEVIATION_TEXT, PLAUSIBLE_JOINT_GAIN
from calibkit.robots.registry import Robot


def robot_argument(robot: object) -> Robot:
    """``robot``, which must be a :class:`Robot` (from ``load_robot``)."""
    instance("robot", robot, Robot, "a Robot (from load_robot)")
    return robot  # type: ignore[return-value]  # checked above


def chain_values(robot: Robot, values: object, name: str = "values") -> np.ndarray | None:
    """None (the nominal model), or ``values`` as the robot's chain parameter vector (m,
    rad), one finite entry per parameter of ``robot.chain.table``."""
    if values is None:
        return None
    checked = vector(name, values, len(robot.chain.table),
                     "finite chain parameter values (m, rad; robot.chain.table's order)")
    for parameter, value in zip(robot.chain.table, checked):
        if not (parameter.plausible(value) and parameter.plausible_deviation(value)):
            raise InvalidOption(name, values, "chain parameter values in m and rad, a "
                                f"link's within {LINK_DEVIATION_TEXT} of its nominal one",
                                shown=f"{parameter.name} = {value:.6g} {parameter.unit.unit} "
                                      f"(nominal {parameter.nominal:.6g})")
    return checked


def joint_gains_at_use(robot: Robot, joint_gains: object, name: str = "joint_gains"
                       ) -> np.ndarray | None:
    """None (no joint gains), or ``joint_gains`` as the robot's joint gains k (N,),
    dimensionless, chain order (since 0.2.26): each finite and within the plausible
    PLAUSIBLE_JOINT_GAIN (10 %: beyond, a wrong transmission in the controller, or ppm given
    as a fraction)."""
    if joint_gains is None:
        return None
    what = (f"finite joint gains (dimensionless, chain order: joint j moves (1 + k_j) q_j), "
            f"each within +-{PLAUSIBLE_JOINT_GAIN:g}; e.g. Calibration.joint_gains() or "
            "read_joint_gains")
    checked = vector(name, joint_gains, robot.chain.n_joints, what)
    worst = int(np.argmax(np.abs(checked)))
    if abs(checked[worst]) > PLAUSIBLE_JOINT_GAIN:
        raise InvalidOption(name, joint_gains, f"{robot.chain.n_joints} {what}",
                            shown=f"gain{worst + 1} = {checked[worst]:.6g} (ppm? the gains "
                                  "are fractions: 400 ppm is 4e-4)")
    return checked


def joints_argument(robot: Robot, joints: object, name: str = "joints", *,
                    single: bool = False) -> np.ndarray:
    """``joints`` as a float array (n, N) of the robot's N joints (``single``: one
    configuration (N,) too, as one row)."""
    return joint_rows(name, joints, robot.chain.n_joints, single=single)


def joints_within_limits(robot: Robot, joints: np.ndarray, name: str = "joints") -> np.ndarray:
    """``joints`` (rows, N; rad, m), which must lie within the robot's joint limits
    widened as a file's joints may be (``io.columns.LIMIT_MARGIN_SHARE``)."""
    outside = outside_limits(joints, robot.chain)
    if outside is not None:
        i, k, message = outside
        raise InputError(f"`{name}` row {i} (0-based), q{k + 1}: {message} "
                         "(`check_joint_limits=False` accepts them)")
    return joints


def measurements_within_limits(robot: Robot, data: MeasurementSet, name: str) -> None:
    """Nothing if the joints of ``data`` (the argument ``name``) lie within the robot's joint
    limits widened as a file's may be (``io.columns.LIMIT_MARGIN_SHARE``); an InputError
    naming the first value outside them (the file's line and column, or the argument's row
    from 1) otherwise: degrees given as radians had fitted to a link 1 m off, said to be
    of another robot (review r224 F4)."""
    outside = outside_limits(np.asarray(data.joints), robot.chain)
    if outside is None:
        return
    i, k, message = outside
    line = data.line_numbers[i]
    text = f"{message} (`check_joint_limits=False` accepts them)"
    if data.source_table is None:  # a script's arrays, from_arrays' rows numbered from 1
        raise InputError(f"`{name}` ({data.source}) row {line}, q{k + 1}: {text}")
    columns = joint_columns(data.source_table, robot.chain)
    raise InputError(text, file=data.source, row=line, column=columns[k])


def refuse_copied_markers(data: MeasurementSet, name: str) -> None:
    """Nothing unless two markers of ``data`` (the argument ``name``) have the same
    coordinates in every row (``io.marker_copies``): then an InputError, as a file's."""
    copies = copied_markers(data.positions)
    if copies:
        raise InputError(f"`{name}` ({data.source}): " + copied_markers_message(
            data.marker_ids, copies, "leave the copies out of `positions` and `marker_ids`"))


def measurements_argument(robot: Robot, data: object, name: str = "data") -> MeasurementSet:
    """``data``, which must be a MeasurementSet of the robot's N joints."""
    instance(name, data, MeasurementSet, "a MeasurementSet (from read_measurements)")
    measured: MeasurementSet = data  # type: ignore[assignment]  # checked above
    columns = np.shape(measured.joints)[-1]
    if columns != robot.chain.n_joints:
        raise InvalidOption(name, data, f"measurements of {robot.name}'s "
                            f"{robot.chain.n_joints} joints", shown=f"data of {columns} joints")
    return measured


def measurement_kind(kind: object) -> MeasurementKind:
    """``kind`` as a MeasurementKind (a member or its value: pose, position)."""
    if isinstance(kind, MeasurementKind):
        return kind
    values = [k.value for k in MeasurementKind]
    if isinstance(kind, str) and kind in values:
        return MeasurementKind(kind)
    raise InvalidOption("kind", kind, values)


def marker_offsets(markers_m: object) -> tuple[tuple[float, float, float], ...]:
    """Marker offsets (m, in the tip frame) as a tuple of points, each within
    MAX_MARKER_OFFSET_M of the tip."""
    offsets = points("markers_m", markers_m, unit="m, in the tip frame")
    far = far_marker(offsets, MAX_MARKER_OFFSET_M)
    if far is not None:
        raise InvalidOption("markers_m", markers_m, f"points within {MAX_MARKER_OFFSET_M:g} m "
                            "of the tip (millimetres given as metres?)",
                            shown=f"marker {far[0]} {far[1]:.4g} m away")  # not numpy's repr
    pair = coincident_markers(offsets)
    if pair is not None:  # one reflector given twice (review r225 M4; since 0.2.25)
        gap = float(np.linalg.norm(np.subtract(offsets[pair[1]], offsets[pair[0]])))
        raise InvalidOption("markers_m", markers_m, "points at least "
                            f"{COINCIDENT_MARKERS_M:g} m apart (each reflector once: a copy "
                            "counts twice in the design)",
                            shown=f"markers {pair[0] + 1} and {pair[1] + 1} {gap:.3g} m apart")
    return offsets


def compliance_argument(compliance: object) -> ComplianceOptions:
    """``compliance``, a ComplianceOptions whose payload and gravity direction, if given, go
    with joints to identify (without them the robot is rigid and they would change
    nothing)."""
    instance("compliance", compliance, ComplianceOptions)
    options: ComplianceOptions = compliance  # type: ignore[assignment]  # checked above
    if options.set_up_without_joints:
        raise InputError("a payload (`payload_mass_kg`) and a gravity direction "
                         "(`gravity_direction`) go with `compliance` (the joints whose "
                         "compliance to identify): without it the robot is rigid and they "
                         "would change nothing")
    return options


def validation_payload_argument(mass_kg: object, com_tip_m: object, validation: object,
                                compliance: ComplianceOptions
                                ) -> tuple[float | None, tuple[float, float, float]]:
    """(``validation_payload_mass_kg`` in kg, ``validation_payload_com_tip_m`` in m in the
    tip frame) checked as a payload's (ComplianceSetup's limits): the payload the held-out
    poses were measured with, which goes with ``validation`` and with ``compliance`` (a
    rigid model deflects under no payload). (None, (0, 0, 0)) when not stated."""
    x, y, z = point("validation_payload_com_tip_m", com_tip_m, unit="m, in the tip frame")
    if mass_kg is None:
        if (x, y, z) != (0.0, 0.0, 0.0):
            raise InvalidOption("validation_payload_com_tip_m", com_tip_m,
                                "(0, 0, 0) without `validation_payload_mass_kg` (the mass "
                                "of the held-out poses' payload, kg): give both")
        return None, (0.0, 0.0, 0.0)
    mass = number("validation_payload_mass_kg", mass_kg, 0.0, MAX_PAYLOAD_KG, unit="kg")
    if not float(np.linalg.norm((x, y, z))) <= MAX_PAYLOAD_COM_DISTANCE_M:
        raise InvalidOption("validation_payload_com_tip_m", com_tip_m,
                            f"within {MAX_PAYLOAD_COM_DISTANCE_M:g} m of the tip frame (m, in "
                            "the tip frame)")
    if validation is None:
        raise InputError("`validation_payload_mass_kg` states the payload the held-out poses "
                         "(`validation`) were measured with: without them it has no effect; "
                         "give the held-out poses, or leave it out")
    if not compliance.enabled:
        raise InputError("`validation_payload_mass_kg` states the payload the held-out poses "
                         "were measured with, for the compliances' deflection: without "
                         "`compliance` (the joints whose compliance to identify) the robot "
                         "is rigid and it would change nothing")
    if getattr(validation, "payloads", None) is not None:
        raise InputError("the held-out poses state each pose's payload (payload_kg); a "
                         "payload for them as well (`validation_payload_mass_kg`) is "
                         "ambiguous: leave it out", file=getattr(validation, "source", None))
    return mass, (x, y, z)


def progress_argument(progress: object) -> None:
    """Nothing if ``progress`` is None or callable (``progress(k)``: k more steps done)."""
    if progress is not None and not callable(progress):
        raise InvalidOption("progress", progress, "None or a function called with the number "
                            "of steps done (e.g. a tqdm bar's update)")


def compliance_at_use(robot: Robot, compliance: object, name: str = "compliance"
                      ) -> JointCompliance | None:
    """None, or ``compliance``, which must be a :class:`JointCompliance` of ``robot``: the
    same chain (joint names and nominal geometry). Another robot's deflected the arm with its
    own masses and lengths (a UR10's on a UR5: 4.2 mm, without a word) or failed deep in the
    kinematics."""
    optional_instance(name, compliance, JointCompliance, "None or a JointCompliance (e.g. "
                      "Calibration.joint_compliance() or read_compliance)")
    if compliance is None:
        return None
    assert isinstance(compliance, JointCompliance)  # checked above
    theirs, ours = compliance.gravity.chain, robot.chain
    if theirs.joint_names != ours.joint_names or theirs.table.names != ours.table.names \
            or not np.allclose(theirs.table.nominal(), ours.table.nominal(), rtol=0.0,
                               atol=1e-9):
        other = "another geometry" if theirs.joint_names == ours.joint_names else \
            f"joints {', '.join(theirs.joint_names)}"
        raise InvalidOption(name, compliance, f"the compliances of this robot ({robot.name}, "
                            f"joints {', '.join(ours.joint_names)})",
                            shown=f"those of {compliance.gravity.robot_name} ({other})")
    return compliance


def optional_instance(name: str, value: object, kind: type, what: str | None = None) -> None:
    """Nothing if ``value`` is None or a ``kind``; :class:`InvalidOption` otherwise."""
    if value is not None:
        instance(name, value, kind, what or f"None or a {kind.__name__}")



def input_files(inputs: object, name: str = "inputs") -> dict[str, str]:
    """``inputs`` (None, or {role: path} of files a run read) as {role: path text}; each path
    must name an existing file (summary.json records its SHA-256)."""
    if inputs is None:
        return {}
    if not isinstance(inputs, dict) or not all(
            isinstance(role, str) and isinstance(path, str | Path)
            for role, path in inputs.items()):
        raise InvalidOption(name, inputs, "None or a dict {role: path} of the files the run "
                            "read (str or pathlib.Path)")
    for role, path in inputs.items():
        if not Path(path).is_file():
            raise InvalidOption(f"{name}['{role}']", path, "the path of an existing file")
    return {role: str(path) for role, path in inputs.items()}


def joint_range_argument(robot: Robot, joint_range: object) -> JointRange | None:
    """None, or ``joint_range`` as a :class:`JointRange` of the robot's joints."""
    if joint_range is None:
        return None
    instance("joint_range", joint_range, JointRange,
             "None or a JointRange (Calibration.joint_range, read_joint_range)")
    checked: JointRange = joint_range  # type: ignore[assignment]  # checked above
    if len(checked.lower) != robot.chain.n_joints:
        raise InvalidOption("joint_range", joint_range, f"the ranges of the robot's "
                            f"{robot.chain.n_joints} joints",
                            shown=f"{len(checked.lower)} ranges")
    names = robot.chain.joint_names
    if checked.joint_names is not None and tuple(checked.joint_names) != tuple(names):
        # another robot's range of as many joints had switched the extrapolation warning off
        raise InvalidOption("joint_range", joint_range, f"the ranges of {robot.name}'s "
                            f"joints {', '.join(names)} (its calibration's)",
                            shown=f"one of the joints {', '.join(checked.joint_names)}")
    return checked


def record_beside(path: object, robot: Robot) -> CalibrationRecord:
    """The record of the parameters.json beside the parameters file ``path`` (an argument)
    of ``robot``'s calibration; a mistyped path is an error, not a silent empty record, and so
    is a file that is not a parameters.csv of ``robot`` (a measurements file beside a
    record would silently drop the record's checks)."""
    checked = file_path("path", path)
    check_input_file(Path(checked), "a parameters.csv")
    read_parameters(Path(checked), robot.chain.table)
    return read_record(checked, robot.chain.joint_names)
