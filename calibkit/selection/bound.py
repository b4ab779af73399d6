"""How good can any selection be? A certified lower bound on the I criterion.

For a set of m candidates with information M = sum_{i in S} B_i^T B_i, the predicted variance
of the chosen pose components (rows ``components`` of every block, in units of their measurement
variance), averaged over all N candidates, is f(S) = trace(M^-1 A) with
A = (1/N) sum_i B_i[components]^T B_i[components]. Relaxing "i in S" to weights 0 <= w_i <= 1 with
sum w = m (a fractional design) gives a convex problem whose optimum is below f(S) for every
set S of m candidates. Projected gradient descent solves it, and at any iterate w the
Frank-Wolfe gap g.(w - s), s the best vertex of the polytope for the gradient g (the m most
negative g_i), certifies f* >= f(w) - gap; the largest such value is returned. No selection
algorithm, with any index, can predict less than this bound from these candidates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.errors import NumericalError
from calibkit.selection.design import DesignBlocks


@dataclass(frozen=True)
class DesignBound:
    """``lower_bound`` <= trace(M_S^-1 A) for every set S of ``count`` candidates;
    ``fractional`` is the value of the best fractional design found (>= lower_bound);
    ``weights`` are its weights (sum = count); ``n_components`` the pose components
    averaged."""

    count: int
    lower_bound: float
    fractional: float
    weights: np.ndarray
    n_components: int
    iterations: int

    def rms(self, value: float) -> float:
        """Quadratic mean over the averaged components, in units of their sigma."""
        return float(np.sqrt(value / self.n_components))


def set_value(design: DesignBlocks, candidates, components=None) -> float:
    """trace(M_S^-1 A) of a set S of candidates (the quantity the bound bounds)."""
    task = _task(design, components)
    return float(np.trace(np.linalg.solve(design.information(candidates), task)))


def _task(design: DesignBlocks, components) -> np.ndarray:
    chosen = design.blocks if components is None else design.blocks[:, list(components)]
    return np.einsum("nri,nrj->ij", chosen, chosen) / design.n_candidates


def _project(values: np.ndarray, count: int) -> np.ndarray:
    """Euclidean projection onto {0 <= w <= 1, sum w = count} (bisection on the shift)."""
    low, high = values.min() - 1.0, values.max()
    for _ in range(100):
        shift = 0.5 * (low + high)
        if np.clip(values - shift, 0.0, 1.0).sum() > count:
            low = shift
        else:
            high = shift
    return np.clip(values - 0.5 * (low + high), 0.0, 1.0)


def i_optimal_bound(design: DesignBlocks, count: int, components=None, tolerance: float = 1e-5,
                    max_iterations: int = 5000) -> DesignBound:
    """Certified lower bound on trace(M_S^-1 A) over all sets S of ``count`` candidates;
    ``components`` picks the pose components (rows of each block) that A averages, all by
    default.
    Stops when the certified gap is below ``tolerance`` times the value."""
    n, r, _ = design.blocks.shape
    if not 0 < count <= n:
        raise ValueError(f"cannot bound a selection of {count} of {n} candidates")
    task = _task(design, components)
    flat = design.blocks.reshape(n * r, -1)

    def value_and_gradient(weights: np.ndarray, gradient: bool = True):
        information = (flat * np.repeat(weights, r)[:, None]).T @ flat
        try:
            np.linalg.cholesky(information)
        except np.linalg.LinAlgError:
            return np.inf, None
        covariance = np.linalg.inv(information)
        value = float(np.trace(covariance @ task))
        if not gradient:
            return value, None
        middle = covariance @ task @ covariance  # g_i = -trace(B_i C A C B_i^T)
        return value, -np.sum((flat @ middle) * flat, axis=1).reshape(n, r).sum(axis=1)

    weights = np.full(n, count / n)
    value, gradient = value_and_gradient(weights)
    if not np.isfinite(value):
        raise NumericalError("all the candidates together do not identify the parameters; "
                             "no selection can (add candidates or change the model)")
    step = 1.0 / np.abs(gradient).max()
    lower_bound, iterations = -np.inf, 0
    while iterations < max_iterations:
        iterations += 1
        vertex = np.zeros(n)
        vertex[np.argsort(gradient, kind="stable")[:count]] = 1.0
        gap = float(gradient @ (weights - vertex))
        lower_bound = max(lower_bound, value - gap)
        if gap <= tolerance * value:
            break
        while True:  # backtracking on the quadratic upper model
            trial = _project(weights - step * gradient, count)
            trial_value, _ = value_and_gradient(trial, gradient=False)
            change = trial - weights
            if trial_value <= value + gradient @ change + change @ change / (2 * step):
                break
            step *= 0.5
        weights = trial
        value, gradient = value_and_gradient(weights)
        step *= 1.5
    n_components = r if components is None else len(list(components))
    return DesignBound(count, float(lower_bound), value, weights, n_components, iterations)
