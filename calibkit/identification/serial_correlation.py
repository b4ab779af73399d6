"""Serial correlation of a least-squares fit's position residuals in the file's order: an
instrument that drifts while it measures (review r223: a random walk of 0.02 mm per pose
beside 0.05 mm white noise left 1.06-2.17 times the stated RMS, no warning in 57 of 60
fits, and errors 2.4-2.8 times the standard errors), or poses measured along a path where a
model error varies smoothly, leaves consecutive poses' residuals alike, which the standard
errors (independent rows) do not know.

The statistic is the lag-1 autocorrelation of the weighted position residuals pooled over
their components, rho = sum_i <e_i, e_i+1> / sum_i |e_i|^2 (e_i: pose i's position rows over
their sigmas, each component centred over the poses). Its null distribution (independent
Gaussian noise of the stated sigmas, any scale) is that of the fit's residuals (I - H) eps,
which the fit's own leverage correlates (poses along a path share a hat matrix's
neighbours): it is drawn, NULL_DRAWS times, from the fit's Jacobian at a fixed seed, and the
p-value (1 + draws at least rho) / (1 + NULL_DRAWS) is exact for the linearised fit (a false
alarm at most SERIAL_FALSE_ALARM)."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

# the p-value below which the residuals are serially correlated, with NULL_DRAWS draws of
# the null (at most NULL_DRAWS * SERIAL_FALSE_ALARM - 1 draws may reach the fit's rho)
SERIAL_FALSE_ALARM = 1e-3
NULL_DRAWS = 1999
NULL_SEED = 20230223  # the draws are the same for the same fit
# a correlation this small is no news, however significant in a large data set: noise of
# lag-1 correlation rho inflates a mean's variance by (1 + rho) / (1 - rho), 1.5 at 0.2
MATERIAL_SERIAL_CORRELATION = 0.2
# fewer poses say nothing of an order; more rows than this are not drawn (cost)
MIN_POSES = 10
MAX_DRAWN_ROWS = 20_000
_CHUNK = 200


@dataclass(frozen=True, eq=False)
class SerialCorrelation:
    """The lag-1 autocorrelation of a fit's position residuals in the file's order
    (``lag1``), its p-value against independent noise (``p_value``, drawn when first asked:
    NULL_DRAWS draws had taken 8 of a 30-pose fit's 13 ms, #15) and the poses it is over."""

    lag1: float
    poses: int
    # what the draws need (picklable: a simulation's workers return fits): the fit's J R^-1
    # (rows, parameters), the rows holding a measurement, and the position rows' mask
    # (poses, rows per pose)
    hat_factor: np.ndarray | None = field(repr=False)
    seen: np.ndarray | None = field(repr=False)
    position_mask: np.ndarray | None = field(repr=False)

    def __getstate__(self) -> dict:
        """Pickled without the draws' arrays (a simulation's workers return 400 fits: they
        had doubled what they send), the p-value drawn first where it is material."""
        if self.material:
            _ = self.p_value
        return {**self.__dict__, "hat_factor": None, "seen": None, "position_mask": None}

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)

    @cached_property
    def p_value(self) -> float:
        """(1 + draws at least ``lag1``) / (1 + NULL_DRAWS), the draws (I - H) eps at
        NULL_SEED; NaN for one unpickled below the material correlation (not drawn)."""
        if self.hat_factor is None or self.seen is None or self.position_mask is None:
            return float("nan")
        rows, q = len(self.seen), self.hat_factor
        rng = np.random.default_rng(NULL_SEED)
        reached = 0
        for start in range(0, NULL_DRAWS, _CHUNK):
            eps = rng.standard_normal((rows, min(_CHUNK, NULL_DRAWS - start))) * \
                self.seen[:, None]
            drawn = eps - q @ (q.T @ eps)
            reached += int(np.sum(lag1_autocorrelation(
                _per_pose(drawn, self.position_mask)) >= self.lag1))
        return (1 + reached) / (1 + NULL_DRAWS)

    @property
    def material(self) -> bool:
        """Whether the lag-1 correlation reaches MATERIAL_SERIAL_CORRELATION (below it no
        p-value makes a warning)."""
        return self.lag1 >= MATERIAL_SERIAL_CORRELATION

    @property
    def correlated(self) -> bool:
        """Whether the residuals are serially correlated: a lag-1 correlation of at least
        MATERIAL_SERIAL_CORRELATION and p below SERIAL_FALSE_ALARM (drawn only then)."""
        return self.material and self.p_value < SERIAL_FALSE_ALARM

    @property
    def warning(self) -> str | None:
        """The warning of :attr:`correlated` residuals (None otherwise)."""
        if not self.correlated:
            return None
        p = f"{self.p_value:.2g}" if self.p_value > 1.0 / (NULL_DRAWS + 1) else \
            f"{1.0 / (NULL_DRAWS + 1):.2g}"
        below = "<" if self.p_value <= 1.0 / (NULL_DRAWS + 1) else "="
        return (f"consecutive poses of the file leave alike position residuals (lag-1 "
                f"autocorrelation {self.lag1:.3g} over {self.poses} poses in file order, p "
                f"{below} {p} for independent noise): the instrument drifted while it "
                "measured, or the poses follow a path along which a model error varies "
                "smoothly; the standard errors take the errors as independent, so they are "
                "too small; re-measure a reference pose periodically (drift), or measure the "
                "poses in a shuffled order")

    def summary(self) -> dict:
        """The ``serial_correlation`` entry of summary.json's ``model_error`` (``p_value``
        null below the material correlation, where it is not drawn)."""
        return {"lag1_autocorrelation": self.lag1,
                "p_value": self.p_value if self.material else None,
                "poses": self.poses, "correlated": self.correlated,
                "means": "lag-1 autocorrelation of the weighted position residuals in the "
                         "file's order, pooled over their components; p-value against "
                         f"independent noise from {NULL_DRAWS} draws of the fit's residuals "
                         f"(null: not drawn, the correlation below "
                         f"{MATERIAL_SERIAL_CORRELATION:g})"}


def lag1_autocorrelation(per_pose: np.ndarray) -> np.ndarray:
    """sum_i <e_i, e_i+1> / sum_i |e_i|^2 of residuals ``per_pose`` (poses, components) or
    of each draw of (poses, components, draws), each component centred over the poses: a
    model error whose mean over the poses is not zero (a base shift the model lacks) makes
    consecutive residuals alike in any order, which is no order's (review r223b: three UR10
    fits, 60 poses in random order, warned in every shuffle, 0.27-0.52 uncentred, -0.10 to
    0.06 centred)."""
    centred = per_pose - per_pose.mean(axis=0, keepdims=True)
    numerator = np.sum(centred[1:] * centred[:-1], axis=(0, 1))
    denominator = np.sum(centred ** 2, axis=(0, 1))
    return numerator / np.maximum(denominator, 1e-300)


def serial_correlation(weighted_residual: np.ndarray, position: np.ndarray, poses: int,
                       q: np.ndarray, seen: np.ndarray) -> SerialCorrelation | None:
    """The :class:`SerialCorrelation` of a least-squares fit: ``weighted_residual`` (rows),
    ``position`` the mask of its position rows that hold a measurement, ``poses`` (each
    rows / poses consecutive rows), ``q`` the fit's J R^-1 (rows, parameters: the hat
    matrix is q q^T) and ``seen`` the rows that hold a measurement. None for fewer than
    MIN_POSES poses or more than MAX_DRAWN_ROWS rows."""
    rows = len(weighted_residual)
    if poses < MIN_POSES or rows > MAX_DRAWN_ROWS or rows % poses:
        return None
    mask = position.reshape(poses, -1)
    observed = float(lag1_autocorrelation(_per_pose(weighted_residual, mask)))
    return SerialCorrelation(observed, poses, q, np.asarray(seen), mask)


def _per_pose(r: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Rows ``r`` (rows, ...) as (poses, position columns, ...), the rows ``mask`` (poses,
    rows per pose) leaves out zero and the columns no pose measures dropped."""
    poses, per = mask.shape
    shaped = r.reshape(poses, per, *r.shape[1:]) * mask.reshape(poses, per,
                                                                *([1] * (r.ndim - 1)))
    return shaped[:, np.flatnonzero(mask.any(axis=0))]
