"""Measurement data from Python: read and write the CSV format, and simulate measurements of
a (perturbed) robot, all in SI units."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from calibkit.api.argument_checks import (
    chain_values,
    joints_argument,
    joints_within_limits,
    measurement_kind,
    measurements_argument,
    optional_instance,
    robot_argument,
)
from calibkit.api.poses import space_with_markers
from calibkit.arguments import file_path, flag, marker_numbers
from calibkit.errors import InputError, InvalidOption
from calibkit.io.atomic import write_text_atomic
from calibkit.io.measurements_csv import format_measurements
from calibkit.measurements import (
    DEFAULT_SIGMA_POSITION_M,
    DEFAULT_SIGMA_ROTATION_RAD,
    MeasurementKind,
    MeasurementSet,
    measurement_sigmas,
    warn_of_unread_payload_columns,
)
from calibkit.measurements import read_measurements as read_measurements_of_chain
from calibkit.robots.registry import Robot
from calibkit.simulation.measurements import simulate_measurements as simulate_of_space


def read_measurements(path: str | Path, robot: Robot, *, length_unit: str = "mm",
                      sigma_position_m: float | None = None,
                      sigma_rotation_rad: float = DEFAULT_SIGMA_ROTATION_RAD,
                      markers: Sequence[int] | None = None,
                      check_joint_limits: bool = True,
                      held_out: bool = False) -> MeasurementSet:
    """A measurement CSV of ``robot`` (columns of docs/interface.md; positions in
    ``length_unit``); the sigmas (m, rad) apply where the file has no sigma columns
    (``sigma_position_m`` None: DEFAULT_SIGMA_POSITION_M, 0.05 mm, not stated; one given is
    stated, ``MeasurementSet.sigmas_stated``, and a fit leaving several times what it
    predicts is warned of); ``markers``: which marker columns (default all); joint values
    far outside the limits are an error unless ``check_joint_limits`` is False;
    ``held_out``: held-out poses of a calibration on ``markers``, where a marker without
    columns is one never seen (as with its cells empty; since 0.2.18), if the file has the
    columns of one of them. Columns that look like a payload per row are warned of (a
    CalibkitWarning): calibkit takes one payload per identification."""
    robot = robot_argument(robot)  # the sigmas: checked by the reader (measurement_sigmas)
    if markers is not None:
        markers = marker_numbers(markers)
    if flag("held_out", held_out) and markers is None:
        raise InvalidOption("held_out", held_out, "False without `markers` (the markers of "
                            "the calibration the file's poses are held out of, which it may "
                            "lack the columns of)")
    data = read_measurements_of_chain(
        file_path("path", path), robot.chain, length_unit,
        sigma_position_m, sigma_rotation_rad, None if markers is None else list(markers),
        flag("check_joint_limits", check_joint_limits),
        held_out=held_out)
    warn_of_unread_payload_columns(data)
    return data


def write_measurements(path: str | Path, measurements: MeasurementSet, robot: Robot,
                       sigmas: bool = True) -> None:
    """Write ``measurements`` as a measurement CSV (mm, rad), atomically. A file's sigmas are
    along its own axes: per-axis sigmas stated along another frame's (registered data,
    ``sigma_axes``) are refused unless ``sigmas`` is False, as no per-axis column holds them."""
    robot = robot_argument(robot)
    measurements = measurements_argument(robot, measurements, "measurements")
    sigmas = flag("sigmas", sigmas)
    if sigmas and not sigmas_hold_in_own_axes(measurements):
        raise InputError(
            f"cannot write {path}: the sigmas differ per axis and are stated along the "
            "measuring system's axes, not the data's (the data were registered into the robot "
            "frame); write the data before registration, or with sigmas=False")
    text = format_measurements(measurements, robot.chain, sigmas)
    write_text_atomic(file_path("path", path), text, option="path")


def sigmas_hold_in_own_axes(measurements: MeasurementSet) -> bool:
    """Whether ``measurements``' per-axis sigmas are the same along the data's own axes: no
    ``sigma_axes`` (or the identity), or sigmas equal on x, y and z in every row (isotropic:
    the same along any axes)."""
    axes = measurements.sigma_axes
    if axes is None or np.allclose(axes, np.eye(3), rtol=0.0, atol=1e-12):
        return True
    per_axis = [s for s in (measurements.sigma_position, measurements.sigma_rotation)
                 if s is not None]
    return all(np.all(s.max(axis=1) - s.min(axis=1) <= 1e-12 * s.max(axis=1)) for s in per_axis)


def simulate_measurements(robot: Robot, joints: np.ndarray, values: np.ndarray | None = None,
                          *, kind: MeasurementKind = MeasurementKind.POSE,
                          markers_m: Sequence[Sequence[float]] = (),
                          sigma_position_m: float = DEFAULT_SIGMA_POSITION_M,
                          sigma_rotation_rad: float = DEFAULT_SIGMA_ROTATION_RAD,
                          rng: np.random.Generator | None = None,
                          check_joint_limits: bool = True) -> MeasurementSet:
    """Measurements of the robot's chain with ``values`` (the true robot; nominal default)
    at ``joints``: full poses, or the points ``markers_m`` (m, tip frame) for position
    data, with Gaussian noise of the given sigmas drawn from ``rng`` (None: noise-free).
    The data are in the robot's reference frame. Joints far outside the limits (as a file's
    may not be) are an error unless ``check_joint_limits`` is False."""
    robot = robot_argument(robot)
    joints = joints_argument(robot, joints, single=True)
    if flag("check_joint_limits", check_joint_limits):
        joints_within_limits(robot, joints)
    kind = measurement_kind(kind)
    sigma_position_m, sigma_rotation_rad = measurement_sigmas(sigma_position_m, sigma_rotation_rad)
    optional_instance("rng", rng, np.random.Generator,
                      "None (noise-free) or a numpy Generator (np.random.default_rng(seed))")
    space, vector = space_with_markers(robot, kind, markers_m, chain_values(robot, values))
    return simulate_of_space(space, vector, joints, kind, sigma_position_m, sigma_rotation_rad,
                             rng)
