"""Model-robust pose selection: the Bayesian modification of optimal design by DuMouchel and
Jones (Technometrics 36, 1994, "A simple Bayesian modification of D-optimal designs to reduce
dependence on an assumed model"), with potential terms for joint errors that depend on the
joint angle.

Variance-only criteria (O1, I) concentrate the poses where the model's columns are largest
(joint-range ends, the stretched arm). Under an error the model does not have, that set
aliases the error into the parameters: on a simulated IRB 120 with a 0.2 mrad twice-per-turn
error of joints 2 and 3 (scripts/evaluate_compliance.py) the D-optimal 50 poses validate 1.3
times worse than random 50, c3 coming out 10 % off. The design here adds, as *potential*
terms, joint errors e_jk(q) = a sin(k q_j) + b cos(k q_j) (k = 1..3, every joint; a prismatic
joint's phase is k 2 pi (q - lower) / (upper - lower)), whose columns are the model's column
of joint j's zero offset (theta_j or d_j) times sin / cos, with a prior standard deviation
``prior_rad`` (rad or m) on each amplitude: the information matrix of a set S is
P + sum_{i in S} B_i^T B_i over the primary and potential columns, P = 0 on the primary block
and I on the potential one (the potential columns are scaled by ``prior_rad`` / sigma). The
set is then refined by coordinate exchange for the I criterion of that model,
trace(M^-1 A), A = mean_i B_i^T B_i over the candidates: the predicted variance of every
candidate pose under the primary and potential terms (an integrated mean squared error that
counts the aliasing of the potential terms as well as the noise).

Each exchange step takes pose k out of the set and the candidate that lowers the criterion
most in (Woodbury: C_k = (M - b_k^T b_k)^-1 from C = M^-1, then for every candidate i
trace((C_k^-1 + b_i^T b_i)^-1 A) = trace(C_k A) - trace((I + b_i C_k b_i^T)^-1 b_i C_k A C_k
b_i^T), two products of all candidates' blocks with a P x P matrix), sweeping over k until a
sweep changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementSet
from calibkit.model.chain import JointType
from calibkit.selection.design import DesignBlocks

HARMONICS = (1, 2, 3)
MAX_SWEEPS = 50
_IMPROVEMENT = 1e-10  # relative


@dataclass(frozen=True, eq=False)
class RobustDesign:
    """Primary blocks (the model identified) and potential blocks (n, r, q) in the same
    weighted units; ``prior`` (P x P) the prior precision over [primary | potential]."""

    primary: DesignBlocks
    potential: np.ndarray
    names: tuple[str, ...]

    @property
    def blocks(self) -> np.ndarray:
        """The primary model's blocks with the potential terms' columns after them."""
        return np.concatenate([self.primary.blocks, self.potential], axis=2)

    @property
    def prior(self) -> np.ndarray:
        """The prior precision: zero for the primary parameters, 1/prior^2 for the potential
        terms."""
        p, q = self.primary.n_parameters, self.potential.shape[2]
        out = np.zeros((p + q, p + q))
        out[p:, p:] = np.eye(q)
        return out


def offset_parameter(space: ParameterSpace, joint: int) -> int:
    """Table index of joint ``joint``'s (0-based) zero offset: theta for revolute, d for
    prismatic joints (MDH names)."""
    revolute = space.chain.joint_types[joint] is JointType.REVOLUTE
    return space.table.index(f"{'theta' if revolute else 'd'}{joint + 1}")


def robust_design(space: ParameterSpace, candidates: MeasurementSet, values: np.ndarray,
                  primary: DesignBlocks, prior_rad: float,
                  harmonics: tuple[int, ...] = HARMONICS) -> RobustDesign:
    """The primary design with the potential joint-error terms (module docstring)."""
    chain = space.chain
    problem = CalibrationProblem(space, candidates)
    offsets = np.array([offset_parameter(space, j) for j in range(chain.n_joints)])
    jacobian = problem.design_jacobian(values, offsets)
    n, r = primary.blocks.shape[:2]
    jacobian = jacobian.reshape(n, r, chain.n_joints)
    lower, upper = chain.joints.sampling_bounds()
    columns, names = [], []
    for j in range(chain.n_joints):
        q = candidates.joints[:, j]
        revolute = chain.joint_types[j] is JointType.REVOLUTE
        phase = q if revolute else 2.0 * np.pi * (q - lower[j]) / (upper[j] - lower[j])
        for k in harmonics:
            for name, function in (("sin", np.sin), ("cos", np.cos)):
                columns.append(jacobian[:, :, j] * (prior_rad * function(k * phase))[:, None])
                names.append(f"~q{j + 1}_{name}{k}")
    potential = np.stack(columns, axis=2)
    return RobustDesign(primary, np.ascontiguousarray(potential),
                        primary.names + tuple(names))


# potential terms that could add less than this share to the predicted variance of the
# method's set (its I) are negligible: the refinement, which optimises I whatever the index,
# would only swap the method's set for I's (review r225 L1: 1e-12 mrad moved an O1 selection
# from O1 8.045 to 7.956); it is skipped (since 0.2.25). On the reviewer's 60 IRB 6600
# candidates: 0.001 mrad adds at most 0.35 % (skipped), 0.01 mrad 35 % (refined: the set
# moves off I's optimum too, O1 7.948), the 0.1 mrad of compliance 3500 %.
NEGLIGIBLE_POTENTIAL_SHARE = 0.01


def potential_variance(design: RobustDesign) -> float:
    """What the potential terms add at most to the mean predicted variance of the candidates
    (measurement variances): mean_i ||Z_i||_F^2 of their scaled columns, the trace of A's
    potential block; it scales as the prior squared."""
    return float(np.sum(design.potential ** 2) / design.potential.shape[0])


def robust_value(design: RobustDesign, rows) -> float:
    """trace(M^-1 A) of the set ``rows`` (inf when singular): the criterion, lower better."""
    blocks = design.blocks
    flat = blocks[np.asarray(rows, dtype=int)].reshape(-1, blocks.shape[2])
    task = _task(blocks)
    try:
        return float(np.trace(np.linalg.solve(design.prior + flat.T @ flat, task)))
    except np.linalg.LinAlgError:
        return np.inf


# a pose whose removal leaves S_k = I - b_k M^-1 b_k^T with an eigenvalue at most this
# (scale-free: S_k's eigenvalues lie in [0, 1]) leaves M - b_k^T b_k singular, through which
# the two-step update cannot go: it is not swapped out (a swap with it might be regular, but
# the refinement does not score it; it keeps the pose)
_ESSENTIAL = 1e-9


def robust_exchange(design: RobustDesign, rows: list[int],
                    max_sweeps: int = MAX_SWEEPS) -> tuple[list[int], float, int]:
    """Coordinate exchange from ``rows`` for the model-robust I criterion; returns the set,
    its criterion value and the number of swaps."""
    blocks = design.blocks
    n, r, p = blocks.shape
    flat = blocks.reshape(n * r, p)
    task = _task(blocks)
    chosen = [int(i) for i in rows]
    value = np.inf
    swaps = 0
    identity = np.eye(r)
    for _ in range(max_sweeps):
        stacked = blocks[chosen].reshape(-1, p)  # from scratch each sweep: no drift
        inverse = np.linalg.inv(design.prior + stacked.T @ stacked)
        value = float(np.sum(inverse * task))
        changed = False
        for position in range(len(chosen)):
            k = chosen[position]
            b_k = blocks[k]
            g_k = b_k @ inverse
            s_k = identity - g_k @ b_k.T
            if np.linalg.eigvalsh(0.5 * (s_k + s_k.T)).min() <= _ESSENTIAL:
                continue  # M - b_k^T b_k singular: the pose stays
            inverse_k = inverse + g_k.T @ np.linalg.solve(s_k, g_k)  # (M - b_k^T b_k)^-1
            base = float(np.sum(inverse_k * task))
            g = (flat @ inverse_k).reshape(n, r, p)
            h = (g.reshape(n * r, p) @ task).reshape(n, r, p)
            d = identity + np.einsum("nip,njp->nij", g, blocks)
            q = np.einsum("nip,njp->nij", h, g)
            try:
                gain = np.einsum("nii->n", np.linalg.solve(d, q))
            except np.linalg.LinAlgError:
                continue
            gain[chosen] = -np.inf
            gain[k] = base - value  # the pose itself: no change
            best = int(np.argmax(gain))
            if best != k and base - gain[best] < value * (1.0 - _IMPROVEMENT):
                chosen[position] = best
                b = blocks[best]
                g_b = b @ inverse_k
                try:
                    inverse = inverse_k - g_b.T @ np.linalg.solve(identity + g_b @ b.T, g_b)
                except np.linalg.LinAlgError:  # rounding: from scratch
                    stacked = blocks[chosen].reshape(-1, p)
                    inverse = np.linalg.inv(design.prior + stacked.T @ stacked)
                value = float(np.sum(inverse * task))
                swaps += 1
                changed = True
        if not changed:
            break
    return sorted(chosen), value, swaps


def _task(blocks: np.ndarray) -> np.ndarray:
    flat = blocks.reshape(-1, blocks.shape[2])
    return flat.T @ flat / blocks.shape[0]
