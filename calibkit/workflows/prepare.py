"""Bring measurements and model together before identification: a registration expresses the
data in the robot frame; without one, the base frame is unknown and its closed-form guess goes
into the chain's constant base transform; marker offsets get their linear least-squares
guess."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from calibkit.identification.initial_guess import InitialGuess, initial_guess
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import KinematicChain
from calibkit.robots.registry import Robot


@dataclass(frozen=True, eq=False)
class PreparedProblem:
    chain: KinematicChain
    measurements: MeasurementSet
    start: np.ndarray  # full parameter vector of the space (chain + markers), m and rad
    identify_base: bool
    guess: InitialGuess


def in_robot_frame(measurements: MeasurementSet, robot_T_measurement: pin.SE3) -> MeasurementSet:
    """The same data expressed in the robot frame (sigmas are kept per axis)."""
    rotation, translation = robot_T_measurement.rotation, robot_T_measurement.translation
    positions = measurements.positions @ rotation.T + translation
    rotations = None if measurements.rotations is None else rotation @ measurements.rotations
    return replace(measurements, positions=positions, rotations=rotations)


def prepare(robot: Robot, measurements: MeasurementSet,
            robot_T_measurement: pin.SE3 | None, start_overrides=()) -> PreparedProblem:
    """Registration or base guess, then marker guesses; ``start_overrides``: (name, value)."""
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
    markers = measurements.marker_ids if measurements.kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(chain, markers)
    start = space.table.nominal().copy()
    start[: space.n_chain] = nominal
    if markers:
        start[space.n_chain:] = guess.marker_offsets.ravel()
    return PreparedProblem(chain, measurements, start, not base_known, guess)
