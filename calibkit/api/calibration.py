"""Calibration from Python: ``identify`` (all poses) and ``calibrate`` (select, identify,
validate on the rest) return a :class:`Calibration`, which gives the calibrated model, its
accuracy on any data, its URDF and the files of ``calibkit identify`` / ``calibrate``.

SI units throughout (m, rad). The measurement frame is the frame of the data: with
``registration`` (``robot_T_measurement``: a :class:`Registration`, e.g. from
:func:`load_registration`, whose covariance the predicted standard errors carry, or a plain
SE3) the data are first expressed in the robot frame; with ``base_known`` they already are;
otherwise the base frame is identified (the six ``base_*`` parameters, started from a
closed-form guess), and the calibrated model's poses (``model``, ``forward_kinematics`` and
``inverse_kinematics`` with its values, ``correct``) are in the measurement frame, not the
robot's (:attr:`Calibration.base_identified`, :attr:`Calibration.base_T_reference`).
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.api.argument_checks import (
    compliance_argument,
    input_files,
    joints_argument,
    joints_within_limits,
    measurements_argument,
    measurements_within_limits,
    progress_argument,
    refuse_copied_markers,
    robot_argument,
    validation_payload_argument,
)
from calibkit.api.calibration_files import (
    calibration_files,
    calibration_summary,
    save_calibration,
)
from calibkit.api.compliant_values import remember_compliant_values, remember_gained_values
from calibkit.arguments import described, flag, instance, integer, point, rigid_pose
from calibkit.dynamics.joint_compliance import ROUNDING_LOAD, JointCompliance
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitError, CalibkitWarning, InputError, InvalidOption, choice
from calibkit.export.calibrated_urdf import (
    CalibratedUrdf,
    base_T_measurement,
    calibrated_urdf,
    check_urdf_writable,
    joint_gain_note,
)
from calibkit.identification.accuracy import rms_report
from calibkit.identification.adequacy import CompleteModelCheck, complete_model_check
from calibkit.identification.extrapolation import (
    Extrapolation,
    extrapolation,
    marker_position_std_m,
    position_noise_m,
    predicted_position_std_m,
    tool_position_std_m,
)
from calibkit.identification.gravity_tilt import GravityTiltCheck, gravity_tilt_check
from calibkit.identification.held_markers import HeldMarker, held_markers, held_markers_warning
from calibkit.identification.identify import (
    REPEATED_JOINTS_TOLERANCE,
    IdentificationResult,
    IdentifyOptions,
    ModelErrorIndicator,
)
from calibkit.identification.identify import identify as identify_model
from calibkit.identification.problem import COMPLIANCE_LINK, CalibrationProblem, ParameterSpace
from calibkit.identification.tip_orientation import (
    tip_orientation_std_rad,
    tip_orientation_warning,
    unidentified_turns,
)
from calibkit.identification.validation_outliers import (
    ValidationOutliers,
    validation_outliers,
)
from calibkit.io.parameters_csv import is_arm_link
from calibkit.io.parameters_record import gravity_change_deg
from calibkit.kinematics.compliant import CalibratedModel, calibrated_model
from calibkit.measurements import (
    MeasurementKind,
    MeasurementSet,
    geometry_only,
    lines_left_out_warning,
)
from calibkit.model.base_fold import (
    BASE_NAMES,
    TOOL_NAMES,
    base_fixed_of,
    fold_base,
    fold_base_jacobian,
    tool_fixed_of,
    tool_transform,
)
from calibkit.model.joint_range import JointRange, extrapolation_message
from calibkit.model.parameter_covariance import MarkerPoints, ParameterCovariance
from calibkit.model.parameters import Quantity
from calibkit.registration import Registration, point_variance_m2
from calibkit.robots.registry import Robot
from calibkit.selection.select import SelectionSettings
from calibkit.units import m_to_mm, mm_to_m
from calibkit.workflows.calibrate import (
    CalibrationRun,
    ParameterSelection,
    implausible_fit,
    validation_set,
)
from calibkit.workflows.calibrate import calibrate as calibrate_workflow
from calibkit.workflows.prepare import check_length_scale, in_robot_frame

Progress = Callable[[int], None]


def registration_transform(registration: object) -> pin.SE3 | None:
    """``registration`` as ``robot_T_measurement``: None, a pinocchio SE3, or a
    :class:`Registration` (``register``'s result: its ``robot_T_tracker``)."""
    if registration is None:
        return registration
    # a copy: the caller's own SE3, changed after, had changed the calibration's RMS
    if isinstance(registration, pin.SE3):
        return pin.SE3(rigid_pose("registration", registration, "robot_T_measurement (m)"))
    if isinstance(registration, Registration):
        return pin.SE3(rigid_pose("registration", registration.robot_T_tracker,
                                  "a Registration whose robot_T_tracker (m)"))
    raise InvalidOption("registration", registration, "None, a pinocchio SE3 "
                        "(robot_T_measurement, m) or a Registration (from register)",
                        shown=described(registration))


def registration_covariance_of(registration: object) -> np.ndarray | None:
    """The 6x6 covariance (m, rad) of a :class:`Registration` (its ``covariance``); None
    for None, a plain SE3 (no covariance) or a Registration without one."""
    return registration.covariance if isinstance(registration, Registration) else None


def measurement_frame(registration: pin.SE3 | None, base_known: bool,
                      options: IdentifyOptions | None = None) -> pin.SE3 | None:
    """``robot_T_measurement`` for the workflows: the registration, the identity when the
    base is known, None when the base is to be identified. An ``options.identify_base``
    that contradicts this is refused: True with a given base (the run would silently not
    identify it), False without one (it would silently be identified)."""
    base_known = flag("base_known", base_known)
    if registration is not None and base_known:
        raise InputError("`registration` and `base_known` both say where the base is; give "
                         "one of them")
    if options is not None and options.identify_base and (registration is not None
                                                          or base_known):
        given = "`registration`" if registration is not None else "`base_known`"
        raise InvalidOption("identify_base", True,
                            f"False or None (the default) here: {given} gives the base, so it "
                            "is not "
                            "identified; leave it out to identify the base")
    if options is not None and options.identify_base is False and registration is None \
            and not base_known:
        raise InvalidOption("identify_base", False,
                            "True or None (the default) here: without `registration` or "
                            "`base_known` the base is identified; give base_known=True if "
                            "the measurements are in the robot frame")
    if registration is not None:
        return registration
    return pin.SE3.Identity() if base_known else None


# a fold coefficient below this feeds nothing measurable into the folded parameter (a
# tool_fixed's round-off, 1e-12, mixing marker axes)
FOLD_NEGLIGIBLE = 1e-9
# lines a warning names before '(and k more)'
MAX_NAMED_ROWS = 10
# the validation RMS after a fit counts as worse than its start's (the nominal robot, or the
# registration only) where it exceeds what a start that was the truth gives: the start's
# RMS with, in the square, the fit's own estimate error at the held-out poses (the mean of
# their predicted variances: a fit of pure noise adds that much), times 1 + the larger of
# this share and two relative standard errors of an RMS over m coordinate errors,
# 2 / sqrt(2 m) (each RMS over the held-out poses scatters by 1 / sqrt(2 m); less in their
# difference, as the poses and their noise are shared). A nominal IRB 6600 fitted with 26
# parameters on 20 noisy poses validates 25 % above the nominal robot, its truth: noise,
# not a worse robot. The share (5 %: a calibration not worth a word worse) takes over past
# about 270 points (the TIAGo's 62 allow 10 %)
VALIDATION_WORSE_SHARE = 0.05
# PRESS keeping more than one parameter per this many equations judged them by a
# leave-one-pose-out over too few poses: on 10 and 15 TIAGo postures (17 of 30, 22 of 45) it
# validated worse than the registration alone, on 6 UR5 poses with 3 markers (21 of 54) 13
# times worse than the complete model; on 37 and 50 postures it kept 18-26 of 111-150
PRESS_EQUATIONS_PER_PARAMETER = 3
# a marker seen in fewer identification poses has its three offsets fitted through so few
# points (one pose: exactly, 3.7e-13 mm on the TIAGo, 4.7 mm held out) that its training RMS
# says little
MIN_POSES_PER_MARKER = 3
# A link length of the arm (links 1..N) identified farther than this from the URDF's, and
# by more than FAR_FROM_URDF_SIGMAS standard errors, is no calibration of that robot's
# millimetres: a UR5's data fitted as a UR10 moved a3 by 189 mm at 65,000 standard errors
# (exit 0). The real TIAGo's fits move a length 15 mm at most (d6 14.5 mm at 13 standard
# errors).
FAR_FROM_URDF_M = 0.05
FAR_FROM_URDF_SIGMAS = 10.0
# ... and an angle (a joint zero, a twist) farther than this (14 degrees); the TIAGo's
# theta6 comes out up to 0.10 rad off (PRESS with compliances, 11 standard errors)
FAR_FROM_URDF_RAD = 0.25


@dataclass(frozen=True, eq=False)
class Calibration:
    """One identification of ``robot`` from ``measurements`` (in their own frame).

    ``run`` holds the workflow's pieces (prepared problem, selection, row split, the
    "before" parameter vector); ``validation`` is held-out data given to :func:`identify`
    (in the robot frame once prepared); ``registration`` the robot_T_measurement used, if any;
    ``registration_covariance`` its 6x6 covariance (m, rad; :attr:`Registration.covariance`),
    which the predicted standard errors include (None: not known, left out);
    ``validation_payload_mass_kg`` (kg, centre of mass ``validation_payload_com_tip_m`` in m
    in the tip frame) the payload the ``validation`` poses were measured with, which the
    compliances deflect them under (None: the identification's, ``options``').
    """

    robot: Robot
    measurements: MeasurementSet
    run: CalibrationRun
    options: IdentifyOptions
    parameter_selection: ParameterSelection = ParameterSelection.QR
    registration: pin.SE3 | None = None
    validation: MeasurementSet | None = None
    selection_settings: SelectionSettings | None = field(default=None)
    registration_covariance: np.ndarray | None = None
    validation_payload_mass_kg: float | None = None
    validation_payload_com_tip_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        error = implausible_fit(self.robot.name, self.space, self.values, result=self.result)
        if error is not None:
            raise error

    @property
    def result(self) -> IdentificationResult:
        """The identification itself (estimate, covariance, status, outliers, seconds)."""
        return self.run.result

    @property
    def space(self) -> ParameterSpace:
        """The robot's own chain parameters, then its compliances (if identified), then the
        marker offsets."""
        space = self.result.space
        return replace(space, chain=self.robot.chain)

    @property
    def values(self) -> np.ndarray:
        """Every parameter of :attr:`space` (m, rad): the robot's chain with a guessed base
        folded into ``base_*``, then the marker offsets (a read-only array: edit a copy)."""
        return _read_only(self._folded(self.result.estimate))

    @property
    def start_values(self) -> np.ndarray:
        """The start of the identification, folded like :attr:`values` (read-only)."""
        return _read_only(self._folded(self.result.start))

    @property
    def before_values(self) -> np.ndarray:
        """"Before calibration": the nominal robot with only its set-up (base when
        identified, markers) fitted, folded like :attr:`values`."""
        return self._folded(self.run.before)

    def _folded(self, vector: np.ndarray) -> np.ndarray:
        folded = self._point_in_tool(vector)
        n_chain = self.result.space.n_chain
        folded[:n_chain] = fold_base(self.run.prepared.chain, folded[:n_chain],
                                     base_fixed_of(self.robot.chain))
        return folded

    @property
    def _point_is_tool(self) -> bool:
        """The data's one point is the end-effector frame's (x, y, z columns): its offset,
        identified as marker 1's, is the tool frame's correction."""
        return bool(self.measurements.point_is_frame) and self.result.space.marker_ids == (1,)

    def _point_fold(self, vector: np.ndarray) -> tuple[list[int], list[int], np.ndarray]:
        """(tool_x..z indices, marker1_x..z indices, A): the tool translation that carries
        marker 1's offset m (tip frame) is t + A m, A = R(tool rotation) R(tool_fixed)."""
        table = self.result.space.table
        tool = [table.index(n) for n in TOOL_NAMES]
        marker = [table.index(f"marker1_{a}") for a in "xyz"]
        chain = self.run.prepared.chain
        rotation = tool_transform(chain, vector).rotation @ tool_fixed_of(chain).rotation
        return tool[:3], marker, rotation

    def _point_in_tool(self, vector: np.ndarray) -> np.ndarray:
        """``vector`` with marker 1's offset moved into the tool translation when the data's
        point is the end-effector frame's (the tool is then the measured point, as fk,
        correct and the calibrated URDF's tool frame use it; it had stayed the flange, 2 mm
        from the measured point of a UR10); else a copy of ``vector``."""
        moved = np.array(vector, dtype=float)
        if not self._point_is_tool:
            return moved
        tool, marker, rotation = self._point_fold(moved)
        moved[tool] += rotation @ moved[marker]
        moved[marker] = 0.0
        return moved

    def _point_fold_jacobian(self) -> tuple[list[int], list[int], np.ndarray]:
        """(tool_x..z, marker1_x..z, J): J (3, free) the derivative of the folded tool
        translation t + A m by the identified parameters (``result.free``)."""
        tool, marker, rotation = self._point_fold(self.result.estimate)
        free = list(self.result.free)
        jacobian = np.zeros((3, len(free)))
        for column, k in enumerate(free):
            if k in tool:
                jacobian[tool.index(k), column] = 1.0
            if k in marker:
                jacobian[:, column] = rotation[:, marker.index(k)]
        return tool, marker, jacobian

    def status(self) -> list[str]:
        """Per parameter of :attr:`space`: I identified, N not identifiable, - not in the
        model; a tool translation that carries an identified part of marker 1's offset is I,
        and marker 1's rows are - (their values are the tool's)."""
        status = self.result.status()
        if self._point_is_tool:
            tool, marker, jacobian = self._point_fold_jacobian()
            for row, k in enumerate(tool):
                if np.any(np.abs(jacobian[row]) > FOLD_NEGLIGIBLE):
                    status[k] = "I"
            for k in marker:
                status[k] = "-"
        return status

    @property
    def chain_values(self) -> np.ndarray:
        """The calibrated parameters of ``robot.chain`` alone (m, rad). Those of a
        calibration that identified compliances warn when used without them
        (:mod:`calibkit.api.compliant_values`)."""
        values = self.values[: self.result.space.n_chain]
        index = self._compliance_indices()
        if index is not None and np.any(self.values[index]):
            remember_compliant_values(values, "a compliance calibration's chain_values")
        gains = self.joint_gains()
        if gains is not None and np.any(gains):
            remember_gained_values(values, "a joint-gain calibration's chain_values")
        return values

    @property
    def compliances(self) -> np.ndarray | None:
        """The identified joint compliances c1..cN (rad/Nm, m/N; chain order), or None for
        a geometric calibration."""
        index = self._compliance_indices()
        return None if index is None else self.values[index]

    def joint_gains(self) -> np.ndarray | None:
        """The identified joint gains k (N,), dimensionless, chain order (since 0.2.26;
        joint j moves (1 + k_j) q_j where the controller commands q_j; 0 where not
        identified), or None for a calibration without them: what ``forward_kinematics``,
        ``inverse_kinematics``, ``correct`` and the predicted standard errors take as
        ``joint_gains``."""
        space = self.result.space
        if not space.joint_gains:
            return None
        return _read_only(space.gain_values(self.values))

    def _compliance_indices(self) -> list[int] | None:
        """Where c1..cN are in the parameter space's table (None without compliances)."""
        space = self.result.space
        if space.gravity is None:
            return None
        return [space.table.index(p.name) for p in space.table if p.link == COMPLIANCE_LINK]

    @property
    def compliance_setup(self) -> ComplianceSetup:
        """The payload and gravity the compliances were identified with: ``options``'s, a
        gravity stated in the measurement frame (``gravity_direction_measurement``, a
        levelled tracker's) turned into the base frame the calibration placed
        (``gravity_direction_base``)."""
        gravity = self.result.space.gravity
        return self.options.compliance.setup if gravity is None else gravity.setup

    @property
    def held_out_setup(self) -> ComplianceSetup | None:
        """The payload and gravity the held-out poses are evaluated under: the
        ``validation_payload_mass_kg`` stated for them under the calibration's gravity
        (:meth:`ComplianceSetup.with_payload`), else the calibration's own
        (:attr:`compliance_setup`); None for a geometric calibration."""
        if self.result.space.gravity is None:
            return None
        if self.validation_payload_mass_kg is None:
            return self.compliance_setup
        return self._setup_with_payload(self.validation_payload_mass_kg,
                                        self.validation_payload_com_tip_m)

    def _setup_with_payload(self, payload_mass_kg: float,
                            payload_com_tip_m: Sequence[float]) -> ComplianceSetup:
        """The calibration's set-up at use with another payload (kg; m, tip frame). at_use
        first: data in the robot's frame (``base_known``) leave a measurement-frame gravity
        unplaced, their frame the base's, which ``with_payload`` would refuse."""
        return self.compliance_setup.at_use().with_payload(payload_mass_kg, payload_com_tip_m)

    @cached_property
    def held_out_space(self) -> ParameterSpace:
        """The fit's parameter space (``result.space``) with the torques of the held-out
        poses' payload (:attr:`held_out_setup`): every validation RMS, test and figure is
        taken in it (the identification's payload had validated a 25 kg session of a 60 kg
        calibration at 1.64 mm, its noise floor 0.025 mm, review r222)."""
        space = self.result.space
        if space.gravity is None:  # a geometric calibration: no payload deflects it
            return space
        stated = self._space_with_payload(self.validation_payload_mass_kg,
                                          self.validation_payload_com_tip_m)
        return space if stated is None else stated

    @property
    def validation_payload_record(self) -> dict | None:
        """summary.json's ``validation_payload``: the payload the held-out poses were
        evaluated with (``mass_kg``, ``com_tip_mm``; ``stated``: given for them, or else the
        identification's), None without held-out poses or compliances."""
        setup = self.held_out_setup
        if setup is None or self._held_out is None:
            return None
        payloads = self._held_out.payloads
        if payloads is not None:  # each held-out pose under its own (since 0.2.25)
            distinct, index = payloads.sessions()
            return {"mass_kg": None, "com_tip_mm": None, "stated": True, "per_pose": [
                {"mass_kg": m, "com_tip_mm": [m_to_mm(v) for v in com],
                 "poses": int(np.sum(index == k))} for k, (m, com) in enumerate(distinct)]}
        return {"mass_kg": setup.payload_mass_kg,
                "com_tip_mm": [m_to_mm(v) for v in setup.payload_com_tip_m],
                "stated": self.validation_payload_mass_kg is not None}

    @property
    def _other_payload_cause(self) -> str | None:
        """For the warning of held-out poses the calibration does not generalise to: that
        they carried another payload than the one they were evaluated with (a compliance
        model's deflection is that payload's); None for a geometric calibration."""
        setup = self.held_out_setup
        if setup is None:
            return None
        if self.validation_payload_mass_kg is None:
            return (f"or they carried a payload other than `payload_mass_kg` "
                    f"({setup.payload_mass_kg:g} kg), which the compliances deflect them "
                    "under: state theirs (`validation_payload_mass_kg`)")
        return (f"or they carried a payload other than the `validation_payload_mass_kg` "
                f"stated for them ({setup.payload_mass_kg:g} kg)")

    def joint_compliance(self, setup: ComplianceSetup | None = None, *,
                         payload_mass_kg: float | None = None,
                         payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0)
                         ) -> JointCompliance | None:
        """The identified compliances under the payload and gravity at use, for
        :func:`forward_kinematics` and :func:`correct`; None for a geometric calibration.
        By default the calibration's own set-up; with ``payload_mass_kg`` (kg, centre of
        mass ``payload_com_tip_m`` in m in the tip frame) that payload under the gravity the
        calibration identified the compliances with (:meth:`ComplianceSetup.with_payload`:
        the mount's, as resolved from a levelled tracker); or ``setup`` as given. A
        ``setup`` whose gravity is more than GRAVITY_CHANGE_DEG (0.01 deg) from the
        calibration's warns (``ComplianceSetup``'s default is a floor mount: a ceiling
        calibration used with it had silently deflected 7.7 mm the wrong way, and a
        direction resolved 1.6 mrad from it lost ten times the noise, review r222), as
        :func:`read_compliance` does."""
        index = self._compliance_indices()
        if index is None:
            return None
        if payload_mass_kg is not None:
            if setup is not None:
                raise InvalidOption("setup", setup, "None with `payload_mass_kg` (which "
                                    "keeps the calibration's gravity), or `payload_mass_kg` "
                                    "None", shown="a set-up")
            setup = self._setup_with_payload(payload_mass_kg, payload_com_tip_m)
        elif setup is not None:
            instance("setup", setup, ComplianceSetup)
            setup.refuse_measurement_frame("setup", "a set-up with gravity",
                                           "compliances at use")
            identified = self.compliance_setup.gravity_direction_base
            angle = gravity_change_deg(identified, setup.gravity_direction_base)
            if angle is not None:
                warnings.warn(f"`setup`'s gravity {tuple(setup.gravity_direction_base)} is "
                              f"{angle:.3g} deg from the direction the compliances were "
                              f"identified with ({tuple(identified)} in the base frame): the "
                              "robot's mount changed, or the setup's gravity is wrong "
                              "(ComplianceSetup's default is a floor mount; give `gravity`, "
                              "or `payload_mass_kg` for the calibration's gravity)",
                              CalibkitWarning, stacklevel=2)
        status = self.result.status()
        values = self.values[index]
        # asked for but not identified, and 0 (not identifiable, left out by PRESS, fixed
        # at 0): its deflection is not modelled (one fixed at another value is the user's;
        # one not asked for, the user's choice of model)
        asked = set(self.options.compliance.joint_indices(len(index)))
        unidentified = tuple(j for j, i in enumerate(index) if status[i] == "N" or (
            j in asked and status[i] != "I" and values[j] == 0.0))
        return JointCompliance.of(self.robot, values,
                                  self.compliance_setup.at_use() if setup is None else setup,
                                  unidentified, self.calibration_loads(unidentified),
                                  geometry=self.chain_values,
                                  base_identified=self.run.prepared.identify_base,
                                  calibration_payload=self._calibration_payload(),
                                  link_inertials=self.result.space.link_inertial_values(
                                      self.result.estimate))

    def _calibration_payload(self) -> tuple[float, tuple[float, float, float]] | None:
        """The payload the compliances were identified with, whose change at use is warned
        of (:mod:`calibkit.kinematics.payload_transfer`); None where two or more payloads
        were fitted together with the links' gravity parameters (a change of payload is then what
        the calibration modelled)."""
        if self.result.space.n_link_inertial:
            return None
        return (self.compliance_setup.payload_mass_kg, self.compliance_setup.payload_com_tip_m)

    def calibration_loads(self, joints: tuple[int, ...]) -> tuple[tuple[float, float], ...]:
        """Per chain joint of ``joints`` (0-based), the range (low, high) of its gravity load
        (Nm, N on a prismatic joint) over the identification poses under the calibration's
        payload and gravity: for a joint whose compliance was not identified, the loads its
        deflection went unmodelled at (a constant one is in the joint's offset; one that
        varied deflected it too little to be identified)."""
        if not joints:
            return ()
        space = self.result.space
        assert space.gravity is not None  # a compliance calibration's
        rows = list(self.run.identification_rows)
        data = self.run.prepared.measurements
        torques = space.torque_model(self.result.estimate, None if data.payloads is None
                                     else data.payloads.subset(rows)).torques(data.joints[rows])
        ranges = []
        for j in joints:
            low, high = float(np.min(torques[:, j])), float(np.max(torques[:, j]))
            # a floor joint 1's load is rounding (2e-13 Nm): none; a small one is kept (the
            # warning at use measures from it)
            ranges.append((0.0, 0.0) if max(abs(low), abs(high)) <= ROUNDING_LOAD
                          else (low, high))
        return tuple(ranges)

    @property
    def marker_offsets_m(self) -> np.ndarray:
        """(K, 3) identified marker positions in the tip frame (m); (0, 3) for pose data
        (zero for the end-effector frame's point, which the tip frame carries); read-only."""
        return _read_only(self.result.space.marker_offsets(
            self._point_in_tool(self.result.estimate)))

    @property
    def std_error(self) -> np.ndarray:
        """Standard error per parameter of :attr:`space` (NaN where not identified); the
        folded base's by J C J^T through the fold, and a tool translation carrying the
        end-effector's measured point (``_point_in_tool``) by J C J^T through that fold."""
        std_error = self.result.std_error
        if self._point_is_tool:  # the tool translation t + A m: J C J^T over (t, m)
            tool, marker, jacobian = self._point_fold_jacobian()
            moved = np.any(np.abs(jacobian) > FOLD_NEGLIGIBLE, axis=1)  # fed by a free column
            folded = np.sqrt(np.diag(jacobian @ self.result.covariance @ jacobian.T))
            std_error[tool] = np.where(moved, folded, std_error[tool])
            std_error[marker] = np.nan
        if self._base_folded:
            index = [self.space.table.index(n) for n in BASE_NAMES]
            std_error[index] = folded_base_std_error(self.run.prepared.chain, self.result,
                                                     base_fixed_of(self.robot.chain))
        return _read_only(std_error)

    def model(self, setup: ComplianceSetup | None = None) -> CalibratedModel:
        """Forward kinematics of the calibrated robot (from the measurement frame); with
        identified compliances, of the deflected joints under ``setup`` (the calibration's
        payload and gravity by default); with identified joint gains (since 0.2.26), of the
        joints they move, (1 + k) q for the commanded q (then deflected)."""
        return calibrated_model(self.robot.chain, self.chain_values,
                                self.joint_compliance(setup), self.joint_gains())

    def in_robot_frame(self, data: MeasurementSet) -> MeasurementSet:
        """``data`` measured like the calibration data, with the registration applied (data
        registered already, such as :attr:`validation_data`, as they are)."""
        if self.registration is None or data.registered:
            return data
        return in_robot_frame(data, self.registration)

    def rms(self, data: MeasurementSet, before: bool = False, *,
            payload_mass_kg: float | None = None,
            payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0)) -> dict[str, float]:
        """RMS errors (mm, mrad; keys as summary.json's ``rms_*``) of the calibrated model
        (``before``: of the nominal robot with its set-up fitted) on ``data``, which is in
        the frame of the calibration data (or registered already: :attr:`validation_data`,
        :attr:`identification_data`); its markers must be the calibration's. A compliance
        calibration deflects ``data`` under its own payload, or under ``payload_mass_kg``
        (kg, centre of mass ``payload_com_tip_m`` in m in the tip frame) where ``data`` were
        measured with another, in the calibration's gravity (as
        :meth:`joint_compliance`); a geometric calibration takes no payload."""
        data = measurements_argument(self.robot, data)
        check_length_scale(self.robot, data)  # metres given as mm: a 2.6e6 mm "RMS"
        before = flag("before", before)
        return self._rms_in_robot_frame(self.in_robot_frame(data), before,
                                        self._space_with_payload(payload_mass_kg,
                                                                 payload_com_tip_m))

    def _space_with_payload(self, payload_mass_kg: float | None,
                            payload_com_tip_m: Sequence[float]) -> ParameterSpace | None:
        """The fit's space with the torques of another payload (kg; m, tip frame) under the
        calibration's gravity; None (the calibration's payload) without ``payload_mass_kg``.
        Other data had taken the calibration's payload with no way to state theirs."""
        if payload_mass_kg is None:
            if tuple(point("payload_com_tip_m", payload_com_tip_m,
                           unit="m, in the tip frame")) != (0.0, 0.0, 0.0):
                raise InvalidOption("payload_com_tip_m", payload_com_tip_m,
                                    "(0, 0, 0) without `payload_mass_kg` (the mass of the "
                                    "data's payload, kg): give both")
            return None
        space = self.result.space
        if space.gravity is None:
            raise InvalidOption("payload_mass_kg", payload_mass_kg,
                                "None for a geometric calibration (it has no compliances "
                                "for a payload to deflect)")
        setup = self._setup_with_payload(payload_mass_kg, payload_com_tip_m)
        return replace(space, gravity=space.gravity.under(setup))

    def validation_rms(self, before: bool = False) -> dict[str, float] | None:
        """:meth:`rms` on the held-out poses (None without any)."""
        data, before = self.validation_data, flag("before", before)
        return None if data is None else self._rms_in_robot_frame(data, before,
                                                                  self.held_out_space)

    def _rms_in_robot_frame(self, data: MeasurementSet, before: bool,
                            fit_space: ParameterSpace | None = None) -> dict[str, float]:
        """RMS of ``data`` (registered) in ``fit_space`` (the fit's, with the payload the
        data were measured with; default: the calibration's payload)."""
        kind = self.measurements.kind
        if data.kind is not kind:
            raise InputError(f"the data are {data.kind.value} data, the calibration was "
                             f"identified from {kind.value} data: give data of that kind",
                             file=data.source)
        if data.fitted_marker_ids != self.result.space.marker_ids:
            raise InputError(f"the data have markers {data.fitted_marker_ids}, the "
                             f"calibration {self.result.space.marker_ids}", file=data.source)
        space = self.space if fit_space is None else replace(fit_space,
                                                             chain=self.robot.chain)
        problem = CalibrationProblem(space, data)
        return rms_report(problem, self.before_values if before else self.values)

    @cached_property
    def validation_outliers(self) -> ValidationOutliers | None:
        """The held-out poses that miss by far more than the fit's residuals
        (``identification.validation_outliers``); None without at least 3 of them."""
        data = self.validation_data
        if data is None:
            return None
        return validation_outliers(self.held_out_space, self.result, self.result.estimate, data,
                                   self._other_payload_cause)

    @property
    def joint_range(self) -> JointRange:
        """The range of each joint (rad, m) over the identification poses: past it the
        calibrated model extrapolates (parameters.json records it; pass it to
        :func:`correct`)."""
        return JointRange.of(self.identification_data.joints, self.robot.chain.joint_names)

    @cached_property
    def parameter_covariance(self) -> ParameterCovariance | None:
        """The covariance of the calibrated robot's identified parameters (chain and
        compliances, SI), carried through the base and tool folds from the fit's own chart
        (F C F^T, F the folds' derivative by the free parameters), with the largest standard
        error of the tool point over the identification poses: what parameters.json records
        for fk and correct to tell how certain the calibration is at their joints
        (:func:`~calibkit.identification.extrapolation.tool_position_std_m`). None when
        nothing was identified."""
        free = list(self.result.free)
        if not free:
            return None
        space = self.space
        fold = np.zeros((len(space.table), len(free)))
        fold[free, np.arange(len(free))] = 1.0
        if self._point_is_tool:
            tool, marker, jacobian = self._point_fold_jacobian()
            fold[tool] = jacobian
            fold[marker] = 0.0
        if self._base_folded:
            index = [space.table.index(n) for n in BASE_NAMES]
            fold[index] = fold_base_jacobian(
                self.run.prepared.chain, self.result.estimate[: space.n_chain],
                base_fixed_of(self.robot.chain)) @ fold[index]
        # the parameters a free one feeds (a round-off's coefficient feeds nothing)
        kept = [k for k in range(len(space.table))
                if np.any(np.abs(fold[k]) > FOLD_NEGLIGIBLE)]
        matrix = fold[kept] @ np.asarray(self.result.covariance) @ fold[kept].T
        covariance = ParameterCovariance(tuple(space.table[k].name for k in kept), matrix)
        robot_parameters = space.n_chain + space.n_compliance  # the markers after them
        joints = self.identification_data.joints
        # the tool point through the chain, the compliances and the joint gains (the links'
        # gravity parameters drop out: their marginal)
        at_tool = tool_position_std_m(
            ParameterSpace.build(self.robot.chain, (), space.gravity,
                                 joint_gains=space.joint_gains),
            np.concatenate([self.values[:robot_parameters], self.values[space.gain_indices]]),
            covariance, joints)
        markers = None
        if space.marker_ids and not self._point_is_tool:  # judged at the markers, as identify
            at_markers = marker_position_std_m(space, self.values, covariance, joints)
            markers = MarkerPoints(space.marker_ids, self.marker_offsets_m,
                                   float(np.max(at_markers)))
        # the typical pose's noise: a few poses measured badly (weighted down in the fit) are
        # not the noise of the data (their RMS had switched every warning at use off)
        noise = position_noise_m(self.identification_data,
                                 self.result.position_variance_factor)
        indicator = self.result.model_error
        return ParameterCovariance(covariance.names, matrix, float(np.max(at_tool)), markers,
                                   float(np.median(noise)), self.registration_covariance,
                                   None if indicator is None or
                                   indicator.unexplained_position_rms_mm is None
                                   else mm_to_m(indicator.unexplained_position_rms_mm),
                                   None if indicator is None else indicator.ratio,
                                   True if indicator is None else indicator.sigmas_stated,
                                   self.robot.name)

    @property
    def _base_folded(self) -> bool:
        """Whether a guessed base was folded into base_* (the fit's chain carried it)."""
        n_chain = self.space.n_chain
        return not np.array_equal(self.values[:n_chain],
                                  self._point_in_tool(self.result.estimate)[:n_chain])

    @cached_property
    def extrapolation(self) -> Extrapolation | None:
        """The held-out poses where the calibration extrapolates: its predicted position
        there is over ``EXTRAPOLATION_FACTOR`` times less certain than at any identification
        pose (``identification.extrapolation``); None without held-out poses."""
        data = self.validation_data
        if data is None:
            return None
        chain = self.run.prepared.chain
        return extrapolation(self.result.space, self.result, self.result.estimate,
                             self.identification_data, data, chain.joint_types,
                             chain.joint_names, self.held_out_space)

    @property
    def _held_out(self) -> MeasurementSet | None:
        """The held-out poses summary.json's ``rms_before`` and ``rms_after`` are taken on
        (calibration_files' evaluated validation data), None without any."""
        return self.validation if self.selection_settings is None else self.validation_data

    @cached_property
    def past_range_rows(self) -> tuple[int, ...]:
        """The held-out poses (0-based rows of :attr:`validation_data`, the summary's) that
        need a joint past :attr:`joint_range` by more than its margin
        (:meth:`JointRange.outside`: the rule by which fk, ik and correct warn at use); empty
        without held-out poses."""
        data = self._held_out
        if data is None:
            return ()
        past = self.joint_range.outside(data.joints, self.run.prepared.chain.joint_types)
        return tuple(i for i, joints in enumerate(past) if joints)

    @cached_property
    def validation_by_range(self) -> dict | None:
        """summary.json's ``extrapolation`` ``past_range`` (the held-out poses of
        :attr:`past_range_rows`: file ``lines``, ``count``) and ``in_range`` (``count``), each
        with its ``rms_before`` and ``rms_after`` (keys as summary.json's, null without such
        poses); None without held-out poses."""
        data = self._held_out
        if data is None:
            return None
        past = list(self.past_range_rows)
        inside = [i for i in range(len(data)) if i not in set(past)]

        def rms(rows: list[int]) -> dict:
            if not rows:
                return {"rms_before": None, "rms_after": None}
            problem = CalibrationProblem(self.held_out_space, data.subset(rows))
            return {"rms_before": rms_report(problem, self.run.before),
                    "rms_after": rms_report(problem, self.result.estimate)}

        return {"past_range": {"lines": [int(data.line_numbers[i]) for i in past],
                               "count": len(past), **rms(past)},
                "in_range": {"count": len(inside), **rms(inside)}}

    @property
    def _past_range_warning(self) -> str | None:
        """fk's warning of joints past the identified ranges, for the held-out rows, with
        their validation RMS beside the others'."""
        data, split = self._held_out, self.validation_by_range
        if data is None or split is None or not self.past_range_rows:
            return None
        past, inside = split["past_range"], split["in_range"]
        validated = (f"validated at {past['rms_after']['position_mm']:.4g} mm position RMS "
                     "there" + (" (no held-out row inside them)" if not inside["count"] else
                                f" against {inside['rms_after']['position_mm']:.4g} mm on the "
                                f"{inside['count']} inside"))
        chain = self.run.prepared.chain
        return extrapolation_message(self.joint_range, data.joints, chain.joint_names,
                                     chain.joint_types, data.source, "validation rows",
                                     data.line_numbers, validated=validated)

    @property
    def _understated_sigmas_warning(self) -> str | None:
        """identify's understated-sigma warning, but for data in a registration's frame
        (:attr:`registration_covariance`) only where the registration does not explain the
        residuals (:meth:`_registration_explains_chi_square`): its guides' noise moves the
        whole frame, an error the fit's known base cannot absorb and the chi-square of the
        sigmas leaves out (review r223b: four Table 6.2 guides at the tracker's 0.01 mm,
        right sigmas, warned in 16 of 60 fits at 1.55-2.7 times, their predicted errors 1.15
        times off; now none, while an unfitted gravity deflection is warned of in 4 of 4
        fits of review r223c's)."""
        text = self.result.understated_sigmas_warning
        indicator = self.result.model_error
        if text is None or indicator is None or self.registration_covariance is None:
            return text
        if self._registration_explains_chi_square(indicator):
            return None
        return (f"{text}; not the registration's frame error: the fit with the frame freed "
                "leaves it too")

    def _registration_explains_chi_square(self, indicator: ModelErrorIndicator) -> bool:
        """Whether the registration's frame error explains the residuals that reject the
        sigmas: the same model fitted with the frame freed (the base identified, six more
        parameters, from this fit) leaves a chi-square the sigmas do not reject. A frame
        error moves every point rigidly, which those six take up; a model error is left
        (review r223c: unfitted gravity left 1.8-2.4 times the noise, silent under a plain
        3 times rule for registered data, which r223b's false alarms had asked for). A freed
        fit that fails is taken as explaining nothing."""
        prepared = self.run.prepared
        try:
            freed = identify_model(prepared.chain, self.identification_data,
                                   replace(self.options, identify_base=True),
                                   initial=self.result.estimate, gravity=prepared.gravity)
        except CalibkitError:
            return False
        model_error = freed.model_error
        return model_error is not None and not model_error.sigmas_rejected

    @property
    def _worse_than_start_warning(self) -> str | None:
        """A warning when the held-out position RMS after the fit exceeds its start's (the
        summary's ``rms_before``) by more than the validation's noise allows
        (VALIDATION_WORSE_SHARE)."""
        data = self._held_out
        if data is None or not len(data) or not len(self.result.free):
            return None
        problem = CalibrationProblem(self.held_out_space, data)
        before = rms_report(problem, self.run.before)["position_mm"]
        after = rms_report(problem, self.result.estimate)["position_mm"]
        margin = max(VALIDATION_WORSE_SHARE, 2.0 / math.sqrt(6 * data.n_points))
        extrapolated = self.extrapolation
        own = 0.0 if extrapolated is None else float(np.mean(extrapolated.pose_std_mm ** 2))
        allowed = (1.0 + margin) * math.sqrt(before ** 2 + own)
        if not after > allowed:
            return None
        markers = " and marker offsets" if self.result.space.marker_ids else ""
        start = (f"registration only (the nominal robot with its base frame{markers} fitted "
                 "to the identification poses)") if self.run.prepared.identify_base else \
            "the nominal robot" + (" with its marker offsets fitted" if markers else "")
        return (f"the calibration validates worse than its start: {after:.4g} mm position RMS "
                f"on the {len(data)} held-out poses, against {before:.4g} mm for {start}, "
                f"above the {allowed:.4g} mm its noise and the fit's own uncertainty allow"
                f" ({math.sqrt(own):.3g} mm RMS at them): the "
                f"{len(self.result.free)} parameters identified from {self.result.equations} "
                f"equations ({len(self.run.identification_rows)} poses) fit their noise and "
                "model error, not the "
                f"robot; {self._fewer_parameters_advice}")

    @property
    def _press_on_few_poses_warning(self) -> str | None:
        """A warning when PRESS chose more than one parameter per
        PRESS_EQUATIONS_PER_PARAMETER equations: its leave-one-pose-out over so few poses
        is a poor guide; None otherwise."""
        if self.parameter_selection is ParameterSelection.QR:
            return None
        equations, kept = self.result.equations, len(self.result.free)
        if kept * PRESS_EQUATIONS_PER_PARAMETER <= equations:
            return None
        return (f"PRESS kept {kept} parameters from {equations} equations "
                f"({len(self.run.identification_rows)} poses), more than one per "
                f"{PRESS_EQUATIONS_PER_PARAMETER}: leaving one pose out of so few is a poor "
                "guide to which parameters generalise; compare with the complete model (no "
                "`parameter_selection`) on held-out poses, or measure more poses")

    @property
    def _far_from_urdf_warning(self) -> str | None:
        """A warning naming the arm's link parameters identified more than FAR_FROM_URDF_M
        (lengths) or FAR_FROM_URDF_RAD (angles) and FAR_FROM_URDF_SIGMAS standard errors
        from the URDF's (the worst three, by their share of the limit); None if there are
        none. The values are those nearest the start (a joint's whole turn away is the same
        robot)."""
        table, values, std = self.result.space.table, self.values, self.result.std_error
        far = []
        for i in self.result.free:
            parameter = table[i]
            limit = FAR_FROM_URDF_M if parameter.is_length else \
                FAR_FROM_URDF_RAD if parameter.unit is Quantity.ANGLE else None
            deviation = parameter.deviation(values[i])
            if limit is not None and is_arm_link(parameter.link) and \
                    abs(deviation) > limit and \
                    abs(deviation) > FAR_FROM_URDF_SIGMAS * float(std[i]):
                far.append((abs(deviation) / limit, parameter, deviation, float(std[i])))
        if not far:
            return None
        far.sort(key=lambda item: -item[0])
        named = "; ".join(
            f"{p.name} = {p.to_file_unit(float(values[table.index(p.name)])):.5g} "
            f"{p.unit.file_unit}, {p.to_file_unit(d):+.4g} {p.unit.file_unit} from the "
            f"URDF's {round(p.to_file_unit(p.nominal), 9):.5g} ({abs(d) / s:.3g} standard "
            "errors)"
            for _, p, d, s in far[:3])
        return (f"{named}: a calibration corrects a robot's millimetres and milliradians, "
                f"not {m_to_mm(FAR_FROM_URDF_M):g} mm or {FAR_FROM_URDF_RAD:g} rad; the "
                f"measurements may be of another robot than {self.robot.name}'s URDF "
                "(another model or size), or their joint columns or zero positions differ "
                "from its")

    @property
    def _markers_in_few_poses_warning(self) -> str | None:
        """A warning naming the markers seen in fewer than MIN_POSES_PER_MARKER
        identification poses, with those poses' lines; None if there are none."""
        data = self.identification_data
        if data.kind is not MeasurementKind.POSITION or data.seen is None:
            return None
        counts = data.seen.sum(axis=0)
        few = [(k, int(c)) for k, c in zip(data.marker_ids, counts) if c < MIN_POSES_PER_MARKER]
        if not few:
            return None
        parts = []
        for k, count in few:
            lines = [data.line_numbers[i] for i in np.flatnonzero(data.seen[:, data.marker_ids
                                                                              .index(k)])]
            parts.append(f"marker {k} in {count} (line{'s' if count > 1 else ''} "
                         f"{', '.join(map(str, lines))})")
        return (f"{self.measurements.source}: of the {len(data)} identification poses, "
                f"{'; '.join(parts)} only: its offset is fitted through so few points that "
                "its training RMS says little of it (through one pose's, exactly); measure it "
                "in more poses, or leave it out (`markers`)")

    @cached_property
    def press_step_held_out_rms_mm(self) -> tuple[float, float] | None:
        """A PRESS selection's held-out position RMS (mm) and that of its fit after the
        complete model's Gauss-Newton step (``CompleteModelCheck.stepped_values``), which
        decide its left-out warning's advice; None without held-out poses or the check."""
        check, data = self.complete_model_check, self._held_out
        if check is None or not check.selected or check.stepped_values is None or \
                data is None or not len(data):
            return None
        problem = CalibrationProblem(self.held_out_space, data)
        return (rms_report(problem, self.result.estimate)["position_mm"],
                rms_report(problem, check.stepped_values)["position_mm"])

    @cached_property
    def press_left_out_warning(self) -> str | None:
        """A PRESS selection's warning when the parameters it left out are errors the data
        show (``CompleteModelCheck.press_missed``), its advice decided by the held-out
        poses where there are any (:attr:`press_step_held_out_rms_mm`); None otherwise."""
        check, indicator = self.complete_model_check, self.result.model_error
        if check is None or indicator is None or not check.press_missed:
            return None
        sigmas = "the stated sigmas" if indicator.sigmas_stated else \
            "the default `sigma_position_m`"
        rms = self.press_step_held_out_rms_mm
        held_out = None if rms is None else (*rms, len(self._held_out or ()))
        return check.press_warning_text(sigmas, held_out)

    @property
    def _fewer_parameters_advice(self) -> str:
        """How to fit fewer parameters, past what this fit already did: PRESS kept these
        from the offsets model up (review r216: the advice named it while it was on)."""
        if self.parameter_selection is ParameterSelection.QR:
            return ("identify fewer parameters (`model` offsets, `parameter_selection` press) "
                    "or on more poses")
        check = self.complete_model_check
        if check is not None and check.press_missed:  # the offsets miss those errors too
            return "PRESS kept these on too few poses to judge them by: identify on more poses"
        return ("PRESS kept these on too few poses to judge them by: identify on more poses, "
                "or the offsets model alone (`model` offsets, no `parameter_selection`)")

    def predicted_position_std(self, joints: np.ndarray) -> np.ndarray:
        """Per configuration (rows of ``joints``, rad and m, the chain's joints), the
        standard error (m) of the calibrated position of the measured point (the RMS over
        the markers of marker data) through the fit's covariance, and through the
        registration's (:attr:`registration_covariance`, J Sigma J^T at the point in the robot
        frame) when the data were registered with one: the calibration's uncertainty there,
        without the noise of a measurement. The 3-D norm, sqrt(trace(J Sigma J^T)), not a
        per-axis standard deviation. Joints far outside the limits (degrees given as
        radians) are an error."""
        q = joints_within_limits(self.robot, joints_argument(self.robot, joints, single=True))
        data = self.identification_data
        design = geometry_only(q, data.kind, data.marker_ids)
        own = predicted_position_std_m(CalibrationProblem(self.result.space, design),
                                       self.result.estimate,
                                       np.asarray(self.result.free, dtype=int),
                                       np.asarray(self.result.covariance))
        if self.registration_covariance is None:
            return own
        model = self.model()
        offsets = self.marker_offsets_m if len(self.marker_offsets_m) else np.zeros((1, 3))
        variance = np.array([np.mean(point_variance_m2(
            self.registration_covariance, np.array([model.fk(qi).act(m) for m in offsets])))
            for qi in q])
        return np.sqrt(own ** 2 + variance)

    @cached_property
    def complete_model_check(self) -> CompleteModelCheck | None:
        """What the complete model would add at this fit (``identification.adequacy``):
        None for the complete model, a robust loss, or when the complete model adds no
        parameter. A PRESS selection (chosen on held-out error, not to fit the training
        data best) is checked for what it left out (:attr:`press_left_out_warning`)."""
        if self.options.solver.loss != "linear":
            return None  # a robust fit is not the least-squares optimum the test assumes
        joints = self.options.compliance.joint_indices(self.run.prepared.chain.n_joints)
        return complete_model_check(self._identification_problem, self.result,
                                    tuple(int(j) for j in joints),
                                    self.options.fixed, selected=self.parameter_selection
                                    is not ParameterSelection.QR)

    @cached_property
    def gravity_tilt_check(self) -> GravityTiltCheck | None:
        """What a tilt of the robot against the gravity the compliances were fitted under
        would leave in this fit, beside the standard errors, which leave it out
        (``identification.gravity_tilt``): None without compliances identified; its
        ``not_checked`` says why where it does not apply (gravity stated in the measurement
        frame, a levelled tracker's, or as a measured direction; a robust loss)."""
        return gravity_tilt_check(self._identification_problem, self.result,
                                  self.base_identified)

    @cached_property
    def _identification_problem(self) -> CalibrationProblem:
        """The fit's problem on the poses identified on, made once for the checks at the fit
        (the complete model's, the gravity tilt's), which share its deflections."""
        return CalibrationProblem(self.result.space, self.identification_data)

    @cached_property
    def identification_data(self) -> MeasurementSet:
        """The poses identified on, in the robot frame (the base guess aside); made once (a
        MeasurementSet is read-only), for the nine checks and records that read it."""
        return self.run.prepared.measurements.subset(self.run.identification_rows)

    @property
    def validation_data(self) -> MeasurementSet | None:
        """The held-out poses: the rest of the data after a selection, or the data given as
        ``validation``; None if there are none. In the robot frame."""
        return self.validation if self.validation is not None else validation_set(self.run)

    @property
    def repeated_validation_rows(self) -> tuple[int, ...]:
        """The validation rows measured at the joints of an identification pose: their
        errors are not independent of the fit (a pose measured several times, some of its
        repeats selected; or the identification file given as the validation file too).
        0-based rows of the measurements after a selection, of the ``validation`` data
        given to :func:`identify` otherwise; empty without validation poses."""
        identified = self.run.prepared.measurements.joints[list(self.run.identification_rows)]
        if self.selection_settings is not None:
            joints = self.run.prepared.measurements.joints
            rows: list[int] = list(self.run.validation_rows)
        elif self.validation is not None:
            joints, rows = self.validation.joints, list(range(len(self.validation)))
        else:
            return ()
        return tuple(int(i) for i in rows if np.any(
            np.max(np.abs(identified - joints[i]), axis=1) <= REPEATED_JOINTS_TOLERANCE))

    @property
    def copied_identification_rows(self) -> tuple[int, ...]:
        """Identification rows (0-based, of the measurements) equal in every joint and
        measured value to an earlier identification row: a row pasted twice, counted twice
        (a pose measured again gives other values, within its noise)."""
        data = self.run.prepared.measurements
        rows = list(self.run.identification_rows)
        # a marker not seen (NaN) compares equal to another not seen
        parts = [data.joints[rows],
                 np.nan_to_num(data.positions[rows].reshape(len(rows), -1), nan=np.inf)]
        if data.rotations is not None:
            parts.append(data.rotations[rows].reshape(len(rows), -1))
        _, first = np.unique(np.column_stack(parts), axis=0, return_index=True)
        kept = set(first.tolist())
        return tuple(rows[k] for k in range(len(rows)) if k not in kept)

    def _copied_rows_warning(self) -> str | None:
        copied = self.copied_identification_rows
        if not copied:
            return None
        lines = self.run.prepared.measurements.line_numbers
        named = ", ".join(str(lines[i]) for i in copied[:MAX_NAMED_ROWS]) + (
            f" (and {len(copied) - MAX_NAMED_ROWS} more)" if len(copied) > MAX_NAMED_ROWS
            else "")
        several = len(copied) > 1
        return (f"{self.measurements.source}: {len(copied)} identification "
                f"{'rows repeat' if several else 'row repeats'} "
                f"an earlier row exactly, joints and measured values (line"
                f"{'s' if several else ''} {named}): a copy counts twice in the fit "
                "and makes its standard errors optimistic; remove the copies (a pose measured "
                "again gives other values)")

    @cached_property
    def held_markers(self) -> tuple[HeldMarker, ...]:
        """The marker coordinates the data cannot identify (N), each held at its start value
        (guessed from the data unless `start` gives it) with the identified parameters that
        absorb it (a SCARA's marker z and base_z: :mod:`calibkit.identification.held_markers`);
        empty for pose data and when every marker coordinate is identified."""
        result = self.result
        if not result.space.marker_ids:
            return ()
        return held_markers(result.space, self.identification_data, result.estimate,
                            result.free, result.structural.not_identifiable,
                            [name for name, _ in self.options.start])

    @cached_property
    def warnings(self) -> tuple[str, ...]:
        """What to look at in this fit, one line each (:func:`identify` and :func:`calibrate`
        emit each as a :class:`~calibkit.errors.CalibkitWarning`; the command line prints
        them; summary.json lists them): a residual far beyond any model error or noise, an
        error the model cannot represent that the complete model would, understated sigmas,
        a fit several times what stated sigmas predict, blunders, a barely moving joint, a
        parameter that stands in for a fixed one, too few redundant equations, held-out
        poses that miss by far, a compliance that is not physical, a URDF mount under
        another gravity than the fit's, validation poses that repeat selected ones,
        identification rows pasted twice."""
        result = self.result
        indicator = result.model_error
        check = self.complete_model_check
        gross = None if indicator is None else indicator.gross_warning
        repeated = self.repeated_validation_rows
        press = self.press_left_out_warning

        def of_file(text: str | None) -> str | None:
            # a warning naming the measurement file's lines names the file
            return None if text is None else f"{self.measurements.source}: {text}"

        def robust(text: str | None) -> str | None:
            # a robust fit's residual scale against the file's sigmas is of the file too
            return text if result.loss == "linear" else of_file(text)

        found = [lines_left_out_warning(self.measurements),
                 None if self.validation is None else lines_left_out_warning(self.validation),
                 gross, result.large_residual_warning, self._copied_rows_warning(),
                 None if check is None else check.warning,
                 press,
                 # what PRESS left out explains the residual those would blame on the sigmas
                 robust(self._understated_sigmas_warning) if press is None else None,
                 result.overstated_sigmas_warning,
                 # a model error the complete-model check names may explain the
                 # orientations' excess (review r222b)
                 None if indicator is None else indicator.orientation_sigmas_warning_beside(
                     check is not None and check.explains_orientation,
                     check is not None and check.explains_position),
                 # a gross fit names its dominant pose in its own hints
                 of_file(result.gross_outliers_warning) if gross is None else None,
                 # after the blunders it names: they may be what the fit leaves
                 result.stated_sigma_warning if press is None else None,
                 None if result.serial_correlation is None else
                 of_file(result.serial_correlation.warning),
                 result.barely_moving_warning, result.stand_in_warning,
                 result.idle_fixed_warning,
                 result.few_equations_warning,
                 result.pooled_factor_warning,
                 self._worse_than_start_warning,
                 self._press_on_few_poses_warning,
                 self._markers_in_few_poses_warning,
                 # a gross fit's warning already names another robot among its causes
                 self._far_from_urdf_warning if gross is None else None,
                 held_markers_warning(self.held_markers, self._point_is_tool),
                 self._tip_orientation_warning,
                 None if self.validation_outliers is None else self.validation_outliers.warning,
                 None if self.extrapolation is None else self.extrapolation.warning,
                 self._past_range_warning,
                 *([] if result.compliance is None else result.compliance.warnings),
                 None if self.gravity_tilt_check is None else self.gravity_tilt_check.warning,
                 None if result.space.gravity is None else result.space.gravity.mount_note,
                 self._urdf_without_gains_warning(),
                 None if not repeated else (
                     f"{len(repeated)} of the {len(self.validation_data or ())} validation "
                     "poses repeat the joints of an identification pose (a pose measured more "
                     "than once, or the identification file given for validation too): their "
                     "errors are not independent of the fit, and the validation RMS is "
                     "optimistic")]
        return tuple(w for w in found if w is not None)

    def joint_gains_in_urdf_note(self) -> str | None:
        """That calibrated.urdf leaves the non-zero joint gains out (since 0.2.26; in its
        comment and summary.json's ``calibrated_urdf.joint_gains_left_out``), and how far
        its tool then is from the calibrated model's at the identification poses."""
        gains = self.joint_gains()
        note = None if gains is None else joint_gain_note(gains)
        gap = self._urdf_without_gains_m
        if note is None or gap is None:
            return note
        return (f"{note}; they move the tool {gap[0] * 1e3:.4g} mm RMS ({gap[1] * 1e3:.4g} "
                "mm at most) at the identification poses")

    @cached_property
    def _urdf_without_gains_m(self) -> tuple[float, float, float] | None:
        """(RMS, largest) distance (m) of the tool point (each marker's, for marker data)
        between the calibrated model with and without its joint gains (its compliances, if
        any, in both: the gains' own share) over the identification poses, and the fit's own
        position RMS there (m); None without non-zero gains."""
        gains = self.joint_gains()
        if gains is None or not np.any(gains):
            return None
        problem, estimate = self._identification_problem, self.result.estimate
        without = np.array(estimate, dtype=float)
        without[problem.space.gain_indices] = 0.0
        fitted = problem.predict(estimate).positions
        gap = np.linalg.norm(fitted - problem.predict(without).positions, axis=-1)
        residual = np.linalg.norm(problem.measurements.positions - fitted, axis=-1)
        seen = problem.measurements.seen_mask()
        return (float(np.sqrt(np.mean(gap ** 2))), float(gap.max()),
                float(np.sqrt(np.mean(residual[seen] ** 2))))

    def _urdf_without_gains_warning(self) -> str | None:
        """A warning where calibrated.urdf alone (without the gains) is more than
        URDF_GAIN_GAP_RATIO times the fit's own position RMS from the calibrated model at the
        identification poses (review r226 M4: 1.60 mm where a calibration without gains
        gave a URDF of 0.73 mm)."""
        gap = self._urdf_without_gains_m
        if gap is None or not gap[0] > URDF_GAIN_GAP_RATIO * gap[2]:
            return None
        return (f"calibrated.urdf cannot hold the joint gains, which move the tool "
                f"{gap[0] * 1e3:.3g} mm RMS ({gap[1] * 1e3:.3g} mm at most) at the "
                f"identification poses, {gap[0] / gap[2]:.3g} times the fit's position RMS "
                f"({gap[2] * 1e3:.3g} mm): the URDF alone is off by that much; use the "
                "calibration through calibkit (fk, ik, correct apply the gains) or multiply "
                "each commanded joint by 1 + gain; a calibration without `joint_gains` gives "
                "the URDF that fits best on its own")

    @cached_property
    def tip_orientation_std_rad(self) -> np.ndarray | None:
        """Position data: per identification pose (at most 200), the standard error (rad) of
        the calibrated tip frame's orientation, which positions fix loosely
        (:mod:`calibkit.identification.tip_orientation`); None for pose data."""
        result = self.result
        if self.measurements.kind is not MeasurementKind.POSITION:
            return None
        return tip_orientation_std_rad(
            self.run.prepared.chain, result.space.chain_values(result.estimate),
            np.asarray(result.free), result.covariance, self.identification_data.joints)

    @cached_property
    def tip_orientation_turns(self) -> dict[str, float] | None:
        """Position data: the parameters not identified whose error turns the calibrated tip
        frame, {name: rad per rad or rad per m, RMS over the identification poses}, beyond
        what the fit absorbs (:func:`~calibkit.identification.tip_orientation.\
unidentified_turns`); None for pose data."""
        if self.measurements.kind is not MeasurementKind.POSITION:
            return None
        result = self.result
        turns = unidentified_turns(result.space, result.estimate, np.asarray(result.free),
                                   self.identification_data)
        return {result.space.table[k].name: turn for k, turn in turns.items()}

    @property
    def _tip_orientation_warning(self) -> str | None:
        std = self.tip_orientation_std_rad
        return None if std is None else tip_orientation_warning(
            std, self.robot.chain.tip_name, self.tip_orientation_turns,
            bool(self.result.space.marker_ids) and not self._point_is_tool)

    def _emit_warnings(self) -> Calibration:
        for text in self.warnings:
            warnings.warn(text, CalibkitWarning, stacklevel=3)
        return self

    @property
    def base_identified(self) -> bool:
        """Whether the fit identified the base (neither a registration nor ``base_known``):
        the calibrated model's reference frame is then the measurement frame (the
        tracker's), and its poses (:meth:`model`; ``forward_kinematics``,
        ``inverse_kinematics`` and ``correct`` with :attr:`values`) are in that frame, not
        the robot's (:attr:`base_T_reference` maps them)."""
        return bool(self.run.prepared.identify_base)

    @property
    def base_T_reference(self) -> pin.SE3:
        """The calibrated model's reference frame (where its poses are) in the robot's base
        frame, m: the measurement frame the fit found where it identified the base
        (``calibkit_measurement`` of :meth:`to_urdf`), else the identity (the data were in
        the robot's frame, or a registration put them there). A pose of the model in the
        robot's base frame is ``base_T_reference * pose``."""
        if not self.base_identified:
            return pin.SE3.Identity()
        estimate = self._point_in_tool(self.result.estimate)
        return base_T_measurement(self.run.prepared.chain,
                                  self.result.space.chain_values(estimate), self.robot.chain)

    def to_urdf(self, comment: str | None = None) -> CalibratedUrdf:
        """The robot's own URDF with the calibrated joint origins and the added measurement,
        tool and marker frames (:mod:`calibkit.export.calibrated_urdf`); ``comment``: text
        for the file's comment (default: the model's name)."""
        if comment is not None and (not isinstance(comment, str)
                                    or _XML_UNSAFE.search(comment)):
            raise InvalidOption("comment", comment, "None or text an XML comment can hold (no "
                                "control characters but tab and line breaks)",
                                shown=described(comment) if not isinstance(comment, str)
                                else None)
        result = self.result
        estimate = self._point_in_tool(result.estimate)
        return calibrated_urdf(self.robot, self.run.prepared.chain,
                               result.space.chain_values(estimate),
                               result.space.marker_offsets(estimate),
                               result.space.marker_ids,
                               comment=f"{result.model} model" if comment is None else comment,
                               base_identified=self.run.prepared.identify_base,
                               joint_gains=self.joint_gains())

    def summary(self, inputs: dict[str, str] | None = None) -> dict:
        """The content of summary.json (``inputs``: role -> path of files read that the
        calibration cannot know itself; see :meth:`files`)."""
        return calibration_summary(self, input_files(inputs))

    def files(self, inputs: dict[str, str] | None = None,
              report: bool = True,
              wording: Callable[[str], str] | None = None) -> dict[str, str]:
        """{file name: text} of the output folder of ``calibkit identify`` / ``calibrate``;
        summary.json's ``inputs`` (path and SHA-256 of each file the run read) has the
        measurement and validation files and a URDF robot's file, and the ``inputs``
        ({role: path}) that the calibration cannot know itself (a registration file).
        ``wording`` rewrites the warnings written (the command line's option names)."""
        return calibration_files(self, input_files(inputs), flag("report", report), wording)

    def save(self, out_dir: str | Path, inputs: dict[str, str] | None = None,
             report: bool = True, protected: tuple[str | Path, ...] = (),
             wording: Callable[[str], str] | None = None) -> dict:
        """Write :meth:`files` as the folder ``out_dir``, whole or not at all; none of the
        ``inputs`` or ``protected`` files may be replaced. Returns the summary."""
        return save_calibration(self, out_dir, input_files(inputs), flag("report", report),
                                protected, wording)


# what XML 1.0 cannot hold (it allows tab, LF, CR, U+0020..U+D7FF, U+E000..U+FFFD and the
# planes above): lxml refuses a comment with one
_XML_UNSAFE = re.compile("[^\t\n\r\u0020-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


# calibrated.urdf without the joint gains farther than this many times the fit's position
# RMS from the calibrated model at the identification poses is warned of
URDF_GAIN_GAP_RATIO = 2.0


def _read_only(array: np.ndarray) -> np.ndarray:
    """``array`` (a fresh one) made read-only: a result edited in place (``cal.values[i] +=
    ...``) would change nothing, silently; it is an error instead."""
    array.setflags(write=False)
    return array


def folded_base_std_error(chain, result: IdentificationResult,
                          onto: pin.SE3 | None = None) -> np.ndarray:
    """Standard errors of base_x..base_rz after the guessed base is folded into them:
    sqrt(diag(J C J^T)), J the fold's Jacobian, C the covariance of the identified base
    parameters (zero for those that were not free)."""
    index = [result.space.table.index(n) for n in BASE_NAMES]
    free = list(result.free)
    covariance = np.zeros((6, 6))
    for a, i in enumerate(index):
        for b, k in enumerate(index):
            if i in free and k in free:
                covariance[a, b] = result.covariance[free.index(i), free.index(k)]
    jacobian = fold_base_jacobian(chain, result.estimate[: result.space.n_chain], onto)
    return np.sqrt(np.diag(jacobian @ covariance @ jacobian.T))


def _run_arguments(robot: object, measurements: object, options: object,
                   progress: object, check_joint_limits: object
                   ) -> tuple[Robot, IdentifyOptions, bool]:
    """What :func:`identify` and :func:`calibrate` share, checked: the robot, the
    measurements (joints within the limits unless ``check_joint_limits`` is False), the
    options (None: the defaults) with their compliance set-up, and ``progress``."""
    robot = robot_argument(robot)
    check_urdf_writable(robot)  # before the fit, not when the result is saved
    measured = measurements_argument(robot, measurements, "measurements")
    refuse_copied_markers(measured, "measurements")
    limits = flag("check_joint_limits", check_joint_limits)
    if limits:
        measurements_within_limits(robot, measured, "measurements")
    options = IdentifyOptions() if options is None else options
    instance("options", options, IdentifyOptions)
    checked: IdentifyOptions = options  # type: ignore[assignment]  # checked above
    compliance_argument(checked.compliance)
    progress_argument(progress)
    return robot, checked, limits


def measured_points(data: MeasurementSet) -> str:
    """What position data measure, in words ("" for pose data): the end-effector frame's
    point (x, y, z columns) or numbered markers."""
    if data.kind is not MeasurementKind.POSITION:
        return ""
    if data.point_is_frame:
        return "the end-effector frame's point (columns x, y, z)"
    ids = sorted(data.marker_ids)
    return "marker" + ("s " if len(ids) > 1 else " ") + ", ".join(str(k) for k in ids) + \
        " (columns x1, y1, z1, ...)"


def identify(robot: Robot, measurements: MeasurementSet,
             options: IdentifyOptions | None = None, *,
             registration: pin.SE3 | Registration | None = None, base_known: bool = False,
             validation: MeasurementSet | None = None,
             validation_payload_mass_kg: float | None = None,
             validation_payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0),
             parameter_selection: ParameterSelection | str = ParameterSelection.QR,
             progress: Progress | None = None, warn: bool = True,
             check_joint_limits: bool = True) -> Calibration:
    """Identify ``options.model`` from every pose of ``measurements``; ``validation``
    (measured like them) gives the held-out RMS. Joint values of either far outside the
    limits (degrees given as radians) are an error, as in a file, unless
    ``check_joint_limits`` is False. ``validation_payload_mass_kg`` (kg, centre
    of mass ``validation_payload_com_tip_m`` in m in the tip frame): the payload the
    ``validation`` poses were measured with, when it is not the identification's
    (``options.compliance.setup``'s; a second payload session, the check of a compliance
    calibration), under the gravity the compliances were identified with; it needs
    ``validation`` and compliances. ``parameter_selection`` "press": forward
    selection of the model's parameters by the leave-one-pose-out error. ``registration``:
    where the measurement frame is in the robot's (``robot_T_measurement``, or ``register``'s
    :class:`Registration`); ``base_known``: the measurements are in the robot's frame.
    ``warn``: emit :attr:`Calibration.warnings` as CalibkitWarnings (False: no checks run
    until asked for; the complete-model check of a thesis fit takes 0.3 s on 100 poses, a
    loop of fits may not want it)."""
    robot, options, limits = _run_arguments(robot, measurements, options, progress,
                                            check_joint_limits)
    warn = flag("warn", warn)
    registration_covariance = registration_covariance_of(registration)
    registration = registration_transform(registration)
    frame = measurement_frame(registration, base_known, options)
    payload_mass_kg, payload_com_tip_m = validation_payload_argument(
        validation_payload_mass_kg, validation_payload_com_tip_m, validation, options.compliance)
    if validation is not None:
        validation = measurements_argument(robot, validation, "validation")
        refuse_copied_markers(validation, "validation")
        if limits:
            measurements_within_limits(robot, validation, "validation")
        if validation.kind is not measurements.kind:
            raise InputError(f"validation data are {validation.kind.value} measurements, the "
                             f"identification data {measurements.kind.value}",
                             file=validation.source)
        if measured_points(validation) != measured_points(measurements):
            raise InputError(f"validation data measure {measured_points(validation)}, the "
                             f"identification data {measured_points(measurements)}: the "
                             "held-out poses must measure the same points in the same "
                             "columns (the frame's point is the tool, a marker an offset; "
                             "rename the columns if they are the same point)",
                             file=validation.source)
        check_length_scale(robot, validation)  # as the identification data: m read as mm
        if frame is not None:
            validation = in_robot_frame(validation, frame)
    run = calibrate_workflow(robot, measurements, None, options, frame, parameter_selection,
                             progress)
    calibration = Calibration(robot, measurements, run, options,
                              choice(ParameterSelection, "parameter_selection",
                                     parameter_selection), registration, validation,
                              registration_covariance=registration_covariance,
                              validation_payload_mass_kg=payload_mass_kg,
                              validation_payload_com_tip_m=payload_com_tip_m)
    return calibration._emit_warnings() if warn else calibration


def calibrate(robot: Robot, measurements: MeasurementSet, select: int | SelectionSettings,
              options: IdentifyOptions | None = None, *,
              registration: pin.SE3 | Registration | None = None, base_known: bool = False,
              parameter_selection: ParameterSelection | str = ParameterSelection.QR,
              progress: Progress | None = None, warn: bool = True,
              check_joint_limits: bool = True) -> Calibration:
    """Thesis chapter 6: select ``select`` poses (a count, or full settings) on the Jacobian
    of the start model, identify on them, validate on the rest (``registration``,
    ``base_known``, ``warn`` and ``check_joint_limits`` as for :func:`identify`)."""
    robot, options, _ = _run_arguments(robot, measurements, options, progress,
                                       check_joint_limits)
    warn = flag("warn", warn)
    settings = select if isinstance(select, SelectionSettings) else \
        SelectionSettings(count=integer("select", select, 1), model=options.model)
    registration_covariance = registration_covariance_of(registration)
    registration = registration_transform(registration)
    frame = measurement_frame(registration, base_known, options)
    run = calibrate_workflow(robot, measurements, settings, options, frame,
                             parameter_selection, progress)
    # what the selection used: the identification's model, compliances and joint gains (the
    # workflow designs for them whatever ``select`` says; a record of ``select``'s own had
    # said "thesis" and "none" of a complete model's selection with gains)
    settings = replace(settings, model=options.model, compliance=options.compliance.joints,
                       joint_gains=options.joint_gains)
    calibration = Calibration(robot, measurements, run, options,
                              choice(ParameterSelection, "parameter_selection",
                                     parameter_selection), registration, None, settings,
                              registration_covariance)
    return calibration._emit_warnings() if warn else calibration
