"""The serial chain of a URDF between a base link and a tip frame, as Pinocchio reads it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.errors import InputError
from calibkit.model.chain import JointType

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}


@dataclass(frozen=True, eq=False)
class AxisLine:
    """A joint axis at q = 0 in the base frame (m): a point, a unit direction, and the URDF
    joint frame (its origin lies on the line) used where the MDH convention leaves a choice."""

    point: np.ndarray
    direction: np.ndarray
    urdf_frame: pin.SE3


class UrdfChain:
    """Actuated joints from ``base`` to ``tip`` of a URDF; every other joint is locked at 0.

    ``fk(q)`` is the tip pose in the base frame (m) for joint values in the chain's order
    (rad for revolute, m for prismatic joints).
    """

    def __init__(self, urdf_path: str | Path, base: str, tip: str) -> None:
        self.path = Path(urdf_path)
        if not self.path.is_file():
            raise InputError("URDF file not found", file=str(self.path))
        try:
            full = pin.buildModelFromUrdf(str(self.path))
        except (RuntimeError, ValueError) as exc:
            raise InputError(f"not a readable URDF ({str(exc).splitlines()[0]})",
                             file=str(self.path)) from None
        for name in (base, tip):
            if not full.existFrame(name):
                names = sorted({f.name for f in full.frames if f.name != "universe"})
                raise InputError(f"unknown frame '{name}'; the URDF has {', '.join(names)}",
                                 file=str(self.path))
        chain_ids = _chain_joint_ids(full, base, tip, self.path)
        for j in chain_ids:
            kind = full.joints[j].shortname()
            if kind not in _REVOLUTE | _PRISMATIC:
                raise InputError(
                    f"joint '{full.names[j]}' between '{base}' and '{tip}' is {kind}; only "
                    "revolute (with limits) and prismatic joints are supported",
                    file=str(self.path))
        locked = [j for j in range(1, full.njoints) if j not in chain_ids]
        self.model = (pin.buildReducedModel(full, locked, pin.neutral(full)) if locked
                      else full)
        self.data = self.model.createData()
        self.base_name, self.tip_name = base, tip
        self.base_id = self.model.getFrameId(base)
        self.tip_id = self.model.getFrameId(tip)
        self.joint_names = tuple(full.names[j] for j in chain_ids)
        self.other_joint_names = tuple(full.names[j] for j in range(1, full.njoints)
                                       if j not in chain_ids)
        self.joint_types = tuple(
            JointType.REVOLUTE if full.joints[j].shortname() in _REVOLUTE
            else JointType.PRISMATIC for j in chain_ids)
        self.lower = np.array(self.model.lowerPositionLimit, dtype=float)
        self.upper = np.array(self.model.upperPositionLimit, dtype=float)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def _placements(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))

    def fk(self, q: np.ndarray) -> pin.SE3:
        """Tip pose in the base frame for joint values ``q``."""
        self._placements(q)
        return self.data.oMf[self.base_id].actInv(self.data.oMf[self.tip_id])

    def axis_lines(self) -> tuple[list[AxisLine], pin.SE3]:
        """Joint axis lines and the tip pose at q = 0, all in the base frame."""
        q0 = np.zeros(self.model.nq)
        self._placements(q0)
        base = pin.SE3(self.data.oMf[self.base_id])
        jacobian_world = pin.computeJointJacobians(self.model, self.data, q0)
        lines = []
        for k in range(self.n_joints):
            frame = base.actInv(self.data.oMi[k + 1])
            linear, angular = jacobian_world[:3, k], jacobian_world[3:, k]
            if self.joint_types[k] is JointType.REVOLUTE:
                direction = angular / np.linalg.norm(angular)
            else:
                direction = linear / np.linalg.norm(linear)
            direction = base.rotation.T @ direction
            lines.append(AxisLine(point=frame.translation.copy(), direction=direction,
                                  urdf_frame=frame))
        tip = base.actInv(self.data.oMf[self.tip_id])
        return lines, tip


def _chain_joint_ids(model: pin.Model, base: str, tip: str, path: Path) -> list[int]:
    """Joint ids from below ``base`` down to ``tip``; error if tip is not below base."""
    base_joint = model.frames[model.getFrameId(base)].parentJoint
    joint = model.frames[model.getFrameId(tip)].parentJoint
    ids = []
    while joint != base_joint:
        if joint == 0:
            raise InputError(
                f"no serial chain from '{base}' down to '{tip}' (is '{tip}' below '{base}'?)",
                file=str(path))
        ids.append(joint)
        joint = model.parents[joint]
    if not ids:
        raise InputError(f"no actuated joint between '{base}' and '{tip}'", file=str(path))
    return ids[::-1]
