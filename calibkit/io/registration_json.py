"""The registration file written by ``calibkit register`` and read by ``--registration``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.errors import InputError
from calibkit.model.base_fold import BASE_NAMES, base_parameters
from calibkit.registration import Registration


def registration_document(registration: Registration, warn_mm: float) -> dict:
    transform = registration.robot_T_tracker
    inverse = transform.inverse()
    quaternion = pin.Quaternion(transform.rotation)
    residuals_mm = registration.residuals * 1e3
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
        "points": [{"point": name, "residual_mm": r.tolist(),
                    "residual_norm_mm": float(np.linalg.norm(r))}
                   for name, r in zip(registration.point_names, residuals_mm)],
        "rms_mm": registration.rms_m * 1e3,
        "warn_mm": warn_mm,
        "warnings": [name for name, r in zip(registration.point_names, residuals_mm)
                     if np.linalg.norm(r) > warn_mm],
    }


def _base_offset(tracker_T_robot: pin.SE3) -> dict:
    """The frame as the robot's base parameters (mm, rad) and as --set options, for data left
    in the tracker frame."""
    values = base_parameters(tracker_T_robot)
    named = {name: float(v * 1e3 if k < 3 else v) for k, (name, v) in
             enumerate(zip(BASE_NAMES, values))}
    return {**named, "set": [f"{name}={value!r}" for name, value in named.items()]}


def read_registration(path: str | Path) -> pin.SE3:
    """robot_T_tracker (m) from a registration JSON."""
    path = Path(path)
    try:
        document = json.loads(path.read_text())
        block = document["robot_T_tracker"]
        rotation = np.array(block["rotation"], dtype=float)
        translation = np.array(block["translation_mm"], dtype=float) / 1e3
    except FileNotFoundError:
        raise InputError("registration file not found", file=str(path)) from None
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"not a calibkit registration file ({exc.__class__.__name__}: {exc}); "
                         "expected robot_T_tracker.rotation and .translation_mm",
                         file=str(path)) from None
    if rotation.shape != (3, 3) or translation.shape != (3,) or not np.allclose(
            rotation @ rotation.T, np.eye(3), atol=1e-9):
        raise InputError("robot_T_tracker.rotation must be a 3x3 rotation matrix and "
                         "translation_mm three numbers", file=str(path))
    return pin.SE3(rotation, translation)
