"""The simulated robot's joint compliances (issue #12): its true stiffnesses, where they come
from, and the parameter vector of a robot that deflects under gravity.

The true stiffness of each joint (Nm/rad; N/m for a prismatic joint) is, in this order:

1. the values given (``SimulationSettings.stiffness_nm_per_rad``; ``inf`` is a rigid joint);
2. the robot's stated values where calibkit has them: the IRB 6600's
   ``irb6600.ASSUMED_STIFFNESS_NM_PER_RAD`` (assumed, docs/compliance.md) and the IRB 120's
   ``irb120.STIFFNESS_NM_PER_RAD`` (joints 2 and 3 fitted on a real robot, the rest assumed);
3. otherwise the rule: the stiffness that deflects each joint by :data:`RULE_DEFLECTION_RMS`
   (0.5 mrad; 0.5 mm for a prismatic joint) RMS under its gravity torques (links and payload,
   the set-up's gravity direction) over :data:`RULE_SAMPLES` configurations drawn uniformly
   inside the joint limits with seed :data:`RULE_SEED`, k_i = rms(tau_i) / 0.5e-3. A joint
   whose RMS torque is below :data:`RULE_RIGID_TORQUE_FRACTION` of the largest of the joints of
   its kind (joint 1 of a floor mount; a torque compares with torques, a force with forces)
   is rigid.

The true compliance is c_i = 1 / k_i (0 for a rigid joint). The torques of the simulated
truth are those of the identification's own model (the nominal URDF's inertials and the stated
payload), so a simulation has no torque-model error: only the compliances are unknown.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.identifiability import negligible_torques
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementSet
from calibkit.model.parameters import PLAUSIBLE_ROTARY_COMPLIANCE_RAD_PER_NM
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import Robot
from calibkit.selection.candidates import joint_bounds

RULE_DEFLECTION_RMS = 0.5e-3  # rad for a revolute joint, m for a prismatic one
RULE_SAMPLES = 2000
RULE_SEED = 0

STATED_STIFFNESS = {
    irb6600.NAME: (irb6600.ASSUMED_STIFFNESS_NM_PER_RAD,
                   "irb6600.ASSUMED_STIFFNESS_NM_PER_RAD: assumed (no published IRB 6600 "
                   "joint stiffnesses; docs/compliance.md)"),
    irb120.NAME: (irb120.STIFFNESS_NM_PER_RAD,
                  "irb120.STIFFNESS_NM_PER_RAD: joints 2 and 3 fitted on a real IRB 120 "
                  "(issue #12), joints 1, 4, 5, 6 assumed (docs/compliance.md)"),
}
# the rule's joints with an RMS torque below this fraction of the largest of their kind are
# rigid (the rule would make them soft enough to deflect 0.5 mrad under almost no torque)
RULE_RIGID_TORQUE_FRACTION = 1e-3
RULE_TEXT = (f"rule: each joint deflects {RULE_DEFLECTION_RMS * 1e3:g} mrad "
             f"({RULE_DEFLECTION_RMS * 1e3:g} mm for a prismatic joint) RMS under its gravity "
             f"torques over {RULE_SAMPLES} configurations uniform in the joint limits (seed "
             f"{RULE_SEED}); joints with an RMS torque below {RULE_RIGID_TORQUE_FRACTION:g} of "
             "the largest of their kind (revolute, prismatic) are rigid")


@dataclass(frozen=True)
class TrueCompliance:
    """The simulated robot's joint stiffnesses (Nm/rad or N/m per chain joint; ``inf``:
    rigid) and where they come from (``source``: given, stated or rule; ``text`` says
    which)."""

    stiffness: tuple[float, ...]
    source: str
    text: str

    @property
    def compliance(self) -> np.ndarray:
        """c_i = 1 / k_i (rad/Nm, m/N; 0 for a rigid joint)."""
        return np.array([0.0 if np.isinf(k) else 1.0 / k for k in self.stiffness])


# the softest joint a robot can have: a compliance of 1 rad/Nm (1 m/N), the plausible limit
# of a compliance parameter (calibkit.model.parameters)
MIN_STIFFNESS = 1.0 / PLAUSIBLE_ROTARY_COMPLIANCE_RAD_PER_NM


def check_stiffness(values: tuple[float, ...]) -> tuple[float, ...]:
    """``values`` as floats, each at least :data:`MIN_STIFFNESS` (``inf``: rigid)."""
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError):
        out = ()
    if not out or not all(v >= MIN_STIFFNESS and not np.isnan(v) for v in out):
        raise InvalidOption("stiffness_nm_per_rad", values, f"one number >= {MIN_STIFFNESS:g} "
                            "per chain joint (Nm/rad, N/m for a prismatic joint; inf: rigid)")
    return out


def stiffness_from_compliances(compliances: np.ndarray, source: str) -> tuple[float, ...]:
    """The true stiffnesses (Nm/rad, N/m) 1/c of joint compliances (rad/Nm, m/N; inf where
    c is 0: rigid), ``source`` naming where they come from; a negative one is an
    InputError."""
    negative = [f"c{k}" for k, c in enumerate(compliances, start=1) if c < 0]
    if negative:
        raise InputError(f"{', '.join(negative)} negative: a true joint's compliance is "
                         ">= 0 (0: rigid)", file=source)
    with np.errstate(divide="ignore"):
        return tuple(float(k) for k in 1.0 / np.asarray(compliances, dtype=float))


def rule_stiffness(robot: Robot, gravity: GravityTorques) -> tuple[float, ...]:
    """The stiffnesses of the rule (module docstring) under ``gravity``'s set-up."""
    lower, upper = joint_bounds(robot.chain)
    joints = np.random.default_rng(RULE_SEED).uniform(lower, upper, (RULE_SAMPLES, len(lower)))
    rms = np.sqrt(np.mean(gravity.torques(joints) ** 2, axis=0))
    carried = ~negligible_torques(rms, robot.chain.joint_types, RULE_RIGID_TORQUE_FRACTION)
    return tuple(float(t / RULE_DEFLECTION_RMS) if c else float("inf")
                 for t, c in zip(rms, carried))


def true_compliance(robot: Robot, gravity: GravityTorques,
                    given: tuple[float, ...] | None) -> TrueCompliance:
    """The true stiffnesses: ``given``, else the robot's stated ones, else the rule's."""
    n_joints = robot.chain.n_joints
    if given is not None:
        stiffness, source, text = check_stiffness(given), "given", "given"
    elif robot.name in STATED_STIFFNESS and len(STATED_STIFFNESS[robot.name][0]) == n_joints:
        values, text = STATED_STIFFNESS[robot.name]
        stiffness, source = tuple(float(v) for v in values), "stated"
    else:
        stiffness, source, text = rule_stiffness(robot, gravity), "rule", RULE_TEXT
    if len(stiffness) != n_joints:
        raise InvalidOption("stiffness_nm_per_rad", given, f"{n_joints} values, one per chain "
                            "joint")
    return TrueCompliance(stiffness, source, text)


def with_compliances(space: ParameterSpace, geometric: np.ndarray,
                     compliance: np.ndarray) -> np.ndarray:
    """The parameter vector of ``space`` (chain, c1..cN, gains, markers) from a vector of the
    same chain without compliances (chain, gains if ``space`` has them, markers) and the
    compliances ``compliance``."""
    values = np.empty(len(space.table))
    gains_end = space.n_chain + space.n_gain
    values[: space.n_chain] = geometric[: space.n_chain]
    values[space.compliance_indices] = compliance
    values[space.gain_indices] = geometric[space.n_chain: gains_end]
    values[space.marker_start:] = geometric[gains_end:]
    return values


def geometric_part(space: ParameterSpace, values: np.ndarray) -> np.ndarray:
    """The chain's, the gains' and the markers' values of ``values`` (a vector of
    ``space``), without the compliances: a vector of the geometric space."""
    return np.concatenate([values[: space.n_chain], values[space.gain_indices],
                           values[space.marker_start:]])


@dataclass(frozen=True)
class ComplianceEffect:
    """What the true compliances do over the candidates: per chain joint the RMS gravity
    torque (Nm or N) and the RMS and largest |deflection| c tau (rad or m), and the distance
    the deflection moves each measured point (tip or marker; m) against the rigid true robot,
    RMS and largest."""

    torque_rms: np.ndarray
    deflection_rms: np.ndarray
    deflection_max: np.ndarray
    point_motion_rms_m: float
    point_motion_max_m: float


def compliance_effect(space: ParameterSpace, true_values: np.ndarray,
                      template: MeasurementSet) -> ComplianceEffect:
    """The :class:`ComplianceEffect` of the true robot ``true_values`` (a vector of ``space``,
    which has the gravity model) at the joints of ``template``."""
    problem = CalibrationProblem(space, template)
    deflection = problem.deflection(true_values)
    if deflection is None:
        raise ValueError("the parameter space has no compliances")
    rigid = true_values.copy()
    rigid[space.compliance_indices] = 0.0
    moved = np.linalg.norm(problem.predict(true_values).positions
                           - problem.predict(rigid).positions, axis=-1).ravel()
    return ComplianceEffect(
        torque_rms=problem.torque_rms(),
        deflection_rms=np.sqrt(np.mean(deflection.deflection ** 2, axis=0)),
        deflection_max=np.max(np.abs(deflection.deflection), axis=0),
        point_motion_rms_m=float(np.sqrt(np.mean(moved ** 2))),
        point_motion_max_m=float(moved.max()))
