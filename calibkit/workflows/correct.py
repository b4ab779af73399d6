"""Compensated targets (thesis Sec. 2.2.4, "fake targets"): for desired poses, the joints that
bring the *calibrated* robot there (numerical IK seeded by the nominal closed form on the
asked branch, or nearest a seed), and the Cartesian targets to give a controller that only
knows the nominal model (its FK at those joints)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.kinematics.numerical import solve_numerical_ik
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Robot

# Calibration changes link lengths by millimetres: a target the calibrated arm reaches at full
# stretch can lie just outside the nominal arm's reach; its clamped closed form still seeds.
SEED_REACH_SLACK = 0.01


@dataclass(frozen=True)
class Correction:
    pose_row: int
    branch: int
    q: np.ndarray
    nominal_target: pin.SE3  # what to command a controller with the nominal model
    position_error_m: float
    rotation_error_rad: float


def correct_targets(robot: Robot, calibrated_values: np.ndarray, targets: list[pin.SE3],
                    seeds: np.ndarray | None, branch: int | None) -> list[Correction]:
    """One correction per target; unreachable targets are all listed in one NumericalError."""
    calibrated = ParametricModel(robot.chain, calibrated_values)
    nominal = ParametricModel(robot.chain)
    corrections, failures = [], []
    for i, target in enumerate(targets):
        seed = None if seeds is None else seeds[i]
        starts = _starts(robot, target, seed, branch)
        best = None
        for start_branch, start in starts:
            result = solve_numerical_ik(calibrated, target, start)
            if result.converged and result.within_limits:
                distance = 0.0 if seed is None else float(np.linalg.norm(result.q - seed))
                if best is None or distance < best[0]:
                    best = (distance, start_branch, result)
                if seed is None:
                    break
        if best is None:
            failures.append(i)
            continue
        _, found_branch, result = best
        corrections.append(Correction(i, found_branch, result.q, nominal.fk(result.q),
                                      result.position_error_m, result.rotation_error_rad))
    if failures:
        raise NumericalError(
            f"{len(failures)} target(s) unreachable by the calibrated robot inside the joint "
            f"limits (0-based rows {', '.join(map(str, failures))}); move them into the "
            "workspace or choose another --branch")
    return corrections


def _starts(robot: Robot, target: pin.SE3, seed, branch):
    if robot.closed_form_ik is None:
        if seed is None:
            raise NumericalError(f"{robot.name} has no closed-form IK: give --seed-joints")
        return [(-1, np.asarray(seed, dtype=float))]
    try:
        solutions = robot.closed_form_ik.solve(target, near=seed, reach_slack=SEED_REACH_SLACK)
    except NumericalError:
        return []
    if branch is not None:
        solutions = [s for s in solutions if s.branch == branch]
    elif seed is not None:
        solutions.sort(key=lambda s: float(np.linalg.norm(s.q - seed)))
    return [(s.branch, s.q) for s in solutions]
