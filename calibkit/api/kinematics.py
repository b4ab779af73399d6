"""Forward and inverse kinematics of a robot, nominal or calibrated, from Python (SI)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.api.argument_checks import (
    chain_values,
    compliance_at_use,
    joint_gains_at_use,
    joint_range_argument,
    joints_argument,
    joints_within_limits,
    record_beside,
    robot_argument,
)
from calibkit.api.compliant_values import (
    remember_compliant_values,
    remember_gained_values,
    warn_of_rigid_use,
    warn_of_ungained_use,
)
from calibkit.api.prediction import (
    MarkerPrediction,
    covariance_argument,
    marker_prediction_at_use,
    own_tool_std_at_use,
    warn_of_uncertain_rows,
    warn_of_unexplained_error,
    with_registration_std,
)
from calibkit.arguments import file_path, flag, rigid_pose, vector
from calibkit.dynamics.joint_compliance import (
    JointCompliance,
    warn_of_compliances_at_use,
    warn_of_unmodelled_load,
)
from calibkit.dynamics.setup import ComplianceSetup, Mount, gravity_direction
from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.tip_orientation import unobserved_placement_warning
from calibkit.io.parameters_csv import (
    marker_rows,
    parameters_table,
    read_compliance_rows,
)
from calibkit.io.parameters_csv import read_joint_gains as read_joint_gain_rows
from calibkit.io.parameters_csv import read_parameters as read_parameters_of_table
from calibkit.io.parameters_record import gravity_change_deg, read_record
from calibkit.kinematics.best_fit import warn_of_best_fits
from calibkit.kinematics.compliant import calibrated_model
from calibkit.kinematics.inverse import InverseSolution, described_solutions
from calibkit.kinematics.inverse import inverse_kinematics as solve_ik
from calibkit.kinematics.payload_transfer import warn_of_payload_transfer
from calibkit.model.joint_range import JointRange, warn_of_extrapolation
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.model.parameters import ParameterTable
from calibkit.robots.registry import Robot


def read_parameters(path: str | Path, robot: Robot | ParameterTable,
                    complete: bool = True) -> np.ndarray:
    """The robot's chain parameter values (m, rad) in a parameters file: what
    :func:`forward_kinematics`, :func:`inverse_kinematics`, ``correct`` and
    ``simulate(true_values=...)`` take. A calibration's parameters.csv lists every
    parameter (``complete``); a true robot's deviations may list some (``complete=False``:
    the others keep their nominal values). ``robot`` may also be its ``chain.table``."""
    if isinstance(robot, ParameterTable):
        return read_parameters_of_table(file_path("path", path), robot,
                                        flag("complete", complete))
    robot = robot_argument(robot)
    path = file_path("path", path)
    values = read_parameters_of_table(path, robot.chain.table, flag("complete", complete))
    rows = read_compliance_rows(path, robot.chain, complete=False)
    if rows is not None and np.any(rows.values):
        remember_compliant_values(values, f"those of {path}")
    gains = read_joint_gain_rows(path, robot.chain)
    if gains is not None and np.any(gains.values):
        remember_gained_values(values, f"those of {path}")
    return values


def marker_offsets_of(path: str | Path, robot: Robot) -> tuple[tuple[int, ...], np.ndarray]:
    """(marker ids, ascending; their identified offsets (K, 3) in the tip frame, m) of a
    parameters file's marker rows (``marker<k>_x|y|z``, not marked '-'); ((), (0, 3))
    without any (pose data, or a frame's x, y, z point folded into the tool)."""
    names = marker_rows(parameters_table(path))
    ids = tuple(sorted({int(name[len("marker"):].split("_")[0]) for name in names}))
    if not ids:
        return (), np.zeros((0, 3))
    space = ParameterSpace.build(robot.chain, ids)
    values = read_parameters_of_table(path, space.table)
    return ids, space.marker_offsets(values)


def read_marker_offsets(path: str | Path, robot: Robot) -> dict[int, np.ndarray]:
    """{marker number: identified offset (3,) in the tip frame, m} of a calibration from
    marker positions, as its parameters file's ``marker<k>_x|y|z`` rows give them (empty
    for pose data and a frame's x, y, z point, whose offset is in the tool): what
    :func:`predicted_marker_positions` takes (a ``Calibration``'s own:
    ``dict(zip(calibration.space.marker_ids, calibration.marker_offsets_m))``)."""
    ids, offsets = marker_offsets_of(file_path("path", path), robot_argument(robot))
    return {k: offset.copy() for k, offset in zip(ids, offsets)}


def predicted_marker_positions(robot: Robot, joints: np.ndarray, values: np.ndarray | None,
                               markers: Mapping[int, Sequence[float]],
                               covariance: ParameterCovariance | None = None,
                               compliance: JointCompliance | None = None, *,
                               check_joint_limits: bool = True,
                               joint_gains: np.ndarray | None = None) -> MarkerPrediction:
    """Where the calibrated robot (its chain with ``values``, deflected by ``compliance``
    if given) puts each marker of ``markers`` ({number: offset (3,) in the tip frame, m}:
    :func:`read_marker_offsets`) at the configurations ``joints`` (n, N) or (N,), rad and m:
    a :class:`~calibkit.api.prediction.MarkerPrediction` of their positions (n, K, 3; m, in
    the frame of :func:`forward_kinematics`'s poses, the measurement frame for a calibration
    that identified its base) and, with ``covariance`` (the calibration's:
    ``read_covariance``), their standard errors (n, K; m) as :func:`predicted_position_std`
    gives the tool point's. What ``calibkit fk`` writes as ``x<k>_predicted``, ...,
    ``predicted_std_mm_<k>``. ``joint_gains``: as :func:`forward_kinematics`'s (since
    0.2.26)."""
    robot = robot_argument(robot)
    rows = joints_argument(robot, joints, single=True)
    if flag("check_joint_limits", check_joint_limits):
        rows = joints_within_limits(robot, rows)
    checked = chain_values(robot, values)
    checked = robot.chain.table.nominal() if checked is None else checked
    expected = "{marker number >= 1: its offset (x, y, z) in the tip frame, m}"
    if not isinstance(markers, Mapping) or not markers or not all(
            isinstance(k, int | np.integer) and not isinstance(k, bool) and k >= 1
            for k in markers):
        raise InvalidOption("markers", markers, expected)
    ids = tuple(sorted(int(k) for k in markers))
    offsets = np.array([vector("markers", markers[k], 3, "finite numbers: a marker's offset "
                               "(x, y, z) in the tip frame, m") for k in ids])
    checked_covariance = covariance_argument(robot, covariance)
    return marker_prediction_at_use(robot, checked, checked_covariance, rows,
                                    compliance_at_use(robot, compliance), ids, offsets,
                                    warn=True, joint_gains=joint_gains_at_use(robot,
                                                                              joint_gains))


def read_compliance(path: str | Path, robot: Robot, *, payload_mass_kg: float,
                    payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0),
                    gravity: str | Sequence[float] | None = None) -> JointCompliance | None:
    """The joint compliances of a parameters file under the payload at use, for
    :func:`forward_kinematics`, :func:`inverse_kinematics` and ``correct`` (None for a
    geometric calibration, whose file has no c rows). The payload is asked for: a payload
    forgotten deflects nothing. ``gravity`` (a mount name, floor or ceiling, or a direction
    in the base frame) defaults to the direction the compliances were identified with, which
    the parameters.json beside the file records (a robot stays on its mount), else floor."""
    robot = robot_argument(robot)
    path = file_path("path", path)
    given = gravity
    record = read_record(path, robot.chain.joint_names)
    if gravity is None:
        recorded = record.gravity
        gravity = Mount.FLOOR if recorded is None else tuple(float(v) for v in recorded)
    try:
        direction = gravity_direction(gravity)
        with np.errstate(over="ignore", invalid="ignore"):
            length = float(np.linalg.norm(direction))
        if not (np.isfinite(length) and length > 0):
            raise ValueError
    except (InvalidOption, ValueError):
        raise InvalidOption("gravity", given, "floor, ceiling or a finite non-zero direction "
                            "x, y, z in the base frame (None: the identified one)") from None
    setup = ComplianceSetup(payload_mass_kg, payload_com_tip_m,  # type: ignore[arg-type]
                            direction)  # SI, checked there (a point of 3 numbers)
    rows = read_compliance_rows(path, robot.chain)  # the arguments checked first, file or not
    if rows is None:
        return None
    warn_of_compliances_at_use(rows.values, robot.chain.joint_types, path,
                               record.gravity is not None, given is not None, rows.std_errors)
    angle = None if given is None else gravity_change_deg(record.gravity, direction)
    if angle is not None:
        warnings.warn(f"`gravity` {given} is {angle:.3g} deg from the direction the "
                      f"compliances were identified with ({record.gravity} in the base frame, "
                      "parameters.json beside the parameters file): the robot's mount "
                      "changed, or `gravity` is wrong", CalibkitWarning, stacklevel=2)
    return record.compliance(robot, path, rows, setup)


def read_joint_gains(path: str | Path, robot: Robot) -> np.ndarray | None:
    """The joint gains k (N,) of a parameters file's rows gain1..gainN (dimensionless, chain
    order; ppm in the file), or None for a calibration without them (since 0.2.26): what
    :func:`forward_kinematics`, :func:`inverse_kinematics`, ``correct`` and the predicted
    standard errors take as ``joint_gains`` (joint j moves (1 + k_j) q_j where the
    controller commands q_j). A file with gain rows lists every joint's; a row beyond 10 %
    (100000 ppm) is an InputError naming its line."""
    robot = robot_argument(robot)
    path = file_path("path", path)
    rows = read_joint_gain_rows(path, robot.chain)
    if rows is None:
        recorded = record_beside(path, robot).joint_gains_recorded
        if recorded:  # the rows lost in editing: a gainless robot, mm off, in silence
            raise InputError(f"has no joint-gain rows, but the parameters.json beside it "
                             f"records the gains {', '.join(recorded)} of this calibration: "
                             "restore the gain1..gainN rows (ppm) as it wrote them",
                             file=str(path))
        return None
    return rows.values.copy()


def read_joint_range(path: str | Path, robot: Robot) -> JointRange | None:
    """The range of each joint (rad, m) over the poses the calibration of a parameters file
    was identified on, as the parameters.json beside it records it (None: none recorded,
    a file before calibkit 0.2.13): ``correct(joint_range=...)`` names the targets past
    it."""
    return record_beside(path, robot_argument(robot)).joint_range


def forward_kinematics(robot: Robot, joints: np.ndarray, values: np.ndarray | None = None,
                       compliance: JointCompliance | None = None, *,
                       check_joint_limits: bool = True,
                       joint_range: JointRange | None = None,
                       covariance: ParameterCovariance | None = None,
                       joint_gains: np.ndarray | None = None) -> list[pin.SE3]:
    """Tip poses (m) at the commanded configurations ``joints`` (n, N) or (N,), rad and m,
    for the robot's chain with ``values`` (nominal default), deflected by ``compliance``
    (e.g. ``Calibration.joint_compliance()``) if given, in the chain's reference frame: that
    of ``values``' base, the robot's base frame for the nominal values and for a calibration
    with its base known or registered, the measurement frame (the tracker's) for one that
    identified its base (``Calibration.base_identified``; ``Calibration.base_T_reference``
    maps the poses into the robot's).
    Joints far outside the limits (degrees given as radians) are an error, as in a file,
    unless ``check_joint_limits`` is False. With ``joint_range`` (a calibration's), a
    CalibkitWarning names the rows whose joints lie past it; with ``covariance`` (a
    calibration's :attr:`~calibkit.Calibration.parameter_covariance`, or
    :func:`~calibkit.read_covariance`), one names the rows where the calibration
    extrapolates, by ``fk``'s rule (the predicted standard error over twice the largest at
    an identification pose and over the identification noise; at the markers for marker
    data): :func:`~calibkit.predicted_position_std` gives the errors themselves; and one
    where the calibration's fit left an error its sigmas do not explain (identify's
    model-error rule: the standard errors leave it out,
    :func:`~calibkit.new_measurement_position_std` includes it); and for a marker
    calibration's covariance (``covariance.markers``), one that the markers leave the tip
    frame's own placement relative to them unobserved: the poses carry up to that whole
    error, which :func:`~calibkit.predicted_position_std` leaves out (the markers' own,
    :func:`~calibkit.predicted_marker_positions`, carry none). With ``joint_gains`` (N,),
    dimensionless, chain order (since 0.2.26: ``Calibration.joint_gains()``,
    :func:`read_joint_gains`), joint j moves (1 + k_j) q_j for the commanded q_j (and that is
    what ``compliance`` deflects); each within +-0.1."""
    robot = robot_argument(robot)
    rows = joints_argument(robot, joints, single=True)
    if flag("check_joint_limits", check_joint_limits):
        joints_within_limits(robot, rows)
    compliance = compliance_at_use(robot, compliance)
    gains = joint_gains_at_use(robot, joint_gains)
    joint_range = joint_range_argument(robot, joint_range)
    checked = chain_values(robot, values)
    warn_of_rigid_use(checked, compliance, "the poses")
    warn_of_ungained_use(checked, joint_gains, "the poses")
    model = calibrated_model(robot.chain, checked, compliance, gains)
    warn_of_unmodelled_load(compliance, rows)
    warn_of_extrapolation(joint_range, rows, robot.chain.joint_names,
                          robot.chain.joint_types, None, "configurations")
    checked_covariance = covariance_argument(robot, covariance)
    std = None
    if checked_covariance is not None:
        at = robot.chain.table.nominal() if checked is None else checked
        own = own_tool_std_at_use(robot, at, checked_covariance, rows, compliance, gains)
        warn_of_uncertain_rows(robot, at, checked_covariance, rows, compliance, own, None,
                               "configurations", joint_gains=gains)
        std = with_registration_std(robot, at, checked_covariance, rows, compliance, own,
                                    joint_gains=gains)
        warn_of_unexplained_error(checked_covariance)
        if checked_covariance.markers is not None:
            warnings.warn(unobserved_placement_warning("poses", "predicted_position_std"),
                          CalibkitWarning, stacklevel=2)
    warn_of_payload_transfer(robot.chain, checked, compliance, rows, std, "poses")
    return [model.fk(q) for q in rows]


def inverse_kinematics(robot: Robot, target: pin.SE3, values: np.ndarray | None = None,
                       seed: np.ndarray | None = None,
                       compliance: JointCompliance | None = None, *,
                       joint_range: JointRange | None = None,
                       joint_gains: np.ndarray | None = None
                       ) -> list[InverseSolution]:
    """(branch, q) pairs of commanded joints reaching ``target`` (m, in the chain's reference
    frame, as :func:`forward_kinematics` gives poses: the measurement frame for a calibration
    that identified its base) inside the joint limits
    (all closed-form branches refined on the model, deflected by ``compliance`` if given;
    branch -1 for numerical solutions; each also at every whole turn, 2 pi k, of a revolute
    joint whose limits allow it), only the one nearest ``seed`` when given (a seed
    far outside the limits, degrees given as radians, is an error). An arm of fewer than 6
    joints gets best fits (the tool point on the target, the orientation the nearest it
    reaches; refused past 10 mrad where the nominal arm misses it too), and a
    CalibkitWarning when they miss it. Each pair is an :class:`InverseSolution`, whose
    ``position_error_m`` and ``rotation_error_rad`` say how far it is from ``target`` on the
    model, and ``configuration`` which of the target's arm configurations it is (its whole
    turns share it). With ``joint_range``
    (a calibration's), a CalibkitWarning names the solutions past it. With ``joint_gains``
    (N,), dimensionless (since 0.2.26; :func:`forward_kinematics`'s), the solutions are the
    commanded joints: those the joints move to, (1 + k) q, reach the target."""
    robot = robot_argument(robot)
    rigid_pose("target", target, "a pinocchio SE3 (the tip pose, m)")
    if seed is not None:
        seed = vector("seed", seed, robot.chain.n_joints,
                      "finite joint values (rad; m for a prismatic joint)")
        joints_within_limits(robot, seed[None, :], "seed")
    compliance = compliance_at_use(robot, compliance)
    gains = joint_gains_at_use(robot, joint_gains)
    joint_range = joint_range_argument(robot, joint_range)
    checked = chain_values(robot, values)
    warn_of_rigid_use(checked, compliance, "the joints")
    warn_of_ungained_use(checked, joint_gains, "the joints")
    model = calibrated_model(robot.chain, checked, compliance, gains)
    solutions = described_solutions(model, target, solve_ik(robot, model, target, seed))
    solved = np.array([q for _, q in solutions])
    warn_of_best_fits([s.rotation_error_rad for s in solutions],
                      [str(k) for k in range(len(solved))], robot.chain.n_joints, None,
                      "solutions", ("solution", "solutions"))
    warn_of_unmodelled_load(compliance, solved)
    warn_of_extrapolation(joint_range, solved, robot.chain.joint_names,
                          robot.chain.joint_types, None, "solutions")
    warn_of_payload_transfer(robot.chain, checked, compliance, solved, None, "solutions")
    return solutions
