"""The companion of ``calibrated.urdf`` for a compliance calibration: URDF has no joint
compliance, so the values, their uncertainty and the payload and gravity they hold for go in
``calibrated.compliance.yaml`` beside it (:data:`COMPANION_NAME`), and with them the joint
gains of a calibration that identified both (since 0.2.26: URDF cannot scale a joint)."""

from __future__ import annotations

from calibkit import __version__
from calibkit.identification.identify import IdentificationResult
from calibkit.io.parameter_export import (
    COMPLIANCE_MODEL,
    JOINT_GAIN_MODEL,
    LINK_INERTIAL_MODEL,
)
from calibkit.io.yaml_text import yaml_text
from calibkit.units import PPM_PER_UNIT, m_to_mm

COMPANION_NAME = "calibrated.compliance.yaml"


def compliance_companion(result: IdentificationResult,
                         urdf_name: str = "calibrated.urdf") -> str | None:
    """YAML text of the compliances of ``result`` for the URDF ``urdf_name`` (whose joint
    names it uses), or None when ``result`` has no compliance parameters."""
    fit = result.compliance
    gravity = result.space.gravity
    if fit is None or gravity is None:
        return None
    space = result.space
    chain = space.chain
    joints = []
    for estimate in fit.estimates:
        entry = estimate.summary()
        joints.append({
            "joint": estimate.joint_name, "parameter": estimate.name,
            "type": "revolute" if estimate.revolute else "prismatic",
            "compliance": entry["value"], "std_error": entry["std_error"],
            "unit": entry["unit"], "status": estimate.status,
            "stiffness": entry["stiffness"], "stiffness_std_error": entry["stiffness_std_error"],
            "stiffness_unit": entry["stiffness_unit"],
            "identifiable_as": entry["identifiable_as"],
            "deflection_range_over_identification_poses": [entry["deflection_min"],
                                                           entry["deflection_max"]],
            "deflection_unit": entry["deflection_unit"],
        })
    document = {
        "generated_by": f"calibkit {__version__}",
        "urdf": urdf_name,
        "model": COMPLIANCE_MODEL,
        "torque_source": fit.torque_source,
        "torques_from": f"the link inertials of {urdf_name} (the URDF's, at the calibrated "
                        "geometry) and the payload below; gravity 9.80665 m/s^2",
        "identified_with": {  # each pose's own payload (payload_sessions): no one payload
            "payload_mass_kg": None if fit.payload_sessions else fit.payload_mass_kg,
            "payload_com_tip_mm": None if fit.payload_sessions
            else [m_to_mm(v) for v in fit.payload_com_tip_m],
            "tip_frame": chain.tip_name,
            "gravity_direction_base": list(fit.gravity_direction_base),
            "base_frame": chain.base_name,
            "deflection_form": fit.form,
        },
        "use": "a different payload at use changes tau, not c: give the payload at use to "
               "fk / ik / correct",
        "joints": joints,
        "warnings": fit.warnings,
    }
    if space.joint_gains:  # since 0.2.26: URDF cannot scale a joint either
        document["joint_gains"] = {
            "model": JOINT_GAIN_MODEL, "unit": "ppm",
            "joints": [{"joint": name, "parameter": f"gain{k}",
                        "gain": float(v) * PPM_PER_UNIT}
                       for k, (name, v) in enumerate(
                           zip(chain.joint_names, space.gain_values(result.estimate)), 1)]}
    if fit.link_inertials:  # two or more payloads fitted (since 0.2.25)
        document["model"] = COMPLIANCE_MODEL + LINK_INERTIAL_MODEL
        document["link_inertials"] = [
            {"joint": w.joint, **w.summary()} for w in fit.link_inertials]
        document["torques_from"] = (
            f"the link inertials of {urdf_name} (at the calibrated geometry) with the masses "
            "and first moments of link_inertials, and the payload at use; gravity 9.80665 m/s^2")
        document["payload_sessions"] = [
            {"payload_mass_kg": m, "payload_com_tip_mm": [m_to_mm(v) for v in com],
             "poses": n} for m, com, n in fit.payload_sessions]
    header = (f"# Joint compliances of {urdf_name} (URDF has no joint compliance); "
              "written by calibkit\n")
    return header + yaml_text(document)
