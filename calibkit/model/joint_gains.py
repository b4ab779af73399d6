"""Joint gains (since 0.2.26): each chain joint's scale error k_j, the joint moving
(1 + k_j) q_j where the controller commands q_j (a gear ratio or an encoder's counts per turn
off by a fraction, a linear axis's screw pitch or rack). The joint's zero is its offset
(theta_j or d_j of the chain); the gain is what grows with the joint's value, so a linear
track 0.05 % long is 3 mm off at 6 m, which no geometric parameter takes.

Names gain1..gainN in chain order; dimensionless inside, ppm in files."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.parameters import MotionKind, Parameter, Quantity

JOINT_GAIN_LINK = "joint gain"  # the ``link`` of the gain parameters gain1..gainN
_GAIN_NAME = re.compile(r"gain(\d+)")


def is_gain_name(name: str) -> bool:
    """Whether ``name`` is a joint gain's (gain1, gain2, ...)."""
    return _GAIN_NAME.fullmatch(name) is not None


def gain_table(chain: KinematicChain) -> tuple[Parameter, ...]:
    """The gains gain1..gainN of ``chain``'s joints, nominally 0: each has its joint's motion
    (about or along z) and the joint-gain quantity."""
    return tuple(Parameter(f"gain{k + 1}", MotionKind.ROTATION if kind is JointType.REVOLUTE
                           else MotionKind.TRANSLATION, 2, 0.0, JOINT_GAIN_LINK,
                           Quantity.JOINT_GAIN)
                 for k, kind in enumerate(chain.joint_types))


@dataclass(frozen=True, eq=False)
class JointGains:
    """The gains k (N,) of a chain's joints (dimensionless): the joints move (1 + k) q for
    commanded q (rad, m)."""

    values: np.ndarray

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=float).reshape(-1)
        if not np.all(np.isfinite(values)):
            raise ValueError(f"joint gains must be finite, got {values}")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @property
    def factors(self) -> np.ndarray:
        """1 + k per joint: d (joint moved) / d (joint commanded)."""
        return 1.0 + self.values

    def moved(self, q: np.ndarray) -> np.ndarray:
        """The joints (rad, m) that commanded ``q`` (N,) or (n, N) move to, same shape."""
        return np.asarray(q, dtype=float) * self.factors
