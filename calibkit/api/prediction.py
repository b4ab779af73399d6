"""How certain a calibrated robot's tool position is at given joints: the calibration's
parameter covariance (``Calibration.parameter_covariance``, or the parameters.json beside a
parameters file) carried to the tool point (SI)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from calibkit.api.argument_checks import (
    chain_values,
    compliance_at_use,
    joint_gains_at_use,
    joints_argument,
    joints_within_limits,
    record_beside,
    robot_argument,
)
from calibkit.arguments import instance
from calibkit.dynamics.compliance_parameters import is_compliance_name
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.row_payloads import RowPayloads
from calibkit.errors import CalibkitWarning, InvalidOption
from calibkit.identification.extrapolation import (
    marker_position_std_m,
    tool_position_std_m,
    unexplained_error_warning,
    warn_of_uncertain_prediction,
)
from calibkit.identification.problem import (
    ParameterSpace,
    compliance_table,
    link_inertial_table,
)
from calibkit.io.parameters_record import CalibrationRecord
from calibkit.kinematics.compliant import calibrated_model
from calibkit.model.joint_gains import gain_table, is_gain_name
from calibkit.model.parameter_covariance import MarkerPoints, ParameterCovariance
from calibkit.model.parameters import Parameter
from calibkit.registration import point_variance_m2
from calibkit.robots.registry import Robot


def read_covariance(path: str | Path, robot: Robot) -> ParameterCovariance | None:
    """The covariance (SI) of the parameters the calibration of a parameters file
    identified, as the parameters.json beside it records it (None: none recorded, a file
    before calibkit 0.2.14), with the covariance of the registration its data were
    registered with where recorded (``registration``; a CalibkitWarning where the record
    says a registration's is not known): what :func:`predicted_position_std` and
    ``correct`` take."""
    robot = robot_argument(robot)
    return recorded_covariance(record_beside(path, robot), robot)


def recorded_covariance(record: CalibrationRecord, robot: Robot) -> ParameterCovariance | None:
    """A record's :class:`~calibkit.io.parameters_record.RecordedCovariance` in SI for
    ``robot`` (an InputError naming the file for a parameter it does not have), with the
    record's registration covariance and the position error its fit left
    (``unexplained_position_rms_m``); None without a recorded covariance. Where the
    predicted standard errors will leave a registration's uncertainty out (the record's
    ``registration_note``), a CalibkitWarning says so, once."""
    recorded = record.covariance
    if recorded is None:
        return None
    covariance = recorded.in_si(_robot_parameters(robot, recorded.markers))
    if record.registration_note is not None:
        warnings.warn(record.registration_note, CalibkitWarning, stacklevel=3)
    return replace(covariance, registration=record.registration_covariance,
                   unexplained_position_rms_m=record.unexplained_position_rms_m,
                   model_error_ratio=record.model_error_ratio,
                   sigmas_stated=record.sigmas_stated, robot=robot.name)


def _robot_parameters(robot: Robot, markers: MarkerPoints | None) -> tuple[Parameter, ...]:
    """The parameters a covariance of ``robot`` may hold: its chain's, its compliances',
    the links' gravity parameters, its joint gains (since 0.2.26) and the offsets of
    ``markers``."""
    marker_ids = () if markers is None else markers.marker_ids
    return ParameterSpace.build(robot.chain, marker_ids).table.parameters \
        + compliance_table(robot.chain) + link_inertial_table(robot.chain) \
        + gain_table(robot.chain)


def covariance_argument(robot: Robot, covariance: object,
                        required: bool = False) -> ParameterCovariance | None:
    """None (unless ``required``), or ``covariance`` checked to be a
    :class:`ParameterCovariance` of ``robot``'s parameters (its chain's and compliances', and
    its markers' offsets): another robot's would answer for the names they share and leave
    out the rest in silence, and one recorded as another robot's (``robot``) is refused."""
    if covariance is None and not required:
        return None
    instance("covariance", covariance, ParameterCovariance,
             ("a" if required else "None or a") + " ParameterCovariance "
             "(Calibration.parameter_covariance, read_covariance)")
    checked: ParameterCovariance = covariance  # type: ignore[assignment]  # checked above
    if checked.robot is not None and checked.robot != robot.name:
        # the same parameter names, another robot's values (review r221b: a UR5's for a UR10)
        raise InvalidOption("covariance", covariance, f"the covariance of a calibration of "
                            f"the robot {robot.name}", shown=f"one of {checked.robot}'s")
    known = {p.name for p in _robot_parameters(robot, checked.markers)}
    unknown = [name for name in checked.names if name not in known]
    if unknown:
        raise InvalidOption("covariance", covariance, f"the covariance of parameters of the "
                            f"robot {robot.name} (chain, compliances and joint gains)",
                            shown=f"one naming {', '.join(unknown[:5])}"
                                  + (", ..." if len(unknown) > 5 else ""))
    return checked


def _warn_of_unused_compliances(covariance: ParameterCovariance,
                                compliance: JointCompliance | None) -> None:
    """A warning when ``covariance`` holds compliances but none is used at the joints (no
    ``compliance``): the deflection the calibration identified, and its uncertainty, are
    then left out."""
    if compliance is not None:
        return
    compliances = [n for n in covariance.names if is_compliance_name(n)]
    if compliances:
        warnings.warn(f"the covariance holds the compliances {', '.join(compliances)}, but no "
                      "`compliance` is given: the predicted standard error leaves their "
                      "deflection out (give the calibration's joint_compliance())",
                      CalibkitWarning, stacklevel=4)


def _warn_of_unused_gains(covariance: ParameterCovariance,
                          joint_gains: np.ndarray | None) -> None:
    """A warning when ``covariance`` holds joint gains but none are applied at use (no
    ``joint_gains``): their scale error, and its uncertainty, are then left out."""
    if joint_gains is not None:
        return
    gains = [n for n in covariance.names if is_gain_name(n)]
    if gains:
        warnings.warn(f"the covariance holds the joint gains {', '.join(gains)}, but no "
                      "`joint_gains` is given: the predicted standard error leaves their "
                      "scale error out (give the calibration's joint_gains())",
                      CalibkitWarning, stacklevel=4)


def tool_std_at_use(robot: Robot, values: np.ndarray, covariance: ParameterCovariance,
                    joints: np.ndarray, compliance: JointCompliance | None,
                    joint_gains: np.ndarray | None = None) -> np.ndarray:
    """:func:`predicted_position_std` of checked arguments (values: the chain's): the
    calibration's own standard error (:func:`own_tool_std_at_use`) and the registration's
    (:func:`with_registration_std`)."""
    return with_registration_std(robot, values, covariance, joints, compliance,
                                 own_tool_std_at_use(robot, values, covariance, joints,
                                                     compliance, joint_gains),
                                 joint_gains=joint_gains)


def own_tool_std_at_use(robot: Robot, values: np.ndarray, covariance: ParameterCovariance,
                        joints: np.ndarray, compliance: JointCompliance | None,
                        joint_gains: np.ndarray | None = None) -> np.ndarray:
    """The standard error (m) of the tool point through the calibrated parameters'
    covariance alone: what :func:`warn_of_uncertain_rows` compares with the identification
    poses' (the registration's share is common to them and to every target). With
    ``joint_gains`` (N,) the space has them, and their covariance reaches the tool point."""
    _warn_of_unused_compliances(covariance, compliance)
    _warn_of_unused_gains(covariance, joint_gains)
    return tool_position_std_m(*_space_at_use(robot, values, compliance,
                                              joint_gains=joint_gains), covariance, joints)


def with_registration_std(robot: Robot, values: np.ndarray, covariance: ParameterCovariance,
                          joints: np.ndarray, compliance: JointCompliance | None,
                          own_std_m: np.ndarray, points_m: np.ndarray | None = None, *,
                          joint_gains: np.ndarray | None = None) -> np.ndarray:
    """``own_std_m`` (the tool point's through the parameters, or that of the points
    ``points_m`` (n, 3) when given, e.g. a marker's) with the registration's share added in
    quadrature: trace(J Sigma J^T) at the calibrated point p in the robot frame (the tool
    point by default), Sigma ``covariance.registration`` (the frame the calibration's data
    were registered with; independent of the parameters' errors), J = [I, -[p]x].
    ``own_std_m`` itself without a registration covariance."""
    if covariance.registration is None or not len(joints):
        return own_std_m
    if points_m is None:
        model = calibrated_model(robot.chain, values, compliance, joint_gains)
        points_m = np.array([model.fk(q).translation for q in np.atleast_2d(joints)])
    return np.sqrt(np.asarray(own_std_m) ** 2
                   + point_variance_m2(covariance.registration, points_m))


def with_unexplained_std(covariance: ParameterCovariance, std_m: np.ndarray
                         ) -> np.ndarray | None:
    """The spread (m) of a new measurement's error about the calibrated position whose
    standard error is ``std_m`` (the parameters' and registration's share), the position
    error the fit left per point (``covariance.unexplained_position_rms_m``: noise and
    unmodelled error) added in quadrature: sqrt(std^2 + unexplained^2), a prediction
    interval's, for a measurement of the same instrument under the same conditions; None
    where the covariance does not record it (a parameters.json before 0.2.16)."""
    unexplained = covariance.unexplained_position_rms_m
    if unexplained is None:
        return None
    spread = np.sqrt(np.asarray(std_m, dtype=float) ** 2 + unexplained ** 2)
    spread.flags.writeable = False
    return spread


def warn_of_unexplained_error(covariance: ParameterCovariance | None) -> str | None:
    """:func:`unexplained_error_warning` as a CalibkitWarning (once per call); returns it."""
    text = None if covariance is None else unexplained_error_warning(covariance)
    if text is not None:
        warnings.warn(text, CalibkitWarning, stacklevel=3)
    return text


@dataclass(frozen=True, eq=False)
class MarkerPrediction:
    """The calibrated positions of a marker calibration's markers at given joints (SI): per
    configuration and marker (``marker_ids``, in that order) its position ``positions_m``
    (n, K, 3) in the frame of the calibrated poses (the measurement frame the markers were
    measured in when the calibration identified its base), the tool frame's pose composed
    with the marker's identified offset, and its standard error ``std_m`` (n, K; None
    without a covariance) through the calibration's covariance (and the registration's),
    as the tool point's ``predicted_position_std``; ``new_measurement_std_m`` (n, K; None
    without a covariance or where it does not record the fit's unexplained position RMS)
    the spread of a new measurement's error there, sqrt(std^2 + unexplained^2)
    (:func:`with_unexplained_std`)."""

    marker_ids: tuple[int, ...]
    positions_m: np.ndarray
    std_m: np.ndarray | None
    new_measurement_std_m: np.ndarray | None = None


def marker_prediction_at_use(robot: Robot, values: np.ndarray,
                             covariance: ParameterCovariance | None, joints: np.ndarray,
                             compliance: JointCompliance | None, marker_ids: tuple[int, ...],
                             offsets_m: np.ndarray, warn: bool = False,
                             joint_gains: np.ndarray | None = None) -> MarkerPrediction:
    """:class:`MarkerPrediction` of checked arguments (values: the chain's; ``offsets_m``
    (K, 3) the markers' in the tip frame): each marker's standard error is the tool point's
    machinery (:func:`marker_position_std_m` of the space of that marker alone, then
    :func:`with_registration_std` at the marker). ``warn``: a CalibkitWarning when the
    covariance holds compliances but no ``compliance`` is given (fk has warned already)."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    offsets = np.asarray(offsets_m, dtype=float).reshape(len(marker_ids), 3)
    model = calibrated_model(robot.chain, values, compliance, joint_gains)
    frames = [model.fk(q) for q in joints]
    positions = np.array([[frame.act(offset) for offset in offsets] for frame in frames]
                         ).reshape(len(joints), len(marker_ids), 3)
    positions.flags.writeable = False
    if covariance is None:
        return MarkerPrediction(tuple(marker_ids), positions, None)
    if warn:
        _warn_of_unused_compliances(covariance, compliance)
        _warn_of_unused_gains(covariance, joint_gains)
    std = np.zeros((len(joints), len(marker_ids)))
    for k, marker in enumerate(marker_ids):
        own = marker_position_std_m(*_space_at_use(robot, values, compliance, (marker,),
                                                   offsets[k:k + 1], joint_gains),
                                    covariance, joints)
        std[:, k] = with_registration_std(robot, values, covariance, joints, compliance, own,
                                          positions[:, k], joint_gains=joint_gains)
    std.flags.writeable = False
    return MarkerPrediction(tuple(marker_ids), positions, std,
                            with_unexplained_std(covariance, std))


def _space_at_use(robot: Robot, values: np.ndarray, compliance: JointCompliance | None,
                  marker_ids: tuple[int, ...] = (), offsets_m: np.ndarray | None = None,
                  joint_gains: np.ndarray | None = None
                  ) -> tuple[ParameterSpace, np.ndarray]:
    """The parameter space of ``robot`` at use (its compliances under their gravity if
    ``compliance`` is given, its joint gains gain1..gainN if ``joint_gains`` is, the offsets
    ``offsets_m`` (K, 3) of the markers ``marker_ids``) and its values: the chain's
    ``values``, the compliances', the links' gravity parameters', the gains', the offsets."""
    gained = joint_gains is not None
    gravity = None if compliance is None else compliance.gravity
    inertials = None if gravity is None else gravity.link_inertials
    if gravity is not None and inertials is not None:
        # the links' gravity parameters (a calibration of two or more payloads): their
        # columns take their share of the covariance; the torques at use are the set-up's
        # payload's
        setup = gravity.setup
        space = ParameterSpace.build(robot.chain, marker_ids, gravity,
                                     RowPayloads(np.array([setup.payload_mass_kg]),
                                                 np.array([setup.payload_com_tip_m])), True,
                                     joint_gains=gained)
    else:
        space = ParameterSpace.build(robot.chain, marker_ids, gravity, joint_gains=gained)
    full = np.concatenate([values, [] if compliance is None else compliance.values,
                           [] if inertials is None else np.ravel(inertials),
                           [] if joint_gains is None else joint_gains,
                           [] if offsets_m is None else np.ravel(offsets_m)])
    return space, full


def warn_of_uncertain_rows(robot: Robot, values: np.ndarray, covariance: ParameterCovariance,
                           joints: np.ndarray, compliance: JointCompliance | None,
                           tool_std_m: np.ndarray, source: str | None, what: str,
                           lines: tuple[int, ...] | None = None,
                           joint_gains: np.ndarray | None = None) -> str | None:
    """The warning of the rows (``what`` on file ``lines``) where the calibration
    extrapolates: the markers' standard error (marker data, as ``identify`` judges its
    held-out poses) or else the tool point's (``tool_std_m``, the parameters' share:
    :func:`own_tool_std_at_use`) over twice its largest at the
    identification poses (:func:`warn_of_uncertain_prediction`)."""
    markers = covariance.markers
    if markers is None:
        return warn_of_uncertain_prediction(tool_std_m, covariance.identification_std_max_m,
                                            "tool point", source, what, lines,
                                            compliance is not None, covariance.noise_m)
    std = marker_position_std_m(*_space_at_use(robot, values, compliance, markers.marker_ids,
                                               markers.offsets_m, joint_gains),
                                covariance, joints)
    point = "marker" if len(markers.marker_ids) == 1 else "markers (RMS over them)"
    return warn_of_uncertain_prediction(std, markers.identification_std_max_m, point, source,
                                        what, lines, compliance is not None,
                                        covariance.noise_m)


def predicted_position_std(robot: Robot, joints: np.ndarray, values: np.ndarray,
                           covariance: ParameterCovariance,
                           compliance: JointCompliance | None = None, *,
                           joint_gains: np.ndarray | None = None) -> np.ndarray:
    """Per configuration (rows of ``joints``, rad and m; far outside the limits is an
    error), the standard error (m) of the calibrated tool point's position: the robot's
    chain with the calibrated ``values``, deflected by ``compliance`` if given, through the
    calibration's ``covariance`` (the uncertainty of the identified parameters, and of the
    registration the data were expressed in the robot frame with where
    ``covariance.registration`` records it: J Sigma J^T at the tool point; no measurement
    noise; a parameter the calibration did not identify adds nothing). It is the 3-D norm,
    sqrt(trace(J Sigma J^T)): the RMS length of the position error, not a per-axis
    standard deviation (each axis' is about 1/sqrt(3) of it). Compare it with
    ``covariance.identification_std_max_m``, the largest at the poses it was identified on
    (the parameters' share alone): far above it, the calibration extrapolates. With
    ``joint_gains`` (N,), dimensionless, the calibration's joint gains (since 0.2.26:
    ``Calibration.joint_gains()``, ``read_joint_gains``), the joints move (1 + k) q and the
    gains' uncertainty in ``covariance`` reaches the tool point."""
    robot = robot_argument(robot)
    rows = joints_within_limits(robot, joints_argument(robot, joints, single=True))
    checked = chain_values(robot, values)
    if checked is None:
        raise InvalidOption("values", values, "the calibrated chain parameter values (m, rad; "
                            "e.g. Calibration.chain_values)")
    checked_covariance = covariance_argument(robot, covariance, required=True)
    assert checked_covariance is not None  # required
    return tool_std_at_use(robot, checked, checked_covariance, rows,
                           compliance_at_use(robot, compliance),
                           joint_gains_at_use(robot, joint_gains))


def new_measurement_position_std(robot: Robot, joints: np.ndarray, values: np.ndarray,
                                 covariance: ParameterCovariance,
                                 compliance: JointCompliance | None = None, *,
                                 joint_gains: np.ndarray | None = None) -> np.ndarray:
    """Per configuration, the spread (m) of a new measurement's tool point error about the
    calibrated position: :func:`predicted_position_std` (the calibrated position's standard
    error, a confidence interval's) with the position error the calibration's fit left per
    point (``covariance.unexplained_position_rms_m``: the measurement noise and what the
    model does not represent) added in quadrature, sqrt(std^2 + unexplained^2), a
    prediction interval's: the error bar of predicted minus measured at a new pose, for a
    measurement of the same instrument under the same conditions (``joint_gains``: as
    :func:`predicted_position_std`'s, since 0.2.26). A covariance that does
    not record it (a parameters.json before 0.2.16) is an InvalidOption."""
    if isinstance(covariance, ParameterCovariance) and \
            covariance.unexplained_position_rms_m is None:
        raise InvalidOption("covariance", covariance, "a ParameterCovariance that records "
                            "the fit's unexplained position RMS (Calibration."
                            "parameter_covariance, or read_covariance of a parameters.json "
                            "of calibkit 0.2.16 or later)",
                            shown="one without unexplained_position_rms_m")
    std = predicted_position_std(robot, joints, values, covariance, compliance,
                                 joint_gains=joint_gains)
    spread = with_unexplained_std(covariance, std)
    assert spread is not None  # recorded: checked above
    return spread
