"""Compensated targets from Python: the joints that bring the calibrated robot to desired
poses in the configuration each asks for (``calibkit correct``)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.api.argument_checks import (
    chain_values,
    compliance_at_use,
    joint_gains_at_use,
    joint_range_argument,
    joints_argument,
    optional_instance,
    robot_argument,
)
from calibkit.api.compliant_values import warn_of_rigid_use, warn_of_ungained_use
from calibkit.api.prediction import (
    covariance_argument,
    own_tool_std_at_use,
    warn_of_uncertain_rows,
    warn_of_unexplained_error,
    with_registration_std,
    with_unexplained_std,
)
from calibkit.arguments import described, file_path, instance, rigid_pose
from calibkit.dynamics.joint_compliance import JointCompliance, warn_of_unmodelled_load
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning, InvalidOption
from calibkit.export.rapid import RapidSettings, rapid_module_of
from calibkit.identification.tip_orientation import unobserved_placement_warning
from calibkit.io.columns import read_poses
from calibkit.io.csv_table import CsvTable
from calibkit.io.target_configuration import read_target_configurations
from calibkit.kinematics.configuration import TargetConfiguration
from calibkit.kinematics.payload_transfer import warn_of_payload_transfer
from calibkit.kinematics.reach import check_target_units
from calibkit.model.joint_range import JointRange, warn_of_extrapolation
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.robots.registry import Robot
from calibkit.workflows.correct import (
    Correction,
    JumpLimit,
    correct_targets,
    warn_of_best_fits_of,
)

# what correct says of a marker calibration's covariance (the command line says it of the
# parameters file, and leaves this one out)
MARKER_PLACEMENT_WARNING = unobserved_placement_warning("targets", "predicted_std_m")


@dataclass(frozen=True, eq=False)
class Targets:
    """Desired poses (robot frame, m) with the configuration each asks for (None when the
    file gives none) and the file lines they came from."""

    poses: list[pin.SE3]
    configurations: list[TargetConfiguration] | None
    line_numbers: tuple[int, ...]
    source: str
    length_unit: str = "mm"  # the file's, for the messages about its prismatic joints


def read_targets(path: str | Path, robot: Robot, length_unit: str = "mm") -> Targets:
    """A targets CSV: ``x, y, z`` and ``gx, gy, gz`` or ``qw, qx, qy, qz``
    (:mod:`calibkit.io.orientation_columns`), and optionally ``branch`` or ABB ``cf1, cf4,
    cf6, cfx``; positions implausible for the robot's reach are an error naming
    `length_unit`."""
    robot = robot_argument(robot)
    path = file_path("path", path)
    table = CsvTable.read(path)
    poses = read_poses(table, length_unit)
    lines = tuple(table.line_number(i) for i in range(len(table)))
    check_target_units(poses, robot.chain, length_unit, path, lines)
    return Targets(poses, read_target_configurations(table, robot), lines, path, length_unit)


def correct(robot: Robot, values: np.ndarray, targets: Targets | Sequence[pin.SE3], *,
            seeds: np.ndarray | None = None, branch: int | None = None,
            configurations: Sequence[TargetConfiguration] | None = None,
            max_jump: JumpLimit | None = None,
            compliance: JointCompliance | None = None,
            joint_range: JointRange | None = None,
            covariance: ParameterCovariance | None = None,
            joint_gains: np.ndarray | None = None) -> list[Correction]:
    """One :class:`Correction` per target for the robot's chain with the calibrated
    ``values`` (m, rad), the targets in its reference frame (as :func:`forward_kinematics`
    gives poses: the robot's base frame, or the measurement frame for a calibration that
    identified its base, ``Calibration.base_identified``; a robot-frame target ``T`` is
    ``Calibration.base_T_reference.inverse() * T`` there): the configuration from ``seeds``
    (one joint row per target), one
    ``branch`` for all, or per target (``configurations``, or those of ``targets``);
    ``seeds`` and ``branch`` together are an InputError (a seed on another branch
    contradicts it). A joint
    past its limit, a configuration change or a jump beyond ``max_jump`` raises
    :class:`~calibkit.errors.UnsafeTargets` listing every such target. With ``compliance``
    (the calibrated compliances under the payload at use) the joints are those that reach
    each target with the deflection. With ``joint_range`` (the calibration's
    :attr:`~calibkit.Calibration.joint_range`, or a parameters.json's), a CalibkitWarning
    names the targets whose joints lie past it, where the calibrated model extrapolates.
    With ``covariance`` (:attr:`~calibkit.Calibration.parameter_covariance`, or
    :func:`~calibkit.read_covariance`), each correction's ``predicted_std_m`` is the
    calibrated tool position's standard error at its joints
    (:func:`~calibkit.predicted_position_std`), and a CalibkitWarning names the targets where
    it exceeds twice the largest at an identification pose; ``new_measurement_std_m`` adds
    the position error the calibration's fit left per point (model error and noise,
    :func:`~calibkit.new_measurement_position_std`) where the covariance records it, and a
    CalibkitWarning says so where that fit left an error its sigmas do not explain
    (identify's model-error rule), and one where it is a marker calibration's
    (``covariance.markers``): the markers leave the tip frame's own placement relative to
    them unobserved, so the targets of the tip frame carry up to that whole error, which
    ``predicted_std_m`` leaves out (as the RAPID module's header says). With ``joint_gains``
    (N,), dimensionless, chain order (since 0.2.26: ``Calibration.joint_gains()``,
    ``read_joint_gains``), joint j moves (1 + k_j) q_j: each correction's ``q`` is the
    commanded joints, which the gains move onto the target (and its ``nominal_target`` the
    nominal FK at them, what the controller that knows neither computes)."""
    robot = robot_argument(robot)
    checked_values = chain_values(robot, values)
    if checked_values is None:
        raise InvalidOption("values", values, "the calibrated chain parameter values (m, rad; "
                            "e.g. Calibration.chain_values)")
    lines, source, length_unit = None, None, "mm"
    joint_range = joint_range_argument(robot, joint_range)
    covariance = covariance_argument(robot, covariance)
    max_jump = JumpLimit() if max_jump is None else max_jump
    instance("max_jump", max_jump, JumpLimit)
    compliance = compliance_at_use(robot, compliance)
    gains = joint_gains_at_use(robot, joint_gains)
    warn_of_rigid_use(checked_values, compliance, "the corrected joints")
    warn_of_ungained_use(checked_values, joint_gains, "the corrected joints")
    if isinstance(targets, Targets):
        configurations = targets.configurations if configurations is None else configurations
        lines, source, length_unit = targets.line_numbers, targets.source, targets.length_unit
        targets = targets.poses
    if isinstance(targets, str) or not isinstance(targets, Sequence) or not targets \
            or not all(isinstance(t, pin.SE3) for t in targets):
        raise InvalidOption("targets", targets, "Targets (from read_targets) or a non-empty "
                            "sequence of pinocchio SE3 poses (m)",
                            shown=described(targets))
    for target in targets:
        rigid_pose("targets", target, "pinocchio SE3 poses (m)")
    if seeds is not None:
        seeds = joints_argument(robot, seeds, "seeds")
    if configurations is not None and (
            isinstance(configurations, str) or not isinstance(configurations, Sequence)
            or len(configurations) != len(targets)
            or not all(isinstance(c, TargetConfiguration) for c in configurations)):
        raise InvalidOption("configurations", configurations,
                            f"None or one TargetConfiguration per target ({len(targets)})",
                            shown=described(configurations))
    corrections = correct_targets(robot, checked_values, list(targets), seeds, branch,
                                  configurations=configurations, max_jump=max_jump,
                                  line_numbers=lines, compliance=compliance,
                                  joint_gains=gains)
    commanded = np.array([c.q for c in corrections])
    warn_of_best_fits_of(corrections, robot.chain.n_joints, source, lines)
    warn_of_unmodelled_load(compliance, commanded)
    warn_of_extrapolation(joint_range, commanded, robot.chain.joint_names,
                          robot.chain.joint_types, source, "targets", lines, length_unit)
    if covariance is None:
        warn_of_payload_transfer(robot.chain, checked_values, compliance, commanded, None,
                                 "targets")
        return corrections
    if covariance.markers is not None:
        warnings.warn(MARKER_PLACEMENT_WARNING, CalibkitWarning, stacklevel=2)
    own = own_tool_std_at_use(robot, checked_values, covariance, commanded, compliance, gains)
    warn_of_uncertain_rows(robot, checked_values, covariance, commanded, compliance, own,
                           source, "targets", lines, gains)
    std = with_registration_std(robot, checked_values, covariance, commanded, compliance, own,
                                joint_gains=gains)
    warn_of_payload_transfer(robot.chain, checked_values, compliance, commanded, std,
                             "targets")
    warn_of_unexplained_error(covariance)
    spread = with_unexplained_std(covariance, std)
    return [replace(c, predicted_std_m=float(s),
                    new_measurement_std_m=None if spread is None else float(spread[i]))
            for i, (c, s) in enumerate(zip(corrections, std))]


def rapid_module(robot: Robot, values: np.ndarray, corrections: Sequence[Correction],
                 settings: RapidSettings | None = None,
                 compliance: JointCompliance | None = None,
                 payload: ComplianceSetup | None = None,
                 covariance: ParameterCovariance | None = None, *,
                 joint_gains: np.ndarray | None = None) -> str:
    """The ABB RAPID module of ``corrections`` (from :func:`correct` with the calibrated
    ``values``, m and rad; and ``compliance`` if they were computed with it), as ``calibkit
    correct --rapid`` writes it: jointtargets and a MoveAbsJ procedure (``settings.motion``
    "absj"), or the nominal-controller robtargets and a MoveL or MoveJ procedure with the
    nominal tool ("linear", "joint"); the calibrated and the nominal tool frames as tooldata
    (their load: ``settings``, else the ``payload`` at use, by default the compliance's; a
    CalibkitWarning where it is the 1 kg placeholder, and one for a speed or zone that is
    not ABB's predefined). With ``covariance`` (the calibration's), header comments repeat
    the warnings of an error its fit left unexplained and of a marker calibration's
    unobserved tip placement; with ``joint_gains`` (those the corrections were computed
    with, since 0.2.26), one gives them. ABB robots only (the built-in irb6600 and
    irb120)."""
    robot = robot_argument(robot)
    checked_values = chain_values(robot, values)
    if checked_values is None:
        raise InvalidOption("values", values, "the calibrated chain parameter values (m, rad; "
                            "e.g. Calibration.chain_values)")
    if isinstance(corrections, str) or not isinstance(corrections, Sequence) \
            or not corrections or not all(isinstance(c, Correction) for c in corrections):
        raise InvalidOption("corrections", corrections, "a non-empty sequence of Correction "
                            "(from correct)", shown=described(corrections))
    optional_instance("settings", settings, RapidSettings)
    compliance = compliance_at_use(robot, compliance)
    optional_instance("payload", payload, ComplianceSetup)
    covariance = covariance_argument(robot, covariance)
    return rapid_module_of(robot, checked_values, list(corrections),
                           RapidSettings() if settings is None else settings, compliance,
                           payload, covariance, joint_gains_at_use(robot, joint_gains))
