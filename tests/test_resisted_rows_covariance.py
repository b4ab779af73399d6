"""The covariance of a robust fit whose loss resisted rows (review r223 item 2): Huber's
sandwich with the resisted rows' own psi and psi', checked against the spread of robust
estimates that scipy fits directly (no calibkit fit), and in identify."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import scipy.optimize

from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.robust_covariance import resisted_rows, robust_covariance_scaled
from calibkit.identification.solvers import SolverSettings, robust_variance_ratio
from tests.helpers import pose_data, random_joints, table_5_1_robot


@pytest.mark.parametrize("loss", ["huber", "soft_l1"])
@pytest.mark.parametrize("a_posteriori", [False, True])
def test_the_sandwich_is_the_spread_of_robust_line_fits_with_20_percent_outliers(
        loss, a_posteriori):
    """y = X b + N(0, 1) on 60 rows, 12 of them 40 sigma off: the variance of scipy's robust
    estimates over 400 data sets is the mean predicted one within 0.85-1.18 per coefficient
    (a 400-sample variance has a relative standard deviation of 7 %: 2.3 of them, a false
    failure rate of about 2 % per coefficient; measured 0.91-1.05), where the scalar form
    (J^T J)^-1 E[psi^2] / E[psi']^2 is 1.7-3 times too small."""
    rng = np.random.default_rng(3)
    n, p = 60, 3
    x = np.column_stack([np.ones(n), rng.uniform(-1, 1, n), rng.uniform(-1, 1, n)])
    bad = np.zeros(n, dtype=bool)
    bad[rng.choice(n, 12, replace=False)] = True
    truth = np.array([1.0, 2.0, -1.0])
    leverage = np.einsum("ij,jk,ik->i", x, np.linalg.inv(x.T @ x), x)
    seen = np.ones(n, dtype=bool)
    settings = SolverSettings(loss=loss)
    estimates, predicted, clean_resisted = [], [], 0
    for _ in range(400):
        y = x @ truth + rng.normal(size=n) + bad * rng.choice([-40.0, 40.0], n)
        fit = scipy.optimize.least_squares(lambda b, y=y: x @ b - y, np.zeros(p), loss=loss)
        resisted = resisted_rows(fit.fun, leverage, np.ones(n), seen)
        assert resisted[bad].all()
        clean_resisted += int(resisted[~bad].sum())
        estimates.append(fit.x)
        predicted.append(np.diag(robust_covariance_scaled(x, fit.fun, resisted, seen,
                                                          settings, a_posteriori)))
    # a Gaussian row passes 4 sigma with probability 6e-5 (19,200 clean rows: about 1.2)
    assert clean_resisted <= 6, clean_resisted
    spread = np.var(estimates, axis=0, ddof=1)
    ratio = spread / np.mean(predicted, axis=0)
    assert np.all((0.85 < ratio) & (ratio < 1.18)), ratio
    scalar = np.diag(np.linalg.inv(x.T @ x)) * robust_variance_ratio(settings)
    assert np.all(spread / scalar > 1.6), spread / scalar


def test_identify_widens_a_robust_fits_errors_by_the_rows_it_resisted(irb6600):
    """30 IRB 6600 poses, 6 of them 2 mm off in x, y, z (huber, the file's sigmas): the
    errors are those of the sandwich over the resisted rows, larger than the scalar form's
    (the held-out tool positions erred 1.61 times their predicted standard deviation over
    100 such sets, 1.06 with the sandwich); clean data keep the scalar form exactly."""
    space = ParameterSpace.build(irb6600.chain)
    rng = np.random.default_rng(11)
    data = pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     noise=(5e-5, 2.5e-4), rng=rng)
    data = replace(data, sigmas_from_file=True)
    options = IdentifyOptions(model="thesis", solver=SolverSettings(loss="huber"))
    clean = identify(irb6600.chain, data, options)
    positions = data.positions.copy()
    positions[[2, 7, 11, 19, 23, 28], 0, :] += rng.choice([-2e-3, 2e-3], (6, 3))
    fit = identify(irb6600.chain, replace(data, positions=positions), options)
    # the scalar form: (J^T J)^-1 (the clean fit's, at nearly the same estimate) times the
    # Gaussian ratio
    widened = fit.std_error[list(fit.free)] / clean.std_error[list(clean.free)]
    assert np.median(widened) > 1.15 and widened.min() > 0.97, np.round(widened, 3)
    assert clean.variance_factor == pytest.approx(robust_variance_ratio(options.solver))


def test_a_posteriori_sandwich_keeps_hubers_small_sample_correction():
    """Huber at f_scale 0.5, 8 coefficients on 40 rows, 8 of them 40 sigma off, a-posteriori:
    the spread of 400 scipy fits over the predicted variance has median 1.04 over the
    coefficients (within 0.85-1.2: a 400-sample variance is +-7 %), each within 0.75-1.35;
    without Huber's K^2 over the rows kept, 1.64."""
    rng = np.random.default_rng(4)
    n, p = 40, 8
    x = np.column_stack([np.ones(n), rng.uniform(-1, 1, (n, p - 1))])
    bad = np.zeros(n, dtype=bool)
    bad[rng.choice(n, 8, replace=False)] = True
    leverage = np.einsum("ij,jk,ik->i", x, np.linalg.inv(x.T @ x), x)
    seen = np.ones(n, dtype=bool)
    settings = SolverSettings(loss="huber", f_scale=0.5)
    estimates, predicted = [], []
    for _ in range(400):
        y = x @ np.arange(p, dtype=float) + rng.normal(size=n) \
            + bad * rng.choice([-40.0, 40.0], n)
        fit = scipy.optimize.least_squares(lambda b, y=y: x @ b - y, np.zeros(p),
                                           loss="huber", f_scale=0.5)
        resisted = resisted_rows(fit.fun, leverage, np.ones(n), seen)
        estimates.append(fit.x)
        predicted.append(np.diag(robust_covariance_scaled(x, fit.fun, resisted, seen,
                                                          settings, True)))
    ratio = np.var(estimates, axis=0, ddof=1) / np.mean(predicted, axis=0)
    assert 0.85 < np.median(ratio) < 1.2 and 0.75 < ratio.min() and ratio.max() < 1.35, ratio


def test_a_parameter_only_resisted_rows_see_keeps_a_finite_variance():
    """Huber's psi' is 0 past its corner: a parameter whose only row is resisted left A
    singular (numpy's LinAlgError); those rows then count as fitted in A, and the other
    parameter's variance is the scalar form's, E[psi^2] / E[psi']^2 / 5 for its 5 rows."""
    from calibkit.identification.robust_covariance import robust_covariance_scaled
    from calibkit.identification.solvers import SolverSettings, robust_gaussian_moments

    jacobian = np.array([[1.0, 0.0]] * 5 + [[0.0, 1.0]])
    residual = np.array([0.1, -0.2, 0.3, 0.0, 0.1, 50.0])
    resisted = np.array([False] * 5 + [True])
    settings = SolverSettings(loss="huber")
    covariance = robust_covariance_scaled(jacobian, residual, resisted, np.ones(6, bool),
                                          settings, False)
    assert np.all(np.isfinite(covariance)) and covariance[1, 1] > 0
    psi_square, slope = robust_gaussian_moments(settings)
    assert covariance[0, 0] == pytest.approx(psi_square / slope ** 2 / 5, rel=1e-12)
