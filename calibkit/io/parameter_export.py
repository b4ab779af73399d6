"""The identified geometry for controllers and other tools: the MDH/Hayati table per link
(mm, rad), the base and tool perturbations, the marker offsets and the constant base/tool
transforms, as JSON or YAML; with joint compliance, the compliances c1..cN (urad/Nm, um/N)
and the payload and gravity direction they were identified with."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.dynamics.setup import ComplianceSetup
from calibkit.io.json_files import json_text
from calibkit.io.parameters_record import TORQUES_AT_CALIBRATED_GEOMETRY
from calibkit.io.registration_json import COVARIANCE_KEY, covariance_block
from calibkit.io.yaml_text import yaml_text
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.joint_range import JointRange
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.model.parameters import ParameterTable
from calibkit.units import MM_PER_M, m_to_mm

COMPLIANCE_MODEL = ("the kinematics use the deflected joint q_i + c_i tau_i(q_eff), tau the "
                    "torque gravity exerts on joint i (Nm, N) from the URDF's link inertials "
                    "and the payload; a physical c_i is positive")


# the torques with the links' gravity parameters (a calibration of two or more payloads)
LINK_INERTIAL_MODEL = ("; the links' torques are those of the masses and first moments m c "
                       "under link_inertials (each chain joint's body: the links it moves up to "
                       "the next joint, in its frame; kg, kg mm), which the calibration fitted "
                       "from poses measured with two or more payloads, not the URDF's")


def compliance_document(table: ParameterTable, values: np.ndarray,
                        chain: KinematicChain, setup: ComplianceSetup | None,
                        status: list[str] | None = None,
                        calibration_loads: dict[int, tuple[float, float]] | None = None,
                        payload_sessions: tuple = ()) -> dict | None:
    """The ``compliance`` block of parameters.json/.yaml (None when ``table`` has no
    compliances): per joint c in file units, and the payload/gravity of the calibration;
    ``calibration_loads`` (chain joint, 0-based -> (low, high), Nm or N): a compliance not
    identified (and 0)'s range of load over the calibration poses, as
    ``calibration_load_range`` (a load at use beyond it deflects the joint unseen: see
    :class:`calibkit.dynamics.joint_compliance.JointCompliance`)."""
    rows = [(i, p) for i, p in enumerate(table) if p.is_compliance]
    if not rows:
        return None
    joints = []
    for k, (i, parameter) in enumerate(rows):
        entry = {"name": parameter.name, "joint": chain.joint_names[k],
                 "unit": parameter.unit.file_unit,
                 "value": float(parameter.to_file_unit(float(values[i])))}
        if status is not None:
            entry["status"] = status[i]
        if calibration_loads is not None and k in calibration_loads:
            low, high = (float(v) for v in calibration_loads[k])
            unit = "N" if chain.joint_types[k] is JointType.PRISMATIC else "Nm"
            entry["calibration_load_range"] = [low, high]
            entry["calibration_load_unit"] = unit
            if (low, high) != (0.0, 0.0) and high - low <= 1e-9 * max(abs(low), abs(high)):
                # a constant load, as calibkit 0.2.10 reads it
                entry["absorbed_load"], entry["absorbed_load_unit"] = (low + high) / 2, unit
        joints.append(entry)
    identified_with = None if setup is None else {
        "payload_mass_kg": setup.payload_mass_kg,
        "payload_com_tip_mm": [v * MM_PER_M for v in setup.payload_com_tip_m],
        "tip_frame": chain.tip_name,
        "gravity_direction_base": list(setup.gravity_direction_base),
        "base_frame": chain.base_name, "deflection_form": setup.form.value,
        # since 0.2.19 (before: the URDF's geometry, at which a file without it is used)
        "torques_at": TORQUES_AT_CALIBRATED_GEOMETRY}
    if identified_with is not None and payload_sessions:
        # each pose's own payload (kg, centre of mass m, poses; since 0.2.25)
        identified_with["payload_sessions"] = [
            {"payload_mass_kg": m, "payload_com_tip_mm": [v * MM_PER_M for v in com],
             "poses": n} for m, com, n in payload_sessions]
    if identified_with is not None and setup is not None and \
            setup.gravity_direction_measurement is not None:
        # as stated (a levelled tracker's); gravity_direction_base is where the calibration
        # placed the measurement frame (what the compliances are used under)
        identified_with["gravity_direction_measurement"] = list(
            setup.gravity_direction_measurement)
        # what placed the measurement frame (None: data in the robot's frame, as stated)
        identified_with["gravity_placed_by"] = setup.gravity_placed_by
    document = {"model": COMPLIANCE_MODEL, "joints": joints, "identified_with": identified_with}
    inertials = [(i, p) for i, p in enumerate(table) if p.is_link_inertial]
    if inertials:  # two or more payloads fitted (since 0.2.25)
        document["model"] = COMPLIANCE_MODEL + LINK_INERTIAL_MODEL
        document["link_inertials"] = [
            {"name": p.name, "joint": chain.joint_names[k // 4], "unit": p.unit.file_unit,
             "nominal": float(p.to_file_unit(p.nominal)),
             "value": float(p.to_file_unit(float(values[i])))}
            | ({} if status is None else {"status": status[i]})
            for k, (i, p) in enumerate(inertials)]
    return document


JOINT_GAIN_MODEL = ("joint i moves (1 + gain_i) q_i where the controller commands q_i (its "
                    "scale error: a gear ratio, an encoder's counts, a screw's pitch); the "
                    "kinematics and the compliances' torques take the moved joint")


def joint_gain_document(table: ParameterTable, values: np.ndarray, chain: KinematicChain,
                        status: list[str] | None = None) -> dict | None:
    """The ``joint_gains`` block of parameters.json/.yaml (since 0.2.26; None when ``table``
    has no joint gains): per joint its gain in ppm (and status)."""
    rows = [(i, p) for i, p in enumerate(table) if p.is_joint_gain]
    if not rows:
        return None
    return {"model": JOINT_GAIN_MODEL, "unit": "ppm", "joints": [
        {"name": p.name, "joint": chain.joint_names[k], "value": float(p.to_file_unit(
            float(values[i])))} | ({} if status is None else {"status": status[i]})
        for k, (i, p) in enumerate(rows)]}


def _constant(transform: pin.SE3) -> dict:
    return {"xyz_mm": [m_to_mm(float(v)) for v in transform.translation],
            "rpy_rad": [float(v) for v in pin.rpy.matrixToRpy(transform.rotation)]}


def parameter_document(robot_name: str, chain: KinematicChain, table: ParameterTable,
                       values: np.ndarray, model: str,
                       compliance_setup: ComplianceSetup | None = None,
                       status: list[str] | None = None, base_identified: bool = True,
                       tip_orientation_std_rad: float | None = None,
                       calibration_loads: dict[int, tuple[float, float]] | None = None,
                       joint_range: JointRange | None = None,
                       covariance: ParameterCovariance | None = None,
                       registered: bool = False,
                       unexplained_position_rms_m: float | None = None,
                       tip_orientation_turns: dict[str, float] | None = None,
                       model_error: tuple[float, bool] | None = None,
                       payload_sessions: tuple = ()) -> dict:
    """The document of parameters.json/.yaml; with compliances in ``table``, a
    ``compliance`` block (``compliance_document``) with the payload and gravity of
    ``compliance_setup`` (the set-up they were identified with) and ``status`` per table
    parameter if given. ``base_frame`` says what base_* are: ``identified``, the measurement
    frame the fit found; ``given`` (a known base, a registration), joint 1's place on the
    robot's base link (:func:`calibkit.export.calibrated_urdf.calibrated_urdf`).
    ``tip_orientation_std_rad``: position data's standard error of the calibrated tip
    frame's orientation (RMS over the poses; None for pose data), as
    ``tip_orientation_std_mrad``; ``tip_orientation_turns``: position data's parameters not
    identified that turn the calibrated tip frame ({name: rad per rad or per m}; None for
    pose data), as ``tip_orientation_not_fixed_by`` (mrad per mrad or mm, the same numbers);
    ``model_error``: the fit's training position RMS over what its sigmas predict, and
    whether they were stated (``ModelErrorIndicator.ratio``, ``sigmas_stated``), as
    ``model_error`` (``ratio``, ``sigmas_stated``; null if None): what ``fk`` and
    ``correct`` judge the calibration's unexplained error by;
    ``calibration_loads`` as :func:`compliance_document`'s;
    ``joint_range``: the joints' ranges over the identification poses, as each joint's
    ``identified_range`` (rad, mm); ``covariance``: the identified parameters' covariance
    (:func:`covariance_document`), null if None; ``registered``: the data were registered
    (``registration``): a ``registration`` block with the frame's covariance (mm, mrad;
    ``covariance.registration``, null where not known), else ``registration`` null."""
    groups: dict[str, dict[str, float]] = {}
    for parameter, value in zip(table, values):
        if parameter.is_compliance or parameter.is_link_inertial or parameter.is_joint_gain:
            continue
        groups.setdefault(parameter.link, {})[parameter.link_key] = float(m_to_mm(value)) \
            if parameter.is_length else float(value)
    constants = [e for e in chain.segments[0] if not isinstance(e, int)]
    ranges = None if joint_range is None else joint_range.record(chain.joint_types)
    tool_constants = [e for e in chain.segments[-1] if not isinstance(e, int)]
    return {
        "robot": robot_name, "model": model,
        "units": {"length": "mm", "angle": "rad"},
        "convention": "modified DH (Khalil-Dombre): i-1_T_i = [Rot(y, beta)] Rot(x, alpha) "
                      f"Trans(x, a) {_shift_text(table)}Rot(z, theta + q) Trans(z, d); "
                      "base = base_fixed Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz) "
                      "Rot(z,theta0) Trans(z,d0); "
                      "tool = link L then Trans(x,y,z) Rot(x,rx) Rot(y,ry) Rot(z,rz) tool_fixed",
        "joints": [{"name": n, "type": t.value} | ({} if ranges is None else {
            "identified_range": ranges[k]}) for k, (n, t) in enumerate(zip(
                chain.joint_names, chain.joint_types))],
        "base_frame": "identified" if base_identified else "given",
        "tip_orientation_std_mrad": None if tip_orientation_std_rad is None
        else 1e3 * float(tip_orientation_std_rad),
        "tip_orientation_not_fixed_by": None if tip_orientation_turns is None
        else {name: float(turn) for name, turn in tip_orientation_turns.items()},
        "unexplained_position_rms_mm": None if unexplained_position_rms_m is None
        else m_to_mm(float(unexplained_position_rms_m)),
        "model_error": None if model_error is None
        else {"ratio": float(model_error[0]), "sigmas_stated": bool(model_error[1])},
        "base_fixed": _constant(constants[0]) if constants else None,
        "tool_fixed": _constant(tool_constants[-1]) if tool_constants else None,
        "links": groups,
        "compliance": compliance_document(table, values, chain, compliance_setup, status,
                                          calibration_loads, payload_sessions),
        "joint_gains": joint_gain_document(table, values, chain, status),
        "covariance": None if covariance is None else covariance_document(table, covariance),
        "registration": {COVARIANCE_KEY: None if covariance is None
                         or covariance.registration is None
                         else covariance_block(covariance.registration)} if registered else None,
    }


def _shift_text(table: ParameterTable) -> str:
    """The convention's y shift, written only for a chain that has one (a link coaxial with
    the one before it: b, the shift along y_(i-1))."""
    has_shift = any(p.name == f"b{p.link}" for p in table)
    return "[Trans(y, b), links coaxial with the previous] " if has_shift else ""


def covariance_document(table: ParameterTable, covariance: ParameterCovariance) -> dict:
    """parameters.json's ``covariance``: the identified parameters (names of ``table``),
    their standard errors in parameters.csv's ``std_error`` units (um, mrad, urad/Nm, um/N;
    named per parameter), their correlation matrix, and the largest standard error of the
    calibrated tool point's position over the identification poses (mm); for marker data,
    ``markers``: their numbers, identified offsets in the tip frame (mm) and the largest RMS
    standard error of their positions over the identification poses (mm); the measurement
    noise there (mm, ``noise_m``)."""
    parameters = [table[table.index(name)] for name in covariance.names]
    largest = covariance.identification_std_max_m
    markers = covariance.markers
    return {"parameters": list(covariance.names),
            "std_error_unit": [p.unit.deviation_unit for p in parameters],
            "std_error": [float(v * p.unit.deviation_scale)
                          for v, p in zip(covariance.std_error, parameters)],
            "correlation": [[float(v) for v in row] for row in covariance.correlation],
            "identification_tool_std_max_mm": None if largest is None else m_to_mm(largest),
            "identification_noise_mm": None if covariance.noise_m is None
            else m_to_mm(covariance.noise_m),
            "markers": None if markers is None else {
                "ids": list(markers.marker_ids),
                "offsets_mm": [[m_to_mm(float(v)) for v in row] for row in markers.offsets_m],
                "identification_std_max_mm": m_to_mm(markers.identification_std_max_m)}}


def parameters_json(document: dict) -> str:
    """parameters.json: the document as strict JSON."""
    return json_text(document)


def parameters_yaml(document: dict) -> str:
    """parameters.yaml: the document as YAML, keys in their order, a list of plain values
    (a matrix's row, a joint's range) on a line (wrapped), as parameters.json has it."""
    return yaml_text(document)
