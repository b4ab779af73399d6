"""Closed-form IK of a 6R arm with an offset shoulder, parallel joints 2-3 and a spherical
wrist, in the modified-DH form of the IRB 6600 (thesis Section 3.2.4, with its errata).

Position: the wrist centre (origin of frames 4 and 5) gives theta1 (Eq. 3.24, two shoulder
branches) and, through the planar problem of links 2-3 (Eq. 3.28-3.38), theta2 and theta3
(two elbow branches). Orientation: 3_R_6 = Rot(x, -pi/2) Rz(theta4) Ry(-theta5) Rz(theta6),
a Z-Y-Z decomposition (Eq. 3.39-3.44, with theta4' = theta4 + pi) with two wrist branches.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.kinematics.angles import representative_in_limits
from calibkit.model.chain import JointType
from calibkit.model.mdh import MdhRobot

WRIST_SINGULAR_TOL = 1e-9
# the advice of the error of a target beyond the arm's reach on the target's units: an API
# target is in metres (the command line names the unit of the file it read instead)
TARGET_UNITS = "the target's units (m)"
_HALF_PI = np.pi / 2


@dataclass(frozen=True)
class IkSolution:
    """One branch: ``branch`` = 4 * shoulder + 2 * elbow + wrist (0..7); joints in rad."""

    branch: int
    q: np.ndarray
    wrist_singular: bool


class SphericalWristIk:
    """All closed-form branches inside the joint limits for an :class:`MdhRobot` of the
    IRB 6600's structure; any other structure is refused at construction."""

    def __init__(self, robot: MdhRobot) -> None:
        _check_structure(robot)
        self.robot = robot
        links = robot.links
        self.offsets = [float(link.theta) for link in links]
        self.d1, self.a2, self.a3 = links[0].d, links[1].a, links[2].a
        self.a4, self.d4, self.d6 = links[3].a, links[3].d, links[5].d
        self.base = pin.SE3(pin.exp3(np.array([0.0, 0.0, robot.theta0])),
                            np.array([0.0, 0.0, robot.d0]))
        self.six_T_tool_inverse = pin.SE3(pin.exp3(np.array([0.0, 0.0, robot.tool.theta])),
                                          np.array([0.0, 0.0, robot.tool.d])).inverse()
        self.r4, self.psi = math.hypot(self.a4, self.d4), math.atan2(self.d4, self.a4)
        self.lower = [float(v) for v in robot.joints.lower]
        self.upper = [float(v) for v in robot.joints.upper]

    def solve(self, target: pin.SE3, near: np.ndarray | None = None,
              reach_slack: float = 0.0, limit_margin_rad: float = 0.0) -> list[IkSolution]:
        """Every branch reaching ``target`` (R_T_L, m) inside the limits, ordered by branch.

        Angles of joints with a range wider than 2 pi are the representative nearest ``near``
        (zero by default). Raises :class:`NumericalError` if the pose is out of reach.
        ``reach_slack`` > 0 accepts wrist centres slightly out of the nominal arm's reach
        (the elbow cosine up to 1 + slack, clamped): approximate seeds for a calibrated arm
        that reaches a little farther. ``limit_margin_rad`` > 0 widens every joint range by
        that much on both sides (starts for a calibrated arm whose nominal solution lies just
        past a limit; its own solution is checked against the real limits afterwards).
        """
        nearest = [0.0] * 6 if near is None else [float(v) for v in near]
        zero_T_six = self.base.actInv(target) * self.six_T_tool_inverse
        zero_R_six = zero_T_six.rotation
        wrist = zero_T_six.translation - self.d6 * zero_R_six[:, 2]
        wx, wy, wz = float(wrist[0]), float(wrist[1]), float(wrist[2])
        radius = math.hypot(wx, wy)
        height = self.d1 - wz
        solutions = []
        reachable = False
        for shoulder in (0, 1):
            phi1 = math.atan2(wy, wx) + (math.pi if shoulder else 0.0)
            rho = (radius if shoulder == 0 else -radius) - self.a2
            for elbow, (phi2, phi3) in enumerate(self._arm(rho, height, reach_slack)):
                reachable = True
                for wrist_branch, (phi4, phi5, phi6, singular) in enumerate(
                        self._wrist(phi1, phi2 + phi3, zero_R_six, nearest)):
                    q = self._in_limits((phi1, phi2, phi3, phi4, phi5, phi6), nearest,
                                        limit_margin_rad)
                    if q is not None:
                        solutions.append(IkSolution(4 * shoulder + 2 * elbow + wrist_branch,
                                                    q, singular))
        if not reachable:
            raise NumericalError(
                "pose out of reach: the wrist centre is farther than the arm can stretch; "
                f"check {TARGET_UNITS} and frame")
        return solutions

    def _arm(self, rho: float, height: float, slack: float) -> list[tuple[float, float]]:
        """(phi2, phi3) pairs with Rot2(phi2) v(phi3) = (rho, height) (Eq. 3.28-3.38)."""
        a3, a4, d4 = self.a3, self.a4, self.d4
        k = (rho * rho + height * height - a3 * a3 - a4 * a4 - d4 * d4) / (2.0 * a3)
        cosine = k / self.r4
        if abs(cosine) > 1.0 + 1e-12 + slack:
            return []
        gamma = math.acos(min(1.0, max(-1.0, cosine)))
        pairs = []
        for phi3 in (-self.psi + gamma, -self.psi - gamma):
            c3, s3 = math.cos(phi3), math.sin(phi3)
            vx = a3 + a4 * c3 - d4 * s3
            vy = a4 * s3 + d4 * c3
            pairs.append((math.atan2(height, rho) - math.atan2(vy, vx), phi3))
        return pairs

    def _wrist(self, phi1: float, phi23: float, zero_R_six: np.ndarray, near: list[float]):
        """Two (phi4, phi5, phi6, singular) wrist branches (one when singular)."""
        c1, s1, c, s = math.cos(phi1), math.sin(phi1), math.cos(phi23), math.sin(phi23)
        # rows of Rx(pi/2) 0_R_3^T with 0_R_3 = Rz(phi1) Rx(-pi/2) Rz(phi23)
        left = np.array([[c1 * c, s1 * c, -s], [s1, -c1, 0.0], [-c1 * s, -s1 * s, -c]])
        m = left @ zero_R_six  # = Rz(phi4) Ry(-phi5) Rz(phi6)
        m02, m12, m22 = float(m[0, 2]), float(m[1, 2]), float(m[2, 2])
        sin_b = math.hypot(m02, m12)
        if sin_b < WRIST_SINGULAR_TOL:
            # theta5 = 0: only theta4 + theta6 is defined; keep theta4 at its seed.
            total = math.atan2(float(m[1, 0]), float(m[0, 0]))
            phi4 = near[3] + self.offsets[3]
            return [(phi4, 0.0, total - phi4, True)]
        m20, m21 = float(m[2, 0]), float(m[2, 1])
        branches = []
        for sb in (sin_b, -sin_b):
            b = math.atan2(sb, m22)
            branches.append((math.atan2(m12 / sb, m02 / sb), -b,
                             math.atan2(m21 / sb, -m20 / sb), False))
        return branches

    def _in_limits(self, phi: tuple[float, ...], near: list[float],
                   margin: float = 0.0) -> np.ndarray | None:
        out = []
        for i in range(6):
            value = representative_in_limits(phi[i] - self.offsets[i], self.lower[i] - margin,
                                             self.upper[i] + margin, near[i])
            if value is None:
                return None
            out.append(value)
        return np.array(out)


def _check_structure(robot: MdhRobot, tol: float = 1e-12) -> None:
    links = robot.links
    expected = [  # (link, attribute, value)
        (0, "alpha", 0.0), (0, "a", 0.0), (1, "alpha", -_HALF_PI), (1, "d", 0.0),
        (2, "alpha", 0.0), (2, "d", 0.0), (3, "alpha", -_HALF_PI),
        (4, "alpha", _HALF_PI), (4, "a", 0.0), (4, "d", 0.0),
        (5, "alpha", -_HALF_PI), (5, "a", 0.0),
    ]
    problems = []
    if len(links) != 6 or any(t is not JointType.REVOLUTE for t in robot.joints.types):
        problems.append("six revolute joints")
    else:
        problems += [f"{name}{i + 1} = {value:g}" for i, name, value in expected
                     if abs(getattr(links[i], name) - value) > tol]
        if links[2].beta not in (None, 0.0):
            problems.append("beta3 = 0")
        if abs(robot.tool.alpha) > tol or abs(robot.tool.a) > tol:
            problems.append("alphaL = aL = 0")
        identity = pin.SE3.Identity()
        if not (robot.base_fixed.isApprox(identity, 1e-12)
                and robot.tool_fixed.isApprox(identity, 1e-12)):
            problems.append("no base/tool residual transform")
    if problems:
        raise NumericalError(
            f"closed-form IK needs the IRB 6600 structure ({', '.join(problems)}); use the "
            "numerical IK for this model")
