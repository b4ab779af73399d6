"""Arm configuration of any joint vector of a closed-form robot: the branch number of
:class:`~calibkit.kinematics.closed_form.SphericalWristIk` (4 * shoulder + 2 * elbow + wrist),
computed from the joint values themselves, not only for closed-form outputs.

Each of the three flags is the sign of a quantity of the nominal geometry, zero on the
singular boundary between two configurations:

- shoulder: the wrist centre's x coordinate in frame 1 (after joint 1), in m: > 0 (in front
  of axis 1) is 0, < 0 (behind it, the arm bent back over the base) is 1;
- elbow: sin(phi3 + psi), psi = atan2(d4, a4): the side of the lower arm's line (joint 2 to
  joint 3) the wrist centre lies on; > 0 (the side it has at q = 0) is 0, < 0 is 1; zero on
  the stretched and folded arm;
- wrist: sin(phi5): > 0 is 1, < 0 is 0; zero at the wrist singularity (theta5 = 0, where only
  theta4 + theta6 is defined).

Here phi_i = q_i + theta_i (the constant offsets of the MDH table). The branch of a joint
vector equals the branch under which ``SphericalWristIk.solve`` returns that same joint vector
(tested on random configurations). The flags are those of the joint values on the *nominal*
geometry, as a controller that knows only the nominal model sees them.

A quantity within ``BOUNDARY_TOL`` of zero is *on the boundary*: its flag is undefined (None)
and compatible with both neighbouring configurations; continuity there is left to the jump
check of the caller (``calibkit.workflows.correct``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calibkit.arguments import integer
from calibkit.kinematics.abb_confdata import Confdata
from calibkit.kinematics.closed_form import SphericalWristIk

# |quantity| below this (m for the shoulder, a sine for elbow and wrist) is on the boundary:
# numerical noise of a solution that lies on the singularity, not a configuration.
BOUNDARY_TOL = 1e-7
FLAG_NAMES = ("shoulder", "elbow", "wrist")
# turns of joint 3 that move a start off the stretched arm toward the asked elbow
ELBOW_NUDGES_RAD = (math.radians(0.5), math.radians(2.0))

Flags = tuple[int | None, int | None, int | None]


@dataclass(frozen=True)
class TargetConfiguration:
    """The arm configuration one target asks for: a closed-form ``branch`` (0..7) and, from
    ABB confdata, the ``quadrants`` (cf1, cf4, cf6) of axes 1, 4 and 6."""

    branch: int
    quadrants: tuple[int, int, int] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "branch", integer("branch", self.branch, 0, 7))

    @classmethod
    def from_confdata(cls, confdata: Confdata) -> TargetConfiguration:
        """The configuration ABB ``confdata`` asks for: its branch and quadrants."""
        return cls(confdata.branch, confdata.quadrants)


def branch_quantities(ik: SphericalWristIk, q: np.ndarray) -> tuple[float, float, float]:
    """(wrist centre x in frame 1 in m, sin(phi3 + psi), sin(phi5)) of joint values ``q``."""
    phi = [float(v) + offset for v, offset in zip(q, ik.offsets)]
    c3, s3 = math.cos(phi[2]), math.sin(phi[2])
    # the wrist centre in the plane of links 2-3, seen from joint 2 (closed_form._arm)
    vx = ik.a3 + ik.a4 * c3 - ik.d4 * s3
    vy = ik.a4 * s3 + ik.d4 * c3
    reach = math.cos(phi[1]) * vx - math.sin(phi[1]) * vy
    return ik.a2 + reach, math.sin(phi[2] + ik.psi), math.sin(phi[4])


def branch_flags(ik: SphericalWristIk, q: np.ndarray, tol: float = BOUNDARY_TOL) -> Flags:
    """(shoulder, elbow, wrist) flags of ``q``, each 0, 1 or None (on the boundary)."""
    shoulder, elbow, wrist = branch_quantities(ik, q)
    return (_flag(shoulder, tol, positive=0), _flag(elbow, tol, positive=0),
            _flag(wrist, tol, positive=1))


def flags_of_branch(branch: int) -> Flags:
    """The three flags of a branch number 0..7."""
    if not 0 <= branch <= 7:
        raise ValueError(f"a branch is 0..7, got {branch}")
    return (branch >> 2) & 1, (branch >> 1) & 1, branch & 1


def branch_number(flags: Flags, prefer: Flags = (None, None, None)) -> int:
    """The branch of ``flags``; an undefined flag takes ``prefer``'s, else 0 (as the closed
    form numbers the single branch of a singular wrist)."""
    bits = [f if f is not None else (p if p is not None else 0) for f, p in zip(flags, prefer)]
    return 4 * bits[0] + 2 * bits[1] + bits[2]


def branch_of(ik: SphericalWristIk, q: np.ndarray, prefer: Flags = (None, None, None)) -> int:
    """The branch number of joint values ``q`` (see :func:`branch_number` for boundaries)."""
    return branch_number(branch_flags(ik, q), prefer)


def changed_flags(asked: Flags, found: Flags) -> list[str]:
    """Names of the flags defined in both and different: a configuration change."""
    return [name for name, a, f in zip(FLAG_NAMES, asked, found)
            if a is not None and f is not None and a != f]


def _flag(value: float, tol: float, positive: int) -> int | None:
    if abs(value) <= tol:
        return None
    return positive if value > 0 else 1 - positive


def nudged_starts(ik: SphericalWristIk, q: np.ndarray, flags: Flags) -> list[np.ndarray]:
    """Starts for a numerical IK from closed-form solution ``q`` toward configuration
    ``flags``: a stretched arm (the elbow on its boundary, as the closed form clamps a pose
    beyond the nominal reach) is first turned by each of ELBOW_NUDGES_RAD at joint 3 toward
    the asked elbow, so that the refinement lands on that side; ``q`` itself comes last."""
    elbow = branch_flags(ik, q)[1]
    if elbow is not None or flags[1] is None:
        return [q]
    slope = math.cos(float(q[2]) + ik.offsets[2] + ik.psi)  # d sin(phi3 + psi) / d q3
    direction = math.copysign(1.0, slope) * (1.0 if flags[1] == 0 else -1.0)
    starts = []
    for step in ELBOW_NUDGES_RAD:
        nudged = np.array(q, dtype=float)
        nudged[2] += direction * step
        starts.append(nudged)
    return [*starts, q]


def mirrored_starts(ik: SphericalWristIk, q: np.ndarray, flags: Flags,
                    crossed: list[str]) -> list[np.ndarray]:
    """Starts toward configuration ``flags`` from a solution ``q`` that landed across the
    boundaries named in ``crossed`` (:func:`changed_flags`): across the wrist, its twin
    (q4 + pi, -phi5, q6 + pi; the same pose for a spherical wrist, nearly the same for a
    calibrated one); across the elbow, q3 turned by each of ELBOW_NUDGES_RAD back toward the
    asked side. Shoulder crossings get none (the closed form's own start is the best)."""
    start = np.array(q, dtype=float)
    if "wrist" in crossed:
        phi5 = float(start[4]) + ik.offsets[4]
        start[4] = -phi5 - ik.offsets[4]
        for k in (3, 5):  # the half turn that stays inside the joint's limits, if one does
            turned = [start[k] + math.pi, start[k] - math.pi]
            inside = [v for v in turned if ik.lower[k] <= v <= ik.upper[k]]
            start[k] = inside[0] if inside else turned[0]
    if "elbow" not in crossed:
        return [start]
    slope = math.cos(float(start[2]) + ik.offsets[2] + ik.psi)  # d sin(phi3 + psi) / d q3
    direction = math.copysign(1.0, slope) * (1.0 if flags[1] == 0 else -1.0)
    starts = []
    for step in ELBOW_NUDGES_RAD:
        nudged = start.copy()
        nudged[2] += direction * step
        starts.append(nudged)
    return starts
