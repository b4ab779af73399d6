"""How good can any selection be? Certified bounds on the I and O1 criteria.

For a set of m candidates with information M = sum_{i in S} B_i^T B_i, the predicted variance
of the chosen pose components (rows ``components`` of every block, in units of their measurement
variance), averaged over all N candidates, is f(S) = trace(M^-1 A) with
A = (1/N) sum_i B_i[components]^T B_i[components]. Relaxing "i in S" to weights 0 <= w_i <= 1 with
sum w = m (a fractional design) gives a convex problem whose optimum is below f(S) for every
set S of m candidates. Spectral projected gradient (SPG) solves it, and at any iterate w the
Frank-Wolfe gap g.(w - s), s the best vertex of the polytope for the gradient g (the m most
negative g_i), certifies f* >= f(w) - gap; the largest such value is returned. No selection
algorithm, with any index, can predict less than this bound from these candidates.

O1 the same way (``d_optimal_bound``): log det(sum w_i B_i^T B_i) is concave on the same
polytope; its maximum, the continuous D-optimal design of Kiefer and Wolfowitz restricted to
weights of at most 1 (each candidate used at most once), is above log det(M_S) of every set S
of m candidates, and the same machinery certifies an upper bound on it (log det(w) plus the
Frank-Wolfe gap, with gradient g_i = trace(B_i M_w^-1 B_i^T)). O1 = det^(1/2p) / sqrt(p) is
monotone in log det, so the bound is one on O1 too.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.blas_threads import one_blas_thread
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
    """Euclidean projection onto {0 <= w <= 1, sum w = count}: clip(values - t, 0, 1) with the
    shift t at which the clipped sum is ``count``. That sum is piecewise linear and
    non-increasing in t with breakpoints at values and values - 1; it is evaluated at every
    breakpoint from prefix sums of the sorted values, and t follows by linear interpolation
    (exact, O(n log n))."""
    ordered = np.sort(values)
    prefix = np.concatenate(([0.0], np.cumsum(ordered)))
    shifts = np.sort(np.concatenate((ordered - 1.0, ordered)))
    ones_from = np.searchsorted(ordered, shifts + 1.0, side="left")  # values >= t + 1 give 1
    zeros_to = np.searchsorted(ordered, shifts, side="right")  # values <= t give 0
    sums = (ordered.size - ones_from) + (prefix[ones_from] - prefix[zeros_to]
                                         - (ones_from - zeros_to) * shifts)
    # sums[0] = n >= count > 0 = sums[-1]; the first breakpoint at or below count ends the piece
    last = int(np.argmax(sums <= count))
    first = max(last - 1, 0)
    drop = sums[first] - sums[last]
    shift = shifts[last] if drop <= 0 else (
        shifts[first] + (sums[first] - count) / drop * (shifts[last] - shifts[first]))
    return np.clip(values - shift, 0.0, 1.0)


@one_blas_thread
def i_optimal_bound(design: DesignBlocks, count: int, components=None, tolerance: float = 1e-5,
                    max_iterations: int = 5000) -> DesignBound:
    """Certified lower bound on trace(M_S^-1 A) over all sets S of ``count`` candidates;
    ``components`` picks the pose components (rows of each block) that A averages, all by
    default.
    Stops when the certified gap is below ``tolerance`` times the value."""
    n, r, _ = design.blocks.shape
    _check_count(design, count)
    task = _task(design, components)
    weighted = _WeightedDesign(design)

    def value_and_gradient(weights: np.ndarray, gradient: bool = True):
        covariance = _covariance(weighted.information(weights))
        if covariance is None:
            return np.inf, None
        value = float(np.trace(covariance @ task))
        if not gradient:
            return value, None
        return value, -weighted.traces(covariance @ task @ covariance)  # -trace(B_i C A C B_i^T)

    lower_bound, value, weights, iterations = _minimise_on_polytope(
        value_and_gradient, n, count, lambda v: tolerance * v, max_iterations)
    n_components = r if components is None else len(list(components))
    return DesignBound(count, float(lower_bound), value, weights, n_components, iterations)


# relative difference between two sums of the same log det in floating point
BOUND_ROUNDING = 1e-12


@dataclass(frozen=True)
class DOptimalBound:
    """``upper_bound`` >= log det(M_S) for every set S of ``count`` candidates (M_S in the
    design's units, mm/mrad over sigma); ``fractional`` is the log det of the best fractional
    design found (<= upper_bound), ``weights`` its weights (sum = count)."""

    count: int
    upper_bound: float
    fractional: float
    weights: np.ndarray
    n_parameters: int
    iterations: int

    def upper_bound_beside(self, logdet: float) -> float:
        """The upper bound to report beside a set whose log det is ``logdet``. The set's log
        det is itself a lower bound on the optimum; where the certified bound lies below it by
        no more than rounding (the two are summed differently: a set that is also the best
        fractional design, 1e-15 below), the bound is the set's log det, so that the set is
        never shown above its own certificate. A bound further below is left as it is."""
        if logdet > self.upper_bound and \
                logdet - self.upper_bound <= BOUND_ROUNDING * max(1.0, abs(logdet)):
            return logdet
        return self.upper_bound

    def o1(self, logdet: float) -> float:
        """O1 = det(M)^(1/2p) / sqrt(p) of a log det."""
        p = self.n_parameters
        return float(np.exp(logdet / (2 * p)) / np.sqrt(p))


def set_logdet(design: DesignBlocks, candidates) -> float:
    """log det(M_S) of a set S of candidates (-inf if singular): what ``d_optimal_bound``
    bounds."""
    sign, logdet = np.linalg.slogdet(design.information(candidates))
    return float(logdet) if sign > 0 else -np.inf


@one_blas_thread
def d_optimal_bound(design: DesignBlocks, count: int, tolerance: float = 1e-6,
                    max_iterations: int = 5000) -> DOptimalBound:
    """Certified upper bound on log det(M_S) (hence on O1) over all sets S of ``count``
    candidates. Stops when the certified gap on O1 is below ``tolerance`` (relative), i.e.
    the gap on log det below 2 p ``tolerance``."""
    n, r, p = design.blocks.shape
    _check_count(design, count)
    weighted = _WeightedDesign(design)

    def value_and_gradient(weights: np.ndarray, gradient: bool = True):
        """-log det(M_w) and its gradient."""
        logdet, derivative = _weighted_logdet(weighted, weights, gradient)
        return -logdet, None if derivative is None else -derivative

    lower, value, weights, iterations = _minimise_on_polytope(
        value_and_gradient, n, count, lambda v: 2 * p * tolerance, max_iterations)
    return DOptimalBound(count, -float(lower), -value, weights, p, iterations)


def weighted_logdet(design: DesignBlocks, weights: np.ndarray, gradient: bool = True):
    """log det(M_w), M_w = sum_i w_i B_i^T B_i, and its gradient trace(B_i M_w^-1 B_i^T)
    (None if ``gradient`` is False); (-inf, None) if M_w is not positive definite."""
    return _weighted_logdet(_WeightedDesign(design), weights, gradient)


def _weighted_logdet(weighted: _WeightedDesign, weights: np.ndarray, gradient: bool):
    information = weighted.information(weights)
    covariance = _covariance(information)
    if covariance is None:
        return -np.inf, None
    logdet = float(np.linalg.slogdet(information)[1])
    if not gradient:
        return logdet, None
    return logdet, weighted.traces(covariance)


def _check_count(design: DesignBlocks, count: int) -> None:
    n = design.n_candidates
    if not 0 < count <= n:
        raise ValueError(f"cannot bound a selection of {count} of {n} candidates")


class _WeightedDesign:
    """M_w = sum_i w_i B_i^T B_i and the per-candidate traces trace(B_i X B_i^T), from the
    candidates' information matrices B_i^T B_i (one matrix-vector product each) while they
    fit in memory, from the stacked rows otherwise."""

    _MAX_STORED = 4_000_000  # doubles: 32 MB

    def __init__(self, design: DesignBlocks):
        n, r, p = design.blocks.shape
        self.rows_per_pose, self.p = r, p
        self.flat = design.blocks.reshape(n * r, p)
        self.outer = (np.einsum("nri,nrj->nij", design.blocks, design.blocks).reshape(n, p * p)
                      if n * p * p <= self._MAX_STORED else None)

    def information(self, weights: np.ndarray) -> np.ndarray:
        if self.outer is not None:
            return (weights @ self.outer).reshape(self.p, self.p)
        return (self.flat * np.repeat(weights, self.rows_per_pose)[:, None]).T @ self.flat

    def traces(self, matrix: np.ndarray) -> np.ndarray:
        if self.outer is not None:
            return self.outer @ matrix.T.ravel()
        n = self.flat.shape[0] // self.rows_per_pose
        return np.sum((self.flat @ matrix) * self.flat, axis=1).reshape(n, -1).sum(axis=1)


def _covariance(information: np.ndarray):
    """M_w^-1, or None if M_w is not positive definite."""
    try:
        np.linalg.cholesky(information)
    except np.linalg.LinAlgError:
        return None
    return np.linalg.inv(information)


# values the nonmonotone line search compares against (SPG's memory)
_MEMORY = 10


def _minimise_on_polytope(value_and_gradient, n: int, count: int, tolerance, max_iterations):
    """Spectral projected gradient (Birgin, Martinez and Raydan's SPG: Barzilai-Borwein step
    lengths, a nonmonotone Armijo search along the projected direction) of a convex f on
    {0 <= w <= 1, sum w = count} from the uniform design, with the Frank-Wolfe certificate
    f* >= f(w) - gap at every iterate (each one is feasible: a point between two points of the
    polytope). Returns (largest certified lower bound on f*, f(w), w, iterations); stops when
    the gap is below ``tolerance(f(w))``."""
    weights = np.full(n, count / n)
    value, gradient = value_and_gradient(weights)
    if not np.isfinite(value):
        raise NumericalError("all the candidates together do not identify the parameters; "
                             "no selection can (add candidates or change the model)")
    step = 1.0 / np.abs(gradient).max()
    recent = [value]
    lower_bound, iterations = -np.inf, 0
    while iterations < max_iterations:
        iterations += 1
        vertex = np.zeros(n)
        vertex[np.argsort(gradient, kind="stable")[:count]] = 1.0
        gap = float(gradient @ (weights - vertex))
        lower_bound = max(lower_bound, value - gap)
        if gap <= tolerance(value):
            break
        direction = _project(weights - step * gradient, count) - weights
        slope = float(gradient @ direction)  # < 0 away from the optimum
        if not slope < 0:
            break
        reference, fraction = max(recent), 1.0
        while True:
            trial = weights + fraction * direction
            trial_value, trial_gradient = value_and_gradient(trial)
            if trial_value <= reference + 1e-4 * fraction * slope:
                break
            fraction *= 0.5
            if fraction < 1e-12:  # no decrease along the direction: the optimum to rounding
                return lower_bound, value, weights, iterations
        moved, turned = trial - weights, trial_gradient - gradient
        curvature = float(moved @ turned)
        step = float(np.clip(moved @ moved / curvature, 1e-12, 1e12)) if curvature > 0 \
            else 1e12
        weights, value, gradient = trial, trial_value, trial_gradient
        recent = [*recent[-(_MEMORY - 1):], value]
    return lower_bound, value, weights, iterations
