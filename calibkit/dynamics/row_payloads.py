"""Per pose, the payload it was measured with: the rows of a data set measured in sessions
with different payloads (mass and centre of mass in the chain's tip frame; since 0.2.25).
Light on imports: measurement sets carry it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.errors import InvalidOption

# payloads that round to the same multiple of these (kg, m) are one (a session's)
SAME_PAYLOAD_KG, SAME_PAYLOAD_M = 1e-6, 1e-6


@dataclass(frozen=True, eq=False)
class RowPayloads:
    """Per pose, the payload it was measured with: ``mass_kg`` (n,) >= 0 and
    ``com_tip_m`` (n, 3), its centre of mass in the chain's tip frame (m)."""

    mass_kg: np.ndarray
    com_tip_m: np.ndarray

    def __post_init__(self) -> None:
        mass = np.array(self.mass_kg, dtype=float).reshape(-1)
        com = np.array(self.com_tip_m, dtype=float)
        if com.shape != (len(mass), 3) or not np.all(np.isfinite(mass)) \
                or not np.all(np.isfinite(com)) or np.any(mass < 0):
            raise InvalidOption("payload", f"{mass.shape} masses, {com.shape} centres",
                                "per pose a mass >= 0 (kg) and a centre of mass (3, m)")
        mass.setflags(write=False)
        com.setflags(write=False)
        object.__setattr__(self, "mass_kg", mass)
        object.__setattr__(self, "com_tip_m", com)

    def __len__(self) -> int:
        return len(self.mass_kg)

    def sessions(self) -> tuple[list[tuple[float, tuple[float, float, float]]], np.ndarray]:
        """(the distinct payloads (kg, centre of mass m) in order of first appearance, the
        index into them of each row)."""
        if not len(self):
            return [], np.zeros(0, dtype=int)
        keys = np.round(np.column_stack([self.mass_kg / SAME_PAYLOAD_KG,
                                         self.com_tip_m / SAME_PAYLOAD_M])).astype(np.int64)
        _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
        order = np.argsort(first)  # the payloads in order of first appearance
        rank = np.empty_like(order)
        rank[order] = np.arange(len(order))
        index = rank[np.asarray(inverse).reshape(-1)]
        distinct = []
        for row in first[order]:
            x, y, z = (float(v) for v in self.com_tip_m[row])
            distinct.append((float(self.mass_kg[row]), (x, y, z)))
        return distinct, index

    @property
    def n_payloads(self) -> int:
        """The number of distinct payloads."""
        return len(self.sessions()[0])

    def subset(self, indices) -> RowPayloads:
        """The rows ``indices`` (an index array or a slice)."""
        return RowPayloads(self.mass_kg[indices], self.com_tip_m[indices])

    def cycled(self, count: int) -> RowPayloads:
        """``count`` rows taking the distinct payloads in turn (a random design's, for the
        structure of a model fitted to data of these payloads)."""
        distinct, _ = self.sessions()
        pick = [distinct[i % len(distinct)] for i in range(count)]
        return RowPayloads(np.array([m for m, _ in pick]).reshape(-1),
                           np.array([c for _, c in pick]).reshape(-1, 3))
