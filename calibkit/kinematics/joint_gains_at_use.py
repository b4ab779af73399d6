"""Forward kinematics of a calibrated robot with joint gains (since 0.2.26): joint j moves
(1 + k_j) q_j where the controller commands q_j (``calibkit.model.joint_gains``). The gains
act innermost: the model of the moved joints (rigid, or compliant: the moved joints are what
gravity deflects, q_eff = (1 + k) q + C tau(q_eff), as the identification has it) at
(1 + k) q, its Jacobian with respect to the commanded q J((1 + k) q) diag(1 + k)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from calibkit.model.joint_gains import JointGains
from calibkit.model.parametric import ParametricModel

if TYPE_CHECKING:
    from calibkit.kinematics.compliant import CompliantModel


class GainedModel:
    """``inner`` (a :class:`ParametricModel` or a compliant model, in the moved joints)
    commanded through the joint ``gains``: the same interface (``fk``, ``fk_batch``,
    ``local_jacobian``, ``joint_frames``, ``effective``, ``check_joints``) in the commanded
    joints (rad, m)."""

    def __init__(self, inner: ParametricModel | CompliantModel, gains: JointGains) -> None:
        if len(gains.values) != inner.chain.n_joints:
            raise ValueError(f"{len(gains.values)} joint gains for the chain's "
                             f"{inner.chain.n_joints} joints")
        self.inner = inner
        self.gains = gains
        self.chain = inner.chain
        self.values = inner.values

    def check_joints(self, q: np.ndarray) -> np.ndarray:
        """``q`` as a float array of the chain's joint count (a ValueError otherwise)."""
        return self.inner.check_joints(q)

    def moved(self, q: np.ndarray) -> np.ndarray:
        """The joints (rad, m) commanded ``q`` (N,) or (n, N) moves to, (1 + k) q."""
        return self.gains.moved(self.check_joints(q))

    def effective(self, q: np.ndarray) -> np.ndarray:
        """The joints the rigid kinematics take for commanded ``q``: the moved joints, and
        deflected by gravity where ``inner`` is compliant."""
        moved = self.moved(q)
        effective = getattr(self.inner, "effective", None)
        return moved if effective is None else effective(moved)

    def fk(self, q: np.ndarray) -> pin.SE3:
        """Pose R_T_tip reached by commanded ``q``."""
        return self.inner.fk(self.moved(q))

    def fk_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip positions (n, 3) in m and rotations (n, 3, 3) for commanded ``q`` (n, N)."""
        return self.inner.fk_batch(self.moved(np.atleast_2d(q)))

    def local_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d (tip motion, LOCAL) / d q (6, N): the inner model's at (1 + k) q, each joint's
        column times its 1 + k."""
        return self.inner.local_jacobian(self.moved(q)) * self.gains.factors

    def joint_frames(self, q: np.ndarray) -> list[pin.SE3]:
        """World placements of the joint frames 1..N at the joints commanded ``q`` moves
        (and deflects) to."""
        return self.inner.joint_frames(self.moved(q))
