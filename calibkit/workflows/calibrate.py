"""Thesis chapter 6 on measured data: select M poses with the modified DETMAX (Jacobian at the
start model), identify on them, validate on the rest.

With ``options.compliance`` the gravity model of the robot is built once (``gravity_model``),
the selection's design has the compliance columns, and the identification fits them."""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np
import pinocchio as pin

from calibkit.errors import (
    CalibkitError,
    CalibkitWarning,
    InputError,
    NoConvergence,
    NumericalError,
    choice,
)
from calibkit.identification.compliance import gravity_model
from calibkit.identification.identify import (
    LARGE_MODEL_ERROR_RATIO,
    IdentificationResult,
    IdentifyOptions,
    barely_moving_phrase,
    identify,
)
from calibkit.identification.initial_guess import joints_phrase, on_trailing_axes
from calibkit.identification.models import Model
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings, solve
from calibkit.identification.stepwise import forward_selection
from calibkit.measurements import MeasurementKind, MeasurementSet, refuse_markers_never_seen
from calibkit.model.segment_change import ANOTHER_FRAME_M, ANOTHER_FRAME_RAD, set_up_change
from calibkit.robots.registry import Robot
from calibkit.selection.select import PoseSelection, SelectionSettings, select_poses
from calibkit.units import m_to_mm
from calibkit.workflows.prepare import PreparedProblem, prepare


@dataclass(frozen=True, eq=False)
class CalibrationRun:
    """What a calibration workflow produced: the prepared problem, the selection (if any), the
    row split, the identification and the parameter vector before calibration."""
    prepared: PreparedProblem
    selection: PoseSelection | None
    identification_rows: list[int]
    validation_rows: list[int]
    result: IdentificationResult
    # the nominal robot with only its set-up (base frame when identified, marker offsets)
    # fitted to the identification poses: what "before calibration" means
    before: np.ndarray


def payload_rows_checked(measured: MeasurementSet, options: IdentifyOptions
                         ) -> tuple[MeasurementSet, IdentifyOptions]:
    """(data, options) for data stating each pose's payload (payload_kg, ...): with one
    payload in every row, the run's payload (the options' set-up, as a stated payload is
    recorded and checked at use) and the data without per-row payloads; with two or more,
    as they are (the fit then has the links' gravity parameters). An InputError for such
    data together with a payload for the run (which one holds?), and a CalibkitWarning for
    two or more payloads and no compliance asked for (the payloads change nothing in a
    geometric fit, whose floor their deflection then is)."""
    payloads = measured.payloads
    if payloads is None:
        return measured, options
    if options.compliance.setup.has_payload:
        raise InputError("the data state each pose's payload (payload_kg); a payload for "
                         "the run as well (`payload_mass_kg`) is ambiguous: leave it out",
                         file=measured.source)
    if not options.compliance.enabled and payloads.n_payloads > 1:
        warnings.warn(f"{measured.source}: the poses were measured with "
                      f"{payloads.n_payloads} payloads (payload_kg), which a geometric fit "
                      "does not use: their deflections are left in its residual; identify "
                      "the joints' compliances (`compliance`)", CalibkitWarning, stacklevel=3)
    distinct, _ = payloads.sessions()
    if len(distinct) != 1:
        return measured, options
    mass, com = distinct[0]
    setup = replace(options.compliance.setup, payload_mass_kg=mass, payload_com_tip_m=com)
    return replace(measured, payloads=None), replace(
        options, compliance=replace(options.compliance, setup=setup))


def fit_setup(prepared: PreparedProblem, rows: list[int]) -> np.ndarray:
    """The start vector with the base (when it is identified) and the marker offsets fitted
    to the poses ``rows`` by least squares, the robot's geometry kept nominal."""
    data = prepared.measurements.subset(rows)
    refuse_markers_never_seen(data, "identification pose")
    space = ParameterSpace.build(prepared.chain, data.fitted_marker_ids, prepared.gravity,
                                 data.payloads, prepared.space.n_link_inertial > 0,
                                 prepared.joint_gains)
    free = [i for i, p in enumerate(space.table)
            if (p.link == "base" and prepared.identify_base) or p.link.startswith("marker")]
    if not free:
        return prepared.start.copy()
    problem = CalibrationProblem(space, data)
    return solve(problem, prepared.start, free, SolverSettings(max_iterations=100)).values


class ParameterSelection(StrEnum):
    """Which parameters are identified: every identifiable one of the model (QR), or those
    the leave-one-pose-out error of the identification data keeps (PRESS)."""

    QR = "qr"
    PRESS = "press"


def identify_prepared(prepared: PreparedProblem, rows: list[int], options: IdentifyOptions,
                      parameter_selection: ParameterSelection | str = ParameterSelection.QR,
                      progress: Callable[[int], None] | None = None) -> IdentificationResult:
    """``parameter_selection`` "press": forward selection from ``offsets`` within the model
    (``progress(1)`` after each of its trial fits)."""
    options = replace(options, identify_base=prepared.identify_base)
    data = prepared.measurements.subset(rows)
    if choice(ParameterSelection, "parameter_selection",
              parameter_selection) is ParameterSelection.PRESS:
        return forward_selection(prepared.chain, data, options, prepared.start, "offsets",
                                 options.model, progress=progress,
                                 gravity=prepared.gravity).result
    return identify(prepared.chain, data, options, initial=prepared.start,
                    gravity=prepared.gravity)


def calibrate(robot: Robot, measured: MeasurementSet, selection: SelectionSettings | None,
              options: IdentifyOptions, robot_T_measurement: pin.SE3 | None,
              parameter_selection: ParameterSelection | str = ParameterSelection.QR,
              progress: Callable[[int], None] | None = None) -> CalibrationRun:
    """``selection`` None: identify on all poses (``calibkit identify``); ``progress(1)``
    after each trial fit of the PRESS selection."""
    measured, options = payload_rows_checked(measured, options)
    prepared = prepare(robot, measured, robot_T_measurement, options.start,
                       gravity_model(robot, options.compliance, warn=False),  # in its warnings
                       bool(options.gain_joint_indices(robot.chain.n_joints)))
    n = len(measured)
    chosen = None
    if selection is None:
        rows = list(range(n))
    else:
        if selection.count >= n:
            raise InputError(f"selecting {selection.count} poses (`select`) leaves no validation "
                             f"pose among the {n} measured poses", file=measured.source)
        chosen = select_poses(prepared.space, prepared.measurements,
                              replace(selection, model=options.model,
                                      compliance=options.compliance.joints,
                                      joint_gains=options.joint_gains),
                              prepared.start, prepared.identify_base)
        rows = chosen.run.rows
    identification_rows = set(rows)  # once: rebuilt per pose, 100,000 poses took minutes
    validation = [i for i in range(n) if i not in identification_rows]
    result = identify_prepared(prepared, rows, options, parameter_selection, progress)
    if not result.converged or implausible_fit(robot.name, result.space, result.estimate):
        on_axes = markers_on_axes(prepared)
        if on_axes is not None:  # a fit that wandered from markers on the last joints' axes
            retry = identify_prepared(on_axes[0], rows, options, parameter_selection, progress)
            if retry.converged and implausible_fit(robot.name, retry.space,
                                                   retry.estimate) is None:
                prepared, result = on_axes[0], retry
            elif len(on_axes[1]) > 1:
                raise point_on_axes_error(measured, on_axes[1], result)
    if not result.converged:
        # a fit that wandered off to values no calibration gives: another robot's data,
        # frame or units, not too few iterations
        wandered = implausible_fit(robot.name, result.space, result.estimate, stopped=True)
        if wandered is not None:
            hint = orientation_columns_hint(robot, measured, robot_T_measurement, rows,
                                            options, result, prepared)
            raise wandered if hint is None else NumericalError(f"{hint}; {wandered}")
        joints = result.barely_moving_joints
        if joints:  # what such a joint alone excites drifts: no budget makes the fit settle
            phrase, named = barely_moving_phrase(joints, "the data")
            advice = (f"{phrase}: add poses that move {named}, or add the parameters of the "
                      "links next to it to `fixed`")
        else:
            advice = ("raise `max_iterations`, loosen `ftol`/`xtol`, or check the data's "
                      "units and frame")
        raise NoConvergence(
            f"no convergence after {result.iterations} iterations ({result.message}); "
            f"{advice}", iterations=result.iterations, solver_message=result.message)
    hint = orientation_columns_hint(robot, measured, robot_T_measurement, rows, options,
                                    result, prepared)
    moved = known_base_moved(prepared, result.space.chain_values(result.estimate),
                             () if result.model_error is None else result.model_error.hints)
    if moved is not None:
        # orientations of another convention pull the base too: say so first
        raise moved if hint is None else InputError(
            f"{hint}; {str(moved).removeprefix(f'{moved.file}: ')}", file=moved.file)
    if hint is not None:
        # the positions fit within POSITIONS_FIT_RATIO of the noise and the poses over
        # ORIENTATION_CHECK_RATIO (over ten times as much), which no model the complete one
        # meets either: where the orientations miss by more than any sensor's noise
        # (ORIENTATION_COLUMNS_WRONG_MRAD) or pull the links to values no calibration gives,
        # the orientation columns are wrong, an input error (review r224 F3: R^T fitted to
        # 48 mm, 1,580 times the noise, exit 0 and a calibration written; review r223b: a
        # quaternion stored x, y, z, w exited 3 blaming "its frame, units or columns");
        # below, noisy orientations with sigmas far too small are as likely, and the hint
        # is a warning (review r224b H1: 3.5-20 mrad of an IMU or camera beside a tracker's
        # 0.02 mm had been refused as another convention)
        implausible = implausible_fit(robot.name, result.space, result.estimate,
                                      result=result)
        if implausible is not None or orientation_rms_mrad(result) > \
                ORIENTATION_COLUMNS_WRONG_MRAD:
            raise InputError(hint if implausible is None else f"{hint}; {implausible}",
                             file=measured.source)
        if result.model_error is not None:
            result = replace(result, model_error=replace(result.model_error, hints=(
                *result.model_error.hints, f"{hint}; or the orientations are noisier than "
                "their sigmas say (state theirs: `sigma_rotation_rad`, or sgx, sgy, sgz)")))
    return CalibrationRun(prepared, chosen, rows, validation, result,
                          fit_setup(prepared, rows))


# a pose fit leaving this many times the noise is looked at once more, by its positions alone
ORIENTATION_CHECK_RATIO = 30.0
# orientations the fit misses by more than this (mrad, RMS of the rotation error's angle) are
# no sensor's noise (an IMU's or a camera's pose: 3-20 mrad): with the positions fitting,
# the orientation columns are of another convention (R^T, Euler orders: hundreds of mrad to
# radians), an input error
ORIENTATION_COLUMNS_WRONG_MRAD = 100.0
# ... and the positions fitting within this many times the noise put the error in the
# orientation columns
POSITIONS_FIT_RATIO = 3.0


def orientation_rms_mrad(result: IdentificationResult) -> float:
    """The fit's training orientation RMS (mrad; 0 for position data)."""
    indicator = result.model_error
    if indicator is None or indicator.training_orientation_rms_mrad is None:
        return 0.0
    return float(indicator.training_orientation_rms_mrad)


def orientations_weighed_out(result: IdentificationResult) -> bool:
    """Whether the fit's orientation sigma, estimated (``variance_components``), was held by
    VCE_SIGMA_LIMIT above the data's: the orientations miss by that much more than the
    positions, and the fit weighed them out (R^T without sigmas: the positions at 2 times
    the noise, 1.8 rad of orientation left)."""
    components = result.variance_components
    return components is not None and "orientation" in components.limited and \
        components.factors[1] > components.factors[0]


def orientation_columns_hint(robot: Robot, measured: MeasurementSet,
                             robot_T_measurement: pin.SE3 | None, rows: list[int],
                             options: IdentifyOptions, result: IdentificationResult,
                             prepared: PreparedProblem) -> str | None:
    """For pose data whose fit leaves more than ORIENTATION_CHECK_RATIO times the noise: the
    same fit of the positions alone; if they fit (within POSITIONS_FIT_RATIO), the
    orientations are what disagrees, the most common mistake with real data being another
    Euler convention (a reviewer's intrinsic X-Y-Z angles: 41 mm, 1,260 times the noise, and
    a generic hint; the positions alone fit to 0.031 mm), unless the complete model's fit of
    the poses (``prepared``) reaches within POSITIONS_FIT_RATIO of the noise too: no model
    meets orientations of another convention, and the fit of this one stopped short. None
    otherwise."""
    indicator = result.model_error
    if indicator is None or measured.rotations is None or \
            not (indicator.ratio > ORIENTATION_CHECK_RATIO or orientations_weighed_out(result)
                 or orientation_rms_mrad(result) > ORIENTATION_COLUMNS_WRONG_MRAD):
        return None
    positions = replace(measured, kind=MeasurementKind.POSITION, rotations=None,
                        sigma_rotation=None, point_is_frame=True)
    try:
        alone = identify_prepared(prepare(robot, positions, robot_T_measurement, options.start,
                                          gravity_model(robot, options.compliance, warn=False),
                                          bool(options.gain_joint_indices(
                                              robot.chain.n_joints))),
                                  rows, options)
    except CalibkitError:
        return None
    if alone.model_error is None or not alone.model_error.ratio < POSITIONS_FIT_RATIO:
        return None
    if options.model != Model.COMPLETE:
        # orientations of another convention are met by no model; where the complete model
        # fits them the fit of this one stopped short of them (a local minimum of the thesis
        # model's tool parameters, a robot 50 mm / 50 mrad from its nominal: the
        # orientations had been blamed, review r223 numerics 1)
        try:
            complete = identify_prepared(prepared, rows, replace(options, model=Model.COMPLETE))
        except CalibkitError:
            complete = None
        if complete is not None and complete.model_error is not None and \
                complete.model_error.ratio < POSITIONS_FIT_RATIO and \
                not orientations_weighed_out(complete):
            return None
    return (f"the positions alone fit to {alone.model_error.training_position_rms_mm:.3g} mm "
            f"({alone.model_error.ratio:.3g} times the noise): the orientations disagree "
            "with them; check that gx, gy, gz are Z-Y-X Euler angles, R = Rz(gz) Ry(gy) "
            "Rx(gx), in rad (not X-Y-Z or roll-pitch-yaw of another order; qw, qx, qy, qz "
            "a unit quaternion), of the frame whose origin x, y, z are, and not the inverse "
            "rotation (tool in robot vs robot in tool: R^T for R), or identify the positions "
            "alone (without the orientation columns)")


def markers_on_axes(prepared: PreparedProblem
                    ) -> tuple[PreparedProblem, tuple[int, ...]] | None:
    """(``prepared`` started with its markers on the axes of the last joints, those joints
    (1-based)), when they all lie near the last joint's axis
    (:func:`~calibkit.identification.initial_guess.on_trailing_axes`: the wrist centre when
    they are near those of joints 4, 5 and 6 too); None otherwise."""
    space = prepared.space
    if not space.marker_ids:
        return None
    start = prepared.start.copy()
    moved = on_trailing_axes(prepared.chain, start[: space.n_chain],
                             start[space.marker_start:].reshape(-1, 3))
    if moved is None:
        return None
    offsets, joints = moved
    start[space.marker_start:] = offsets.ravel()
    return replace(prepared, start=start), joints


def point_on_axes_error(measured: MeasurementSet, joints: tuple[int, ...],
                        first: IdentificationResult) -> NumericalError:
    """The error for data whose measured points lie on the axes of several last ``joints``
    (where they cross: the wrist centre), when neither the fit from the start guess
    (``first``) nor the one from the point on those axes ends at a calibration: such a
    point does not move with those joints, so their offsets cannot be seen from it."""
    wandered = implausible_value(first.space, first.estimate)
    how = f" (it ends at {wandered})" if wandered is not None else \
        f" (no convergence after {first.iterations} iterations)" if not first.converged else ""
    points = "point lies" if len(first.space.marker_ids) == 1 else "points lie"
    return NumericalError(
        f"{measured.source}: the measured {points} on the axes of {joints_phrase(joints)}, "
        "so they do not move with those joints and "
        f"their offsets cannot be seen: the fit from the start guess wanders{how}, and the "
        "one from the point on those axes does not settle either; measure a point off "
        "those axes (a tool point or marker away from the wrist centre), or add those "
        "joints' parameters to `fixed`")


# With the base known, joint 1's frame farther than this from where the URDF puts it on the
# base link is not a calibration's millimetres and milliradians but another frame (the
# tracker's): a complete model's base parameters absorb it, and fit the data perfectly
KNOWN_BASE_MOVE_M = ANOTHER_FRAME_M
KNOWN_BASE_MOVE_RAD = ANOTHER_FRAME_RAD


def known_base_moved(prepared: PreparedProblem, values: np.ndarray,
                     hints: tuple[str, ...] = ()) -> InputError | None:
    """The error for a fit with the base known (the data in the robot frame) that moves
    joint 1's frame on the base link by more than KNOWN_BASE_MOVE_M or _RAD (chain
    ``values``, m and rad; a turn about and shift along joint 1's axis, its zero offset, not
    counted: ``model.segment_change``): the data are in another frame, or a blunder pulled
    the fit there (``hints`` of the fit's model error: one pose far above the others is
    named); None otherwise."""
    if prepared.identify_base:
        return None
    shift_m, turn_rad = set_up_change(prepared.chain, values)
    if shift_m <= KNOWN_BASE_MOVE_M and turn_rad <= KNOWN_BASE_MOVE_RAD:
        return None
    return InputError(
        f"with the base known (`base_known` or `registration`), the fit moves joint 1's frame "
        f"{m_to_mm(shift_m):.4g} mm and {turn_rad * 1e3:.4g} mrad from where the robot's model "
        f"puts it on the base link (more than {m_to_mm(KNOWN_BASE_MOVE_M):.0f} mm or "
        f"{KNOWN_BASE_MOVE_RAD * 1e3:.0f} mrad): the measurements are not in the robot's base "
        "frame; let calibkit identify the base (no `base_known`), or check the `registration`"
        + "".join(f"; or {hint}" for hint in hints if "by far the largest residual" in hint),
        file=prepared.measurements.source)


def validation_set(run: CalibrationRun) -> MeasurementSet | None:
    """The held-out poses of ``run`` (robot frame), or None when every pose was identified on."""
    if not run.validation_rows:
        return None
    return run.prepared.measurements.subset(run.validation_rows)



# a link parameter that ends implausible fewer than this many of its standard errors from
# its nominal value ran off along a direction the poses barely determine, not after wrong
# data: one marker on 37 real TIAGo postures left alpha8 0.52 rad off at 2.2 standard errors
# (1.45 mm RMS, no blunder); another robot's, sign-flipped or blundered data ended 15 to
# 150,000 standard errors away, or left blunders or a gross residual
WEAK_DIRECTION_SIGMAS = 3.0


def implausible_fit(robot_name: str, space: ParameterSpace, values: np.ndarray,
                    stopped: bool = False,
                    result: IdentificationResult | None = None) -> NumericalError | None:
    """The error for a fit at ``values`` where a link parameter takes a value no calibration
    of the robot gives (calibkit would not read it back), None if every one is plausible;
    ``stopped``: the fit stopped there without converging; ``result``: the converged fit
    (its table that of ``space``), whose standard errors tell a weak direction of the poses
    (:func:`weak_direction`) from data that are not of the robot."""
    found = implausible_value(space, values)
    if found is None:
        return None
    where = "the fit, stopped without converging, is at" if stopped else "the fit ends at"
    weak = None if stopped or result is None else weak_direction(result, values)
    if weak is not None:
        return NumericalError(f"{where} {found}, which no calibration of {robot_name} gives "
                              f"(calibkit would not read it back), {weak}")
    return NumericalError(
        f"{where} {found}, which no "
        f"calibration of {robot_name} gives (calibkit would not read it back): the "
        f"measurements are not of {robot_name}, or not in its frame, units or "
        "columns, or some are blunders (a robust `loss`, soft_l1 or huber, resists "
        "them)")


def implausible_indices(space: ParameterSpace, values: np.ndarray) -> list[int]:
    """The indices of the link parameters of ``values`` that no calibration gives."""
    return [index for index, value in enumerate(values[: space.n_chain])
            if not (space.table[index].plausible(value)
                    and space.table[index].plausible_deviation(value))]


def implausible_value(space: ParameterSpace, values: np.ndarray) -> str | None:
    """'theta4 = 0.880905 rad (nominal -0)' for the first link parameter of ``values`` that
    no calibration gives; None if every one is plausible."""
    for index in implausible_indices(space, values)[:1]:
        parameter = space.table[index]
        value = values[index]
        return (f"{parameter.name} = {parameter.to_file_unit(value):.6g} "
                f"{parameter.unit.file_unit} (nominal "
                f"{parameter.to_file_unit(parameter.nominal):.6g})")
    return None


def weak_direction(result: IdentificationResult, values: np.ndarray) -> str | None:
    """What to say of a converged fit at ``values`` that ran off along a direction the poses
    barely determine (:func:`weakly_determined`): the first implausible parameter's standard
    error (file unit) and the parameter it is most correlated with, the fit's position RMS
    (mm) and the way out; None for a fit that wrong data explain."""
    indices = weakly_determined(result, values)
    if not indices:
        return None
    table, free = result.space.table, list(result.free)
    first, column = table[indices[0]], free.index(indices[0])
    correlations = result.correlations()[column]
    partner = max((k for k in range(len(free)) if k != column),
                  key=lambda k: abs(correlations[k]), default=column)
    indicator = result.model_error
    leaves = "" if indicator is None else \
        f"; the fit leaves {indicator.training_position_rms_mm:.3g} mm RMS and no blunder"
    return (f"along a direction these poses barely determine ({first.name}'s standard error "
            f"there is {first.to_file_unit(result.std_error[indices[0]]):.3g} "
            f"{first.unit.file_unit}, its correlation with {table[free[partner]].name} "
            f"{correlations[partner]:.2f}{leaves}): the data need not be wrong; let "
            "`parameter_selection` press choose the parameters, add "
            f"{', '.join(table[i].name for i in indices)} to `fixed`, or add poses (or "
            f"markers) that determine {'it' if len(indices) == 1 else 'them'}")


def weakly_determined(result: IdentificationResult, values: np.ndarray) -> list[int]:
    """The implausible link parameters of a converged fit at ``values`` when every one of
    them is identified and ended fewer than WEAK_DIRECTION_SIGMAS standard errors from its
    nominal value, and the fit has no blunder and, where the standard errors take the
    stated sigmas as they are (a-priori), no large model error (at most
    LARGE_MODEL_ERROR_RATIO times the noise they predict); [] otherwise (the data are not
    the robot's, or hold blunders). With the variance factor a-posteriori the standard
    errors scale with the fit, and the ratio to a typed sigma that changes nothing else
    would decide alone (TIAGo: 0.3 mm typed, 3.3 times; 0.02 mm, 50 times; the same fit)."""
    indicator = result.model_error
    if not result.converged or result.blunders or (
            not result.variance_from_fit and indicator is not None
            and not indicator.ratio <= LARGE_MODEL_ERROR_RATIO):
        return []
    indices = implausible_indices(result.space, values)
    table, errors, free = result.space.table, result.std_error, set(result.free)
    weak = all(index in free and abs(table[index].deviation(values[index]))
               < WEAK_DIRECTION_SIGMAS * errors[index] for index in indices)
    return indices if weak else []
