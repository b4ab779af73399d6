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
from calibkit.model.segment_change import ANOTHER_FRAME_M, ANOTHER_FRAME_RAD
from calibkit.registration import rigid_fit


@dataclass(frozen=True, eq=False)
class InitialGuess:
    """``measurement_T_robot``: pose of the robot reference frame in the measurement frame;
    ``marker_offsets``: (K, 3) in frame L, m; ``tip_T_tool``: for pose data, where the
    measured frame is on the chain's tip frame when that is another frame (more than
    ANOTHER_FRAME_M or ANOTHER_FRAME_RAD away: a probe mounted turned or offset and not in
    the URDF), else None (the tip frame is the measured one, up to the robot's errors)."""

    measurement_T_robot: pin.SE3
    marker_offsets: np.ndarray
    iterations: int
    tip_T_tool: pin.SE3 | None = None


def initial_guess(chain: KinematicChain, values: np.ndarray, measurements: MeasurementSet,
                  base_known: bool, iterations: int = 50) -> InitialGuess:
    """Base (unless ``base_known``) and marker offsets that best explain the measurements
    with the chain at ``values``; for pose data also the measured frame on the tip frame
    (``tip_T_tool``), when it is another frame."""
    positions, rotations = ParametricModel(chain, values).fk_batch(measurements.joints)
    measured = measurements.positions  # (n, K, 3), NaN: a marker not seen
    pose = measurements.kind is MeasurementKind.POSE
    base, offsets, done = _alternated(positions, rotations, measured, base_known, iterations,
                                      fit_offsets=not pose, seen=measurements.seen_mask())
    if not pose:
        return InitialGuess(base, offsets, done)
    tool = _tool_on_tip(positions, rotations, measurements, base_known, iterations)
    return InitialGuess(base, offsets, done) if tool is None else \
        InitialGuess(tool[0], offsets, done, tool[1])


def _alternated(positions: np.ndarray, rotations: np.ndarray, measured: np.ndarray,
                base_known: bool, iterations: int, fit_offsets: bool,
                seen: np.ndarray | None = None) -> tuple[pin.SE3, np.ndarray, int]:
    """(base, offsets (K, 3) in frame L, iterations): the rigid fit of the base (unless
    ``base_known``) alternated with the offsets' linear least squares (``fit_offsets``;
    else the offsets are zero and the base fitted once), over the points ``seen`` (n, K;
    default all)."""
    seen = np.ones(measured.shape[:2], dtype=bool) if seen is None else seen
    offsets = np.zeros((measured.shape[1], 3))
    base = pin.SE3.Identity()
    done = 0
    for _ in range(iterations):
        done += 1
        predicted = positions[:, None, :] + np.einsum("nij,kj->nki", rotations, offsets)
        if not base_known:
            base = rigid_fit(predicted[seen], measured[seen])
        if not fit_offsets:
            break
        in_robot = (measured - base.translation) @ base.rotation  # B^-1 P
        previous = offsets
        in_tip = np.einsum("nji,nkj->nki", rotations, in_robot - positions[:, None, :])
        offsets = np.where(seen[..., None], in_tip, 0.0).sum(axis=0) / seen.sum(axis=0)[:, None]
        if np.max(np.abs(offsets - previous)) < 1e-12:
            break
    return base, offsets, done


def _tool_on_tip(positions: np.ndarray, rotations: np.ndarray, measurements: MeasurementSet,
                 base_known: bool, iterations: int) -> tuple[pin.SE3, pin.SE3] | None:
    """(base, tip_T_tool) of pose data whose measured frame is another frame than the tip's
    (ANOTHER_FRAME_M / ANOTHER_FRAME_RAD), else None. The frame's origin is found as a
    marker's offset is (alternated with the base); its rotation R_t from the measured ones
    R_i = R_b R_tip,i R_t given the base: the rotation nearest the mean of
    R_tip,i^T R_b^T R_i (an SVD projection). Without it the fit had to turn a joint zero by
    the probe's mounting angle (78 deg on a TALOS hand), and refused the data."""
    base, offsets, _ = _alternated(positions, rotations, measurements.positions, base_known,
                                   iterations, fit_offsets=True)
    mean = np.einsum("nji,jk,nkl->il", rotations, base.rotation.T,
                     measurements.pose_rotations())
    u, _, vt = np.linalg.svd(mean)
    rotation = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
    tool = pin.SE3(rotation, offsets[0])
    if np.linalg.norm(offsets[0]) <= ANOTHER_FRAME_M and \
            np.linalg.norm(pin.log3(rotation)) <= ANOTHER_FRAME_RAD:
        return None
    return base, tool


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


def trailing_axes(chain: KinematicChain, values: np.ndarray, offsets: np.ndarray,
                  within_m: float = MARKER_NEAR_AXIS_M) -> tuple[int, ...]:
    """The last joints (1-based, base to tip) whose axes pass within ``within_m`` of every
    marker of ``offsets`` (K, 3, frame L, m): joint N if they are near its axis, N-1 too if
    they are also near that one's, and so on down to the first revolute joint that does not
    pass through them. A point on the axes of joints k..N does not move with any of them
    (the wrist centre of a spherical wrist is on those of joints 4, 5 and 6), so their
    offsets (theta) and what only they carry are not seen from it; the axes are taken with
    the joints after them at zero (a point on them is where they are at any value)."""
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    joints: list[int] = []
    if not offsets.size:
        return ()
    k_T_tip = pin.SE3.Identity()
    for k in range(chain.n_joints, 0, -1):
        k_T_tip = chain.segment_transform(k, values) * k_T_tip
        if chain.joint_types[k - 1] is not JointType.REVOLUTE:
            break
        point = k_T_tip.actInv(np.zeros(3))  # joint k's axis (z of its frame) in L
        direction = k_T_tip.rotation.T @ np.array([0.0, 0.0, 1.0])
        relative = offsets - point
        off_axis = relative - np.outer(relative @ direction, direction)
        if np.max(np.linalg.norm(off_axis, axis=1)) >= within_m:
            break
        joints.append(k)
    return tuple(reversed(joints))


def on_trailing_axes(chain: KinematicChain, values: np.ndarray, offsets: np.ndarray,
                     within_m: float = MARKER_NEAR_AXIS_M
                     ) -> tuple[np.ndarray, tuple[int, ...]] | None:
    """(``offsets`` moved onto the axes of :func:`trailing_axes`, those joints) when the
    markers are all near the last joint's axis; None if not. On one axis, as
    :func:`on_last_axis`; on several (the wrist centre of a spherical wrist), onto the point
    nearest to all of them (where they cross): from there every parameter that only those
    joints' motions carry has no effect, as it has none on such data, where a start a few
    microns off it had made theta4 and theta5 "identifiable" and sent the fit to values no
    calibration gives."""
    joints = trailing_axes(chain, values, offsets, within_m)
    if not joints:
        return None
    offsets = np.atleast_2d(np.asarray(offsets, dtype=float))
    if len(joints) == 1:
        moved = on_last_axis(chain, values, offsets, within_m)
        return None if moved is None else (moved, joints)
    projectors, points = [], []
    k_T_tip = pin.SE3.Identity()
    for k in range(chain.n_joints, joints[0] - 1, -1):
        k_T_tip = chain.segment_transform(k, values) * k_T_tip
        direction = k_T_tip.rotation.T @ np.array([0.0, 0.0, 1.0])
        projectors.append(np.eye(3) - np.outer(direction, direction))
        points.append(k_T_tip.actInv(np.zeros(3)))
    normal = np.sum(projectors, axis=0)
    moved = np.array([offset + np.linalg.pinv(normal) @ np.sum(
        [p @ (c - offset) for p, c in zip(projectors, points)], axis=0) for offset in offsets])
    return moved, joints


def joints_phrase(joints: tuple[int, ...]) -> str:
    """'joint 6', or 'joints 5 and 6 (where they cross)', 'joints 4, 5 and 6 (where they
    cross: the wrist centre)'."""
    if len(joints) == 1:
        return f"joint {joints[0]}"
    where = "where they cross: the wrist centre" if len(joints) >= 3 else "where they cross"
    return f"joints {', '.join(str(j) for j in joints[:-1])} and {joints[-1]} ({where})"
