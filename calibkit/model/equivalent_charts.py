"""Parameter vectors of one chain that give the same kinematics, and the one nearest a reference.

Two symmetries of the modified DH / Hayati form leave every frame from link 0 to the tool as
it is:

- a theta offset plus or minus 2 pi;
- the half turn of frame k: theta_k + pi, then the next link's alpha, a and beta negated and
  its theta - pi, since Rz(pi) Ry(beta) Rx(alpha) Tx(a) = Ry(-beta) Rx(-alpha) Tx(-a) Rz(pi)
  and Rz(pi) commutes with Tz(d) (for a prismatic joint k as for a revolute one). Frame N's
  next link is the tool (alphaL, aL, thetaL), frame 0's is link 1.

A fit can end in another chart when a link's alpha, a and beta are all near zero (a joint
coaxial with the one before it): the same robot, a theta pi away. An identification reports
its estimate in the chart nearest its start (:func:`nearest_chart`, its covariance with the
signs of the move), and a simulation's estimation errors compare the estimate in the chart
nearest the true values.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.model.parameters import ParameterTable

_NEGATED = ("alpha", "a", "beta")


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
    names, free_set = table.names, set(free)

    def index(name: str) -> int | None:
        return table.index(name) if name in names else None

    thetas = [i for k in range(len(names)) if (i := index(f"theta{k}")) is not None] \
        + [i for i in (index("thetaL"),) if i is not None]
    for k in range(len(thetas) - 1):
        theta, following = thetas[k], thetas[k + 1]
        suffix = names[following][len("theta"):]
        negated = [i for prefix in _NEGATED if (i := index(prefix + suffix)) is not None]
        changed = [theta, following, *negated]
        if not set(changed) <= free_set:
            continue
        turned = out.copy()
        turned[theta] += np.pi
        turned[following] -= np.pi
        turned[negated] = -turned[negated]
        if _distance(turned, reference, thetas) < _distance(out, reference, thetas):
            out = turned
            signs[negated] = -signs[negated]
    for i in thetas:  # whole turns off, where there are any (the others stay exact)
        turns = round((out[i] - reference[i]) / (2 * np.pi)) if i in free_set else 0
        if turns:
            out[i] -= turns * 2 * np.pi
    return ChartMove(out, signs)


def _distance(values: np.ndarray, reference: np.ndarray, thetas: list[int]) -> float:
    """Squared distance of ``values`` from ``reference``, theta differences within [-pi, pi)."""
    difference = values - reference
    difference[thetas] = (difference[thetas] + np.pi) % (2 * np.pi) - np.pi
    return float(np.sum(difference ** 2))
