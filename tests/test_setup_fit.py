"""The measurement set-up around the robot (issue #16): the "before" figure is the nominal
robot with only base and markers fitted, the folded base carries honest standard errors, and
the guessed base is composed on the right side of the robot's own base transform."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import scipy.optimize

from calibkit.api.calibration import folded_base_std_error
from calibkit.identification.accuracy import rms_report
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.measurements import MeasurementKind
from calibkit.model.base_fold import BASE_NAMES, base_fixed_of, fold_base
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot
from calibkit.simulation.measurements import simulate_measurements
from calibkit.workflows.calibrate import calibrate
from calibkit.workflows.prepare import prepare, transformed
from tests.helpers import SIX_AXES, six_axis_urdf

TRACKER_T_ROBOT = pin.SE3(pin.exp3(np.array([0.1, -0.2, 0.9])), np.array([2.5, -1.0, 0.4]))


def tracker_data(robot, kind, markers_m, rng, deviation=1e-3, count=40, noise=5e-5):
    """Measurements of a perturbed ``robot`` in the tracker frame, and the true values."""
    marker_ids = tuple(range(1, len(markers_m) + 1)) if kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(robot.chain, marker_ids)
    true = space.table.nominal().copy()
    true[: space.n_chain] += rng.normal(0.0, deviation, space.n_chain)
    true[[space.table.index(n) for n in BASE_NAMES]] = 0.0
    if marker_ids:
        true[space.n_chain:] = np.ravel(markers_m)
    lower = np.where(np.isfinite(robot.chain.lower), robot.chain.lower, -np.pi)
    upper = np.where(np.isfinite(robot.chain.upper), robot.chain.upper, np.pi)
    joints = rng.uniform(lower, upper, (count, robot.chain.n_joints))
    data = simulate_measurements(space, true, joints, kind, noise, 4 * noise, rng)
    return transformed(data, TRACKER_T_ROBOT), true


def test_before_is_the_nominal_robot_with_only_its_setup_fitted(ur5):
    markers = np.array([[0.05, 0.0, 0.02], [0.0, 0.06, 0.03], [-0.04, -0.02, 0.05]])
    data, _ = tracker_data(ur5, MeasurementKind.POSITION, markers, np.random.default_rng(3))
    run = calibrate(ur5, data, None, IdentifyOptions(model="complete"), None)
    space = run.result.space
    ours = rms_report(CalibrationProblem(space, run.prepared.measurements), run.before)

    nominal = ParametricModel(ur5.chain)  # independent: scipy over a rigid frame + markers
    tip_p, tip_r = nominal.fk_batch(data.joints)

    def residual(x):
        frame = pin.SE3(pin.exp3(x[3:6]), x[:3])
        offsets = x[6:].reshape(-1, 3)
        points = tip_p[:, None, :] + np.einsum("nij,kj->nki", tip_r, offsets)
        return (data.positions - (points @ frame.rotation.T + frame.translation)).ravel()

    guess = TRACKER_T_ROBOT * pin.SE3(pin.exp3(np.array([0.01, 0.0, -0.02])), np.full(3, 0.01))
    start = np.concatenate([guess.translation, pin.log3(guess.rotation), np.zeros(9)])
    fit = scipy.optimize.least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    independent = np.sqrt(np.mean(np.sum(fit.fun.reshape(-1, 3) ** 2, axis=1))) * 1e3
    assert ours["position_mm"] == pytest.approx(independent, rel=1e-6)
    start_rms = rms_report(CalibrationProblem(space, run.prepared.measurements),
                           run.result.start)["position_mm"]
    assert ours["position_mm"] <= start_rms + 1e-12  # the guess alone is not the before


@pytest.mark.parametrize("arm", ["irb6600", "tilted"])
def test_folded_base_standard_errors_match_a_direct_fit(irb6600, arm, tmp_path):
    """Also for an arm whose own base_fixed is not the identity (the tilt of its first
    axis): the fold goes onto it."""
    robot = irb6600 if arm == "irb6600" else load_robot(
        str(tilted_first_axis_urdf(tmp_path / "tilted.urdf")), "base_link", "tool")
    data, _ = tracker_data(robot, MeasurementKind.POSE, (), np.random.default_rng(5))
    options = IdentifyOptions(model="complete", variance_factor="a-priori",
                              solver=SolverSettings(ftol=1e-15, xtol=1e-15, max_iterations=200))
    run = calibrate(robot, data, None, options, None)
    own = base_fixed_of(robot.chain)
    folded = fold_base(run.prepared.chain, run.result.estimate, own)
    ours = folded_base_std_error(run.prepared.chain, run.result, own)
    # the same physical solution, parametrised directly: the robot's own base_fixed, base_*
    # folded
    direct = identify(robot.chain, run.prepared.measurements,
                      replace(options, identify_base=True), initial=folded)
    index = [direct.space.table.index(n) for n in BASE_NAMES]
    assert np.allclose(direct.estimate, folded, atol=1e-9)
    assert np.allclose(ours, direct.std_error[index], rtol=1e-4)
    assert np.all(ours > 0)


def tilted_first_axis_urdf(path: Path) -> Path:
    """A 6R arm whose first axis leans 5 mrad off the base z axis: its MDH form needs a
    constant base transform (MdhRobot.base_fixed is not the identity)."""
    path.write_text(six_axis_urdf(("0.005 0 1",) + SIX_AXES[1:], name="tilted"))
    return path


def test_guessed_base_goes_in_front_of_the_robots_own_base(tmp_path):
    robot = load_robot(str(tilted_first_axis_urdf(tmp_path / "tilted.urdf")), "base_link",
                       "tool")
    assert not robot.mdh.base_fixed.isIdentity(1e-6)
    data, _ = tracker_data(robot, MeasurementKind.POSE, (), np.random.default_rng(8),
                           deviation=0.0, noise=1e-12)
    prepared = prepare(robot, data, None)
    positions, rotations = ParametricModel(prepared.chain, prepared.start).fk_batch(data.joints)
    assert np.abs(positions - data.positions[:, 0]).max() < 1e-6
    assert np.abs(rotations - data.pose_rotations()).max() < 1e-6


def test_before_of_pose_data_fits_the_frame_to_positions_and_orientations(irb6600):
    data, _ = tracker_data(irb6600, MeasurementKind.POSE, (), np.random.default_rng(4),
                           deviation=2e-3, noise=2e-4)
    run = calibrate(irb6600, data, None, IdentifyOptions(), None)
    problem = CalibrationProblem(run.result.space, run.prepared.measurements)
    ours, start = rms_report(problem, run.before), rms_report(problem, run.result.start)
    nominal_p, nominal_r = ParametricModel(irb6600.chain).fk_batch(data.joints)
    sigma_p, sigma_r = data.sigma_position[0, 0], data.pose_sigma_rotation()[0, 0]

    def residual(x):  # independent: a rigid frame, positions and orientations weighted
        rotation = pin.exp3(x[3:])
        position = (data.positions[:, 0] - (nominal_p @ rotation.T + x[:3])) / sigma_p
        orientation = [pin.log3(m @ (rotation @ r).T) / sigma_r
                       for m, r in zip(data.pose_rotations(), nominal_r)]
        return np.concatenate([position.ravel(), np.ravel(orientation)])

    start_x = np.concatenate([TRACKER_T_ROBOT.translation, pin.log3(TRACKER_T_ROBOT.rotation)])
    fit = scipy.optimize.least_squares(residual, start_x, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    frame = pin.SE3(pin.exp3(fit.x[3:]), fit.x[:3])
    errors = data.positions[:, 0] - (nominal_p @ frame.rotation.T + frame.translation)
    assert ours["position_mm"] == pytest.approx(
        np.sqrt(np.mean(np.sum(errors ** 2, axis=1))) * 1e3, rel=1e-6)
    weighted = [float(np.sum(problem.weighted(v)[0] ** 2)) for v in (run.before, run.result.start)]
    assert weighted[0] < weighted[1]  # the guess fits positions only, the frame fit both
    assert start["position_mm"] != ours["position_mm"]


@pytest.mark.parametrize("frame", ["registration", "guessed"])
def test_parameters_of_a_tilted_first_axis_describe_the_fitted_model(tmp_path, frame):
    """The values calibkit writes (parameters.csv, read back as fk, ik, correct and view do)
    are for the robot's own chain, whose base_fixed holds the tilt of its first axis: from the
    measurement frame they give the fitted model's poses. (The fold ignored that base_fixed,
    so the tilt came in twice: 0.3 mm RMS off on a UR3 leaning 1 mrad.)"""
    from calibkit.api.calibration import identify as identify_robot
    from calibkit.io.parameters_csv import read_parameters

    robot = load_robot(str(tilted_first_axis_urdf(tmp_path / "tilted.urdf")), "base_link",
                       "tool")
    assert not robot.mdh.base_fixed.isIdentity(1e-6)
    data, _ = tracker_data(robot, MeasurementKind.POSE, (), np.random.default_rng(9))
    registration = TRACKER_T_ROBOT.inverse() if frame == "registration" else None
    calibration = identify_robot(robot, data, registration=registration)
    fitted = ParametricModel(calibration.run.prepared.chain, calibration.result.estimate[
        : calibration.result.space.n_chain])
    (tmp_path / "parameters.csv").write_text(calibration.files({}, report=False)[
        "parameters.csv"])
    written = read_parameters(tmp_path / "parameters.csv", robot.chain.table)
    q = np.random.default_rng(10).uniform(-2.0, 2.0, (50, 6))
    expected_p, expected_r = fitted.fk_batch(q)
    rms = calibration.summary()["rms_after"]["position_mm"]
    assert rms < 0.1  # mm: a fit to the data (the frame given is the data's)
    for values in (calibration.chain_values, written):
        positions, rotations = ParametricModel(robot.chain, values).fk_batch(q)
        assert np.abs(positions - expected_p).max() < 1e-9
        assert np.abs(rotations - expected_r).max() < 1e-9
