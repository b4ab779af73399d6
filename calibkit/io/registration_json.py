"""The registration file written by ``calibkit register`` and read by ``--registration``."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.arguments import instance, number
from calibkit.dynamics.setup import tilt_rad
from calibkit.errors import InputError
from calibkit.geometry import rot
from calibkit.io.atomic import write_text_atomic
from calibkit.io.columns import MAX_DISTANCE_M
from calibkit.io.json_files import json_text, read_json
from calibkit.model.base_fold import BASE_NAMES, base_parameters
from calibkit.registration import DEFAULT_WARN_MM, Registration
from calibkit.units import m_to_mm, mm_to_m


def registration_document(registration: Registration, warn_mm: float) -> dict:
    """The content of a registration JSON: robot_T_tracker (rotation, translation in mm, quaternion
    wxyz), tracker_T_robot (with roll-pitch-yaw in rad), the base offset, each point's residual
    (mm), the RMS (mm), the frame's covariance (:func:`covariance_block`, null if not known)
    and the points whose residual is longer than ``warn_mm``."""
    transform = registration.robot_T_tracker
    inverse = transform.inverse()
    quaternion = pin.Quaternion(transform.rotation)
    residuals_mm = m_to_mm(registration.residuals)
    down = level_tracker_gravity_base(transform)
    return {
        "robot_T_tracker": {
            "rotation": transform.rotation.tolist(),
            "translation_mm": (transform.translation * 1e3).tolist(),
            "quaternion_wxyz": [quaternion.w, quaternion.x, quaternion.y, quaternion.z],
        },
        "tracker_T_robot": {
            "rotation": inverse.rotation.tolist(),
            "translation_mm": (inverse.translation * 1e3).tolist(),
            "rpy_rad": pin.rpy.matrixToRpy(inverse.rotation).tolist(),
        },
        "base_offset": _base_offset(inverse),
        # a levelled tracker's z is vertical: its (0, 0, -1) in the robot's base frame, the
        # `--gravity` of a compliance calibration when the base is not level (review r219b)
        "gravity_direction_base_if_tracker_level": down.tolist(),
        "base_tilt_from_level_tracker_mrad": 1e3 * tilt_rad(down),
        "points": [{"point": name, "residual_mm": r.tolist(),
                    "residual_norm_mm": float(np.linalg.norm(r))}
                   for name, r in zip(registration.point_names, residuals_mm)],
        "rms_mm": m_to_mm(registration.rms_m),
        # how well the points' layout fixes the rotation (calibkit.registration.layout_warning)
        "rotation_std_mrad": None if registration.rotation_std_rad is None
        else 1e3 * registration.rotation_std_rad,
        # the point noise the uncertainty rests on: the residuals', or the stated one where
        # larger (register --sigma-pos)
        "point_noise_mm": m_to_mm(registration.noise_m),
        "stated_sigma_mm": None if registration.stated_noise_m is None
        else m_to_mm(registration.stated_noise_m),
        "robot_T_tracker_covariance": None if registration.covariance is None
        else covariance_block(registration.covariance),
        "warn_mm": warn_mm,
        "warnings": [name for name, _ in registration.points_off_mm(warn_mm)],
    }


def level_tracker_gravity_base(robot_T_tracker: pin.SE3) -> np.ndarray:
    """Gravity's direction in the robot's base frame when the tracker's z axis is vertical
    (a levelled tracker): its (0, 0, -1) turned into the robot frame."""
    return robot_T_tracker.rotation @ np.array([0.0, 0.0, -1.0])




def write_registration(path: str | Path, registration: Registration,
                       warn_mm: float = DEFAULT_WARN_MM,
                       protected: Iterable[str | Path | None] = (), *,
                       option: str = "path") -> dict:
    """Write ``registration`` (:func:`calibkit.registration.register`'s result) as the
    registration JSON that ``calibkit register`` writes and :func:`read_registration` (and
    ``--registration``) reads, whole or not at all; returns its content
    (:func:`registration_document`). Points whose residual is longer than ``warn_mm`` (mm)
    are listed in its ``warnings``; none of the ``protected`` files may be replaced.
    ``option``: the name of the path in errors."""
    instance("registration", registration, Registration, "a Registration (ck.register)")
    document = registration_document(registration, number("warn_mm", warn_mm, 0.0, unit="mm"))
    write_text_atomic(path, json_text(document), option, protected)  # the path checked there
    return document


def _base_offset(tracker_T_robot: pin.SE3) -> dict:
    """The frame as the robot's base parameters (mm, rad) and as --set options, for data left
    in the tracker frame."""
    values = base_parameters(tracker_T_robot)
    named = {name: float(m_to_mm(v) if k < 3 else v) for k, (name, v) in
             enumerate(zip(BASE_NAMES, values))}
    return {**named, "set": [f"{name}={value!r}" for name, value in named.items()]}


# the key of the frame's 6x6 covariance in a registration JSON (and parameters.json's
# registration block), and how its delta is defined
COVARIANCE_KEY = "robot_T_tracker_covariance"
DELTA = ("robot_T_tracker perturbed on the left, exp(delta) robot_T_tracker, delta = (dx, dy, "
         "dz, rx, ry, rz) in the robot frame")
_UNITS = ("mm", "mm", "mm", "mrad", "mrad", "mrad")
_SCALE = np.array([1e3, 1e3, 1e3, 1e3, 1e3, 1e3])  # SI (m, rad) to the file's (mm, mrad)


def covariance_block(covariance: np.ndarray) -> dict:
    """A 6x6 registration covariance (m, rad) as a file records it: ``delta`` (what it is
    the covariance of), ``units`` of delta's entries, ``matrix`` (entry i, j in units i
    times units j: mm^2, mm mrad, mrad^2)."""
    matrix = np.asarray(covariance, dtype=float) * np.outer(_SCALE, _SCALE)
    return {"delta": DELTA, "units": list(_UNITS), "matrix": matrix.tolist()}


def covariance_of_block(block: object, key: str, source: str) -> np.ndarray:
    """:func:`covariance_block`'s inverse (SI); an InputError naming ``key`` of ``source``
    unless a 6x6 finite symmetric positive semi-definite matrix in mm and mrad."""
    expected = (f"{key} should be an object with 'units' {list(_UNITS)} and 'matrix' (6 x 6 "
                "numbers, symmetric, positive semi-definite)")
    try:
        if not isinstance(block, dict) or block.get("units") != list(_UNITS):
            raise ValueError
        matrix = _numbers(block["matrix"], (6, 6))
    except (KeyError, TypeError, ValueError, OverflowError):
        raise InputError(expected, file=source) from None
    if not np.all(np.isfinite(matrix)):
        raise InputError(f"{expected}: it has NaN or infinite entries", file=source)
    scale = max(float(np.max(np.abs(matrix))), np.finfo(float).tiny)
    unit = matrix / scale
    if not np.allclose(unit, unit.T, atol=1e-9):
        raise InputError(f"{expected}: it is not symmetric", file=source)
    if np.min(np.linalg.eigvalsh((unit + unit.T) / 2)) < -1e-9:
        raise InputError(f"{expected}: it has a negative eigenvalue (no covariance)",
                         file=source)
    largest = float(np.sqrt(np.max(np.diag(matrix))))
    if largest > MAX_REGISTRATION_STD:
        raise InputError(f"{key} states a standard error of {largest:.3g} (mm or mrad), more "
                         f"than {MAX_REGISTRATION_STD:g}: no registration is that loose (an "
                         "edited file, or variances in other units?)", file=source)
    return (matrix + matrix.T) / 2 / np.outer(_SCALE, _SCALE)


# the largest standard error (mm, mrad) a registration's covariance may state: a frame a
# metre or a radian uncertain registers nothing
MAX_REGISTRATION_STD = 1000.0


def read_registration_covariance(path: str | Path) -> np.ndarray | None:
    """The frame's 6x6 covariance (m, rad; :func:`calibkit.registration.fit_covariance`'s
    delta) from a registration JSON's ``robot_T_tracker_covariance``; None for a file
    without it (written before calibkit 0.2.15, or by hand)."""
    document = read_json(path)
    if not isinstance(document, dict) or "robot_T_tracker" not in document:
        raise InputError("not a calibkit registration file (no robot_T_tracker): the "
                         "registration JSON that calibkit register writes", file=str(path))
    block = document.get(COVARIANCE_KEY)
    return None if block is None else covariance_of_block(block, COVARIANCE_KEY, str(path))


def load_registration(path: str | Path) -> Registration:
    """A registration JSON as ``--registration`` reads it, for ``identify`` and
    ``calibrate``: robot_T_tracker (m) and, where the file records it, the frame's covariance
    (:func:`read_registration_covariance`), which a calibration adds to its predicted
    standard errors; no points (the file's residuals are the registration's report, not
    what a calibration uses). :func:`read_registration` gives the frame alone, without the
    covariance (a calibration given that frame predicts standard errors without the
    registration's share: 2.9 times too small on the IRB 6600 example, review r221b)."""
    frame = read_registration(path)
    return Registration(frame, (), np.zeros((0, 3)),
                        covariance=read_registration_covariance(path))


def read_registration(path: str | Path) -> pin.SE3:
    """robot_T_tracker (m) from a registration JSON: the frame alone (for a calibration,
    :func:`load_registration` carries the file's covariance too)."""
    document = read_json(path)
    expected = "expected robot_T_tracker.rotation (3x3) and .translation_mm (3 numbers)"
    try:
        block = document["robot_T_tracker"]
        rotation = _numbers(block["rotation"], (3, 3))
        translation = mm_to_m(_numbers(block["translation_mm"], (3,)))
    except (KeyError, TypeError, ValueError, OverflowError):
        raise InputError(f"not a calibkit registration file; {expected}",
                         file=str(path)) from None
    if np.abs(translation).max() > MAX_DISTANCE_M:
        raise InputError(f"robot_T_tracker.translation_mm puts the tracker "
                         f"{np.abs(translation).max():.3g} m from the robot along an axis, "
                         f"more than {MAX_DISTANCE_M:g} m: not a measurement set-up "
                         "(a unit mistake?)", file=str(path))
    if not np.allclose(rotation @ rotation.T, np.eye(3), atol=1e-9):
        raise InputError("robot_T_tracker.rotation is not orthonormal (R R^T != I)",
                         file=str(path))
    if np.linalg.det(rotation) < 0:
        raise InputError("robot_T_tracker.rotation is a reflection (det = -1), not a rotation",
                         file=str(path))
    transform = pin.SE3(rotation, translation)
    _check_agreeing_copies(document, transform, str(path))
    return transform


# the copies a registration file carries beside robot_T_tracker's rotation and translation
# (which calibkit reads) agree with them to this (rad, m); an edited copy would be ignored
COPY_TOLERANCE = 1e-6


def _check_agreeing_copies(document: dict, transform: pin.SE3, source: str) -> None:
    """An InputError when robot_T_tracker.quaternion_wxyz, tracker_T_robot (rotation,
    translation_mm) or base_offset (tracker_T_robot as base_x..base_rz, and its --set
    options), where present, describe another frame than ``transform``."""
    copies = []
    block = document["robot_T_tracker"]
    if "quaternion_wxyz" in block:
        try:
            w, x, y, z = _numbers(block["quaternion_wxyz"], (4,))
            quaternion = pin.Quaternion(w, x, y, z)
            norm = quaternion.norm()
            if not np.isfinite(norm) or norm == 0.0:
                raise ValueError
            quaternion.normalize()
        except (TypeError, ValueError, OverflowError):
            raise InputError("robot_T_tracker.quaternion_wxyz is not 4 numbers of a rotation",
                             file=source) from None
        copies.append(("robot_T_tracker.quaternion_wxyz",
                       pin.SE3(quaternion.toRotationMatrix(), transform.translation), transform))
    if isinstance(document.get("tracker_T_robot"), dict):
        inverse = document["tracker_T_robot"]
        try:
            copies.append(("tracker_T_robot", pin.SE3(
                _numbers(inverse["rotation"], (3, 3)),
                mm_to_m(_numbers(inverse["translation_mm"], (3,)))), transform.inverse()))
        except (KeyError, TypeError, ValueError, OverflowError):
            raise InputError("tracker_T_robot needs .rotation (3x3) and .translation_mm (3 "
                             "numbers), the inverse of robot_T_tracker", file=source) from None
    if isinstance(document.get("base_offset"), dict):
        copies.append(("base_offset", _base_offset_frame(document["base_offset"], source),
                       transform.inverse()))
    for name, copy, expected in copies:
        difference = pin.log6(expected.actInv(copy))
        if not (np.abs(difference.angular).max() <= COPY_TOLERANCE
                and np.abs(difference.linear).max() <= COPY_TOLERANCE):
            raise InputError(f"{name} describes another frame than robot_T_tracker's rotation "
                             "and translation_mm (which calibkit reads): edit both, or remove "
                             "the copy", file=source)


def _base_offset_frame(block: dict, source: str) -> pin.SE3:
    """The frame Trans(x, y, z) Rot(x, rx) Rot(y, ry) Rot(z, rz) of a registration file's
    ``base_offset`` (base_x..base_z mm, base_rx..base_rz rad: tracker_T_robot as the base
    parameters, :func:`_base_offset`), whose ``set`` options, where present, must give the
    same values (an edited copy had been accepted in silence, and its --set options would
    place the base elsewhere); an InputError otherwise."""
    expected = ("base_offset needs base_x, base_y, base_z (mm) and base_rx, base_ry, base_rz "
                "(rad), tracker_T_robot as the robot's base parameters")
    try:
        values = _numbers([block[name] for name in BASE_NAMES], (6,))
    except (KeyError, TypeError, ValueError, OverflowError):
        raise InputError(expected, file=source) from None
    options = block.get("set")
    if options is not None:
        given = {}
        for option in options if isinstance(options, list) else [options]:
            name, _, text = str(option).partition("=")
            try:
                given[name.strip()] = float(text)
            except ValueError:
                given[name.strip()] = float("nan")
        for name, value in zip(BASE_NAMES, values):
            if name not in given or not abs(given[name] - value) <= COPY_TOLERANCE * max(
                    1.0, abs(value)):
                raise InputError(f"base_offset.set gives {name}={given.get(name, 'nothing')}, "
                                 f"but base_offset.{name} is {float(value)!r}: edit both, or "
                                 "remove the copy", file=source)
    x, y, z = mm_to_m(values[:3])
    frame = pin.SE3(np.eye(3), np.array([x, y, z]))
    for axis, angle in enumerate(values[3:]):
        frame = frame * rot(axis, float(angle))
    return frame


def _numbers(value, shape: tuple[int, ...]) -> np.ndarray:
    """``value`` as a float array of ``shape`` whose entries are JSON numbers (not booleans,
    not strings); a ValueError otherwise."""
    array = np.array(value, dtype=object)
    if array.shape != shape or not all(isinstance(v, int | float) and not isinstance(v, bool)
                                       for v in array.ravel()):
        raise ValueError(f"expected numbers of shape {shape}")
    return array.astype(float)
