"""The arm configuration (shoulder, elbow, wrist flags; ABB confdata) of any joint vector of
a 6R spherical-wrist arm (axes 2 and 3 parallel, axes 4, 5 and 6 through one point), read from
its nominal joint axes alone: for robots without the closed form of
``calibkit.kinematics.closed_form`` (the built-in IRB 120 from its URDF).

The three quantities, each zero on the boundary between two configurations, are those of
``calibkit.kinematics.configuration`` (equal to them on the IRB 6600, tested), built from
the joint frames of the nominal chain at q (world placements, z = the joint's axis):

- shoulder (m): the wrist centre w's distance in front of axis 1 along the arm's forward
  direction f = z1 x z2 (perpendicular to axis 1 and to axis 2, the normal of the arm's
  plane), signed so that the wrist centre at q = 0 is in front (> 0: flag 0, in front of
  axis 1; < 0: flag 1, behind it);
- elbow (a sine): the side of the lower arm's line (axis 2 to axis 3, in the plane normal to
  axis 2) the wrist centre lies on, n2 . (u x v) / (|u| |v|) with u from axis 2 to axis 3 and
  v from axis 3 to the wrist centre, signed so that the side at q = 0 is > 0 (flag 0);
- wrist (a sine): sin(q5), the sign of axis 5 (> 0: flag 1; ABB's cfx counts it the other
  way: ``cfx = branch XOR 1``, :mod:`calibkit.kinematics.abb_confdata`).

"In front" is thus the side the arm points to at q = 0 and the elbow's side the one it has
at q = 0, as ABB's zero position (upper arm up, forearm forward) is; the sign of axis 5 is
that of q5 where q are ABB's axis angles (``Robot.controller`` is ABB). A quantity within
``BOUNDARY_TOL`` of zero is on its boundary (flag None, either neighbour fits).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from calibkit.kinematics.abb_confdata import Confdata, confdata_of
from calibkit.kinematics.configuration import BOUNDARY_TOL, Flags, branch_number
from calibkit.kinematics.screw_ik import ScrewFamily, ScrewIk
from calibkit.model.chain import KinematicChain
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Controller, Robot


@dataclass(frozen=True, eq=False)
class ArmConfiguration:
    """Reads the configuration of joint vectors of one nominal spherical-wrist 6R chain."""

    model: ParametricModel  # the nominal chain
    wrist_in_frame4: np.ndarray  # the wrist centre in joint frame 4, m
    shoulder_sign: float  # +-1: makes the wrist centre at q = 0 in front of axis 1
    elbow_sign: float  # +-1: makes the elbow's side at q = 0 positive

    @classmethod
    def of(cls, chain: KinematicChain) -> ArmConfiguration | None:
        """The configuration reader of ``chain``'s nominal arm, or None if it is not a 6R
        spherical-wrist arm whose q = 0 lies off the shoulder and elbow boundaries."""
        screw = ScrewIk.of(chain)
        if screw is None or screw.family is not ScrewFamily.SPHERICAL_WRIST:
            return None
        model = ParametricModel(chain)
        frame4 = model.joint_frames(np.zeros(6))[3]
        reader = cls(model, frame4.actInv(screw.wrist_point), 1.0, 1.0)
        shoulder, elbow, _ = reader.quantities(np.zeros(6))
        if abs(shoulder) <= BOUNDARY_TOL or abs(elbow) <= BOUNDARY_TOL:
            return None
        return cls(model, reader.wrist_in_frame4, math.copysign(1.0, shoulder),
                   math.copysign(1.0, elbow))

    def quantities(self, q: np.ndarray) -> tuple[float, float, float]:
        """(shoulder in m, elbow sine, sin(q5)) of joint values ``q`` (module docstring)."""
        frames = self.model.joint_frames(np.asarray(q, dtype=float))
        wrist = frames[3].act(self.wrist_in_frame4)
        axis1, axis2 = frames[0].rotation[:, 2], frames[1].rotation[:, 2]
        forward = np.cross(axis1, axis2)
        shoulder = float(forward @ (wrist - frames[0].translation)) / float(
            np.linalg.norm(forward))

        def flat(v: np.ndarray) -> np.ndarray:
            return v - axis2 * float(axis2 @ v)

        lower_arm = flat(frames[2].translation - frames[1].translation)
        forearm = flat(wrist - frames[2].translation)
        elbow = float(axis2 @ np.cross(lower_arm, forearm)) / float(
            np.linalg.norm(lower_arm) * np.linalg.norm(forearm))
        return self.shoulder_sign * shoulder, self.elbow_sign * elbow, math.sin(float(q[4]))

    def flags(self, q: np.ndarray, tol: float = BOUNDARY_TOL) -> Flags:
        """(shoulder, elbow, wrist) flags of ``q``, each 0, 1 or None (on the boundary), as
        :func:`calibkit.kinematics.configuration.branch_flags` numbers them."""
        shoulder, elbow, wrist = self.quantities(q)
        return (_flag(shoulder, tol, positive=0), _flag(elbow, tol, positive=0),
                _flag(wrist, tol, positive=1))

    def branch(self, q: np.ndarray, prefer: Flags = (None, None, None)) -> int:
        """The branch number (0..7) of ``q``; a flag on its boundary takes ``prefer``'s."""
        return branch_number(self.flags(q), prefer)

    def confdata(self, q: np.ndarray, prefer: Flags = (None, None, None)) -> Confdata:
        """ABB confdata of ``q`` (ABB axis angles, rad)."""
        return confdata_of(q, self.branch(q, prefer))


def _flag(value: float, tol: float, positive: int) -> int | None:
    if abs(value) <= tol:
        return None
    return positive if value > 0 else 1 - positive


def confdata_reader(robot: Robot) -> ArmConfiguration | None:
    """The configuration reader of an ABB robot without the closed form (the built-in
    IRB 120): the robots whose confdata comes from their joint axes; None for the others."""
    if robot.controller is not Controller.ABB or robot.closed_form_ik is not None:
        return None
    return ArmConfiguration.of(robot.chain)


def gives_confdata(robot: Robot) -> bool:
    """Whether calibkit gives ``robot``'s targets ABB confdata: an ABB robot with the closed
    form, or one whose configuration :func:`confdata_reader` reads."""
    return robot.controller is Controller.ABB and (
        robot.closed_form_ik is not None or confdata_reader(robot) is not None)
