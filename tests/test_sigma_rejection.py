"""Residuals that reject the stated sigmas (review r223): the position rows' chi-square at
the fit's degrees of freedom (over 1.5 times the RMS and p below 1e-3: noise 5 times the
sigma along a tracker's beam left 1.9-4.0 times and was silent in 64 of 100 fits under the
old 3 times rule); consecutive poses' residuals alike (a drifting tracker, or a model error
smooth along a path), against the null of the fit's own residuals; the default position
sigma far from the positions' noise where the orientations agree with theirs."""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest
import scipy.stats

import calibkit as ck
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.simulation.measurements import simulate_measurements
from tests.helpers import random_joints, table_5_1_robot

SIGMA_M, SIGMA_RAD = 5e-5, 2.5e-4  # N1: the review's noise, stated
POSES = 30
SEEDS = 200


CHAIN = ck.load_robot("irb6600").chain


@pytest.fixture(scope="module")
def space():
    return ParameterSpace.build(CHAIN)


@pytest.fixture(scope="module")
def truth(space):
    return table_5_1_robot(space)


@pytest.fixture(scope="module")
def random_order_fits(space, truth):
    """The fits of SEEDS seeds of N1 noise at the stated sigmas, poses in random order (two
    tests' null: made once)."""
    return [fit(data_of(space, truth, seed)) for seed in range(SEEDS)]


def data_of(space, truth, seed, kind=MeasurementKind.POSE, position_noise_m=SIGMA_M,
            walk_m=0.0, joints=None):
    """Simulated data stating the N1 sigmas, with position noise ``position_noise_m`` and a
    random walk of ``walk_m`` per pose and axis in the file's order (a drifting tracker)."""
    rng = np.random.default_rng(seed)
    joints = random_joints(CHAIN, POSES, rng, 0.9) if joints is None else joints
    data = simulate_measurements(space, truth, joints, kind, position_noise_m, SIGMA_RAD, rng)
    drift = np.cumsum(rng.normal(0.0, walk_m, (len(joints), 3)), axis=0) if walk_m else \
        np.zeros((len(joints), 3))
    return replace(data, positions=data.positions + np.asarray(drift)[:, None, :],
                   sigma_position=np.full((len(joints), 3), SIGMA_M))


def fit(data, model="thesis"):
    return identify(CHAIN, data, IdentifyOptions(model=model))


def test_the_position_chi_square_is_that_of_the_fit_s_residuals(space, truth):
    """Position data, equal sigmas: the chi-square is the training RMS squared times the
    points over sigma^2 (calibkit's own rms of the calibrated robot), its degrees of freedom
    rows - parameters, its p-value the chi-square distribution's upper tail."""
    points = ParameterSpace.build(CHAIN, (1,))
    data = data_of(points, table_5_1_robot(points), 3, MeasurementKind.POSITION,
                   position_noise_m=2 * SIGMA_M)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)  # the tip's orientation
        calibration = ck.identify(ck.load_robot("irb6600"), data, base_known=True)
    result = calibration.result
    indicator = result.model_error
    training_mm = calibration.rms(data)["position_mm"]
    chi_square = (training_mm / (SIGMA_M * 1e3)) ** 2 * POSES
    dof = 3 * POSES - len(result.free)
    assert indicator.position_chi_square == pytest.approx(chi_square, rel=1e-6)
    assert indicator.position_dof == pytest.approx(dof, rel=1e-9)
    assert indicator.position_chi_square_p == pytest.approx(
        scipy.stats.chi2.sf(chi_square, dof), rel=1e-6)
    block = calibration.summary()["model_error"]
    assert block["position_chi_square"] == pytest.approx(chi_square, rel=1e-6)
    # noise twice the stated sigma: 2 times, p < 1e-15, warned with the chi-square
    assert 1.5 < indicator.ratio < 3.0 and indicator.sigmas_rejected
    text = result.understated_sigmas_warning
    assert text in calibration.warnings
    assert f"chi-square {chi_square:.4g} on {dof:.4g} degrees of freedom, p < 1e-15" in text
    assert "state the instrument's sigmas, or let the fit estimate them" in text


def test_right_sigmas_are_not_rejected_and_their_chi_square_is_conservative(space, truth,
                                                                           random_order_fits):
    """200 seeds of N1 noise at the stated sigmas (thesis model, pose data): p-values below
    0.1 in at most their share (binomial: above 0.165 with a probability below 1e-3; the
    chi-square of the position rows alone is conservative), none rejected (a ratio of 1.5 at
    70 degrees of freedom: p ~ 1e-10); an understated sigma (half the noise: twice the RMS)
    is rejected in every seed."""
    p_values, rejected = [], 0
    for result in random_order_fits:
        indicator = result.model_error
        p_values.append(indicator.position_chi_square_p)
        rejected += indicator.sigmas_rejected
    assert np.mean(np.array(p_values) < 0.1) <= 0.165
    assert rejected == 0
    # 8 poses (5.6 degrees of freedom): ratios past 1.5 by chance, which the chi-square's
    # quantile (2.1 times there) does not reject
    global POSES
    kept, POSES = POSES, 8
    try:
        few = [fit(data_of(space, truth, seed)).model_error for seed in range(SEEDS)]
    finally:
        POSES = kept
    assert any(m.ratio > 1.5 for m in few) and not any(m.sigmas_rejected for m in few)
    assert all(fit(data_of(space, truth, seed, position_noise_m=2 * SIGMA_M)
                   ).model_error.sigmas_rejected for seed in range(10))


def test_the_serial_correlation_is_that_of_the_residuals_in_file_order(space, truth):
    """lag1 is sum <e_i, e_i+1> / sum |e_i|^2 of the calibrated robot's weighted position
    errors, each component centred over the poses, computed here from its forward
    kinematics."""
    data = data_of(space, truth, 5, walk_m=4e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        calibration = ck.identify(ck.load_robot("irb6600"), data, base_known=True)
    robot = ck.load_robot("irb6600")
    fitted = np.array([t.translation for t in ck.forward_kinematics(
        robot, data.joints, calibration.chain_values)])
    error = (data.positions[:, 0] - fitted) / SIGMA_M
    error = error - error.mean(axis=0)
    lag1 = np.sum(error[1:] * error[:-1]) / np.sum(error ** 2)
    serial = calibration.result.serial_correlation
    assert serial.lag1 == pytest.approx(lag1, abs=1e-6)
    assert serial.correlated and f"{calibration.measurements.source}: {serial.warning}" \
        in calibration.warnings
    assert "the instrument drifted" in serial.warning and "a model error varies" in \
        serial.warning
    assert calibration.summary()["model_error"]["serial_correlation"]["lag1_autocorrelation"] \
        == pytest.approx(lag1, abs=1e-6)


def test_a_model_error_with_a_mean_is_no_order(space, truth):
    """A base shift along y the thesis model with a known base lacks (0.5 mm, 10 sigma):
    every residual leans one way, in any order, and uncentred their lag-1 correlation is
    large (review r223b: three UR10 fits warned in every shuffle); centred it is no order's,
    and the serial warning keeps silent."""
    data = data_of(space, truth, 7)
    data = replace(data, positions=data.positions + np.array([0.0, 5e-4, 0.0]))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        calibration = ck.identify(ck.load_robot("irb6600"), data, base_known=True)
    fitted = np.array([t.translation for t in ck.forward_kinematics(
        ck.load_robot("irb6600"), data.joints, calibration.chain_values)])
    error = (data.positions[:, 0] - fitted) / SIGMA_M
    uncentred = np.sum(error[1:] * error[:-1]) / np.sum(error ** 2)
    assert uncentred > 0.25, uncentred  # past the material 0.2
    serial = calibration.result.serial_correlation
    assert serial.lag1 < 0.2 and not serial.correlated, serial.lag1


def test_the_serial_null_is_the_fit_s_own(space, truth, random_order_fits):
    """Right sigmas, 200 seeds each: poses in random order, and poses along one straight
    path in joint space, whose residuals the fit's leverage anti-correlates (median lag1
    about -0.2: against independent residuals' null the test would be biased). p-values
    below 0.1 in at most 0.165 of the seeds either way, none correlated; a random walk of
    0.04 mm per pose (0.05 mm noise) is found in most seeds."""
    rng = np.random.default_rng(99)
    lower, upper = CHAIN.lower * 0.8, CHAIN.upper * 0.8
    for along_path in (False, True):
        p_values, correlated, lags = [], 0, []
        for seed in range(SEEDS):
            if not along_path:
                serial = random_order_fits[seed].serial_correlation
            else:
                a, b = rng.uniform(lower, upper), rng.uniform(lower, upper)
                joints = a + (b - a) * np.linspace(0.0, 1.0, POSES)[:, None]
                try:
                    serial = fit(data_of(space, truth, seed, joints=joints)).serial_correlation
                except ck.RankDeficient:  # a path that does not identify the model
                    continue
            p_values.append(serial.p_value)
            lags.append(serial.lag1)
            correlated += serial.correlated
        assert len(p_values) > 100
        assert np.mean(np.array(p_values) < 0.1) <= 0.165, along_path
        assert correlated == 0
        # the drawn null is the fit's: p-values uniform (their median's standard deviation
        # 0.5 / sqrt(seeds) <= 0.05: outside [0.35, 0.65] with a probability below 3e-3);
        # against independent residuals' null the path's would sit near 1
        assert 0.35 < np.median(p_values) < 0.65, along_path
        if along_path:
            assert np.median(lags) < -0.1
    found = sum(fit(data_of(space, truth, seed, walk_m=4e-5)).serial_correlation.correlated
                for seed in range(20))
    assert found >= 12


def default_sigma_data(space, truth, seed, position_noise_m):
    """Pose data without sigmas stated (the defaults 0.05 mm, 0.25 mrad), whose positions
    have ``position_noise_m`` noise and orientations the default's."""
    data = data_of(space, truth, seed, position_noise_m=position_noise_m)
    return replace(data, sigmas_from_file=False, sigmas_stated=False)


def test_a_default_position_sigma_far_from_the_noise_is_estimated_not_warned_of(space, truth):
    """Positions 10 times noisier than the default sigma (orientations at theirs), then 10
    times less noisy: the fit estimates each kind's variance factor (Helmert, since 0.2.24),
    so the position sigma's scale is the true 10 (0.1) and the orientations' 1, each within
    3.5 times its sampling error 1 / sqrt(2 rho) (rho = 67-79 redundant rows: 8-9 %; false
    failure below 1e-3), and the default-sigma warning (whose wrong weights the components
    mend) is not given. Right noise, 300 seeds and 10 poses (the ratios scatter most), one
    factor pooled (`variance_factor` a-posteriori, where the warning stays): never warned
    (the F test's false alarm is at most 1e-3)."""
    robot = ck.load_robot("irb6600")
    for noise, scale in ((10 * SIGMA_M, 10.0), (SIGMA_M / 10, 0.1)):
        data = default_sigma_data(space, truth, 7, noise)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ck.CalibkitWarning)
            calibration = ck.identify(robot, data, base_known=True)
        assert not [w for w in calibration.warnings if "the default position sigma is" in w]
        components = calibration.result.variance_components
        assert components is not None and components.estimated == ("position", "orientation")
        for k, expected in enumerate((scale, 1.0)):
            band = 3.5 / np.sqrt(2.0 * components.redundancy[k])
            assert abs(np.sqrt(components.factors[k]) / expected - 1.0) < band, components
    global POSES
    kept, POSES = POSES, 10
    try:
        # the pooled factor (no variance components), where the warning is given
        pooled = IdentifyOptions(variance_factor="a-posteriori")
        fits = [identify(CHAIN, default_sigma_data(space, truth, seed, SIGMA_M), pooled)
                for seed in range(300)]
        assert all(f.variance_components is None for f in fits)
        warned = sum(f.model_error.orientation_sigmas_warning_beside(False) is not None
                     for f in fits)
    finally:
        POSES = kept
    assert warned == 0


def test_the_default_sigma_warning_needs_an_f_test_beyond_chance():
    """The same ratios (positions 0.25, orientations 1 times what the defaults predict) on
    2 and 4 degrees of freedom are chance (F(4, 2) upper tail at 16: 0.06, scipy's), and on
    60 and 60 are not (below 1e-15)."""
    from calibkit.identification.identify import ModelErrorIndicator

    def indicator(position_dof, orientation_dof):
        return ModelErrorIndicator(0.25, 1.0, False, training_orientation_rms_mrad=1.0,
                                   noise_orientation_rms_mrad=1.0, position_chi_square=0.0625
                                   * position_dof, position_dof=position_dof,
                                   orientation_dof=orientation_dof)

    assert scipy.stats.f.sf(16.0, 4, 2) > 1e-3 > scipy.stats.f.sf(16.0, 60, 60)
    assert indicator(2.0, 4.0).orientation_sigmas_warning_beside(False) is None
    text = indicator(60.0, 60.0).orientation_sigmas_warning_beside(False)
    assert text is not None and "the default position sigma is at least 4 times too large" \
        in text


def test_the_serial_check_pickles_light_and_keeps_a_material_p_value(space, truth):
    """A simulation's workers return their fits: the serial check goes without the draws'
    arrays (the fit's J R^-1 had doubled what 400 fits sent), a material correlation's
    p-value drawn first and kept."""
    import pickle

    serial = fit(data_of(space, truth, 5, walk_m=4e-5)).serial_correlation
    assert serial.material
    sent = pickle.dumps(serial)
    assert len(sent) < 1000, len(sent)
    back = pickle.loads(sent)
    assert back.p_value == serial.p_value and back.correlated == serial.correlated
