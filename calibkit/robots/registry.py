"""Robots by name (``irb6600``, ``ur5``, ``ur10``, ``panda``) or by URDF path."""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path

import pinocchio as pin

from calibkit.arguments import file_path
from calibkit.errors import InputError, InvalidOption, NumericalError
from calibkit.io.files import check_input_file
from calibkit.kinematics.closed_form import SphericalWristIk
from calibkit.model.adapter import mdh_from_urdf
from calibkit.model.chain import KinematicChain
from calibkit.model.mdh import MdhRobot
from calibkit.model.urdf_chain import UrdfChain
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
    # the controller's flange frame in the chain's last joint frame (RAPID tooldata is in it)
    flange_T_last_frame: pin.SE3 = field(default_factory=pin.SE3.Identity)
    # set only where the joint values are known to equal the controller's axis angles and
    # flange_T_last_frame its flange frame (the built-in irb6600: ABB, tool0)
    controller: Controller | None = None


# The names --robot knows besides URDF paths.
BUILT_IN = (irb6600.NAME, irb120.NAME, *example_robot_data.ROBOTS)


def load_robot(spec: str, base: str | None = None, tip: str | None = None) -> Robot:
    """``spec`` is a built-in name or a URDF path (then ``base`` and ``tip`` are needed)."""
    spec = file_path("spec", spec, f"one of {', '.join(BUILT_IN)} or a .urdf path")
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
                     irb6600.TOOL0_T_FRAME6, Controller.ABB)
    if spec == irb120.NAME:
        return _from_urdf(irb120.URDF_PATH, base or irb120.BASE_NAME, tip or irb120.TIP_NAME,
                          spec)
    if spec in example_robot_data.ROBOTS:
        path, default_base, default_tip = example_robot_data.urdf(spec)
        return _from_urdf(path, base or default_base, tip or default_tip, spec)
    path = Path(spec)
    if path.suffix.lower() != ".urdf":
        names = ", ".join(BUILT_IN)
        raise InputError(f"a robot is one of {names} or a .urdf file, got '{spec}'")
    check_input_file(path, "a URDF file", missing="URDF file not found")
    if base is None or tip is None:
        raise InputError(f"{spec}: a URDF chain needs its `base` link and `tip` frame")
    return _from_urdf(path, base, tip, path.stem)


def _from_urdf(path: Path, base: str, tip: str, name: str) -> Robot:
    mdh = mdh_from_urdf(UrdfChain(path, base, tip), name=name)
    try:
        closed_form = SphericalWristIk(mdh)
    except NumericalError:
        closed_form = None
    return Robot(name, mdh, mdh.to_chain(), path, closed_form)
