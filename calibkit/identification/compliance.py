"""The joint-compliance choice of an identification (issue #12): which joints' compliances
are candidates, under what payload and gravity, and the gravity model they need.

``ComplianceOptions(joints="none")`` (the default) is the geometric model of before: no
compliance parameters at all. ``"all"`` makes c1..cN candidates (they go after the geometric
ones in the QR order, so c1 of a floor-mounted arm, whose joint carries no gravity torque,
is N); a tuple of joint numbers (1-based, chain order) makes only those candidates, the
others stay at their start value (nominally 0) and are listed as not in the model.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import PLACED_BY_IDENTIFIED_BASE, ComplianceSetup
from calibkit.errors import InputError, InvalidOption
from calibkit.model.base_fold import base_transform
from calibkit.model.chain import KinematicChain
from calibkit.robots.registry import Robot

ALL, NONE = "all", "none"


def compliance_joints(value: str | Sequence[int | str], option: str = "compliance"
                      ) -> str | tuple[int, ...]:
    """``value`` as ``"all"``, ``"none"`` or a tuple of distinct joint numbers >= 1: accepts
    those, a sequence of numbers, or text such as ``"J2,J3"`` / ``"2,3"`` (an InvalidOption
    naming ``option`` otherwise: the joints' compliances, or their gains)."""
    if isinstance(value, str):
        text = value.strip().lower()
        if text in (ALL, NONE):
            return text
        parts: list[int | str] = [p.strip() for p in text.split(",") if p.strip()]
    else:
        parts = list(value)
    numbers = []
    for part in parts:
        token = part.lower().removeprefix("j") if isinstance(part, str) else part
        try:
            number = int(token)
        except (TypeError, ValueError):
            number = 0
        if isinstance(part, bool) or number < 1 or (isinstance(part, float)
                                                   and part != number):
            raise InvalidOption(option, value, "all, none or joint numbers such as "
                                "J2,J3 (1-based, chain order)")
        numbers.append(number)
    if not numbers or len(set(numbers)) != len(numbers):
        raise InvalidOption(option, value, "all, none or distinct joint numbers such as "
                            "J2,J3 (1-based, chain order)")
    return tuple(sorted(numbers))


def chosen_joint_indices(joints: str | tuple[int, ...], n_joints: int,
                         option: str = "compliance") -> tuple[int, ...]:
    """The 0-based chain joints of ``joints`` (:func:`compliance_joints`'s form) for a chain
    of ``n_joints``; an InvalidOption naming ``option`` for a joint beyond it."""
    if joints == NONE:
        return ()
    if joints == ALL:
        return tuple(range(n_joints))
    numbers = cast(tuple[int, ...], joints)
    if any(j > n_joints for j in numbers):
        raise InvalidOption(option, ",".join(f"J{j}" for j in numbers),
                            f"joint numbers 1..{n_joints} (the chain has {n_joints} joints)")
    return tuple(j - 1 for j in numbers)


@dataclass(frozen=True)
class ComplianceOptions:
    """``joints``: ``"none"``, ``"all"`` or joint numbers (1-based) whose compliance is
    identified; ``setup``: payload and gravity direction (`ComplianceSetup`);
    ``payload_mass_known``: the stated payload mass is known precisely, so a compliance whose
    torque is mostly the payload's is still reported as a stiffness (otherwise only the
    product c_i x mass is, see ``compliance_report``)."""

    joints: str | tuple[int, ...] = NONE
    setup: ComplianceSetup = field(default_factory=ComplianceSetup)
    payload_mass_known: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "joints", compliance_joints(self.joints))
        if not isinstance(self.setup, ComplianceSetup):
            raise InvalidOption("setup", self.setup, "a ComplianceSetup")
        if not isinstance(self.payload_mass_known, bool):
            raise InvalidOption("payload_mass_known", self.payload_mass_known, "True or False")

    @property
    def set_up_without_joints(self) -> bool:
        """Whether a payload or a gravity direction other than the floor mount is given with
        no joint to identify: for a user's fit, a set-up that would change nothing. (The
        stepwise PRESS search starts from such options: the set-up of the compliances it
        may add.)"""
        return self.joints == NONE and self.setup != ComplianceSetup()

    @property
    def enabled(self) -> bool:
        """Whether any compliance is identified (the parameter space then has c1..cN)."""
        return self.joints != NONE

    def joint_indices(self, n_joints: int) -> tuple[int, ...]:
        """The 0-based chain joints whose compliance is a candidate."""
        return chosen_joint_indices(self.joints, n_joints)


def gravity_model(robot: Robot, options: ComplianceOptions, *, warn: bool = True
                  ) -> GravityTorques | None:
    """The gravity torques of ``robot`` under ``options.setup`` when compliance is on
    (``warn``: as :class:`GravityTorques`'s)."""
    if not options.enabled:
        return None
    options.joint_indices(robot.chain.n_joints)  # validates the joint numbers
    gravity = GravityTorques(robot, options.setup, warn=warn)
    if not gravity.has_link_inertials and not gravity.setup.has_payload:
        raise InputError(f"no joint of {robot.name} carries a gravity torque: its URDF has no "
                         "link inertials and no payload (`payload_mass_kg`) is given, so no "
                         "compliance can deflect it; state the payload, or use a URDF with "
                         "inertials", file=None if robot.urdf_path is None
                         else str(robot.urdf_path))
    return gravity


def gravity_of_placed_base(gravity: GravityTorques, chain: KinematicChain,
                           values: np.ndarray) -> ComplianceSetup:
    """``gravity``'s set-up with a measurement-frame gravity
    (``gravity_direction_measurement``) turned into the robot's base frame where ``chain``'s
    base parameters at ``values`` (m, rad; its table, measurement frame first) place joint 1:
    the measurement frame's place is B(values) B_robot^-1, B the base transform
    (:func:`~calibkit.model.base_fold.base_transform`) and B_robot the robot chain's nominal
    one (its base link to joint 1, where the calibrated robot keeps it; the identity for
    every chain the URDF adapter builds, whose joint 1 constants go into its first segment).
    The set-up as it is without a measurement-frame gravity."""
    setup = gravity.setup
    if setup.gravity_direction_measurement is None:
        return setup
    robot = gravity.chain
    measurement_T_base = base_transform(chain, values) * base_transform(
        robot, robot.table.nominal()).inverse()
    return setup.resolved(measurement_T_base.rotation.T, PLACED_BY_IDENTIFIED_BASE)
