"""Forward kinematics of a calibrated robot with joint compliance: FK(q_eff(q)), the tip pose
that commanded joints q reach once gravity has deflected them (q_eff = q + C tau(q_eff)),
and its Jacobian with respect to q for numerical IK, J(q_eff) d q_eff / d q."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.kinematics.joint_gains_at_use import GainedModel
from calibkit.model.chain import KinematicChain
from calibkit.model.joint_gains import JointGains
from calibkit.model.parametric import ParametricModel


class CompliantModel:
    """``chain`` at parameter ``values`` (geometry, m and rad) whose joints deflect by
    ``compliance``: the same interface as :class:`ParametricModel` (``fk``, ``fk_batch``,
    ``local_jacobian``, ``joint_frames``) in the commanded joints."""

    def __init__(self, chain: KinematicChain, values: np.ndarray | None,
                 compliance: JointCompliance) -> None:
        if tuple(compliance.gravity.joints.names) != tuple(chain.joint_names):
            raise ValueError(f"the compliance model's joints {compliance.gravity.joints.names}"
                             f" are not the chain's {chain.joint_names}")
        self.rigid = ParametricModel(chain, values)
        self.compliance = compliance
        self.chain = chain
        self.values = self.rigid.values

    def check_joints(self, q: np.ndarray) -> np.ndarray:
        """``q`` as a float array of the chain's joint count (a ValueError otherwise)."""
        return self.rigid.check_joints(q)

    def effective(self, q: np.ndarray) -> np.ndarray:
        """The deflected joints (rad, m) of commanded ``q`` (N,) or (n, N)."""
        return self.compliance.effective(self.check_joints(q))

    def fk(self, q: np.ndarray) -> pin.SE3:
        """Pose R_T_tip reached by commanded ``q``."""
        return self.rigid.fk(self.effective(q))

    def fk_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip positions (n, 3) in m and rotations (n, 3, 3) for commanded ``q`` (n, N)."""
        return self.rigid.fk_batch(self.effective(np.atleast_2d(q)))

    def local_jacobian(self, q: np.ndarray) -> np.ndarray:
        """d (tip motion, LOCAL) / d q (6, N) = J_local(q_eff) d q_eff / d q."""
        q_eff, d_dq = self.compliance.effective_and_jacobian(self.check_joints(q))
        return self.rigid.local_jacobian(q_eff) @ d_dq

    def joint_frames(self, q: np.ndarray) -> list[pin.SE3]:
        """World placements of the joint frames 1..N at the deflected joints of ``q``."""
        return self.rigid.joint_frames(self.effective(q))


# a calibrated robot's model at use, in the commanded joints
CalibratedModel = ParametricModel | CompliantModel | GainedModel


def calibrated_model(chain: KinematicChain, values: np.ndarray | None,
                     compliance: JointCompliance | None,
                     joint_gains: np.ndarray | None = None
                     ) -> CalibratedModel:
    """The rigid model, or the compliant one when ``compliance`` is given; commanded through
    ``joint_gains`` (N,), dimensionless, chain order (since 0.2.26) when given: the joints
    move (1 + k) q, and that is what the compliance deflects."""
    inner = ParametricModel(chain, values) if compliance is None else \
        CompliantModel(chain, values, compliance)
    if joint_gains is None:
        return inner
    return GainedModel(inner, JointGains(joint_gains))
