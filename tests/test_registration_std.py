"""The registration's uncertainty in a calibration's predicted standard errors: the frame's
6x6 covariance from the rigid point fit, recorded in the registration JSON and in
parameters.json, and added as J Sigma J^T at the tool point by fk, ik, correct and the API."""

from __future__ import annotations

import csv
import json
import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.identification.problem import ParameterSpace
from calibkit.model.base_fold import BASE_NAMES, base_fixed_of, base_parameters, base_transform
from calibkit.registration import (
    TABLE_6_2_GUIDES_MM,
    fit_covariance,
    point_noise_m,
    point_variance_m2,
    register,
    rigid_fit,
)
from calibkit.workflows.prepare import transformed
from tests.helpers import table_5_1_robot

# robot_T_tracker of the tests: the tracker 3 m away, turned
FRAME = pin.SE3(pin.rpy.rpyToMatrix(0.01, -0.02, 2.5), np.array([3.0, 0.5, -0.8]))
GUIDES_M = {k: np.array(v) / 1000 for k, v in TABLE_6_2_GUIDES_MM.items()}
NOMINAL = np.array(list(GUIDES_M.values()))


def test_fit_covariance_is_the_spread_of_rigid_fits_over_guide_noise():
    """1000 draws of the four guides at 0.01 mm: each delta component's standard deviation
    has a sampling error of 1/sqrt(2 * 1000) = 2.2 %, so 10 % is 4.5 sigma; the mean squared
    error of a point 3 m from the guides (its J Sigma J^T, the cross terms of translation and
    rotation included) has one of sqrt(2/3)/sqrt(1000) = 2.6 % at most (3 dof per draw),
    so 12 %. A transposed J, a flipped cross term or a missing factor fails it."""
    rng = np.random.default_rng(11)
    noise = 1e-5
    far = np.array([2.0, 1.5, 1.6])
    deltas, far_errors = [], []
    for _ in range(1000):
        measured = np.array([FRAME.actInv(p) for p in NOMINAL]) \
            + rng.normal(0.0, noise, NOMINAL.shape)
        fitted = rigid_fit(measured, NOMINAL)
        error = fitted * FRAME.inverse()  # exp(delta): the fit's frame over the true one
        deltas.append(np.concatenate([error.translation, pin.log3(error.rotation)]))
        far_errors.append(error.act(far) - far)
    expected = fit_covariance(NOMINAL, noise)
    observed = np.cov(np.array(deltas).T)
    np.testing.assert_allclose(np.sqrt(np.diag(observed)), np.sqrt(np.diag(expected)),
                               rtol=0.10)
    # the correlations of translation and rotation (the guides 110 mm above the origin)
    scale = np.sqrt(np.outer(np.diag(expected), np.diag(expected)))
    np.testing.assert_allclose(observed / scale, expected / scale, atol=0.1)
    assert np.mean(np.sum(np.square(far_errors), axis=1)) == pytest.approx(
        float(point_variance_m2(expected, far)[0]), rel=0.12)
    # register's covariance: the fit's with the residuals' noise (a-posteriori, >= 5 um)
    measured_points = {k: FRAME.actInv(p) + rng.normal(0.0, noise, 3)
                       for k, p in GUIDES_M.items()}
    registration = register(measured_points, GUIDES_M)
    np.testing.assert_allclose(registration.covariance, fit_covariance(
        NOMINAL, point_noise_m(registration.residuals)), rtol=1e-12)


def _tracker_data(robot, joints, values, rng, sigma_position=1e-5, sigma_rotation=5e-5):
    """Measurements of the true robot (``values``) in the tracker frame of FRAME."""
    data = ck.simulate_measurements(robot, joints, values, sigma_position_m=sigma_position,
                                    sigma_rotation_rad=sigma_rotation, rng=rng)
    return transformed(data, FRAME.inverse())


def test_predicted_std_with_the_registration_is_the_spread_over_guide_and_measurement_noise():
    """Monte Carlo of the whole chain, base known through the registration (thesis model,
    IRB 6600 of Table 5.1): per draw, four guides at 0.01 mm and 30 poses at 0.01 mm /
    0.05 mrad; the calibrated tool point at 10 held-out joints against the true robot's, in
    the true robot frame. 150 draws: the RMS error over the held-out points has a sampling
    error of about 4 % (the registration's 6 dof per draw dominate: 1/sqrt(2 * 150 * 6 / 2));
    the thesis model absorbs a few percent of the registration error (its joint-1
    parameters: J Sigma J^T is then 3 % conservative, 400 draws gave 0.966, the complete
    model 1.010), so the ratio observed / predicted is to lie in [0.85, 1.12]. The
    calibration's own share alone is 7 times too small (0.0128 mm for 0.103 in the review)."""
    robot = ck.load_robot("irb6600")
    true = table_5_1_robot(ParameterSpace.build(robot.chain, ()))
    rng = np.random.default_rng(1)
    low, high = robot.chain.lower * 0.7, robot.chain.upper * 0.7
    joints, held_out = rng.uniform(low, high, (30, 6)), rng.uniform(low, high, (10, 6))
    truth = np.array([ck.ParametricModel(robot.chain, true).fk(q).translation
                      for q in held_out])
    squared, predicted, own = [], [], []
    for _ in range(150):
        guides = {k: FRAME.actInv(p) + rng.normal(0.0, 1e-5, 3) for k, p in GUIDES_M.items()}
        registration = register(guides, GUIDES_M)
        calibration = ck.identify(robot, _tracker_data(robot, joints, true, rng),
                                  registration=registration, warn=False)
        model = ck.ParametricModel(robot.chain, calibration.chain_values)
        points = np.array([model.fk(q).translation for q in held_out])
        squared.append(np.sum((points - truth) ** 2, axis=1))
        predicted.append(calibration.predicted_position_std(held_out) ** 2)
        own.append(ck.predicted_position_std(robot, held_out, calibration.chain_values, replace(
            calibration.parameter_covariance, registration=None)) ** 2)
    observed = np.sqrt(np.mean(squared))
    assert observed / np.sqrt(np.mean(predicted)) == pytest.approx(1.0, abs=0.15) \
        and 0.85 <= observed / np.sqrt(np.mean(predicted)) <= 1.12
    assert observed / np.sqrt(np.mean(own)) > 3.0
    # the API's prediction from the recorded covariance: the same combined value
    np.testing.assert_allclose(ck.predicted_position_std(
        robot, held_out, calibration.chain_values, calibration.parameter_covariance),
        calibration.predicted_position_std(held_out), rtol=0.02)


def _write_guides(path, rng, noise_mm=0.01):
    rows = {k: FRAME.actInv(p) * 1e3 + rng.normal(0, noise_mm, 3) for k, p in GUIDES_M.items()}
    path.write_text("point,x,y,z\n" + "".join(
        f"{k},{','.join(repr(float(v)) for v in xyz)}\n" for k, xyz in rows.items()))


def _fk_rows(path):
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def _registered_campaign(tmp_path, seed: int):
    """(robot, rng): 30 IRB 6600 poses of the Table 5.1 robot measured in the tracker frame
    (meas.csv) and the guides (guides.csv) in ``tmp_path``, registered by the command line
    (frame.json); ``rng`` as the draws left it."""
    robot = ck.load_robot("irb6600")
    true = table_5_1_robot(ParameterSpace.build(robot.chain, ()))
    rng = np.random.default_rng(seed)
    joints = rng.uniform(robot.chain.lower * 0.7, robot.chain.upper * 0.7, (30, 6))
    ck.write_measurements(tmp_path / "meas.csv", _tracker_data(robot, joints, true, rng),
                          robot)
    _write_guides(tmp_path / "guides.csv", rng)
    assert main(["register", "--guides", str(tmp_path / "guides.csv"),
                 "--out", str(tmp_path / "frame.json")]) == 0
    return robot, rng


def test_cli_register_identify_fk_adds_the_registration_share(tmp_path, capsys):
    """register, identify --registration, fk --parameters: predicted_std_mm squared is the
    calibration's own share squared plus trace(J Sigma J^T) at the row's tool point, Sigma
    the registration file's covariance; parameters.json records it under registration."""
    robot, rng = _registered_campaign(tmp_path, 3)
    low, high = robot.chain.lower * 0.7, robot.chain.upper * 0.7
    frame = json.loads((tmp_path / "frame.json").read_text())
    block = frame["robot_T_tracker_covariance"]
    assert block["units"] == ["mm", "mm", "mm", "mrad", "mrad", "mrad"]
    sigma = np.array(block["matrix"]) / 1e6  # mm^2, mm mrad, mrad^2 -> SI
    assert np.sqrt(np.max(np.linalg.eigvalsh(sigma[3:, 3:]))) == pytest.approx(
        frame["rotation_std_mrad"] / 1e3, rel=1e-9)
    assert main(["identify", "--robot", "irb6600", "--measurements",
                 str(tmp_path / "meas.csv"), "--registration", str(tmp_path / "frame.json"),
                 "--sigma-pos", "0.01", "--sigma-rot", "0.05", "--no-report",
                 "--out", str(tmp_path / "cal")]) == 0
    record = json.loads((tmp_path / "cal" / "parameters.json").read_text())
    np.testing.assert_allclose(record["registration"]["robot_T_tracker_covariance"]["matrix"],
                               block["matrix"], rtol=1e-12)
    held_out = rng.uniform(low, high, (6, 6))
    (tmp_path / "joints.csv").write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in q) + "\n" for q in held_out))
    capsys.readouterr()
    assert main(["fk", "--robot", "irb6600", "--parameters",
                 str(tmp_path / "cal" / "parameters.csv"), "--joints",
                 str(tmp_path / "joints.csv"), "--out", str(tmp_path / "fk.csv")]) == 0
    assert "registration" not in capsys.readouterr().err
    rows = _fk_rows(tmp_path / "fk.csv")
    std = np.array([float(r["predicted_std_mm"]) for r in rows]) / 1e3
    points = np.array([[float(r[a]) for a in "xyz"] for r in rows]) / 1e3
    parameters = tmp_path / "cal" / "parameters.csv"
    covariance = ck.read_covariance(parameters, robot)
    np.testing.assert_allclose(covariance.registration, sigma, rtol=1e-9)
    values = ck.read_parameters(parameters, robot)
    own = ck.predicted_position_std(robot, held_out, values,
                                    replace(covariance, registration=None))
    np.testing.assert_allclose(std ** 2 - own ** 2, point_variance_m2(sigma, points),
                               rtol=1e-4)
    assert np.all(std > 3 * own)


def test_an_old_registration_file_reads_and_the_record_says_the_share_is_left_out(
        tmp_path, capsys):
    """A registration JSON without robot_T_tracker_covariance (before 0.2.15) still reads
    (the frame; no covariance): identify records a registration of unknown covariance, and
    fk warns once that predicted_std_mm leaves it out; a parameters.json before 0.2.15
    (no registration key) with the base given says so too. A malformed covariance is an
    InputError naming the key."""
    robot, _ = _registered_campaign(tmp_path, 4)
    document = json.loads((tmp_path / "frame.json").read_text())
    bad = dict(document, robot_T_tracker_covariance={"units": ["mm"] * 6, "matrix": [[0]]})
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    with pytest.raises(ck.InputError, match="bad.json: robot_T_tracker_covariance should"):
        from calibkit.io.registration_json import read_registration_covariance
        read_registration_covariance(tmp_path / "bad.json")
    del document["robot_T_tracker_covariance"]
    (tmp_path / "frame.json").write_text(json.dumps(document))
    np.testing.assert_allclose(ck.read_registration(tmp_path / "frame.json").translation * 1e3,
                               document["robot_T_tracker"]["translation_mm"], atol=1e-9)
    assert read_registration_covariance(tmp_path / "frame.json") is None
    assert main(["identify", "--robot", "irb6600", "--measurements",
                 str(tmp_path / "meas.csv"), "--registration", str(tmp_path / "frame.json"),
                 "--sigma-pos", "0.01", "--sigma-rot", "0.05", "--no-report",
                 "--out", str(tmp_path / "cal")]) == 0
    record_path = tmp_path / "cal" / "parameters.json"
    record = json.loads(record_path.read_text())
    assert record["registration"] == {"robot_T_tracker_covariance": None}
    (tmp_path / "joints.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    arguments = ["fk", "--robot", "irb6600", "--parameters",
                 str(tmp_path / "cal" / "parameters.csv"), "--joints",
                 str(tmp_path / "joints.csv"), "--out", str(tmp_path / "fk.csv")]
    capsys.readouterr()
    assert main(arguments) == 0
    err = capsys.readouterr().err
    assert err.count("registration of unknown covariance") == 1, err
    without = float(_fk_rows(tmp_path / "fk.csv")[0]["predicted_std_mm"])
    del record["registration"]  # a parameters.json of 0.2.14
    record_path.write_text(json.dumps(record))
    assert main(arguments) == 0
    err = capsys.readouterr().err
    assert err.count("predates calibkit 0.2.15") == 1, err
    assert float(_fk_rows(tmp_path / "fk.csv")[0]["predicted_std_mm"]) == without
    with warnings.catch_warnings():
        warnings.simplefilter("error", ck.CalibkitWarning)
        record["registration"] = None  # no registration (base_known): nothing to say
        record_path.write_text(json.dumps(record))
        assert ck.read_covariance(tmp_path / "cal" / "parameters.csv", robot) is not None


def test_a_stated_point_noise_holds_where_the_residuals_are_smaller(tmp_path, capsys):
    """Four guides leave 6 degrees of freedom, whose noise estimate scatters: a reviewer's
    draw at 0.01 mm left residuals of 0.0066 mm, and the frame's standard errors were that
    much too small. ``sigma_m`` (``register --sigma-pos``) states the instrument's noise:
    the covariance takes it where the residuals' noise is smaller, and the residuals' where
    they are larger; the JSON records both."""
    measured = {k: FRAME.actInv(p) for k, p in GUIDES_M.items()}  # exact: residuals ~ 0
    plain = register(measured, GUIDES_M)
    assert plain.noise_m == pytest.approx(5e-6)  # the floor
    stated = register(measured, GUIDES_M, sigma_m=1e-5)
    assert stated.noise_m == 1e-5
    np.testing.assert_allclose(stated.covariance, fit_covariance(NOMINAL, 1e-5), rtol=1e-12)
    assert stated.rotation_std_rad == pytest.approx(2 * plain.rotation_std_rad, rel=1e-12)
    rng = np.random.default_rng(5)
    noisy = {k: p + rng.normal(0.0, 1e-4, 3) for k, p in measured.items()}  # 0.1 mm points
    with pytest.warns(ck.CalibkitWarning, match="misses its nominal position"):
        loud = register(noisy, GUIDES_M, sigma_m=1e-5)  # residuals past 0.1 mm
    assert loud.noise_m == point_noise_m(loud.residuals) > 1e-5  # the residuals rule
    with pytest.raises(ck.InvalidOption, match="`sigma_m`"):
        register(measured, GUIDES_M, sigma_m=-1.0)
    guides = tmp_path / "guides.csv"
    guides.write_text("point,x,y,z\n" + "".join(
        f"{k},{','.join(repr(float(1000 * v)) for v in p)}\n" for k, p in measured.items()))
    for sigma, expected in ((None, 0.005), ("0.01", 0.01)):
        out = tmp_path / f"frame_{sigma}.json"
        assert main(["register", "--guides", str(guides), *(["--sigma-pos", sigma] if sigma
                                                              else []), "--out", str(out)]) == 0
        document = json.loads(out.read_text())
        assert document["point_noise_mm"] == pytest.approx(expected, rel=1e-9)
        assert document["stated_sigma_mm"] == (None if sigma is None else 0.01)
        matrix = np.array(document["robot_T_tracker_covariance"]["matrix"])
        assert matrix[0, 0] == pytest.approx(
            1e6 * fit_covariance(NOMINAL, expected / 1000)[0, 0], rel=1e-9)


def test_a_registration_covariance_says_what_is_wrong_with_it(tmp_path):
    """A file that is not a registration JSON (a parameters.json, {}) was read as one without
    a covariance (None, the registration's share silently left out); a malformed block said
    one generic line whatever was wrong, and a variance of 1e300 mm^2 was taken (fk wrote
    predicted standard errors of 1e150 mm)."""
    from calibkit.io.registration_json import write_registration  # noqa: PLC0415

    measured = {k: FRAME.actInv(p) for k, p in GUIDES_M.items()}
    frame = tmp_path / "frame.json"
    write_registration(frame, register(measured, GUIDES_M, sigma_m=1e-5))
    assert ck.read_registration_covariance(frame).shape == (6, 6)
    other = tmp_path / "other.json"
    other.write_text("{}")
    with pytest.raises(ck.InputError, match="other.json: not a calibkit registration file"):
        ck.read_registration_covariance(other)
    document = json.loads(frame.read_text())
    matrix = np.array(document["robot_T_tracker_covariance"]["matrix"])
    for edit, fault in ((lambda m: m.__setitem__((0, 1), m[0, 1] + 1.0), "not symmetric"),
                        (lambda m: m.__setitem__((2, 2), -1.0), "a negative eigenvalue"),
                        (lambda m: m.__setitem__((1, 1), 1e300), r"a standard error of 1e\+150")):
        edited = matrix.copy()
        edit(edited)
        document["robot_T_tracker_covariance"]["matrix"] = edited.tolist()
        broken = tmp_path / "broken.json"
        broken.write_text(json.dumps(document))
        with pytest.raises(ck.InputError, match=fault):
            ck.read_registration_covariance(broken)


def test_load_registration_carries_the_files_covariance_as_the_command_line_does(tmp_path):
    """ck.load_registration(frame.json) is what --registration reads: the file's frame and
    covariance, so a calibration given it predicts the standard errors the command line's
    parameters.json holds (review r221b: ck.read_registration's plain frame left the
    registration's share out, 2.9 times too small, with no word)."""
    robot, _ = _registered_campaign(tmp_path, 5)
    path = tmp_path / "frame.json"
    loaded = ck.load_registration(path)
    assert isinstance(loaded, ck.Registration)
    np.testing.assert_array_equal(loaded.robot_T_tracker.homogeneous,
                                  ck.read_registration(path).homogeneous)
    block = json.loads(path.read_text())["robot_T_tracker_covariance"]
    np.testing.assert_allclose(loaded.covariance, np.array(block["matrix"]) / 1e6,
                               rtol=1e-12, atol=0.0)  # mm^2, mm mrad, mrad^2 -> SI
    data = ck.read_measurements(tmp_path / "meas.csv", robot, sigma_position_m=1e-5,
                                sigma_rotation_rad=5e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        with_file = ck.identify(robot, data, registration=loaded)
        plain = ck.identify(robot, data, registration=ck.read_registration(path))
    assert main(["identify", "--robot", "irb6600", "--measurements", str(tmp_path / "meas.csv"),
                 "--registration", str(path), "--sigma-pos", "0.01", "--sigma-rot", "0.05",
                 "--no-report", "--out", str(tmp_path / "id")]) == 0
    joints = np.zeros((1, 6)) + 0.3
    cli_parameters = tmp_path / "id" / "parameters.csv"
    cli_std = ck.predicted_position_std(robot, joints, ck.read_parameters(cli_parameters, robot),
                                        ck.read_covariance(cli_parameters, robot))
    np.testing.assert_allclose(with_file.predicted_position_std(joints), cli_std, rtol=1e-9)
    assert np.all(plain.predicted_position_std(joints) < 0.9 * cli_std)


def test_with_a_registration_the_base_std_errors_are_relative_to_the_registered_frame():
    """Review r224b L3: complete model, the guides redrawn per draw; base_* std_error is the
    fit's own uncertainty of the base in the frame the draw's registration defines (truth
    there: the true base moved by that draw's frame error exp(delta)), while the spread of
    base_* over draws also carries the registration's redraw, which the registration's
    covariance (parameters.json's registration block) and predicted_position_std hold.
    80 draws: a standard deviation over them has a sampling error of 1/sqrt(2 * 79) = 8 %
    (measured over 10 seeds: 0.89-1.16, sd 0.065), so each of the six bands [0.72, 1.32] is
    3.5 sigma or more (false failure < 0.3 % for the six); the ratio with the spread over
    draws (0.12-0.36 in the review, 0.07-0.38 here) is below 0.6 for the rotations. Held
    out (10 joints): the combined prediction against the true robot frame's error (0.91-1.15
    over 10 seeds, sd 0.07: the registration's few dof per draw dominate; band [0.78, 1.25]
    at 3 sigma, false failure about 0.3 %) and the own share against the registered frame's
    error (0.985-1.05, sd 0.02; band [0.88, 1.13] at 5 sigma)."""
    robot = ck.load_robot("irb6600")
    true = table_5_1_robot(ParameterSpace.build(robot.chain, ()))
    rng = np.random.default_rng(21)
    low, high = robot.chain.lower * 0.7, robot.chain.upper * 0.7
    joints, held_out = rng.uniform(low, high, (30, 6)), rng.uniform(low, high, (10, 6))
    model = ck.ParametricModel(robot.chain, true)
    truth = np.array([model.fk(q).translation for q in held_out])
    base = [robot.chain.table.index(n) for n in BASE_NAMES]
    fixed, true_base = base_fixed_of(robot.chain), base_transform(robot.chain, true)
    estimates, registered_truth, std_errors = [], [], []
    robot_errors, registered_errors, predicted, own = [], [], [], []
    for _ in range(80):
        guides = {k: FRAME.actInv(p) + rng.normal(0.0, 1e-5, 3) for k, p in GUIDES_M.items()}
        registration = register(guides, GUIDES_M)
        frame_error = registration.robot_T_tracker * FRAME.inverse()  # exp(delta)
        calibration = ck.identify(robot, _tracker_data(robot, joints, true, rng),
                                  ck.IdentifyOptions(model="complete"),
                                  registration=registration, warn=False)
        estimates.append(calibration.values[base])
        std_errors.append(calibration.std_error[base])
        registered_truth.append(base_parameters(fixed.actInv(frame_error * true_base)))
        points = np.array([ck.ParametricModel(robot.chain, calibration.chain_values).fk(
            q).translation for q in held_out])
        robot_errors.append(np.sum((points - truth) ** 2, axis=1))
        registered_errors.append(np.sum((points - truth @ frame_error.rotation.T
                                         - frame_error.translation) ** 2, axis=1))
        predicted.append(calibration.predicted_position_std(held_out) ** 2)
        own.append(ck.predicted_position_std(robot, held_out, calibration.chain_values, replace(
            calibration.parameter_covariance, registration=None)) ** 2)
    estimates, registered_truth = np.array(estimates), np.array(registered_truth)
    stated = np.sqrt(np.mean(np.square(std_errors), axis=0))
    relative = stated / np.std(estimates - registered_truth, axis=0, ddof=1)
    assert np.all((relative > 0.72) & (relative < 1.32)), relative
    over_draws = stated / np.std(estimates, axis=0, ddof=1)
    assert np.all(over_draws[3:] < 0.6), over_draws
    combined = np.sqrt(np.mean(predicted) / np.mean(robot_errors))
    alone = np.sqrt(np.mean(own) / np.mean(registered_errors))
    assert 0.78 < combined < 1.25 and 0.88 < alone < 1.13, (combined, alone)
