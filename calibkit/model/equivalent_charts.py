"""Parameter vectors of one chain that give the same kinematics, and the one nearest a reference.

Two symmetries of the modified DH / Hayati form leave every frame from link 0 to the tool as
it is:

- a theta offset plus or minus 2 pi;
- the half turn of frame k: theta_k + pi, then the next link's alpha, a, b and beta negated
  and its theta - pi, since Rz(pi) Ry(beta) Rx(alpha) Tx(a) Ty(b) = Ry(-beta) Rx(-alpha)
  Tx(-a) Ty(-b) Rz(pi) and Rz(pi) commutes with Tz(d) (for a prismatic joint k as for a
  revolute one). Frame N's next link is the tool (alphaL, aL, thetaL), frame 0's is link 1.

A fit can end in another chart when a link's alpha, a and beta are all near zero (a joint
coaxial with the one before it): the same robot, a theta pi away. An identification reports
its estimate in the chart nearest its start (:func:`nearest_chart`, its covariance with the
signs of the move), and a simulation's estimation errors compare the estimate in the chart
nearest the true values.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from calibkit.model.parameters import ParameterTable

_NEGATED = ("alpha", "a", "b", "beta")


@dataclass(frozen=True, eq=False)
class ChartMove:
    """An equivalent parameter vector (m, rad) and ``signs``, d values / d original per
    parameter (+1, or -1 where a half turn negated it): a covariance C of the original
    moves to diag(signs) C diag(signs)."""

    values: np.ndarray
    signs: np.ndarray

    def covariance(self, covariance: np.ndarray, free: list[int] | tuple[int, ...]
                   ) -> np.ndarray:
        """``covariance`` over the parameters ``free`` of the original, for the moved ones."""
        signs = self.signs[list(free)]
        return covariance * np.outer(signs, signs)


def nearest_equivalent(table: ParameterTable, values: np.ndarray, reference: np.ndarray,
                       free: list[int] | tuple[int, ...]) -> np.ndarray:
    """``values`` (m, rad) moved by the symmetries above to the equivalent vector nearest
    ``reference`` (:func:`nearest_chart`'s values)."""
    return nearest_chart(table, values, reference, free).values


def nearest_chart(table: ParameterTable, values: np.ndarray, reference: np.ndarray,
                  free: list[int] | tuple[int, ...]) -> ChartMove:
    """``values`` (m, rad) moved by the symmetries above to the equivalent vector nearest
    ``reference`` (angles in rad and lengths in m alike), with the signs of the move; a
    symmetry is used only where every parameter it changes is in ``free`` (the others stay
    where the model holds them), so the kinematics of the result are those of ``values``."""
    out = np.array(values, dtype=float)
    signs = np.ones(len(out))
    reference = np.asarray(reference, dtype=float)
    free_set = set(int(i) for i in free)
    thetas, half_turns = _symmetries(table.names)
    for theta, following, negated in half_turns:
        if not free_set.issuperset((theta, following, *negated)):
            continue
        # the squared distance changes only in the parameters the half turn changes
        now = _angle(out[theta] - reference[theta]) ** 2 + \
            _angle(out[following] - reference[following]) ** 2 + \
            sum((out[i] - reference[i]) ** 2 for i in negated)
        turned = _angle(out[theta] + np.pi - reference[theta]) ** 2 + \
            _angle(out[following] - np.pi - reference[following]) ** 2 + \
            sum((out[i] + reference[i]) ** 2 for i in negated)
        if turned < now:
            out[theta] += np.pi
            out[following] -= np.pi
            out[list(negated)] *= -1.0
            signs[list(negated)] *= -1.0
    for i in thetas:  # whole turns off, where there are any (the others stay exact)
        turns = round((out[i] - reference[i]) / (2 * np.pi)) if i in free_set else 0
        if turns:
            out[i] -= turns * 2 * np.pi
    return ChartMove(out, signs)


@functools.lru_cache(maxsize=64)
def _symmetries(names: tuple[str, ...]
                ) -> tuple[tuple[int, ...], tuple[tuple[int, int, tuple[int, ...]], ...]]:
    """The table's theta indices (frames 0..N, then the tool's) and per half turn of a frame
    (theta, the next theta, the next link's alpha, a, b and beta that it negates)."""
    index = {name: i for i, name in enumerate(names)}
    thetas = tuple(index[f"theta{k}"] for k in range(len(names)) if f"theta{k}" in index) \
        + tuple(index[name] for name in ("thetaL",) if name in index)
    half_turns = []
    for theta, following in zip(thetas, thetas[1:]):
        suffix = names[following][len("theta"):]
        negated = tuple(index[prefix + suffix] for prefix in _NEGATED
                        if prefix + suffix in index)
        half_turns.append((theta, following, negated))
    return thetas, tuple(half_turns)


def _angle(difference: float) -> float:
    """``difference`` (rad) wrapped into [-pi, pi)."""
    return float((difference + np.pi) % (2 * np.pi) - np.pi)
