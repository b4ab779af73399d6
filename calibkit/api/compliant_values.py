"""Chain parameter values that belong with identified joint compliances: a compliance
calibration's ``chain_values``, or :func:`~calibkit.read_parameters` of a parameters file with
compliance rows. Given to ``forward_kinematics``, ``inverse_kinematics`` or ``correct``
without their ``compliance``, they give the rigid robot's poses and joints: on a 210 kg arm at
its payload ``correct`` then missed its targets by 13 mm without a word (review r219), where
the command line always applies the compliances. Those calls warn of it.

The values are remembered by their bytes (the last few of the process), so a copy warns too,
and values edited by hand do not. Likewise (since 0.2.26) the chain values of a calibration
with joint gains given without ``joint_gains`` (review r226 H2: 1.6 mm RMS, 3.1 mm at worst,
on an IRB 6600 with gains of 250-800 ppm)."""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Callable

import numpy as np

from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.errors import CalibkitWarning

_KEPT = 64
_ORIGINS: OrderedDict[bytes, str] = OrderedDict()  # the values' bytes -> whose they are
_GAINED: OrderedDict[bytes, str] = OrderedDict()  # the same, of calibrations with gains


def _key(values: np.ndarray) -> bytes:
    return np.ascontiguousarray(values, dtype=float).tobytes()


def _remember(registry: OrderedDict[bytes, str], values: np.ndarray, origin: str) -> None:
    key = _key(values)
    registry.pop(key, None)
    registry[key] = origin
    while len(registry) > _KEPT:
        registry.popitem(last=False)


def remember_compliant_values(values: np.ndarray, origin: str) -> None:
    """Note that ``values`` (chain parameters, m and rad) are ``origin`` ("a compliance
    calibration's chain_values", "those of <file>"), which identified compliances."""
    _remember(_ORIGINS, values, origin)


def remember_gained_values(values: np.ndarray, origin: str) -> None:
    """Note that ``values`` are ``origin``, which identified joint gains (not all 0)."""
    _remember(_GAINED, values, origin)


def warn_of_ungained_use(values: np.ndarray | None, joint_gains: np.ndarray | None,
                         what: str) -> None:
    """A CalibkitWarning when ``values`` came with identified joint gains and no
    ``joint_gains`` is given: ``what`` are then those of joints that move as commanded."""
    _warn_of_use_without(_GAINED, values, joint_gains, lambda origin: (
        f"`values` are {origin}, which identified joint gains, but no `joint_gains` is "
        f"given: {what} are those of joints that move as commanded, without their scale "
        "errors (give joint_gains=calibration.joint_gains(), or read_joint_gains of the "
        "parameters file)"))


def warn_of_rigid_use(values: np.ndarray | None, compliance: JointCompliance | None,
                      what: str) -> None:
    """A CalibkitWarning when ``values`` came with identified compliances and no
    ``compliance`` is given: ``what`` (the poses, the joints) are then the rigid robot's."""
    _warn_of_use_without(_ORIGINS, values, compliance, lambda origin: (
        f"`values` are {origin}, which identified joint compliances, but no `compliance` "
        f"is given: {what} are the rigid robot's, without the deflection under gravity and "
        "the payload (give compliance=calibration.joint_compliance(setup), or "
        "read_compliance of the parameters file with the payload at use)"))


def _warn_of_use_without(registry: OrderedDict[bytes, str], values: np.ndarray | None,
                         given: object, message: Callable[[str], str]) -> None:
    """The CalibkitWarning ``message(origin)`` when ``values`` are in ``registry`` (whose
    they are) and what belongs with them is not ``given``; the caller's caller warned."""
    if given is not None or values is None:
        return
    origin = registry.get(_key(values))
    if origin is not None:
        warnings.warn(message(origin), CalibkitWarning, stacklevel=4)
