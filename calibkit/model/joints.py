"""The actuated joints of a serial chain: names, motion types and limits, in one place."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

import numpy as np

# Where a joint has no limits, sampling (random designs, set-up checks) uses these.
UNBOUNDED_REVOLUTE_RAD = np.pi
UNBOUNDED_PRISMATIC_M = 1.0


class JointType(Enum):
    """Joint motion along the local z axis of its frame."""

    REVOLUTE = "revolute"
    PRISMATIC = "prismatic"


@dataclass(frozen=True, eq=False)
class Joints:
    """Joints 1..N from base to tip: ``lower``/``upper`` limits in rad (revolute) or m
    (prismatic), infinite where the joint has none; the arrays are read-only.
    ``fixed_names``: the URDF's fixed joints between base and tip, base to tip (not joints
    1..N: no joint value, and q1..qN skip them)."""

    names: tuple[str, ...]
    types: tuple[JointType, ...]
    lower: np.ndarray
    upper: np.ndarray
    fixed_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.names)
        if len(self.types) != n:
            raise ValueError(f"{n} joint names need {n} types, got {len(self.types)}")
        for name in ("lower", "upper"):
            array = np.array(getattr(self, name), dtype=float)
            if array.shape != (n,):
                raise ValueError(f"joint limits should have shape ({n},), got {array.shape}")
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    def __len__(self) -> int:
        return len(self.names)

    @property
    def revolute(self) -> np.ndarray:
        """Boolean per joint: revolute (else prismatic)."""
        return np.array([t is JointType.REVOLUTE for t in self.types])

    def sampling_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The limits, with +-UNBOUNDED_REVOLUTE_RAD / +-UNBOUNDED_PRISMATIC_M where a joint
        has none: where random configurations are drawn."""
        wide = np.where(self.revolute, UNBOUNDED_REVOLUTE_RAD, UNBOUNDED_PRISMATIC_M)
        return (np.where(np.isfinite(self.lower), self.lower, -wide),
                np.where(np.isfinite(self.upper), self.upper, wide))

    def within_limits(self, q: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """Boolean per configuration (rows of ``q``): all joints inside [lower, upper]."""
        q = np.atleast_2d(q)
        return np.all((q >= self.lower - tol) & (q <= self.upper + tol), axis=1)
