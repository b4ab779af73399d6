"""Pose and position errors of a model against measurements, and their RMS in the units of
the reports (mm, mrad): the ``rms_*`` blocks of summary.json and Tables 5.6 / 6.5."""

from __future__ import annotations

import numpy as np

from calibkit.identification.problem import CalibrationProblem, orientation_errors
from calibkit.measurements import MeasurementKind
from calibkit.units import m_to_mm, rad_to_mrad

# The rows of Tables 5.6 and 6.5: summary key and the thesis's label.
RMS_ROWS = (("px_mm", "dPx (mm)"), ("py_mm", "dPy (mm)"), ("pz_mm", "dPz (mm)"),
            ("ox_mrad", "dgx (mrad)"), ("oy_mrad", "dgy (mrad)"), ("oz_mrad", "dgz (mrad)"),
            ("position_mm", "|dP| (mm)"))


def pose_errors(problem: CalibrationProblem, values: np.ndarray):
    """Position errors (n, K, 3) in m and orientation errors (n, 3) in rad (None for
    position data), measured minus computed; NaN for a marker not seen."""
    prediction = problem.predict(values)
    m = problem.measurements
    position_error = m.positions - prediction.positions
    orientation = None
    if m.kind is MeasurementKind.POSE:
        orientation = orientation_errors(m.pose_rotations(), prediction.rotations)
    return position_error, orientation


def rms_report(problem: CalibrationProblem, values: np.ndarray) -> dict[str, float]:
    """RMS of each position component and of the position norm (mm, over all markers) and of
    each component of u*alpha (mrad)."""
    position_error, orientation = pose_errors(problem, values)
    flat = m_to_mm(position_error[problem.measurements.seen_mask()])  # the points seen
    report = {f"p{axis}_mm": float(np.sqrt(np.mean(flat[:, i] ** 2)))
              for i, axis in enumerate("xyz")}
    if orientation is not None:
        report.update({f"o{axis}_mrad": float(np.sqrt(np.mean(rad_to_mrad(orientation[:, i]) ** 2)))
                       for i, axis in enumerate("xyz")})
    report["position_mm"] = float(np.sqrt(np.mean(np.sum(flat ** 2, axis=1))))
    return report


def rms_per_marker(problem: CalibrationProblem, values: np.ndarray) -> dict[str, float]:
    """RMS of the position error norm of each marker (mm), keyed ``marker{k}``; for pose data
    the single key ``frame``."""
    position_error, orientation = pose_errors(problem, values)
    norms = m_to_mm(np.linalg.norm(position_error, axis=2))  # (n, K), NaN: not seen
    if orientation is not None:
        return {"frame": float(np.sqrt(np.mean(norms[:, 0] ** 2)))}
    seen = problem.measurements.seen_mask()  # a marker no pose saw has no entry
    return {f"marker{k}": float(np.sqrt(np.mean(norms[seen[:, i], i] ** 2)))
            for i, k in enumerate(problem.measurements.marker_ids) if seen[:, i].any()}
