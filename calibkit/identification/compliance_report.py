"""What an identified joint compliance means (issue #12): per compliance its value and
standard error, the stiffness 1/c where it means something, the deflection c tau it implies
over the identification poses, whether only the product c x payload mass is determined, and
warnings for values that are not physical; the source of the torques.

- A stiffness is given only for a compliance that is identified, significantly positive
  (above two standard errors) and not payload-dominated with an imprecise payload mass; its
  uncertainty is first order, std(1/c) = std(c) / c^2.
- ``payload_torque_share`` (``GravityTorques.payload_torque_share`` over the identification
  poses) at or above :data:`PAYLOAD_DOMINATES_SHARE`: an error in the stated payload mass
  moves the fitted c by nearly the same factor, so unless the mass is known precisely only
  c x mass is reported.
- Warnings: negative beyond two standard errors, or a deflection beyond
  :data:`DEFLECTION_WARN_RAD` (:data:`DEFLECTION_WARN_M` for a prismatic joint) anywhere in
  the data: such a fit absorbs some other error and is no joint's compliance.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.identification.problem import CalibrationProblem
from calibkit.units import (
    MM_PER_M,
    MRAD_PER_RAD,
    STIFFNESS_REPORT_SCALE,
    compliance_file_unit,
    compliance_to_file_unit,
)

PAYLOAD_DOMINATES_SHARE = 0.8
DEFLECTION_WARN_RAD = 0.020  # "tens of mrad" is no joint compliance
DEFLECTION_WARN_M = 0.010
NEGATIVE_SIGMAS = 2.0
# an estimate within this many standard errors of 0 is not determined by the data: a large
# deflection it implies is its uncertainty, not the joint's
UNDETERMINED_SIGMAS = 2.0

TORQUE_SOURCES = {
    (True, True): "URDF inertials + payload",
    (True, False): "URDF inertials (no payload given)",
    (False, True): "payload only (the URDF has no inertials)",
    (False, False): "none (the URDF has no inertials and no payload is given: no joint "
                    "carries a gravity torque)",
}


# the torques of a fit whose poses state their payloads (two or more: the links' gravity
# parameters fitted)
PER_POSE_TORQUE_SOURCE = ("the links' gravity parameters fitted with the compliances (from the "
                          "URDF's inertials) + each pose's payload")


def torque_source(gravity: GravityTorques) -> str:
    """Where the gravity torques come from, in words for the summary."""
    return TORQUE_SOURCES[(gravity.has_link_inertials, gravity.setup.has_payload)]


@dataclass(frozen=True)
class ComplianceEstimate:
    """One compliance after identification, SI inside (rad/Nm or m/N, rad or m, Nm or N).

    ``status``: I identified, N not identifiable, - not in the model; ``std_error`` NaN
    unless identified; ``deflection_min``/``_max``: c tau over the identification poses;
    ``payload_share`` NaN where the joint carries no torque.
    """

    name: str
    joint_name: str
    revolute: bool
    status: str
    value: float
    std_error: float
    deflection_min: float
    deflection_max: float
    torque_rms: float
    payload_share: float
    payload_mass_kg: float
    product_only: bool  # only c x payload mass is determined
    warnings: tuple[str, ...]

    @property
    def significant(self) -> bool:
        """Identified and positive beyond :data:`NEGATIVE_SIGMAS` standard errors."""
        return self.status == "I" and bool(self.value > NEGATIVE_SIGMAS * self.std_error)

    @property
    def stiffness(self) -> float | None:
        """1/c (Nm/rad or N/m) where meaningful (module docstring), else None."""
        if not self.significant or self.product_only:
            return None
        return 1.0 / self.value

    @property
    def stiffness_std_error(self) -> float | None:
        """Standard error of the stiffness 1/c (first order, std/c^2), when the stiffness means
        something."""
        if self.stiffness is None:
            return None
        return self.std_error / self.value ** 2

    def summary(self) -> dict:
        """JSON-ready entry in file units (urad/Nm or um/N; mrad or mm; kNm/rad or kN/mm),
        no NaN (None instead)."""
        unit = compliance_file_unit(self.revolute)
        scale = compliance_to_file_unit(1.0, self.revolute)
        deflection_scale, deflection_unit = (MRAD_PER_RAD, "mrad") if self.revolute else \
            (MM_PER_M, "mm")
        entry: dict = {
            "name": self.name, "joint": self.joint_name, "status": self.status,
            "unit": unit, "value": _finite(self.value * scale),
            "std_error": _finite(self.std_error * scale),
            "deflection_unit": deflection_unit,
            "deflection_min": _finite(self.deflection_min * deflection_scale),
            "deflection_max": _finite(self.deflection_max * deflection_scale),
            "torque_rms": _finite(self.torque_rms),
            "torque_unit": "Nm" if self.revolute else "N",
            "payload_torque_share": _finite(self.payload_share),
            "identifiable_as": "c*m" if self.product_only else "c",
        }
        stiffness, stiffness_std = self.stiffness, self.stiffness_std_error
        entry["stiffness_unit"] = "kNm/rad" if self.revolute else "N/mm"
        stiffness_scale = STIFFNESS_REPORT_SCALE
        entry["stiffness"] = None if stiffness is None else stiffness * stiffness_scale
        entry["stiffness_std_error"] = None if stiffness_std is None else \
            stiffness_std * stiffness_scale
        if self.product_only:
            entry["c_times_payload_mass"] = _finite(self.value * scale * self.payload_mass_kg)
            entry["c_times_payload_mass_unit"] = f"{unit} kg"
        entry["warnings"] = list(self.warnings)
        return entry


# what a compliance's standard error holds, and what it does not: the torque model's error
# (a reviewer's IRB 6600: c3 6 standard errors off its truth when the torques were the
# nominal geometry's, 0.27 % off the true robot's; since 0.2.19 the calibrated geometry's)
STD_ERROR_COVERS = (
    "the measurement noise only: the torques are those of the URDF's inertials at the "
    "calibrated geometry and of the stated payload, and a relative error in a joint's "
    "torque goes into its c as it is (a link 10 % heavier than the URDF says: c 10 % high, "
    "and the stiffness 10 % low); the deflections the calibration predicts stay right where "
    "that error is the same over the poses. Not covered either: ")
# what else the standard errors leave out, by the frame gravity was stated in
NOT_COVERED = {
    False: "the mount's tilt against the gravity stated, an error of the payload's centre of "
           "mass, and with the base identified joint 1's tilt, which the measurement frame "
           "takes (gravity stated in a levelled tracker's frame, `gravity` level, puts both "
           "tilts under it)",
    True: "an error of the payload's centre of mass (gravity was stated in the measurement "
          "frame and turned into the base frame by the {placed_by}: the mount's tilt, and with "
          "the base identified joint 1's, are under it)"}


@dataclass(frozen=True)
class LinkInertialEstimate:
    """One of a chain body's gravity parameters after identification: its mass (kg) or a
    first moment m c (kg m, in its joint's frame), the URDF's value ``nominal``."""

    name: str
    joint: str
    status: str
    nominal: float
    value: float
    std_error: float
    is_mass: bool

    def summary(self) -> dict:
        """One entry of the compliance block's ``link_inertials`` (kg; kg mm)."""
        scale = 1.0 if self.is_mass else MM_PER_M
        return {"name": self.name, "joint": self.joint, "status": self.status,
                "unit": "kg" if self.is_mass else "kg mm", "nominal": self.nominal * scale,
                "value": self.value * scale, "std_error": _finite(self.std_error * scale)}


# what the links' gravity parameters mean, in summary.json
LINK_INERTIAL_NOTE = (
    "poses measured with two or more payloads: each chain body's mass and first moment m c "
    "(the links joint k moves up to the next joint, in joint k's frame) are fitted with the "
    "compliances (those the deflections identify; the others keep the URDF's, N), so that a "
    "URDF whose link masses or centres of mass are off (a vendor's or CAD model's) does not "
    "bias the compliances, and the deflection at another payload is predicted from its "
    "stated mass; like the geometric base parameters, an identified value stands for the "
    "combination of those not identifiable it takes in")


@dataclass(frozen=True)
class ComplianceFit:
    """Every compliance of an identification and where its torques came from."""

    estimates: tuple[ComplianceEstimate, ...]
    torque_source: str
    payload_mass_kg: float
    payload_com_tip_m: tuple[float, float, float]
    gravity_direction_base: tuple[float, float, float]
    form: str
    payload_mass_known: bool
    massless_joints: tuple[str, ...] = ()  # whose links the URDF gives no mass
    # identifiable compliances asked for that a parameter selection (PRESS) left out
    left_out: tuple[str, ...] = ()
    # what turned a gravity stated in the measurement frame (a levelled tracker's) into
    # gravity_direction_base: the registration or the identified base (None: neither)
    gravity_placed_by: str | None = None
    # the data's payloads where each pose states its own (kg, centre of mass m, poses), and
    # the links' gravity parameters fitted with two or more of them (since 0.2.25)
    payload_sessions: tuple[tuple[float, tuple[float, float, float], int], ...] = ()
    link_inertials: tuple[LinkInertialEstimate, ...] = ()

    @property
    def warnings(self) -> list[str]:
        """Every compliance's warnings (non-physical values or deflections), after one saying
        that none of the compliances asked for is in the fit (the fit is then geometric):
        those the data cannot identify, and those a parameter selection left out."""
        return [*self._geometric_fit_warning(), *(w for e in self.estimates
                                                 for w in e.warnings)]

    def _geometric_fit_warning(self) -> list[str]:
        if any(e.status == "I" for e in self.estimates):
            return []
        unseen = [e.name for e in self.estimates if e.status == "N"]
        parts = []
        if unseen:
            named = ", ".join(unseen)
            parts.append(
                (f"{named} cannot be identified" if self.left_out else
                 f"none of the compliances asked for ({named}) can be identified") +
                ": their joints carry no gravity torque, or too little, over these poses "
                "(joint 1 of a floor or ceiling mount; a joint whose payload sits on its axis)")
        if self.left_out:
            parts.append(f"the parameter selection (PRESS) left out {', '.join(self.left_out)}"
                         ", which did not lower the predicted error")
        return [f"{'; '.join(parts)}; the fit is geometric"] if parts else []

    def summary(self) -> dict:
        """The ``compliance`` block of summary.json."""
        notes = []
        if any(e.product_only for e in self.estimates):
            names = ", ".join(e.name for e in self.estimates if e.product_only)
            notes.append(f"{names}: the payload carries most of the torque (share >= "
                         f"{PAYLOAD_DOMINATES_SHARE}); unless its mass is known precisely "
                         "only c x mass is identified, so no stiffness is given")
        if self.torque_source.startswith("payload only"):
            notes.append("the URDF has no link inertials: the torques are the payload's "
                         "alone, and every compliance is identified only as c x mass")
        elif self.massless_joints:
            notes.append(f"the URDF gives no mass to the links that joint(s) "
                         f"{', '.join(self.massless_joints)} carry (up to the next joint): "
                         "the torques leave them out; give them inertials if they weigh")
        extra: dict = {}
        if self.payload_sessions:
            extra["payload_sessions"] = [
                {"mass_kg": m, "com_tip_mm": [v * MM_PER_M for v in com], "poses": n}
                for m, com, n in self.payload_sessions]
        if self.link_inertials:
            extra["link_inertials"] = [w.summary() for w in self.link_inertials]
            notes.append(LINK_INERTIAL_NOTE)
        payload = {"mass_kg": self.payload_mass_kg,
                   "com_tip_mm": [v * MM_PER_M for v in self.payload_com_tip_m],
                   "mass_known_precisely": self.payload_mass_known}
        if self.payload_sessions:  # each pose's own (payload_sessions): no one payload
            payload.update(mass_kg=None, com_tip_mm=None, per_pose=True)
        return {
            **extra,
            "torque_source": self.torque_source,
            "torques_from": "the URDF's inertials at the calibrated geometry and the stated "
                            "payload",
            "std_error_covers": STD_ERROR_COVERS + NOT_COVERED[
                self.gravity_placed_by is not None].format(placed_by=self.gravity_placed_by),
            "payload": payload,
            "gravity_direction_base": list(self.gravity_direction_base),
            "deflection_form": self.form,
            "parameters": [e.summary() for e in self.estimates],
            "notes": notes,
            "warnings": self.warnings,
        }


def compliance_fit(problem: CalibrationProblem, estimate: np.ndarray, std_error: np.ndarray,
                   status: list[str], payload_mass_known: bool) -> ComplianceFit | None:
    """The :class:`ComplianceFit` of an identification on ``problem`` (None without
    compliance parameters); ``std_error`` and ``status`` per table parameter."""
    space = problem.space
    gravity = space.gravity
    if gravity is None:
        return None
    joints = problem.measurements.joints
    deflection = problem.deflection(estimate)
    if deflection is None:
        return None
    moved = deflection.deflection
    share = problem.torque_model(estimate).payload_torque_share(joints)
    rms = problem.torque_rms()
    setup = gravity.setup
    estimates = []
    for j, index in enumerate(space.compliance_indices):
        parameter = space.table[int(index)]
        revolute = bool(gravity.joints.revolute[j])
        value, std = float(estimate[index]), float(std_error[index])
        product_only = bool(status[index] == "I" and setup.has_payload
                            and not payload_mass_known and np.isfinite(share[j])
                            and share[j] >= PAYLOAD_DOMINATES_SHARE)
        low, high = float(moved[:, j].min()), float(moved[:, j].max())
        estimates.append(ComplianceEstimate(
            parameter.name, gravity.joints.names[j], revolute, status[index], value, std,
            low, high, float(rms[j]), float(share[j]), setup.payload_mass_kg, product_only,
            _warnings(parameter.name, j, revolute, status[index], value, std, low, high)))
    if _flipped_gravity_likely(estimates, setup.gravity_direction_base,
                               setup.gravity_placed_by):
        estimates = [replace(e, warnings=tuple(
            w + CEILING_HINT if w.startswith(f"{e.name} = ") and "is negative beyond" in w
            else w for w in e.warnings)) for e in estimates]
    payloads = problem.measurements.payloads
    sessions: tuple = ()
    if payloads is not None:
        distinct, index = payloads.sessions()
        sessions = tuple((m, com, int(np.sum(index == k)))
                         for k, (m, com) in enumerate(distinct))
    weights = tuple(LinkInertialEstimate(
        space.table[int(i)].name, gravity.joints.names[k // 4], status[i],
        space.table[int(i)].nominal, float(estimate[i]), float(std_error[i]), k % 4 == 0)
        for k, i in enumerate(space.link_inertial_indices))
    source = torque_source(gravity) if not sessions else PER_POSE_TORQUE_SOURCE
    return ComplianceFit(tuple(estimates), source, setup.payload_mass_kg,
                         setup.payload_com_tip_m, setup.gravity_direction_base,
                         setup.form.value, payload_mass_known, gravity.massless_joints,
                         gravity_placed_by=setup.gravity_placed_by,
                         payload_sessions=sessions, link_inertials=weights)


# added to the negative-compliance warnings when every identified compliance is negative
# beyond NEGATIVE_SIGMAS under the default floor gravity: the fit with gravity's sign flipped
# gives exactly the negated compliances (the torques flip, c tau stays), so a ceiling robot
# calibrated as a floor one shows this (review r224 L2; since 0.2.24)
CEILING_HINT = "; every compliance is negative: is the robot ceiling-mounted? --gravity ceiling"


def _flipped_gravity_likely(estimates: list[ComplianceEstimate], down_base,
                            placed_by: str | None) -> bool:
    """Whether every identified compliance is negative beyond NEGATIVE_SIGMAS and gravity
    is the floor mount's (0, 0, -1) in the base frame, not placed from a levelled tracker."""
    identified = [e for e in estimates if e.status == "I"]
    floor = np.allclose(np.asarray(down_base, dtype=float), (0.0, 0.0, -1.0), rtol=0.0,
                        atol=1e-12)
    return bool(identified) and floor and placed_by is None and all(
        e.value < -NEGATIVE_SIGMAS * e.std_error for e in identified)


def _warnings(name: str, joint: int, revolute: bool, status: str, value: float, std: float,
              low: float, high: float) -> tuple[str, ...]:
    if status != "I":
        return ()
    out = []
    unit, scale = compliance_file_unit(revolute), compliance_to_file_unit(1.0, revolute)
    if value < -NEGATIVE_SIGMAS * std:
        out.append(f"{name} = {value * scale:.4g} {unit} is negative beyond "
                   f"{NEGATIVE_SIGMAS:g} standard errors ({std * scale:.3g}): no physical "
                   "compliance; the fit absorbs another error (unmodelled, or wrong torques: "
                   "payload, inertials, gravity direction)")
    largest = max(abs(low), abs(high))
    limit = DEFLECTION_WARN_RAD if revolute else DEFLECTION_WARN_M
    if largest > limit:
        factor = MRAD_PER_RAD if revolute else MM_PER_M  # the same factor, two units
        shown = f"{largest * factor:.3g} {'mrad' if revolute else 'mm'}"
        bound = f"{limit * factor:g} {'mrad' if revolute else 'mm'}"
        undetermined = abs(value) < UNDETERMINED_SIGMAS * std
        why = (f"{name} = {value * scale:.4g} +- {std * scale:.3g} {unit} is not determined by "
               "these data (poses that load the joint more would determine it, or fix it)"
               if undetermined else "not a physical joint compliance")
        out.append(f"{name} deflects joint {joint + 1} by up to {shown} over the data (more "
                   f"than {bound}): {why}")
    return tuple(out)


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None
