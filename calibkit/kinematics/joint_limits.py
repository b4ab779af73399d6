"""Which joints of a configuration lie past their limits, by how much, and how a message names
them (a revolute angle by its turn nearest the limit it passes; a continuous joint never)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calibkit.kinematics.angles import TWO_PI
from calibkit.model.chain import JointType, KinematicChain
from calibkit.units import m_to_mm


@dataclass(frozen=True)
class LimitViolation:
    """Joint ``joint`` (0-based) at ``value`` (rad or m), past its ``limit`` (the lower one
    where ``value`` is below it)."""

    joint: int
    value: float
    limit: float

    @property
    def excess(self) -> float:
        """How far (rad or m) past the limit."""
        return abs(self.value - self.limit)

    @property
    def below(self) -> bool:
        """Whether past the lower limit."""
        return self.value < self.limit


def limit_violations(q: np.ndarray, chain: KinematicChain, tol: float = 1e-12
                     ) -> list[LimitViolation]:
    """The joints of ``q`` (rad, m) past their limits by more than ``tol``. A revolute angle
    with no turn (2 pi k) inside its range is past the limit its nearest turn is nearer
    (``value`` that turn)."""
    found = []
    for k, joint_type in enumerate(chain.joint_types):
        lower, upper, value = float(chain.lower[k]), float(chain.upper[k]), float(q[k])
        if joint_type is JointType.REVOLUTE and math.isfinite(lower) and math.isfinite(upper):
            turned = lower + (value - lower) % TWO_PI  # in [lower, lower + 2 pi)
            if turned <= upper + tol or turned >= lower + TWO_PI - tol:
                continue
            if turned - upper <= lower + TWO_PI - turned:
                found.append(LimitViolation(k, turned, upper))
            else:
                found.append(LimitViolation(k, turned - TWO_PI, lower))
        elif value < lower - tol:
            found.append(LimitViolation(k, value, lower))
        elif value > upper + tol:
            found.append(LimitViolation(k, value, upper))
    return found


def described_violation(violation: LimitViolation, chain: KinematicChain) -> str:
    """'q1 = -0.0034 mm, 0.00339 mm below its lower limit 0.0000 mm' (deg for a revolute
    joint)."""
    k = violation.joint
    revolute = chain.joint_types[k] is JointType.REVOLUTE

    def value(v: float) -> str:
        return f"{math.degrees(v):.4f} deg" if revolute else f"{m_to_mm(v):.4f} mm"

    def size(v: float) -> str:
        return f"{math.degrees(v):.3g} deg" if revolute else f"{m_to_mm(v):.3g} mm"

    side = "below its lower" if violation.below else "above its upper"
    return (f"q{k + 1} = {value(violation.value)}, {size(violation.excess)} {side} limit "
            f"{value(violation.limit)}")
