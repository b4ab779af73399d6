"""Held-out poses that miss by far more than the fit's own residuals: blunders in the
validation data, which would otherwise pass as a worse calibration.

A held-out pose's weighted residual rows (r / sigma) at the calibrated values, squared and
summed, divided by the training fit's variance factor s^2 = SSQ / (equations - parameters),
follow about a chi-square with the pose's row count (a little more: the estimate's own
error). A pose beyond the chi-square quantile of ``FALSE_ALARM`` / n (n held-out poses: a
false alarm in one set of 10^6) is flagged."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.stats

from calibkit.identification.identify import IdentificationResult, position_rms_m
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementSet
from calibkit.units import m_to_mm

FALSE_ALARM = 1e-6
# a training residual below this variance factor (noise-free data) sets no scale
MIN_VARIANCE_FACTOR = 1e-6


@dataclass(frozen=True)
class ValidationOutliers:
    """The flagged held-out poses (their file lines) and the validation position RMS (mm)
    with and without them."""

    lines: tuple[int, ...]
    rms_mm: float
    rms_without_mm: float
    source: str

    @property
    def warning(self) -> str | None:
        """One line naming the poses, None if there are none."""
        if not self.lines:
            return None
        shown = ", ".join(str(line) for line in self.lines[:10]) + \
            (", ..." if len(self.lines) > 10 else "")
        several = len(self.lines) > 1
        return (f"{self.source}: the held-out {'poses on lines' if several else 'pose on line'} "
                f"{shown} {'miss' if several else 'misses'} by far more than the fit's "
                f"residuals (p < {FALSE_ALARM:g}): {'outliers' if several else 'an outlier'}? "
                f"The validation RMS is {self.rms_mm:.4g} mm with "
                f"{'them' if several else 'it'} and {self.rms_without_mm:.4g} mm without")

    def summary(self) -> dict:
        """summary.json's ``validation_outliers``."""
        return {"lines": list(self.lines), "rms_position_mm": self.rms_mm,
                "rms_position_without_mm": self.rms_without_mm, "false_alarm": FALSE_ALARM}


def validation_outliers(space: ParameterSpace, result: IdentificationResult,
                        values: np.ndarray, data: MeasurementSet) -> ValidationOutliers | None:
    """The held-out poses of ``data`` (robot frame) that the fit ``result`` (at ``values``,
    the space's full vector) cannot explain; None with fewer than 3 poses or no residual
    scale."""
    if len(data) < 3 or result.equations <= len(result.free):
        return None
    factor = result.ssq_history[-1] / (result.equations - len(result.free))
    if not factor > MIN_VARIANCE_FACTOR:
        return None
    problem = CalibrationProblem(space, data)
    residual, _ = problem.weighted(values)
    per_pose = np.sum(residual.reshape(len(data), -1) ** 2, axis=1) / factor
    limit = scipy.stats.chi2.isf(FALSE_ALARM / len(data), data.rows_per_pose)
    flagged = np.flatnonzero(per_pose > limit)
    kept = np.setdiff1d(np.arange(len(data)), flagged)
    rows = residual.reshape(len(data), -1)
    without = m_to_mm(position_rms_m(data.subset(kept), rows[kept].ravel())) if len(kept) \
        else float("nan")
    return ValidationOutliers(tuple(int(data.line_numbers[i]) for i in flagged),
                              m_to_mm(position_rms_m(data, residual)), without, data.source)
