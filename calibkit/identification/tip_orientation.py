"""How well position data fix the calibrated tip frame's orientation.

Positions of one point per pose (or of markers close together) barely see the parameters that
only turn the tip frame: the wrist's last twists and offsets are then fitted with standard
errors of many mrad, and the calibrated tip frame's orientation, which fk and correct use, can
be worse than the nominal robot's (an IRB 6600 calibrated on x, y, z data: 45 mrad off, from
7 mrad before). The orientation's standard error per pose is the propagation of the
identified parameters' covariance through the tip rotation's derivative, the orientation rows
of the analytic identification Jacobian (:mod:`calibkit.identification.kinematic_jacobian`).
That standard error takes the parameters that are not identified as exact. They stay at
their nominal values, and their own error comes on top: fully where positions cannot see it
(the tool frame's rotation about a measured point; with markers whose offsets are fitted, the
last joint's zero, which the offsets absorb), partly where the fit absorbs their effect on
the positions into parameters that turn the tip frame otherwise. :func:`unidentified_turns`
measures that share per parameter: a Z1 measured at one point on its last axis had a
standard error of 0.11 mrad and a true orientation error of 1.7 mrad, from theta6 and the
wrist's twists, each of about 1 mrad.
"""

from __future__ import annotations

import numpy as np

from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementSet
from calibkit.model.chain import KinematicChain

# poses the standard error is evaluated at (evenly spread over the data beyond this)
MAX_POSES = 200
# a tip orientation known to worse than this (RMS over the poses, rad) is warned of
WARN_RAD = 1e-3


def _evenly_spread(count: int) -> np.ndarray:
    """At most MAX_POSES of ``count`` rows, evenly spread."""
    return np.unique(np.linspace(0, count - 1, min(count, MAX_POSES)).astype(int))


def tip_orientation_std_rad(chain: KinematicChain, values: np.ndarray, free: np.ndarray,
                            covariance: np.ndarray, joints: np.ndarray) -> np.ndarray:
    """Per configuration of ``joints`` (at most MAX_POSES of them, evenly spread), the
    standard error (rad, the norm over the three axes) of the tip frame's orientation of the
    chain at ``values``, from the ``covariance`` of the ``free`` parameters (those of the
    chain; other columns, markers and compliances, are left out)."""
    free = np.asarray(free)
    chain_columns = np.flatnonzero(free < len(chain.table))
    if len(chain_columns) == 0 or len(joints) == 0:
        return np.zeros(0)
    q = np.asarray(joints)[_evenly_spread(len(joints))]
    # the tip's rotation-vector rate in the base frame per unit of each parameter
    derivative = KinematicJacobian(chain, values).evaluate(
        q, free[chain_columns]).jacobian[:, 3:, :]  # type: ignore[index]
    block = covariance[np.ix_(chain_columns, chain_columns)]
    variance = np.einsum("nij,jk,nik->n", derivative, block, derivative)
    return np.sqrt(np.maximum(variance, 0.0))


# an unidentified parameter whose error turns the calibrated tip frame by more than this, RMS
# over the poses (rad per rad, or rad per m: 0.1 mrad per mrad, or per mm, of its own error),
# leaves the orientation to the URDF's value for it (unidentified_turns)
TURN_PER_UNIT = 0.1


def unidentified_turns(space: ParameterSpace, values: np.ndarray, free: np.ndarray,
                       measurements: MeasurementSet) -> dict[int, float]:
    """Per chain parameter the calibration did not identify (fixed at its value in
    ``values``: not identifiable, fixed, or not in the model), how much an error of it turns
    the calibrated tip frame, rad per rad or rad per m: the RMS over the poses of
    ``measurements`` (at most MAX_POSES, evenly spread) of the tip rotation it causes less
    the one the fit brings in when it absorbs its effect on the positions (the weighted
    least-squares regression of its Jacobian column on the ``free`` ones); only those above
    :data:`TURN_PER_UNIT`.

    For a parameter the positions cannot see at all (the tool's rotation about the measured
    point) that is its whole turn of the tip frame; for one whose effect the fit absorbs
    (the last joint's zero, into fitted marker offsets, which turn nothing) nearly as much;
    for one absorbed by a parameter turning the tip frame alike (theta0 into the base's yaw)
    nothing."""
    free = np.asarray(free, dtype=int)
    unidentified = np.setdiff1d(np.arange(space.n_chain), free)
    if not len(unidentified) or not len(measurements):
        return {}
    data = measurements.subset(_evenly_spread(len(measurements)))
    problem = CalibrationProblem(space, data)
    columns = np.concatenate([free, unidentified])
    _, jacobian = problem.weighted(values, jacobian=True, columns=columns)
    fitted, left = jacobian[:, :len(free)], jacobian[:, len(free):]
    scale = np.linalg.norm(fitted, axis=0)
    scale[scale == 0.0] = 1.0
    absorbed = np.linalg.lstsq(fitted / scale, left, rcond=None)[0] / scale[:, None]
    # the tip rotation per unit of each column; marker offsets turn no frame (and a
    # compliance's deflection is left out: its torques vary by pose)
    turns = np.zeros((len(data), 3, len(columns)))
    chain = columns < space.n_chain
    turns[:, :, chain] = KinematicJacobian(space.chain, space.chain_values(values)).evaluate(
        data.joints, columns[chain]).jacobian[:, 3:, :]  # type: ignore[index]
    left_turn = turns[:, :, len(free):] - turns[:, :, :len(free)] @ absorbed  # (n, 3, u)
    rms = np.sqrt(np.mean(np.sum(np.square(left_turn), axis=1), axis=0))
    # a parameter whose effect the positions keep (not absorbed: fixed, or left out by the
    # model) is named too: its error shows in the residuals, but the model-error checks
    # need several times the noise to say so (a Z1 with alpha5 fixed and 1 mrad off: 0.87
    # mrad in the orientation, a training RMS 1.6 times the noise, no warning; review r218b)
    return {int(k): float(r) for k, r in zip(unidentified, rms) if r > TURN_PER_UNIT}


def tip_orientation_rms(std_rad: np.ndarray | None) -> float | None:
    """The RMS over the poses of :func:`tip_orientation_std_rad` (rad); None for none."""
    if std_rad is None or len(std_rad) == 0:
        return None
    return float(np.sqrt(np.mean(np.square(std_rad))))


# the rotations that all turn the tool frame alike (of MDH's frame L and of the tool
# transform): named together
_TOOL_ROTATIONS = ("alphaL", "thetaL", "tool_rx", "tool_ry", "tool_rz")


def _turns_text(turns: dict[str, float]) -> str:
    """``turns`` ({name: rad per rad or per m}) as "theta6 (1), ..." mrad per mrad or mm,
    the largest first (equal ones, to two digits, in the parameters' order), the tool
    frame's own rotations (of L and the tool) together; beyond eight, the first six and how
    many more."""
    tool = [name for name in turns if name in _TOOL_ROTATIONS]
    rest = [(name, turn) for name, turn in turns.items() if name not in tool]
    ordered = sorted(rest, key=lambda item: -float(f"{item[1]:.2g}"))
    shown = ordered if len(ordered) <= 8 else ordered[:6]
    parts = [f"{name} ({turn:.2g})" for name, turn in shown]
    if len(shown) < len(ordered):
        parts.append(f"{len(ordered) - len(shown)} more (parameters.json: "
                     "tip_orientation_not_fixed_by)")
    if tool:
        largest = max(turns[name] for name in tool)
        parts.append(f"the tool frame's own rotation ({', '.join(tool)}: {largest:.2g})")
    return ", ".join(parts)


def tip_orientation_warning(std_rad: np.ndarray, tip_name: str,
                            turns: dict[str, float] | None = None,
                            markers: bool = False) -> str | None:
    """The warning for position data whose calibrated tip orientation is known to worse
    than WARN_RAD (RMS over the poses), or that parameters not identified turn
    (``turns``, :func:`unidentified_turns` by name), or None. ``markers``: marker data
    (their offsets identified), which leave the tip frame's position at its nominal place
    relative to them too (:func:`unobserved_placement_warning`): said as well."""
    rms = tip_orientation_rms(std_rad)
    loose = rms is not None and rms > WARN_RAD
    if not loose and not turns:
        return None
    reasons = []
    if turns:
        reasons.append(f"the parameters the calibration does not identify, kept at the "
                       f"URDF's values (or those fixed), turn it by mrad per mrad (per mm) of "
                       f"their own error: {_turns_text(turns)}")
    if loose:
        assert rms is not None
        reasons.append(f"the identified parameters leave it {1e3 * rms:.3g} mrad RMS "
                       f"(standard error over the identification poses, "
                       f"{1e3 * float(std_rad.max()):.3g} mrad at worst)")
    position = "" if not markers else (
        "; the markers leave its position too at its nominal place relative to them (along "
        "and about the last joint's axis, and the tool): the positions of fk and correct "
        "carry up to that whole error (1 mm for a last link 1 mm off), which their predicted "
        "standard errors leave out")
    return (f"position data do not fix the orientation of the calibrated tip frame "
            f"'{tip_name}': {'; and '.join(reasons)}; so the orientations of fk and correct, "
            f"and a tool mounted later, carry their errors{position}; a 6-DoF probe "
            f"calibrates the {'pose' if markers else 'orientation'}")


def recorded_tip_orientation_warning(std_rad: float | None, source: str,
                                     turns: dict[str, float] | None = None) -> str | None:
    """The warning for parameters (``source``) whose record (parameters.json) states the tip
    orientation's standard error ``std_rad`` (rad, RMS) above WARN_RAD, or parameters not
    identified that turn the tip frame (``turns``, mrad per mrad or mm), or None: the
    orientations computed with them (fk, correct's targets) carry it."""
    loose = std_rad is not None and std_rad > WARN_RAD
    if not turns:
        if not loose:
            return None
        assert std_rad is not None
        return (f"{source}: calibrated on position data that fix the tip frame's orientation "
                f"to {1e3 * std_rad:.3g} mrad only (standard error of the identified "
                "parameters, RMS over its poses): the orientations computed with it carry "
                "that error")
    identified = "" if std_rad is None or not loose else (
        f", and the identified ones leave it {1e3 * std_rad:.3g} mrad (standard error, RMS "
        "over its poses)")
    return (f"{source}: calibrated on position data that do not fix the tip frame's "
            "orientation: parameters the calibration did not identify turn it by mrad per "
            f"mrad (per mm) of their own error ({_turns_text(turns)}){identified}: the "
            "orientations computed with it carry those errors")


def unobserved_placement_warning(poses: str, std_name: str = "predicted_std_mm") -> str:
    """The warning for a marker calibration, whose markers leave the tip frame's own
    placement unobserved: the ``poses`` ("targets", "poses") of the tip frame carry its
    error, which the predicted standard errors (``std_name``) leave out (``fk``, ``correct``
    and the RAPID module's header say it, and the API's ``correct`` and
    ``forward_kinematics`` given a marker calibration's covariance)."""
    return ("calibrated from marker positions, which leave the tip frame's own placement "
            "(along and about the last joint's axis, and the tool) at its nominal place "
            f"relative to the markers: the {poses} of the tip frame carry up to that whole "
            "error (1 mm and 1 mrad for a last link 1 mm and 1 mrad off), which "
            f"{std_name} leaves out (the identified parameters' share alone; the "
            "markers' own predictions carry no such error); calibrate from full poses for "
            f"tip {poses}")
