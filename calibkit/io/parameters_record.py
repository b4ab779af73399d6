"""What the parameters.json beside a parameters.csv records of its calibration: the payload
mass and the gravity direction the compliances were identified with, and whether base_* place
the measurement frame or joint 1 (``identify`` writes it, :mod:`calibkit.io.parameter_export`).
A file without it, or not calibkit's, records nothing."""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True, eq=False)
class CalibrationRecord:
    """``payload_kg``: the payload mass (kg, > 0) the compliances were identified with;
    ``gravity``: the unit gravity direction (base frame); ``base_identified``: base_* place the
    measurement frame the fit found (False: joint 1 on the base link, the base was given);
    each None where none is recorded."""

    payload_kg: float | None = None
    gravity: np.ndarray | None = None
    base_identified: bool | None = None


def read_record(parameters_path: str | Path | None) -> CalibrationRecord:
    """The record of the parameters.json beside ``parameters_path`` (empty without one)."""
    if parameters_path is None:
        return CalibrationRecord()
    try:
        document = json.loads(Path(parameters_path).with_name("parameters.json").read_text(
            encoding="utf-8"))
    except (OSError, ValueError):
        return CalibrationRecord()
    if not isinstance(document, dict):
        return CalibrationRecord()
    base = {"identified": True, "given": False}.get(str(document.get("base_frame")))
    compliance = document.get("compliance")
    record = compliance.get("identified_with") if isinstance(compliance, dict) else None
    if not isinstance(record, dict):
        return CalibrationRecord(base_identified=base)
    return CalibrationRecord(_payload_kg(record.get("payload_mass_kg")),
                             _unit_direction(record.get("gravity_direction_base")), base)


def _payload_kg(mass: object) -> float | None:
    return float(mass) if isinstance(mass, (int, float)) and mass > 0 else None


def _unit_direction(value: object) -> np.ndarray | None:
    try:
        direction = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    norm = float(np.linalg.norm(direction)) if direction.shape == (3,) else 0.0
    return direction / norm if np.isfinite(norm) and norm > 0 else None


# gravity at use farther than this from the direction the compliances were identified with
# is warned of (a robot stays on its mount)
GRAVITY_CHANGE_DEG = 1.0


def gravity_change_deg(record: CalibrationRecord, direction: Sequence[float] | np.ndarray
                       ) -> float | None:
    """The angle (deg) between a gravity ``direction`` at use (base frame) and the one the
    compliances were identified with, when it exceeds GRAVITY_CHANGE_DEG; None otherwise or
    when none is recorded."""
    if record.gravity is None:
        return None
    given = np.asarray(direction, dtype=float)
    given = given / np.linalg.norm(given)
    angle = float(np.degrees(np.arccos(np.clip(given @ record.gravity, -1.0, 1.0))))
    return angle if angle > GRAVITY_CHANGE_DEG else None
