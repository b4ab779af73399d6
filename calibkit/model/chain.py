"""A serial chain whose fixed geometry is a product of constant transforms and named
elementary motions, with revolute (about z) or prismatic (along z) joints between them."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import TypeAlias

import numpy as np
import pinocchio as pin

from calibkit.arguments import described
from calibkit.errors import InvalidOption
from calibkit.model.frames import frame_index
from calibkit.model.joints import Joints, JointType
from calibkit.model.parameters import ParameterTable
from calibkit.model.segment_products import SegmentProducts

__all__ = ["Element", "JointType", "Joints", "KinematicChain", "apply_parameters"]

# An element of a segment: a constant transform, or the index of a parameter in the table.
Element: TypeAlias = pin.SE3 | int


@dataclass(frozen=True, eq=False)
class KinematicChain:
    """Geometry of a serial arm, frame by frame.

    ``segments[k]`` (k < N) is the transform from the frame of joint k (k = 0: the reference
    frame R) to the frame of joint k+1 before its motion; ``segments[N]`` goes from the frame
    of joint N to the tip frame. Joint k rotates about (revolute) or translates along
    (prismatic) the z axis of its frame. Joint values are in rad or m.
    """

    name: str
    joints: Joints
    table: ParameterTable
    segments: tuple[tuple[Element, ...], ...]
    base_name: str = "base"
    tip_name: str = "L"
    other_joint_names: tuple[str, ...] = ()  # joints of the source URDF not on this chain
    # those of them on side branches, which move neither the chain nor past its tip (data)
    side_joint_names: tuple[str, ...] = ()
    # those past the tip (a gripper's fingers): data, unless the measured point is on a link
    # they move (a --tip short of it)
    past_tip_joint_names: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        n = len(self.joints)
        if len(self.segments) != n + 1:
            raise ValueError(f"chain '{self.name}': {n} joints need {n + 1} segments, got "
                             f"{len(self.segments)}")

    @property
    def n_joints(self) -> int:
        """Number of joints N."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names, base to tip."""
        return self.joints.names

    @property
    def joint_types(self) -> tuple[JointType, ...]:
        """Revolute or prismatic, per joint, base to tip."""
        return self.joints.types

    @property
    def lower(self) -> np.ndarray:
        """Lower joint limits (rad, m), read-only."""
        return self.joints.lower

    @property
    def upper(self) -> np.ndarray:
        """Upper joint limits (rad, m), read-only."""
        return self.joints.upper

    def segment_transform(self, k: int, values: np.ndarray) -> pin.SE3:
        """Product of the elements of segment ``k`` for parameter ``values`` (m, rad)."""
        placement = pin.SE3.Identity()
        for element in self.segments[k]:
            if isinstance(element, int):
                placement = placement * self.table[element].transform(float(values[element]))
            else:
                placement = placement * element
        return placement

    def placements(self, values: np.ndarray | None) -> list[pin.SE3]:
        """All N+1 segment transforms for ``values`` (all segments multiplied out together:
        :class:`~calibkit.model.segment_products.SegmentProducts`)."""
        products, _ = self.segment_products.evaluate(self.check_values(values))
        return [pin.SE3(matrix) for matrix in products]

    @cached_property
    def segment_products(self) -> SegmentProducts:
        """The evaluator of all segment transforms at once, made on first use (its layout
        costs 0.17 ms for the IRB 6600; every evaluation writes its buffers anew)."""
        return SegmentProducts(self.table, self.segments)

    def check_values(self, values: np.ndarray | None) -> np.ndarray:
        """``values`` as a float vector of the table's length (nominal when None)."""
        if values is None:
            return self.table.nominal()
        try:
            array = np.asarray(values, dtype=float)
        except (TypeError, ValueError):  # text, objects, ragged lists
            array = np.empty(0)
        if array.shape != (len(self.table),):
            raise InvalidOption("values", values, f"{len(self.table)} chain parameter values "
                                "(m, rad; the table's order)", shown=described(values))
        return array

    def build_model(self, values: np.ndarray | None = None) -> pin.Model:
        """A new Pinocchio model of the chain, its joints placed for ``values``."""
        placements = self.placements(values)
        model = pin.Model()
        model.name = self.name
        parent = 0
        for k, (joint_name, joint_type) in enumerate(zip(self.joint_names, self.joint_types)):
            joint_model = (pin.JointModelRZ() if joint_type is JointType.REVOLUTE
                           else pin.JointModelPZ())
            parent = model.addJoint(
                parent, joint_model, placements[k], joint_name,
                np.full(1, 1e3), np.full(1, 1e3),
                np.array([self.lower[k]]), np.array([self.upper[k]]),
            )
            model.addJointFrame(parent)
        model.addFrame(pin.Frame(self.tip_name, parent, placements[-1], pin.FrameType.OP_FRAME))
        return model

    def within_limits(self, q: np.ndarray, tol: float = 1e-12) -> np.ndarray:
        """Boolean per configuration (rows of ``q``): all joints inside [lower, upper]."""
        return self.joints.within_limits(q, tol)


def apply_parameters(model: pin.Model, chain: KinematicChain, values: np.ndarray) -> pin.Model:
    """A *copy* of ``model`` (built by ``chain.build_model``) with joint placements and the
    tip frame set for ``values``; ``model`` itself is left untouched."""
    placements = chain.placements(values)
    copy = pin.Model(model)
    for k in range(chain.n_joints):
        copy.jointPlacements[k + 1] = placements[k]
    tip = frame_index(copy, chain.tip_name)
    frame = copy.frames[tip]
    frame.placement = placements[-1]
    copy.frames[tip] = frame
    return copy
