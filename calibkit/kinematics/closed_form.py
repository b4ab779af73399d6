"""Closed-form IK of a 6R arm with an offset shoulder, parallel joints 2-3 and a spherical
wrist, in the modified-DH form of the IRB 6600 (thesis Section 3.2.4, with its errata).

Position: the wrist centre (origin of frames 4 and 5) gives theta1 (Eq. 3.24, two shoulder
branches) and, through the planar problem of links 2-3 (Eq. 3.28-3.38), theta2 and theta3
(two elbow branches). Orientation: 3_R_6 = Rot(x, -pi/2) Rz(theta4) Ry(-theta5) Rz(theta6),
a Z-Y-Z decomposition (Eq. 3.39-3.44, with theta4' = theta4 + pi) with two wrist branches.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.kinematics.angles import representative_in_limits
from calibkit.model.chain import JointType
from calibkit.model.mdh import MdhRobot

WRIST_SINGULAR_TOL = 1e-9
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
        self.offsets = np.array([link.theta for link in links])
        self.d1, self.a2, self.a3 = links[0].d, links[1].a, links[2].a
        self.a4, self.d4, self.d6 = links[3].a, links[3].d, links[5].d
        self.base = pin.SE3(pin.exp3(np.array([0.0, 0.0, robot.theta0])),
                            np.array([0.0, 0.0, robot.d0]))
        self.six_T_tool = pin.SE3(pin.exp3(np.array([0.0, 0.0, robot.tool.theta])),
                                  np.array([0.0, 0.0, robot.tool.d]))
        self.lower, self.upper = np.asarray(robot.lower), np.asarray(robot.upper)

    def solve(self, target: pin.SE3, near: np.ndarray | None = None) -> list[IkSolution]:
        """Every branch reaching ``target`` (R_T_L, m) inside the limits, ordered by branch.

        Angles of joints with a range wider than 2 pi are the representative nearest ``near``
        (zero by default). Raises :class:`NumericalError` if the pose is out of reach.
        """
        near = np.zeros(6) if near is None else np.asarray(near, dtype=float)
        zero_T_six = self.base.actInv(target) * self.six_T_tool.inverse()
        wrist = zero_T_six.translation - self.d6 * zero_T_six.rotation[:, 2]
        radius = float(np.hypot(wrist[0], wrist[1]))
        height = self.d1 - wrist[2]
        solutions = []
        reachable = False
        for shoulder in (0, 1):
            phi1 = np.arctan2(wrist[1], wrist[0]) + (np.pi if shoulder else 0.0)
            rho = (radius if shoulder == 0 else -radius) - self.a2
            arm = self._arm(rho, height)
            for elbow, (phi2, phi3) in enumerate(arm):
                reachable = True
                for wrist_branch, (phi4, phi5, phi6, singular) in enumerate(
                        self._wrist(phi1, phi2, phi3, zero_T_six.rotation, near)):
                    q = np.array([phi1, phi2, phi3, phi4, phi5, phi6]) - self.offsets
                    q = self._in_limits(q, near)
                    if q is not None:
                        solutions.append(IkSolution(4 * shoulder + 2 * elbow + wrist_branch,
                                                    q, singular))
        if not reachable:
            raise NumericalError(
                "pose out of reach: the wrist centre is farther than the arm can stretch; "
                "check the target's units (mm) and frame")
        return solutions

    def _arm(self, rho: float, height: float) -> list[tuple[float, float]]:
        """(phi2, phi3) pairs with Rot2(phi2) v(phi3) = (rho, height) (Eq. 3.28-3.38)."""
        a3, a4, d4 = self.a3, self.a4, self.d4
        k = (rho * rho + height * height - a3 * a3 - a4 * a4 - d4 * d4) / (2.0 * a3)
        r4, psi = np.hypot(a4, d4), np.arctan2(d4, a4)
        cosine = k / r4
        if abs(cosine) > 1.0 + 1e-12:
            return []
        gamma = float(np.arccos(np.clip(cosine, -1.0, 1.0)))
        pairs = []
        for phi3 in (-psi + gamma, -psi - gamma):
            vx = a3 + a4 * np.cos(phi3) - d4 * np.sin(phi3)
            vy = a4 * np.sin(phi3) + d4 * np.cos(phi3)
            phi2 = np.arctan2(height, rho) - np.arctan2(vy, vx)
            pairs.append((float(phi2), float(phi3)))
        return pairs

    def _wrist(self, phi1, phi2, phi3, zero_R_six, near):
        """Two (phi4, phi5, phi6, singular) wrist branches (one when singular)."""
        zero_R_three = (_rz(phi1) @ _rx(-_HALF_PI) @ _rz(phi2) @ _rz(phi3))
        m = _rx(_HALF_PI) @ zero_R_three.T @ zero_R_six  # = Rz(phi4) Ry(-phi5) Rz(phi6)
        sin_b = float(np.hypot(m[0, 2], m[1, 2]))
        if sin_b < WRIST_SINGULAR_TOL:
            # theta5 = 0: only theta4 + theta6 is defined; keep theta4 at its seed.
            total = np.arctan2(m[1, 0], m[0, 0])
            phi4 = near[3] + self.offsets[3]
            return [(phi4, 0.0, total - phi4, True)]
        branches = []
        for sb in (sin_b, -sin_b):
            b = np.arctan2(sb, m[2, 2])
            phi4 = np.arctan2(m[1, 2] / sb, m[0, 2] / sb)
            phi6 = np.arctan2(m[2, 1] / sb, -m[2, 0] / sb)
            branches.append((float(phi4), float(-b), float(phi6), False))
        return branches

    def _in_limits(self, q: np.ndarray, near: np.ndarray) -> np.ndarray | None:
        out = np.empty(6)
        for i in range(6):
            value = representative_in_limits(q[i], self.lower[i], self.upper[i], near[i])
            if value is None:
                return None
            out[i] = value
        return out


def _rz(angle: float) -> np.ndarray:
    return pin.exp3(np.array([0.0, 0.0, angle]))


def _rx(angle: float) -> np.ndarray:
    return pin.exp3(np.array([angle, 0.0, 0.0]))


def _check_structure(robot: MdhRobot, tol: float = 1e-12) -> None:
    links = robot.links
    expected = [  # (link, attribute, value)
        (0, "alpha", 0.0), (0, "a", 0.0), (1, "alpha", -_HALF_PI), (1, "d", 0.0),
        (2, "alpha", 0.0), (2, "d", 0.0), (3, "alpha", -_HALF_PI),
        (4, "alpha", _HALF_PI), (4, "a", 0.0), (4, "d", 0.0),
        (5, "alpha", -_HALF_PI), (5, "a", 0.0),
    ]
    problems = []
    if len(links) != 6 or any(t is not JointType.REVOLUTE for t in robot.joint_types):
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
