"""Tip poses and the analytic identification Jacobian (Eq. 4.19-4.23) for many configurations.

Every parameter is an elementary motion acting in a frame F that is fixed to one joint frame
(``F = oMi[j] S`` with S constant for given parameter values). A rotation about the local axis
e moves the tip like a joint about the world axis ``a = R_F e`` through ``p_F``: position column
``a x (p_L - p_F)``, orientation column ``a``; a translation gives ``[a; 0]``. Theta and d
columns are thus ``[z_i x d_iL; z_i]`` and ``[z_i; 0]``, alpha and a ``[x_(i-1) x d_(i-1)L;
x_(i-1)]`` and ``[x_(i-1); 0]``, beta ``[y_(i-1) x d_(i-1)L; y_(i-1)]`` as in the thesis. One
forward pass per configuration; no finite differences.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.model.chain import KinematicChain


@dataclass(frozen=True, eq=False)
class TipKinematics:
    """Tip poses and their Jacobian for n configurations, world (reference) frame, SI units.

    ``jacobian[i, :3, k]`` is d p_L / d parameter k, ``jacobian[i, 3:, k]`` the rotation
    vector rate (R(p + dp) = exp(omega) R(p)).
    """

    positions: np.ndarray  # (n, 3) m
    rotations: np.ndarray  # (n, 3, 3)
    jacobian: np.ndarray  # (n, 6, P)


class KinematicJacobian:
    """Evaluator of :class:`TipKinematics` for ``chain``; it owns a private Pinocchio model
    whose placements it updates when the parameter values change (nobody else's model is
    touched)."""

    def __init__(self, chain: KinematicChain, values: np.ndarray | None = None) -> None:
        self.chain = chain
        self.model = chain.build_model()
        self.data = self.model.createData()
        n_params = len(chain.table)
        self.segment_of = np.zeros(n_params, dtype=int)
        self.is_rotation = np.array([not p.is_length for p in chain.table])
        for j, segment in enumerate(chain.segments):
            for element in segment:
                if isinstance(element, int):
                    self.segment_of[element] = j
        self.local_axis = np.zeros((n_params, 3))  # S_R e, in the joint frame
        self.local_origin = np.zeros((n_params, 3))  # S_p, in the joint frame
        self._values: np.ndarray | None = None
        self.set_values(chain.check_values(values))

    def set_values(self, values: np.ndarray) -> None:
        """Place the joints and the elementary frames for ``values`` (m, rad)."""
        values = np.asarray(values, dtype=float)
        if self._values is not None and np.array_equal(values, self._values):
            return
        chain = self.chain
        for j, segment in enumerate(chain.segments):
            partial = pin.SE3.Identity()
            for element in segment:
                if isinstance(element, int):
                    parameter = chain.table[element]
                    self.local_axis[element] = partial.rotation[:, parameter.axis]
                    self.local_origin[element] = partial.translation
                    partial = partial * parameter.transform(float(values[element]))
                else:
                    partial = partial * element
            if j < chain.n_joints:
                self.model.jointPlacements[j + 1] = partial
            else:
                self.tip_rotation = partial.rotation.copy()
                self.tip_translation = partial.translation.copy()
        self._values = values.copy()

    def evaluate(self, q: np.ndarray) -> TipKinematics:
        """Tip poses and Jacobian at configurations ``q`` (n, N)."""
        q = np.atleast_2d(np.asarray(q, dtype=float))
        n, n_joints = len(q), self.chain.n_joints
        frames = np.empty((n, n_joints + 1, 4, 4))
        frames[:, 0] = np.eye(4)
        model, data = self.model, self.data
        joints = range(1, n_joints + 1)
        for i, qi in enumerate(q):
            pin.forwardKinematics(model, data, qi)
            placements = data.oMi
            frames[i, 1:] = [placements[j].homogeneous for j in joints]
        joint_rotations = frames[:, :, :3, :3]
        joint_origins = frames[:, :, :3, 3]
        last_rotation = joint_rotations[:, n_joints]
        rotations = last_rotation @ self.tip_rotation
        positions = joint_origins[:, n_joints] + last_rotation @ self.tip_translation
        rotation_of = joint_rotations[:, self.segment_of]  # (n, P, 3, 3)
        axes = np.einsum("npij,pj->npi", rotation_of, self.local_axis)
        origins = joint_origins[:, self.segment_of] + np.einsum(
            "npij,pj->npi", rotation_of, self.local_origin)
        lever = positions[:, None, :] - origins
        jacobian = np.zeros((n, 6, len(self.segment_of)))
        rot = self.is_rotation
        jacobian[:, :3, rot] = np.cross(axes[:, rot], lever[:, rot]).transpose(0, 2, 1)
        jacobian[:, 3:, rot] = axes[:, rot].transpose(0, 2, 1)
        jacobian[:, :3, ~rot] = axes[:, ~rot].transpose(0, 2, 1)
        return TipKinematics(positions=positions, rotations=rotations, jacobian=jacobian)
