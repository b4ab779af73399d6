"""SE3 helpers on top of Pinocchio: elementary motions, Z-Y-X Euler angles, pose error, and
the rotation logarithm and its Jacobian for many rotations at once.

Pinocchio's ``log3`` / ``Jlog3`` take one matrix per call; :func:`log3_batch` and
:func:`jlog3_batch` compute the same maps for a stack of n rotations in a few numpy passes
(the tests compare them with Pinocchio, near 0 and near pi too).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

_UNIT = np.eye(3)
# [w]x = sum_k w_k _SKEW[k] (as a (3, 9) matrix: w @ _SKEW is [w]x row by row)
_SKEW = np.array([[[0, 0, 0], [0, 0, -1], [0, 1, 0]],
                  [[0, 0, 1], [0, 0, 0], [-1, 0, 0]],
                  [[0, -1, 0], [1, 0, 0], [0, 0, 0]]], dtype=float).reshape(3, 9)
# below this angle (rad) theta / sin(theta) and the Jlog3 coefficients use their Taylor series
_SMALL_ANGLE = 1e-4
# above pi minus this (rad) the axis comes from the symmetric part of R, not from R - R^T
_NEAR_PI = 1e-2


def rot(axis: int, angle_rad: float) -> pin.SE3:
    """Rotation about the x (0), y (1) or z (2) axis as an SE3."""
    return pin.SE3(pin.exp3(_UNIT[axis] * angle_rad), np.zeros(3))


def trans(axis: int, length_m: float) -> pin.SE3:
    """Translation along the x (0), y (1) or z (2) axis as an SE3."""
    return pin.SE3(_UNIT, _UNIT[axis] * length_m)  # the identity rotation (SE3 copies it)


def rotation_between(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The smallest rotation taking direction ``u`` onto direction ``v`` (Pinocchio's
    ``Quaternion.FromTwoVectors``); the vectors need not be unit length."""
    return pin.Quaternion.FromTwoVectors(np.asarray(u, dtype=float),
                                         np.asarray(v, dtype=float)).matrix()


def rotation_from_euler_zyx(gx: float, gy: float, gz: float) -> np.ndarray:
    """R = Rz(gz) Ry(gy) Rx(gx) (thesis Eq. 4.15), angles in rad."""
    return pin.rpy.rpyToMatrix(gx, gy, gz)


def euler_zyx_from_rotation(rotation: np.ndarray) -> np.ndarray:
    """Inverse of :func:`rotation_from_euler_zyx`: (gx, gy, gz) in rad, gy in [-pi/2, pi/2]."""
    return pin.rpy.matrixToRpy(np.asarray(rotation, dtype=float))


def log3_batch(rotations: np.ndarray) -> np.ndarray:
    """u*alpha (n, 3) of rotations (n, 3, 3), alpha in [0, pi]: Pinocchio's ``log3`` per row.

    Away from pi the vector is theta / sin(theta) times the axial vector of (R - R^T) / 2, with
    theta = atan2(|axial|, (tr R - 1) / 2); near pi the axis is the dominant column of the
    symmetric part R + R^T - (tr R - 1) I = 2 (1 - cos theta) u u^T, signed by the axial vector.
    """
    r = np.asarray(rotations, dtype=float)
    axial = 0.5 * np.stack([r[:, 2, 1] - r[:, 1, 2], r[:, 0, 2] - r[:, 2, 0],
                            r[:, 1, 0] - r[:, 0, 1]], axis=1)
    cosine = 0.5 * (r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2] - 1.0)
    sine = np.sqrt(np.einsum("ni,ni->n", axial, axial))
    theta = np.arctan2(sine, cosine)
    small = theta < _SMALL_ANGLE
    ratio = np.where(small, 1.0 + theta * theta / 6.0, theta / np.where(small, 1.0, sine))
    out = axial * ratio[:, None]
    near_pi = np.flatnonzero(theta > np.pi - _NEAR_PI)
    if len(near_pi):
        out[near_pi] = _log3_near_pi(r[near_pi], axial[near_pi], cosine[near_pi],
                                     theta[near_pi])
    return out


def _log3_near_pi(r: np.ndarray, axial: np.ndarray, cosine: np.ndarray,
                  theta: np.ndarray) -> np.ndarray:
    symmetric = r + r.transpose(0, 2, 1) - 2.0 * cosine[:, None, None] * _UNIT
    rows = np.arange(len(r))
    column = np.argmax(np.einsum("nii->ni", symmetric), axis=1)
    axis = symmetric[rows, :, column]
    axis /= np.linalg.norm(axis, axis=1)[:, None]
    sign = np.where(np.einsum("ni,ni->n", axis, axial) < 0.0, -1.0, 1.0)
    return axis * (sign * theta)[:, None]


def jlog3_batch(log: np.ndarray) -> np.ndarray:
    """Pinocchio's ``Jlog3`` (n, 3, 3) at the logarithms ``log`` (n, 3) = u*theta:
    d log(R exp(v)) / dv = I + [w]x / 2 + (1/theta^2 - (1 + cos) / (2 theta sin)) [w]x^2."""
    w = np.asarray(log, dtype=float)
    theta = np.sqrt(np.einsum("ni,ni->n", w, w))
    small = theta < _SMALL_ANGLE
    safe = np.where(small, 1.0, theta)
    half_cot = 0.5 * safe / np.tan(0.5 * safe)  # theta sin / (2 (1 - cos)), no cancellation
    diagonal = np.where(small, 1.0 - theta * theta / 12.0, half_cot)
    outer = np.where(small, 1.0 / 12.0 + theta * theta / 720.0,
                     (1.0 - half_cot) / (safe * safe))
    jlog = (0.5 * w) @ _SKEW  # [w]x / 2, (n, 9)
    jlog += ((outer[:, None] * w)[:, :, None] * w[:, None, :]).reshape(-1, 9)
    jlog[:, ::4] += diagonal[:, None]  # the diagonal of a 3x3 block is every 4th of 9
    return jlog.reshape(-1, 3, 3)


def pose_from_xyz_euler(xyz_m: np.ndarray, euler_zyx_rad: np.ndarray) -> pin.SE3:
    """SE3 from a position (m) and Z-Y-X Euler angles (rad)."""
    return pin.SE3(rotation_from_euler_zyx(*euler_zyx_rad), np.asarray(xyz_m, dtype=float))
