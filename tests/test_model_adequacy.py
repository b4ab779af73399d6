"""The complete-model check of a fit (identification.adequacy): one Gauss-Newton step of the
complete model's columns from the fit predicts what the complete model itself reaches, and
its F test tells an error the fitted model cannot represent from noise."""

from __future__ import annotations

import json
import warnings

import numpy as np

import calibkit as ck
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from tests.helpers import emitting, table_5_1_robot


def orientation_rms_mrad(calibration) -> float:
    """The training RMS of the orientation error's norm (mrad) of a pose-data fit."""
    rms = calibration.summary()["rms_identification_after"]
    return float(np.sqrt(sum(rms[f"o{axis}_mrad"] ** 2 for axis in "xyz")))


def fits(tool_error: bool, seed: int, sigma_rotation_rad: float = 1e-4,
         tilt_only: bool = False):
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(seed)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    if tool_error:  # a tilt about y6 (no thesis parameter has it) and a shift along y6
        table = robot.chain.table
        true_values[table.index("tool_ry")] += 3e-3 if tilt_only else 2e-3
        if not tilt_only:
            true_values[table.index("tool_y")] += 1e-3
    data = ck.simulate_measurements(robot, joints, true_values, sigma_position_m=2e-5,
                                    sigma_rotation_rad=sigma_rotation_rad, rng=rng)
    thesis = emitting(ck.identify, robot, data, ck.IdentifyOptions(model="thesis"), base_known=True)
    complete = emitting(ck.identify, robot, data, ck.IdentifyOptions(model="complete"),
                        base_known=True)
    return thesis, complete


def test_an_error_outside_the_thesis_model_is_found_and_its_size_predicted():
    """A 2 mrad / 1 mm tool error the thesis model cannot represent: the check predicts the
    complete model's own training RMS (fitted separately) to 2 %, with a p-value of ~0,
    and warns; the complete model's own check is None."""
    thesis, complete = fits(tool_error=True, seed=3)
    check = thesis.complete_model_check
    reached = complete.result.model_error.training_position_rms_mm
    assert check.training_position_rms_mm > 3 * reached  # the thesis fit is far off (5x)
    assert abs(check.predicted_position_rms_mm - reached) < 0.02 * reached
    assert check.extra_parameters == len(complete.result.free) - len(thesis.result.free)
    reached_orientation = orientation_rms_mrad(complete)
    assert abs(check.predicted_orientation_rms_mrad - reached_orientation) < \
        0.02 * reached_orientation
    assert check.p_value < 1e-12 and check.material
    assert "identify with `model` complete" in check.warning
    # a robot millimetres from its nominal: no local minimum among the causes (review r223b)
    assert not check.far_from_nominal and "local minimum" not in check.warning
    from calibkit.cli.errors import render_text

    assert "identify with --model complete" in render_text(check.warning)
    summary = thesis.summary()["model_error"]["complete_model"]
    assert summary["warning"] == check.warning
    assert complete.complete_model_check is None


def test_no_error_outside_the_thesis_model_is_no_warning():
    """Table 5.1's deviations (all in the thesis model): the extra parameters remove only
    noise; the F statistic follows F(extra, dof), so p < 1e-4 has a probability of 1e-4 per
    seed (three seeds here), and the prediction still equals the complete model's RMS."""
    for seed in (4, 5, 6):
        thesis, complete = fits(tool_error=False, seed=seed)
        check = thesis.complete_model_check
        assert check.p_value > 1e-4 and check.warning is None
        reached = complete.result.model_error.training_position_rms_mm
        assert abs(check.predicted_position_rms_mm - reached) < 0.01 * reached


def test_noise_free_data_and_robust_fits_are_no_warning():
    """Noise-free data of a thesis robot fitted to round-off: the F test is significant
    (p ~ 1e-79 on a residual of 5e-13 mm) but a drop of 2e-13 mm is not material against the
    stated noise, so no warning. A robust loss is not at its columns' least-squares optimum:
    no check (the step would credit their re-fit to the complete model)."""
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(8)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    exact = ck.simulate_measurements(robot, joints, true_values)
    check = emitting(ck.identify, robot, exact, ck.IdentifyOptions(model="thesis"),
                        base_known=True).complete_model_check
    assert check.training_position_rms_mm < 1e-9 and not check.material
    assert check.warning is None
    noisy = ck.simulate_measurements(robot, joints, true_values, rng=rng)
    robust = ck.IdentifyOptions(model="thesis", solver=ck.SolverSettings(loss="soft_l1"))
    assert emitting(ck.identify, robot, noisy, robust, base_known=True).complete_model_check is None


def test_a_problem_too_large_for_its_jacobian_gets_the_same_check(monkeypatch):
    """3,400 poses (20,400 rows) are evaluated block by block; the check's numbers equal
    those of the whole-Jacobian evaluation of the same fit (the predicted RMS was the
    training RMS scaled by the whole residual's fraction, 25 % high)."""
    import dataclasses

    import calibkit.identification.adequacy as adequacy

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(9)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (3400, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    true_values[robot.chain.table.index("tool_ry")] += 2e-3
    data = ck.simulate_measurements(robot, joints, true_values, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    calibration = emitting(ck.identify, robot, data, ck.IdentifyOptions(model="thesis"),
                              base_known=True)
    reduced = calibration.complete_model_check
    monkeypatch.setattr(adequacy, "REDUCE_ABOVE_ROWS", 10**9)
    problem = CalibrationProblem(calibration.result.space, calibration.identification_data)
    whole = adequacy.complete_model_check(problem, calibration.result)
    for field in dataclasses.fields(whole):
        a, b = getattr(reduced, field.name), getattr(whole, field.name)
        if isinstance(a, np.ndarray):  # the stepped values
            np.testing.assert_allclose(a, b, rtol=1e-9, atol=1e-12)
            continue
        assert a == b if isinstance(a, str | int) else abs(a - b) <= 1e-9 * max(abs(b), 1e-12)


def test_a_fixed_parameter_stays_fixed_in_the_complete_model():
    """a2 1.5 mm off and kept at its nominal by `fixed`: the complete model with a2 fixed
    too cannot do better, and the check says so (it re-fitted a2 and warned of a drop from
    0.78 to 0.03 mm that no complete fit with a2 fixed reaches)."""
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(10)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    true_values[robot.chain.table.index("a2")] -= 1.5e-3
    data = ck.simulate_measurements(robot, joints, true_values, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    thesis = emitting(ck.identify, robot, data,
                      ck.IdentifyOptions(model="thesis", fixed=["a2"]), base_known=True)
    complete = emitting(ck.identify, robot, data,
                        ck.IdentifyOptions(model="complete", fixed=["a2"]), base_known=True)
    check = thesis.complete_model_check
    reached = complete.result.model_error.training_position_rms_mm
    assert check.training_position_rms_mm > 10 * 0.02 * np.sqrt(3)  # the fixed a2 shows
    assert abs(check.predicted_position_rms_mm - reached) < 0.01 * reached
    assert check.warning is None


def test_an_error_seen_in_the_orientations_alone_is_found():
    """A 3 mrad tool tilt measured with 1 mrad orientation noise: the complete model
    lowers the position RMS by less than 10 % but the orientation RMS by half (to what it
    reaches fitted separately), so the thesis fit warns (position alone said nothing)."""
    thesis, complete = fits(tool_error=True, seed=11, sigma_rotation_rad=1e-3,
                            tilt_only=True)
    check = thesis.complete_model_check
    assert check.predicted_position_rms_mm > 0.9 * check.training_position_rms_mm
    assert check.predicted_orientation_rms_mrad < 0.7 * check.training_orientation_rms_mrad
    reached = orientation_rms_mrad(complete)
    assert abs(check.predicted_orientation_rms_mrad - reached) < 0.02 * reached
    assert check.material and check.warning is not None


def test_an_offsets_fit_that_leaves_tens_of_times_the_noise_says_so():
    """The offsets model (joint zeros only) on a robot with Table 5.1's link errors left
    3 mm, 34 times the noise, with exit 0 and no word, though its check had found it; it
    warns now. On a robot whose errors are joint zeros alone it does not."""
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(8)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    space = ParameterSpace.build(robot.chain)
    linked = table_5_1_robot(space)
    zeros_only = space.table.nominal().copy()
    for name in ("theta1", "theta2", "theta3", "theta4", "theta5", "theta6"):
        zeros_only[space.table.index(name)] += 1e-3
    warned = {}
    for label, true_values in (("links", linked), ("zeros", zeros_only)):
        data = ck.simulate_measurements(robot, joints, true_values, sigma_position_m=2e-5,
                                        sigma_rotation_rad=1e-4, rng=rng)
        fit = emitting(ck.identify, robot, data, ck.IdentifyOptions(model="offsets"),
                       base_known=True)
        warned[label] = fit.complete_model_check.warning
    assert warned["links"].startswith("the offsets model leaves a training position RMS")
    assert warned["zeros"] is None


def test_a_fit_far_beyond_its_sigmas_warns_and_keeps_the_complete_models_hint(tmp_path,
                                                                              capsys):
    """The offsets model on Table 5.1's link errors (3 mm), measured with 0.02 mm noise.
    Sigmas stated as one value for every row (not a file's, so the standard errors take the
    fit's own scale): at 0.05 mm the fit is about 60 times them, which no noise does, and
    it warns (nothing did between 3 and 100 times without the file's sigmas); at 0.3 mm (10
    times) it does not. At the true 0.02 mm it is 160 times, the gross warning: the
    complete model's hint (it reaches the noise) is kept beside it (it was dropped), and the
    command line prints both and summary.json lists them."""
    from dataclasses import replace

    from calibkit.cli import main

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(8)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    linked = table_5_1_robot(ParameterSpace.build(robot.chain))
    data = ck.simulate_measurements(robot, joints, linked, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    offsets = ck.IdentifyOptions(model="offsets")
    found = {}
    for sigma in (2e-5, 5e-5, 3e-4):
        stated = replace(data, sigma_position=np.full_like(data.sigma_position, sigma),
                         sigmas_from_file=False)
        fit = emitting(ck.identify, robot, stated, offsets, base_known=True)
        found[sigma] = (fit.result.model_error.ratio, fit.warnings)
    stated = replace(data, sigma_position=np.full_like(data.sigma_position, 5e-5),
                     sigmas_from_file=False)
    with warnings.catch_warnings():  # warn=False: nothing emitted, the warnings still there
        warnings.simplefilter("error")
        quiet = ck.identify(robot, stated, offsets, base_known=True, warn=False)
    assert quiet.warnings == found[5e-5][1]
    # the same from a file's sigmas with the variance factor a-posteriori, which the
    # understated-sigmas warning (a-priori only) does not cover: it went unsaid
    in_file = replace(stated, sigmas_from_file=True)
    posterior = emitting(ck.identify, robot, in_file, ck.IdentifyOptions(
        model="offsets", variance_factor="a-posteriori"), base_known=True)
    assert any("what the sigmas predict" in w for w in posterior.warnings)
    ratio, warned = found[5e-5]
    assert 30 < ratio < 100
    assert any(w.startswith("the fit leaves a position RMS") and "what the sigmas predict"
               in w for w in warned)
    ratio, warned = found[3e-4]
    assert ratio < 30 and not any("what the sigmas predict" in w for w in warned)
    ratio, warned = found[2e-5]
    assert ratio > 100
    assert warned[0].startswith("the fit leaves") and "measurement noise predicts" in warned[0]
    assert any(w.startswith("the offsets model leaves") for w in warned)
    measured = tmp_path / "m.csv"
    ck.write_measurements(measured, data, robot, sigmas=False)
    assert main(["identify", "--measurements", str(measured), "--base-known", "--model",
                 "offsets", "--sigma-pos", "0.02", "--sigma-rot", "0.1", "--no-report",
                 "--out", str(tmp_path / "run")]) == 0
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert any(w.startswith("the offsets model leaves") for w in summary["warnings"])
    assert summary["warnings"][0].startswith("the fit leaves")
    printed = [line for line in capsys.readouterr().err.splitlines()
               if line.startswith("warning: ")]
    assert len(printed) == len(summary["warnings"])
    assert any("identify with --model complete" in line for line in printed)
