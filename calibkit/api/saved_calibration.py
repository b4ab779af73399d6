"""A saved calibration read back in one call: :func:`read_calibration` gives what
``forward_kinematics``, ``inverse_kinematics``, ``correct`` and the predicted standard errors
take from a parameters.csv and the parameters.json beside it (review r221b: a fresh process
needed five readers, and nothing said in which frame the poses were)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.api.argument_checks import robot_argument
from calibkit.api.kinematics import (
    read_compliance,
    read_joint_gains,
    read_joint_range,
    read_marker_offsets,
    read_parameters,
)
from calibkit.api.prediction import read_covariance
from calibkit.arguments import file_path
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.errors import InputError
from calibkit.export.calibrated_urdf import base_T_measurement
from calibkit.io.parameters_csv import read_compliance_rows
from calibkit.io.parameters_record import read_record
from calibkit.model.joint_range import JointRange
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.robots.registry import Robot


@dataclass(frozen=True, eq=False)
class SavedCalibration:
    """A calibration as its files give it: ``values`` the robot's chain parameters (m, rad;
    read-only), ``compliance`` its joint compliances under the payload given to
    :func:`read_calibration` (None for a geometric calibration), ``covariance`` and
    ``joint_range`` as parameters.json records them (None where it does not: no
    parameters.json, or one before calibkit 0.2.14 / 0.2.13), ``marker_offsets_m`` the
    identified markers ({number: offset in the tip frame, m}; empty for pose data) and
    ``base_identified`` whether the fit identified its base (None: no parameters.json
    beside the file, or one that does not record its ``base_frame``, as a hand-written one
    may not); ``joint_gains`` the identified joint gains k (N,), dimensionless, chain order
    (since 0.2.26; None for a calibration without gain rows): give them to
    ``forward_kinematics``, ``inverse_kinematics``, ``correct`` and the predicted standard
    errors as ``joint_gains``."""

    robot: Robot
    path: str
    values: np.ndarray
    compliance: JointCompliance | None
    covariance: ParameterCovariance | None
    joint_range: JointRange | None
    marker_offsets_m: dict[int, np.ndarray] = field(default_factory=dict)
    base_identified: bool | None = None
    joint_gains: np.ndarray | None = None

    @property
    def base_T_reference(self) -> pin.SE3 | None:
        """The calibrated model's reference frame (where ``forward_kinematics`` with
        :attr:`values` gives poses, and ``correct`` takes targets) in the robot's base frame,
        m: the measurement frame the fit found where it identified its base, else the
        identity; None where no parameters.json says which (the poses are then in the
        frame of the calibration's data, whichever it was)."""
        if self.base_identified is None:
            return None
        if not self.base_identified:
            return pin.SE3.Identity()
        return base_T_measurement(self.robot.chain, self.values, self.robot.chain)


def read_calibration(path: str | Path, robot: Robot, *, payload_mass_kg: float | None = None,
                     payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0),
                     gravity: str | Sequence[float] | None = None) -> SavedCalibration:
    """The calibration saved as the parameters.csv ``path`` (``Calibration.save``, or
    ``calibkit identify``/``calibrate``'s output) for ``robot``, with the parameters.json
    beside it: :func:`read_parameters`, :func:`read_compliance` (under ``payload_mass_kg``,
    ``payload_com_tip_m`` and ``gravity``, which a calibration with compliances asks for: 0
    for no payload), :func:`read_covariance`, :func:`read_joint_range` and
    :func:`read_marker_offsets` in one call, and :func:`read_joint_gains` (since 0.2.26)."""
    robot = robot_argument(robot)
    path = file_path("path", path)
    values = read_parameters(path, robot)
    has_compliance = read_compliance_rows(path, robot.chain) is not None
    compliance = None
    if has_compliance:
        if payload_mass_kg is None:
            raise InputError("the calibration has joint compliances, which deflect the joints "
                             "under the payload at use: give `payload_mass_kg` (0 for no "
                             "payload) and `payload_com_tip_m`", file=str(path))
        compliance = read_compliance(path, robot, payload_mass_kg=payload_mass_kg,
                                     payload_com_tip_m=payload_com_tip_m, gravity=gravity)
    elif payload_mass_kg is not None:
        raise InputError("`payload_mass_kg` goes with a calibration that has joint "
                         "compliances; this one has none (a geometric calibration)",
                         file=str(path))
    values.setflags(write=False)
    gains = read_joint_gains(path, robot)
    if gains is not None:
        gains.setflags(write=False)
    return SavedCalibration(
        robot=robot, path=path, values=values, compliance=compliance,
        covariance=read_covariance(path, robot), joint_range=read_joint_range(path, robot),
        marker_offsets_m=read_marker_offsets(path, robot),
        base_identified=read_record(path, robot.chain.joint_names).base_identified,
        joint_gains=gains)
