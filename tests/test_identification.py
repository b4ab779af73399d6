"""Identification: exact recovery, model completeness, statistical honesty, robustness."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibkit.errors import InputError, NumericalError
from calibkit.identification.accuracy import pose_errors
from calibkit.identification.identify import (
    BLUNDER_FLOOR,
    GROSS_OUTLIER_SIGMAS,
    IdentifyOptions,
    identify,
)
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.measurements import MeasurementKind
from tests.helpers import (
    N2,
    emitting,
    expecting_orientation_warning,
    pose_data,
    random_joints,
    table_5_1_robot,
)


@pytest.fixture(scope="module")
def space(irb6600):
    return ParameterSpace.build(irb6600.chain)


@pytest.mark.parametrize("solver", ["lm", "gauss-newton"])
def test_noise_free_table_5_1_is_recovered(irb6600, space, solver):
    rng = np.random.default_rng(10)
    true_values = table_5_1_robot(space)
    data = pose_data(space, true_values, random_joints(irb6600.chain, 30, rng), rng=None)
    result = identify(irb6600.chain, data, IdentifyOptions(
        model="thesis", solver=SolverSettings(solver=solver)))
    assert len(result.free) == 26 and result.converged
    error = np.abs(result.estimate - true_values)[list(result.free)]
    assert error.max() < 1e-9


def test_lm_takes_the_gauss_newton_step_where_it_is_good(irb6600, space):
    """Table 5.1's deviations are small in the solver's units (mm, mrad), so the first
    Levenberg-Marquardt step from the nominal robot is undamped: the sum of squares after it
    is Gauss-Newton's, and LM needs no more iterations. (scipy 1.16 made x_scale='jac' the
    default of least_squares; that bound the first step by the column norms: 50,332 -> 6,706
    instead of -> 180, and 4-5 iterations instead of 3.)"""
    rng = np.random.default_rng(12)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     N2, rng=rng)
    lm, gn = (identify(irb6600.chain, data, IdentifyOptions(
        model="thesis", solver=SolverSettings(solver=solver))) for solver in ("lm", "gauss-newton"))
    assert lm.ssq_history[0] == pytest.approx(gn.ssq_history[0], rel=1e-12)
    assert lm.ssq_history[1] == pytest.approx(gn.ssq_history[1], rel=1e-6)
    assert lm.iterations <= gn.iterations


def test_complete_model_absorbs_base_and_tool_errors_the_thesis_model_cannot(irb6600, space):
    rng = np.random.default_rng(11)
    true_values = table_5_1_robot(space)
    for name, value in (("base_y", 2e-3), ("base_ry", 1.5e-3), ("tool_y", 1.0e-3),
                        ("tool_ry", 2e-3)):
        true_values[space.table.index(name)] = value
    data = pose_data(space, true_values, random_joints(irb6600.chain, 40, rng), rng=rng)
    floor = {}
    for model in ("complete", "thesis"):
        result = identify(irb6600.chain, data, IdentifyOptions(model=model))
        r = result.ssq_history[-1]
        floor[model] = r / (len(data) * 6 - len(result.free))  # ~1 at the noise floor
    assert 0.7 < floor["complete"] < 1.3
    assert floor["thesis"] > 10.0


@pytest.mark.parametrize("stated", [True, False], ids=["a-priori", "a-posteriori"])
def test_covariance_is_honest_monte_carlo(irb6600, space, stated):
    """Mean of (w_est - w_true)^T Cov^-1 (w_est - w_true) / p over 200 noisy data sets.

    Stated sigmas (the default ``variance_factor`` "auto" with sigmas from the file): each term
    is chi2(p)/p, so the mean of 200 is chi2(200 p)/(200 p): mean 1, sd sqrt(2/(200 p)) = 0.0196
    at p = 26, and the band [0.93, 1.07] (3.6 sd) fails an honest covariance with probability
    3.7e-4 (chi2 cdf). Data without sigmas (a file without sigma columns: "auto" scales by the
    fit's s^2 = ssq/dof, dof = 180 - 26 = 154): each term is F(p, dof), mean dof/(dof - 2) =
    1.0132, the mean of 200 has sd 0.0217, and the band 1.0132 -0.078/+0.082 = [0.935, 1.095]
    fails an honest covariance with probability 2.0e-4 (4e5 simulated means of 200 F draws).
    ssq/rows instead of ssq/dof makes it 1.18 (the weights are the simulated sigmas, so the
    statistic is exactly F). Seeds 1-7 gave 0.981-1.004 (a priori) and 0.995-1.018."""
    rng = np.random.default_rng(12)
    true_values = table_5_1_robot(space)
    joints = random_joints(irb6600.chain, 30, rng)
    statistics = []
    for _ in range(200):
        data = pose_data(space, true_values, joints, noise=N2, rng=rng)
        if not stated:
            data = replace(data, sigmas_from_file=False, sigmas_stated=False)
        result = identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
        e = (result.estimate - true_values)[list(result.free)]
        statistics.append(e @ np.linalg.solve(result.covariance, e) / len(e))
    assert len(result.free) == 26 and result.equations == 180
    if stated:
        assert result.variance_factor == 1.0
        assert 0.93 <= np.mean(statistics) <= 1.07
    else:
        assert result.variance_factor != 1.0  # the fit's s^2
        assert 0.935 <= np.mean(statistics) <= 1.095


def test_blunder_is_flagged_and_soft_l1_resists_it(irb6600, space):
    rng = np.random.default_rng(13)
    true_values = table_5_1_robot(space)
    clean = pose_data(space, true_values, random_joints(irb6600.chain, 40, rng), rng=rng)
    blundered_positions = clean.positions.copy()
    blundered_positions[17, 0, 1] += 5e-3
    from dataclasses import replace

    blundered = replace(clean, positions=blundered_positions)
    reference = identify(irb6600.chain, clean, IdentifyOptions(model="thesis"))
    plain = identify(irb6600.chain, blundered, IdentifyOptions(model="thesis"))
    assert plain.outliers[0].row == 17  # the worst suspect is the blunder
    assert plain.outliers[0].max_studentized_residual > 10.0
    robust = identify(irb6600.chain, blundered, IdentifyOptions(
        model="thesis", solver=SolverSettings(loss="soft_l1")))
    assert [o.row for o in robust.outliers] == [17]
    free = list(reference.free)
    moved = np.abs(robust.estimate - reference.estimate)[free] / reference.std_error[free]
    assert moved.max() < 3.0
    plain_moved = np.abs(plain.estimate - reference.estimate)[free] / reference.std_error[free]
    assert plain_moved.max() > moved.max()  # the robust loss is what helped


def test_too_few_poses(irb6600, space):
    rng = np.random.default_rng(14)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 4, rng), rng=rng)
    with pytest.raises(NumericalError, match="at least 5 poses"):
        identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
    # as many equations as parameters (5 poses, 30 rows, the complete model's 30): a fit
    # through every point, which converged to 0 residual and wrote its values (exit 0)
    five = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 5, rng),
                     rng=rng)
    with pytest.raises(NumericalError, match=r"30 equations for 30 .* none to spare.* "
                                             r"at least 6 poses"):
        identify(irb6600.chain, five, IdentifyOptions(model="complete"))


def test_rank_deficient_design_names_the_parameters(irb6600, space):
    rng = np.random.default_rng(15)
    joints = random_joints(irb6600.chain, 30, rng)
    joints[:, 3:] = 0.0  # the wrist never moves: its parameters mix with one another
    data = pose_data(space, table_5_1_robot(space), joints, rng=rng)
    with pytest.raises(NumericalError, match="rank-deficient design: .*(theta|alpha|a|d)[456]"):
        identify(irb6600.chain, data, IdentifyOptions(model="thesis"))


def test_unknown_fixed_parameter(irb6600, space):
    rng = np.random.default_rng(16)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)
    with pytest.raises(InputError, match="^`fixed` names an unknown parameter 'theta9'"):
        identify(irb6600.chain, data, IdentifyOptions(fixed=("theta9",)))
    with pytest.raises(InputError, match="^`start` names an unknown parameter 'theta9'"):
        identify(irb6600.chain, data, IdentifyOptions(start=(("theta9", 0.1),)))


def test_fixing_and_setting_parameters(irb6600, space):
    rng = np.random.default_rng(17)
    true_values = table_5_1_robot(space)
    data = pose_data(space, true_values, random_joints(irb6600.chain, 30, rng), rng=None)
    result = identify(irb6600.chain, data, IdentifyOptions(
        fixed=("a2",), start=(("d4", 1.145),)))
    a2 = space.table.index("a2")
    assert a2 not in result.free and result.estimate[a2] == space.table.nominal()[a2]
    assert result.start[space.table.index("d4")] == 1.145
    assert len(result.free) == 25


def test_position_markers_complete_model(irb6600):
    """Three markers on the flange, complete model: 4R + 2P + 3 per marker = 33 parameters,
    recovered exactly from noise-free data."""
    from calibkit.simulation.measurements import simulate_measurements

    rng = np.random.default_rng(18)
    space = ParameterSpace.build(irb6600.chain, (1, 2, 3))
    true_values = table_5_1_robot(space)
    true_values[space.n_chain:] = [0.05, 0, 0.02, -0.04, 0.06, 0.01, 0.0, -0.07, 0.03]
    start = true_values.copy()
    start[space.n_chain:] += rng.normal(0, 2e-3, 9)  # close initial guess of the markers
    start[: space.n_chain] = space.table.nominal()[: space.n_chain]
    data = simulate_measurements(space, true_values, random_joints(irb6600.chain, 30, rng),
                                 MeasurementKind.POSITION, 1e-4, 0.0, None)
    result = identify(irb6600.chain, data, IdentifyOptions(model="complete"), initial=start)
    assert len(result.free) == 24 + 9
    assert result.ssq_history[-1] < 1e-16


def test_marker_fit_covariance_is_honest_monte_carlo():
    """Three markers, the thesis model, base known: each identified parameter's standard
    error matches its spread over 100 noisy data sets around the fit to the noise-free data
    (per parameter, the mean of (e / std_error)^2 is chi-square(100) / 100: outside
    [0.5, 2] with a probability below 1e-6 each). The marker offsets are identified and the
    link-6 and L parameters they absorb are not: kept instead, those were fixed only by the
    markers left out, at start values guessed from each data set, and the standard errors
    of theta6, d6, alphaL, aL and the markers came out 2-4 times their spread."""
    import calibkit as ck

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(21)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (40, 6))
    space = ParameterSpace.build(robot.chain)
    true_values = table_5_1_robot(space)
    markers = [[0.05, 0.0, 0.02], [0.0, 0.06, 0.03], [-0.04, -0.02, 0.05]]
    options = ck.IdentifyOptions(model="thesis")

    def fit(noise_rng):
        data = ck.simulate_measurements(robot, joints, true_values, kind="position",
                                        markers_m=markers, sigma_position_m=5e-5,
                                        rng=noise_rng)
        with expecting_orientation_warning():
            return ck.identify(robot, data, options, base_known=True).result

    reference = fit(None)
    names = [p.name for p in reference.space.table]
    status = dict(zip(names, reference.status()))
    assert all(status[f"marker{k}_{axis}"] == "I" for k in (1, 2, 3) for axis in "xyz")
    assert {status[n] for n in ("theta6", "d6", "alphaL", "aL")} == {"N"}
    squares = []
    for _ in range(100):
        result = fit(rng)
        assert result.free == reference.free
        free = list(result.free)
        squares.append(((result.estimate - reference.estimate)[free]
                        / result.std_error[free]) ** 2)
    mean_square = dict(zip((names[i] for i in reference.free), np.mean(squares, axis=0)))
    assert all(0.5 < value < 2.0 for value in mean_square.values()), mean_square


def test_sigmas_stated_along_the_tracker_axes_weigh_errors_along_them():
    """Position noise of 0.002 / 0.1 / 0.002 mm along a tracker's x, y, z, the tracker
    turned 150 deg about z, the data registered into the robot frame: the sigmas were kept
    on the robot's axes, and the estimates came out tens of standard errors off (sum of
    z^2 6254 for 26 parameters). Weighted along the tracker's axes, the sum of z^2 is
    chi-square(26): above 62 with a probability of 1e-4."""
    from dataclasses import replace

    import pinocchio as pin

    import calibkit as ck

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(22)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (300, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    robot_T_tracker = pin.SE3(pin.rpy.rpyToMatrix(0.002, -0.001, np.radians(150)),
                              np.array([3.5, -0.04, 1.19]))
    exact = ck.simulate_measurements(robot, joints, true_values)  # robot frame, no noise
    sigma_position = np.array([2e-6, 1e-4, 2e-6])  # m, along the tracker's axes
    sigma_rotation = np.array([5e-5, 2e-4, 5e-5])  # rad
    tracker_T_robot = robot_T_tracker.inverse()
    positions = exact.positions[:, 0, :] @ tracker_T_robot.rotation.T \
        + tracker_T_robot.translation + rng.normal(0.0, sigma_position, (300, 3))
    rotations = np.array([tracker_T_robot.rotation @ r @ pin.exp3(
        r.T @ tracker_T_robot.rotation.T @ rng.normal(0.0, sigma_rotation))
        for r in exact.rotations])  # noise u*alpha along the tracker's axes
    measured = replace(exact, positions=positions[:, None, :], rotations=rotations,
                       sigma_position=np.tile(sigma_position, (300, 1)),
                       sigma_rotation=np.tile(sigma_rotation, (300, 1)),
                       sigmas_from_file=True)
    calibration = ck.identify(robot, measured, ck.IdentifyOptions(model="thesis"),
                              registration=robot_T_tracker)
    result = calibration.result
    free = list(result.free)
    z = (result.estimate - true_values)[free] / result.std_error[free]
    assert len(free) == 26 and np.sum(z ** 2) < 62


def test_registered_data_with_per_axis_sigmas_is_not_written_as_a_csv(tmp_path):
    """A measurement CSV's sigma columns are along its own axes: per-axis sigmas stated along
    a tracker's, on data registered into the robot frame, cannot be written as they are
    (they were, along the wrong axes); isotropic ones, or no sigmas, can."""
    from dataclasses import replace

    import pinocchio as pin

    import calibkit as ck
    from calibkit.workflows.prepare import in_robot_frame

    robot = ck.load_robot("irb6600")
    data = ck.simulate_measurements(robot, ck.candidate_poses(robot, 5, seed=1).joints)
    robot_T_tracker = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 1.0), np.array([3.0, 0.0, 1.0]))
    anisotropic = replace(data, sigma_position=np.tile([2e-6, 1e-4, 2e-6], (5, 1)),
                          sigmas_from_file=True)
    out = tmp_path / "registered.csv"
    with pytest.raises(InputError, match="stated along the measuring system's axes"):
        ck.write_measurements(out, in_robot_frame(anisotropic, robot_T_tracker), robot)
    assert not out.exists()
    ck.write_measurements(out, in_robot_frame(anisotropic, robot_T_tracker), robot,
                          sigmas=False)
    ck.write_measurements(out, in_robot_frame(data, robot_T_tracker), robot)  # isotropic
    ck.write_measurements(out, anisotropic, robot)  # its own axes
    assert ck.read_measurements(out, robot).sigma_position[0, 1] == pytest.approx(1e-4)


def test_understated_sigmas_and_a_barely_moving_joint_are_warned_of(irb6600, space):
    """Noise 10 times the file's sigmas, taken as they are: the standard errors are 10
    times too small, and the fit says so (exit 0 and no word before; the gross warning
    starts at 100). Joint 4 moving by 1e-4 rad: a fit that passes the design check but
    leaves its link's parameters undetermined (d2 +- 219 mm) names the joint. A 5 mm blunder
    in one pose is named by its line (38 of 40 rows were "suspected outliers")."""
    from dataclasses import replace

    rng = np.random.default_rng(23)
    true_values = table_5_1_robot(space)
    joints = random_joints(irb6600.chain, 40, rng)
    stated = (2e-5, 1e-4)
    noisy = pose_data(space, true_values, joints, noise=(2e-4, 1e-3), rng=rng)
    noisy = replace(noisy, sigma_position=np.full_like(noisy.sigma_position, stated[0]),
                    sigma_rotation=np.full_like(noisy.sigma_rotation, stated[1]),
                    sigmas_from_file=True)
    result = identify(irb6600.chain, noisy, IdentifyOptions(model="thesis"))
    assert 7 < result.model_error.ratio < 13
    # every pose 10 times the stated noise: many studentized residuals above 10 against
    # the stated sigmas, but at the bulk of the residuals' scale none is a blunder
    assert result.outliers[3].max_studentized_residual > 10
    assert result.blunders == () and result.gross_outliers_warning is None
    assert "are understated" in result.understated_sigmas_warning
    honest = pose_data(space, true_values, joints, noise=(2e-5, 1e-4), rng=rng)
    honest = replace(honest, sigmas_from_file=True)
    fitted = identify(irb6600.chain, honest, IdentifyOptions(model="thesis"))
    assert fitted.understated_sigmas_warning is None and fitted.barely_moving_warning is None
    positions = honest.positions.copy()
    positions[7, 0, 1] += 5e-3  # one 5 mm blunder, at line 9 of its file
    blundered = identify(irb6600.chain, replace(honest, positions=positions),
                         IdentifyOptions(model="thesis"))
    assert f"the pose of line {honest.line_numbers[7]} has by far the largest residual" in \
        blundered.understated_sigmas_warning
    # named on its own too, with the sigmas stated or fitted (a-posteriori), unless a robust
    # loss resists it; the honest fit and a robust one name nothing
    assert blundered.gross_outliers_warning.startswith(
        f"the pose on line {honest.line_numbers[7]} has a studentized residual of")
    posterior = identify(irb6600.chain, replace(honest, positions=positions),
                         IdentifyOptions(model="thesis", variance_factor="a-posteriori"))
    assert f"line {honest.line_numbers[7]} has" in posterior.gross_outliers_warning
    resisted = identify(irb6600.chain, replace(honest, positions=positions), IdentifyOptions(
        model="thesis", solver=SolverSettings(loss="huber")))
    assert fitted.gross_outliers_warning is None
    # a robust fit names what it resisted, and its model-error ratio leaves it out (it had
    # read the blunder it did not fit as model error): the training RMS of the other poses,
    # from their forward kinematics
    line = honest.line_numbers[7]
    assert resisted.gross_outliers_warning.startswith(
        f"the robust loss resisted the pose on line {line} (studentized residual")
    indicator = resisted.model_error
    assert indicator.left_out_lines == (line,)
    errors, _ = pose_errors(CalibrationProblem(space, replace(honest, positions=positions)),
                            resisted.estimate)
    others = np.delete(np.linalg.norm(errors[:, 0], axis=1), 7)
    assert indicator.training_position_rms_mm == pytest.approx(
        1e3 * np.sqrt(np.mean(others ** 2)), rel=1e-9)
    assert indicator.ratio < 1.5 and fitted.model_error.ratio < 1.5
    assert indicator.summary()["without_lines"] == [line]
    from calibkit.report.html import model_error_paragraph  # noqa: PLC0415

    assert f"predicts, both without the pose on line {line}, which the robust loss resisted " \
        "(ratio" in model_error_paragraph(indicator.summary())
    still = joints.copy()
    still[:, 3] = 0.3 + rng.normal(0.0, 1e-4, len(still))
    barely = identify(irb6600.chain, pose_data(space, true_values, still, rng=rng),
                      IdentifyOptions(model="thesis"))
    assert barely.barely_moving_joints == (4,)
    assert barely.barely_moving_warning.startswith("joint 4 barely moves in the data")
    # joint 6 held still and the parameters only it excites fixed: every standard error is
    # micrometres, and nothing is poorly determined to warn of
    wrist = joints.copy()
    wrist[:, 5] = 0.3
    held = identify(irb6600.chain, pose_data(space, true_values, wrist, rng=rng),
                    IdentifyOptions(model="thesis", fixed=["aL", "alphaL"]))
    assert held.barely_moving_joints == (6,) and held.barely_moving_warning is None


def test_fixing_one_of_a_redundant_pair_is_warned_of(irb6600, space):
    """theta1 and d1 fixed: theta0 and d0 (N in the thesis model: the same motions at the
    nominal geometry) are identified in their place, and the fit is nearly the unfixed one
    (the sum of squares 3e-4 apart: only the small alpha1 deviation between the two tells
    them apart); said so. With the partners fixed too, nothing stands in."""
    rng = np.random.default_rng(24)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 40, rng),
                     rng=rng)
    free = identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
    pair = identify(irb6600.chain, data, IdentifyOptions(model="thesis",
                                                         fixed=["theta1", "d1"]))
    assert set(pair.stand_ins) == {"theta0", "d0"}
    assert pair.stand_in_warning.startswith("with d1, theta1 fixed, ") or \
        pair.stand_in_warning.startswith("with theta1, d1 fixed, ")
    assert np.isclose(pair.ssq_history[-1], free.ssq_history[-1], rtol=1e-3)
    both = identify(irb6600.chain, data, IdentifyOptions(
        model="thesis", fixed=["theta1", "d1", "theta0", "d0"]))
    assert both.stand_ins == () and both.stand_in_warning is None


def test_a_fit_that_drifts_along_a_barely_moving_joint_names_it():
    """Joint 4 spread by 1e-6 rad: the design check passes, the fit drifts along what only
    joint 4 excites and never settles. The error named `max_iterations` ("raise --max-iter"),
    which cannot help; it now names the joint."""
    import calibkit as ck

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(25)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (40, 6))
    joints[:, 3] = 0.3 + rng.normal(0.0, 1e-6, 40)
    data = ck.simulate_measurements(robot, joints, table_5_1_robot(ParameterSpace.build(
        robot.chain)), sigma_position_m=2e-5, sigma_rotation_rad=1e-4, rng=rng)
    with pytest.raises(ck.NoConvergence, match="joint 4 barely moves in the data") as caught:
        ck.identify(robot, data, base_known=True)
    assert "max_iterations" not in str(caught.value)


def test_the_training_position_rms_is_that_of_the_fitted_robots_points():
    """model_error's training RMS (from the weighted residual rows) equals the RMS over the
    poses of |measured - FK of the fitted robot| computed here from forward kinematics, for
    pose data and for three markers."""
    import calibkit as ck

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(26)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (40, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    markers = [[0.05, 0.0, 0.02], [0.0, 0.06, 0.03], [-0.04, -0.02, 0.05]]
    for kind, offsets in (("pose", ()), ("position", markers)):
        data = ck.simulate_measurements(robot, joints, true_values, kind=kind,
                                        markers_m=offsets, sigma_position_m=5e-5, rng=rng)
        calibration = ck.identify(robot, data, base_known=True, warn=kind == "pose")
        tips = ck.forward_kinematics(robot, joints, calibration.chain_values)
        offsets_m = calibration.marker_offsets_m if kind == "position" else np.zeros((1, 3))
        points = np.array([[tip.act(np.asarray(m)) for m in offsets_m] for tip in tips])
        expected = np.sqrt(np.mean(np.sum((data.positions - points) ** 2, axis=2)))
        training = calibration.result.model_error.training_position_rms_mm
        assert abs(training - 1e3 * expected) < 1e-9 * training


@pytest.mark.parametrize("markers_m", [[[0.0, 0.0, 0.0]], [[0.0, 0.0, 0.1], [0.0, 0.0, 0.25]]])
def test_markers_on_the_last_joints_axis_leave_its_parameters_out(markers_m):
    """Markers on joint 6's axis (the flange centre; two points along a tool on the axis):
    guessed 1.4 mm off it (the robot's own errors), a6 and alpha6 passed as identifiable, and
    the fit did not converge (or ended at d5 = 655 mm). A fit that wanders from markers
    within 5 mm of the axis is tried again from the axis, where a6 and alpha6 are not
    identifiable, and predicts held-out points to the noise."""
    import calibkit as ck
    from calibkit.identification.initial_guess import on_last_axis

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(24)
    space = ParameterSpace.build(robot.chain)
    true_values = table_5_1_robot(space)
    for i, parameter in enumerate(space.table):  # the tool frame L on joint 6's axis
        if parameter.link == "L":
            true_values[i] = parameter.nominal
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (120, 6))
    sigma = 2e-5
    data = ck.simulate_measurements(robot, joints, true_values[: space.n_chain],
                                    kind=ck.MeasurementKind.POSITION, markers_m=markers_m,
                                    sigma_position_m=sigma, rng=rng)
    with expecting_orientation_warning():  # a point on the last axis: theta6 not seen
        fit = ck.identify(robot, data.subset(range(80)), ck.IdentifyOptions(model="thesis"),
                          base_known=True)
    assert "theta6" in fit.tip_orientation_turns
    held_out = data.subset(range(80, 120))
    rms_mm = fit.rms(held_out)["position_mm"]
    assert rms_mm < 1.3 * sigma * 1e3 * np.sqrt(3)  # per point, three coordinates
    assert fit.result.converged and fit.result.iterations < 10
    names = [fit.space.table.names[i] for i in fit.result.free]
    if len(markers_m) == 1:  # the first fit wandered; the one from the axis leaves them out
        assert "a6" not in names and "alpha6" not in names and "a5" in names
    nominal = robot.chain.table.nominal()
    assert on_last_axis(robot.chain, nominal, np.array([[0.005, 0.0, 0.1]])) is None
    near = on_last_axis(robot.chain, nominal, np.array([[0.004, -0.001, 0.1]]))
    np.testing.assert_allclose(near, [[0.0, 0.0, 0.1]], atol=1e-15)  # L's z is joint 6's axis


def test_several_blunders_are_named_and_a_model_error_is_not_taken_for_them(irb6600, space):
    """Five 1-5 mm blunders among 120 poses, sigmas not stated (a-posteriori): they inflated
    the fit's own sigma so that each was 8 "standard deviations", and nothing warned while
    held-out poses were 0.3 mm off. Studentized by the median absolute residual's scale,
    they are named: the three worst, and how many more. A model that cannot represent the
    robot (offsets, on Table 5.1's deviations: a smooth error over every pose) leaves large
    residuals everywhere, which are no blunders."""
    from dataclasses import replace

    rng = np.random.default_rng(8)
    true_values = table_5_1_robot(space)
    joints = random_joints(irb6600.chain, 120, rng)
    data = pose_data(space, true_values, joints, noise=(2e-5, 1e-4), rng=rng)
    positions = data.positions.copy()
    rows = [11, 40, 63, 87, 104]
    for row, size_m in zip(rows, (1e-3, 2e-3, 3e-3, 4e-3, 5.4e-3)):
        positions[row, 0] += size_m * rng.normal(size=3) / np.sqrt(3)
    blundered = replace(data, positions=positions)
    result = identify(irb6600.chain, blundered, IdentifyOptions(model="complete"))
    warning = result.gross_outliers_warning
    assert warning is not None and "(and 2 more)" in warning, warning
    named = [int(v) for v in warning.split("lines ")[1].split(" (and")[0].split(", ")]
    assert set(named) <= {data.line_numbers[r] for r in rows}
    assert {o.row for o in result.blunders} == set(rows)
    assert result.blunders[0].max_studentized_residual > GROSS_OUTLIER_SIGMAS
    assert all(o.max_studentized_residual > BLUNDER_FLOOR for o in result.blunders)
    clean = identify(irb6600.chain, data, IdentifyOptions(model="complete"))
    assert clean.gross_outliers_warning is None
    misfit = identify(irb6600.chain, data, IdentifyOptions(model="offsets"))
    assert misfit.model_error.ratio > 10  # far from the noise, everywhere
    assert misfit.gross_outliers_warning is None


def test_a_smooth_unmodelled_deflection_is_no_blunder():
    """An IRB 6600 under 100 kg deflecting by its joint compliances, fitted by geometric
    models that cannot represent it: its worst poses reach 14-16 at the median residual's
    scale (one fit in four named a "blunder" at 15 alone), but their tail is continuous;
    over 8 data sets and two models none stands BLUNDER_GAP times above the rest."""
    import dataclasses

    import calibkit as ck

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(11)
    lower, upper = robot.chain.lower, robot.chain.upper
    compliance = ck.JointCompliance.of(robot, np.array([0, 2e-6, 2e-6, 5e-6, 5e-6, 5e-6]),
                                       ck.ComplianceSetup(100.0, (0, 0, 0.2)))
    worst = []
    for _ in range(8):
        joints = rng.uniform(0.7 * lower, 0.7 * upper, (120, 6))
        true = robot.chain.table.nominal() + rng.normal(0.0, 3e-4, len(robot.chain.table))
        data = ck.simulate_measurements(robot, compliance.effective(joints), true,
                                        sigma_position_m=2e-5, sigma_rotation_rad=1e-4,
                                        rng=rng, check_joint_limits=False)
        data = dataclasses.replace(data, joints=joints, sigmas_from_file=False)
        for model in ("thesis", "offsets"):
            calibration = emitting(ck.identify, robot, data, ck.IdentifyOptions(model=model))
            assert calibration.result.blunders == ()
            assert not any("blunder" in w for w in calibration.warnings)
            worst.append(calibration.result.model_error.ratio)
    assert min(worst) > 3  # the deflection is far above the noise in every fit


def test_overstated_file_sigmas_are_warned_of(irb6600, space):
    """The file's sigmas 10 times the noise, taken as they are (a-priori): the standard
    errors are 10 times too large, and nothing said so. Sigmas stated right say nothing."""
    from dataclasses import replace

    rng = np.random.default_rng(24)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 40, rng),
                     noise=(2e-5, 1e-4), rng=rng)
    honest = identify(irb6600.chain, replace(data, sigmas_from_file=True),
                      IdentifyOptions(model="thesis"))
    assert honest.overstated_sigmas_warning is None
    stated = replace(data, sigma_position=data.sigma_position * 10,
                     sigma_rotation=data.pose_sigma_rotation() * 10, sigmas_from_file=True)
    result = identify(irb6600.chain, stated, IdentifyOptions(model="thesis"))
    assert 0.07 < result.model_error.ratio < 0.13
    assert "they are overstated" in result.overstated_sigmas_warning
    factor = float(result.overstated_sigmas_warning.split("so they are about ")[1].split()[0])
    assert factor == pytest.approx(1 / result.model_error.ratio, rel=1e-2)


def test_blunders_that_least_squares_spreads_are_found_by_a_robust_refit():
    """Three 2.5 mm blunders (50 sigma) in a UR10's x, y, z data, complete model: least
    squares spreads them over their neighbours, and at its own median residual's scale they
    scored 4-14 (silent in 4 of 12 data sets; 9 of 12 with the gap rule alone) while the fit
    moved 0.2-0.3 mm. A soft-L1 re-fit from the least-squares solution leaves them whole:
    every data set names exactly its blunders, the clean ones nothing."""
    import dataclasses

    import calibkit as ck

    robot = ck.load_robot("ur10")
    for seed in range(6):
        rng = np.random.default_rng(50_000 + seed)
        true = robot.chain.table.nominal() + rng.normal(0.0, 1e-3, len(robot.chain.table))
        joints = rng.uniform(-np.pi, np.pi, (60, 6))
        data = ck.simulate_measurements(robot, joints, true, kind=ck.MeasurementKind.POSITION,
                                        markers_m=[[0.0, 0.0, 0.0]], sigma_position_m=5e-5,
                                        rng=rng)
        data = dataclasses.replace(data, point_is_frame=True, sigmas_from_file=False)
        rows = rng.choice(60, 3, replace=False)
        positions = data.positions.copy()
        for row in rows:
            step = rng.normal(size=3)
            positions[row, 0] += 2.5e-3 * step / np.linalg.norm(step)
        clean = ck.identify(robot, data, ck.IdentifyOptions(model="complete"),
                            base_known=True, warn=False)  # (one point: orientation loose)
        assert clean.result.blunders == ()
        blundered = emitting(ck.identify, robot, dataclasses.replace(data, positions=positions),
                             ck.IdentifyOptions(model="complete"), base_known=True)
        assert {o.row for o in blundered.result.blunders} == set(rows.tolist()), seed
        assert blundered.warnings[0].startswith("simulation: the poses on lines")
        # a 10 mm blunder beside two of 2 mm (200 and 40 sigma): least squares named the
        # large one alone, and its neighbours hid the others; the re-fit names all three
        sized = data.positions.copy()
        for row, size_m in zip(rows, (1e-2, 2e-3, 2e-3)):
            step = rng.normal(size=3)
            sized[row, 0] += size_m * step / np.linalg.norm(step)
        mixed = ck.identify(robot, dataclasses.replace(data, positions=sized),
                            ck.IdentifyOptions(model="complete"), base_known=True, warn=False)
        assert {o.row for o in mixed.result.blunders} == set(rows.tolist()), seed


def test_the_blunder_rule_on_set_residuals(irb6600, space):
    """The rule itself, on residuals set by hand (6 rows per pose, leverage 0, unit noise):
    the worst past 15, then every pose down to the last one above 8 that stands twice above
    the next; a continuous tail (16, 14.5, 14.2, ...) has no such pose."""
    from calibkit.identification.identify import _blunders
    from calibkit.identification.problem import CalibrationProblem

    rng = np.random.default_rng(3)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 20, rng),
                     rng=rng)
    problem = CalibrationProblem(space, data)

    def blunder_rows(worst_per_pose):
        residual = np.zeros(problem.n_rows)
        residual[::6] = worst_per_pose  # one row per pose carries its worst value
        return sorted(o.row for o in _blunders(problem, residual, np.zeros(problem.n_rows),
                                               1.0))

    bulk = np.linspace(0.5, 4.0, 20)
    several = bulk.copy()
    several[[2, 9, 15]] = (20.0, 12.0, 11.0)  # the least two below 15, above 8 and 2 x 4
    assert blunder_rows(several) == [2, 9, 15]
    tail = np.concatenate([[16.0, 14.5, 14.2, 13.0, 12.1, 11.0, 10.2, 9.4, 8.8, 8.1],
                           np.linspace(4.2, 7.9, 10)])
    assert blunder_rows(tail) == []
    below = bulk.copy()
    below[4] = 14.0  # no pose past 15: no blunder, however it stands apart
    assert blunder_rows(below) == []


def test_blunders_in_positions_are_named_when_the_orientations_are_noisier_than_stated():
    """Pose data whose orientation noise is 10 times its stated ratio to the positions'
    (2.5 mrad against 0.25): one median residual over both kinds of row was the
    orientations', and a 2.5 mm position blunder (50 sigma) went unnamed in 20 of 20 sets.
    Each kind of row has its own scale now."""
    import dataclasses

    import calibkit as ck

    robot = ck.load_robot("ur10")
    for seed in range(4):
        rng = np.random.default_rng(700 + seed)
        true = robot.chain.table.nominal() + rng.normal(0.0, 1e-3, len(robot.chain.table))
        joints = rng.uniform(-0.9 * np.pi, 0.9 * np.pi, (60, 6))
        data = ck.simulate_measurements(robot, joints, true, sigma_position_m=5e-5,
                                        sigma_rotation_rad=2.5e-3, rng=rng)
        data = dataclasses.replace(
            data, sigma_rotation=np.full_like(data.pose_sigma_rotation(), 2.5e-4),
            sigmas_from_file=False)
        row = int(rng.integers(60))
        positions = data.positions.copy()
        step = rng.normal(size=3)
        positions[row, 0] += 2.5e-3 * step / np.linalg.norm(step)
        fit = ck.identify(robot, dataclasses.replace(data, positions=positions),
                          ck.IdentifyOptions(model="complete"), base_known=True, warn=False)
        assert [o.row for o in fit.result.blunders] == [row], seed
