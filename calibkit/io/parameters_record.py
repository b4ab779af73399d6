"""What the parameters.json beside a parameters.csv records of the compliances' calibration:
the payload mass and the gravity direction they were identified with (``identify`` writes it,
:mod:`calibkit.io.parameter_export`). A file without it, or not calibkit's, records nothing."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def _identified_with(parameters_path: str | Path | None) -> dict:
    if parameters_path is None:
        return {}
    try:
        document = json.loads(Path(parameters_path).with_name("parameters.json").read_text(
            encoding="utf-8"))
        record = document["compliance"]["identified_with"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return record if isinstance(record, dict) else {}


def recorded_payload_kg(parameters_path: str | Path | None) -> float | None:
    """The payload mass (kg, > 0) the compliances of a parameters file were identified with;
    None where none is recorded."""
    mass = _identified_with(parameters_path).get("payload_mass_kg")
    return float(mass) if isinstance(mass, (int, float)) and mass > 0 else None


def recorded_gravity(parameters_path: str | Path | None) -> np.ndarray | None:
    """The unit gravity direction (base frame) the compliances of a parameters file were
    identified with; None where none is recorded."""
    try:
        direction = np.array(_identified_with(parameters_path)["gravity_direction_base"],
                             dtype=float)
    except (KeyError, TypeError, ValueError):
        return None
    norm = float(np.linalg.norm(direction)) if direction.shape == (3,) else 0.0
    return direction / norm if np.isfinite(norm) and norm > 0 else None
