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
from calibkit.kinematics.joint_limits import limit_violations
from calibkit.model.chain import JointType

if TYPE_CHECKING:
    from calibkit.kinematics.compliant import CalibratedModel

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


def solve_numerical_ik(model: CalibratedModel, target: pin.SE3,
                       seed: np.ndarray,
                       tol_position_m: float = 1e-9, tol_rotation_rad: float = 1e-9,
                       max_iterations: int = 100, hold_at_limits: bool = True
                       ) -> NumericalIkResult:
    """Joint values bringing ``model``'s tip to ``target`` (R frame), started at ``seed``.

    Each step solves (J^T J + lambda I) dq = -J^T e with e = log6(T(q)^-1 T_target) in the
    tip frame and J its Jacobian (Jlog6 times the local frame Jacobian); lambda shrinks after a
    successful step and grows after a failed one. Revolute angles are brought into the joint
    limits by multiples of 2 pi at the end. An arm of more joints than a pose's 6 whose
    solution lies past a joint limit is solved again with that joint held at the limit
    (:func:`_held_at_limits`): its other joints reach the pose there (review r225 M1: a
    track's solve 1.6 um below its stop, where the arm's six joints reach the target with the
    track at 0); where they do not, or without ``hold_at_limits``, the solution past the
    limit is returned (``within_limits`` False; :func:`solve_held_at_limits` holds it later).
    """
    seed = np.asarray(seed, dtype=float)
    free = np.ones(len(seed), dtype=bool)
    q, error, iterations = _damped_solve(model, target, seed, free, tol_position_m,
                                         tol_rotation_rad, max_iterations)
    converged = _within(error, tol_position_m, tol_rotation_rad)
    within = _into_limits(q, model.chain, seed)
    if converged and not within and len(q) > POSE_DOF and hold_at_limits:
        held = _held_at_limits(model, target, q, seed, tol_position_m, tol_rotation_rad,
                               max_iterations)
        if held is not None:
            q, error, more = held
            iterations += more
            within = True
    return NumericalIkResult(q=q, converged=converged, within_limits=within,
                             iterations=iterations,
                             position_error_m=float(np.linalg.norm(error[:3])),
                             rotation_error_rad=float(np.linalg.norm(error[3:])))


# the dimension of a tool pose: an arm of more joints is redundant
POSE_DOF = 6


def _within(error: np.ndarray, tol_position_m: float, tol_rotation_rad: float) -> bool:
    return bool(np.linalg.norm(error[:3]) < tol_position_m
                and np.linalg.norm(error[3:]) < tol_rotation_rad)


def solve_held_at_limits(model: CalibratedModel, target: pin.SE3,
                         q: np.ndarray) -> np.ndarray | None:
    """A redundant arm's joints reaching ``target`` (to 1e-9 m, 1e-9 rad) inside the limits,
    from its solution ``q`` past them, with those joints held at their limits
    (:func:`_held_at_limits`); None where they do not reach it, or the arm has at most 6
    joints."""
    if len(q) <= POSE_DOF:
        return None
    held = _held_at_limits(model, target, q, np.asarray(q, dtype=float), 1e-9, 1e-9, 100)
    return None if held is None else held[0]


def _held_at_limits(model: CalibratedModel, target: pin.SE3, q: np.ndarray,
                    seed: np.ndarray, tol_position_m: float, tol_rotation_rad: float,
                    max_iterations: int) -> tuple[np.ndarray, np.ndarray, int] | None:
    """(q, error, iterations): a redundant arm's solution ``q`` (past a joint limit) solved
    again from there with each joint past its limit set onto that limit and held, the others
    free (at least POSE_DOF of them), until the solution is within every limit (to 1e-12)
    and reaches ``target`` to the tolerances; None where it does not."""
    chain = model.chain
    q = np.array(q, dtype=float)
    free = np.ones(len(q), dtype=bool)
    iterations = 0
    while True:
        violations = limit_violations(q, chain)
        if not violations:
            error = pin.log6(model.fk(q).actInv(target)).vector
            return q, error, iterations
        if any(not free[violation.joint] for violation in violations):
            return None  # a held joint moved: never (its column is zero)
        for violation in violations:
            q[violation.joint] = violation.limit
            free[violation.joint] = False
        if np.count_nonzero(free) < POSE_DOF:
            return None
        q, error, more = _damped_solve(model, target, q, free, tol_position_m,
                                       tol_rotation_rad, max_iterations)
        iterations += more
        if not _within(error, tol_position_m, tol_rotation_rad):
            return None
        _into_limits(q, chain, seed)


def _damped_solve(model: CalibratedModel, target: pin.SE3,
                  start: np.ndarray, free: np.ndarray, tol_position_m: float,
                  tol_rotation_rad: float, max_iterations: int
                  ) -> tuple[np.ndarray, np.ndarray, int]:
    """(q, error, iterations) of the damped least squares from ``start`` moving only the
    ``free`` joints (the others keep their ``start`` values), finished by scipy where it
    stops near the target (NEAR_TARGET_M, NEAR_TARGET_RAD); ``error`` is the log6 error
    at ``q``."""
    q = np.array(start, dtype=float)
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
        # a held joint's column is zero: its row of the damped system is damping * dq = 0
        jacobian_local = model.local_jacobian(q) * free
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
    if not _within(error, tol_position_m, tol_rotation_rad) \
            and np.linalg.norm(error[:3]) < NEAR_TARGET_M \
            and np.linalg.norm(error[3:]) < NEAR_TARGET_RAD:
        q, error = _polished(model, target, q, free)
    return q, error, iterations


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
# the position-first solve's merit weighs a position miss of this length (m) as a rotation
# miss of 1 rad: far above the rotation a tool point's motion costs (about 1 rad per metre
# of lever), so a step may trade orientation for position only to put the tool point back
MERIT_LENGTH_M = 1e-3
# ... applied once the tool point is within NEAR_TARGET_M: farther, the full steps (Newton
# on the tool point) bring a random start's tool point over in long steps that the merit,
# weighing the orientation too, would refuse (and nearer, where full steps converge, they
# swing the tool point by tenths of a millimetre on the way: the control is a second pass)
# the damping of the orientation step (a Levenberg-Marquardt factor on the squared Jacobian,
# rad^2) once a full step is refused, and past which the solve stops
FIRST_DAMPING = 1e-6
MAX_DAMPING = 1e12
# a full step shorter than this (rad or m) is taken as it is: the merit's change over it is
# round-off
ROUND_OFF_STEP = 1e-9
# the iterations of the SLSQP that takes a controlled pass's end on to the tool point and
# the orientation's optimum there (a 5-joint arm's stalled fits reached it in 100-300: 0.1-
# 0.4 s, for the targets that need the controlled pass, which most do not), and of the
# Newton steps on the position alone that then put the point within the tolerance
POLISH_ITERATIONS = 300
PROJECTION_ITERATIONS = 20
# ... from a controlled pass's end or its seed, whichever is nearer the tool point, within
# this distance of it (m, the default): a pass stalled on the point or nanometres off it
SLSQP_WITHIN_M = 1e-6


def solve_position_first_ik(model: CalibratedModel, target: pin.SE3,
                            seed: np.ndarray, tol_position_m: float = 1e-9,
                            max_iterations: int = 200,
                            rescue_within_m: float = SLSQP_WITHIN_M) -> NumericalIkResult:
    """Joint values bringing ``model``'s tool point to ``target``'s position (to
    ``tol_position_m``) with the tool orientation nearest ``target``'s, started at ``seed``:
    the best fit of an arm of fewer than 6 joints, whose tool poses form a set of fewer
    dimensions that a calibration moves off the nominal arm's poses.

    Task-priority Gauss-Newton (:func:`_position_first_step`) in full steps; where those do
    not converge, again from ``seed`` with step control (:func:`_position_first_iterations`):
    where the best fit's orientation miss is large against the curvature of the tool point's
    path (a 5-joint arm's target turned 50 mrad off what it reaches), the full steps swing
    the tool point millimetres to each side and never settle (they had ended 2.2 m away).
    Where the controlled pass stops (no damped step lowers its merit) and it or the seed is
    within ``rescue_within_m`` (m) of the tool point, scipy's SLSQP takes it on to the point
    and the orientation's optimum there. ``converged``: the position within the tolerance
    and the orientation at its nearest (a local optimum); ``rotation_error_rad`` is then the
    angle the tool orientation misses by. ``iterations``: those of every stage."""
    q, converged, iterations, nearest = _position_first_iterations(
        model, target, seed, tol_position_m, max_iterations, controlled=False)
    if not converged:
        if nearest < NEAR_TARGET_M:  # else the control never applies: the same steps again
            q, converged, more, _ = _position_first_iterations(
                model, target, seed, tol_position_m, max_iterations, controlled=True)
            iterations += more
        # the controlled pass stops where no damped step lowers the merit: on the point
        # short of the optimum (review r221d: 9.15 mrad where SLSQP finds 4.87),
        # nanometres off it (r221c: 8 of 400 targets, called out of reach), or far off
        # (r221d: the nominal arm's check of a best fit, started 11 mm off, ended 126 mm off
        # where SLSQP reaches the point at 7.02 mrad, and refused a fit the rule accepts):
        # SLSQP from where it
        # stopped or from the seed, whichever is nearer the point, on to the point and the
        # optimum there, where that is within ``rescue_within_m`` of the point (farther, a
        # point out of reach, from each of ik's 224 starts, took 25 s where it took 6 s)
        if not converged:
            start = min((q, np.asarray(seed, dtype=float)), key=lambda joints: float(
                np.linalg.norm(target.translation - model.fk(joints).translation)))
            if np.linalg.norm(target.translation - model.fk(start).translation) \
                    < rescue_within_m:
                found, more = _slsqp_on_point(model, target, start, tol_position_m)
                iterations += more
                if found is not None:
                    q, converged = found, True
    pose = model.fk(q)
    position_miss = float(np.linalg.norm(target.translation - pose.translation))
    rotation_miss = float(np.linalg.norm(pin.log3(pose.rotation.T @ target.rotation)))
    within = _into_limits(q, model.chain, seed)
    return NumericalIkResult(q=q, converged=converged, within_limits=within,
                             iterations=iterations, position_error_m=position_miss,
                             rotation_error_rad=rotation_miss)


def _position_first_iterations(model: CalibratedModel, target: pin.SE3,
                               seed: np.ndarray, tol_position_m: float, max_iterations: int,
                               controlled: bool) -> tuple[np.ndarray, bool, int, float]:
    """(q, converged, iterations, nearest) of the position-first solve from ``seed`` (rad,
    m), ``nearest`` the smallest tool point miss (m) it met. Full
    steps, converged where the tool point is within ``tol_position_m`` (m) and the step
    stationary (below STATIONARY_STEP). ``controlled``: once the tool point is within
    NEAR_TARGET_M, a full step that does not lower the merit (:func:`_position_first_merit`)
    and is not round-off (ROUND_OFF_STEP) is refused and the orientation part damped
    (Levenberg-Marquardt) until one does; where none does, the orientation is at its nearest
    to round-off (where it barely changes along a motion keeping the tool point, the full
    step stays long at the optimum: 3 mrad at a 5-joint arm's, whose gradient was 3e-9
    rad), converged if the tool point is within the tolerance."""
    q = np.array(seed, dtype=float)
    iterations = 0
    damping = 0.0
    merit, position_miss = _position_first_merit(model, target, q)
    nearest = position_miss
    while iterations < max_iterations:
        iterations += 1
        full = _position_first_step(model, target, q, 0.0)
        step = full
        trial = _position_first_merit(model, target, q + step)
        if controlled and position_miss < NEAR_TARGET_M and not trial[0] < merit \
                and np.linalg.norm(full) >= ROUND_OFF_STEP:
            damping = max(damping / 10.0, FIRST_DAMPING)
            while True:
                step = _position_first_step(model, target, q, damping)
                trial = _position_first_merit(model, target, q + step)
                if trial[0] < merit or damping > MAX_DAMPING:
                    break
                damping *= 10.0
            if not trial[0] < merit:  # no step lowers it: a local optimum to round-off
                return q, position_miss < tol_position_m, iterations, nearest
        q = q + step
        reached = position_miss < tol_position_m
        merit, position_miss = trial
        nearest = min(nearest, position_miss)
        if reached and np.linalg.norm(full) < STATIONARY_STEP:
            return q, True, iterations, nearest
    return q, False, iterations, nearest


def _onto_tool_point(model: CalibratedModel, target: pin.SE3, q: np.ndarray,
                     tol_position_m: float) -> tuple[np.ndarray, bool, int]:
    """(q, converged, iterations): ``q`` moved onto ``target``'s tool point by Newton steps
    on the position alone (the pseudo-inverse's least-norm step, which turns the orientation
    least), at most PROJECTION_ITERATIONS; converged where the tool point is within
    ``tol_position_m`` (m)."""
    q = np.array(q, dtype=float)
    for iteration in range(PROJECTION_ITERATIONS + 1):
        pose = model.fk(q)
        error = target.translation - pose.translation
        if np.linalg.norm(error) < tol_position_m:
            return q, True, iteration
        if iteration == PROJECTION_ITERATIONS:
            break
        position_jacobian = pose.rotation @ model.local_jacobian(q)[:3]
        q = q + np.linalg.pinv(position_jacobian, rcond=PSEUDO_INVERSE_RCOND) @ error
    return q, False, PROJECTION_ITERATIONS


def _slsqp_on_point(model: CalibratedModel, target: pin.SE3,
                    start: np.ndarray, tol_position_m: float) -> tuple[np.ndarray | None, int]:
    """(q, iterations): the joints that put the tool point on ``target``'s (to
    ``tol_position_m``, m) with the orientation nearest ``target``'s, by scipy's SLSQP from
    ``start`` (the squared orientation miss, the tool point an equality constraint in mm; at
    most POLISH_ITERATIONS), then Newton steps on the point (:func:`_onto_tool_point`); None
    where they do not reach the point."""
    from scipy.optimize import minimize  # on first use: fk never needs it (0.5 s)

    def point_mm(joints: np.ndarray) -> np.ndarray:
        return (model.fk(joints).translation - target.translation) * 1e3

    result = minimize(
        lambda joints: orientation_miss_rad(model, target, joints) ** 2, start, method="SLSQP",
        constraints=[{"type": "eq", "fun": point_mm}],
        options={"ftol": 1e-16, "maxiter": POLISH_ITERATIONS})
    found, on_point, more = _onto_tool_point(model, target, np.asarray(result.x),
                                             tol_position_m)
    return (found if on_point else None), int(result.nit) + more


def orientation_miss_rad(model: CalibratedModel, target: pin.SE3,
                         q: np.ndarray) -> float:
    """The angle (rad) by which ``model``'s tool orientation at ``q`` misses ``target``'s."""
    return float(np.linalg.norm(pin.log3(model.fk(q).rotation.T @ target.rotation)))


def _position_first_step(model: CalibratedModel, target: pin.SE3,
                         q: np.ndarray, damping: float) -> np.ndarray:
    """The task-priority Gauss-Newton step (rad, m) at ``q``: the position error e_p (R
    frame) solved with the pseudo-inverse of the position Jacobian J_p, and in its null
    space N the orientation error e_R = log3(R(q)^T R_target) (tool frame) in least squares,
    damped by ``damping`` (rad^2; 0: none): dq = J_p^+ e_p + N (J_R N)^+ (-e_R - J_R J_p^+
    e_p), (J_R N)^+ replaced by ((J_R N)^T J_R N + damping I)^-1 (J_R N)^T when damped."""
    pose = model.fk(q)
    rotation_error = pose.rotation.T @ target.rotation
    position_error = target.translation - pose.translation
    jacobian_local = model.local_jacobian(q)
    position_jacobian = pose.rotation @ jacobian_local[:3]
    rotation_jacobian = -pin.Jlog3(rotation_error.T) @ jacobian_local[3:]
    position_inverse = np.linalg.pinv(position_jacobian, rcond=PSEUDO_INVERSE_RCOND)
    position_step = position_inverse @ position_error
    null_space = np.eye(len(q)) - position_inverse @ position_jacobian
    rotation_residual = -pin.log3(rotation_error) - rotation_jacobian @ position_step
    projected = rotation_jacobian @ null_space
    if damping > 0.0:
        inverse = np.linalg.solve(projected.T @ projected + damping * np.eye(len(q)),
                                  projected.T)
    else:
        inverse = np.linalg.pinv(projected, rcond=PSEUDO_INVERSE_RCOND)
    return position_step + null_space @ (inverse @ rotation_residual)


def _position_first_merit(model: CalibratedModel, target: pin.SE3,
                          q: np.ndarray) -> tuple[float, float]:
    """The position-first solve's merit at ``q`` (rad): the tool orientation's miss of
    ``target``'s (rad) plus the tool point's (m) over MERIT_LENGTH_M; and that tool point's
    miss (m)."""
    pose = model.fk(q)
    position_miss = float(np.linalg.norm(target.translation - pose.translation))
    rotation_miss = float(np.linalg.norm(pin.log3(pose.rotation.T @ target.rotation)))
    return rotation_miss + position_miss / MERIT_LENGTH_M, position_miss


def _polished(model: CalibratedModel, target: pin.SE3,
              q: np.ndarray, free: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``q`` refined by scipy's Levenberg-Marquardt on the same log error and Jacobian,
    moving only the ``free`` joints, with the error of the result."""
    def joints(x: np.ndarray) -> np.ndarray:
        full = np.array(q, dtype=float)
        full[free] = x
        return full

    def error(x: np.ndarray) -> np.ndarray:
        return pin.log6(model.fk(joints(x)).actInv(target)).vector

    def jacobian(x: np.ndarray) -> np.ndarray:
        qv = joints(x)
        current_T_target = model.fk(qv).actInv(target)
        return (-pin.Jlog6(current_T_target.inverse()) @ model.local_jacobian(qv))[:, free]

    # MINPACK's LM needs as many residuals (6) as joints; a redundant arm takes the
    # trust-region reflective method, which accepts fewer
    method = "lm" if np.count_nonzero(free) <= 6 else "trf"
    from scipy.optimize import least_squares  # on first use: fk never needs it (0.5 s)

    solution = least_squares(error, np.asarray(q, dtype=float)[free], jac=jacobian,
                             method=method, xtol=1e-15, ftol=1e-15, gtol=1e-15,
                             max_nfev=POLISH_EVALUATIONS)
    return joints(solution.x), error(solution.x)
