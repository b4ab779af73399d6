"""ABB IRB 6600-175/2.55: nominal modified-DH/Hayati geometry (thesis Table 3.2) and joint
ranges (Table 3.1). Lengths in m, angles in rad."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibkit.model.chain import JointType
from calibkit.model.mdh import MdhLink, MdhRobot

NAME = "irb6600"
URDF_PATH = Path(__file__).resolve().parent / "data" / "irb6600.urdf"
JOINT_NAMES = tuple(f"q{i}" for i in range(1, 7))
LOWER_DEG = np.array([-180.0, -65.0, -180.0, -300.0, -120.0, -360.0])
UPPER_DEG = np.array([180.0, 85.0, 70.0, 300.0, 120.0, 360.0])

_HALF_PI = np.pi / 2
# Table 3.2 (mm converted to m); theta holds the constant offset added to q_i.
NOMINAL_LINKS = (
    MdhLink(alpha=0.0, a=0.0, theta=0.0, d=0.780),
    MdhLink(alpha=-_HALF_PI, a=0.320, theta=-_HALF_PI, d=0.0),
    MdhLink(alpha=0.0, a=1.075, theta=0.0, d=0.0, beta=0.0),
    MdhLink(alpha=-_HALF_PI, a=0.200, theta=0.0, d=1.142),
    MdhLink(alpha=_HALF_PI, a=0.0, theta=0.0, d=0.0),
    MdhLink(alpha=-_HALF_PI, a=0.0, theta=0.0, d=0.200),
)
NOMINAL_TOOL = MdhLink(alpha=0.0, a=0.0, theta=-_HALF_PI, d=0.10565)


def nominal() -> MdhRobot:
    """The nominal IRB 6600 of thesis Table 3.2 with the Table 3.1 joint ranges."""
    return MdhRobot(
        name=NAME,
        joint_names=JOINT_NAMES,
        joint_types=(JointType.REVOLUTE,) * 6,
        lower=np.deg2rad(LOWER_DEG),
        upper=np.deg2rad(UPPER_DEG),
        theta0=0.0,
        d0=0.0,
        links=NOMINAL_LINKS,
        tool=NOMINAL_TOOL,
        base_name="base_link",
        tip_name="L",
    )
