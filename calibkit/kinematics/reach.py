"""Unit sanity of target positions: a bound on how far a chain's tip can get from the
reference origin, and the check that targets (for ``ik`` and ``correct``) are plausible for
that reach in the length unit they were read with.

The bound is the sum of the segment translations at the nominal geometry (each rotation
keeps lengths, so by the triangle inequality the tip is never farther from the origin) plus
the largest travel of each prismatic joint. A target farther than ``FAR_FACTOR`` times the
bound is not a target of this robot (millimetres read as metres give a factor 1000); targets
that all lie within ``NEAR_SHARE`` of the bound from the origin sit inside the robot's base
(metres read as millimetres give a factor 1/1000).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from calibkit.errors import InputError
from calibkit.model.chain import JointType, KinematicChain
from calibkit.units import m_to_mm

FAR_FACTOR = 10.0
NEAR_SHARE = 0.01


def reach_bound_m(chain: KinematicChain) -> float:
    """An upper bound (m) on the distance of the tip from the reference origin: the nominal
    segments' lengths and :func:`prismatic_travel_m`."""
    nominal = chain.table.nominal()
    return sum(float(np.linalg.norm(chain.segment_transform(k, nominal).translation))
               for k in range(chain.n_joints + 1)) + prismatic_travel_m(chain)


def prismatic_travel_m(chain: KinematicChain) -> float:
    """The prismatic joints' largest limit magnitudes, summed (m; an infinite limit counts
    0): what :func:`reach_bound_m` adds to the segments' lengths."""
    total = 0.0
    for k, joint_type in enumerate(chain.joint_types):
        if joint_type is JointType.PRISMATIC:
            travel = max(abs(float(chain.lower[k])), abs(float(chain.upper[k])))
            total += travel if np.isfinite(travel) else 0.0
    return total


def check_target_units(targets: Sequence[pin.SE3], chain: KinematicChain, length_unit: str,
                       source: str | None = None,
                       line_numbers: Sequence[int] | None = None) -> None:
    """Raise :class:`InputError` (naming `length_unit`) when a target is farther than
    FAR_FACTOR times the reach bound, or all of them lie within NEAR_SHARE of it."""
    if not targets:
        return
    bound = reach_bound_m(chain)
    distances = np.array([float(np.hypot.reduce(t.translation)) for t in targets])  # 1e300 too
    far = np.flatnonzero(distances > FAR_FACTOR * bound)
    if len(far):
        i = int(far[0])
        raise InputError(
            f"target {distances[i]:.4g} m from the robot's base origin, more than "
            f"{FAR_FACTOR:g} times its reach ({bound:.3g} m; {len(far)} such target(s)): is "
            f"`length_unit` ({length_unit}) the unit of the file?", file=source,
            row=None if line_numbers is None else int(line_numbers[i]))
    if np.all(distances < NEAR_SHARE * bound):
        raise InputError(
            f"every target lies within {m_to_mm(NEAR_SHARE * bound):.3g} mm of the robot's base "
            f"origin ({NEAR_SHARE:.0%} of its reach {bound:.3g} m), inside the robot: is "
            f"`length_unit` ({length_unit}) the unit of the file?", file=source)
