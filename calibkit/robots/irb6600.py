"""ABB IRB 6600-175/2.55: nominal modified-DH/Hayati geometry (thesis Table 3.2) and joint
ranges (Table 3.1). Lengths in m, angles in rad."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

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


# ABB's flange frame tool0 at the calibration position (all joints 0) has z along base +x and
# x pointing down (orientation [0.70711, 0, 0.70711, 0]); frame 6 of Table 3.2 has the same
# origin and z but x up: tool0 is frame 6 turned by pi about z. RAPID tooldata is given in
# tool0.
TOOL0_T_FRAME6 = pin.SE3(pin.exp3(np.array([0.0, 0.0, np.pi])), np.zeros(3))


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


# Table 5.1: deviations added to the nominal parameters in the thesis's simulations (m, rad).
_MM, _MRAD = 1e-3, 1e-3
TABLE_5_1_DEVIATIONS = {
    "a1": 1.4 * _MM, "d1": 2.1 * _MM, "alpha1": 1.8 * _MRAD, "theta1": 0.9 * _MRAD,
    "a2": -0.6 * _MM, "d2": 0.4 * _MM, "alpha2": -0.7 * _MRAD, "theta2": -3.8 * _MRAD,
    "a3": 0.4 * _MM, "alpha3": 1.2 * _MRAD, "theta3": 1.7 * _MRAD, "beta3": -0.8 * _MRAD,
    "a4": -2.8 * _MM, "d4": 2.5 * _MM, "alpha4": 1.9 * _MRAD, "theta4": 2.9 * _MRAD,
    "a5": -0.9 * _MM, "d5": -1.8 * _MM, "alpha5": -1.6 * _MRAD, "theta5": -4.8 * _MRAD,
    "a6": 0.7 * _MM, "d6": 0.9 * _MM, "alpha6": 1.4 * _MRAD, "theta6": 3.9 * _MRAD,
    "aL": -0.4 * _MM, "alphaL": 0.9 * _MRAD,
}
