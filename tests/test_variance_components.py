"""Variance components of pose data (review r224 F2): the kind of rows whose sigmas nobody
stated gets its own a-posteriori factor (Helmert), the stated kind keeps its sigmas
a-priori. Truth: the nominal IRB 6600, poses simulated with Pinocchio's forward kinematics
at known noise; the standard errors are checked against the Monte Carlo spread of the
estimates, the estimated factor against (true sigma / default sigma)^2."""

from __future__ import annotations

import csv
import json
import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.measurements import DEFAULT_SIGMA_POSITION_M, DEFAULT_SIGMA_ROTATION_RAD

POSITION_M, ROTATION_RAD = 2e-5, 1e-4  # the true noise
DRAWS = 100
# the spread's relative sampling error at DRAWS is 1 / sqrt(2 (DRAWS - 1)) = 0.071 for
# one parameter; the median over 26 parameters has less. A band of 0.85-1.15 is over 2 of
# one parameter's (the pooled factor these replace gave medians of 0.79 and 1.33 at 400
# draws, the components 0.994 and 0.992)
BAND = (0.85, 1.15)


def _setup(n=30, seed=11):
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.7 * robot.chain.lower, 0.7 * robot.chain.upper, (n, 6))
    return robot, rng, q, robot.chain.table.nominal().copy()


def written_without(path, data, robot, prefix):
    """``data`` written to ``path`` as a measurement file without the columns whose names
    start with ``prefix`` ("sg": the orientation sigmas, "s": every sigma)."""
    full = path.with_name("full_" + path.name)
    ck.write_measurements(str(full), data, robot)
    with open(full, newline="") as handle:
        rows = list(csv.DictReader(handle))
    keep = [c for c in rows[0] if not c.startswith(prefix)]
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, keep, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def _monte_carlo(stated):
    robot, rng, q, truth = _setup()
    estimates, stds, factors = [], [], []
    for _ in range(DRAWS):
        sim = ck.simulate_measurements(robot, q, truth, sigma_position_m=POSITION_M,
                                       sigma_rotation_rad=ROTATION_RAD, rng=rng)
        data = ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], sim.rotations,
                                             **stated)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = ck.identify(robot, data, base_known=True, warn=False)
        estimates.append(fit.values.copy())
        stds.append(fit.std_error.copy())
        factors.append(fit.result.variance_components.factors)
    stds, estimates = np.array(stds), np.array(estimates)
    free = np.isfinite(stds[0]) & (stds[0] > 0)
    ratio = stds[:, free].mean(axis=0) / estimates[:, free].std(axis=0, ddof=1)
    return float(np.median(ratio)), np.array(factors)


@pytest.mark.parametrize("stated, kind", [
    ({"sigma_position_m": POSITION_M}, 1), ({"sigma_rotation_rad": ROTATION_RAD}, 0)])
def test_standard_errors_match_the_spread_with_one_kind_of_sigma_stated(stated, kind):
    median, factors = _monte_carlo(stated)
    assert BAND[0] < median < BAND[1], median
    # the stated kind a-priori (factor 1); the other's factor is (true / default sigma)^2,
    # each draw's within sqrt(2 / redundancy) ~ 16 % of it, their mean within 1.6 % (5 %:
    # three times that)
    assert np.all(factors[:, 1 - kind] == 1.0)
    expected = (ROTATION_RAD / DEFAULT_SIGMA_ROTATION_RAD) ** 2 if kind == 1 else \
        (POSITION_M / DEFAULT_SIGMA_POSITION_M) ** 2
    assert abs(factors[:, kind].mean() / expected - 1.0) < 0.05, factors[:, kind].mean()


def test_from_arrays_marks_only_the_sigma_given_and_fits_as_the_file(tmp_path):
    robot, rng, q, truth = _setup()
    sim = ck.simulate_measurements(robot, q, truth, sigma_position_m=POSITION_M,
                                   sigma_rotation_rad=ROTATION_RAD, rng=rng)
    data = ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], sim.rotations,
                                         sigma_position_m=POSITION_M)
    assert (data.sigmas_from_file, data.position_sigmas_from_file,
            data.rotation_sigmas_from_file, data.sigmas_stated) == (False, True, False, True)
    written_without(tmp_path / "pos.csv", data, robot, "sg")
    read = ck.read_measurements(str(tmp_path / "pos.csv"), robot)
    assert (read.position_sigmas_from_file, read.rotation_sigmas_from_file) == (True, False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = ck.identify(robot, data, base_known=True, warn=False)
        b = ck.identify(robot, read, base_known=True, warn=False)
    free = np.isfinite(a.std_error) & (a.std_error > 0)
    np.testing.assert_allclose(a.std_error[free], b.std_error[free], rtol=1e-6)


def _small_set_monte_carlo(stated, poses=10, draws=150):
    """Median over the parameters of the mean standard error over the Monte Carlo spread,
    and each draw's variance components, of ``poses`` IRB 6600 poses with the base
    identified. Truth apart from calibkit: ``tests.independent_irb6600`` (Table 3.2 with
    Table 5.1's deviations and a base transform, plain numpy matrices); noise 0.015 mm /
    0.17 mrad, 2.3 times off the defaults' ratio (review r225 H1)."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415

    from tests.independent_irb6600 import ActualRobot, random_joints  # noqa: PLC0415

    rng = np.random.default_rng(1010)
    actual = ActualRobot(rng, base_mm_rad=np.array([2500.0, -800.0, -300.0, 0.02, -0.03, 2.4]))
    robot = ck.load_robot("irb6600")
    q = random_joints(rng, poses) * 0.8
    exact = [actual.pose_mm(x) for x in q]
    position_m, rotation_rad = 1.5e-5, 1.7e-4
    sigmas = {"position": {"sigma_position_m": position_m},
              "orientation": {"sigma_rotation_rad": rotation_rad}}[stated]
    estimates, stds, components = [], [], []
    for _ in range(draws):
        positions = np.array([m[:3, 3] for m in exact]) / 1e3 + rng.normal(
            0.0, position_m, (poses, 3))
        rotations = np.array([Rotation.from_rotvec(rng.normal(0.0, rotation_rad, 3))
                              .as_matrix() @ m[:3, :3] for m in exact])
        data = ck.MeasurementSet.from_arrays(q, positions, rotations, **sigmas)
        fit = ck.identify(robot, data, base_known=False, warn=False)
        estimates.append(fit.values.copy())
        stds.append(fit.std_error.copy())
        components.append(fit.result.variance_components)
    stds, estimates = np.array(stds), np.array(estimates)
    free = np.isfinite(stds[0]) & (stds[0] > 0)
    ratio = stds[:, free].mean(axis=0) / estimates[:, free].std(axis=0, ddof=1)
    return float(np.median(ratio)), components


@pytest.mark.parametrize("stated", ["position", "orientation"])
def test_a_stated_kind_keeps_its_sigmas_on_few_poses(stated):
    """10 poses, base identified (28 parameters, 32 redundant equations, about 8 of them the
    positions' or the orientations', under VCE_MIN_REDUNDANCY): the stated kind keeps 1, the
    other's is estimated; the standard errors match the Monte Carlo spread within BAND (its
    sampling error at 150 draws 1 / sqrt(298) = 0.058 for one parameter, the band 2.6 of
    it; measured 1.00 and 0.97). The pooled factor these replace (review r225 H1) scaled the
    stated sigmas too: 0.84 (positions stated) and 1.56 (orientations stated)."""
    median, components = _small_set_monte_carlo(stated)
    assert BAND[0] < median < BAND[1], median
    k = ("position", "orientation").index(stated)
    assert all(c is not None and not c.pooled and c.factors[k] == 1.0 and
               c.estimated == (("orientation", "position")[k],) for c in components)


def test_neither_kind_stated_on_few_poses_pools_one_factor_and_says_so(tmp_path):
    """10 poses, no sigmas: too few redundant equations to estimate both kinds (r224b M1),
    so one factor is pooled; the fit says that the standard errors rest on the defaults'
    ratio (0.05 mm / 0.25 mrad = 0.2 mm per mrad), as a warning and in summary.json, whose
    two redundancies add up to rows - parameters (60 - 26 = 34: sum (1 - h_ii) over all rows
    is the trace of I - H). 30 poses estimate both, without the warning."""
    robot, rng, q, truth = _setup(n=30)
    sim = ck.simulate_measurements(robot, q, truth, sigma_position_m=1.5e-5,
                                   sigma_rotation_rad=1.7e-4, rng=rng)
    data = ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], sim.rotations)
    few = data.subset(range(10))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = ck.identify(robot, few, base_known=True)
    components = fit.result.variance_components
    assert components is not None and components.pooled and components.estimated == ()
    assert components.factors == (1.0, 1.0) and fit.result.variance_from_fit
    assert sum(components.redundancy) == pytest.approx(60 - len(fit.result.free), abs=1e-6)
    said = [str(w.message) for w in caught if "one variance factor" in str(w.message)]
    assert len(said) == 1 and "rest on their ratio (0.2 mm per mrad" in said[0], said
    assert said[0] in fit.warnings
    block = components.summary()
    assert block["pooled"] is True and block["estimated"] == []
    assert "0.2 mm per mrad" in block["standard_errors_rest_on"]
    assert "under 25" in block["not_estimated_because"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        full = ck.identify(robot, data, base_known=True)
    assert full.result.variance_components.estimated == ("position", "orientation")
    assert not full.result.variance_components.pooled
    assert not [w for w in full.warnings if "one variance factor" in w]
    assert full.summary()["variance_components"]["pooled"] is False


def test_summary_reports_the_components(tmp_path):
    robot, rng, q, truth = _setup()
    sim = ck.simulate_measurements(robot, q, truth, sigma_position_m=POSITION_M,
                                   sigma_rotation_rad=ROTATION_RAD, rng=rng)
    data = ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], sim.rotations)
    written_without(tmp_path / "none.csv", data, robot, "s")
    assert main(["identify", "--robot", "irb6600", "--base-known", "--measurements",
                 str(tmp_path / "none.csv"), "--no-report", "--out", str(tmp_path / "o")]) == 0
    summary = json.loads((tmp_path / "o" / "summary.json").read_text())
    block = summary["variance_components"]
    assert block["estimated"] == ["position", "orientation"]
    # 30 poses: each factor within sqrt(2 / ~75) ~ 16 % of (true / default)^2 (3 of it)
    assert abs(block["position_factor"] / (POSITION_M / DEFAULT_SIGMA_POSITION_M) ** 2
               - 1) < 0.5
    assert abs(block["orientation_factor"] / (ROTATION_RAD / DEFAULT_SIGMA_ROTATION_RAD) ** 2
               - 1) < 0.5
    assert summary["variance_factor"] == pytest.approx(block["position_factor"], rel=1e-3)


def test_rows_the_fit_meets_exactly_end_the_estimate(monkeypatch):
    """Exact poses (a noise-free simulation's, positions and rotations the true robot's own
    forward kinematics): the components are tiny, not zero (1e-21 of the defaults' squares),
    and the standard errors all but zero; a residual of exactly zero (no sigma to give the
    rows) ends the estimate at the factors before it instead of making sigmas of 0."""
    robot, rng, q, truth = _setup()
    truth = truth + rng.normal(0.0, 1e-3, len(truth))
    poses = ck.forward_kinematics(robot, q, truth)
    exact = ck.MeasurementSet.from_arrays(q, np.array([p.translation for p in poses]),
                                          np.array([p.rotation for p in poses]))
    fit = ck.identify(robot, exact, ck.IdentifyOptions(model="complete"), warn=False)
    components = fit.result.variance_components
    assert components is not None and 0.0 < max(components.factors) < 1e-12
    assert np.nanmax(fit.std_error) < 1e-12
    import calibkit.identification.identify as identify_module  # noqa: PLC0415

    real = identify_module.updated

    def zero_residual(factors, *args):
        _, change, limited = real(factors, *args)
        return (0.0, 0.0), change, limited

    monkeypatch.setattr(identify_module, "updated", zero_residual)
    fit = ck.identify(robot, exact, ck.IdentifyOptions(model="complete"), warn=False)
    assert fit.result.variance_components.factors == (1.0, 1.0)
    assert np.all(np.isfinite(fit.std_error[np.isfinite(fit.std_error)]))


def _pose_data(robot, rng, q, truth, rotation_noise_rad, **stated):
    sim = ck.simulate_measurements(robot, q, truth, sigma_position_m=POSITION_M,
                                   sigma_rotation_rad=rotation_noise_rad, rng=rng)
    return ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], sim.rotations, **stated)


def test_noisy_orientations_beside_a_tracker_are_estimated_not_refused():
    """Positions at 0.02 mm and orientations at 10 mrad (an IMU's or a camera's beside a
    laser tracker), no sigmas: 100 times the default ratio, estimated (not held at a
    limit), the orientation sigma's scale 40 (10 / 0.25) within 3.5 times its sampling error
    1 / sqrt(2 rho), and no warning of the orientation sigmas (whose weights it mends); the
    same orientations with a sigma stated 1,000 times too small (0.01 mrad) leave the
    convention hint as a warning with the sigmas as the other cause, not an input error:
    they miss by 17 mrad, no other convention's hundreds (review r224b H1)."""
    robot, rng, q, truth = _setup()
    data = _pose_data(robot, rng, q, truth, 1e-2)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = ck.identify(robot, data, base_known=True)
    components = fit.result.variance_components
    assert components is not None and components.limited == ()
    # the estimate mends the weights the orientation-sigma warning would blame
    assert not [w for w in fit.warnings if "orientation sigmas" in w], fit.warnings
    band = 3.5 / np.sqrt(2.0 * components.redundancy[1])
    assert abs(np.sqrt(components.factors[1]) / 40.0 - 1.0) < band, components
    stated = _pose_data(robot, rng, q, truth, 1e-2, sigma_position_m=POSITION_M,
                        sigma_rotation_rad=1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        fit = ck.identify(robot, stated, base_known=True)
    hinted = [w for w in fit.warnings if "the orientations disagree with them" in w]
    assert len(hinted) == 1 and "noisier than their sigmas say" in hinted[0], fit.warnings
    assert 10.0 < fit.result.model_error.training_orientation_rms_mrad < 100.0


def test_a_kind_with_few_redundant_equations_is_reweighted_once():
    """8 poses with only the orientation sigmas stated (the base identified: about 2
    redundant position equations): the position factor gets one re-weighting, not the
    iteration, which ran it to 0.00017 against a true 0.09 and left held-out predicted
    standard errors 2.4-2.6 times too small in 15-20 % of draws (review r225d H1). Over 40
    draws the held-out poses' mean (true error / predicted std)^2 stays below 1.6 (one step:
    0.75 over 100 draws, a draw's 90 % point 1.37, so the mean of 40 has a standard error
    near 0.07; the iteration: 7.1 and 5.5 on two truths)."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415

    from tests.independent_irb6600 import ActualRobot, random_joints  # noqa: PLC0415

    rng = np.random.default_rng(2025)
    actual = ActualRobot(rng, base_mm_rad=np.array([2500.0, -800.0, -300.0, 0.02, -0.03, 2.4]))
    robot = ck.load_robot("irb6600")
    q, q_held = random_joints(rng, 8) * 0.8, random_joints(rng, 30) * 0.8
    exact = [actual.pose_mm(x) for x in q]
    held = np.array([actual.pose_mm(x)[:3, 3] for x in q_held]) / 1e3
    ratios, refits = [], []
    for _ in range(40):
        positions = np.array([m[:3, 3] for m in exact]) / 1e3 + rng.normal(0.0, 1.5e-5, (8, 3))
        rotations = np.array([Rotation.from_rotvec(rng.normal(0.0, 1.7e-4, 3)).as_matrix()
                              @ m[:3, :3] for m in exact])
        data = ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_rotation_rad=1.7e-4)
        fit = ck.identify(robot, data, ck.IdentifyOptions(model="complete"), warn=False)
        predicted = np.asarray(fit.predicted_position_std(q_held))
        error = np.linalg.norm(np.array([m.translation for m in ck.forward_kinematics(
            robot, q_held, fit.values)]) - held, axis=1)
        ratios.append(np.mean(error ** 2) / np.mean(predicted ** 2))
        refits.append(fit.result.variance_components.iterations)
    assert np.mean(ratios) < 1.6, np.mean(ratios)
    assert set(refits) == {1}
