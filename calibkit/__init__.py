"""calibkit: kinematic calibration of industrial robots.

The main job in Python, SI units throughout (m, rad)::

    import calibkit as ck

    robot = ck.load_robot("irb6600")     # or ck.load_robot("arm.urdf", "base_link", "tool0")
    data = ck.read_measurements("measured.csv", robot)
    calibration = ck.calibrate(robot, data, select=30)
    calibration.save("runs/cal")         # the files of ``calibkit calibrate``

Every command of the ``calibkit`` program is a thin shell around these functions
(docs/api.md shows each workflow). The names are loaded when first used, so ``import
calibkit`` is quick.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.2.26"

# public name -> the module that defines it
_EXPORTS = {
    # robots and models
    "load_robot": "calibkit.robots.registry",
    "Robot": "calibkit.robots.registry",
    "ParametricModel": "calibkit.model.parametric",
    # measurement data
    "MeasurementSet": "calibkit.measurements",
    "MeasurementKind": "calibkit.measurements",
    "read_measurements": "calibkit.api.measurements",
    "write_measurements": "calibkit.api.measurements",
    "simulate_measurements": "calibkit.api.measurements",
    # identification and chapter 6
    "IdentifyOptions": "calibkit.identification.identify",
    "SolverSettings": "calibkit.identification.solvers",
    "identify": "calibkit.api.calibration",
    "calibrate": "calibkit.api.calibration",
    "Calibration": "calibkit.api.calibration",
    "register": "calibkit.registration",
    "Registration": "calibkit.registration",
    "read_points": "calibkit.io.points_csv",
    "read_registration": "calibkit.io.registration_json",
    "load_registration": "calibkit.io.registration_json",
    "read_registration_covariance": "calibkit.io.registration_json",
    "write_registration": "calibkit.io.registration_json",
    "read_parameters": "calibkit.api.kinematics",
    "read_compliance": "calibkit.api.kinematics",
    "read_joint_gains": "calibkit.api.kinematics",
    "ComplianceSetup": "calibkit.dynamics.setup",
    "ComplianceOptions": "calibkit.identification.compliance",
    "JointCompliance": "calibkit.dynamics.joint_compliance",
    "read_joint_range": "calibkit.api.kinematics",
    "read_calibration": "calibkit.api.saved_calibration",
    "SavedCalibration": "calibkit.api.saved_calibration",
    "JointRange": "calibkit.model.joint_range",
    "read_covariance": "calibkit.api.prediction",
    "predicted_position_std": "calibkit.api.prediction",
    "new_measurement_position_std": "calibkit.api.prediction",
    "MarkerPrediction": "calibkit.api.prediction",
    "read_marker_offsets": "calibkit.api.kinematics",
    "predicted_marker_positions": "calibkit.api.kinematics",
    "ParameterCovariance": "calibkit.model.parameter_covariance",
    "MarkerPoints": "calibkit.model.parameter_covariance",
    # poses
    "candidate_poses": "calibkit.api.poses",
    "select_poses": "calibkit.api.poses",
    "design_bounds": "calibkit.api.poses",
    "identifiability": "calibkit.api.poses",
    "SelectionSettings": "calibkit.selection.select",
    "WorkcellConstraint": "calibkit.selection.workcell",
    # kinematics and compensated targets
    "forward_kinematics": "calibkit.api.kinematics",
    "inverse_kinematics": "calibkit.api.kinematics",
    "read_targets": "calibkit.api.correction",
    "correct": "calibkit.api.correction",
    "rapid_module": "calibkit.api.correction",
    "RapidSettings": "calibkit.export.rapid",
    "Correction": "calibkit.workflows.correct",
    "JumpLimit": "calibkit.workflows.correct",
    # chapter 5
    "simulate": "calibkit.api.simulation",
    "Simulation": "calibkit.api.simulation",
    "SimulationSettings": "calibkit.workflows.simulate",
    # errors
    "CalibkitError": "calibkit.errors",
    "CalibkitWarning": "calibkit.errors",
    "InputError": "calibkit.errors",
    "InvalidOption": "calibkit.errors",
    "NumericalError": "calibkit.errors",
    "RankDeficient": "calibkit.errors",
    "NoConvergence": "calibkit.errors",
    "UnsafeTargets": "calibkit.errors",
}

__all__ = ["CalibkitError", "CalibkitWarning", "Calibration", "ComplianceOptions",
           "ComplianceSetup", "Correction", "IdentifyOptions", "InputError", "InvalidOption",
           "JointCompliance", "JointRange", "JumpLimit", "MarkerPoints", "MarkerPrediction",
           "MeasurementKind",
           "MeasurementSet", "NoConvergence", "NumericalError", "ParameterCovariance",
           "ParametricModel", "RankDeficient", "RapidSettings", "Registration", "Robot",
           "SavedCalibration", "SelectionSettings", "Simulation", "SimulationSettings",
           "SolverSettings",
           "UnsafeTargets", "WorkcellConstraint", "calibrate", "candidate_poses", "correct",
           "design_bounds", "forward_kinematics", "identifiability", "identify",
           "inverse_kinematics", "load_registration", "load_robot",
           "new_measurement_position_std",
           "predicted_marker_positions",
           "predicted_position_std", "rapid_module", "read_compliance", "read_covariance",
           "read_calibration", "read_joint_gains", "read_joint_range", "read_marker_offsets",
           "read_measurements",
           "read_parameters", "read_points", "read_registration",
           "read_registration_covariance", "read_targets", "register",
           "select_poses", "simulate", "simulate_measurements", "write_measurements",
           "write_registration", "__version__"]


# submodules that scripts reach as attributes (ck.registration.TABLE_6_2_GUIDES_MM), loaded
# on first use as the exported names are
_SUBMODULES = frozenset({"errors", "registration", "units"})


if not TYPE_CHECKING:  # a type checker sees the imports at the end instead, so that a misspelt
    # ``ck.`` name is an error there rather than ``Any``

    def __getattr__(name: str) -> Any:
        if name in _SUBMODULES:
            return importlib.import_module(f"calibkit.{name}")
        module = _EXPORTS.get(name)
        if module is None:
            raise AttributeError(f"module 'calibkit' has no attribute '{name}'")
        value = getattr(importlib.import_module(module), name)
        globals()[name] = value
        return value


def __dir__() -> list[str]:
    """The public names and the submodules reachable as attributes (not this module's
    imports and tables, which ``globals()`` also holds)."""
    return sorted(set(__all__) | _SUBMODULES)


if TYPE_CHECKING:  # for type checkers and editors; at run time the names load on first use
    from calibkit import errors as errors
    from calibkit import registration as registration
    from calibkit import units as units
    from calibkit.api.calibration import Calibration, calibrate, identify
    from calibkit.api.correction import correct, rapid_module, read_targets
    from calibkit.api.kinematics import (
        forward_kinematics,
        inverse_kinematics,
        predicted_marker_positions,
        read_compliance,
        read_joint_gains,
        read_joint_range,
        read_marker_offsets,
        read_parameters,
    )
    from calibkit.api.measurements import (
        read_measurements,
        simulate_measurements,
        write_measurements,
    )
    from calibkit.api.poses import candidate_poses, design_bounds, identifiability, select_poses
    from calibkit.api.prediction import (
        MarkerPrediction,
        new_measurement_position_std,
        predicted_position_std,
        read_covariance,
    )
    from calibkit.api.saved_calibration import SavedCalibration, read_calibration
    from calibkit.api.simulation import Simulation, simulate
    from calibkit.dynamics.joint_compliance import JointCompliance
    from calibkit.dynamics.setup import ComplianceSetup
    from calibkit.errors import (
        CalibkitError,
        CalibkitWarning,
        InputError,
        InvalidOption,
        NoConvergence,
        NumericalError,
        RankDeficient,
        UnsafeTargets,
    )
    from calibkit.export.rapid import RapidSettings
    from calibkit.identification.compliance import ComplianceOptions
    from calibkit.identification.identify import IdentifyOptions
    from calibkit.identification.solvers import SolverSettings
    from calibkit.io.points_csv import read_points
    from calibkit.io.registration_json import (
        load_registration,
        read_registration,
        read_registration_covariance,
        write_registration,
    )
    from calibkit.measurements import MeasurementKind, MeasurementSet
    from calibkit.model.joint_range import JointRange
    from calibkit.model.parameter_covariance import MarkerPoints, ParameterCovariance
    from calibkit.model.parametric import ParametricModel
    from calibkit.registration import Registration, register
    from calibkit.robots.registry import Robot, load_robot
    from calibkit.selection.select import SelectionSettings
    from calibkit.selection.workcell import WorkcellConstraint
    from calibkit.workflows.correct import Correction, JumpLimit
    from calibkit.workflows.simulate import SimulationSettings
