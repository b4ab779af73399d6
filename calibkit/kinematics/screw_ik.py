"""Analytic IK of two families of 6R arms from their joint axes alone (product of
exponentials, Paden-Kahan subproblems), whatever the URDF's frame conventions:

- **spherical wrist**: axes 2 and 3 parallel, axes 4, 5 and 6 through one point (the wrist
  centre): most industrial arms (ABB, KUKA, Fanuc...; the IRB 120 from its URDF);
- **UR**: axes 2, 3 and 4 parallel, axes 5 and 6 meeting (Universal Robots' arms).

At q = 0 joint i turns about the line through ``point[i]`` along ``axis[i]`` (R frame) and
the tip is at ``tip_at_zero``; then R_T_tip(q) = e1(q1) ... e6(q6) tip_at_zero, each e_i a
rotation about its axis as it is at q = 0. Every family has 2 x 2 x 2 solutions (shoulder,
elbow, wrist). They are exact for the chain they were built from (the nominal one); for a
calibrated chain they are the starts of numerical IK (``calibkit.kinematics.inverse``). The
angles nearest ``near`` inside the joint limits are returned (2 pi apart ones are the same
configuration); a singular pose (a free angle) takes ``near``'s value for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np
import pinocchio as pin

from calibkit.kinematics.angles import representative_in_limits
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.parametric import ParametricModel

# axes closer than this to parallel (sine) or to meeting (m) are taken as such
STRUCTURE_TOL = 1e-9
# a solution is kept if it reaches the target to this (m, rad) on the chain it was built from
ACCEPT_ERROR = 1e-6
# cosines up to this beyond 1 are clamped (a stretched arm), beyond it there is no solution
COSINE_SLACK = 1e-9


class ScrewFamily(Enum):
    """The 6R structures this module solves."""

    SPHERICAL_WRIST = "spherical wrist"  # 2 || 3, 4-5-6 meet
    UR = "UR"  # 2 || 3 || 4, 5-6 meet


@dataclass(frozen=True, eq=False)
class ScrewIk:
    """Analytic IK of a chain of :class:`ScrewFamily` ``family`` (see the module)."""

    family: ScrewFamily
    axis: np.ndarray  # (6, 3) unit directions at q = 0, R frame
    point: np.ndarray  # (6, 3) a point of each axis, m
    tip_at_zero: pin.SE3
    wrist_point: np.ndarray  # where the wrist axes meet (4-5-6, or 5-6 for UR), m
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, chain: KinematicChain, values: np.ndarray | None = None) -> ScrewIk | None:
        """The analytic IK of ``chain`` with parameter ``values`` (nominal by default), or
        None if it is not six revolute joints of either family."""
        if chain.n_joints != 6 or any(t is not JointType.REVOLUTE for t in chain.joint_types):
            return None
        model = ParametricModel(chain, values)
        frames = model.joint_frames(np.zeros(6))
        axis = np.array([f.rotation[:, 2] for f in frames])
        point = np.array([f.translation for f in frames])
        tip = model.fk(np.zeros(6))

        def parallel(i: int, j: int) -> bool:
            return bool(np.linalg.norm(np.cross(axis[i], axis[j])) < STRUCTURE_TOL)

        for family, parallel_joints, meeting in (
                (ScrewFamily.SPHERICAL_WRIST, (1, 2), (3, 4, 5)),
                (ScrewFamily.UR, (1, 2, 3), (4, 5))):
            if not all(parallel(parallel_joints[0], j) for j in parallel_joints[1:]):
                continue
            wrist = _meeting_point(axis, point, meeting)
            n = axis[1]
            if wrist is None or parallel(0, 1) or np.linalg.norm(
                    np.cross(axis[meeting[0]], n)) < STRUCTURE_TOL:
                continue
            return cls(family, axis, point, tip, wrist, chain.lower.copy(), chain.upper.copy())
        return None

    def solve(self, target: pin.SE3, near: np.ndarray | None = None,
              limit_margin_rad: float = 0.0) -> list[np.ndarray]:
        """The joint values (rad) reaching ``target`` (R_T_tip) inside the joint limits
        (widened by ``limit_margin_rad`` on both sides: starts for a calibrated arm), one per
        configuration: up to 8, none when the pose is out of reach."""
        near = np.zeros(6) if near is None else np.asarray(near, dtype=float)
        motion = target * self.tip_at_zero.inverse()  # = e1 ... e6
        solve = self._spherical if self.family is ScrewFamily.SPHERICAL_WRIST else self._ur
        solutions: list[np.ndarray] = []
        for angles in solve(motion, near):
            q = self._in_limits(angles, near, limit_margin_rad)
            if q is None or not self._reaches(q, target):
                continue
            if not any(np.max(np.abs(_wrapped(q - other))) < 1e-9 for other in solutions):
                solutions.append(q)
        return solutions

    # -- the two families ------------------------------------------------------------------

    def _spherical(self, motion: pin.SE3, near: np.ndarray) -> list[list[float]]:
        a, p = self.axis, self.point
        wrist_target = motion.act(self.wrist_point)  # = e1 e2 e3 (wrist point)
        out = []
        for q1 in self._shoulder(wrist_target, near[0]):
            arm_target = self._turn(0, q1).actInv(wrist_target)  # = e2 e3 (wrist point)
            for q3 in _distance_angles(a[2], p[2], self.wrist_point, p[1], arm_target):
                q2 = _rotation_angle(a[1], p[1], self._turn(2, q3).act(self.wrist_point),
                                     arm_target)
                upper_arm = (self._turn(0, q1) * self._turn(1, q2) * self._turn(2, q3))
                wrist_rotation = upper_arm.rotation.T @ motion.rotation  # R4 R5 R6
                for q4, q5, q6 in self._wrist(wrist_rotation, near):
                    out.append([q1, q2, q3, q4, q5, q6])
        return out

    def _ur(self, motion: pin.SE3, near: np.ndarray) -> list[list[float]]:
        a, p = self.axis, self.point
        n = a[1]
        wrist_target = motion.act(self.wrist_point)  # = e1 .. e4 (5-6 meeting point)
        out = []
        for q1 in self._shoulder(wrist_target, near[0]):
            first = self._turn(0, q1)
            # n . (R5 a6) = n . (R1^T R a6): joints 2-4 turn about n, joint 6 about a6
            seen = first.rotation.T @ motion.rotation @ a[5]
            for q5 in _cosine_angles(*_rodrigues_terms(a[4], a[5], n), float(n @ seen),
                                     near[4]):
                r5 = pin.exp3(a[4] * q5)
                # R6 (R^T R1 n) = R5^T n
                q6 = _vector_angle(a[5], motion.rotation.T @ first.rotation @ n, r5.T @ n,
                                   near[5])
                rest = first.actInv(motion) * (self._turn(4, q5) * self._turn(5, q6)).inverse()
                arm_target = rest.act(p[3])  # = e2 e3 (a point of axis 4)
                for q3 in _distance_angles(a[2], p[2], p[3], p[1], arm_target):
                    q2 = _rotation_angle(a[1], p[1], self._turn(2, q3).act(p[3]), arm_target)
                    r4 = (pin.exp3(a[2] * q3).T @ pin.exp3(a[1] * q2).T @ rest.rotation)
                    out.append([q1, q2, q3, _angle_about(a[3], r4), q5, q6])
        return out

    # -- pieces ----------------------------------------------------------------------------

    def _turn(self, k: int, angle: float) -> pin.SE3:
        """e_k(angle): the rotation by ``angle`` about joint k's axis at q = 0."""
        rotation = pin.exp3(self.axis[k] * angle)
        return pin.SE3(rotation, self.point[k] - rotation @ self.point[k])

    def _shoulder(self, wrist_target: np.ndarray, near: float) -> list[float]:
        """q1 with n . e1^-1(wrist_target) = n . wrist_point (joints 2.. keep n components)."""
        n, a1, p1 = self.axis[1], self.axis[0], self.point[0]
        u = wrist_target - p1
        a_term, b_term, c_term = _rodrigues_terms(a1, n, u)
        return _cosine_angles(a_term, b_term, c_term, float(n @ (self.wrist_point - p1)), near)

    def _wrist(self, rotation: np.ndarray, near: np.ndarray) -> list[tuple[float, float, float]]:
        """(q4, q5, q6) with R4 R5 R6 = ``rotation`` (axes 4, 5, 6 meeting)."""
        a4, a5, a6 = self.axis[3], self.axis[4], self.axis[5]
        seen = rotation @ a6  # = R4 R5 a6
        out = []
        for q5 in _cosine_angles(*_rodrigues_terms(a5, a6, a4), float(a4 @ seen), near[4]):
            r5 = pin.exp3(a5 * q5)
            q4 = _vector_angle(a4, r5 @ a6, seen, near[3])
            r6 = (pin.exp3(a4 * q4) @ r5).T @ rotation
            out.append((q4, q5, _angle_about(a6, r6)))
        return out

    def _in_limits(self, angles: list[float], near: np.ndarray, margin: float
                   ) -> np.ndarray | None:
        out = []
        for k, angle in enumerate(angles):
            value = representative_in_limits(angle, float(self.lower[k]) - margin,
                                             float(self.upper[k]) + margin, float(near[k]))
            if value is None:
                return None
            out.append(value)
        return np.array(out)

    def _reaches(self, q: np.ndarray, target: pin.SE3) -> bool:
        reached = self.tip_at_zero
        for k in reversed(range(6)):
            reached = self._turn(k, float(q[k])) * reached
        error = pin.log6(reached.actInv(target)).vector
        return bool(np.linalg.norm(error[:3]) < ACCEPT_ERROR
                    and np.linalg.norm(error[3:]) < ACCEPT_ERROR)


def _meeting_point(axis: np.ndarray, point: np.ndarray, joints: tuple[int, ...]
                   ) -> np.ndarray | None:
    """The point where the axes of ``joints`` meet (the first two not parallel), or None."""
    i, j = joints[0], joints[1]
    cross = np.cross(axis[i], axis[j])
    if np.linalg.norm(cross) < STRUCTURE_TOL:
        return None
    # closest points of the two lines: p_i + s a_i = p_j + t a_j (least squares)
    matrix = np.column_stack([axis[i], -axis[j]])
    (s, t), *_ = np.linalg.lstsq(matrix, point[j] - point[i], rcond=None)
    on_i, on_j = point[i] + s * axis[i], point[j] + t * axis[j]
    if np.linalg.norm(on_i - on_j) > STRUCTURE_TOL:
        return None
    meeting = (on_i + on_j) / 2
    for k in joints[2:]:
        offset = meeting - point[k]
        if np.linalg.norm(offset - axis[k] * (axis[k] @ offset)) > STRUCTURE_TOL:
            return None
    return meeting


def _rodrigues_terms(axis: np.ndarray, vector: np.ndarray, onto: np.ndarray
                     ) -> tuple[float, float, float]:
    """(A, B, C) with onto . (Rot(axis, t) vector) = A cos t + B sin t + C."""
    along = float(axis @ vector) * float(axis @ onto)
    return (float(onto @ vector) - along, float(np.cross(axis, vector) @ onto), along)


def _cosine_angles(a: float, b: float, c: float, value: float, near: float) -> list[float]:
    """The angles t with a cos t + b sin t + c = ``value``: two, one (a tangent), ``near``
    if every t does (a singular pose), none if no t does."""
    radius = math.hypot(a, b)
    if radius < STRUCTURE_TOL:
        return [near] if abs(value - c) < ACCEPT_ERROR else []
    cosine = (value - c) / radius
    if abs(cosine) > 1.0 + COSINE_SLACK:
        return []
    phase, spread = math.atan2(b, a), math.acos(min(1.0, max(-1.0, cosine)))
    return [phase + spread, phase - spread]


def _distance_angles(axis: np.ndarray, on_axis: np.ndarray, moved: np.ndarray,
                     centre: np.ndarray, reached: np.ndarray) -> list[float]:
    """Angles t of a turn about (``axis``, ``on_axis``) that bring ``moved`` as far from the
    line through ``centre`` parallel to ``axis`` as ``reached`` is (Paden-Kahan 3)."""
    def flat(v: np.ndarray) -> np.ndarray:
        return v - axis * float(axis @ v)

    u, v = flat(moved - on_axis), flat(centre - on_axis)
    distance_squared = float(flat(reached - centre) @ flat(reached - centre))
    value = (u @ u + v @ v - distance_squared) / 2  # = (Rot u) . v
    return _cosine_angles(float(u @ v), float(np.cross(axis, u) @ v), 0.0, float(value), 0.0)


def _rotation_angle(axis: np.ndarray, on_axis: np.ndarray, moved: np.ndarray,
                    reached: np.ndarray) -> float:
    """The turn about (``axis``, ``on_axis``) that brings ``moved`` onto ``reached``'s
    direction from the axis (Paden-Kahan 1)."""
    return _vector_angle(axis, moved - on_axis, reached - on_axis, 0.0)


def _vector_angle(axis: np.ndarray, moved: np.ndarray, reached: np.ndarray,
                  near: float) -> float:
    """The turn about ``axis`` that brings vector ``moved`` onto ``reached``'s direction in
    the plane normal to the axis; ``near`` if either is along the axis (any turn does)."""
    u = moved - axis * float(axis @ moved)
    v = reached - axis * float(axis @ reached)
    if np.linalg.norm(u) < STRUCTURE_TOL or np.linalg.norm(v) < STRUCTURE_TOL:
        return near
    return math.atan2(float(axis @ np.cross(u, v)), float(u @ v))


def _angle_about(axis: np.ndarray, rotation: np.ndarray) -> float:
    """The angle of ``rotation``, a rotation about ``axis``."""
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    u = np.cross(axis, helper)
    return _vector_angle(axis, u, rotation @ u, 0.0)


def _wrapped(delta: np.ndarray) -> np.ndarray:
    return (delta + math.pi) % (2 * math.pi) - math.pi
