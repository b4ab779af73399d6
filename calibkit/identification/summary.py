"""The ``summary.json`` content of an identification (INTERFACE.md), plus what a user needs
to reproduce and judge it."""

from __future__ import annotations

from dataclasses import asdict

import numpy as np

from calibkit import __version__
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.accuracy import rms_per_marker, rms_report
from calibkit.identification.identify import IdentificationResult, IdentifyOptions
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import JointType
from calibkit.units import MM_PER_M, MRAD_PER_RAD, PPM_PER_UNIT, m_to_mm

RAD_TO_DEG = 180.0 / np.pi


def seconds_summary(result: IdentificationResult, selection: float = 0.0) -> dict[str, float]:
    """``summary["seconds"]``: ``selection``, ``identification`` (its total) and beside it the
    identification's phases (``structural``, ``design_check``, ``solve``, ``covariance``)."""
    phases = {k: v for k, v in result.seconds.items() if k != "total"}
    return {"selection": selection, "identification": result.seconds["total"], **phases}


def compliance_settings(options: IdentifyOptions, fitted: ComplianceSetup | None = None
                        ) -> dict:
    """The compliance options as given (joints, payload, gravity direction, form); a gravity
    stated in the measurement frame as given there (``gravity_direction_measurement``), with
    ``gravity_direction_base`` the one of the ``fitted`` set-up (where the fit placed that
    frame)."""
    compliance = options.compliance
    joints = compliance.joints if isinstance(compliance.joints, str) else \
        [f"J{j}" for j in compliance.joints]
    setup = compliance.setup if fitted is None else fitted
    settings: dict[str, object] = {"joints": joints, **load_record(setup),
                                   "form": setup.form.value,
                                   "payload_mass_known": compliance.payload_mass_known}
    if setup.gravity_direction_measurement is not None:
        settings["gravity_direction_measurement"] = list(setup.gravity_direction_measurement)
        settings["gravity_placed_by"] = setup.gravity_placed_by
    return settings


def load_record(setup: ComplianceSetup | None) -> dict[str, object]:
    """The gravity load of a compliance set-up as the records give it (identify's and
    calibrate's ``compliance.settings``, select's ``settings``): ``payload_mass_kg``,
    ``payload_com_tip_mm`` (tip frame) and ``gravity_direction_base`` (unit vector, robot
    base frame); all None for ``setup`` None (no gravity model: no compliance)."""
    if setup is None:
        return dict.fromkeys(("payload_mass_kg", "payload_com_tip_mm",
                              "gravity_direction_base"))
    return {"payload_mass_kg": setup.payload_mass_kg,
            "payload_com_tip_mm": [m_to_mm(v) for v in setup.payload_com_tip_m],
            "gravity_direction_base": list(setup.gravity_direction_base)}


def points_not_seen(data: MeasurementSet) -> dict[str, int]:
    """Per marker (``marker{k}``) of position data, the poses of ``data`` that did not see
    it; empty for full poses."""
    if data.kind is not MeasurementKind.POSITION:
        return {}
    unseen = (~data.seen_mask()).sum(axis=0)
    return {f"marker{k}": int(c) for k, c in zip(data.marker_ids, unseen)}


def joint_gain_summary(result: IdentificationResult, measured: MeasurementSet
                       ) -> dict | None:
    """summary.json's ``joint_gains`` (None without them): per joint its gain and standard
    error (ppm), its status (I, N, -) and the range its commanded values span over the
    identification poses (deg for a revolute joint, mm for a prismatic one: a gain's effect
    grows with it), and ``largest_joint_error``: the gain times the largest commanded
    |q| (mrad, mm), what the joint is off at the end of its range."""
    space = result.space
    if not space.joint_gains:
        return None
    status, std = result.status(), result.std_error
    joints = np.atleast_2d(measured.joints)
    entries = []
    for k, index in enumerate(space.gain_indices):
        revolute = space.chain.joint_types[k] is JointType.REVOLUTE
        low, high = (float(v) for v in (joints[:, k].min(), joints[:, k].max()))
        scale = RAD_TO_DEG if revolute else MM_PER_M
        gain = float(result.estimate[index])
        entries.append({
            "name": space.table[index].name, "joint": space.chain.joint_names[k],
            "value_ppm": gain * PPM_PER_UNIT,
            "std_error_ppm": None if not np.isfinite(std[index])
            else float(std[index]) * PPM_PER_UNIT,
            "status": status[index],
            "commanded_range": [low * scale, high * scale],
            "commanded_range_unit": "deg" if revolute else "mm",
            "largest_joint_error": abs(gain) * max(abs(low), abs(high))
            * (MRAD_PER_RAD if revolute else MM_PER_M),
            "largest_joint_error_unit": "mrad" if revolute else "mm"})
    return {"model": "joint i moves (1 + gain_i) q_i for commanded q_i", "joints": entries}


def identification_summary(robot_name: str, result: IdentificationResult,
                           measured: MeasurementSet, validation: MeasurementSet | None,
                           options: IdentifyOptions, extra_seconds: dict | None = None,
                           before: np.ndarray | None = None,
                           validation_space: ParameterSpace | None = None) -> dict:
    """``before``: the parameter vector "before calibration" (default: the start vector);
    calibrate gives the nominal robot with its set-up (base, markers) fitted;
    ``validation_space``: ``result.space`` with the payload the held-out poses were measured
    with (default: ``result.space``, the identification's).

    ``compliance`` (None for a geometric model): per compliance its value, standard error,
    stiffness where meaningful, deflection range over the identification poses, payload share
    and warnings, and the torque source (``compliance_report.ComplianceFit.summary``);
    ``model_error``: the training position RMS beside the RMS the stated noise predicts."""
    before = result.start if before is None else before
    evaluated = validation if validation is not None else measured
    problem = CalibrationProblem(result.space if validation is None or validation_space is None
                                 else validation_space, evaluated)
    table = result.space.table
    summary = {
        "robot": robot_name,
        "model": result.model,
        "measurement": measured.kind.value,
        "n_parameters": len(result.free),
        "n_poses_identification": len(measured),
        "n_poses_validation": 0 if validation is None else len(validation),
        # per marker, the poses that did not see it (empty cells: no equations)
        "points_not_seen_identification": points_not_seen(measured),
        "points_not_seen_validation": {} if validation is None else
        points_not_seen(validation),
        # the file lines left out for seeing none of the markers
        "lines_seeing_no_marker_identification": list(measured.lines_seeing_no_marker),
        "lines_seeing_no_marker_validation": [] if validation is None else
        list(validation.lines_seeing_no_marker),
        "converged": result.converged,
        "iterations": result.iterations,
        "rms_before": rms_report(problem, before),
        "rms_after": rms_report(problem, result.estimate),
        "rms_on": "validation" if validation is not None else "identification",
        "rms_identification_after": rms_report(CalibrationProblem(result.space, measured),
                                               result.estimate),
        "rms_per_marker_before": rms_per_marker(problem, before),
        "rms_per_marker_after": rms_per_marker(problem, result.estimate),
        "rms_per_marker_identification_after": rms_per_marker(
            CalibrationProblem(result.space, measured), result.estimate),
        "observability": result.observability,
        "seconds": {**seconds_summary(result), **(extra_seconds or {})},
        "ssq_history": result.ssq_history,
        "solver_message": result.message,
        "condition_number": result.condition_number,
        "variance_factor": result.position_variance_factor,
        "variance_components": None if result.variance_components is None
        else result.variance_components.summary(),
        "identified": [table[i].name for i in result.free],
        "correlations": [[round(float(v), 6) for v in row] for row in result.correlations()],
        "not_identifiable": [table[i].name for i in result.structural.not_identifiable],
        "suspected_outliers": [asdict(o) for o in result.outliers],
        # the poses that stand apart at the median residual's scale (IdentificationResult)
        "blunders": [asdict(o) for o in result.blunders],
        "model_error": None if result.model_error is None else result.model_error.summary(),
        "compliance": None if result.compliance is None else result.compliance.summary(),
        "joint_gains": joint_gain_summary(result, measured),
        "settings": {
            "model": options.model, "solver": asdict(options.solver),
            "fixed": list(options.fixed),
            "set": {name: value for name, value in options.start},
            "variance_factor": options.variance_factor,
            "outlier_threshold": options.outlier_threshold,
            "compliance": compliance_settings(options, None if result.space.gravity is None
                                              else result.space.gravity.setup),
            "joint_gains": options.joint_gains if isinstance(options.joint_gains, str)
            else [f"J{j}" for j in options.joint_gains],
        },
        "calibkit_version": __version__,
    }
    return summary
