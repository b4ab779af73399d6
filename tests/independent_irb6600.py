"""An "actual" IRB 6600 coded apart from calibkit (plain numpy matrices of Eq. 3.9/3.10 and
scipy rotations), to make measured files that calibkit must explain."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

# Table 3.2 (mm, rad): a, d, alpha, theta offset, beta (None: no Hayati)
TABLE_3_2 = [(0.0, 780.0, 0.0, 0.0, None), (320.0, 0.0, -np.pi / 2, -np.pi / 2, None),
             (1075.0, 0.0, 0.0, 0.0, 0.0), (200.0, 1142.0, -np.pi / 2, 0.0, None),
             (0.0, 0.0, np.pi / 2, 0.0, None), (0.0, 200.0, -np.pi / 2, 0.0, None)]
TOOL = (0.0, 105.65, 0.0, -np.pi / 2)  # a, d, alpha, theta of L
LIMITS_DEG = np.array([[-180, 180], [-65, 85], [-180, 70], [-300, 300], [-120, 120],
                       [-360, 360]], dtype=float)


def homogeneous(rotation=None, translation=(0.0, 0.0, 0.0)):
    m = np.eye(4)
    m[:3, :3] = np.eye(3) if rotation is None else rotation
    m[:3, 3] = translation
    return m


def link(alpha, a, theta, d, beta=None):
    m = (homogeneous(Rotation.from_euler("x", alpha).as_matrix()) @ homogeneous(
        translation=(a, 0, 0)) @ homogeneous(Rotation.from_euler("z", theta).as_matrix())
        @ homogeneous(translation=(0, 0, d)))
    return m if beta is None else homogeneous(Rotation.from_euler("y", beta).as_matrix()) @ m


class ActualRobot:
    """Table 3.2 + random deviations of Table 5.1's size, a base transform (tracker_T_robot)
    and a tool offset after L; lengths in mm."""

    def __init__(self, rng, base_mm_rad=None, tool_mm_rad=None):
        self.links = []
        for a, d, alpha, theta, beta in TABLE_3_2:
            self.links.append((alpha + rng.normal(0, 2e-3), a + rng.normal(0, 1.5),
                               theta + rng.normal(0, 3e-3), d + rng.normal(0, 1.5),
                               None if beta is None else beta + rng.normal(0, 1e-3)))
        a, d, alpha, theta = TOOL
        self.tool = link(alpha + rng.normal(0, 1e-3), a + rng.normal(0, 0.5), theta, d)
        self.base = np.eye(4) if base_mm_rad is None else homogeneous(
            Rotation.from_rotvec(base_mm_rad[3:]).as_matrix(), base_mm_rad[:3])
        self.tool_offset = np.eye(4) if tool_mm_rad is None else homogeneous(
            Rotation.from_rotvec(tool_mm_rad[3:]).as_matrix(), tool_mm_rad[:3])

    def pose_mm(self, q):
        m = self.base.copy()
        for (alpha, a, theta, d, beta), qi in zip(self.links, q):
            m = m @ link(alpha, a, theta + qi, d, beta)
        return m @ self.tool @ self.tool_offset


def measured_file(robot: ActualRobot, joints, rng, sigma_mm, sigma_rad) -> str:
    """CSV in the INTERFACE.md format with Z-Y-X Euler angles and per-row sigmas."""
    lines = ["q1,q2,q3,q4,q5,q6,x,y,z,gx,gy,gz,sx,sy,sz,sgx,sgy,sgz"]
    for q in joints:
        m = robot.pose_mm(q)
        position = m[:3, 3] + rng.normal(0, sigma_mm, 3)
        rotation = Rotation.from_rotvec(rng.normal(0, sigma_rad, 3)).as_matrix() @ m[:3, :3]
        gz, gy, gx = Rotation.from_matrix(rotation).as_euler("ZYX")
        cells = [*q, *position, gx, gy, gz, *[sigma_mm] * 3, *[sigma_rad] * 3]
        lines.append(",".join(repr(float(v)) for v in cells))
    return "\n".join(lines) + "\n"


def random_joints(rng, count):
    return np.radians(rng.uniform(LIMITS_DEG[:, 0], LIMITS_DEG[:, 1], (count, 6)))


def frame_origins(q) -> np.ndarray:
    """Origins (m) of the base, the frames 1..6 and L of the nominal robot (Table 3.2)."""
    transform, origins = np.eye(4), [np.zeros(3)]
    for (a, d, alpha, theta, beta), qk in zip(TABLE_3_2, q):
        transform = transform @ link(alpha, a / 1000, theta + qk, d / 1000, beta)
        origins.append(transform[:3, 3].copy())
    a, d, alpha, theta = TOOL
    origins.append((transform @ link(alpha, a / 1000, theta, d / 1000))[:3, 3])
    return np.array(origins)


def frames(q) -> list[np.ndarray]:
    """Homogeneous transforms (m) of the base, the frames 1..6 and L of the nominal robot."""
    transform, out = np.eye(4), [np.eye(4)]
    for (a, d, alpha, theta, beta), qk in zip(TABLE_3_2, q):
        transform = transform @ link(alpha, a / 1000, theta + qk, d / 1000, beta)
        out.append(transform.copy())
    a, d, alpha, theta = TOOL
    out.append(transform @ link(alpha, a / 1000, theta, d / 1000))
    return out


def _axis_rotations(axis: int, angles: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations by ``angles`` (n,) about x (0), y (1) or z (2), from cos and sin."""
    c, s = np.cos(angles), np.sin(angles)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    m = np.tile(np.eye(4), (len(angles), 1, 1))
    m[:, i, i], m[:, i, j], m[:, j, i], m[:, j, j] = c, -s, s, c
    return m


def frame_origins_batch(joints: np.ndarray) -> np.ndarray:
    """:func:`frame_origins` of many joint vectors (n, 6) at once: (n, 8, 3), m (the same
    products of Eq. 3.9/3.10, one matrix per pose at each step)."""
    joints = np.asarray(joints, dtype=float)
    n = len(joints)

    def shift(x, z):
        m = np.tile(np.eye(4), (n, 1, 1))
        m[:, 0, 3], m[:, 2, 3] = x, z
        return m

    def links(alpha, a, theta, d, beta):
        m = (_axis_rotations(0, np.full(n, alpha)) @ shift(a, 0.0) @ _axis_rotations(2, theta)
             @ shift(0.0, d))
        return m if beta is None else _axis_rotations(1, np.full(n, beta)) @ m

    transform = np.tile(np.eye(4), (n, 1, 1))
    origins = [np.zeros((n, 3))]
    for k, (a, d, alpha, theta, beta) in enumerate(TABLE_3_2):
        transform = transform @ links(alpha, a / 1000, theta + joints[:, k], d / 1000, beta)
        origins.append(transform[:, :3, 3].copy())
    a, d, alpha, theta = TOOL
    origins.append((transform @ links(alpha, a / 1000, np.full(n, theta), d / 1000, None))
                   [:, :3, 3])
    return np.stack(origins, axis=1)
