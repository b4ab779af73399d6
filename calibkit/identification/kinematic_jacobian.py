"""Tip poses and the analytic identification Jacobian (Eq. 4.19-4.23) for many configurations.

Every parameter is an elementary motion acting in a frame F that is fixed to one joint frame
(``F = oMi[j] S`` with S constant for given parameter values). A rotation about the local axis
e moves the tip like a joint about the world axis ``a = R_F e`` through ``p_F``: position column
``a x (p_L - p_F)``, orientation column ``a``; a translation gives ``[a; 0]``. Theta and d
columns are thus ``[z_i x d_iL; z_i]`` and ``[z_i; 0]``, alpha and a ``[x_(i-1) x d_(i-1)L;
x_(i-1)]`` and ``[x_(i-1); 0]``, beta ``[y_(i-1) x d_(i-1)L; y_(i-1)]`` as in the thesis. No
finite differences.

The forward kinematics is the same product of placements and z-axis joint motions as
Pinocchio's ``forwardKinematics``, evaluated for all configurations at once in numpy (one
Pinocchio call per configuration costs ~10 us, 0.1 s for 10,000 candidate poses); the tests
compare it with Pinocchio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.segment_products import IDENTITY4


@dataclass(frozen=True, eq=False)
class TipKinematics:
    """Tip poses and their Jacobian for n configurations, world (reference) frame, SI units.

    ``jacobian[i, :3, c]`` is d p_L / d parameter ``columns[c]`` (all parameters of the table
    unless columns were chosen), ``jacobian[i, 3:, c]`` the rotation vector rate
    (R(p + dp) = exp(omega) R(p)). ``joint_jacobian[i, :, j]`` is the same for joint j's value
    (rad or m): ``[z_j x (p_L - p_j); z_j]`` for a revolute joint, ``[z_j; 0]`` for a
    prismatic one (the tip Jacobian in the world frame at the tip point); None unless asked.
    """

    positions: np.ndarray  # (n, 3) m
    rotations: np.ndarray  # (n, 3, 3)
    jacobian: np.ndarray | None  # (n, 6, len(columns))
    joint_jacobian: np.ndarray | None = None  # (n, 6, N)


class KinematicJacobian:
    """Evaluator of :class:`TipKinematics` for ``chain`` at parameter values set by
    :meth:`set_values` (the chain itself is never modified)."""

    def __init__(self, chain: KinematicChain, values: np.ndarray | None = None) -> None:
        self.chain = chain
        n_params = len(chain.table)
        self._products = products = chain.segment_products
        self.segment_of = products.segment_of
        self.is_rotation = products.is_rotation
        self._axis = products.axis
        self._position_of = products.position_of
        self._revolute = [t is JointType.REVOLUTE for t in chain.joint_types]
        self.local_axis = np.zeros((n_params, 3))  # S_R e, in the joint frame
        self.local_origin = np.zeros((n_params, 3))  # S_p, in the joint frame
        self._placements = np.zeros((chain.n_joints + 1, 4, 4))
        self._values: np.ndarray | None = None
        self.set_values(chain.check_values(values))

    def set_values(self, values: np.ndarray) -> None:
        """Place the joints and the elementary frames for ``values`` (m, rad)."""
        values = np.asarray(values, dtype=float)
        if self._values is not None and np.array_equal(values, self._values):
            return
        placements, before = self._products.evaluate(values, before=True)
        assert before is not None
        self._placements[:] = placements
        frames = before[self.segment_of, self._position_of]  # each parameter's frame S
        self.local_axis = frames[np.arange(len(values)), :3, self._axis]
        self.local_origin = frames[:, :3, 3].copy()
        self._values = values.copy()

    def evaluate(self, q: np.ndarray, columns: np.ndarray | None = None,
                 jacobian: bool = True, joints: bool = False) -> TipKinematics:
        """Tip poses and Jacobian at configurations ``q`` (n, N); ``columns``: indices of the
        parameters whose Jacobian columns are wanted (default all); ``joints``: also the
        Jacobian with respect to the joint values. Large n is evaluated in blocks of
        :data:`BLOCK_POSES` so that the temporaries stay small."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n = len(q)
        columns = np.arange(len(self.segment_of)) if columns is None else \
            np.asarray(columns, dtype=int)
        positions = np.empty((n, 3))
        rotations = np.empty((n, 3, 3))
        out = np.empty((n, 6, len(columns))) if jacobian else None
        plan = self._column_plan(columns) if jacobian else None
        out_joints = np.zeros((n, 6, self.chain.n_joints)) if joints else None
        for first in range(0, max(n, 1), BLOCK_POSES):
            block = slice(first, min(first + BLOCK_POSES, n))
            self._evaluate_block(q[block], positions[block], rotations[block],
                                 None if out is None else out[block], plan,
                                 None if out_joints is None else out_joints[block])
        return TipKinematics(positions, rotations, out, out_joints)

    def _column_plan(self, columns: np.ndarray) -> _ColumnPlan:
        n_frames = self.chain.n_joints + 1
        c = len(columns)
        matrix = np.zeros((n_frames, 4, 2 * c))
        segments = self.segment_of[columns]
        matrix[segments, :3, np.arange(c)] = self.local_axis[columns]
        matrix[segments, :3, c + np.arange(c)] = self.local_origin[columns]
        matrix[segments, 3, c + np.arange(c)] = 1.0
        rotation = self.is_rotation[columns]
        return _ColumnPlan(matrix.reshape(4 * n_frames, 2 * c), rotation, ~rotation)

    def _evaluate_block(self, q, positions, rotations, out, plan, out_joints=None) -> None:
        frames = self._joint_frames(q)  # (N+1, 4, 3, n)
        n = len(q)
        tip = (self._placements[-1].T @ frames[-1].reshape(4, 3 * n)).reshape(4, 3, n)
        rotations[:] = tip[:3].transpose(2, 1, 0)
        positions[:] = tip[3].T
        if out_joints is not None:
            self._joint_columns(frames, tip[3], out_joints)
        if out is None:
            return
        c = out.shape[2]
        # row (i, pose) of every joint frame's [R_j | p_j] times each column's local axis and
        # origin: one matrix product for all columns and poses
        product = frames.reshape(-1, 3 * n).T @ plan.matrix  # (3n, 2c)
        axes = product[:, :c].reshape(3, n, c)
        lever = tip[3][:, :, None] - product[:, c:].reshape(3, n, c)  # p_L - p_F
        for k in range(3):
            u, v = (k + 1) % 3, (k + 2) % 3
            position = out[:, k, :]
            np.multiply(axes[u], lever[v], out=position)
            position -= axes[v] * lever[u]
            np.copyto(position, axes[k], where=plan.translation)
            np.multiply(axes[k], plan.rotation, out=out[:, 3 + k, :])

    def _joint_columns(self, frames: np.ndarray, tip_position: np.ndarray,
                       out: np.ndarray) -> None:
        """d (p_L, omega) / d q_j into ``out`` (n, 6, N): joint j moves about / along the z
        axis of its frame (frames[j], the same axis before and after its motion)."""
        axes = frames[1:, 2]  # (N, 3, n)
        lever = tip_position[None] - frames[1:, 3]
        revolute = np.asarray(self._revolute)
        for k in range(3):
            u, v = (k + 1) % 3, (k + 2) % 3
            moment = axes[:, u] * lever[:, v] - axes[:, v] * lever[:, u]  # (N, n)
            out[:, k, :] = np.where(revolute[:, None], moment, axes[:, k]).T
            out[:, 3 + k, :] = (axes[:, k] * revolute[:, None]).T

    def _joint_frames(self, q: np.ndarray) -> np.ndarray:
        """The columns of [R_j | p_j] for frame 0 (the reference) and the joint frames 1..N
        after their motion, in the world frame, as (N+1, 4, 3, n): frames[j, k] is column k
        (x, y, z axis, origin) for all poses. oMi[j] = oMi[j-1] placement_j motion_j(q_j); a
        right product by a 4x4 transform A maps the columns by A^T."""
        n = len(q)
        frames = np.empty((len(self._revolute) + 1, 4, 3, n))
        frames[0] = IDENTITY4[:, :3, None]
        cosines, sines = np.cos(q.T), np.sin(q.T)
        for j, revolute in enumerate(self._revolute):
            frame = frames[j + 1]
            np.matmul(self._placements[j].T, frames[j].reshape(4, 3 * n),
                      out=frame.reshape(4, 3 * n))
            values = q[:, j]
            if revolute:  # R Rz(q): columns (c x + s y, -s x + c y, z)
                c, s = cosines[j], sines[j]
                x = frame[0].copy()
                frame[0] *= c
                frame[0] += s * frame[1]
                frame[1] *= c
                frame[1] -= s * x
            else:
                frame[3] += values * frame[2]
        return frames


@dataclass(frozen=True, eq=False)
class _ColumnPlan:
    """For the wanted columns: ``matrix`` (4 (N+1), 2c) maps the stacked [R_j | p_j] of all
    joint frames to each column's world axis (first c) and origin (last c); which columns are
    rotations and which translations."""

    matrix: np.ndarray
    rotation: np.ndarray
    translation: np.ndarray


# configurations evaluated together; larger sets go in blocks of this many (memory)
BLOCK_POSES = 2048


