"""Numerical IK for any parametric model: damped least squares (Levenberg-Marquardt style)
on Pinocchio's frame Jacobian and the SE3 log error, to 1e-9 m and 1e-9 rad. The model may be
compliant (``kinematics.compliant.CompliantModel``): its FK and Jacobian are those of the
deflected joints, so the solution is the commanded q that reaches the target once deflected.

Next to a singularity the damped steps creep (a UR5 at q5 = 1e-5 rad needed 400 of them); a
solve that ends near the target without reaching the tolerance is finished by scipy's
Levenberg-Marquardt (MINPACK; a redundant arm: its trust-region method) from where it stopped."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from calibkit.kinematics.angles import representative_in_limits
from calibkit.model.chain import JointType
from calibkit.model.parametric import ParametricModel

if TYPE_CHECKING:
    from calibkit.kinematics.compliant import CompliantModel

# a solve that stops within this of the target (m, rad) is creeping toward it, not caught in
# another local minimum: MINPACK's Levenberg-Marquardt finishes it
NEAR_TARGET_M = 1e-3
NEAR_TARGET_RAD = 1e-2
POLISH_EVALUATIONS = 2000


@dataclass(frozen=True)
class NumericalIkResult:
    """Outcome of one solve; errors are those of the returned ``q`` (m, rad)."""

    q: np.ndarray
    converged: bool
    within_limits: bool
    iterations: int
    position_error_m: float
    rotation_error_rad: float


def solve_numerical_ik(model: ParametricModel | CompliantModel, target: pin.SE3,
                       seed: np.ndarray,
                       tol_position_m: float = 1e-9, tol_rotation_rad: float = 1e-9,
                       max_iterations: int = 100) -> NumericalIkResult:
    """Joint values bringing ``model``'s tip to ``target`` (R frame), started at ``seed``.

    Each step solves (J^T J + lambda I) dq = -J^T e with e = log6(T(q)^-1 T_target) in the
    tip frame and J its Jacobian (Jlog6 times the local frame Jacobian); lambda shrinks after a
    successful step and grows after a failed one. Revolute angles are brought into the joint
    limits by multiples of 2 pi at the end.
    """
    q = np.array(seed, dtype=float)
    damping = 1e-6

    def error_of(qv):
        return model.fk(qv).actInv(target)

    current_T_target = error_of(q)
    error = pin.log6(current_T_target).vector
    cost = float(error @ error)
    iterations = 0
    for iterations in range(1, max_iterations + 1):
        if (np.linalg.norm(error[:3]) < tol_position_m
                and np.linalg.norm(error[3:]) < tol_rotation_rad):
            iterations -= 1
            break
        jacobian_local = model.local_jacobian(q)
        jacobian = -pin.Jlog6(current_T_target.inverse()) @ jacobian_local
        hessian = jacobian.T @ jacobian
        gradient = jacobian.T @ error
        while True:
            step = -np.linalg.solve(hessian + damping * np.eye(len(q)), gradient)
            trial_q = q + step
            trial_T = error_of(trial_q)
            trial_error = pin.log6(trial_T).vector
            trial_cost = float(trial_error @ trial_error)
            if trial_cost < cost or damping > 1e12:
                break
            damping *= 10.0
        if trial_cost >= cost:
            break
        q, current_T_target, error, cost = trial_q, trial_T, trial_error, trial_cost
        damping = max(damping / 10.0, 1e-12)
    converged = bool(np.linalg.norm(error[:3]) < tol_position_m
                     and np.linalg.norm(error[3:]) < tol_rotation_rad)
    if not converged and np.linalg.norm(error[:3]) < NEAR_TARGET_M \
            and np.linalg.norm(error[3:]) < NEAR_TARGET_RAD:
        q, error = _polished(model, target, q)
        converged = bool(np.linalg.norm(error[:3]) < tol_position_m
                         and np.linalg.norm(error[3:]) < tol_rotation_rad)
    within = _into_limits(q, model.chain, seed)
    return NumericalIkResult(q=q, converged=converged, within_limits=within,
                             iterations=iterations,
                             position_error_m=float(np.linalg.norm(error[:3])),
                             rotation_error_rad=float(np.linalg.norm(error[3:])))


def _into_limits(q: np.ndarray, chain, seed: np.ndarray) -> bool:
    """Whether ``q`` lies within the joint limits once its revolute angles are moved (in
    place) by multiples of 2 pi into them, nearest ``seed``."""
    within = True
    for i, joint_type in enumerate(chain.joint_types):
        if joint_type is JointType.REVOLUTE:
            value = representative_in_limits(q[i], chain.lower[i], chain.upper[i], seed[i])
            if value is None:
                within = False
            else:
                q[i] = value
        elif not chain.lower[i] - 1e-12 <= q[i] <= chain.upper[i] + 1e-12:
            within = False
    return within


# the position-first solve's step (rad or m) below which the orientation is at its nearest
STATIONARY_STEP = 1e-12
# singular values of a Jacobian block below this fraction of its largest are dropped
PSEUDO_INVERSE_RCOND = 1e-10


def solve_position_first_ik(model: ParametricModel | CompliantModel, target: pin.SE3,
                            seed: np.ndarray, tol_position_m: float = 1e-9,
                            max_iterations: int = 200) -> NumericalIkResult:
    """Joint values bringing ``model``'s tool point to ``target``'s position (to
    ``tol_position_m``) with the tool orientation nearest ``target``'s, started at ``seed``:
    the best fit of an arm of fewer than 6 joints, whose tool poses form a set of fewer
    dimensions that a calibration moves off the nominal arm's poses.

    Task-priority Gauss-Newton: each step solves the position error e_p (R frame) with the
    pseudo-inverse of the position Jacobian J_p, and in its null space N the orientation
    error e_R = log3(R(q)^T R_target) (tool frame) in least squares:
    dq = J_p^+ e_p + N (J_R N)^+ (-e_R - J_R J_p^+ e_p). ``converged``: the position within
    the tolerance and the step stationary (the orientation at its nearest, a local optimum);
    ``rotation_error_rad`` is then the angle the tool orientation misses by."""
    q = np.array(seed, dtype=float)
    n = len(q)
    converged = False
    iterations = 0
    while iterations < max_iterations:
        iterations += 1
        pose = model.fk(q)
        rotation_error = pose.rotation.T @ target.rotation
        position_error = target.translation - pose.translation
        jacobian_local = model.local_jacobian(q)
        position_jacobian = pose.rotation @ jacobian_local[:3]
        rotation_jacobian = -pin.Jlog3(rotation_error.T) @ jacobian_local[3:]
        position_inverse = np.linalg.pinv(position_jacobian, rcond=PSEUDO_INVERSE_RCOND)
        position_step = position_inverse @ position_error
        null_space = np.eye(n) - position_inverse @ position_jacobian
        rotation_residual = -pin.log3(rotation_error) - rotation_jacobian @ position_step
        step = position_step + null_space @ (np.linalg.pinv(
            rotation_jacobian @ null_space, rcond=PSEUDO_INVERSE_RCOND) @ rotation_residual)
        q = q + step
        if np.linalg.norm(position_error) < tol_position_m \
                and np.linalg.norm(step) < STATIONARY_STEP:
            converged = True
            break
    pose = model.fk(q)
    position_miss = float(np.linalg.norm(target.translation - pose.translation))
    rotation_miss = float(np.linalg.norm(pin.log3(pose.rotation.T @ target.rotation)))
    within = _into_limits(q, model.chain, seed)
    return NumericalIkResult(q=q, converged=converged, within_limits=within,
                             iterations=iterations, position_error_m=position_miss,
                             rotation_error_rad=rotation_miss)


def _polished(model: ParametricModel | CompliantModel, target: pin.SE3,
              q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``q`` refined by scipy's Levenberg-Marquardt on the same log error and Jacobian, with
    the error of the result."""
    def error(qv: np.ndarray) -> np.ndarray:
        return pin.log6(model.fk(qv).actInv(target)).vector

    def jacobian(qv: np.ndarray) -> np.ndarray:
        current_T_target = model.fk(qv).actInv(target)
        return -pin.Jlog6(current_T_target.inverse()) @ model.local_jacobian(qv)

    # MINPACK's LM needs as many residuals (6) as joints; a redundant arm takes the
    # trust-region reflective method, which accepts fewer
    method = "lm" if len(q) <= 6 else "trf"
    from scipy.optimize import least_squares  # on first use: fk never needs it (0.5 s)

    solution = least_squares(error, q, jac=jacobian, method=method, xtol=1e-15, ftol=1e-15,
                             gtol=1e-15, max_nfev=POLISH_EVALUATIONS)
    return solution.x, error(solution.x)
