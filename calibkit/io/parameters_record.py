"""What the parameters.json beside a parameters.csv records of its calibration: the payload
mass and the gravity direction the compliances were identified with, whether base_* place
the measurement frame or joint 1, the joints' identified ranges and the identified
parameters' covariance (``identify`` writes it, :mod:`calibkit.io.parameter_export`). A
parameters file without it records nothing."""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InputError
from calibkit.io.files import check_input_file
from calibkit.io.json_files import parse_json
from calibkit.io.numbers import parse_number
from calibkit.io.parameters_csv import FileCompliances, parameters_table, read_parameters
from calibkit.io.registration_json import COVARIANCE_KEY, covariance_of_block
from calibkit.model.joint_range import JointRange, joint_unit
from calibkit.model.joints import JointType
from calibkit.model.parameter_covariance import (
    MarkerPoints,
    ParameterCovariance,
    is_correlation_matrix,
)
from calibkit.model.parameters import PLAUSIBLE_LENGTH_M, Parameter, name_in_link
from calibkit.robots.registry import Robot
from calibkit.units import m_to_mm, mm_to_m

_MARKER_NAME = re.compile(r"marker\d+_[xyz]")


@dataclass(frozen=True, eq=False)
class RecordedCovariance:
    """parameters.json's ``covariance`` as the file states it: the parameters' names, their
    standard errors in the units ``units`` names (parameters.csv's ``std_error`` units), their
    correlation matrix, and the largest standard error of the calibrated tool point over the
    identification poses (mm; None if not recorded); ``source`` the file."""

    names: tuple[str, ...]
    units: tuple[str, ...]
    std_error: np.ndarray
    correlation: np.ndarray
    identification_tool_std_max_mm: float | None
    source: str
    markers: MarkerPoints | None = None  # marker data's (SI)
    noise_mm: float | None = None  # the identification poses' measurement noise

    def in_si(self, parameters: Sequence[Parameter]) -> ParameterCovariance:
        """The covariance in SI for a robot whose parameters (chain and compliances) are
        ``parameters``: an InputError naming the file for a parameter it does not have or
        a unit that is not that parameter's ``std_error`` unit."""
        named = sorted({int(name[len("marker"):].split("_")[0]) for name in self.names
                        if _MARKER_NAME.fullmatch(name)})
        recorded = [] if self.markers is None else sorted(self.markers.marker_ids)
        if named != recorded:  # the offsets' rows and the markers they are for
            raise InputError(f"'covariance' 'parameters' name the offsets of "
                             f"{_marker_list(named)}, but its 'markers' block holds "
                             f"{_marker_list(recorded)}: {_WHAT}", file=self.source)
        by_name = {p.name: p for p in parameters}
        scales = []
        for name, unit in zip(self.names, self.units):
            parameter = by_name.get(name)
            if parameter is None:
                raise InputError(f"'covariance' names the parameter '{name}', which this robot "
                                 f"does not have: {_WHAT}", file=self.source)
            if unit != parameter.unit.deviation_unit:
                raise InputError(f"'covariance' gives {name}'s standard error in '{unit}', not "
                                 f"in '{parameter.unit.deviation_unit}': {_WHAT}",
                                 file=self.source)
            scales.append(parameter.unit.deviation_scale)
        largest = self.identification_tool_std_max_mm
        std = self.std_error / np.array(scales)
        with np.errstate(over="ignore"):
            huge = [name for name, v in zip(self.names, std) if not np.isfinite(v * v)]
        if huge:  # a hand edit: its variance is no number
            raise InputError(f"'covariance' 'std_error' of {huge[0]} is too large for a "
                             f"variance: {_WHAT}", file=self.source)
        return ParameterCovariance.from_std_and_correlation(
            self.names, std, self.correlation, None if largest is None else mm_to_m(largest),
            self.markers, None if self.noise_mm is None else mm_to_m(self.noise_mm))


# parameters.json's compliance.identified_with.torques_at: the geometry the link weights
# stand at (since 0.2.19)
TORQUES_AT_CALIBRATED_GEOMETRY = "calibrated geometry"


@dataclass(frozen=True, eq=False)
class CalibrationRecord:
    """``payload_kg``: the payload mass (kg, > 0) the compliances were identified with;
    ``gravity``: the unit gravity direction (base frame); ``base_identified``: base_* place the
    measurement frame the fit found (False: joint 1 on the base link, the base was given);
    each None where none is recorded."""

    payload_kg: float | None = None
    gravity: np.ndarray | None = None
    base_identified: bool | None = None
    # position data: the calibrated tip frame's orientation standard error (rad, RMS)
    tip_orientation_std_rad: float | None = None
    # chain joint (0-based) -> the range (low, high) of load (Nm, N) over the calibration
    # poses of a joint whose compliance was not identified (a constant load's deflection is
    # in the joint's offset)
    calibration_loads: dict[int, tuple[float, float]] = field(default_factory=dict)
    # the joints' ranges (rad, m) over the identification poses (None: not recorded)
    joint_range: JointRange | None = None
    # the identified parameters' covariance (None: not recorded, before 0.2.14)
    covariance: RecordedCovariance | None = None
    # the 6x6 covariance (m, rad) of the registration the data were registered with (None:
    # none, or not known), and why a predicted standard error leaves it out where one may
    # have been used (None: nothing to say)
    registration_covariance: np.ndarray | None = None
    registration_note: str | None = None
    # the position error the fit left per point (m; noise and unmodelled error, without the
    # fit's optimism): what a new measurement's error adds to a predicted standard error
    # (None: not recorded, before 0.2.16)
    unexplained_position_rms_m: float | None = None
    # position data: the parameters not identified that turn the calibrated tip frame
    # ({name: mrad per mrad or mm}; None: pose data, or not recorded, before 0.2.18)
    tip_orientation_turns: dict[str, float] | None = None
    # the compliances were identified under the torques of the calibrated geometry (since
    # 0.2.19), and are used under them; False: the URDF's geometry, as before
    torques_at_calibrated_geometry: bool = False
    # the fit's training position RMS over what its sigmas predict, and whether they were
    # stated (None: not recorded, before 0.2.22): identify's model-error rule at use
    model_error_ratio: float | None = None
    sigmas_stated: bool = True
    # the payload the compliances were identified with, 0 kg included: (kg, centre of mass
    # m in the tip frame); None without a compliance record (since 0.2.24)
    identified_payload: tuple[float, tuple[float, float, float]] | None = None
    # the masses (kg) of the payloads the poses stated each (identified_with's
    # payload_sessions; since 0.2.25), () where one payload was the run's
    payload_sessions_kg: tuple[float, ...] = ()
    # the joint gains parameters.json's ``joint_gains`` records as not 0 (names; since
    # 0.2.26), () where it records none
    joint_gains_recorded: tuple[str, ...] = ()

    def unidentified(self, not_identifiable: Sequence[int]) -> tuple[int, ...]:
        """The joints whose compliance was not identified at calibration: those of
        ``not_identifiable`` (N in the parameters file) and those whose load range is
        recorded (left out by PRESS or fixed at 0 as well)."""
        return tuple(sorted({*not_identifiable, *self.calibration_loads}))

    def loads(self, joints: Sequence[int]) -> tuple[tuple[float, float], ...]:
        """The recorded calibration load range of each of ``joints`` ((0, 0) where none is
        recorded)."""
        return tuple(self.calibration_loads.get(j, (0.0, 0.0)) for j in joints)

    def compliance(self, robot: Robot, parameters_path: str | Path, rows: FileCompliances,
                   setup: ComplianceSetup) -> JointCompliance:
        """The compliances ``rows`` of the parameters file at ``parameters_path`` under
        ``setup`` (the payload and gravity at use), as this record says they were
        identified: the joints not identified with their calibration loads, the torques of
        the calibrated geometry (its parameters, from the file) where it records them, else
        the URDF's."""
        unidentified = self.unidentified(rows.unidentified)
        geometry = read_parameters(parameters_path, robot.chain.table) \
            if self.torques_at_calibrated_geometry else None
        # with the links' gravity parameters (two or more payloads fitted) a change of
        # payload is what the calibration modelled: not warned of
        return JointCompliance.of(robot, rows.values, setup, unidentified,
                                  self.loads(unidentified), geometry=geometry,
                                  base_identified=self.base_identified is not False,
                                  calibration_payload=self.identified_payload
                                  if rows.link_inertials is None else None,
                                  link_inertials=rows.link_inertials)


def record_path(parameters_path: str | Path) -> Path:
    """Where the parameters.json of ``parameters_path`` is (beside it)."""
    return Path(parameters_path).with_name("parameters.json")


_WHAT = ("the record of the calibration beside the parameters file (the gravity and payload "
         "its compliances were identified with, its base frame, its joints' ranges, its "
         "parameters' values and covariance); restore it, or remove it to use the defaults")


def read_record(parameters_path: str | Path | None,
                joint_names: Sequence[str] | None = None) -> CalibrationRecord:
    """The record of the parameters.json beside ``parameters_path`` (empty without one). A
    file there that cannot be read, is not JSON, records a chain of other joints than
    ``joint_names`` (another robot's calibration: the robot's name is not compared, as the
    same arm loaded from its URDF file has the file's), or whose compliance, range or
    covariance record is malformed is an InputError naming it (it had been ignored, and a
    ceiling calibration's compliances were then used under floor gravity, 19 mm off)."""
    if parameters_path is None:
        return CalibrationRecord()
    path = record_path(parameters_path)
    if not path.exists():
        return CalibrationRecord()
    check_input_file(path, "a JSON file")  # a FIFO's read would wait for a writer
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise InputError(f"cannot read it ({exc.strerror or exc}): {_WHAT}",
                         file=str(path)) from None
    except UnicodeDecodeError:
        raise InputError(f"not UTF-8 text: {_WHAT}", file=str(path)) from None
    try:  # strict: finite numbers, distinct keys (a second "covariance" had won in silence)
        document = parse_json(text, str(path))
    except InputError as exc:
        raise InputError(f"{exc.detail}: {_WHAT}", file=str(path)) from None
    if not isinstance(document, dict):
        raise InputError(f"a JSON object expected: {_WHAT}", file=str(path))
    recorded = _recorded_joints(document.get("joints"))
    if joint_names is not None and recorded is not None and recorded != tuple(joint_names):
        raise InputError(f"records a calibration of the joints {', '.join(recorded)}, not "
                         f"{', '.join(joint_names)}: a parameters.json of another "
                         f"calibration beside this parameters file? {_WHAT}", file=str(path))
    joint_range = _joint_range(document.get("joints"), path)
    base = {"identified": True, "given": False}.get(str(document.get("base_frame")))
    tip = document.get("tip_orientation_std_mrad")
    tip_number = _finite(tip)
    tip_std = tip_number / 1e3 if tip_number is not None and tip_number >= 0 else None
    if tip is not None and tip_std is None:
        raise InputError(f"'tip_orientation_std_mrad' should be a standard error >= 0 (mrad) "
                         f"or null, got {tip!r}: {_WHAT}", file=str(path))
    turns = _tip_turns(document.get("tip_orientation_not_fixed_by"), path)
    unexplained = document.get("unexplained_position_rms_mm")
    unexplained_number = _finite(unexplained)
    unexplained_m = mm_to_m(unexplained_number) if unexplained_number is not None \
        and unexplained_number >= 0 else None
    if unexplained is not None and unexplained_m is None:
        raise InputError(f"'unexplained_position_rms_mm' should be a position RMS >= 0 (mm) "
                         f"or null, got {unexplained!r}: {_WHAT}", file=str(path))
    model_error = _model_error(document.get("model_error"), path)
    covariance = _covariance(document.get("covariance"), path)
    if covariance is not None:
        _check_against_parameters(covariance, parameters_path)
    _check_links(document.get("links"), parameters_path, path)
    registration = _registration(document, base, path)
    gains = _recorded_gains(document.get("joint_gains"), path)
    compliance = document.get("compliance")
    if compliance is None:
        return CalibrationRecord(joint_gains_recorded=gains, base_identified=base,
                                 tip_orientation_std_rad=tip_std,
                                 tip_orientation_turns=turns, joint_range=joint_range,
                                 covariance=covariance,
                                 registration_covariance=registration[0],
                                 registration_note=registration[1],
                                 unexplained_position_rms_m=unexplained_m,
                                 model_error_ratio=model_error[0],
                                 sigmas_stated=model_error[1])
    identified_with = compliance.get("identified_with") if isinstance(compliance, dict) \
        else None
    if not isinstance(identified_with, dict):
        raise InputError(f"'compliance' without its 'identified_with' object: {_WHAT}",
                         file=str(path))
    mass = identified_with.get("payload_mass_kg")
    mass_kg = _finite(mass)
    if mass_kg is None or not mass_kg >= 0:
        raise InputError(f"'payload_mass_kg' should be a mass >= 0 (kg), got {mass!r}: "
                         f"{_WHAT}", file=str(path))
    direction = _unit_direction(identified_with.get("gravity_direction_base"))
    if direction is None:
        raise InputError("'gravity_direction_base' should be a non-zero direction x, y, z, "
                         f"got {identified_with.get('gravity_direction_base')!r}: {_WHAT}",
                         file=str(path))
    torques_at = identified_with.get("torques_at")
    if torques_at not in (None, TORQUES_AT_CALIBRATED_GEOMETRY):
        raise InputError(f"'torques_at' should be \"{TORQUES_AT_CALIBRATED_GEOMETRY}\" (or "
                         f"absent: the URDF's geometry, before 0.2.19), got {torques_at!r}: "
                         f"{_WHAT}", file=str(path))
    return CalibrationRecord(mass_kg if mass_kg > 0 else None, direction, base, tip_std,
                             _calibration_loads(compliance.get("joints", []), path),
                             joint_range, covariance, *registration, unexplained_m, turns,
                             torques_at == TORQUES_AT_CALIBRATED_GEOMETRY, *model_error,
                             identified_payload=_identified_payload(
                                 mass_kg, identified_with.get("payload_com_tip_mm")),
                             payload_sessions_kg=_session_masses(
                                 identified_with.get("payload_sessions"), path),
                             joint_gains_recorded=gains)


def _recorded_gains(block: object, path: str | Path) -> tuple[str, ...]:
    """The names of the gains not 0 in parameters.json's ``joint_gains`` (() for null); an
    InputError for a block that is not {"joints": [{"name", "value"}, ...]}."""
    if block is None:
        return ()
    joints = block.get("joints") if isinstance(block, dict) else None
    entries = [(j.get("name"), _finite(j.get("value"))) if isinstance(j, dict) else (None, None)
               for j in joints] if isinstance(joints, list) else [(None, None)]
    if any(not isinstance(name, str) or value is None for name, value in entries):
        raise InputError(f"'joint_gains' should be null or list its joints' name and value "
                         f"(ppm), got {block!r}: {_WHAT}", file=str(path))
    return tuple(str(name) for name, value in entries if value != 0.0)


def _session_masses(sessions: object, path: str | Path) -> tuple[float, ...]:
    """The masses (kg) of identified_with's ``payload_sessions`` (() where absent); an
    InputError for a list whose entries are not payloads."""
    if sessions is None:
        return ()
    masses = [_finite(s.get("payload_mass_kg")) if isinstance(s, dict) else None
              for s in sessions] if isinstance(sessions, list) else [None]
    if not masses or any(m is None or m < 0 for m in masses):
        raise InputError(f"'payload_sessions' should list payloads (payload_mass_kg >= 0), got "
                         f"{sessions!r}: {_WHAT}", file=str(path))
    return tuple(float(m) for m in masses if m is not None)


def _identified_payload(mass_kg: float, com_mm: object
                        ) -> tuple[float, tuple[float, float, float]] | None:
    """(kg, centre of mass in m) of parameters.json's identified_with; None where its
    ``payload_com_tip_mm`` is not three finite numbers (a hand-made record: not checked)."""
    try:
        x, y, z = (float(v) * 1e-3 for v in com_mm)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        return None
    if not np.isfinite([x, y, z]).all():
        return None
    return mass_kg, (x, y, z)


def _model_error(block: object, path: Path) -> tuple[float | None, bool]:
    """parameters.json's ``model_error`` (since 0.2.22): the fit's position RMS over what
    its sigmas predict (>= 0) and whether they were stated; (None, True) where absent."""
    if block is None:
        return None, True
    ratio = _finite(block.get("ratio")) if isinstance(block, dict) else None
    stated = block.get("sigmas_stated") if isinstance(block, dict) else None
    if ratio is None or not ratio >= 0 or not isinstance(stated, bool):
        raise InputError(f"'model_error' should be null or an object with 'ratio' (a number "
                         f">= 0) and 'sigmas_stated' (true or false), got {_shown(block)}: "
                         f"{_WHAT}", file=str(path))
    return ratio, stated


def _tip_turns(turns: object, path: Path) -> dict[str, float] | None:
    """parameters.json's ``tip_orientation_not_fixed_by``: {parameter name: mrad per mrad or
    mm >= 0}, or None (null, or a file before 0.2.18); anything else is an InputError."""
    if turns is None:
        return None
    numbers = {name: _finite(turn) for name, turn in turns.items()} \
        if isinstance(turns, dict) else None
    if numbers is None or any(n is None or n < 0 for n in numbers.values()) or \
            not all(isinstance(name, str) and name.strip() for name in numbers):
        raise InputError("'tip_orientation_not_fixed_by' should be an object of parameter "
                         f"names and turns >= 0 (mrad per mrad or mm) or null, got "
                         f"{turns!r}: {_WHAT}", file=str(path))
    return {str(name): float(n) for name, n in numbers.items() if n is not None}


def _registration(document: dict, base_identified: bool | None,
                  path: Path) -> tuple[np.ndarray | None, str | None]:
    """parameters.json's ``registration``: (the frame's covariance in SI, None) when it
    records one; (None, why the predicted standard errors leave it out) for a registration
    of unknown covariance, or a file before calibkit 0.2.15 with the base given (a
    registration, or base_known); (None, None) for none. A malformed one is an InputError."""
    if "registration" not in document:
        return None, None if base_identified is not False else (
            f"{path.name} predates calibkit 0.2.15 and records no registration covariance: "
            "if its data were registered (--registration), predicted_std_mm leaves out the "
            "registration's uncertainty (identify again to include it)")
    block = document["registration"]
    if block is None:
        return None, None
    if not isinstance(block, dict) or COVARIANCE_KEY not in block:
        raise InputError(f"'registration' should be null or an object with "
                         f"'{COVARIANCE_KEY}': {_WHAT}", file=str(path))
    if block[COVARIANCE_KEY] is None:
        return None, (f"{path.name} records a registration of unknown covariance (a "
                      "registration file before calibkit 0.2.15, or a plain frame): "
                      "predicted_std_mm leaves out the registration's uncertainty")
    return covariance_of_block(block[COVARIANCE_KEY], f"'registration' '{COVARIANCE_KEY}'",
                               str(path)), None


def _calibration_loads(joints: object, path: Path) -> dict[int, tuple[float, float]]:
    """joint index -> (low, high) of the compliance record's ``joints`` entries that have a
    ``calibration_load_range`` (or calibkit 0.2.10's ``absorbed_load``, a constant load);
    one that is not a finite pair low <= high (a finite number) is an InputError."""
    if not isinstance(joints, list) or not all(isinstance(e, dict) for e in joints):
        raise InputError(f"'compliance' 'joints' should be a list of joint objects, got "
                         f"{str(joints)[:60]!r}: {_WHAT}", file=str(path))
    loads: dict[int, tuple[float, float]] = {}
    for k, entry in enumerate(joints):
        if "calibration_load_range" in entry:
            key = "calibration_load_range"
            value = entry[key]
            pair = value if isinstance(value, list) and len(value) == 2 else None
            expected = "a range [low, high] of loads (Nm or N)"
        elif "absorbed_load" in entry:
            key = "absorbed_load"
            value = entry[key]
            pair = [value, value]
            expected = "a load (Nm or N)"
        else:
            continue
        if pair is None or any(_finite(v) is None for v in pair) or pair[0] > pair[1]:
            raise InputError(f"'{key}' of joint {k + 1} should be {expected}, got "
                             f"{value!r}: {_WHAT}", file=str(path))
        loads[k] = (float(pair[0]), float(pair[1]))
    return loads


def _joint_range(joints: object, path: Path) -> JointRange | None:
    """The ``identified_range`` of every entry of ``joints`` (rad; mm for a prismatic one)
    as a JointRange in rad and m; None when no entry has one (a file before 0.2.13). A
    range that is not [low, high] of finite numbers, low <= high, or one on some joints
    only, is an InputError."""
    if joints is None:
        return None
    if not isinstance(joints, list) or not all(isinstance(e, dict) for e in joints):
        raise InputError(f"'joints' should be a list of joint objects, got "
                         f"{str(joints)[:60]!r}: {_WHAT}", file=str(path))
    entries = [e.get("identified_range") for e in joints]
    if all(e is None for e in entries):
        return None
    bounds = []
    for k, (joint, value) in enumerate(zip(joints, entries), start=1):
        scale, unit = joint_unit(JointType.PRISMATIC if joint.get("type") ==
                                 JointType.PRISMATIC.value else JointType.REVOLUTE)
        pair = [_finite(v) for v in value] if isinstance(value, list) else []
        low, high = pair if len(pair) == 2 else (None, None)
        if low is None or high is None or low > high:
            raise InputError(f"'identified_range' of joint {k} should be the range [low, "
                             f"high] of the identification poses ({unit}), got "
                             f"{_shown(value)}: {_WHAT}", file=str(path))
        bounds.append([low / scale, high / scale])  # the file's rad and mm: SI
    lower, upper = np.array(bounds, dtype=float).T
    return JointRange(lower, upper, _recorded_joints(joints))


def _covariance(block: object, path: Path) -> RecordedCovariance | None:
    """parameters.json's ``covariance`` (None when absent or null); an InputError naming the
    key for a malformed one: names not distinct texts, standard errors not finite numbers
    >= 0, units not texts, a correlation matrix not of the names' size, with entries
    outside [-1, 1], a diagonal other than 1, or not positive semi-definite."""
    if block is None:
        return None

    def refuse(what: str) -> InputError:
        return InputError(f"'covariance' {what}: {_WHAT}", file=str(path))

    if not isinstance(block, dict):
        raise refuse(f"should be an object, got {_shown(block)}")
    names, units = block.get("parameters"), block.get("std_error_unit")
    if not isinstance(names, list) or not names or not all(
            isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise refuse(f"'parameters' should be the distinct names of the identified "
                     f"parameters, got {_given(block, 'parameters')}")
    n = len(names)
    if not isinstance(units, list) or len(units) != n or not all(
            isinstance(u, str) for u in units):
        raise refuse(f"'std_error_unit' should be {n} units, one per parameter, got "
                     f"{_given(block, 'std_error_unit')}")
    std = block.get("std_error")
    numbers = [_finite(v) for v in std] if isinstance(std, list) else []
    if len(numbers) != n or any(v is None or v < 0 for v in numbers):
        raise refuse(f"'std_error' should be {n} standard errors >= 0, got "
                     f"{_given(block, 'std_error')}")
    rows = block.get("correlation")
    matrix = [[_finite(v) for v in row] if isinstance(row, list) else [] for row in rows] \
        if isinstance(rows, list) else []
    if len(matrix) != n or any(len(row) != n or None in row for row in matrix):
        raise refuse(f"'correlation' should be a matrix of {n} x {n} numbers, got "
                     f"{_given(block, 'correlation')}")
    correlation = np.array(matrix, dtype=float)
    if not is_correlation_matrix(correlation):
        raise refuse("'correlation' should be a correlation matrix (symmetric, entries in "
                     "[-1, 1], 1 on its diagonal, positive semi-definite)")
    largest = block.get("identification_tool_std_max_mm")
    largest_mm = _finite(largest)
    if largest is not None and not _length_std(largest_mm):
        raise refuse(f"'identification_tool_std_max_mm' should be a standard error >= 0 "
                     f"(mm) or null, got {_shown(largest)}")
    noise = block.get("identification_noise_mm")
    noise_mm = _finite(noise)
    if noise is not None and not _length_std(noise_mm):
        raise refuse(f"'identification_noise_mm' should be a noise >= 0 (mm) or null, got "
                     f"{_shown(noise)}")
    return RecordedCovariance(tuple(names), tuple(units), np.array(numbers, dtype=float),
                              correlation, largest_mm, str(path),
                              _markers(block.get("markers"), refuse), noise_mm)


# a recorded standard error or marker offset and parameters.csv's may differ by this
# fraction (a re-saved file's 15 significant digits), beyond which they are of two fits
BESIDE_RELATIVE_TOLERANCE = 1e-6


def _check_against_parameters(recorded: RecordedCovariance, parameters_path: str | Path) -> None:
    """An InputError naming the record unless its covariance is of the calibration of the
    parameters.csv beside it: the same identified parameters (flagged I there), their
    standard errors (its diagonal) and, for marker data, the markers' offsets (a stale or
    edited pair had predicted in silence, 0.0062 mm for 0.0128)."""
    table = parameters_table(parameters_path)
    source = recorded.source

    def refuse(what: str) -> InputError:
        return _beside_error("covariance", what, parameters_path, source)

    if not (table.has("name") and table.has("std_error")):
        raise refuse("holds standard errors, but the parameters file has no std_error column")
    names = table.column_text("name")
    std_texts = table.column_text("std_error")
    rows = {name: i for i, name in enumerate(names)}
    for name, unit, std in zip(recorded.names, recorded.units, recorded.std_error):
        i = rows.get(name)
        if i is None:  # no parameter of the robot's: in_si names it
            continue
        beside = parse_number(std_texts[i].strip())
        if beside is None:
            raise refuse(f"gives {name} a standard error, the parameters file none")
        if not _close(float(std), beside):
            raise refuse(f"gives {name}'s standard error as {std:.6g} {unit}, the parameters "
                         f"file as {beside:.6g} {unit}")
    if table.has("identifiable") and all(name in rows for name in recorded.names):
        flagged = [n for n, s in zip(names, table.column_text("identifiable"))
                   if s.strip() == "I" and n not in recorded.names]
        if flagged:
            raise refuse(f"leaves out {', '.join(flagged[:5])}, which the parameters file "
                         "flags identified (I)")
    if recorded.markers is None or not table.has("identified"):
        return
    identified = table.column_text("identified")
    for k, offset in zip(recorded.markers.marker_ids, m_to_mm(recorded.markers.offsets_m)):
        cells = [rows.get(f"marker{k}_{axis}") for axis in "xyz"]
        read = [None if i is None else parse_number(identified[i].strip()) for i in cells]
        beside_mm = [v for v in read if v is not None]
        if len(beside_mm) < 3:
            raise refuse(f"'markers' give marker {k}'s offset, the parameters file no "
                         f"marker{k}_x, _y, _z")
        if not all(_close(float(a), b) for a, b in zip(offset, beside_mm)):
            shown = ", ".join(f"{v:.6g}" for v in offset)
            there = ", ".join(f"{v:.6g}" for v in beside_mm)
            raise refuse(f"'markers' put marker {k} at ({shown}) mm, the parameters file at "
                         f"({there}) mm")


def _beside_error(key: str, what: str, parameters_path: str | Path, source: str) -> InputError:
    """The error of a record whose ``key`` block is not of the calibration of the
    parameters.csv at ``parameters_path`` beside it (``what`` it records differently)."""
    return InputError(f"'{key}' {what}: the record of another calibration than "
                      f"{Path(parameters_path).name} beside it, or one edited? {_WHAT}",
                      file=source)


def _check_links(links: object, parameters_path: str | Path, path: Path) -> None:
    """An InputError naming the record unless its ``links`` (the identified geometric
    values, mm and rad, grouped by link as :func:`parameter_export.parameters_document`
    writes them: base_x is links.base.x, alpha2 links.2.alpha, marker1_x links.marker1.x)
    are parameters.csv's ``identified`` values, to BESIDE_RELATIVE_TOLERANCE (an angle give
    or take whole turns, as the parameters file is read): a parameters.csv edited by hand
    beside its old record had been used with the old calibration's covariance (its
    predicted_std_mm) and its old links in silence. Absent (``links`` null or missing): no
    check."""
    if links is None:
        return
    if not isinstance(links, dict) or not all(
            isinstance(group, dict) and all(isinstance(k, str) and _finite(v) is not None
                                            for k, v in group.items())
            for group in links.values()):
        raise InputError(f"'links' should be an object of links, each of finite values (mm, "
                         f"rad), got {_shown(links)}: {_WHAT}", file=str(path))
    table = parameters_table(parameters_path)
    if not (table.has("name") and table.has("identified")):
        return  # read_parameters names the missing column
    names = table.column_text("name")
    rows = {name.strip(): i for i, name in enumerate(names)}
    units = table.column_text("unit") if table.has("unit") else [""] * len(names)
    identified = table.column_text("identified")
    for link, group in links.items():
        for symbol, value in group.items():
            name = name_in_link(link, symbol)
            i = rows.get(name)
            if i is None:  # no such row: read_parameters names it
                continue
            beside = parse_number(identified[i].strip())
            if beside is None:  # no number: read_parameters names it
                continue
            recorded = float(value)
            unit = units[i].strip()
            difference = recorded - beside
            if unit == "rad":  # a whole turn more or less is the same angle
                difference = float(np.remainder(difference + np.pi, 2 * np.pi) - np.pi)
            if not abs(difference) <= BESIDE_RELATIVE_TOLERANCE * abs(beside) + 1e-9:
                raise _beside_error("links", f"give {name} as {recorded:.10g} {unit}, the "
                                    f"parameters file as {beside:.10g} {unit}",
                                    parameters_path, str(path))


def _close(a: float, b: float) -> bool:
    """Whether two numbers of a file agree to BESIDE_RELATIVE_TOLERANCE (or 1e-9 absolute)."""
    return abs(a - b) <= BESIDE_RELATIVE_TOLERANCE * max(abs(a), abs(b)) + 1e-9


def _markers(block: object, refuse) -> MarkerPoints | None:
    """The ``covariance``'s ``markers`` (None when absent or null) in SI."""
    if block is None:
        return None
    if not isinstance(block, dict):
        raise refuse(f"'markers' should be an object, got {_shown(block)}")
    ids, offsets = block.get("ids"), block.get("offsets_mm")
    if not isinstance(ids, list) or not ids or not all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in ids) \
            or len(set(ids)) != len(ids):
        raise refuse(f"'markers' 'ids' should be distinct marker numbers >= 1, got "
                     f"{_given(block, 'ids')}")
    rows = [[_finite(v) for v in row] if isinstance(row, list) else [] for row in offsets] \
        if isinstance(offsets, list) else []
    if len(rows) != len(ids) or any(len(row) != 3 or None in row for row in rows) or any(
            v is None or abs(v) > m_to_mm(PLAUSIBLE_LENGTH_M) for row in rows for v in row):
        raise refuse(f"'markers' 'offsets_mm' should be {len(ids)} offsets x, y, z (mm, within "
                     f"{m_to_mm(PLAUSIBLE_LENGTH_M):g} mm), got {_given(block, 'offsets_mm')}")
    largest = _finite(block.get("identification_std_max_mm"))
    if largest is None or not _length_std(largest):
        raise refuse(f"'markers' 'identification_std_max_mm' should be a standard error >= 0 "
                     f"(mm), got {_given(block, 'identification_std_max_mm')}")
    return MarkerPoints(tuple(ids), mm_to_m(np.array(rows, dtype=float)), mm_to_m(largest))


def _length_std(value_mm: float | None) -> bool:
    """Whether a recorded standard error or noise (mm) is a finite number >= 0 (no upper
    bound: a fit of poor data states what it found, and calibkit reads what it wrote)."""
    return value_mm is not None and value_mm >= 0


def _given(block: dict, key: str) -> str:
    """How a message shows ``block[key]``: its value, or that the key is missing."""
    return _shown(block[key]) if key in block else "no such key"


def _marker_list(ids: list[int]) -> str:
    """"no markers", "marker 2", "the markers 1, 2, 3"."""
    if not ids:
        return "no markers"
    return f"marker {ids[0]}" if len(ids) == 1 else \
        f"the markers {', '.join(str(k) for k in ids)}"


def _shown(value: object) -> str:
    """``value`` as a message shows it: its repr, at most 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _finite(value: object) -> float | None:
    """A JSON number as a finite float (None for anything else: a bool, text; parse_json
    has refused integers too large for a float)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    number = float(value)
    return number if np.isfinite(number) else None


def _recorded_joints(joints: object) -> tuple[str, ...] | None:
    """The joint names of parameters.json's ``joints`` list (None if it has none)."""
    if not isinstance(joints, list):
        return None
    names = [j.get("name") for j in joints if isinstance(j, dict)]
    strings = [n for n in names if isinstance(n, str)]
    return tuple(strings) if strings and len(strings) == len(joints) else None


def _unit_direction(value: object) -> np.ndarray | None:
    if not isinstance(value, list) or any(isinstance(v, bool) for v in value):
        return None
    try:
        direction = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):
        return None
    norm = float(np.linalg.norm(direction)) if direction.shape == (3,) else 0.0
    return direction / norm if np.isfinite(norm) and norm > 0 else None


# gravity at use farther than this from the direction the compliances were identified with
# is warned of (a robot stays on its mount): 0.17 mrad, a micron on a large arm (deflections
# of mrad at 2.5 m), where 1 deg had let a direction 1.6 mrad off the resolved one pass in
# silence at ten times a tracker's noise (review r222)
GRAVITY_CHANGE_DEG = 0.01


def gravity_change_deg(identified: Sequence[float] | np.ndarray | None,
                       direction: Sequence[float] | np.ndarray) -> float | None:
    """The angle (deg) between a gravity ``direction`` at use (base frame) and the
    ``identified`` one the compliances were identified with (a record's ``gravity``, a
    calibration's setup), when it exceeds GRAVITY_CHANGE_DEG; None otherwise or when none
    is known."""
    if identified is None:
        return None
    given, known = (np.asarray(v, dtype=float) for v in (direction, identified))
    cosine = (given / np.linalg.norm(given)) @ (known / np.linalg.norm(known))
    angle = float(np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))))
    return angle if angle > GRAVITY_CHANGE_DEG else None
