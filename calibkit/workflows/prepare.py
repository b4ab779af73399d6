"""Bring measurements and model together before identification: a registration expresses the
data in the robot frame; without one, the base frame is unknown and its closed-form guess goes
into the chain's constant base transform; marker offsets get their linear least-squares
guess. With joint compliance the parameter space has c1..cN (start: 0, or the value
`start_overrides` gives) between the chain's parameters and the marker offsets; the base and
marker guesses use the geometric model alone. A gravity stated in the measurement frame (a
levelled tracker's) is turned into the base frame by the registration or the guessed base."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import PLACED_BY_REGISTRATION
from calibkit.errors import InputError, NumericalError
from calibkit.identification.compliance import gravity_of_placed_base
from calibkit.identification.initial_guess import InitialGuess, initial_guess
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementSet, refuse_markers_never_seen
from calibkit.model.base_fold import TOOL_NAMES, base_parameters, tool_fixed_of, tool_transform
from calibkit.model.chain import KinematicChain
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Robot
from calibkit.units import m_to_mm


@dataclass(frozen=True, eq=False)
class PreparedProblem:
    """Measurements and model brought together: the chain (with a guessed base when the base is
    identified), the data in the robot frame, the start vector, the gravity model and the
    initial guess."""
    chain: KinematicChain
    measurements: MeasurementSet
    start: np.ndarray  # full parameter vector of the space (chain, compliances, markers), SI
    identify_base: bool
    guess: InitialGuess
    gravity: GravityTorques | None = None  # the compliance model's torques, if any
    joint_gains: bool = False  # whether the space has the joint gains gain1..gainN

    @property
    def space(self) -> ParameterSpace:
        """The parameter space of ``start``."""
        return ParameterSpace.build(self.chain, self.measurements.fitted_marker_ids,
                                    self.gravity, self.measurements.payloads,
                                    joint_gains=self.joint_gains)


def in_robot_frame(measurements: MeasurementSet, robot_T_measurement: pin.SE3) -> MeasurementSet:
    """The same data expressed in the robot frame. The sigmas stay those of the measurement
    frame's axes (``sigma_axes`` records that frame's rotation into the robot frame, so a
    fit weights each error along the axes its sigma is stated for). Data registered already
    are returned as they are for the identity (a known base) and refused for another
    registration: applied twice, it had put a calibration's own robot-frame data metres off
    (an RMS of 2474 mm for 0.03)."""
    if measurements.registered:
        if np.allclose(robot_T_measurement.homogeneous, np.eye(4), rtol=0.0, atol=1e-12):
            return measurements
        raise InputError("the data are in the robot frame already (registered: a "
                         "Calibration's identification_data or validation_data); give them "
                         "without a registration (base_known=True), or give the data as "
                         "measured", file=measurements.source)
    return replace(transformed(measurements, robot_T_measurement), registered=True)


def transformed(measurements: MeasurementSet, new_T_old: pin.SE3) -> MeasurementSet:
    """The same data expressed in another frame (``new_T_old``: the data's frame in it),
    the sigmas along their own axes as :func:`in_robot_frame` keeps them; a change of frame,
    not a registration (``registered`` stays as it is: e.g. simulated robot-frame data moved
    into a tracker's frame)."""
    rotation, translation = new_T_old.rotation, new_T_old.translation
    positions = measurements.positions @ rotation.T + translation
    rotations = None if measurements.rotations is None else rotation @ measurements.rotations
    axes = rotation if measurements.sigma_axes is None else rotation @ measurements.sigma_axes
    return replace(measurements, positions=positions, rotations=rotations, sigma_axes=axes)


# Distances between measured points equal those of the robot's points (a frame change is
# rigid) up to calibration errors and marker offsets; a spread this many times off is a unit
# mistake (metres read as millimetres are 1000 times off).
SCALE_TOLERANCE = 3.0


# a link of a robot arm longer than this (m) is a URDF written in millimetres (the largest
# industrial arms reach 4 m; a mm URDF's 1150 mm upper arm reads as 1150 m)
LONGEST_LINK_M = 50.0


def _urdf_in_mm(robot: Robot) -> str | None:
    """What says the URDF is in millimetres: the chain's longest segment from joint 1 on
    (joint to joint, the last to the tip) beyond LONGEST_LINK_M, named by the joint it leads
    to; None otherwise. The base to joint 1 is left out: a URDF may place the robot far
    out in its world (a cell, a track)."""
    if robot.urdf_path is None:
        return None
    lengths = [0.0] + [float(np.linalg.norm(p.translation))
                       for p in robot.chain.placements(None)[1:]]
    longest = int(np.argmax(lengths))
    if lengths[longest] <= LONGEST_LINK_M:
        return None
    names = robot.chain.joint_names
    place = f"joint '{names[longest]}'" if longest < len(names) else \
        f"the tip frame '{robot.chain.tip_name}'"
    return (f"{place} is {lengths[longest]:.4g} m from the joint before it, longer than any "
            f"robot's link ({LONGEST_LINK_M:g} m): URDF lengths are in metres (written in mm?)")


def check_length_scale(robot: Robot, measurements: MeasurementSet) -> None:
    """An InputError naming `length_unit` when the measured positions spread over a length
    very different from the nominal robot's tip at the same joints."""
    if len(measurements) < 3:
        return
    predicted, _ = ParametricModel(robot.chain).fk_batch(measurements.joints)
    with np.errstate(over="ignore", invalid="ignore"):
        measured = np.nanmean(measurements.positions, axis=1)  # per pose, markers seen
        spread_measured = float(np.sqrt(np.mean(np.sum(
            (measured - measured.mean(axis=0)) ** 2, axis=1))))
    spread_robot = float(np.sqrt(np.mean(np.sum((predicted - predicted.mean(axis=0)) ** 2,
                                                axis=1))))
    if spread_robot < 1e-3:  # the tip hardly moves: nothing to compare
        return
    ratio = spread_measured / spread_robot if np.isfinite(spread_measured) else np.inf
    if not (1.0 / SCALE_TOLERANCE <= ratio <= SCALE_TOLERANCE):
        size = f"{m_to_mm(spread_measured):.4g} mm" if np.isfinite(spread_measured) else \
            "an infinite length"
        urdf = _urdf_in_mm(robot) if ratio < 1.0 else None
        if urdf is not None:  # the robot, not the file, is off
            raise InputError(
                f"the measured positions spread over {size}, the robot's tip over "
                f"{m_to_mm(spread_robot):.4g} mm at the same joints: {urdf}",
                file=str(robot.urdf_path))
        raise InputError(
            f"the measured positions spread over {size}, the robot's tip over "
            f"{m_to_mm(spread_robot):.4g} mm at the same joints ({ratio:.3g} times): check "
            "`length_unit` (the unit of the file's positions and prismatic joints), and "
            f"that the measurements are of {robot.name}",
            file=measurements.source)


def prepare(robot: Robot, measurements: MeasurementSet,
            robot_T_measurement: pin.SE3 | None, start_overrides=(),
            gravity: GravityTorques | None = None,
            joint_gains: bool = False) -> PreparedProblem:
    """Registration or base guess, then marker guesses; ``start_overrides``: (name, value);
    ``gravity``: the torques of the compliance model (the space then has c1..cN);
    ``joint_gains``: the space has gain1..gainN."""
    check_length_scale(robot, measurements)
    refuse_markers_never_seen(measurements)
    base_known = robot_T_measurement is not None
    if base_known:
        measurements = in_robot_frame(measurements, robot_T_measurement)
    nominal = robot.chain.table.nominal().copy()
    for name, value in start_overrides:
        if name in robot.chain.table.names:
            nominal[robot.chain.table.index(name)] = value
    guess = initial_guess(robot.chain, nominal, measurements, base_known)
    chain = robot.chain if base_known else replace(
        robot.mdh, base_fixed=guess.measurement_T_robot * robot.mdh.base_fixed).to_chain()
    markers = measurements.fitted_marker_ids
    space = ParameterSpace.build(chain, markers, gravity, measurements.payloads,
                                 joint_gains=joint_gains)
    start = space.table.nominal().copy()
    start[: space.n_chain] = nominal
    for name, value in start_overrides:
        index = space.table.index(name) if name in space.table.names else -1
        if index >= 0 and (space.table[index].is_compliance
                           or space.table[index].is_joint_gain):
            start[index] = value
    if markers:
        start[space.marker_start:] = guess.marker_offsets.ravel()
    overridden = {name for name, _ in start_overrides}
    if guess.tip_T_tool is not None and not overridden & set(TOOL_NAMES):
        start[: space.n_chain] = with_tool(chain, start[: space.n_chain], guess.tip_T_tool)
    if gravity is not None and gravity.setup.gravity_direction_measurement is not None:
        # gravity stated in the measurement frame, in the base frame: by the registration,
        # or where the guessed base puts the measurement frame (the fit then follows its
        # own); data in the robot's frame (the identity: `base_known`) are in the base frame
        if robot_T_measurement is None:
            gravity = gravity.under(gravity_of_placed_base(gravity, chain,
                                                           start[: space.n_chain]))
        elif not robot_T_measurement.isIdentity(0.0):
            gravity = gravity.under(gravity.setup.resolved(robot_T_measurement.rotation,
                                                           PLACED_BY_REGISTRATION))
    return PreparedProblem(chain, measurements, start, not base_known, guess, gravity,
                           joint_gains)



def with_tool(chain: KinematicChain, values: np.ndarray, tip_T_tool: pin.SE3) -> np.ndarray:
    """``values`` with tool_x..tool_rz carrying the tip frame moved by ``tip_T_tool`` (the
    guessed measured frame, :class:`InitialGuess`): tool = Trans Rot(x) Rot(y) Rot(z) then the
    chain's tool_fixed F, so the new Trans Rot.. is the old one times F tip_T_tool F^-1. The
    tool parameters start there; a model that does not identify them keeps them there. A
    frame turned 90 deg about y, which they cannot carry, leaves ``values`` as they are."""
    index = [chain.table.index(n) for n in TOOL_NAMES]
    fixed = tool_fixed_of(chain)
    try:
        carried = base_parameters(tool_transform(chain, values) * fixed * tip_T_tool
                                  * fixed.inverse())
    except NumericalError:
        return np.array(values, dtype=float)
    moved = np.array(values, dtype=float)
    moved[index] = carried
    return moved
