"""Robots by name (``irb6600``, ``ur5``, ``ur10``, ``panda``) or by URDF path."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from enum import StrEnum
from pathlib import Path

import pinocchio as pin

from calibkit.arguments import file_path
from calibkit.errors import InputError, InvalidOption, NumericalError
from calibkit.io.files import check_input_file
from calibkit.kinematics.closed_form import SphericalWristIk
from calibkit.kinematics.screw_ik import ScrewIk
from calibkit.model.adapter import mdh_from_urdf
from calibkit.model.chain import KinematicChain
from calibkit.model.mdh import MdhRobot
from calibkit.model.urdf_chain import UrdfChain
from calibkit.model.urdf_ends import urdf_chain_ends
from calibkit.robots import example_robot_data, irb120, irb6600


class Controller(StrEnum):
    """Controller families whose programs and configuration data calibkit writes."""

    ABB = "abb"  # RAPID modules; confdata [cf1, cf4, cf6, cfx]; q = ABB axis angles


@dataclass(frozen=True, eq=False)
class Robot:
    """A robot ready for calibration: its MDH description, parametric chain and URDF."""

    name: str
    mdh: MdhRobot
    chain: KinematicChain
    urdf_path: Path | None
    closed_form_ik: SphericalWristIk | None
    # the chain's last frame in the controller's flange frame (flange_T_tool = this times the
    # last segment's transform: RAPID tooldata is in the flange frame)
    flange_T_last_frame: pin.SE3 = field(default_factory=pin.SE3.Identity)
    # set only where the joint values are known to equal the controller's axis angles and
    # flange_T_last_frame its flange frame (the built-in irb6600 and irb120: ABB, tool0)
    controller: Controller | None = None
    # loaded by a built-in name (its URDF comes with calibkit or example-robot-data), not
    # from a file the user named (which may be called panda.urdf: its name is the stem)
    built_in: bool = False
    # without the closed form: the analytic IK of the nominal arm's joint axes where it is
    # of a family that has one (UR, spherical wrist), the starts of its numerical IK
    screw_ik: ScrewIk | None = None


# The names --robot knows besides URDF paths.
BUILT_IN = (irb6600.NAME, irb120.NAME, *example_robot_data.ROBOTS)


def robot_spec(spec: object, name: str = "spec") -> str:
    """``spec`` as the text of a robot: a built-in name or a path ending in .urdf (whether
    the file is there is checked when it is loaded); else an InputError."""
    expected = f"one of {', '.join(BUILT_IN)} or a .urdf path"
    text = file_path(name, spec, expected)
    if text not in BUILT_IN and Path(text).suffix.lower() != ".urdf":
        raise InvalidOption(name, text, expected)
    return text


def user_urdf(robot: Robot) -> Path | None:
    """The URDF file a robot was loaded from when the user named it (None for the built-in
    robots, whose files come with calibkit or example-robot-data)."""
    return None if robot.built_in or robot.urdf_path is None else Path(robot.urdf_path)


def is_loaded_from(robot: Robot, spec: str, base: str | None, tip: str | None) -> bool:
    """Whether ``robot`` is what ``load_robot(spec, base, tip)`` loads (the same built-in,
    or the same URDF file with the same base and tip)."""
    if spec in BUILT_IN:
        return robot.built_in and robot.name == spec \
            and base in (None, robot.chain.base_name) and tip in (None, robot.chain.tip_name)
    return not robot.built_in and robot.urdf_path is not None \
        and Path(robot.urdf_path).resolve() == Path(spec).resolve() \
        and (base, tip) == (robot.chain.base_name, robot.chain.tip_name)


SHOWN_LEAVES = 8  # a URDF's chain ends that the message for a missing `tip` names


def load_robot(spec: str | Path, base: str | None = None, tip: str | None = None) -> Robot:
    """The robot of ``spec``: a built-in name (irb6600, irb120, ur5, ur10, panda) or a URDF
    path, whose serial chain runs from the link ``base`` to the link or frame ``tip`` (both
    needed for a URDF of several chains). A :class:`Robot` holds its chain
    (``robot.chain``: ``table`` of parameters, ``table.nominal()`` their values in m and rad,
    ``table.names``, ``n_joints``, ``joint_names``, joint limits ``lower``/``upper``), its
    URDF and, for the built-in arms, its closed-form inverse kinematics."""
    spec = robot_spec(spec)
    for name, link in (("base", base), ("tip", tip)):
        if link is not None and (not isinstance(link, str) or not link):
            raise InvalidOption(name, link, "None or a link or frame name of the URDF")
    if spec == irb6600.NAME:
        mdh = irb6600.nominal()
        chain = mdh.to_chain()
        for name, link, own in (("base", base, chain.base_name), ("tip", tip, chain.tip_name)):
            if link not in (None, own):
                raise InvalidOption(name, link, f"'{own}' or not given: the built-in {spec} is the "
                                    f"chain from '{chain.base_name}' to '{chain.tip_name}' (for "
                                    f"another, give its URDF {irb6600.URDF_PATH} as the robot)")
        return Robot(spec, mdh, chain, irb6600.URDF_PATH, SphericalWristIk(mdh),
                     irb6600.TOOL0_T_FRAME6, Controller.ABB, built_in=True)
    if spec == irb120.NAME:
        robot = _from_urdf(irb120.URDF_PATH, base or irb120.BASE_NAME,
                           tip or irb120.TIP_NAME, spec, built_in=True)
        if (robot.chain.base_name, robot.chain.tip_name) != (irb120.BASE_NAME, irb120.TIP_NAME):
            return robot  # another chain of the URDF: not the controller's axes and tool0
        # the ROS-Industrial joints are the controller's axis angles (tool0 at home at ABB's
        # stated 374, 0, 630 mm), and its tool0 ABB's: the tooldata is the tool in it
        last_frame_T_tool0 = robot.chain.segment_transform(robot.chain.n_joints,
                                                           robot.chain.table.nominal())
        return replace(robot, flange_T_last_frame=last_frame_T_tool0.inverse(),
                       controller=Controller.ABB)
    if spec in example_robot_data.ROBOTS:
        path, default_base, default_tip = example_robot_data.urdf(spec)
        return _from_urdf(path, base or default_base, tip or default_tip, spec, built_in=True)
    path = Path(spec)
    check_input_file(path, "a URDF file", missing="URDF file not found")
    if base is None or tip is None:
        roots, leaves = urdf_chain_ends(path)
        shown = ", ".join(f"'{n}'" for n in leaves[:SHOWN_LEAVES]) + (
            f", ... ({len(leaves)} in all)" if len(leaves) > SHOWN_LEAVES else "")
        raise InputError(f"{spec}: a URDF chain needs its `base` link and `tip` frame (the "
                         f"URDF's root link is {', '.join(repr(n) for n in roots) or 'none'}; "
                         f"its chains end at {shown or 'no link'}; a tool frame such as "
                         "'tool0' or 'flange' may lie before a gripper's links)")
    return _from_urdf(path, base, tip, path.stem)


def _from_urdf(path: Path, base: str, tip: str, name: str, built_in: bool = False) -> Robot:
    mdh = mdh_from_urdf(UrdfChain(path, base, tip), name=name)
    try:
        closed_form = SphericalWristIk(mdh)
    except NumericalError:
        closed_form = None
    chain = mdh.to_chain()
    return Robot(name, mdh, chain, path, closed_form, built_in=built_in,
                 screw_ik=ScrewIk.of(chain) if closed_form is None else None)
