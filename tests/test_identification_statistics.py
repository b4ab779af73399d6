"""What identification reports beside the estimate: convergence, the variance factor and the
covariance, the default sigmas' units, the studentized residuals, the timing phases."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from calibkit.identification import solvers
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.identification.summary import identification_summary
from calibkit.io.measurements_csv import format_measurements
from calibkit.measurements import MeasurementKind, read_measurements
from calibkit.simulation.measurements import simulate_measurements
from tests.helpers import pose_data, random_joints, table_5_1_robot


@pytest.fixture(scope="module")
def space(irb6600):
    return ParameterSpace.build(irb6600.chain)


def test_lm_does_not_report_convergence_when_its_evaluation_budget_runs_out(irb6600, space):
    rng = np.random.default_rng(40)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)
    start = space.table.nominal().copy()
    for i, p in enumerate(space.table):  # 1 rad off on every link angle: far from the solution
        if p.name.startswith(("theta", "alpha")) and p.link in "123456":
            start[i] += 1.0
    short = identify(irb6600.chain, data, IdentifyOptions(
        solver=SolverSettings(solver="lm", max_iterations=1)), initial=start)
    assert not short.converged and short.iterations == 1  # --max-iter counts iterations
    assert "the maximum number of iterations (1) is reached" in short.message
    dof = 6 * len(data) - len(short.free)
    assert short.ssq_history[-1] > 1e3 * dof  # nowhere near the noise floor: not a solution
    # a robust loss (scipy's trust-region method): the same budget of iterations (it had
    # counted function evaluations, rejected steps included)
    robust = identify(irb6600.chain, data, IdentifyOptions(solver=SolverSettings(
        solver="lm", max_iterations=1, loss="soft_l1")), initial=start)
    assert not robust.converged and robust.iterations == 1
    assert "the maximum number of iterations (1) is reached" in robust.message
    # a fit that converges in k iterations does so with a budget of k (scipy's Jacobian at
    # the point MINPACK returns is not an iteration)
    near = identify(irb6600.chain, data, IdentifyOptions())
    assert near.converged and near.iterations >= 2
    exact = identify(irb6600.chain, data, IdentifyOptions(
        solver=SolverSettings(solver="lm", max_iterations=near.iterations)))
    assert exact.converged and exact.iterations == near.iterations
    assert not identify(irb6600.chain, data, IdentifyOptions(
        solver=SolverSettings(solver="lm", max_iterations=near.iterations - 1))).converged
    robust = SolverSettings(solver="lm", loss="soft_l1", f_scale=3.0)
    near = identify(irb6600.chain, data, IdentifyOptions(solver=robust))
    assert near.converged and near.iterations >= 2
    for budget, converges in ((near.iterations, True), (near.iterations - 1, False)):
        fit = identify(irb6600.chain, data, IdentifyOptions(
            solver=replace(robust, max_iterations=budget)))
        assert fit.converged is converges and fit.iterations == budget
        np.testing.assert_array_equal(fit.ssq_history, near.ssq_history[: budget + 1])


def test_a_posteriori_variance_factor_makes_the_stated_sigmas_scale_free(irb6600, space):
    rng = np.random.default_rng(41)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)
    tenfold = replace(data, sigma_position=10 * data.sigma_position,
                      sigma_rotation=10 * data.pose_sigma_rotation())
    results = {}
    for factor in ("a-posteriori", "a-priori"):
        options = IdentifyOptions(model="thesis", variance_factor=factor)
        results[factor] = (identify(irb6600.chain, data, options),
                           identify(irb6600.chain, tenfold, options))
    stated, scaled = results["a-posteriori"]
    free = list(stated.free)
    np.testing.assert_allclose(scaled.estimate, stated.estimate, rtol=0, atol=1e-12)
    # sigma_0^2 is the final weighted sum of squares over the degrees of freedom (rows - p),
    # not over the rows (the Monte Carlo in test_identification.py is the independent check)
    assert stated.variance_factor == pytest.approx(
        stated.ssq_history[-1] / (stated.equations - len(free)), rel=1e-9)
    # the factor absorbs the scale: sigma_0^2 = ssq / dof is 100 times smaller ...
    np.testing.assert_allclose(scaled.variance_factor, stated.variance_factor / 100, rtol=1e-9)
    # ... and the standard errors do not change
    np.testing.assert_allclose(scaled.std_error[free], stated.std_error[free], rtol=1e-9)
    stated, scaled = results["a-priori"]
    assert stated.variance_factor == scaled.variance_factor == 1.0
    np.testing.assert_allclose(scaled.std_error[free], 10 * stated.std_error[free], rtol=1e-9)


def test_default_sigmas_are_read_in_millimetres_and_milliradians(tmp_path, irb6600, space):
    """A file without sigma columns gets the defaults 0.05 mm and 0.25 mrad: the same result as
    the same file with those sigmas written out (sx.. in mm, sgx.. in rad)."""
    rng = np.random.default_rng(42)
    data = simulate_measurements(space, table_5_1_robot(space),
                                 random_joints(irb6600.chain, 30, rng), MeasurementKind.POSE,
                                 0.05e-3, 0.25e-3, rng)
    plain, explicit = tmp_path / "plain.csv", tmp_path / "explicit.csv"
    plain.write_text(format_measurements(data, irb6600.chain, with_sigmas=False))
    explicit.write_text(format_measurements(data, irb6600.chain, with_sigmas=True))
    assert "sx" not in plain.read_text().splitlines()[0]
    assert ",0.05,0.05,0.05,0.00025,0.00025,0.00025" in explicit.read_text()
    options = IdentifyOptions(model="thesis", variance_factor="a-priori")
    without = identify(irb6600.chain, read_measurements(str(plain), irb6600.chain), options)
    written = identify(irb6600.chain, read_measurements(str(explicit), irb6600.chain), options)
    free = list(written.free)
    np.testing.assert_allclose(without.estimate, written.estimate, rtol=0, atol=1e-12)
    np.testing.assert_allclose(without.std_error[free], written.std_error[free], rtol=1e-9)
    assert without.ssq_history[-1] == pytest.approx(written.ssq_history[-1], rel=1e-9)


def test_studentized_residuals_divide_by_sqrt_of_one_minus_the_leverage(irb6600, space):
    rng = np.random.default_rng(43)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 25, rng),
                     rng=rng)
    threshold = 1.5  # low: many poses are listed, with their values
    result = identify(irb6600.chain, data, IdentifyOptions(model="complete",
                                                           outlier_threshold=threshold))
    free = list(result.free)
    r, jacobian = CalibrationProblem(result.space, data).weighted(result.estimate, jacobian=True)
    j = jacobian[:, free]
    hat = j @ np.linalg.inv(j.T @ j) @ j.T  # explicitly, the textbook way
    leverage = np.diag(hat)
    assert leverage.max() > 0.3  # the leverage matters in this design
    studentized = np.abs(r) / np.sqrt(result.variance_factor * (1.0 - leverage))
    worst = studentized.reshape(len(data), 6).max(axis=1)
    expected = sorted(np.flatnonzero(worst > threshold), key=lambda i: -worst[i])
    assert len(expected) >= 3
    assert [o.row for o in result.outliers] == expected
    np.testing.assert_allclose([o.max_studentized_residual for o in result.outliers],
                               worst[expected], rtol=1e-9)
    assert [o.line for o in result.outliers] == [data.line_numbers[i] for i in expected]


@pytest.mark.parametrize("solver", ["lm", "gauss-newton"])
@pytest.mark.parametrize("kind", [MeasurementKind.POSE, MeasurementKind.POSITION])
def test_reduced_problem_gives_the_whole_problems_answer(monkeypatch, irb6600, solver, kind):
    """Above REDUCE_ABOVE_ROWS rows the solvers see [R; 0], [z; rho] built block by block:
    the same steps, so the same estimate, covariance, iterations and outliers."""
    markers = (1, 2) if kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(irb6600.chain, markers)
    rng = np.random.default_rng(44)
    true_values = table_5_1_robot(space)
    if markers:
        true_values[space.n_chain:] = [0.05, 0.01, 0.1, -0.04, 0.06, 0.08]
    data = simulate_measurements(space, true_values, random_joints(irb6600.chain, 5000, rng),
                                 kind, 0.25e-3, 1e-3, rng)
    start = space.table.nominal().copy()
    start[space.n_chain:] = true_values[space.n_chain:] + 1e-3
    options = IdentifyOptions(model="complete", solver=SolverSettings(solver=solver),
                              outlier_threshold=3.0)
    monkeypatch.setattr(solvers, "REDUCE_ABOVE_ROWS", 10**9)
    whole = identify(irb6600.chain, data, options, initial=start)
    monkeypatch.setattr(solvers, "REDUCE_ABOVE_ROWS", 0)
    reduced = identify(irb6600.chain, data, options, initial=start)
    free = list(whole.free)
    assert reduced.free == whole.free and reduced.converged and whole.converged
    assert reduced.iterations == whole.iterations
    deviation = np.abs(reduced.estimate - whole.estimate)[free] / whole.std_error[free]
    assert deviation.max() < 1e-4
    np.testing.assert_allclose(reduced.covariance, whole.covariance, rtol=1e-6,
                               atol=1e-9 * np.abs(whole.covariance).max())
    assert [o.row for o in reduced.outliers] == [o.row for o in whole.outliers]
    assert len(whole.outliers) > 0
    np.testing.assert_allclose([o.max_studentized_residual for o in reduced.outliers],
                               [o.max_studentized_residual for o in whole.outliers],
                               rtol=1e-6)
    assert reduced.condition_number == pytest.approx(whole.condition_number, rel=1e-9)


def test_seconds_are_reported_per_phase_and_in_the_summary(irb6600, space):
    rng = np.random.default_rng(45)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)
    options = IdentifyOptions(model="thesis")
    result = identify(irb6600.chain, data, options)
    phases = ("structural", "design_check", "solve", "covariance", "blunders")
    assert set(result.seconds) == {*phases, "total"}
    assert all(result.seconds[p] >= 0 for p in phases)
    assert sum(result.seconds[p] for p in phases) <= result.seconds["total"]
    seconds = identification_summary("irb6600", result, data, None, options)["seconds"]
    assert seconds["identification"] == result.seconds["total"]
    assert seconds["selection"] == 0.0
    assert all(seconds[p] == result.seconds[p] for p in phases)


def test_robust_standard_errors_are_the_spread_of_robust_estimates(irb6600, space):
    """Huber and soft_l1 fits, a-posteriori, of clean data and of data with 3 gross outliers
    (3 mm): the covariance was (J^T J)^-1 times the plain sum of squares over the degrees of
    freedom, which still held the outliers the loss resisted (standard errors 1.6 times the
    spread), and a reweighted variant of it 20 % too small on clean data. Huber's M-estimator
    covariance, (J^T J)^-1 sum(psi^2) / (n - p) / mean(psi')^2, is the spread of the
    estimates over 30 noise seeds (median over the parameters within 0.85-1.2 of it, each
    parameter within 0.55-1.6: a 30-sample standard deviation's range with margin), at
    f_scale 1 and 0.5 (Huber's small-sample K^2: 15 % small without it). With the file's true
    sigmas no "understated sigmas" warning is raised by the resisted outliers; with sigmas 4
    times too small the robust scale (from the median absolute residual) says 4 (3.2-4.8:
    one set of 240 rows, and a fit that passes through p of them)."""
    true_values = table_5_1_robot(space)
    joints = random_joints(irb6600.chain, 40, np.random.default_rng(50))
    for loss, f_scale in (("huber", 1.0), ("soft_l1", 1.0), ("huber", 0.5)):
        for blunders in ((), (3, 17, 29)):
            estimates, errors = [], []
            for seed in range(30):
                data = pose_data(space, true_values, joints,
                                 rng=np.random.default_rng(500 + seed))
                positions = data.positions.copy()
                positions[list(blunders), 0, 0] += 3e-3
                blundered = replace(data, positions=positions)
                fit = identify(irb6600.chain, blundered, IdentifyOptions(
                    model="thesis", solver=SolverSettings(loss=loss, f_scale=f_scale),
                    variance_factor="a-posteriori"))
                estimates.append(fit.estimate[list(fit.free)])
                errors.append(fit.std_error[list(fit.free)])
            ratio = np.std(estimates, axis=0, ddof=1) / np.mean(errors, axis=0)
            assert 0.85 < np.median(ratio) < 1.2 and 0.55 < ratio.min() and ratio.max() < 1.6, \
                (loss, blunders, np.round(np.median(ratio), 3), np.round(ratio, 2))
            stated = identify(irb6600.chain, replace(blundered, sigmas_from_file=True),
                              IdentifyOptions(model="thesis", solver=SolverSettings(
                                  loss=loss, f_scale=f_scale)))
            assert stated.understated_sigmas_warning is None, (loss, blunders)
            assert 0.8 < stated.robust_scale_ratio < 1.25, stated.robust_scale_ratio
            # noise 4 times the stated sigmas: the robust scale says 4 (it had said 3.15)
            noisy = pose_data(space, true_values, joints, noise=(2e-4, 1e-3),
                              rng=np.random.default_rng(7))
            noisy_positions = noisy.positions.copy()
            noisy_positions[list(blunders), 0, 0] += 1.2e-2
            understated = replace(noisy, positions=noisy_positions,
                                  sigma_position=noisy.sigma_position / 4,
                                  sigma_rotation=noisy.pose_sigma_rotation() / 4,
                                  sigmas_from_file=True)
            told = identify(irb6600.chain, understated, IdentifyOptions(
                model="thesis", solver=SolverSettings(loss=loss, f_scale=f_scale)))
            assert 3.2 < told.robust_scale_ratio < 4.8, told.robust_scale_ratio
            assert "residual scale is" in told.understated_sigmas_warning
    # the loss's scale a quarter of the noise (f_scale 0.5, noise twice the stated sigmas):
    # Huber's small-sample K^2 matters (the spread 1.4 times the errors without it)
    estimates, errors = [], []
    for seed in range(30):
        data = pose_data(space, true_values, joints, noise=(1e-4, 5e-4),
                         rng=np.random.default_rng(800 + seed))
        fit = identify(irb6600.chain, replace(data, sigma_position=data.sigma_position / 2,
                                              sigma_rotation=data.pose_sigma_rotation() / 2),
                       IdentifyOptions(model="thesis", solver=SolverSettings(
                           loss="huber", f_scale=0.5), variance_factor="a-posteriori"))
        estimates.append(fit.estimate[list(fit.free)])
        errors.append(fit.std_error[list(fit.free)])
    ratio = np.std(estimates, axis=0, ddof=1) / np.mean(errors, axis=0)
    assert 0.9 < np.median(ratio) < 1.27, np.round(np.median(ratio), 3)


def test_scipys_evaluation_budget_running_out_is_not_convergence(irb6600, space, monkeypatch):
    """scipy's status 0 (its evaluation budget spent, which the iteration budget usually
    ends first) is no convergence, whatever point it returns; statuses 1-4 are."""
    import scipy.optimize

    rng = np.random.default_rng(41)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)
    real = scipy.optimize.least_squares
    outcomes = {}
    for status in (0, 2):
        def stopped(*args, status=status, **kwargs):
            result = real(*args, **kwargs)
            result.status = status
            result.message = f"status {status}"
            return result

        monkeypatch.setattr(solvers.scipy.optimize, "least_squares", stopped)
        outcomes[status] = identify(irb6600.chain, data, IdentifyOptions(
            solver=SolverSettings(loss="huber")))
    assert not outcomes[0].converged and outcomes[0].message == "status 0"
    assert outcomes[2].converged


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
def test_a_robust_fit_starts_from_least_squares(irb6600, space, loss):
    """From the nominal start (millimetres off, every row past the loss's scale) a robust fit
    creeps: it starts at the least-squares fit, which it then only re-weights, and reaches
    the minimum a robust fit from the start reaches with a budget 20 times larger (scipy's
    trust-region method run directly: an independent path)."""
    rng = np.random.default_rng(44)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 12, rng),
                     rng=rng)
    linear = identify(irb6600.chain, data, IdentifyOptions())
    settings = SolverSettings(loss=loss)
    robust = identify(irb6600.chain, data, IdentifyOptions(solver=settings))
    assert robust.converged and robust.iterations <= linear.iterations + 8
    np.testing.assert_array_equal(robust.ssq_history[: linear.iterations + 1],
                                  linear.ssq_history)  # the first stage is least squares
    problem = CalibrationProblem(space, data)
    free = list(robust.free)
    direct = solvers._least_squares(
        problem, robust.start, free, replace(settings, max_iterations=1000),
        solvers.evaluate(problem, robust.start, free, False), reduced=False)
    assert direct.converged and direct.iterations > robust.iterations
    np.testing.assert_allclose(robust.estimate[free], direct.values[free], rtol=0, atol=1e-9)


def test_the_default_budget_is_larger_for_a_robust_loss(tmp_path, capsys):
    """A robust loss starts at least squares and then re-weights the blunders: a reviewer's
    10 poses of the shipped IRB 6600 example with 2 of them 3 mm off took 53-59 huber
    iterations, past the least-squares default of 50 (exit 3, advising units and frame).
    Its default budget is 200; an explicit budget is kept as given."""
    from calibkit.cli import main  # noqa: PLC0415

    assert SolverSettings().max_iterations == solvers.DEFAULT_ITERATIONS == 50
    assert SolverSettings(loss="huber").max_iterations == solvers.ROBUST_ITERATIONS
    assert SolverSettings(loss="soft_l1", max_iterations=7).max_iterations == 7
    # 3 mm blunders in y on 10 poses
    measured, frame = _example_with_lines_3_4_moved(tmp_path, "m10.csv", 3.0, 1.0, poses=10)
    out = tmp_path / "fit"
    assert main(["identify", "--measurements", str(measured), "--registration", str(frame),
                 "--loss", "huber", "--no-report", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["converged"] and summary["iterations"] > solvers.DEFAULT_ITERATIONS
    capsys.readouterr()


def _example_with_lines_3_4_moved(tmp_path, name, shift_mm, sigma_divisor, poses=30):
    """(a file of the first ``poses`` poses of the shipped IRB 6600 example with lines 3 and
    4 moved ``shift_mm`` in y and the sigmas divided by ``sigma_divisor``, the registration
    JSON)."""
    from calibkit.cli import main  # noqa: PLC0415

    root = Path(__file__).resolve().parents[1] / "examples" / "irb6600"
    frame = tmp_path / "frame.json"
    assert main(["register", "--guides", str(root / "guides.csv"), "--out", str(frame)]) == 0
    lines = (root / "measurements.csv").read_text().splitlines()[:poses + 1]
    header = lines[0].split(",")
    rows = [line.split(",") for line in lines[1:]]
    for k in (1, 2):  # file lines 3 and 4
        rows[k][header.index("y")] = repr(float(rows[k][header.index("y")]) + shift_mm)
    for row in rows:
        for column in ("sx", "sy", "sz", "sgx", "sgy", "sgz"):
            row[header.index(column)] = repr(float(row[header.index(column)]) / sigma_divisor)
    measured = tmp_path / name
    measured.write_text("\n".join([lines[0], *(",".join(r) for r in rows)]) + "\n")
    return measured, frame


def test_a_robust_fits_warnings_name_the_measurement_file(tmp_path, capsys):
    """A robust fit's own warnings are of the measurement file (the poses it resisted, on
    that file's lines; its residual scale against that file's sigmas) and name it, as the
    held-out ones name theirs: they had said "the robust loss resisted the poses on lines
    3, 4" of no file. 30 poses of the shipped IRB 6600 example, lines 3 and 4 moved 3 mm
    in y, sx..sgz a fifth of the example's noise (0.015 mm, 0.17 mrad)."""
    from calibkit.cli import main  # noqa: PLC0415

    measured, frame = _example_with_lines_3_4_moved(tmp_path, "understated.csv", 3.0, 5.0)
    capsys.readouterr()
    out = tmp_path / "fit"
    assert main(["identify", "--measurements", str(measured), "--registration", str(frame),
                 "--loss", "huber", "--no-report", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    warned = [line for line in err if "robust" in line]
    assert len(warned) == 2 == len(err), err
    scale, resisted = sorted(warned, key=lambda line: "resisted" in line)
    assert scale.startswith(f"warning: {measured}: the robust fit's residual scale is ")
    assert 3.0 < float(scale.split(" is ")[1].split(" times")[0]) < 6.0  # about 5
    assert resisted.startswith(f"warning: {measured}: the robust loss resisted the poses on "
                               "lines 3, 4 (studentized residual ")
    summary = json.loads((out / "summary.json").read_text())
    assert sorted(summary["warnings"]) == sorted(line[len("warning: "):] for line in warned)


def test_a_least_squares_fits_blunders_name_the_measurement_file(tmp_path, capsys):
    """The blunders a least-squares fit finds are on the measurement file's lines and the
    warning names the file, as the robust fit's and the held-out ones do: it had said "the
    poses on lines 3, 4 have a studentized residual" of no file. 30 poses of the shipped
    IRB 6600 example, lines 3 and 4 moved 1 mm in y, the example's sigmas."""
    from calibkit.cli import main  # noqa: PLC0415

    measured, frame = _example_with_lines_3_4_moved(tmp_path, "blundered.csv", 1.0, 1.0)
    capsys.readouterr()
    out = tmp_path / "fit"
    assert main(["identify", "--measurements", str(measured), "--registration", str(frame),
                 "--no-report", "--out", str(out)]) == 0
    err = capsys.readouterr().err.splitlines()
    named = [line for line in err if "studentized" in line]
    assert len(named) == 1, err
    assert named[0].startswith(f"warning: {measured}: the poses on lines 3, 4 have a "
                               "studentized residual of ")
    assert named[0].endswith("check them, or resist them with a robust --loss (huber)")
    summary = json.loads((out / "summary.json").read_text())
    assert named[0][len("warning: "):] in summary["warnings"]
