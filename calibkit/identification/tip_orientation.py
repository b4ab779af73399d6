"""How well position data fix the calibrated tip frame's orientation.

Positions of one point per pose (or of markers close together) barely see the parameters that
only turn the tip frame: the wrist's last twists and offsets are then fitted with standard
errors of many mrad, and the calibrated tip frame's orientation, which fk and correct use, can
be worse than the nominal robot's (an IRB 6600 calibrated on x, y, z data: 45 mrad off, from
7 mrad before). The orientation's standard error per pose is the propagation of the
identified parameters' covariance through the tip rotation's derivative, the orientation rows
of the analytic identification Jacobian (:mod:`calibkit.identification.kinematic_jacobian`).
It takes the parameters that are not identified (fixed, or not identifiable from positions:
the tool's rotation, with markers the tool frame itself) as exact: they stay at their nominal
values, and their own error comes on top.
"""

from __future__ import annotations

import numpy as np

from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.model.chain import KinematicChain

# poses the standard error is evaluated at (evenly spread over the data beyond this)
MAX_POSES = 200
# a tip orientation known to worse than this (RMS over the poses, rad) is warned of
WARN_RAD = 1e-3


def tip_orientation_std_rad(chain: KinematicChain, values: np.ndarray, free: np.ndarray,
                            covariance: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Per configuration of ``joints`` (at most MAX_POSES of them, evenly spread), the
    standard error (rad, the norm over the three axes) of the tip frame's orientation of the
    chain at ``values``, from the ``covariance`` of the ``free`` parameters (those of the
    chain; other columns, markers and compliances, are left out)."""
    free = np.asarray(free)
    chain_columns = np.flatnonzero(free < len(chain.table))
    if len(chain_columns) == 0 or len(joints) == 0:
        return np.zeros(0)
    rows = np.unique(np.linspace(0, len(joints) - 1, min(len(joints), MAX_POSES)).astype(int))
    q = np.asarray(joints)[rows]
    # the tip's rotation-vector rate in the base frame per unit of each parameter
    derivative = KinematicJacobian(chain, values).evaluate(
        q, free[chain_columns]).jacobian[:, 3:, :]  # type: ignore[index]
    block = covariance[np.ix_(chain_columns, chain_columns)]
    variance = np.einsum("nij,jk,nik->n", derivative, block, derivative)
    return np.sqrt(np.maximum(variance, 0.0))


def tip_orientation_rms(std_rad: np.ndarray | None) -> float | None:
    """The RMS over the poses of :func:`tip_orientation_std_rad` (rad); None for none."""
    if std_rad is None or len(std_rad) == 0:
        return None
    return float(np.sqrt(np.mean(np.square(std_rad))))


def tip_orientation_warning(std_rad: np.ndarray, tip_name: str) -> str | None:
    """The warning for position data whose calibrated tip orientation is known to worse
    than WARN_RAD (RMS over the poses), or None."""
    rms = tip_orientation_rms(std_rad)
    if rms is None or rms <= WARN_RAD:
        return None
    return (f"position data do not fix the orientation of the calibrated tip frame "
            f"'{tip_name}': the identified parameters leave it {1e3 * rms:.3g} mrad RMS "
            f"(standard error over the identification poses, {1e3 * float(std_rad.max()):.3g} "
            "mrad at worst; the parameters positions cannot identify, such as the tool's "
            "rotation, stay nominal and add their own error), so the orientations of fk and "
            "correct, and a tool mounted later, carry it; a 6-DoF probe calibrates the "
            "orientation (markers spread on the tool fix the wrist's, not the tool frame's)")


def recorded_tip_orientation_warning(std_rad: float | None, source: str) -> str | None:
    """The warning for parameters (``source``) whose record (parameters.json) states the tip
    orientation's standard error ``std_rad`` (rad, RMS) above WARN_RAD, or None: the
    orientations computed with them (fk, correct's targets) carry it."""
    if std_rad is None or std_rad <= WARN_RAD:
        return None
    return (f"{source}: calibrated on position data that fix the tip frame's orientation to "
            f"{1e3 * std_rad:.3g} mrad only (standard error of the identified parameters, RMS "
            "over its poses): the orientations computed with it carry that error")
