"""identify's rule for a fit that left an error its sigmas do not explain, without the
identification's imports (scipy.optimize): ``fk`` and ``correct`` judge a calibration's
record by it at use."""

from __future__ import annotations

# with sigmas no file stated, a training RMS this many times theirs is no noise, and more
# than a real robot's geometric floor at realistic sigmas (3-15 times): it is warned of
LARGE_MODEL_ERROR_RATIO = 30.0
# with the file's sigmas taken as they are (a-priori variance factor), a training RMS this
# many times what they predict makes the standard errors that many times too small
UNDERSTATED_SIGMA_RATIO = 3.0


def leaves_model_error(ratio: float, sigmas_stated: bool) -> bool:
    """identify's rule for a fit that leaves an error its sigmas do not explain (the
    conditions of ``stated_sigma_warning``, ``understated_sigmas_warning``,
    ``large_warning`` and ``gross_warning`` together): a training position RMS more than
    UNDERSTATED_SIGMA_RATIO times what stated sigmas predict, or LARGE_MODEL_ERROR_RATIO
    times what the default sigmas (which nobody stated) predict. What ``fk`` and
    ``correct`` warn of at use (``ParameterCovariance.model_error_ratio``)."""
    return ratio > (UNDERSTATED_SIGMA_RATIO if sigmas_stated else LARGE_MODEL_ERROR_RATIO)


# with sigmas taken as they are (a-priori), the stated sigmas are rejected by the residuals
# when the position rows' weighted chi-square exceeds its chance at the fit's degrees of
# freedom (the position rows' sum of 1 - h_ii) with a false-alarm probability below
# SIGMA_TEST_FALSE_ALARM, and the training RMS exceeds REJECTED_SIGMA_RATIO times what the
# sigmas predict (a real robot's small model errors are no news to a large data set's test):
# review r223, noise 5 times the stated sigma along a tracker's beam left 1.9-4.0 times the
# stated RMS (chi-square p below 1e-15 on 77 degrees of freedom), silent in 64 of 100 fits
# under the 3 times rule, with errors 2.7 times the standard errors
REJECTED_SIGMA_RATIO = 1.5
SIGMA_TEST_FALSE_ALARM = 1e-3


def chi_square_p_value(chi_square: float, dof: float) -> float:
    """The probability that a chi-square of ``dof`` (real, > 0) degrees of freedom reaches
    ``chi_square``: of the weighted position residuals, sum r_i^2 over their sum of 1 - h_ii.
    For pose data that is a sum of lambda_j z_j^2 with every lambda_j in [0, 1]: its
    variance is at most the chi-square's, so the p-value is conservative."""
    import scipy.special  # not at import: fk and correct import this module

    return float(scipy.special.chdtrc(dof, chi_square)) if dof > 0 else float("nan")


def sigmas_rejected(ratio: float, chi_square: float | None, dof: float | None) -> bool:
    """Whether the residuals reject the stated sigmas: ``ratio`` (training position RMS over
    what the sigmas predict) above REJECTED_SIGMA_RATIO and the chi-square's p-value
    (:func:`chi_square_p_value`) below SIGMA_TEST_FALSE_ALARM."""
    if chi_square is None or dof is None or not dof > 0 or not ratio > REJECTED_SIGMA_RATIO:
        return False
    return chi_square_p_value(chi_square, dof) < SIGMA_TEST_FALSE_ALARM


def p_text(p_value: float) -> str:
    """'= 3.2e-08', or '< 1e-15' below what double precision resolves."""
    return f"= {p_value:.2g}" if p_value >= 1e-15 else "< 1e-15"


def variance_ratio_p_value(ratio_squared: float, dof: float, other_dof: float) -> float:
    """The probability that noise of right relative sigmas leaves one kind of rows' mean
    square (over ``dof``, their sum of 1 - h_ii) at least ``ratio_squared`` times the other
    kind's (over ``other_dof``): F(dof, other_dof)'s upper tail (the two are quadratic forms
    of the fit's residual on disjoint rows, nearly independent)."""
    import scipy.special

    if not (dof > 0 and other_dof > 0):
        return float("nan")
    return float(scipy.special.fdtrc(dof, other_dof, ratio_squared))
