"""A chain evaluated for one parameter vector: the Pinocchio model is built once, then many
configurations are evaluated (forward kinematics of the tip frame, single and batch)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.arguments import described, instance
from calibkit.errors import InvalidOption
from calibkit.model.chain import KinematicChain
from calibkit.model.frames import frame_index


class ParametricModel:
    """Forward kinematics of ``chain`` with parameter ``values`` (m, rad) applied.

    The values are copied and made read-only; a new object is needed for new values.
    Poses are of the tip frame in the reference frame R, in metres.
    """

    def __init__(self, chain: KinematicChain, values: np.ndarray | None = None) -> None:
        self.chain = chain
        instance("chain", chain, KinematicChain, "a KinematicChain (a Robot's .chain)")
        self.values = chain.check_values(values).copy()
        self.values.setflags(write=False)
        self.model = chain.build_model(self.values)
        self.data = self.model.createData()
        self.tip_id = frame_index(self.model, chain.tip_name)

    def check_joints(self, q: np.ndarray) -> np.ndarray:
        """``q`` as floats whose last axis holds the N joint values (rad, m); an
        :class:`InvalidOption` (`joints`) if it does not."""
        q = np.asarray(q, dtype=float)
        if q.ndim == 0 or q.shape[-1] != self.chain.n_joints:
            raise InvalidOption("joints", q, f"joint values whose last axis holds the "
                                f"{self.chain.n_joints} joints (rad; m for a prismatic joint)",
                                shown=described(q))
        return q

    def fk(self, q: np.ndarray) -> pin.SE3:
        """Pose R_T_tip for one configuration (rad, m)."""
        q = self.check_joints(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.SE3(pin.updateFramePlacement(self.model, self.data, self.tip_id))

    def fk_batch(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Tip positions (n, 3) in m and rotations (n, 3, 3) for configurations ``q`` (n, N)."""
        q = np.atleast_2d(self.check_joints(q))
        positions = np.empty((len(q), 3))
        rotations = np.empty((len(q), 3, 3))
        model, data, tip = self.model, self.data, self.tip_id
        for i, qi in enumerate(q):
            pin.forwardKinematics(model, data, qi)
            placement = pin.updateFramePlacement(model, data, tip)
            positions[i] = placement.translation
            rotations[i] = placement.rotation
        return positions, rotations

    def local_jacobian(self, q: np.ndarray) -> np.ndarray:
        """The tip frame's Jacobian (6, N) in the tip frame (Pinocchio LOCAL) at ``q``."""
        q = self.check_joints(q)
        return pin.computeFrameJacobian(self.model, self.data, q, self.tip_id, pin.LOCAL)

    def joint_frames(self, q: np.ndarray) -> list[pin.SE3]:
        """World placements of the joint frames 1..N (after their motion) for one configuration."""
        q = self.check_joints(q)
        pin.forwardKinematics(self.model, self.data, q)
        return [pin.SE3(self.data.oMi[k]) for k in range(1, self.chain.n_joints + 1)]
