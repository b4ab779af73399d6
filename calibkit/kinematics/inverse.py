"""IK of a target pose on any model: closed-form branches of the nominal robot (when it has
a closed form) refined by numerical IK on the model in use, or numerical IK from a seed.

A compliant model (``kinematics.compliant.CompliantModel``) is solved for the commanded
joints whose deflected pose is the target; its closed-form seeds are always refined.

A refined solution keeps its branch label only if its own configuration
(``calibkit.kinematics.configuration``) is still that branch; a start clamped onto the
stretched arm is first nudged toward its elbow (``nudged_starts``), and a solution that still
slid onto another branch is dropped rather than mislabelled.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.kinematics.angles import TWO_PI
from calibkit.kinematics.best_fit import (
    BEST_FIT_ROTATION_LIMIT_RAD,
    best_fits,
    nominal_arm_in_frame,
    pose_miss,
    solve_tool_pose,
)
from calibkit.kinematics.closed_form import IkSolution, SphericalWristIk
from calibkit.kinematics.compliant import CalibratedModel, CompliantModel
from calibkit.kinematics.configuration import (
    branch_flags,
    branch_number,
    branch_of,
    changed_flags,
    flags_of_branch,
    mirrored_starts,
    nudged_starts,
)
from calibkit.kinematics.joint_gains_at_use import GainedModel
from calibkit.kinematics.joint_limits import described_violation, limit_violations
from calibkit.kinematics.numerical import (
    POSE_DOF,
    NumericalIkResult,
    solve_held_at_limits,
    solve_numerical_ik,
)
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.segment_change import ANOTHER_FRAME_M, ANOTHER_FRAME_RAD
from calibkit.robots.registry import Robot

# Calibration changes link lengths by millimetres: a target the calibrated arm reaches at full
# stretch can lie just outside the nominal arm's reach; its clamped closed form still seeds.
SEED_REACH_SLACK = 0.01
# ... and its nominal solution can lie just past a joint limit that the calibrated one keeps
# (q5 at 119 deg of 120): seeds up to this far past the limits are refined too; what they
# refine to must lie inside
SEED_LIMIT_MARGIN_RAD = 0.1


# A base or tool segment farther than this from the nominal one is another frame (a tracker's
# frame identified as the base, a probe's tip as the tool), not a calibration's millimetres
# and milliradians
FRAME_CHANGE_M = ANOTHER_FRAME_M
FRAME_CHANGE_RAD = ANOTHER_FRAME_RAD


@dataclass(frozen=True, eq=False)
class NominalFrames:
    """How the nominal closed form should see the targets of the chain with some parameter
    values (poses in that model's reference frame): where the calibrated base segment S0 is
    another frame than the nominal one (beyond FRAME_CHANGE_M or FRAME_CHANGE_RAD; an
    identified base may be the tracker's frame, metres away, where the closed form found
    every pose out of reach) a target is carried over to the nominal base, S0n S0^-1 target;
    likewise for the tool segment SN (target SN^-1 SNn). A calibration's own deviations are
    left in the target, so that the nominal solution is the one of the pose asked for.
    ``base``, ``tool``: those changes, None where the segment is the nominal frame."""

    base: pin.SE3 | None
    tool: pin.SE3 | None

    @classmethod
    def of(cls, chain: KinematicChain, values: np.ndarray) -> NominalFrames:
        """The frames of ``chain`` with ``values`` (m, rad)."""
        nominal = chain.table.nominal()
        last = chain.n_joints
        base = chain.segment_transform(0, nominal) * chain.segment_transform(0, values).inverse()
        tool = chain.segment_transform(last, values).inverse() * chain.segment_transform(
            last, nominal)
        return cls(base if _another_frame(base) else None,
                   tool if _another_frame(tool) else None)

    def target(self, target: pin.SE3) -> pin.SE3:
        """``target`` as the nominal closed form solves it."""
        mapped = target if self.base is None else self.base * target
        return mapped if self.tool is None else mapped * self.tool


def _another_frame(change: pin.SE3) -> bool:
    return bool(np.linalg.norm(change.translation) > FRAME_CHANGE_M
                or np.linalg.norm(pin.log3(change.rotation)) > FRAME_CHANGE_RAD)


def closed_form_seeds(ik: SphericalWristIk, target: pin.SE3, near: np.ndarray | None = None,
                      calibrated: bool = True, limit_margin_rad: float = 0.0
                      ) -> list[IkSolution]:
    """The nominal closed form's branches reaching ``target``: exact for the nominal model,
    seeds for numerical IK on a ``calibrated`` one (then up to SEED_REACH_SLACK beyond the
    nominal reach, clamped); ``limit_margin_rad`` widens the joint limits."""
    return ik.solve(target, near=near, reach_slack=SEED_REACH_SLACK if calibrated else 0.0,
                    limit_margin_rad=limit_margin_rad)


# Without a closed form, numerical IK from the nominal arm's analytic solutions where its
# joint axes have one (``Robot.screw_ik``: UR arms, spherical wrists), then from this many
# starts: the middle of the joint ranges and random ones (seeded, so the same file gives the
# same solutions), each distinct configuration kept; one start alone missed a fifth of
# reachable poses of a UR5 or a Panda, and the 24 missed 1-2 of a UR5's 8 on a third.
NUMERICAL_STARTS = 24
# when none of them reaches the pose, up to this many more (other seeded random points),
# until one does: a redundant arm (a G1's 7-joint arm, an odd chain) missed 1-2 poses in 8
# that its own joints had reached
FALLBACK_STARTS = 200
# solutions closer than this (every joint; rad or m) are one configuration: next to a
# singularity (a stretched arm) the solutions that reach a pose to 1e-9 m spread over 1e-4
# rad (the error is quadratic there), and a SCARA's one pose came back as 19 rows
DISTINCT_RAD = 1e-3
# a joint value this far (rad) past a limit after a whole turn is inside it (round-off)
TURN_LIMIT_TOL = 1e-12


def numerical_starts(robot: Robot, count: int = NUMERICAL_STARTS,
                     seed: int = 0) -> list[np.ndarray]:
    """The starts of numerical IK without a seed: the middle of the joint ranges (0 for a
    continuous joint), then ``count`` - 1 uniform random points inside the sampling bounds
    (seeded: always the same); with another ``seed``, ``count`` random points alone."""
    lower, upper = robot.chain.joints.sampling_bounds()
    if seed != 0:
        return list(np.random.default_rng(seed).uniform(lower, upper, (count, len(lower))))
    bounded = np.isfinite(robot.chain.lower) & np.isfinite(robot.chain.upper)
    middle = np.where(bounded, (lower + upper) / 2, 0.0)
    points = np.random.default_rng(0).uniform(lower, upper, (max(count - 1, 0), len(lower)))
    return [middle, *points]


def inverse_kinematics(robot: Robot, model: CalibratedModel, target: pin.SE3,
                       seed: np.ndarray | None = None, seed_option: str = "seed"
                       ) -> list[tuple[int, np.ndarray]]:
    """(branch, q) pairs reaching ``target`` on ``model`` within the joint limits, each
    followed by its whole turns of revolute joints wider than 2 pi that stay inside the limits
    (:func:`with_other_turns`: other commands of one configuration); only the one nearest
    ``seed`` when a seed is given. Branch -1: numerical solution without a
    closed form; for an arm of fewer than 6 joints, best fits (the tool point on the target,
    the orientation the nearest the arm reaches; refused past 10 mrad where the nominal arm
    misses it too: ``kinematics.best_fit``).
    Raises :class:`NumericalError` when nothing reaches the target, whose message names the
    caller's seed option ``seed_option``."""
    candidates: list[tuple[int, np.ndarray]] = []
    nominal_model = np.array_equal(model.values, robot.chain.table.nominal()) and \
        not isinstance(model, CompliantModel | GainedModel)
    if robot.closed_form_ik is not None:
        closed = closed_form_seeds(robot.closed_form_ik,
                                   NominalFrames.of(robot.chain, model.values).target(target),
                                   seed, calibrated=not nominal_model,
                                   limit_margin_rad=0.0 if nominal_model
                                   else SEED_LIMIT_MARGIN_RAD)
        candidates = [(s.branch, s.q) for s in closed]
    elif seed is not None:
        candidates = [(-1, np.asarray(seed, dtype=float))]
    else:
        analytic = [] if robot.screw_ik is None else robot.screw_ik.solve(
            NominalFrames.of(robot.chain, model.values).target(target),
            limit_margin_rad=0.0 if nominal_model else SEED_LIMIT_MARGIN_RAD)
        candidates = [(-1, start) for start in [*analytic, *numerical_starts(robot)]]
    solutions: list[tuple[int, np.ndarray]] = []
    outside: list[np.ndarray] = []  # solutions reaching the target past a joint limit
    ik = robot.closed_form_ik
    if ik is None:
        revolute = np.array([t is JointType.REVOLUTE for t in robot.chain.joint_types])
        # whether a best fit's miss is the arm's: the nominal links in the targets' frame
        nominal = nominal_arm_in_frame(robot.chain, model.values)
        # without a seed, solutions inside the limits first: a redundant arm's starts that
        # end past a limit are held at it (solve_numerical_ik) only where none is inside
        # (the rows of ik without seeds as before review r225 M1)
        for _, start in candidates:
            result = solve_tool_pose(model, target, start, nominal,
                                     hold_at_limits=seed is not None)
            _keep_outside(result, outside)
            if result.converged and result.within_limits and not any(
                    _same_configuration(result.q, q, revolute) for _, q in solutions):
                solutions.append((-1, result.q))
        if seed is None and not solutions:
            for past in outside:
                held = solve_held_at_limits(model, target, past)
                if held is not None and not any(
                        _same_configuration(held, q, revolute) for _, q in solutions):
                    solutions.append((-1, held))
        if not solutions and seed is None:
            for start in numerical_starts(robot, FALLBACK_STARTS, seed=1):
                result = solve_tool_pose(model, target, start, nominal)
                _keep_outside(result, outside)
                if result.converged and result.within_limits:
                    solutions.append((-1, result.q))
                    break
    else:
        solutions = _refined_branches(ik, model, target, candidates, nominal_model, outside)
        if seed is not None and not nominal_model:
            # the seed's own refinement competes for the nearest (next to a singularity the
            # branches' refinements can all end far from a seed that is a solution itself)
            result = solve_numerical_ik(model, target, np.asarray(seed, dtype=float))
            _keep_outside(result, outside)
            if result.converged and result.within_limits:
                solutions.append((branch_of(ik, result.q), result.q))
    if not solutions:
        n = robot.chain.n_joints
        reach = (f"the tool point to 1e-9 m, the orientation within "
                 f"{BEST_FIT_ROTATION_LIMIT_RAD * 1e3:g} mrad, or as near as the nominal arm "
                 f"gets: a {n}-joint arm reaches a {n}-dimensional set of tool poses"
                 ) if best_fits(n) else "to 1e-9 m, 1e-9 rad"
        if outside:
            raise NumericalError(_past_limits_message(robot.chain, outside, reach,
                                                      seed_option))
        raise NumericalError(
            f"no joint solution inside the joint limits reaches the pose ({reach}); "
            f"check that it is in the workspace, or give `{seed_option}` near a solution")
    solutions = with_other_turns(solutions, robot.chain)
    if seed is not None:
        distances = [np.linalg.norm(q - seed) for _, q in solutions]
        return [solutions[int(np.argmin(distances))]]
    return solutions


def _keep_outside(result: NumericalIkResult, outside: list[np.ndarray]) -> None:
    """``result``'s q appended to ``outside`` where it reaches the target past a limit."""
    if result.converged and not result.within_limits:
        outside.append(result.q)


def _past_limits_message(chain: KinematicChain, outside: list[np.ndarray], reach: str,
                         seed_option: str) -> str:
    """Why a target is refused whose only solutions found (``outside``) lie past a joint
    limit: the one past the fewest limits, by the least, and its joints past them, by how
    much; for a redundant arm, that its other joints did not reach the target with those
    held at their limits (``solve_numerical_ik``)."""
    def how_far(q: np.ndarray) -> tuple[int, float]:
        violations = limit_violations(q, chain)
        return len(violations), max((v.excess for v in violations), default=0.0)

    violations = limit_violations(min(outside, key=how_far), chain)
    named = "; ".join(described_violation(v, chain) for v in violations)
    joints = ", ".join(f"q{v.joint + 1}" for v in violations)
    held = (f"; solved again from there with {joints} held at "
            f"{'its limit' if len(violations) == 1 else 'their limits'}, the other "
            f"{chain.n_joints - len(violations)} joints did not reach it"
            ) if chain.n_joints > POSE_DOF else ""
    return (f"no joint solution inside the joint limits reaches the pose ({reach}): the "
            f"solutions found lie past a joint limit, the nearest with {named}{held}; move the "
            f"pose away from that limit, or give `{seed_option}` near a solution inside the "
            "limits")


def whole_turns(q: np.ndarray, chain: KinematicChain) -> list[np.ndarray]:
    """``q`` (rad, m) and every joint vector that differs from it by whole turns (2 pi k) of
    revolute joints with finite limits and stays inside those limits (to 1e-12 rad), each
    combination once: ``q`` first, then the others in ascending order of their turns (the
    last joint's fastest). A continuous joint keeps its value (its turns are endless)."""
    choices = []
    for i, joint_type in enumerate(chain.joint_types):
        lower, upper = float(chain.lower[i]), float(chain.upper[i])
        if joint_type is not JointType.REVOLUTE or not (np.isfinite(lower)
                                                        and np.isfinite(upper)):
            choices.append([0])
            continue
        first = math.ceil((lower - TURN_LIMIT_TOL - q[i]) / TWO_PI)
        last = math.floor((upper + TURN_LIMIT_TOL - q[i]) / TWO_PI)
        choices.append(sorted(set(range(first, last + 1)) | {0}))
    turns = [np.array(k, dtype=float) for k in itertools.product(*choices) if any(k)]
    return [q, *(q + TWO_PI * k for k in turns)]


def with_other_turns(solutions: list[tuple[int, np.ndarray]], chain: KinematicChain
                     ) -> list[tuple[int, np.ndarray]]:
    """``solutions`` (branch, q), each followed by its other turns inside the limits
    (:func:`whole_turns`, the same branch) that are not already a solution (every joint
    within DISTINCT_RAD); where every revolute range spans at most 2 pi, ``solutions`` as
    they are."""
    expanded: list[tuple[int, np.ndarray]] = []
    for branch, q in solutions:
        expanded.append((branch, q))
        for turned in whole_turns(q, chain)[1:]:
            if not any(np.max(np.abs(turned - other)) < DISTINCT_RAD
                       for _, other in (*solutions, *expanded)):
                expanded.append((branch, turned))
    return expanded


def configuration_indices(solutions: list[tuple[int, np.ndarray]], chain: KinematicChain
                          ) -> list[int]:
    """Per solution (branch, q) of one target, the 0-based index of its arm configuration,
    in order of first appearance: whole turns of revolute joints are one configuration (the
    rows :func:`with_other_turns` adds share their solution's), so that a UR arm's 256 rows
    of a pose read as its 8 configurations."""
    revolute = np.array([t is JointType.REVOLUTE for t in chain.joint_types])
    firsts: list[np.ndarray] = []
    indices = []
    for _, q in solutions:
        index = next((k for k, first in enumerate(firsts)
                      if _same_configuration(q, first, revolute)), len(firsts))
        if index == len(firsts):
            firsts.append(q)
        indices.append(index)
    return indices


class InverseSolution(tuple):
    """One solution of :func:`inverse_kinematics`: the pair (branch, q) it has always been
    (``branch, q = solution``), with how far its tool frame on the model solved (calibrated,
    deflected by the compliance given) is from the target: ``position_error_m`` (m, the tool
    points' distance) and ``rotation_error_rad`` (rad, the orientations' angle), what ``ik``
    writes as ``position_error_mm`` and ``rotation_error_mrad``. Best fits of an arm of
    fewer than 6 joints miss the orientation by milliradians, exact solutions by 1e-9."""

    position_error_m: float
    rotation_error_rad: float
    configuration: int

    def __new__(cls, branch: int, q: np.ndarray, position_error_m: float,
                rotation_error_rad: float, configuration: int = 0) -> InverseSolution:
        """The solution (branch, ``q``) missing the target by ``position_error_m`` (m) and
        ``rotation_error_rad`` (rad), of arm ``configuration`` (0-based among the target's
        solutions; the whole turns of one configuration share it: ik's column)."""
        solution = super().__new__(cls, (branch, q))
        solution.position_error_m = float(position_error_m)
        solution.rotation_error_rad = float(rotation_error_rad)
        solution.configuration = int(configuration)
        return solution

    def __getnewargs__(self):  # type: ignore[override]  # copy and pickle: all five
        return (*self, self.position_error_m, self.rotation_error_rad, self.configuration)

    @property
    def branch(self) -> int:
        """The closed-form branch (-1: a numerical solution)."""
        return self[0]

    @property
    def q(self) -> np.ndarray:
        """The commanded joints (rad; m for a prismatic joint)."""
        return self[1]


def described_solutions(model: CalibratedModel, target: pin.SE3,
                        solutions: list[tuple[int, np.ndarray]]) -> list[InverseSolution]:
    """``solutions`` (branch, q) of ``target`` as :class:`InverseSolution`s: each one's miss
    of the target on ``model`` (:func:`~calibkit.kinematics.best_fit.pose_miss`) and its
    arm configuration (:func:`configuration_indices`), what ``ik`` writes and the API
    returns."""
    return [InverseSolution(branch, q, *pose_miss(model, target, q), configuration)
            for (branch, q), configuration in zip(solutions,
                                                  configuration_indices(solutions,
                                                                        model.chain))]


def _same_configuration(q: np.ndarray, other: np.ndarray, revolute: np.ndarray) -> bool:
    """Whether joint vectors ``q`` and ``other`` are one arm configuration: every joint
    within DISTINCT_RAD, revolute angles modulo 2 pi (a turn of a joint whose range exceeds
    2 pi puts the arm where it was)."""
    delta = np.abs(q - other)
    delta[revolute] = np.abs((delta[revolute] + np.pi) % (2 * np.pi) - np.pi)
    return bool(np.max(delta) < DISTINCT_RAD)


def _refined_branches(ik: SphericalWristIk, model: CalibratedModel,
                      target: pin.SE3, candidates: list[tuple[int, np.ndarray]],
                      nominal_model: bool, outside: list[np.ndarray] | None = None
                      ) -> list[tuple[int, np.ndarray]]:
    """One solution per branch from the closed form's ``candidates`` (branch, q), each
    refined on ``model`` unless it is the nominal one. A refinement that lands on another
    configuration (near a singularity a calibration moves the boundary: a nominal q5 of
    -0.005 rad can refine to +0.002) is kept under the branch it lands on, and the asked
    branch is tried again from that solution mirrored across the boundary it crossed
    (:func:`mirrored_starts`). Refinements reaching the target past a limit are appended to
    ``outside`` (if given)."""
    found: dict[int, np.ndarray] = {}
    elsewhere: list[tuple[int, np.ndarray]] = []  # (branch landed on, q)
    for branch, start in candidates:
        if nominal_model:
            found.setdefault(branch, start)
            continue
        if branch in found:
            continue
        asked = flags_of_branch(branch)
        starts = nudged_starts(ik, start, asked)
        tried, mirrored = 0, False
        while tried < len(starts):
            result = solve_numerical_ik(model, target, starts[tried])
            tried += 1
            if outside is not None:
                _keep_outside(result, outside)
            if not (result.converged and result.within_limits):
                continue
            landed = branch_flags(ik, result.q)
            crossed = changed_flags(asked, landed)
            if not crossed:
                found[branch] = result.q
                break
            elsewhere.append((branch_number(landed, asked), result.q))
            if tried == len(starts) and not mirrored:  # once: the mirror of where it landed
                starts += mirrored_starts(ik, result.q, asked, crossed)
                mirrored = True
    for branch, q in elsewhere:
        if branch not in found:
            found[branch] = q
    return [(branch, found[branch]) for branch in sorted(found)]
