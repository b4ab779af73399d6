"""The covariance of a robust fit whose loss resisted some rows (outliers): Huber's sandwich
A^-1 B A^-1 with A = J^T diag(psi') J and B = J^T diag(psi^2) J, the resisted rows with
their own psi and psi' (which no Gaussian row has), the others with the Gaussian
expectations of the scalar form (:func:`robust_variances`), to which it reduces when no row
is resisted.

The scalar form (J^T J)^-1 E[psi^2] / E[psi']^2 counts a resisted row as a full equation:
with 2 mm blunders on 20 % of 30 IRB 6600 poses (huber) the held-out tool positions erred
1.61 times their predicted standard deviation (5 %: 1.12); this form gives 1.06 (5 %: 0.98;
none: 0.98 as before)."""

from __future__ import annotations

import numpy as np

from calibkit.identification.solvers import SolverSettings, robust_gaussian_moments, robust_psi

# a row whose studentized residual (at the noise the blunders are judged against) exceeds
# this was resisted, not fitted: a Gaussian row passes it with probability 6e-5
RESISTED_ROW_SIGMAS = 4.0
# A (the psi'-weighted normal matrix) past this condition number is singular
SINGULAR_CONDITION = 1e14


def resisted_rows(weighted_residual: np.ndarray, leverage: np.ndarray,
                  noise: np.ndarray, seen: np.ndarray) -> np.ndarray:
    """Mask of the measured rows whose |r_i| / sqrt(noise_i (1 - h_ii)) exceeds
    :data:`RESISTED_ROW_SIGMAS` (``noise`` in sigmas^2, h: leverage)."""
    studentized = np.abs(weighted_residual) / np.sqrt(noise * (1.0 - leverage))
    return (studentized > RESISTED_ROW_SIGMAS) & seen


def robust_covariance_scaled(jacobian: np.ndarray, weighted_residual: np.ndarray,
                             resisted: np.ndarray, seen: np.ndarray, settings: SolverSettings,
                             a_posteriori: bool) -> np.ndarray:
    """Covariance in solver units (of the scaled ``jacobian``'s columns) of a robust fit
    whose loss resisted the rows ``resisted``: A^-1 B A^-1 (module docstring), the other
    measured rows with psi' and psi^2 at their Gaussian expectations, or under
    ``a_posteriori`` at the fit's (mean psi' and sum psi^2 / (n - p) over those rows, times
    Huber's K^2, as :func:`robust_variances`)."""
    found = robust_psi(weighted_residual, settings)
    assert found is not None, "a robust loss"
    psi, slope = found
    kept = seen & ~resisted
    if a_posteriori:
        count, parameters = int(kept.sum()), jacobian.shape[1]
        mean_slope = max(float(np.mean(slope[kept])), 1e-12)
        psi_square = float(psi[kept] @ psi[kept]) / max(count - parameters, 1)
        k = 1.0 + (parameters / count) * float(np.var(slope[kept])) / mean_slope ** 2
    else:
        psi_square, mean_slope = robust_gaussian_moments(settings)
        k = 1.0
    a_weights = np.where(resisted, slope, mean_slope) * seen
    b_weights = np.where(resisted, psi ** 2, psi_square) * seen
    a_matrix = jacobian.T @ (a_weights[:, None] * jacobian)
    if not np.linalg.cond(a_matrix) < SINGULAR_CONDITION:
        # the resisted rows (psi' 0 past huber's corner) held all that some parameter's
        # rows say: A without them is singular, so they count as fitted rows there
        a_matrix = jacobian.T @ ((mean_slope * seen)[:, None] * jacobian)
    a_inverse = np.linalg.inv(a_matrix)
    return a_inverse @ (jacobian.T @ (b_weights[:, None] * jacobian)) @ a_inverse * k ** 2
