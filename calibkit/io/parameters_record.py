"""What the parameters.json beside a parameters.csv records of the compliances' calibration:
the payload mass and the gravity direction they were identified with (``identify`` writes it,
:mod:`calibkit.io.parameter_export`). A file without it, or not calibkit's, records nothing."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True, eq=False)
class CalibrationRecord:
    """``payload_kg``: the payload mass (kg, > 0) the compliances were identified with;
    ``gravity``: the unit gravity direction (base frame); each None where none is recorded."""

    payload_kg: float | None = None
    gravity: np.ndarray | None = None


def read_record(parameters_path: str | Path | None) -> CalibrationRecord:
    """The record of the parameters.json beside ``parameters_path`` (empty without one)."""
    if parameters_path is None:
        return CalibrationRecord()
    try:
        document = json.loads(Path(parameters_path).with_name("parameters.json").read_text(
            encoding="utf-8"))
        record = document["compliance"]["identified_with"]
    except (OSError, ValueError, KeyError, TypeError):
        return CalibrationRecord()
    if not isinstance(record, dict):
        return CalibrationRecord()
    return CalibrationRecord(_payload_kg(record.get("payload_mass_kg")),
                             _unit_direction(record.get("gravity_direction_base")))


def _payload_kg(mass: object) -> float | None:
    return float(mass) if isinstance(mass, (int, float)) and mass > 0 else None


def _unit_direction(value: object) -> np.ndarray | None:
    try:
        direction = np.array(value, dtype=float)
    except (TypeError, ValueError):
        return None
    norm = float(np.linalg.norm(direction)) if direction.shape == (3,) else 0.0
    return direction / norm if np.isfinite(norm) and norm > 0 else None
