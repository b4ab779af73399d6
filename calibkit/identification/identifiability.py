"""Identifiability by QR (Eq. 4.27): a column whose |R(k,k)| is below the tolerance depends
on the columns before it and is not identifiable (N); a column with no effect at all is '-'.
The tolerance is rows x machine epsilon (relative to the largest column), and a pivoted QR
cross-checks the rank."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet, geometry_only


@dataclass(frozen=True)
class Identifiability:
    """Status of each candidate (indices into the parameter table): I, N or '-'."""

    candidates: tuple[int, ...]
    identifiable: tuple[int, ...]
    not_identifiable: tuple[int, ...]
    no_effect: tuple[int, ...]
    rank: int

    def status(self, index: int) -> str:
        if index in self.identifiable:
            return "I"
        if index in self.not_identifiable:
            return "N"
        return "-"


def classify_columns(jacobian: np.ndarray, candidates: list[int],
                     tolerance: float | None = None) -> Identifiability:
    """Ordered QR of ``jacobian[:, candidates]`` (columns in the given order)."""
    columns = jacobian[:, candidates]
    rows = columns.shape[0]
    norms = np.linalg.norm(columns, axis=0)
    scale = max(float(norms.max()), 1e-300) if len(norms) else 1.0
    tol = rows * np.finfo(float).eps * scale if tolerance is None else tolerance * scale
    no_effect = [c for c, n in zip(candidates, norms) if n <= tol]
    kept = [c for c, n in zip(candidates, norms) if n > tol]
    if not kept:
        return Identifiability(tuple(candidates), (), (), tuple(no_effect), 0)
    matrix = jacobian[:, kept]
    r = scipy.linalg.qr(matrix, mode="r")[0]
    diagonal = np.abs(np.diag(r)) if r.shape[0] >= len(kept) else np.abs(
        np.concatenate([np.diag(r), np.zeros(len(kept) - r.shape[0])]))
    identifiable = tuple(c for c, d in zip(kept, diagonal) if d > tol)
    dependent = tuple(c for c, d in zip(kept, diagonal) if d <= tol)
    pivoted_r = scipy.linalg.qr(matrix, mode="r", pivoting=True)[0]
    rank = int(np.sum(np.abs(np.diag(pivoted_r)) > tol))
    if rank != len(identifiable):  # ordered QR disagrees with the rank: fall back to greedy
        identifiable, dependent = _greedy(matrix, kept, tol)
    return Identifiability(tuple(candidates), identifiable, dependent, tuple(no_effect), rank)


def _greedy(matrix: np.ndarray, kept: list[int], tol: float):
    chosen: list[int] = []
    dependent: list[int] = []
    for position, index in enumerate(kept):
        trial = matrix[:, [kept.index(c) for c in chosen] + [position]]
        r = scipy.linalg.qr(trial, mode="r", pivoting=True)[0]
        if np.sum(np.abs(np.diag(r)) > tol) > len(chosen):
            chosen.append(index)
        else:
            dependent.append(index)
    return tuple(chosen), tuple(dependent)


def random_design(space: ParameterSpace, kind: MeasurementKind, count: int,
                  seed: int) -> MeasurementSet:
    """``count`` random configurations inside the joint limits, with the markers of
    ``space`` (only the geometry matters for the analysis)."""
    chain = space.chain
    rng = np.random.default_rng(seed)
    lower = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    joints = rng.uniform(lower, upper, (count, chain.n_joints))
    return geometry_only(joints, kind, space.marker_ids or (1,), source="random design")


def structural_identifiability(space: ParameterSpace, kind: MeasurementKind,
                               values: np.ndarray, candidates: list[int], count: int = 60,
                               seed: int = 0) -> Identifiability:
    """Identifiability of the model itself: QR of the Jacobian at ``values`` on ``count``
    random configurations (the thesis's method), unweighted, SI units."""
    key = (id(space.chain), kind, space.marker_ids,
           np.asarray(values, dtype=float).tobytes(), tuple(candidates), count, seed)
    cached = _STRUCTURAL_CACHE.get(key)
    if cached is not None and cached[0] is space.chain:
        return cached[1]
    design = random_design(space, kind, count, seed)
    _, jacobian = CalibrationProblem(space, design).residuals(values, jacobian=True)
    result = classify_columns(jacobian, candidates)
    if len(_STRUCTURAL_CACHE) > 64:
        _STRUCTURAL_CACHE.clear()
    _STRUCTURAL_CACHE[key] = (space.chain, result)
    return result


# (chain, kind, markers, values, candidates, count, seed) -> (chain, result); the chain is kept
# so that its id cannot be reused by another object while the entry lives.
_STRUCTURAL_CACHE: dict = {}
