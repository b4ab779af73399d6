"""Fold a chain's constant base transform into its six base parameters, so that a parameter
file alone describes the model (Trans(x, y, z) Rot(x, rx) Rot(y, ry) Rot(z, rz)); the tool
parameters' transform and the constant after them, read the same way."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.model.chain import KinematicChain

BASE_NAMES = ("base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz")
TOOL_NAMES = ("tool_x", "tool_y", "tool_z", "tool_rx", "tool_ry", "tool_rz")


def fold_base(chain: KinematicChain, values: np.ndarray,
              onto: pin.SE3 | None = None) -> np.ndarray:
    """``values`` with base_x..base_rz carrying base_fixed * (base perturbation) exactly, for
    the same chain with the base_fixed ``onto`` instead (default identity): the robot's own
    base_fixed, e.g. the small tilt that puts its first joint axis on the base's z, when
    ``chain`` has a measurement frame guessed in front of it."""
    leading = base_fixed_of(chain)
    relative = leading if onto is None else onto.actInv(leading)
    if relative.isIdentity(1e-15):
        return np.array(values, dtype=float)
    index = [chain.table.index(n) for n in BASE_NAMES]
    transform = relative
    for k in index:
        transform = transform * chain.table[k].transform(values[k])
    folded = np.array(values, dtype=float)
    folded[index] = base_parameters(transform)
    return folded


def base_fixed_of(chain: KinematicChain) -> pin.SE3:
    """The constant transform in front of ``chain``'s base parameters (identity if none)."""
    constants = [e for e in chain.segments[0] if not isinstance(e, int)]
    return constants[0] if constants else pin.SE3.Identity()


def tool_fixed_of(chain: KinematicChain) -> pin.SE3:
    """The constant transform after ``chain``'s tool parameters (identity if none)."""
    last = chain.segments[-1][-1]
    return last if isinstance(last, pin.SE3) else pin.SE3.Identity()


def base_transform(chain: KinematicChain, values: np.ndarray) -> pin.SE3:
    """base_fixed Trans(base_x, base_y, base_z) Rot(x, base_rx) Rot(y, base_ry)
    Rot(z, base_rz) of ``values`` (m, rad): joint 1's frame at zero joint value, without its
    own MDH transform, in ``chain``'s base frame (the measurement frame, when a base is
    identified)."""
    return _times_parameters(base_fixed_of(chain), chain, values, BASE_NAMES)


def tool_transform(chain: KinematicChain, values: np.ndarray) -> pin.SE3:
    """Trans(tool_x, tool_y, tool_z) Rot(x, tool_rx) Rot(y, tool_ry) Rot(z, tool_rz) of
    ``values`` (m, rad): the tool parameters' part of the last segment, before tool_fixed."""
    return _times_parameters(pin.SE3.Identity(), chain, values, TOOL_NAMES)


def _times_parameters(transform: pin.SE3, chain: KinematicChain, values: np.ndarray,
                      names: tuple[str, ...]) -> pin.SE3:
    """``transform`` times the elementary transforms of the parameters ``names``, in order."""
    for name in names:
        k = chain.table.index(name)
        transform = transform * chain.table[k].transform(float(values[k]))
    return transform


def fold_base_jacobian(chain: KinematicChain, values: np.ndarray, onto: pin.SE3 | None = None,
                       step: float = 1e-7) -> np.ndarray:
    """d (folded base_x..base_rz) / d (base_x..base_rz of ``chain``) at ``values``, (6, 6),
    by central differences of :func:`fold_base` (smooth away from the ry = +-90 deg
    singularity; truncation error ~ step^2; the angles' differences modulo a turn). The
    covariance of the folded base parameters is J C J^T with C that of the chain's own."""
    index = [chain.table.index(n) for n in BASE_NAMES]
    jacobian = np.empty((6, 6))
    for column, k in enumerate(index):
        plus, minus = np.array(values, dtype=float), np.array(values, dtype=float)
        plus[k] += step
        minus[k] -= step
        change = fold_base(chain, plus, onto)[index] - fold_base(chain, minus, onto)[index]
        # the angles (arctan2's, in (-pi, pi]) across the cut at +-pi differ by a turn: a
        # tracker facing the robot (base_rz near pi) had a base_rz standard error of 90 rad
        # and a predicted tool error of 140 m (review r226e H1)
        change[3:] = (change[3:] + np.pi) % (2 * np.pi) - np.pi
        jacobian[:, column] = change / (2 * step)
    return jacobian


def base_parameters(transform: pin.SE3) -> np.ndarray:
    """(x, y, z, rx, ry, rz) with transform = Trans(x, y, z) Rot(x, rx) Rot(y, ry) Rot(z, rz)
    (m, rad): the base_* parameters that carry ``transform``."""
    r = transform.rotation
    cos_ry = np.hypot(r[1, 2], r[2, 2])
    if cos_ry < 1e-6:
        raise NumericalError("the measurement frame is turned 90 deg about the robot's y axis: "
                             "base_rx..base_rz cannot carry it; register the frame first "
                             "(`registration`)")
    angles = (np.arctan2(-r[1, 2], r[2, 2]), np.arctan2(r[0, 2], cos_ry),
              np.arctan2(-r[0, 1], r[0, 0]))
    return np.array([*transform.translation, *angles])
