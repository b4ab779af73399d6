"""Held-out poses that miss by far more than the fit predicts: blunders in the validation
data, which would otherwise pass as a worse calibration.

A held-out pose's weighted residual r_i (rows / sigma) at the calibrated values has the
covariance s^2 (I + J_i C J_i^T): the noise, and the estimate's own error through the
pose's weighted Jacobian J_i (C: the fit's covariance over its variance factor, s^2 = SSQ /
(equations - parameters) the training residual's). r_i^T (I + J_i C J_i^T)^-1 r_i / (s^2 k)
over the pose's k rows then follows an F(k, equations - parameters) distribution; a pose
beyond its quantile of ``FALSE_ALARM`` / n (n held-out poses: a false alarm in one data set
of 10^6) is flagged. An over-fitted model (few redundant equations) widens both.

When more than OUTLIER_SHARE_MAX of the held-out poses are flagged, they are no outliers: the
calibration does not generalise to them (an error the model cannot represent, training data
unlike them), and the warning says so instead of giving the RMS without them."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.special

from calibkit.identification.identify import IdentificationResult, position_rms_m
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementSet
from calibkit.units import m_to_mm

FALSE_ALARM = 1e-6
# a training residual below this variance factor (noise-free data) sets no scale
MIN_VARIANCE_FACTOR = 1e-6
# Flagged held-out poses beyond this share of them are not called outliers. Their count is
# no test statistic: at its level the test flags no pose by chance (one false alarm in 10^6
# data sets), so what it flags is real, and the question is what. Blunders (a mistyped or
# pasted row, a reflector lost) are the odd pose, a few percent of a file; an error the
# calibration leaves (one the model cannot represent, training data unlike the held-out
# poses) shows wherever it is large: 48 of 100 held-out poses under a 0.2 % gear-ratio error
# (review r218 F2). Past a quarter, the RMS "without them" would be that of the poses the
# error happens to spare. One flagged pose is always taken for an outlier (of 3 held-out
# poses, a third).
OUTLIER_SHARE_MAX = 0.25


@dataclass(frozen=True)
class ValidationOutliers:
    """The flagged held-out poses (their file lines) among the ``poses`` tested, and the
    validation position RMS (mm) with and without them."""

    lines: tuple[int, ...]
    rms_mm: float
    # None when every held-out pose is flagged or more than OUTLIER_SHARE_MAX of them
    rms_without_mm: float | None
    source: str
    poses: int
    # what else than the training data or the model the poses' miss may be (a compliance
    # model's: the held-out poses carried another payload), said after them; None: nothing
    other_cause: str | None = None

    @property
    def generalises(self) -> bool:
        """Whether the flagged poses (if any) are few enough to be outliers: at most
        OUTLIER_SHARE_MAX of the held-out poses, or one."""
        return len(self.lines) <= max(1.0, OUTLIER_SHARE_MAX * self.poses)

    @property
    def warning(self) -> str | None:
        """One line naming the poses, None if there are none."""
        if not self.lines:
            return None
        shown = ", ".join(str(line) for line in self.lines[:10]) + \
            (", ..." if len(self.lines) > 10 else "")
        if not self.generalises:
            return (f"{self.source}: the calibration does not generalise to {len(self.lines)} "
                    f"of the {self.poses} held-out poses (lines {shown}): they miss by far "
                    f"more than the fit's residuals (p < {FALSE_ALARM:g}), too many to be "
                    "outliers: the training data or the model are the likely problem (an "
                    "error the model cannot represent, which the identification's warnings "
                    f"may name){'' if self.other_cause is None else '; ' + self.other_cause}"
                    f". The validation RMS is {self.rms_mm:.4g} mm")
        several = len(self.lines) > 1
        return (f"{self.source}: the held-out {'poses on lines' if several else 'pose on line'} "
                f"{shown} {'miss' if several else 'misses'} by far more than the fit's "
                f"residuals (p < {FALSE_ALARM:g}): {'outliers' if several else 'an outlier'}? "
                f"The validation RMS is {self.rms_mm:.4g} mm with "
                f"{'them' if several else 'it'}"
                + ("" if self.rms_without_mm is None else
                   f" and {self.rms_without_mm:.4g} mm without"))

    def summary(self) -> dict:
        """summary.json's ``validation_outliers``."""
        return {"lines": list(self.lines), "rms_position_mm": self.rms_mm,
                "rms_position_without_mm": self.rms_without_mm, "false_alarm": FALSE_ALARM,
                "generalises": self.generalises, "outlier_share_max": OUTLIER_SHARE_MAX}


def f_quantile_above(probability: float, dfn: int, dfd: int) -> float:
    """The x with P(F(dfn, dfd) > x) = ``probability`` (scipy.stats.f.isf, through the
    incomplete beta function: P(F > x) = I_y(dfd / 2, dfn / 2), y = dfd / (dfd + dfn x);
    scipy.special, not scipy.stats, whose import costs a command 0.2 s)."""
    y = float(scipy.special.betaincinv(dfd / 2, dfn / 2, probability))
    return dfd * (1.0 - y) / (dfn * y)


def validation_outliers(space: ParameterSpace, result: IdentificationResult,
                        values: np.ndarray, data: MeasurementSet,
                        other_cause: str | None = None) -> ValidationOutliers | None:
    """The held-out poses of ``data`` that the fit ``result`` (at ``values``, in the chart
    and frame of ``space``, the fit's own, with the held-out poses' payload) cannot explain;
    None with fewer than 3 poses or no residual scale. ``other_cause``: what else their miss
    may be, for the warning when they are too many to be outliers."""
    dof = result.equations - len(result.free)
    if len(data) < 3 or dof <= 0 or not result.variance_factor > 0:
        return None
    factor = result.residual_variance  # the noise's (a robust fit's: from its median)
    if not factor > MIN_VARIANCE_FACTOR:
        return None
    data = result.fitted_data(data)  # at the sigmas the fit took (its variance components)
    problem = CalibrationProblem(space, data)
    free = np.asarray(result.free, dtype=int)
    residual, jacobian = problem.weighted(values, jacobian=True, columns=free)
    k = data.rows_per_pose
    rows = residual.reshape(len(data), k)
    blocks = jacobian.reshape(len(data), k, len(free))
    unscaled = result.covariance / result.variance_factor  # (J^T J)^-1, J weighted
    spread = np.eye(k) + np.einsum("nrc,cd,nsd->nrs", blocks, unscaled, blocks)
    statistic = np.einsum("nr,nr->n", rows, np.linalg.solve(spread, rows[..., None])[..., 0])
    seen = data.seen_rows().sum(axis=1)  # a pose's rows that hold a measurement
    statistic /= factor * seen
    limits = {int(count): f_quantile_above(FALSE_ALARM / len(data), int(count), dof)
              for count in np.unique(seen)}
    flagged = np.flatnonzero(statistic > np.array([limits[int(c)] for c in seen]))
    kept = np.setdiff1d(np.arange(len(data)), flagged)
    found = ValidationOutliers(tuple(int(data.line_numbers[i]) for i in flagged),
                               m_to_mm(position_rms_m(data, residual)), None, data.source,
                               len(data), other_cause)
    if not len(kept) or not found.generalises:
        return found
    return replace(found, rms_without_mm=m_to_mm(position_rms_m(data.subset(kept),
                                                                rows[kept].ravel())))
