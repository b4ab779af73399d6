"""Identifiability by QR (Eq. 4.27): a column whose |R(k,k)| is below the tolerance depends
on the columns before it and is not identifiable (N); a column with no effect at all is '-'.
The tolerance is :data:`RANK_TOLERANCE` (relative to the largest column; rows x machine
epsilon if that is larger), and a pivoted QR cross-checks the rank."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg

from calibkit.blas_threads import single_blas_thread
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.identification.tall_qr import triangular_factor
from calibkit.measurements import MeasurementKind, MeasurementSet, geometry_only
from calibkit.model.joints import JointType

# A column whose part independent of the columns before it (|R(k,k)|) is below this share of
# the largest column is dependent: below sqrt(eps), J^T J (the information matrix of the
# covariance, the pose selection and the Gauss-Newton step) is numerically singular, and the
# analytic Jacobian is not that accurate itself (its round-off, 1e-12 of the largest column,
# made Baxter's joint-7 twist "identifiable" from marker positions at rows x eps = 4e-14,
# which no selection or identification then could use). Real parameters sit far above it:
# the smallest share among the identifiable ones is 2e-2 to 5e-1 on the IRB 6600, UR5,
# Panda, TIAGo and Baxter arms; a wrist joint coaxial with the one before it but for a
# URDF's rounding of pi/2 (rpy 1.5707963: 3e-8 rad) gives its theta 1e-9.
RANK_TOLERANCE = float(np.sqrt(np.finfo(float).eps))


@dataclass(frozen=True)
class Identifiability:
    """Status of each candidate (indices into the parameter table): I, N or '-'."""

    candidates: tuple[int, ...]
    identifiable: tuple[int, ...]
    not_identifiable: tuple[int, ...]
    no_effect: tuple[int, ...]
    rank: int

    def status(self, index: int) -> str:
        """I (identifiable), N (not identifiable) or - (no effect, or not a candidate) of
        parameter ``index``."""
        if index in self.identifiable:
            return "I"
        if index in self.not_identifiable:
            return "N"
        return "-"


def classify_columns(jacobian: np.ndarray, candidates: list[int],
                     tolerance: float | None = None, rows: int | None = None) -> Identifiability:
    """Ordered QR of ``jacobian[:, candidates]`` (columns in the given order).

    A tall matrix is reduced to its triangular factor first (J = Q R: the columns of R have
    the dependences and the QR factors of J's, so the ordered, pivoted and greedy QRs all run
    on a c x c matrix); the default tolerance is :data:`RANK_TOLERANCE`, or J's rows x machine
    epsilon if that is larger. ``jacobian`` may be such an R already, with ``rows`` the row
    count of its J."""
    index = list(candidates)
    columns = jacobian if index == list(range(jacobian.shape[1])) else jacobian[:, index]
    rows = columns.shape[0] if rows is None else rows
    norms = np.sqrt(np.einsum("ij,ij->j", columns, columns))
    scale = max(float(norms.max()), 1e-300) if len(norms) else 1.0
    relative = max(rows * np.finfo(float).eps, RANK_TOLERANCE) if tolerance is None \
        else tolerance
    tol = relative * scale
    no_effect = [c for c, n in zip(candidates, norms) if n <= tol]
    kept = [c for c, n in zip(candidates, norms) if n > tol]
    if not kept:
        return Identifiability(tuple(candidates), (), (), tuple(no_effect), 0)
    tall = len(columns) > len(index)
    reduced = triangular_factor(columns) if tall else columns
    if len(kept) == len(index):
        matrix = reduced
        r = reduced if tall else scipy.linalg.qr(matrix, mode="r")[0]  # R is the ordered QR
    else:
        matrix = reduced[:, [i for i, n in enumerate(norms) if n > tol]]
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
    lower, upper = chain.joints.sampling_bounds()
    joints = rng.uniform(lower, upper, (count, chain.n_joints))
    return geometry_only(joints, kind, space.marker_ids or (1,), source="random design")


def structural_identifiability(space: ParameterSpace, kind: MeasurementKind,
                               values: np.ndarray, candidates: list[int], count: int = 60,
                               seed: int = 0) -> Identifiability:
    """Identifiability of the model itself: QR of the Jacobian at ``values`` on ``count``
    random configurations (the thesis's method), unweighted, in solver units
    (``unit_scale``: mm, mrad, and compliances scaled by the design's RMS torques).

    A compliance column with no effect (its joint carries no gravity torque on any pose: c1
    of a floor-mounted arm, any joint without inertials or payload) is N, not '-': the
    parameter is in the model, the data cannot determine it. So is a compliance whose joint's
    RMS torque over the design is below :data:`NEGLIGIBLE_TORQUE_FRACTION` of the largest
    of the joints of its kind (a revolute joint's torque against revolute joints', a
    prismatic joint's force against prismatic joints'; joint 6 of an IRB 120 with the
    payload on its axis: 1e-5): it would have to be that many times softer than the stiffest
    loaded joint to deflect as much, and its fit would be noise (an IRB 120's c6 came out
    at -0.2 +- 0.16 rad/Nm).

    The analysis runs on the chain without its leading constant transform (the base frame a
    registration or base guess puts there): a constant transform in front of every parameter
    multiplies each pose's Jacobian rows by an invertible matrix and changes no column
    dependence. Results are cached on everything else they depend on (joint types and limits,
    parameter motions, constant transforms, values, measurement kind, markers, candidates,
    count, seed), so the chains ``prepare`` builds for each data set of one robot share one
    entry and a different robot cannot hit it.
    """
    canonical = _without_leading_constant(space)
    design = None
    torques = b""
    if canonical.gravity is not None:  # the torques are part of the key
        design = random_design(canonical, kind, count, seed)
        if canonical.payloads is not None:  # the data's payloads in turn
            payloads = canonical.payloads.cycled(count)
            design = replace(design, payloads=payloads)
            torques = payloads.mass_kg.tobytes() + payloads.com_tip_m.tobytes()
        torques += np.asarray(canonical.gravity.torques(design.joints)).tobytes()
    key = (_structure_key(canonical, kind, values, candidates, count, seed), torques)
    cached = _STRUCTURAL_CACHE.get(key)
    if cached is not None:
        return cached
    if design is None:
        design = random_design(canonical, kind, count, seed)
    with single_blas_thread():
        problem = CalibrationProblem(canonical, design)
        values = with_link_inertials_seen(problem, values, candidates)
        # at the model: the design's placeholder rotations are not measurements (their
        # Jlog3 weighed the orientation rows up to 1.6 times off)
        _, jacobian = problem.residuals(values, jacobian=True,
                                        columns=np.asarray(candidates, dtype=int),
                                        at_model=True)
        jacobian *= unit_scale(problem, list(candidates))
        local = classify_columns(jacobian, list(range(len(candidates))))
    result = _negligible_inertials_are_n(
        _compliance_without_torque_is_n(_mapped(local, candidates), space,
                                        problem.torque_rms()),
        space, jacobian, list(candidates))
    if len(_STRUCTURAL_CACHE) >= _CACHE_SIZE:
        _STRUCTURAL_CACHE.pop(next(iter(_STRUCTURAL_CACHE)))
    _STRUCTURAL_CACHE[key] = result
    return result


def with_link_inertials_seen(problem: CalibrationProblem, values: np.ndarray,
                             candidates) -> np.ndarray:
    """``values`` with each compliance at 0 among ``candidates`` (table indices; a
    compliance held at 0 carries no link's weight) set to one value per kind of joint, that
    which deflects the kind's most loaded joint by 1 mrad (1 mm) RMS over ``problem``'s
    poses, where its space has the links' gravity parameters (else ``values`` as they are):
    they act through the compliances (d q_eff / d p = (I - C T)^-1 C Y), so at c = 0 their
    columns vanish whatever the data (a start's compliances are 0)."""
    space = problem.space
    at = np.array(values, dtype=float)
    if not space.n_link_inertial:
        return at
    torques = problem.torque_rms()
    negligible = negligible_torques(torques, space.chain.joint_types)
    revolute = np.array([t is JointType.REVOLUTE for t in space.chain.joint_types])
    free = set(int(i) for i in candidates)
    for j, index in enumerate(space.compliance_indices):
        if at[index] == 0.0 and not negligible[j] and int(index) in free:
            # one compliance for the joints of a kind, the most loaded deflecting 1 mrad
            # (1 mm): a joint that carries little (joint 1 under a tilt) deflects little, and
            # a body only its torque carries stays as weakly seen as it is (review r225b H1)
            at[index] = 1e-3 / float(torques[revolute == revolute[j]].max())
    return at


# a link's gravity parameter whose column (solver units) is below this share of the largest
# such column is N: gravity barely loads its body through any compliance (joint 1's under a
# few mrad of tilt), and its fit would be noise
NEGLIGIBLE_INERTIAL_FRACTION = 1e-2


def _negligible_inertials_are_n(found: Identifiability, space: ParameterSpace,
                                jacobian: np.ndarray, candidates: list[int]) -> Identifiability:
    """``found`` with the identifiable gravity parameters whose scaled column is below
    NEGLIGIBLE_INERTIAL_FRACTION of the largest gravity parameter's moved to N."""
    inertial = [k for k, i in enumerate(candidates) if i in set(
        int(j) for j in space.link_inertial_indices)]
    if not inertial:
        return found
    norms = np.linalg.norm(jacobian[:, inertial], axis=0)
    weak = {candidates[k] for k, n in zip(inertial, norms)
            if n < NEGLIGIBLE_INERTIAL_FRACTION * norms.max()} & set(found.identifiable)
    if not weak:
        return found
    return replace(found, identifiable=tuple(i for i in found.identifiable if i not in weak),
                   not_identifiable=tuple(sorted((*found.not_identifiable, *weak))),
                   rank=found.rank - len(weak))


def _mapped(local: Identifiability, candidates: list[int]) -> Identifiability:
    """``local`` (indices 0..c-1 into ``candidates``) with the candidates' own indices."""
    def back(indices):
        return tuple(candidates[i] for i in indices)

    return Identifiability(tuple(candidates), back(local.identifiable),
                           back(local.not_identifiable), back(local.no_effect), local.rank)


# a compliance whose joint's RMS torque over the design is below this fraction of the largest
# of the joints of its kind (revolute: Nm, prismatic: N; a force and a torque do not compare)
# is N (structural_identifiability). 1e-3 before 0.2.26: joint 1 of an IRB 6600 under a 1 mrad
# tilt (7.8 Nm beside 5,800 on joint 2) was N while its 2 urad/Nm turned the tool 40 um, and
# the joint's gain took it (review r226 M3: 244 +- 1.5 ppm for 250, held-out error 1.9 times
# the predicted; identified: c1 1.96 for 2 urad/Nm, the gain unbiased, 0.85 times)
NEGLIGIBLE_TORQUE_FRACTION = 1e-4
# and below this (Nm or N) whatever the others carry: round-off of a torque that is zero
NEGLIGIBLE_TORQUE_FLOOR = 1e-9


def negligible_torques(torque_rms: np.ndarray, joint_types,
                       fraction: float = NEGLIGIBLE_TORQUE_FRACTION) -> np.ndarray:
    """Per joint, whether its RMS gravity torque (Nm, N for a prismatic joint) is negligible:
    below ``fraction`` of the largest of the joints of its kind, or below
    NEGLIGIBLE_TORQUE_FLOOR."""
    torque_rms = np.asarray(torque_rms, dtype=float)
    revolute = np.array([t is JointType.REVOLUTE for t in joint_types])
    largest = np.array([float(torque_rms[revolute == kind].max(initial=0.0))
                        for kind in revolute])  # of each joint's kind
    return (torque_rms < fraction * largest) | (torque_rms < NEGLIGIBLE_TORQUE_FLOOR)


def _compliance_without_torque_is_n(found: Identifiability, space: ParameterSpace,
                                    torque_rms: np.ndarray) -> Identifiability:
    """``found`` with the compliances of no effect moved from '-' to N, and those of a
    negligible torque from I to N."""
    compliance = set(int(i) for i in space.compliance_indices)
    negligible = compliance & {space.n_chain + j for j in np.flatnonzero(
        negligible_torques(torque_rms, space.chain.joint_types))}
    moved = tuple(i for i in found.no_effect if i in compliance) + tuple(
        i for i in found.identifiable if i in negligible)
    if not moved:
        return found
    return replace(found, identifiable=tuple(i for i in found.identifiable if i not in moved),
                   not_identifiable=tuple(sorted(found.not_identifiable + moved)),
                   no_effect=tuple(i for i in found.no_effect if i not in moved),
                   rank=found.rank - sum(1 for i in moved if i in found.identifiable))


def _without_leading_constant(space: ParameterSpace) -> ParameterSpace:
    chain = space.chain
    first = chain.segments[0]
    if not first or isinstance(first[0], int):
        return space
    chain = replace(chain, segments=(first[1:],) + chain.segments[1:])
    return replace(space, chain=chain)


def _structure_key(space: ParameterSpace, kind: MeasurementKind, values: np.ndarray,
                   candidates: list[int], count: int, seed: int) -> tuple:
    """Every input of the structural analysis, as hashable values (no object identities)."""
    chain = space.chain
    segments = tuple(tuple(e if isinstance(e, int) else np.asarray(e.homogeneous).tobytes()
                           for e in segment) for segment in chain.segments)
    motions = tuple((p.kind.value, p.axis) for p in space.table)
    return (tuple(t.value for t in chain.joint_types), np.asarray(chain.lower).tobytes(),
            np.asarray(chain.upper).tobytes(), segments, motions, space.marker_ids, kind.value,
            np.asarray(values, dtype=float).tobytes(), tuple(int(c) for c in candidates),
            int(count), int(seed))


_CACHE_SIZE = 64
_STRUCTURAL_CACHE: dict[tuple, Identifiability] = {}  # insertion-ordered: oldest leaves first
