"""Closed-form starting values: the base frame by rigid registration of the nominal model's
points to the measured ones, the marker offsets by linear least squares (they enter the model
linearly once the base is fixed), alternated until they settle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.parametric import ParametricModel
from calibkit.registration import rigid_fit


@dataclass(frozen=True, eq=False)
class InitialGuess:
    """``measurement_T_robot``: pose of the robot reference frame in the measurement frame;
    ``marker_offsets``: (K, 3) in frame L, m."""

    measurement_T_robot: pin.SE3
    marker_offsets: np.ndarray
    iterations: int


def initial_guess(chain: KinematicChain, values: np.ndarray, measurements: MeasurementSet,
                  base_known: bool, iterations: int = 50) -> InitialGuess:
    """Base (unless ``base_known``) and marker offsets that best explain the measurements
    with the chain at ``values``."""
    positions, rotations = ParametricModel(chain, values).fk_batch(measurements.joints)
    measured = measurements.positions  # (n, K, 3)
    k_markers = measured.shape[1]
    offsets = np.zeros((k_markers, 3))
    base = pin.SE3.Identity()
    pose = measurements.kind is MeasurementKind.POSE
    done = 0
    for _ in range(iterations):
        done += 1
        predicted = positions[:, None, :] + np.einsum("nij,kj->nki", rotations, offsets)
        if not base_known:
            base = rigid_fit(predicted.reshape(-1, 3), measured.reshape(-1, 3))
        if pose:
            break
        in_robot = (measured - base.translation) @ base.rotation  # B^-1 P
        previous = offsets
        offsets = np.einsum("nji,nkj->ki", rotations, in_robot - positions[:, None, :]) / len(
            positions)
        if np.max(np.abs(offsets - previous)) < 1e-12:
            break
    return InitialGuess(base, offsets, done)


# Markers all within this of the last joint's axis (m) may be on it (the flange centre, a
# tool point on the axis), the guess off it by the robot's own errors (1.4 mm on an IRB 6600
# with Table 5.1's deviations, a marker on the axis): :func:`on_last_axis`.
MARKER_NEAR_AXIS_M = 5e-3


def on_last_axis(chain: KinematicChain, values: np.ndarray, offsets: np.ndarray,
                 within_m: float = MARKER_NEAR_AXIS_M) -> np.ndarray | None:
    """``offsets`` (K, 3, frame L, m) moved onto the last joint's axis (revolute) if every
    one is within ``within_m`` of it; None if not. A marker on the axis does not move with
    the last joint: the analysis at a start microns or millimetres off it calls the link's
    parameters identifiable (a6 and alpha6 of an IRB 6600) and the fit wanders; from the
    axis itself they are not identifiable, as they are not from such data."""
    if not len(offsets) or chain.joint_types[-1] is not JointType.REVOLUTE:
        return None
    last_T_tip = chain.segment_transform(chain.n_joints, values)
    point = last_T_tip.actInv(np.zeros(3))  # the axis (z of the last joint frame) in L
    direction = last_T_tip.rotation.T @ np.array([0.0, 0.0, 1.0])
    along = (offsets - point) @ direction
    on_axis = point + np.outer(along, direction)
    if np.max(np.linalg.norm(offsets - on_axis, axis=1)) >= within_m:
        return None
    return on_axis
