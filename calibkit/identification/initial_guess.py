"""Closed-form starting values: the base frame by rigid registration of the nominal model's
points to the measured ones, the marker offsets by linear least squares (they enter the model
linearly once the base is fixed), alternated until they settle."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import KinematicChain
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
