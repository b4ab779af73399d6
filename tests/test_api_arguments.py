"""A wrong argument of the Python API fails at the call with one line naming it: an
InvalidOption (an InputError: exit status 2 on the command line) whose ``option`` is the
argument's name, never a TypeError, a numpy error or a result computed from nonsense; and
what the checks accept they hand on in plain form (Python ints and floats, tuples)."""

from __future__ import annotations

import hashlib
import html
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit import arguments
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InvalidOption
from calibkit.identification.compliance import ComplianceOptions
from calibkit.selection.criteria import Index
from calibkit.selection.detmax import Method


@pytest.fixture(scope="module")
def joints(irb6600):
    return ck.candidate_poses(irb6600, 40, seed=3).joints


@pytest.fixture(scope="module")
def measured(irb6600, joints):
    return ck.simulate_measurements(irb6600, joints, rng=np.random.default_rng(1))


NAN = float("nan")
GUIDES = {name: np.array(p, dtype=float) for name, p in
          (("A", (0.0, 0.0, 0.0)), ("B", (1.0, 0.0, 0.0)), ("C", (0.0, 1.0, 0.0)))}

# (argument named in the error, the call): every settings field and API argument that
# accepted a wrong value, or failed on it with a TypeError, before the checks
SETTINGS_CASES = {
    "SelectionSettings count 0": ("count", lambda: ck.SelectionSettings(0)),
    "RapidSettings tool mass": ("tool_mass_kg", lambda: ck.RapidSettings(tool_mass_kg=0.0)),
    "RapidSettings tool cog": ("tool_cog_mm", lambda: ck.RapidSettings(tool_cog_mm=(0.0, 1.0))),
    # a mass the module writes as 0 (3 decimals), and masses / cogs beyond any payload
    "RapidSettings tool mass rounds to 0": ("tool_mass_kg",
                                            lambda: ck.RapidSettings(tool_mass_kg=0.0004)),
    "RapidSettings tool mass huge": ("tool_mass_kg", lambda: ck.RapidSettings(tool_mass_kg=1e30)),
    "RapidSettings tool cog far": ("tool_cog_mm",
                                   lambda: ck.RapidSettings(tool_cog_mm=(1e9, 0.0, 0.0))),
    # target names no controller loads: '1', '1abc1', 'a b1', 41 characters, a number
    "RapidSettings prefix empty": ("target_prefix", lambda: ck.RapidSettings(target_prefix="")),
    "RapidSettings prefix digit": ("target_prefix",
                                   lambda: ck.RapidSettings(target_prefix="1abc")),
    "RapidSettings prefix space": ("target_prefix",
                                   lambda: ck.RapidSettings(target_prefix="a b")),
    "RapidSettings prefix long": ("target_prefix",
                                  lambda: ck.RapidSettings(target_prefix="T" * 32)),
    "RapidSettings prefix number": ("target_prefix", lambda: ck.RapidSettings(target_prefix=5)),
    "RapidSettings module number": ("module", lambda: ck.RapidSettings(module=5)),
    # target v80 beside speed v80, z10 beside zone z10: the module would not load
    "RapidSettings prefix speed": ("target_prefix", lambda: ck.RapidSettings(target_prefix="v")),
    "RapidSettings prefix zone": ("target_prefix",
                                  lambda: ck.RapidSettings(target_prefix="Z", zone="z10")),
    # the speed and zone swapped; a routine or tool shadowing a data type the module uses
    "RapidSettings speed fine": ("speed", lambda: ck.RapidSettings(speed="fine")),
    "RapidSettings zone v80": ("zone", lambda: ck.RapidSettings(zone="v80")),
    "RapidSettings proc jointtarget": ("procedure",
                                       lambda: ck.RapidSettings(procedure="jointtarget")),
    "RapidSettings tool tooldata": ("tool", lambda: ck.RapidSettings(tool="ToolData")),
    # named by the command-line flags (rapid_module, rapid_proc) before
    "RapidSettings module digit": ("module", lambda: ck.RapidSettings(module="1abc")),
    "RapidSettings procedure as module": ("procedure", lambda: ck.RapidSettings(
        module="X", procedure="x")),
    "ComplianceSetup com far": ("payload_com_tip_m",
                                lambda: ComplianceSetup(1.0, (0.0, 0.0, 1e6))),
    "ComplianceSetup com far mm": ("payload_com_tip_mm",
                                   lambda: ComplianceSetup.from_mm(1.0, (0.0, 0.0, 1e9))),
    "SimulationSettings robot": ("robot", lambda: ck.SimulationSettings(robot="foo")),
    "SimulationSettings robot number": ("robot", lambda: ck.SimulationSettings(robot=5)),
    "SelectionSettings count 2.5": ("count", lambda: ck.SelectionSettings(2.5)),
    "SelectionSettings count True": ("count", lambda: ck.SelectionSettings(True)),
    "SelectionSettings count text": ("count", lambda: ck.SelectionSettings("30")),
    "SelectionSettings index": ("index", lambda: ck.SelectionSettings(30, index="O9")),
    "SelectionSettings method": ("method", lambda: ck.SelectionSettings(30, method="best")),
    "SelectionSettings init": ("init", lambda: ck.SelectionSettings(30, init="any")),
    "SelectionSettings seed": ("seed", lambda: ck.SelectionSettings(30, seed=-1)),
    "SelectionSettings removal": ("removal_fraction",
                                  lambda: ck.SelectionSettings(30, removal_fraction=1.5)),
    "SelectionSettings removal nan": ("removal_fraction",
                                      lambda: ck.SelectionSettings(30, removal_fraction=NAN)),
    "SelectionSettings model": ("model", lambda: ck.SelectionSettings(30, model="full")),
    "SelectionSettings restarts": ("restarts", lambda: ck.SelectionSettings(30, restarts=-1)),
    "SelectionSettings prior": ("joint_error_prior_rad",
                                lambda: ck.SelectionSettings(30, joint_error_prior_rad=-1e-4)),
    "Workcell floor nan": ("floor_z_m", lambda: ck.WorkcellConstraint(floor_z_m=NAN)),
    "Workcell floor text": ("floor_z_m", lambda: ck.WorkcellConstraint(floor_z_m="0.2")),
    "Workcell self-collision": ("self_collision",
                                lambda: ck.WorkcellConstraint(self_collision="yes")),
    "Workcell beam 0": ("beam_radius_m", lambda: ck.WorkcellConstraint(beam_radius_m=0.0)),
    "Workcell beam negative": ("beam_radius_m",
                               lambda: ck.WorkcellConstraint(beam_radius_m=-0.01)),
    "Simulation candidates": ("candidates", lambda: ck.SimulationSettings(candidates=1.5)),
    "Simulation select": ("select", lambda: ck.SimulationSettings(select=0)),
    "Simulation random sets": ("random_sets", lambda: ck.SimulationSettings(random_sets=2.0)),
    "Simulation seed": ("seed", lambda: ck.SimulationSettings(seed=1.5)),
    "Simulation index": ("index", lambda: ck.SimulationSettings(index="O7")),
    "Simulation solver": ("solver", lambda: ck.SimulationSettings(solver="newton")),
    "Simulation iterations": ("max_iterations",
                              lambda: ck.SimulationSettings(max_iterations=0)),
    "Simulation restarts": ("restarts", lambda: ck.SimulationSettings(restarts=-1)),
    "Simulation incline": ("max_incline_deg",
                           lambda: ck.SimulationSettings(max_incline_deg=-5)),
    "Simulation sensor": ("sensor_mm", lambda: ck.SimulationSettings(sensor_mm=(1.0, 2.0))),
    "Simulation floor": ("floor_mm", lambda: ck.SimulationSettings(floor_mm=NAN)),
    "Simulation beam": ("beam_radius_mm", lambda: ck.SimulationSettings(beam_radius_mm=-1)),
    "Simulation self-collision": ("self_collision",
                                  lambda: ck.SimulationSettings(self_collision=1)),
    "Simulation markers": ("markers_mm", lambda: ck.SimulationSettings(
        measure="position", markers_mm=((1.0, 2.0),))),
    "Simulation scale": ("scale", lambda: ck.SimulationSettings(deviations="random",
                                                                scale=5.0)),
    "Simulation noise": ("noise", lambda: ck.SimulationSettings(noise=1)),
    "Simulation gravity": ("gravity_direction", lambda: ck.SimulationSettings(
        compliance="all", payload_mass_kg=10.0, gravity=NAN)),
    "Simulation payload True": ("payload_mass_kg", lambda: ck.SimulationSettings(
        compliance="all", payload_mass_kg=True)),
    "Simulation payload a unit off": ("payload_mass_kg", lambda: ck.SimulationSettings(
        compliance="all", payload_mass_kg=175e3)),
    "Solver ftol beyond a float": ("ftol", lambda: ck.SolverSettings(ftol=10 ** 400)),
    "Solver iterations 2.5": ("max_iterations", lambda: ck.SolverSettings(max_iterations=2.5)),
    "Solver ftol text": ("ftol", lambda: ck.SolverSettings(ftol="1e-9")),
    # below machine epsilon: scipy's ValueError from inside the fit before
    "Solver xtol below epsilon": ("xtol", lambda: ck.SolverSettings(xtol=1e-308)),
    "Identify solver": ("solver", lambda: ck.IdentifyOptions(solver="lm")),
    "Identify fixed text": ("fixed", lambda: ck.IdentifyOptions(fixed="d2")),
    "Identify start nan": ("start", lambda: ck.IdentifyOptions(start=(("d2", NAN),))),
    "Identify start pairs": ("start", lambda: ck.IdentifyOptions(start=("d2", 0.1))),
    "Identify outliers": ("outlier_threshold",
                          lambda: ck.IdentifyOptions(outlier_threshold=0.0)),
    "Identify base flag": ("identify_base", lambda: ck.IdentifyOptions(identify_base="no")),
    "JumpLimit text": ("max_jump", lambda: ck.JumpLimit("10")),
}


def api_cases(robot, joints, measured, examples):
    """The cases on ``robot``; nothing runs until a case is called."""
    pose = lambda: ck.forward_kinematics(robot, joints[0])[0]  # noqa: E731
    nominal = lambda: robot.chain.table.nominal()  # noqa: E731
    csv = f"{examples}/irb6600/measurements.csv"
    return {
        "load_robot spec": ("spec", lambda: ck.load_robot(6600)),
        "load_robot base": ("base", lambda: ck.load_robot("arm.urdf", base=0, tip="tool0")),
        "candidates count": ("count", lambda: ck.candidate_poses(robot, 0)),
        "candidates count float": ("count", lambda: ck.candidate_poses(robot, 2.5)),
        "candidates sensor": ("sensor_m", lambda: ck.candidate_poses(robot, 5,
                                                                    sensor_m=(3.5, 1.5))),
        "candidates incline": ("max_incline_rad",
                               lambda: ck.candidate_poses(robot, 5, max_incline_rad=NAN)),
        "candidates seed": ("seed", lambda: ck.candidate_poses(robot, 5, seed=-1)),
        "candidates lower": ("lower", lambda: ck.candidate_poses(robot, 5, lower=[0.0] * 3)),
        "candidates joint 1": ("joint1_range_rad", lambda: ck.candidate_poses(
            robot, 5, joint1_range_rad=(0.0, 1.0, 2.0))),
        "candidates workcell": ("workcell",
                                lambda: ck.candidate_poses(robot, 5, workcell="floor")),
        "candidates path steps": ("path_steps", lambda: ck.candidate_poses(
            robot, 5, path=True, path_steps=0)),
        "candidates path": ("path", lambda: ck.candidate_poses(robot, 5, path="yes")),
        "select joints columns": ("joints", lambda: ck.select_poses(robot, joints[:, :4], 10)),
        "select joints nan": ("joints", lambda: ck.select_poses(
            robot, np.where(joints > 1.0, np.nan, joints), 10)),
        "select count": ("count", lambda: ck.select_poses(robot, joints, 10.0)),
        "select sigma": ("sigma_position_m",
                         lambda: ck.select_poses(robot, joints, 10, sigma_position_m=0.0)),
        "select sigma rotation": ("sigma_rotation_rad", lambda: ck.select_poses(
            robot, joints, 10, sigma_rotation_rad=-1e-4)),
        # weights of 1e308: numpy's "Eigenvalues did not converge" before
        "select sigma tiny": ("sigma_position_m", lambda: ck.select_poses(
            robot, joints, 10, sigma_position_m=1e-308)),
        "select values": ("values",
                          lambda: ck.select_poses(robot, joints, 10, values=np.zeros(3))),
        "select kind": ("kind", lambda: ck.select_poses(robot, joints, 10, kind="points")),
        "select markers": ("markers_m", lambda: ck.select_poses(
            robot, joints, 10, kind="position", markers_m=[(0.1, 0.0)])),
        "design bounds": ("selection", lambda: ck.design_bounds("selection")),
        "identifiability poses": ("poses", lambda: ck.identifiability(robot, poses=0)),
        "identifiability model": ("model", lambda: ck.identifiability(robot, model="all")),
        "fk columns": ("joints", lambda: ck.forward_kinematics(robot, joints[:, :4])),
        "fk nan": ("joints", lambda: ck.forward_kinematics(robot, np.full((2, 6), np.nan))),
        "fk values": ("values",
                      lambda: ck.forward_kinematics(robot, joints, values=nominal()[:-1])),
        "ik target": ("target", lambda: ck.inverse_kinematics(robot, pose().homogeneous)),
        "ik seed": ("seed", lambda: ck.inverse_kinematics(robot, pose(), seed=[0.0, 1.0])),
        "simulate measurements rng": ("rng",
                                      lambda: ck.simulate_measurements(robot, joints, rng=1)),
        "simulate measurements sigma": ("sigma_position_m", lambda: ck.simulate_measurements(
            robot, joints, sigma_position_m=0.0)),
        "read measurements path": ("path", lambda: ck.read_measurements(None, robot)),
        "read measurements unit": ("length_unit", lambda: ck.read_measurements(
            csv, robot, length_unit="cm")),
        "read measurements markers": ("markers", lambda: ck.read_measurements(
            csv, robot, markers=[0])),
        "read measurements sigma": ("sigma_rotation_rad", lambda: ck.read_measurements(
            csv, robot, sigma_rotation_rad=1e4)),
        "write measurements": ("measurements",
                               lambda: ck.write_measurements("x.csv", joints, robot)),
        "identify robot": ("robot", lambda: ck.identify("irb6600", measured)),
        "identify measurements": ("measurements", lambda: ck.identify(robot, joints)),
        "identify options": ("options",
                             lambda: ck.identify(robot, measured, {"model": "thesis"})),
        "identify registration": ("registration", lambda: ck.identify(
            robot, measured, registration=np.eye(4))),
        "identify base known": ("base_known",
                                lambda: ck.identify(robot, measured, base_known="yes")),
        "identify base given twice": ("identify_base", lambda: ck.identify(
            robot, measured, ck.IdentifyOptions(identify_base=True), base_known=True)),
        "calibrate base given twice": ("identify_base", lambda: ck.calibrate(
            robot, measured, 20, ck.IdentifyOptions(identify_base=True),
            registration=pin.SE3.Identity())),
        # an explicit False without a given base was overridden: the base was identified
        "identify base not identified": ("identify_base", lambda: ck.identify(
            robot, measured, ck.IdentifyOptions(identify_base=False))),
        "calibrate base not identified": ("identify_base", lambda: ck.calibrate(
            robot, measured, 20, ck.IdentifyOptions(identify_base=False))),
        "identify validation": ("validation",
                                lambda: ck.identify(robot, measured, validation=joints)),
        "identify progress": ("progress", lambda: ck.identify(robot, measured, progress=1)),
        "calibrate progress": ("progress",
                               lambda: ck.calibrate(robot, measured, 20, progress="bar")),
        "candidates progress": ("progress",
                                lambda: ck.candidate_poses(robot, 5, progress=True)),
        "select progress": ("progress", lambda: ck.select_poses(robot, joints, 10, progress=0)),
        "simulate progress": ("progress", lambda: ck.simulate(progress=[])),
        "calibrate select": ("select", lambda: ck.calibrate(robot, measured, 20.5)),
        "calibrate select text": ("select", lambda: ck.calibrate(robot, measured, "20")),
        "simulate settings": ("settings", lambda: ck.simulate({"noise": "N1"})),
        "simulate robot": ("robot", lambda: ck.simulate(robot="irb6600")),
        "simulate true values": ("true_values", lambda: ck.simulate(
            ck.SimulationSettings(random_sets=0), true_values=np.zeros(3))),
        "correct values": ("values", lambda: ck.correct(robot, None, [pose()])),
        "correct targets": ("targets",
                            lambda: ck.correct(robot, nominal(), pose().homogeneous)),
        "correct targets empty": ("targets", lambda: ck.correct(robot, nominal(), [])),
        "correct seeds": ("seeds", lambda: ck.correct(robot, nominal(), [pose()],
                                                      seeds=[[0.0, 1.0]])),
        "correct branch": ("branch",
                           lambda: ck.correct(robot, nominal(), [pose()], branch=2.0)),
        "register points": ("measured_tracker_m", lambda: ck.register([1, 2], GUIDES)),
        "register a point": ("measured_tracker_m['B']", lambda: ck.register(
            {**GUIDES, "B": np.array([1.0, np.nan, 0.0])}, GUIDES)),
        "register nominal": ("nominal_robot_m['C']", lambda: ck.register(
            GUIDES, {**GUIDES, "C": (0.0, 1.0)})),
        "read parameters path": ("path", lambda: ck.read_parameters(None, robot)),
        "read parameters robot": ("robot", lambda: ck.read_parameters(
            f"{examples}/irb6600/true_parameters.csv", "irb6600")),
        "read parameters complete": ("complete", lambda: ck.read_parameters(
            f"{examples}/irb6600/true_parameters.csv", robot, complete="no")),
        "rapid values": ("values", lambda: ck.rapid_module(robot, None, [])),
        "rapid corrections": ("corrections", lambda: ck.rapid_module(robot, nominal(), [])),
        "rapid corrections poses": ("corrections", lambda: ck.rapid_module(
            robot, nominal(), [pose()])),
        "read points path": ("path", lambda: ck.read_points(3)),
        "read registration path": ("path", lambda: ck.read_registration(None)),
        "parametric model values": ("values",
                                    lambda: ck.ParametricModel(robot.chain, np.zeros(3))),
        "parametric model joints": ("joints",
                                    lambda: ck.ParametricModel(robot.chain).fk(np.zeros(5))),
        "calibration rms data": ("data", lambda: ck.identify(robot, measured).rms(joints)),
        "calibration rms before": ("before", lambda: ck.identify(robot, measured).rms(
            measured, before="yes")),
        "calibration save": ("out_dir", lambda: ck.identify(robot, measured).save(5)),
        "simulation save": ("out_dir", lambda: ck.simulate(ck.SimulationSettings(
            candidates=30, select=12, random_sets=0)).save(None)),
        "correct max jump": ("max_jump",
                             lambda: ck.correct(robot, nominal(), [pose()], max_jump=10.0)),
        # 0.2.5: a ValueError, a result, or a MemoryError before
        "ik target nan": ("target", lambda: ck.inverse_kinematics(
            robot, pin.SE3(np.eye(3), np.array([np.nan, 0.0, 1.0])))),
        "ik target scaled": ("target", lambda: ck.inverse_kinematics(
            robot, pin.SE3(2.0 * pose().rotation, pose().translation))),
        "correct target inf": ("targets", lambda: ck.correct(
            robot, nominal(), [pin.SE3(np.eye(3), np.array([np.inf, 0.0, 1.0]))], branch=0)),
        "correct target mirrored": ("targets", lambda: ck.correct(
            robot, nominal(), [pin.SE3(-pose().rotation, pose().translation)], branch=0)),
        "calibration rms other robot": ("data", lambda: ck.identify(robot, measured).rms(
            ck.simulate_measurements(ck.load_robot("panda"), np.zeros((3, 7))))),
        "write measurements other robot": ("measurements", lambda: ck.write_measurements(
            "x.csv", measured, ck.load_robot("panda"))),
        "calibration files report": ("report",
                                     lambda: ck.identify(robot, measured).files(report="no")),
        "simulation files report": ("report", lambda: ck.simulate(ck.SimulationSettings(
            candidates=30, select=12, random_sets=0)).files(report="no")),
        "candidates count huge": ("count", lambda: ck.candidate_poses(robot, 10**12)),
        # 0.2.6: a scipy ValueError or a misleading NumericalError, or a result
        "identify registration nan": ("registration", lambda: ck.identify(
            robot, measured, registration=pin.SE3(np.eye(3), np.array([np.nan, 0.0, 0.0])))),
        "identify registration scaled": ("registration", lambda: ck.identify(
            robot, measured, registration=pin.SE3(2.0 * np.eye(3), np.zeros(3)))),
        "identify start in mm": ("start", lambda: ck.identify(
            robot, measured, ck.IdentifyOptions(start={"a2": 320.0}))),
        "fk values in mm": ("values", lambda: ck.forward_kinematics(
            robot, joints[0], robot.chain.table.nominal() * 1e3)),
        "simulate measurements values in mm": ("values", lambda: ck.simulate_measurements(
            robot, joints, robot.chain.table.nominal() * 1e3)),
        "calibration save inputs number": ("inputs", lambda: ck.identify(
            robot, measured).save("out", inputs={"x": 3})),
        "calibration summary inputs missing": ("inputs['registration']", lambda: ck.identify(
            robot, measured).summary({"registration": "/nonexistent.json"})),
        "calibration summary inputs text": ("inputs", lambda: ck.identify(
            robot, measured).summary("abc")),
        "calibration files inputs list": ("inputs",
                                          lambda: ck.identify(robot, measured).files([1])),
        "correct configurations ints": ("configurations", lambda: ck.correct(
            robot, nominal(), [pose()], configurations=[0])),
        "correct configurations text": ("configurations", lambda: ck.correct(
            robot, nominal(), [pose()], configurations="0")),
        "identifiability one pose": ("poses", lambda: ck.identifiability(robot, poses=1)),
        "identifiability markers few poses": ("poses", lambda: ck.identifiability(
            robot, kind="position", markers_m=[(0.0, 0.0, 0.1)], poses=5)),
        # a MeasurementSet made or edited by hand (dataclasses.replace)
        "measurements sigma zero": ("sigma_position", lambda: replace(
            measured, sigma_position=np.zeros_like(measured.sigma_position))),
        "measurements sigma negative": ("sigma_rotation", lambda: replace(
            measured, sigma_rotation=-measured.sigma_rotation)),
        "measurements positions short": ("positions", lambda: replace(
            measured, positions=measured.positions[:10])),
        "measurements kind text": ("kind", lambda: replace(measured, kind="poses")),
        "measurements rotations none": ("rotations",
                                        lambda: replace(measured, rotations=None)),
        "measurements rotations scaled": ("rotations", lambda: replace(
            measured, rotations=2.0 * measured.rotations)),
        "measurements joints flat": ("joints", lambda: replace(
            measured, joints=measured.joints.ravel())),
        "measurements line numbers": ("line_numbers", lambda: replace(
            measured, line_numbers=(1, 2))),
        "measurements position nan": ("positions", lambda: replace(
            measured, positions=np.full_like(measured.positions, np.nan))),
        "load_robot built-in base": ("base", lambda: ck.load_robot("irb6600",
                                                                   base="nothere")),
        "identify other robot": ("measurements", lambda: ck.identify(
            robot, ck.simulate_measurements(ck.load_robot("panda"), np.zeros((3, 7))))),
        "identify validation other robot": ("validation", lambda: ck.identify(
            robot, measured, validation=ck.simulate_measurements(ck.load_robot("panda"),
                                                                 np.zeros((3, 7))))),
        "register a far point": ("measured_tracker_m['B']", lambda: ck.register(
            {**GUIDES, "B": np.array([1e12, 0.0, 0.0])}, GUIDES)),
        "register an unnamed point": ("nominal_robot_m", lambda: ck.register(
            GUIDES, {**GUIDES, "": (0.0, 1.0, 0.0)})),
        # 0.2.10: an AttributeError, IndexError or ValueError (lxml's) before
        "parametric model robot": ("chain", lambda: ck.ParametricModel(robot)),
        "joint compliance robot": ("robot",
                                   lambda: ck.JointCompliance.of("irb6600", np.zeros(6))),
        "joint compliance values": ("values",
                                    lambda: ck.JointCompliance.of(robot, np.zeros(5))),
        "joint compliance setup a mass": ("setup", lambda: ck.JointCompliance.of(
            robot, np.zeros(6), 100.0)),
        "joint compliance unidentified past the chain": ("unidentified", lambda: (
            ck.JointCompliance.of(robot, np.zeros(6), None, (7,)))),
        "joint compliance unidentified float": ("unidentified", lambda: (
            ck.JointCompliance.of(robot, np.zeros(6), None, (1.5,)))),
        "joint compliance loads a number": ("calibration_loads", lambda: (
            ck.JointCompliance.of(robot, np.zeros(6), None, (1,), 5.0))),
        # shown as an array's shape, not its printed rows (the message's '\\n's)
        "measurements sigma axes per pose": ("sigma_axes", lambda: replace(
            measured, sigma_axes=np.tile(np.eye(3), (40, 1, 1)))),
        "measurements subset past the end": ("indices", lambda: measured.subset([100])),
        "measurements subset negative": ("indices", lambda: measured.subset([-1])),
        "measurements subset mask": ("indices",
                                     lambda: measured.subset(np.ones(40, dtype=bool))),
        "calibration urdf comment nul": ("comment", lambda: ck.identify(
            robot, measured).to_urdf(comment="a\x00b")),
        "calibration urdf comment number": ("comment", lambda: ck.identify(
            robot, measured).to_urdf(comment=5)),
        "write registration registration": ("registration", lambda: ck.write_registration(
            "r.json", pin.SE3.Identity())),
        "write registration warn": ("warn_mm", lambda: ck.write_registration(
            "r.json", ck.register(GUIDES, GUIDES), warn_mm=-1.0)),
        "write registration path": ("path", lambda: ck.write_registration(
            None, ck.register(GUIDES, GUIDES))),
    }


def test_a_payload_without_compliance_joints_is_refused(irb6600, joints, measured):
    """A payload or a gravity direction with no compliance to identify would change
    nothing: identify, calibrate, select_poses and identifiability refuse it, naming the
    compliance option (the command line showed this error alone before)."""
    loaded = ComplianceOptions("none", ComplianceSetup.from_mm(5.0, (0.0, 0.0, 50.0)))
    ceiling = ComplianceOptions("none", ComplianceSetup.from_mm(gravity="ceiling"))
    for compliance in (loaded, ceiling):
        options = ck.IdentifyOptions(compliance=compliance)
        with pytest.raises(ck.InputError, match="go with `compliance`"):
            ck.identify(irb6600, measured, options)
        with pytest.raises(ck.InputError, match="go with `compliance`"):
            ck.calibrate(irb6600, measured, 20, options)
        with pytest.raises(ck.InputError, match="go with `compliance`"):
            ck.select_poses(irb6600, joints, 20, compliance=compliance)
        with pytest.raises(ck.InputError, match="go with `compliance`"):
            ck.identifiability(irb6600, compliance=compliance)
    floor = ComplianceOptions("none", ComplianceSetup.from_mm(gravity="floor"))
    assert ck.identify(irb6600, measured, ck.IdentifyOptions(compliance=floor)).result


def check_refused(option, call):
    with pytest.raises(InvalidOption) as caught:
        call()
    error = caught.value
    assert error.option == option, str(error)
    assert str(error).startswith(f"`{option}` must be ")
    assert "\n" not in str(error) and "\\n" not in str(error)


@pytest.mark.parametrize("case", sorted(SETTINGS_CASES))
def test_wrong_settings_field_is_refused_naming_it(case):
    check_refused(*SETTINGS_CASES[case])


API_CASE_NAMES = sorted(api_cases(None, None, None, None))


@pytest.mark.parametrize("case", API_CASE_NAMES)
def test_wrong_api_argument_is_refused_naming_it(case, irb6600, joints, measured, root,
                                                 tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # "write measurements" would write x.csv here
    check_refused(*api_cases(irb6600, joints, measured, root / "examples")[case])
    assert not (tmp_path / "x.csv").exists()


def test_accepted_values_are_handed_on_in_plain_form():
    """numpy scalars, enum names and lists come out as Python ints, floats, members and
    tuples (what the results and summary.json record)."""
    settings = ck.SelectionSettings(np.int64(30), index="O2", method="detmax", init="random",
                                    removal_fraction=np.float32(0.5))
    assert type(settings.count) is int and settings.count == 30
    assert settings.index is Index.O2 and settings.method is Method.DETMAX
    assert type(settings.removal_fraction) is float and settings.removal_fraction == 0.5
    simulation = ck.SimulationSettings(sensor_mm=[3500, 0, 1500], candidates=np.int32(60),
                                       select=np.int64(20), max_incline_deg=np.float64(25))
    assert simulation.sensor_mm == (3500.0, 0.0, 1500.0)
    assert all(type(v) is float for v in simulation.sensor_mm)
    assert type(simulation.candidates) is int and type(simulation.select) is int
    assert ck.SolverSettings(ftol=1).ftol == 1.0 and type(ck.SolverSettings(ftol=1).ftol) is float
    assert arguments.marker_numbers(np.array([2, 1])) == (2, 1)
    workcell = ck.WorkcellConstraint(floor_z_m=np.float64(0.2), self_collision=np.bool_(True))
    assert workcell.self_collision is True and type(workcell.floor_z_m) is float


def tracker_and_robot_frame_data(irb6600, joints):
    """(robot_T_tracker, the IRB 6600's simulated poses in the robot frame, the same in a
    tracker's frame 2 m away and turned)."""
    frame = pin.SE3(pin.rpy.rpyToMatrix(0.01, -0.02, 0.3), np.array([2.0, -0.5, 0.1]))
    robot_frame = ck.simulate_measurements(irb6600, joints, rng=np.random.default_rng(4))
    tracker_T_robot = frame.inverse()
    tracker = replace(robot_frame,
                      positions=robot_frame.positions @ tracker_T_robot.rotation.T
                      + tracker_T_robot.translation,
                      rotations=tracker_T_robot.rotation @ robot_frame.rotations)
    return frame, robot_frame, tracker


def test_a_registration_object_is_its_transform(irb6600, joints):
    """``registration=`` takes register()'s Registration as well as its SE3: the same fit."""
    frame, robot_frame, tracker = tracker_and_robot_frame_data(irb6600, joints)
    points = {name: np.array(p) for name, p in
              (("A", (0.0, 0.0, 0.0)), ("B", (1.0, 0.0, 0.0)), ("C", (0.0, 1.0, 0.0)),
               ("D", (0.0, 0.0, 1.0)))}
    registration = ck.register({n: frame.actInv(p) for n, p in points.items()}, points)
    assert np.allclose(registration.robot_T_tracker.homogeneous, frame.homogeneous)
    by_object = ck.identify(irb6600, tracker, registration=registration)
    by_transform = ck.identify(irb6600, tracker, registration=registration.robot_T_tracker)
    assert np.array_equal(by_object.chain_values, by_transform.chain_values)
    straight = ck.identify(irb6600, robot_frame, base_known=True)
    assert np.allclose(by_object.chain_values, straight.chain_values, atol=1e-9)


def test_a_calibrations_own_robot_frame_data_are_not_registered_again(irb6600, joints):
    """identification_data and validation_data are in the robot frame; `rms` applied the
    registration to them again (2474 mm for a 0.03 mm fit) and `identify` would too. Data
    registered once are taken as they are by `rms` and with a known base, and refused with
    another registration. The registration and the result's arrays are the calibration's
    own: editing the caller's SE3, or an array it was handed, had changed the fit's RMS."""
    frame, robot_frame, tracker = tracker_and_robot_frame_data(irb6600, joints)
    given = pin.SE3(frame)
    fit = ck.identify(irb6600, tracker.subset(range(30)), registration=given,
                      validation=tracker.subset(range(30, len(tracker))))
    assert fit.identification_data.registered and not tracker.registered
    assert fit.rms(fit.validation_data) == fit.validation_rms() == fit.rms(
        tracker.subset(range(30, len(tracker))))
    assert fit.rms(fit.identification_data)["position_mm"] < 0.1
    again = ck.identify(irb6600, fit.identification_data, base_known=True)
    assert np.allclose(again.chain_values, fit.chain_values, atol=1e-9)
    with pytest.raises(ck.InputError, match="in the robot frame already"):
        ck.identify(irb6600, fit.identification_data, registration=frame)
    in_mm = tracker.subset(range(30, len(tracker)))
    with pytest.raises(ck.InputError, match="length_unit"):  # metres read as mm: 2.6e6 mm
        fit.rms(replace(in_mm, positions=in_mm.positions * 1000.0))
    rms = fit.validation_rms()
    given.translation = np.array([0.0, 0.0, 0.0])  # the caller's object, changed after
    assert fit.rms(tracker.subset(range(30, len(tracker)))) == rms
    with pytest.raises(ValueError, match="read-only"):
        fit.result.estimate[0] += 1.0
    with pytest.raises(ValueError, match="read-only"):
        fit.result.covariance[0, 0] = 0.0


def test_what_a_fresh_script_meets(irb6600, measured):
    """In a fresh interpreter ck.registration is there (the docs use
    ck.registration.TABLE_6_2_GUIDES_MM; it worked only once another call had imported it);
    identifiability takes the kind as text as every other function does (an AttributeError
    before); fixing every parameter is named (an IndexError before); a URDF that is not there
    is named so (not "needs base and tip")."""
    import subprocess
    import sys

    script = ("import calibkit as ck; "
              "print(len(ck.registration.TABLE_6_2_GUIDES_MM), ck.errors.InputError.__name__)")
    run = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.split() == ["4", "InputError"], run.stderr
    space, found = ck.identifiability(irb6600, kind="position", markers_m=[(0.0, 0.0, 0.1)])
    expected = ck.identifiability(irb6600, kind=ck.MeasurementKind.POSITION,
                                  markers_m=[(0.0, 0.0, 0.1)])[1]
    assert found == expected and found.identifiable
    with pytest.raises(ck.InputError, match="no parameter left to identify: every parameter "
                                            "of the thesis model is in `fixed`"):
        ck.identify(irb6600, measured, ck.IdentifyOptions(fixed=irb6600.chain.table.names),
                    base_known=True)
    with pytest.raises(ck.InputError, match="nothere.urdf: URDF file not found"):
        ck.load_robot("/tmp/nothere.urdf")


def test_a_measurement_set_keeps_its_own_read_only_arrays(irb6600, joints):
    """A set made from the caller's arrays does not follow later edits of them (a
    calibration's validation RMS moved when the caller edited the joints it had passed),
    and its own arrays cannot be edited in place."""
    caller_joints = joints.copy()
    data = ck.simulate_measurements(irb6600, caller_joints, rng=np.random.default_rng(2))
    fit = ck.calibrate(irb6600, data, ck.SelectionSettings(20), base_known=True)
    before = fit.validation_rms()
    caller_joints += 0.1
    assert fit.validation_rms() == before
    assert np.array_equal(data.joints, joints)
    with pytest.raises(ValueError, match="read-only"):
        data.joints[0, 0] = 1.0
    with pytest.raises(ValueError, match="read-only"):
        data.subset([0, 1]).positions[0] += 1.0
    # a calibration's values too: each access was a fresh writeable copy, so an edit in
    # place changed nothing, silently
    for name in ("values", "chain_values", "start_values", "std_error", "marker_offsets_m"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(fit, name)[...] = 0.0
    edited = fit.chain_values.copy()  # what to do instead
    edited[0] += 1.0
    assert edited[0] == fit.chain_values[0] + 1.0


def test_simulate_runs_the_settings_robot_or_refuses_another(irb6600):
    """A Robot handed to simulate must be the settings' robot: another one ran silently while
    the summary named the settings' robot."""
    ur5 = ck.load_robot("ur5")
    with pytest.raises(ck.InputError, match="`robot` ur5 is not the settings' robot 'irb6600'"):
        ck.simulate(ck.SimulationSettings(random_sets=0), robot=ur5)
    small = ck.SimulationSettings(robot="ur5", candidates=40, select=20, random_sets=0)
    assert ck.simulate(small, robot=ur5).summary()["robot"] == "ur5"
    with pytest.raises(ck.InputError, match="not the settings' robot 'ur5'"):
        ck.simulate(small, robot=irb6600)


def test_a_users_urdf_named_like_a_built_in_robot_is_the_users(tmp_path):
    """A user's ur5.urdf is named ur5 (its stem): it was taken for the built-in, so simulate
    refused the robot loaded from it, and accepted it for the built-in ur5."""
    import shutil  # noqa: PLC0415

    built_in = ck.load_robot("ur5")
    copy = tmp_path / "ur5.urdf"
    shutil.copy(built_in.urdf_path, copy)
    users = ck.load_robot(str(copy), built_in.chain.base_name, built_in.chain.tip_name)
    assert users.name == "ur5" and not users.built_in and built_in.built_in
    settings = ck.SimulationSettings(robot=str(copy), base=built_in.chain.base_name,
                                     tip=built_in.chain.tip_name, candidates=40, select=20,
                                     random_sets=0)
    assert ck.simulate(settings, robot=users).summary()["inputs"]["robot"]["path"] == str(copy)
    with pytest.raises(ck.InputError, match="not the settings' robot 'ur5'"):
        ck.simulate(ck.SimulationSettings(robot="ur5", candidates=40, select=20,
                                          random_sets=0), robot=users)


def test_simulated_joints_far_outside_the_limits_are_refused(irb6600, joints):
    """Degrees given as radians were simulated as a robot cannot move (a file's joints are
    refused so; the API took them): now named, row and joint, unless asked for."""
    degrees = joints.copy()
    degrees[7, 2] = 60.0
    with pytest.raises(ck.InputError, match=r"`joints` row 7 \(0-based\), q3: 60 rad is "
                                            r"outside the joint's limits .*are these degrees"):
        ck.simulate_measurements(irb6600, degrees)
    assert len(ck.simulate_measurements(irb6600, degrees, check_joint_limits=False)) == 40


def test_read_parameters_takes_complete_by_position_as_before(irb6600, root):
    """0.2.5 scripts call read_parameters(path, table, False); a robot goes in the table's
    place now, and both give the same values."""
    path = root / "examples" / "irb6600" / "true_parameters.csv"
    by_table = ck.read_parameters(path, irb6600.chain.table, False)
    assert np.array_equal(by_table, ck.read_parameters(path, irb6600, complete=False))


def test_rms_of_data_of_another_kind_names_both_kinds(irb6600, joints, measured):
    """Position data given to a calibration from full poses: the kinds are named (0.2.6
    said 'the data have markers (1,), the calibration ()')."""
    calibration = ck.identify(irb6600, measured)
    points = ck.simulate_measurements(irb6600, joints, kind="position")
    with pytest.raises(ck.InputError, match="the data are position data, the calibration "
                                            "was identified from pose data"):
        calibration.rms(points)


def test_simulate_reads_its_deviations_file(root):
    """SimulationSettings(deviations="file", deviations_file=...) alone simulates the file's
    robot, as `calibkit simulate --deviations FILE` does; it was an error asking for
    `true_values` (the command line read the file itself)."""
    path = root / "examples" / "irb6600" / "true_parameters.csv"
    small = dict(candidates=40, select=30, random_sets=0)
    settings = ck.SimulationSettings(deviations="file", deviations_file=str(path), **small)
    robot = ck.load_robot("irb6600")
    true_values = ck.read_parameters(path, robot, complete=False)
    given = ck.simulate(ck.SimulationSettings(**small), true_values=true_values)
    read = ck.simulate(settings).summary()
    expected = given.summary()
    # the same run but for where the truth came from, which each summary names
    assert read["settings"].pop("deviations") == "file"
    assert read["settings"].pop("deviations_file") == str(path)
    assert read.pop("inputs")["deviations"]["path"] == str(path)
    assert expected["settings"].pop("deviations") == "values"
    assert expected["settings"].pop("deviations_file") is None
    assert expected.pop("inputs") == {"true_values": {
        "source": "simulate(true_values=...): chain parameters, m and rad",
        "sha256": hashlib.sha256(np.asarray(true_values, dtype="<f8").tobytes()).hexdigest()}}
    for summary in (read, expected):
        summary.pop("seconds")
    assert read == expected
    assert read["rms_initial"]["position_mm"] > 1.0  # the file's robot, not the nominal one


def test_true_values_are_the_one_source_of_the_true_robot(root):
    """``true_values`` with a deviations file was run with the values while the summary named
    the file (and its hash) as the truth (review r221b); now either source alone, and
    'values' `deviations` without values is refused."""
    path = root / "examples" / "irb6600" / "true_parameters.csv"
    small = dict(candidates=40, select=30, random_sets=0)
    values = ck.read_parameters(path, ck.load_robot("irb6600"), complete=False)
    with pytest.raises(ck.InputError, match="`true_values` and `deviations_file` .* both "
                                            "give the true robot"):
        ck.simulate(ck.SimulationSettings(deviations="file", deviations_file=str(path),
                                          **small), true_values=values)
    with pytest.raises(ck.InputError, match="`true_values` and 'random' `deviations` both"):
        ck.simulate(ck.SimulationSettings(deviations="random", **small), true_values=values)
    with pytest.raises(ck.InputError, match="'values' take the true robot from `true_values`"):
        ck.simulate(ck.SimulationSettings(deviations="values", **small))
    named = ck.simulate(ck.SimulationSettings(deviations="values", **small),
                        true_values=values).summary()
    assert named["settings"]["deviations"] == "values" and "true_values" in named["inputs"]


def test_a_simulation_worse_than_the_nominal_robot_is_warned_of():
    """100 mm / 100 mrad of noise: the 30 selected poses calibrate the robot to worse than
    its nominal model (exit 0 and no word before); N1 calibrates it."""
    small = dict(candidates=40, select=30, random_sets=0)
    noisy = ck.simulate(ck.SimulationSettings(noise="100,100", **small))
    summary = noisy.summary()
    assert summary["rms_after"]["position_mm"] > summary["rms_initial"]["position_mm"]
    assert "validates worse than the nominal one" in noisy.worse_than_nominal_warning
    assert ck.simulate(ck.SimulationSettings(noise="N1", **small)).worse_than_nominal_warning \
        is None


def test_a_tuple_of_numpy_numbers_is_shown_as_numbers():
    """An option given as a tuple of numpy floats (the command line's parsed X,Y,Z) was
    shown as (np.float64(1000000000.0), np.float64(0.0), ...)."""
    from calibkit.errors import InvalidOption

    error = InvalidOption("tool_cog_mm", tuple(np.array([1e9, 0.0, 2.5])), "within 10 m")
    assert str(error) == "`tool_cog_mm` must be within 10 m, got (1e+09, 0, 2.5)"


def test_nan_among_numbers_of_the_right_shape_is_named(irb6600):
    """A NaN in joints or values of the right shape was shown by the shape alone ("got a
    list of 6 items"), which looks right."""
    with pytest.raises(ck.InvalidOption, match=r"got a list of 6 items, with 1 NaN or "
                                               r"infinite entry$"):
        ck.forward_kinematics(irb6600, [np.nan, 0, 0, 0, 0, 0])
    with pytest.raises(ck.InvalidOption, match=r"got an array of shape \(43,\) \(float64\), "
                                               r"with 2 NaN or infinite entries$"):
        values = irb6600.chain.table.nominal().copy()
        values[[3, 7]] = [np.inf, np.nan]
        ck.forward_kinematics(irb6600, np.zeros(6), values)
    with pytest.raises(ck.InvalidOption, match=r"got \(0, 1, 2\)$"):  # finite: as before
        ck.forward_kinematics(irb6600, np.arange(3.0))


def test_unit_slips_in_the_set_up_are_refused(irb6600, tmp_path, capsys):
    """A sensor 3.8 km away (mm given as m), one inside the base (m given as mm), a floor
    200 m down and a marker 100 m from the tip were accepted (the simulation ran to its end
    with the sensor at the base); each is refused naming its argument, on the command line
    as typed (mm). A sensor at a real set-up's distance still is not."""
    from calibkit.cli import main  # noqa: PLC0415

    with pytest.raises(ck.InvalidOption, match=r"`sensor_m` must be within 200 m of the "
                                               r"robot's base \(it is 3.81 km away"):
        ck.candidate_poses(irb6600, 5, sensor_m=(3500, 0, 1500))
    with pytest.raises(ck.InvalidOption, match=r"`sensor_m` must be at least 182 mm from the "
                                               r"base origin .* it is 50 mm away, inside"):
        ck.candidate_poses(irb6600, 5, sensor_m=(0, 0, 0.05))
    assert len(ck.candidate_poses(irb6600, 5, sensor_m=(0.3, 0, 0.1)).joints) == 5
    with pytest.raises(ck.InvalidOption, match="`sensor_mm` must be at least 182 mm"):
        ck.simulate(ck.SimulationSettings(sensor_mm=(3.5, 0, 1.5), random_sets=2))
    with pytest.raises(ck.InvalidOption, match=r"`floor_z_m` must be a finite number >= -100 "
                                               r"and <= 100"):
        ck.WorkcellConstraint(floor_z_m=200.0)
    with pytest.raises(ck.InvalidOption, match=r"`markers_m` must be points within 10 m of "
                                               r"the tip \(millimetres given as metres\?\), "
                                               r"got marker 2 100 m away$"):
        ck.simulate_measurements(irb6600, np.zeros((3, 6)), kind=ck.MeasurementKind.POSITION,
                                 markers_m=[[0, 0, 0.1], [0, 0, 100]])
    with pytest.raises(ck.InvalidOption, match=r"`markers_mm` must be points within 10000 mm "
                                               r"of the tip \(marker 1 is 1e\+06 mm away"):
        ck.SimulationSettings(measure="position", markers_mm=((0, 0, 1e6),))
    out = tmp_path / "c.csv"
    assert main(["candidates", "--count", "3", "--sensor", "3.5,0,1.5", "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: --sensor must be at least 182 mm") and \
        err.endswith("got '3.5,0,1.5'\n") and not out.exists()


def test_a_sensor_too_far_is_answered_in_the_unit_it_was_given_in(tmp_path, capsys):
    """--sensor is in mm (simulate's `sensor_mm` too): a sensor 350 m out had been answered
    in metres and kilometres ("within 200 m of the robot's base (it is 0.35 km away:
    millimetres given as metres?)"), and the guess was the API's sensor_m slip, not one of a
    value typed in mm. It is answered in mm now, the distance |(350000, 0, 1500)| mm; the
    API's `sensor_m` keeps its metres."""
    from calibkit.cli import main  # noqa: PLC0415

    far = f"{np.hypot(350000.0, 1500.0):.0f}"
    assert far == "350003"
    for command in (["simulate", "--noise", "N1"], ["candidates", "--count", "3"]):
        out = tmp_path / command[0]
        assert main([*command, "--sensor", "350000,0,1500", "--out", str(out)]) == 2
        got = "(350000, 0, 1500)" if command[0] == "simulate" else "'350000,0,1500'"
        assert capsys.readouterr().err == ("error: --sensor must be within 200000 mm of the "
                                           f"robot's base (it is {far} mm away), got {got}\n")
        assert not out.exists()
    with pytest.raises(ck.InvalidOption, match=r"`sensor_mm` must be within 200000 mm of the "
                                               rf"robot's base \(it is {far} mm away\)"):
        ck.simulate(ck.SimulationSettings(sensor_mm=(350000, 0, 1500), random_sets=2))
    with pytest.raises(ck.InvalidOption, match=r"`sensor_m` must be within 200 m of the "
                                               r"robot's base \(it is 0.35 km away"):
        ck.candidate_poses(ck.load_robot("irb6600"), 5, sensor_m=(350, 0, 1.5))


def test_the_sensor_constraints_are_answered_with_the_flags_in_their_units(tmp_path,
                                                                            capsys):
    """--beam-radius is in mm (simulate's `beam_radius_mm` too): one so small it is 0 in
    metres (5e-324 mm) was refused as the API's `beam_radius_m`, "--beam-radius must be a
    finite number > 0 (m), got 0.0", a unit and a value the user did not type. It is
    answered in mm with the value typed. The sampling's own errors name --max-incline and
    --beam-radius (no value in another unit), for both commands."""
    from calibkit.cli import main  # noqa: PLC0415

    for command in (["simulate", "--noise", "N1", "--candidates", "50", "--select", "10",
                     "--random-sets", "0"], ["candidates", "--count", "5"]):
        out = tmp_path / command[0]
        assert main([*command, "--beam-radius", "5e-324", "--out", str(out)]) == 2
        assert capsys.readouterr().err == ("error: --beam-radius must be a finite number > 0 "
                                           "(mm) that is not 0 in metres, got 5e-324\n")
        assert main([*command, "--max-incline", "0.01", "--out", str(out)]) == 3
        count = command[command.index("--candidates") + 1] if command[0] == "simulate" \
            else "5"
        assert capsys.readouterr().err == (
            "error: only 0 of 200000 random configurations face the sensor, a rate at which "
            f"{count} would take more than 5000000 draws; move the sensor or raise "
            "--max-incline\n")
        assert main([*command, "--beam-radius", "1e6", "--out", str(out)]) == 3
        assert capsys.readouterr().err == (
            f"error: only 0 of {count} random configurations pass the work-cell checks (beam) "
            f"out of {100 * int(count) + 10_000} that face the sensor; relax the checks or "
            "move the sensor; the beam's capsule reaches the tip frame's origin, so a tip "
            "frame on or next to the robot's collision geometry blocks it in every pose (a "
            "smaller --beam-radius, or a tip farther out)\n")
        assert not out.exists()
    with pytest.raises(ck.InvalidOption, match=r"^`beam_radius_mm` must be a finite number > 0 "
                                               r"\(mm\) that is not 0 in metres, got 5e-324$"):
        ck.simulate(ck.SimulationSettings(beam_radius_mm=5e-324, random_sets=2))
    with pytest.raises(ck.InvalidOption, match=r"^`beam_radius_m` must be a finite number > 0 "
                                               r"\(m\), got 0.0$"):
        ck.WorkcellConstraint(beam_radius_m=0.0)


def test_validation_of_other_points_is_refused(irb6600, joints):
    """Identification data of the end-effector frame's point (x, y, z columns: the tool)
    validated on numbered markers (offsets): the command line compared the frame's point
    with marker 1 of another file (a 54 mm 'validation RMS', every pose an outlier, exit
    0). The two conventions are refused together, asking to rename the columns when the
    points are the same."""
    import dataclasses

    data = ck.simulate_measurements(irb6600, joints, kind=ck.MeasurementKind.POSITION,
                                    markers_m=[(0.05, 0.0, 0.02)],
                                    rng=np.random.default_rng(3))
    frame_point = dataclasses.replace(data, point_is_frame=True)
    with pytest.raises(ck.InputError, match=r"validation data measure marker 1 \(columns x1, "
                                            r"y1, z1, ...\), the identification data the "
                                            r"end-effector frame's point \(columns x, y, z\)"):
        ck.identify(irb6600, frame_point, validation=data, base_known=True)

    calibration = ck.identify(irb6600, data, validation=data, base_known=True, warn=False)
    assert calibration.validation_rms()["position_mm"] < 0.1


def test_joints_in_degrees_are_refused_as_a_files_are(irb6600, joints):
    """The command line refuses joints far outside the limits ("are these degrees?"); the
    library computed them silently: forward kinematics, a selection among candidates in
    degrees, an IK seed in degrees, a joint-1 sampling range in degrees (clipped to the
    limits without a word). Each is refused now; check_joint_limits=False takes them."""
    degrees = np.degrees(joints[:5])
    with pytest.raises(ck.InputError, match=r"`joints` row 0 .*are these degrees"):
        ck.forward_kinematics(irb6600, degrees)
    assert len(ck.forward_kinematics(irb6600, degrees, check_joint_limits=False)) == 5
    with pytest.raises(ck.InputError, match="are these degrees"):
        ck.select_poses(irb6600, np.degrees(joints), 20)
    target = ck.forward_kinematics(irb6600, joints[0])[0]
    with pytest.raises(ck.InputError, match=r"`seed` row 0 .*are these degrees"):
        ck.inverse_kinematics(irb6600, target, seed=np.degrees(joints[0]))
    with pytest.raises(ck.InvalidOption, match=r"`joint1_range_rad`.*q1 -90 rad, past a turn"):
        ck.candidate_poses(irb6600, 5, joint1_range_rad=(-90.0, 90.0))
    with pytest.raises(ck.InvalidOption, match=r"`upper`.*q3"):
        ck.candidate_poses(irb6600, 5, upper=[1.0, 1.0, 90.0, 1.0, 1.0, 1.0])
    wide = [-4.0] * 6  # wider than the limits: narrows nothing
    assert len(ck.candidate_poses(irb6600, 5, joint1_range_rad=(-1.0, 1.0), lower=wide).joints) \
        == 5


def test_a_prismatic_joint_past_its_limits_is_named_in_the_callers_unit(tmp_path, capsys):
    """Review r218 F3: the API's error for a prismatic joint said "check `length_unit`",
    which forward_kinematics does not take (its joints are SI), and showed the metres it was
    given in mm. It shows them in m and says so; the command line shows a file's values in
    the file's unit and names --length-unit. (The URDF's limits: -0.3..0.3 m.)"""
    from calibkit.cli import main  # noqa: PLC0415
    from tests.helpers import six_axis_urdf

    text = six_axis_urdf().replace('<joint name="j3" type="revolute">',
                                   '<joint name="j3" type="prismatic">')
    text = text.replace('<limit lower="-3" upper="3"', '<limit lower="-0.3" upper="0.3"', 3)
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    robot = ck.load_robot(str(urdf), "base_link", "tool")
    with pytest.raises(ck.InputError) as raised:
        ck.forward_kinematics(robot, [0.0, 0.0, 150.0, 0.0, 0.0, 0.0])  # 150 mm meant
    assert str(raised.value) == (
        "`joints` row 0 (0-based), q3: 150 m is outside the joint's limits [-0.3, 0.3] m (by "
        "more than 5% of its range; 1 value(s) in all); prismatic joints are in m (mm "
        "given?) (`check_joint_limits=False` accepts them)")
    # review r218b: a value merely out of range gets no unit hint
    with pytest.raises(ck.InputError) as raised:
        ck.forward_kinematics(robot, [0.0, 0.0, 0.5, 0.0, 0.0, 0.0])
    assert str(raised.value).endswith("1 value(s) in all) (`check_joint_limits=False` accepts "
                                      "them)")
    # a file read from Python names the API's argument (review r221b: it named the
    # command line's flag), the command line its flag (below)
    far = tmp_path / "far.csv"
    far.write_text("q1,q2,q3,q4,q5,q6\n0,0,1500,0,0,0\n")
    with pytest.raises(ck.InputError) as raised:
        ck.read_measurements(far, robot)
    assert str(raised.value).endswith("(`check_joint_limits=False` accepts them)")
    # a file's: in its unit, with --length-unit named where mm read as m would fit (150 m
    # for +-0.3 m), not for a value merely out of range (1500 mm for +-300 mm)
    for unit, value, limits, hint in (("mm", "1500", "[-300, 300] mm", ""),
                                      ("m", "150", "[-0.3, 0.3] m", "; check --length-unit")):
        joints = tmp_path / f"q_{unit}.csv"
        joints.write_text(f"q1,q2,q3,q4,q5,q6\n0,0,{value},0,0,0\n")
        assert main(["fk", "--robot", str(urdf), "--base", "base_link", "--tip", "tool",
                     "--joints", str(joints), "--length-unit", unit,
                     "--out", str(tmp_path / "fk.csv")]) == 2
        assert capsys.readouterr().err == (
            f"error: {joints}, line 2, column 'q3': {value} {unit} is outside the joint's "
            f"limits {limits} (by more than 5% of its range; 1 value(s) in all){hint} "
            "(--ignore-joint-limits accepts them)\n")


def test_read_parameters_names_parameters_csv_for_the_other_files_of_a_calibration(
        irb6600, measured, tmp_path):
    """The parameters.json and parameters.yaml that Calibration.save writes beside
    parameters.csv failed as a CSV ('line 2: 2 fields, expected 1'); each is named, by its
    suffix (a YAML file may start with a comment or ---) or by its first line (under another
    name), and parameters.csv is asked for."""
    out = tmp_path / "cal"
    ck.identify(irb6600, measured, base_known=True, warn=False).save(out, report=False)
    for name, kind in (("parameters.json", "JSON"), ("parameters.yaml", "YAML")):
        with pytest.raises(ck.InputError, match=f"{name}: a {kind} file, not a parameters "
                                                "CSV: read parameters.csv"):
            ck.read_parameters(out / name, irb6600)
    with pytest.raises(ck.InputError, match="a JSON file, not a parameters CSV"):
        ck.read_compliance(out / "parameters.json", irb6600, payload_mass_kg=0.0)
    commented = tmp_path / "edited.yaml"
    commented.write_text("---\n" + (out / "parameters.yaml").read_text())
    with pytest.raises(ck.InputError, match="a YAML file, not a parameters CSV"):
        ck.read_parameters(commented, irb6600)
    for name, kind in (("parameters.json", "JSON"), ("parameters.yaml", "YAML")):
        renamed = tmp_path / f"{kind}.csv"
        renamed.write_text((out / name).read_text())
        with pytest.raises(ck.InputError, match=f"a {kind} file, not a parameters CSV"):
            ck.read_parameters(renamed, irb6600)
    values = ck.read_parameters(out / "parameters.csv", irb6600)
    assert values.shape == irb6600.chain.table.nominal().shape


def test_kinematics_messages_name_the_api_arguments_and_units(irb6600):
    """A target 100 m away was told to check its units '(mm)', an API target being in
    metres; a pose reachable only outside the limits was told to 'give `seeds`' where the
    argument is `seed`."""
    with pytest.raises(ck.NumericalError, match=r"out of reach: .*check the target's units "
                                                r"\(m\) and frame$"):
        ck.inverse_kinematics(irb6600, pin.SE3(np.eye(3), np.array([100.0, 0.0, 0.0])))
    q = np.zeros(6)
    q[1] = irb6600.chain.upper[1] + 0.3
    outside = ck.forward_kinematics(irb6600, q, check_joint_limits=False)[0]
    for seed in (None, np.clip(q, irb6600.chain.lower, irb6600.chain.upper)):
        with pytest.raises(ck.NumericalError, match="or give `seed` near a solution$"):
            ck.inverse_kinematics(irb6600, outside, seed=seed)


def test_output_errors_name_the_api_argument_and_the_command_line_its_flag(
        irb6600, measured, tmp_path):
    """``Calibration.save`` onto a file and ``write_measurements`` onto a folder were told of
    the command line's `out` (review r223 L3); they name ``out_dir`` and ``path``, which the
    command line still shows as its --out."""
    from calibkit.cli.errors import render

    a_file = tmp_path / "parameters.csv"
    a_file.write_text("x\n")
    calibration = ck.identify(irb6600, measured)
    with pytest.raises(ck.InputError) as caught:
        calibration.save(a_file)
    assert str(caught.value) == f"`out_dir` {a_file}: {a_file} is a file, not a folder"
    assert render(caught.value) == f"--out {a_file}: {a_file} is a file, not a folder"
    with pytest.raises(ck.InputError, match=f"^`path` {tmp_path} is a folder; "):
        ck.write_measurements(tmp_path, measured, irb6600)


def test_the_command_line_shows_the_rapid_fields_as_their_flags():
    """The API names RapidSettings' fields (module, procedure, tool, tool_mass_kg,
    tool_cog_mm); the command line shows its flags for them."""
    from calibkit.cli.errors import render

    for settings, flag in ((dict(module="1abc"), "--rapid-module"),
                           (dict(module="X", procedure="x"), "--rapid-proc"),
                           (dict(tool="tooldata"), "--rapid-tool"),
                           (dict(tool_mass_kg=0.0004), "--tool-mass"),
                           (dict(tool_cog_mm=(1e9, 0.0, 0.0)), "--tool-cog")):
        with pytest.raises(InvalidOption) as caught:
            ck.RapidSettings(**settings)
        assert render(caught.value).startswith(f"{flag} must be "), render(caught.value)


def test_a_joint_compliance_field_error_is_still_a_value_error(irb6600):
    """JointCompliance's field checks raised ValueError; they are InvalidOptions naming the
    field now, and still ValueErrors for code that caught those."""
    for fields in (((0, 0), (1.0, 2.0)), ((1,), (1.0, 2.0)), ((1,), 5.0)):
        with pytest.raises(ValueError) as caught:
            ck.JointCompliance.of(irb6600, np.zeros(6), None, *fields)
        assert isinstance(caught.value, InvalidOption)
        assert caught.value.option in ("unidentified", "calibration_loads")


def test_fixing_a_parameter_the_model_does_not_have_is_warned_of(irb6600, measured):
    """`fixed` d3 with the thesis model (which has no d3 of its own: the Hayati beta takes
    its place) was taken silently: fixing it changes nothing. It is named; fixing one of the
    model's parameters is not."""
    from tests.helpers import emitting

    idle = emitting(ck.identify, irb6600, measured, ck.IdentifyOptions(fixed=("d3", "a2")),
                    base_known=True)
    assert idle.result.idle_fixed == ("d3",)
    assert "`fixed` d3: not a parameter of the thesis model" in " ".join(idle.warnings)
    kept = ck.identify(irb6600, measured, ck.IdentifyOptions(fixed=("a2",)), base_known=True)
    assert kept.result.idle_fixed == () and kept.result.idle_fixed_warning is None
    # PRESS hands the fit its own candidates, without the fixed ones: still the model's
    press = ck.identify(irb6600, measured, ck.IdentifyOptions(fixed=("a2", "tool_x")),
                        base_known=True, parameter_selection="press", warn=False)
    assert press.result.idle_fixed == ()  # tool_x: the offsets model's, where PRESS starts



def test_fixing_a_compliance_says_what_the_model_lacks(irb6600, measured):
    """A compliance not among those identified is named as such (it had been "not a
    parameter of the thesis model"), and one of a model without compliances says that only
    `compliance` adds it (it had been an unknown parameter)."""
    from tests.helpers import emitting

    setup = ck.ComplianceSetup.from_mm(150.0, (0.0, 0.0, 200.0))
    some = emitting(ck.identify, irb6600, measured, ck.IdentifyOptions(
        fixed=("c1",), compliance=ck.ComplianceOptions("J2,J3", setup)), base_known=True)
    assert "`fixed` c1: not among the compliances identified (`compliance`)" in \
        " ".join(some.warnings)
    with pytest.raises(ck.InputError, match="^`fixed` names the compliance c1, which the "
                       "model has only when `compliance` asks"):
        ck.identify(irb6600, measured, ck.IdentifyOptions(fixed=("c1",)), base_known=True)


def test_the_report_shows_the_runs_warnings(irb6600, joints):
    """report.html showed only the compliance section's warnings: a blunder that carried the
    validation RMS was in summary.json alone. The run's warnings are listed at the top; the
    model-error sentence no longer says "the model does not explain the data" at a ratio of
    1."""
    from calibkit.report.html import identification_report

    data = ck.simulate_measurements(irb6600, joints, rng=np.random.default_rng(6))
    positions = data.positions.copy()
    positions[7, 0, 0] += 0.005  # a 5 mm blunder on one pose
    blundered = replace(data, positions=positions)
    fit = ck.identify(irb6600, blundered, base_known=True, warn=False)
    assert fit.warnings  # the blunder is named
    text = identification_report(fit.summary(), "name\n")
    assert "<h2>Warnings</h2>" in text
    assert all(html.escape(w) in text for w in fit.warnings)
    clean = ck.identify(irb6600, data, base_known=True, warn=False)
    text = identification_report(clean.summary(), "name\n")
    assert "<h2>Warnings</h2>" not in text and "does not explain the data" not in text
    assert "about 1 when the noise explains the fit" in text


def test_the_warnings_section_leaves_out_what_the_compliance_section_shows():
    """A compliance warning is in summary.json's warnings and in its compliance block: the
    report lists it under the compliance section, not a second time under Warnings."""
    from calibkit.report.html import warnings_section

    section = warnings_section(["a blunder at pose 7", "c3 is not physical"],
                               ["c3 is not physical"])
    assert "a blunder at pose 7" in section and "c3 is not physical" not in section
    assert warnings_section(["c3 is not physical"], ["c3 is not physical"]) == ""
