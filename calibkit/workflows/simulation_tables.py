"""Tables and summary of a simulation: Tables 5.3-5.5 (estimation errors) with the
Cramer-Rao bound, Table 5.6 (validation RMS), candidates with true and measured poses."""

from __future__ import annotations

import hashlib

import numpy as np

from calibkit import __version__
from calibkit.dynamics.compliance_parameters import compliance_parameters
from calibkit.geometry import euler_zyx_from_rotation
from calibkit.identification.accuracy import RMS_ROWS
from calibkit.identification.compliance import NONE
from calibkit.io.columns import joint_cells
from calibkit.io.csv_table import format_csv, format_number
from calibkit.io.files import describe_inputs
from calibkit.measurements import MeasurementKind
from calibkit.robots.registry import BUILT_IN
from calibkit.simulation.deviations import DeviationSource
from calibkit.units import m_to_mm
from calibkit.workflows.simulate import (
    NOISE_LEVELS,
    SimulationResult,
    SimulationSettings,
    parse_noise,
)

ERROR_HEADER = ["parameter", "unit", "true_deviation", "selected", "random_mean", "random_std",
                "random_max", "random_min", "crb_selected", "crb_random_mean",
                "random_rms_over_crb_rms"]


def _unit_scale(result: SimulationResult, name: str) -> tuple[str, float]:
    """The unit of a parameter's errors (um, mrad, urad/Nm, um/N) and SI -> that unit."""
    quantity = result.space.table[result.space.table.index(name)].unit
    return quantity.deviation_unit, quantity.deviation_scale


def efficiency_ratios(result: SimulationResult) -> np.ndarray:
    """Per identified parameter: RMS of the estimation error over the random sets divided by
    the RMS of its Cramer-Rao standard deviations over the same sets."""
    errors = np.array([o.absolute_error for o in result.random])
    bounds = np.array([o.cramer_rao_std for o in result.random])
    return np.sqrt(np.mean(errors ** 2, axis=0)) / np.sqrt(np.mean(bounds ** 2, axis=0))


def estimation_errors_csv(result: SimulationResult) -> str:
    """Tables 5.3-5.5 as CSV text, one row per identified parameter: the reference's deviation
    from nominal, the selected set's absolute error, the random sets' mean, std, max and min, the
    Cramer-Rao standard deviations and the efficiency ratio; um for lengths, mrad for angles,
    urad/Nm (um/N) for compliances; the random-set cells are empty without random sets."""
    errors = np.array([o.absolute_error for o in result.random]) if result.random else None
    bounds = np.array([o.cramer_rao_std for o in result.random]) if result.random else None
    ratios = efficiency_ratios(result) if result.random else None
    rows = []
    for k, name in enumerate(result.free_names):
        unit, scale = _unit_scale(result, name)
        index = result.space.table.index(name)
        values: list[float] = [
            result.space.table[index].deviation(result.reference_values[index]) * scale,
                               result.selected.absolute_error[k] * scale]
        if errors is not None:
            column = errors[:, k] * scale
            values += [column.mean(), column.std(), column.max(), column.min()]
        else:
            values += [np.nan] * 4
        values.append(result.selected.cramer_rao_std[k] * scale)
        values.append(bounds[:, k].mean() * scale if bounds is not None else np.nan)
        values.append(ratios[k] if ratios is not None else np.nan)
        rows.append([name, unit] + [_cell(v) for v in values])
    return format_csv(ERROR_HEADER, rows)


def _cell(value: float) -> str:
    return "" if not np.isfinite(value) else format_number(value)


def random_rms_mean(result: SimulationResult, field: str = "rms_after") -> dict[str, float]:
    """Mean over the random sets of each entry of ``field`` (``rms_after`` or ``rms_predicted``, mm
    and mrad); empty without random sets."""
    if not result.random:
        return {}
    keys = getattr(result.random[0], field).keys()
    return {key: float(np.mean([getattr(o, field)[key] for o in result.random])) for key in keys}


def random_rms_quadratic_mean(result: SimulationResult, field: str) -> dict[str, float]:
    """sqrt(mean over the random sets of rms^2): comparable to the predicted value."""
    if not result.random:
        return {}
    keys = result.random[0].rms_predicted.keys()
    return {key: float(np.sqrt(np.mean([getattr(o, field)[key] ** 2 for o in result.random])))
            for key in keys}


def rms_csv(result: SimulationResult) -> str:
    """Table 5.6 layout: one row per component the data has (no orientation for marker
    positions)."""
    random_mean = random_rms_mean(result)
    rows = []
    for key, label in RMS_ROWS:
        if key not in result.rms_initial:
            continue
        rows.append([label, _cell(result.rms_initial[key]), _cell(result.selected.rms_after[key]),
                     _cell(random_mean.get(key, np.nan))])
    return format_csv(["component", "initial", "selected", "random_mean"], rows)


def candidates_csv(result: SimulationResult) -> str:
    """Every candidate: joints (q1..qN, rad; mm for prismatic joints), the true pose and the
    measured one (mm, rad; x1, y1, z1, ... per marker for positions), the sigmas and whether
    the selection chose it."""
    chain = result.space.chain
    header = [f"q{k}" for k in range(1, chain.n_joints + 1)]
    pose = result.measured.kind is MeasurementKind.POSE
    if pose:
        values = ["x", "y", "z", "gx", "gy", "gz"]
        sigmas = ["sx", "sy", "sz", "sgx", "sgy", "sgz"]
    else:
        values = [f"{axis}{k}" for k in result.measured.marker_ids for axis in "xyz"]
        sigmas = ["sx", "sy", "sz"]
    header += [f"{c}_true" for c in values] + values + sigmas + ["selected"]
    selected = set(result.selected.rows)
    rows = []
    for i, q in enumerate(result.joints):
        cells = list(joint_cells(q, chain))
        for data in (result.exact, result.measured):
            cells += list(m_to_mm(data.positions[i].ravel()))
            if pose:
                cells += list(euler_zyx_from_rotation(data.pose_rotations()[i]))
        cells += list(m_to_mm(result.measured.sigma_position[i]))
        if pose:
            cells += list(result.measured.pose_sigma_rotation()[i])
        rows.append([format_number(v) for v in cells] + ["1" if i in selected else "0"])
    return format_csv(header, rows)


def simulation_inputs(settings: SimulationSettings) -> dict[str, str]:
    """{role: path} of the files a simulation read: a URDF robot, a deviations file."""
    inputs = {}
    if settings.robot not in BUILT_IN:
        inputs["robot"] = settings.robot
    if settings.deviations_file is not None:
        inputs["deviations"] = settings.deviations_file
    return inputs


def given_truth_input(result: SimulationResult) -> dict[str, dict[str, str]]:
    """{"true_values": {"source", "sha256"}} where the caller gave the true robot's chain
    parameters (``deviations`` "values"): the SHA-256 of their float64 bytes (m, rad; little
    endian), so that a summary names the truth it simulated as it names a deviations file;
    {} otherwise."""
    if result.settings.deviations != DeviationSource.VALUES:
        return {}
    chain = np.ascontiguousarray(result.true_values[: result.space.n_chain], dtype="<f8")
    return {"true_values": {"source": "simulate(true_values=...): chain parameters, m and rad",
                            "sha256": hashlib.sha256(chain.tobytes()).hexdigest()}}


def simulation_summary(result: SimulationResult) -> dict:
    """The content of a simulation's summary.json: settings, RMS before and after (mm, mrad), the
    random sets' statistics, observability, design bound, efficiency, noise, timings and calibkit
    version."""
    settings = result.settings
    label, sigma_position, sigma_rotation = parse_noise(settings.noise)
    selected = result.selected
    ratios = efficiency_ratios(result) if result.random else np.array([])
    summary = {
        "robot": result.robot_name,
        "measure": settings.measure,
        "model": settings.model,
        "n_parameters": len(result.free_names),
        "n_poses_identification": settings.select,
        "n_poses_validation": settings.candidates - settings.select,
        "converged": selected.result.converged,
        "iterations": selected.result.iterations,
        "rms_before": result.rms_initial,
        "rms_after": selected.rms_after,
        "rms_initial": result.rms_initial,
        "rms_after_cramer_rao": selected.rms_predicted,
        "random_sets": {
            "count": len(result.random),
            "rms_after_mean": random_rms_mean(result),
            "rms_after_quadratic_mean": random_rms_quadratic_mean(result, "rms_after"),
            "rms_after_cramer_rao_quadratic_mean": random_rms_quadratic_mean(result,
                                                                             "rms_predicted"),
            "converged": int(sum(o.result.converged for o in result.random)),
        },
        "reduction_percent": {  # null where the true robot is the nominal one (--scale 0,0)
            k: 100.0 * (1.0 - selected.rms_after[k] / result.rms_initial[k])
            if result.rms_initial[k] > 0 else None for k in result.rms_initial},
        "observability": result.selection_indices,
        "design_bound": {
            "definition": "predicted RMS after identification over all candidates (quadratic "
                          "mean over the axes) for the selected set, and a certified lower "
                          "bound on it for any set of as many candidates",
            **result.design_bound,
        },
        "efficiency": {
            "definition": "per parameter: RMS estimation error over the random sets / RMS of "
                          "its Cramer-Rao standard deviations over the same sets",
            "mean": float(np.mean(ratios)) if len(ratios) else None,
            "min": float(np.min(ratios)) if len(ratios) else None,
            "max": float(np.max(ratios)) if len(ratios) else None,
        },
        "identified": list(result.free_names),
        "selected_rows": selected.rows,
        "selection_history": [{"step": h.step, "index": h.index}
                              for h in result.selection_history],
        "ssq_history": selected.result.ssq_history,
        "noise": {"setting": label, "sigma_position_mm": sigma_position * 1e3,
                  "sigma_orientation_mrad": sigma_rotation * 1e3,
                  "orientation_noise": "rotation vector eps ~ N(0, sigma^2 I) in the reference "
                                       "frame, R_meas = exp(eps) R_true",
                  "thesis_levels": NOISE_LEVELS},
        "settings": _settings(settings),
        "inputs": {**describe_inputs(simulation_inputs(settings)),
                   **given_truth_input(result)},
        "seconds": {k: float(v) for k, v in result.seconds.items()},
        "calibkit_version": __version__,
    }
    if result.true_compliance is not None:
        summary.update(_compliance_blocks(result, ratios))
    if result.without_gains is not None:
        summary.update(_gain_blocks(result, ratios))
    return summary


def _gain_blocks(result: SimulationResult, ratios: np.ndarray) -> dict:
    """``efficiency_gains`` (per identified joint gain) and ``without_gains`` (the selected
    set identified without the gains), since 0.2.26."""
    without = result.without_gains
    assert without is not None
    space, free_names = result.space, list(result.free_names)
    efficiency = {name: float(ratios[free_names.index(name)]) for name in free_names
                  if len(ratios) and space.table[space.table.index(name)].is_joint_gain}
    model_error = without.result.model_error
    return {
        "efficiency_gains": {
            "definition": "per identified joint gain: RMS estimation error over the random "
                          "sets / RMS of its Cramer-Rao standard deviations over the same sets",
            **efficiency},
        "without_gains": {
            "definition": f"the selected set identified with the {result.settings.model} "
                          "model and no joint gains, on the same data, validated on the true "
                          "poses of the other candidates: the error that the true gains "
                          "leave where the model has none",
            "n_parameters": len(without.result.free),
            "converged": without.result.converged,
            "iterations": without.result.iterations,
            "rms_after": without.rms_after,
            "rms_after_over_with_gains": {
                key: value / result.selected.rms_after[key] if result.selected.rms_after[key]
                > 0 else None for key, value in without.rms_after.items()},
            "model_error": None if model_error is None else model_error.summary(),
        },
    }


SI_NOISE_SETTINGS = ("noise_position_m", "noise_rotation_rad")
COMPLIANCE_SETTINGS = ("compliance", "payload_mass_kg", "payload_com_tip_mm", "gravity",
                       "stiffness_nm_per_rad")
GAIN_SETTINGS = ("joint_gains", "true_gains_ppm")


def _settings(settings: SimulationSettings) -> dict:
    """The settings as JSON values; without compliance exactly those of before it."""
    out = {**settings.__dict__,
           "sensor_mm": None if settings.sensor_mm is None else list(settings.sensor_mm)}
    for key in SI_NOISE_SETTINGS:  # given: recorded beside the noise text they made
        if out[key] is None:
            out.pop(key)
    if settings.joint_gains == NONE:  # since 0.2.26: recorded where the gains are simulated
        for key in GAIN_SETTINGS:
            out.pop(key)
    else:
        out["joint_gains"] = _joints_record(settings.joint_gains)
        out["true_gains_ppm"] = None if settings.true_gains_ppm is None \
            else list(settings.true_gains_ppm)
    if settings.compliance == NONE:
        for key in COMPLIANCE_SETTINGS:
            out.pop(key)
        return out
    stiffness = settings.stiffness_nm_per_rad
    out.update({
        "compliance": _joints_record(settings.compliance),
        "payload_com_tip_mm": list(settings.payload_com_tip_mm),
        "gravity": settings.gravity if isinstance(settings.gravity, str)
        else list(settings.gravity),
        "stiffness_nm_per_rad": None if stiffness is None else [_finite(k) for k in stiffness]})
    return out


def _joints_record(joints: str | tuple[int, ...]) -> str | list[str]:
    """"all", "none" or the joints J1, J2, ... of a compliance or gain selection."""
    return joints if isinstance(joints, str) else [f"J{j}" for j in joints]


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _compliance_blocks(result: SimulationResult, ratios: np.ndarray) -> dict:
    """``true_compliance`` (the simulated robot's stiffnesses, their source and what they do
    over the candidates), ``compliance`` (the selected set's fit, ``ComplianceFit.summary``),
    ``efficiency_compliance`` and ``geometric_only`` (the selected set without compliance)."""
    truth, effect, geometric = result.true_compliance, result.compliance_effect, \
        result.geometric_only
    assert truth is not None and effect is not None and geometric is not None
    space, setup = result.space, result.settings.compliance_setup
    joints = []
    for j, parameter in enumerate(compliance_parameters(space.chain)):
        k = truth.stiffness[j]
        revolute = parameter.revolute
        joints.append({
            "name": parameter.name, "joint": parameter.joint_name,
            "stiffness": _finite(k * 1e-3), "stiffness_unit": "kNm/rad" if revolute else "N/mm",
            "compliance": float(truth.compliance[j] * 1e6), "compliance_unit":
                parameter.file_unit,
            "torque_rms": float(effect.torque_rms[j]), "torque_unit": "Nm" if revolute else "N",
            "deflection_rms": float(effect.deflection_rms[j] * 1e3),
            "deflection_max": float(effect.deflection_max[j] * 1e3),
            "deflection_unit": "mrad" if revolute else "mm"})
    selected = result.selected.result
    free_names = list(result.free_names)
    efficiency = {name: float(ratios[free_names.index(name)]) for name in free_names
                  if len(ratios) and space.table[space.table.index(name)].is_compliance}
    model_error = selected.model_error
    geometric_error = geometric.result.model_error
    assert model_error is not None and geometric_error is not None
    return {
        "true_compliance": {
            "stiffness_source": truth.source, "stiffness_rule": truth.text,
            "payload": {"mass_kg": setup.payload_mass_kg,
                        "com_tip_mm": [m_to_mm(v) for v in setup.payload_com_tip_m]},
            "gravity_direction_base": list(setup.gravity_direction_base),
            "deflection_form": setup.form.value,
            "torques_from": "the URDF's inertials at the true geometry and the payload, the "
                            "same torque model as the identification's (at its fitted "
                            "geometry): only the compliances and the geometry are unknown",
            "statistics_over": f"the {len(result.joints)} candidates",
            "joints": joints,
            "point_motion_rms_mm": m_to_mm(effect.point_motion_rms_m),
            "point_motion_max_mm": m_to_mm(effect.point_motion_max_m),
            "point_motion": "distance the deflection moves the measured point (tip or each "
                            "marker) against the rigid true robot",
        },
        "compliance": None if selected.compliance is None else selected.compliance.summary(),
        "model_error": model_error.summary(),
        "efficiency_compliance": {
            "definition": "per identified compliance: RMS estimation error over the random "
                          "sets / RMS of its Cramer-Rao standard deviations over the same sets",
            **efficiency},
        "geometric_only": {
            "definition": f"the selected set identified with the {result.settings.model} "
                          "model and no compliance, on the same data of the deflecting robot, "
                          "validated on the true poses of the other candidates: the error "
                          "that compliance leaves",
            "n_parameters": len(geometric.result.free),
            "converged": geometric.result.converged,
            "iterations": geometric.result.iterations,
            "rms_after": geometric.rms_after,
            "rms_after_over_compliant": {
                key: value / result.selected.rms_after[key]
                for key, value in geometric.rms_after.items()},
            "model_error": geometric_error.summary(),
        },
    }
