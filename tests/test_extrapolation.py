"""The calibrated model's predicted position uncertainty (J C J^T) and the held-out poses where
it extrapolates, against a Monte Carlo of the fit and the joint ranges of the data."""

from __future__ import annotations

import numpy as np
import pytest

import calibkit as ck
from calibkit.identification.extrapolation import (
    EXTRAPOLATION_FACTOR,
    JointRange,
    predicted_position_std_m,
)
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.model.joints import JointType
from tests.helpers import shared_data_missing, table_5_1_robot

SIGMAS = {"sigma_position_m": 2.5e-4, "sigma_rotation_rad": 1e-3}  # N2 (Table 5.2)


def middle_quarter_design(robot, identified: int, held_out: int):
    """``identified`` poses in the middle quarter of each joint's range, ``held_out`` poses
    over 90 % of the limits, the robot with Table 5.1's deviations, and the generator
    (seed 5) that drew them."""
    rng = np.random.default_rng(5)
    lower, upper = robot.chain.lower, robot.chain.upper
    middle = (lower + upper) / 2
    identification = rng.uniform(middle + 0.25 * (lower - middle),
                                 middle + 0.25 * (upper - middle), (identified, 6))
    far = rng.uniform(0.9 * lower, 0.9 * upper, (held_out, 6))
    return identification, far, table_5_1_robot(ParameterSpace.build(robot.chain)), rng


@pytest.fixture(scope="module")
def narrow_design(irb6600):
    """The IRB 6600 identified on 30 poses in the middle quarter of each joint's range, held
    out on 20 poses over 90 % of the limits."""
    return middle_quarter_design(irb6600, 30, 20)


def prediction_errors_m(calibration, data):
    """Per pose of the noise-free ``data``, the length of the calibrated model's position
    error (m): the true robot's position minus the prediction."""
    result = calibration.result
    residual, _ = CalibrationProblem(result.space, data).residuals(result.estimate)
    return np.linalg.norm(residual.reshape(len(data), 6)[:, :3], axis=1)


def test_predicted_std_is_the_spread_of_the_calibrated_positions(irb6600, narrow_design):
    """Over 100 noisy data sets, the RMS length of the calibrated model's position error at
    each held-out pose (most far outside the poses' ranges, up to 7 times the largest
    identification pose's) is the predicted standard error's RMS: the ratio of the two per
    pose is sqrt(chi-square(>= 100) / >= 100) / 1, outside [0.7, 1.4] with a probability
    below 1e-5 per pose."""
    identification, held_out, true, rng = narrow_design
    truth = ck.simulate_measurements(irb6600, held_out, true)
    options = ck.IdentifyOptions(model="thesis")
    squares, variances = [], []
    for _ in range(100):
        data = ck.simulate_measurements(irb6600, identification, true, rng=rng, **SIGMAS)
        calibration = ck.identify(irb6600, data, options, warn=False)
        squares.append(prediction_errors_m(calibration, truth) ** 2)
        variances.append(calibration.predicted_position_std(held_out) ** 2)
    ratio = np.sqrt(np.mean(squares, axis=0) / np.mean(variances, axis=0))
    assert np.all((ratio > 0.7) & (ratio < 1.4)), ratio
    spread = np.sqrt(np.mean(variances, axis=0))
    inside = np.sqrt(np.mean(calibration.predicted_position_std(identification) ** 2))
    assert spread.max() > 5 * inside  # the check covers extrapolation, not only the design


def test_predicted_std_of_marker_data_is_the_rms_over_the_markers(irb6600):
    """For three markers, the square of the pose's standard error is the mean over the
    markers of trace(J C J^T), each marker's J taken by finite differences of the calibrated
    model's marker positions (a second formulation of the Jacobian)."""
    rng = np.random.default_rng(8)
    joints = rng.uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper, (25, 6))
    markers = [[0.05, 0.0, 0.02], [0.0, 0.06, 0.03], [-0.04, -0.02, 0.05]]
    data = ck.simulate_measurements(irb6600, joints, kind="position", markers_m=markers,
                                    rng=rng, sigma_position_m=1e-4)
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(model="thesis"), warn=False)
    result = calibration.result
    probe = joints[:4] + 0.3
    design = ck.simulate_measurements(irb6600, probe, kind="position", markers_m=markers)
    problem = CalibrationProblem(result.space, design)
    free = np.asarray(result.free)

    def positions(values):
        return -problem.residuals(values)[0].reshape(len(probe), 3, 3)

    step = 1e-7
    columns = []
    for column in free:
        shift = np.zeros_like(result.estimate)
        shift[column] = step
        columns.append((positions(result.estimate + shift)
                        - positions(result.estimate - shift)) / (2 * step))
    jacobian = np.stack(columns, axis=-1)  # (poses, markers, 3, free)
    covariance = result.covariance
    expected = np.sqrt(np.einsum("nkrc,cd,nkrd->n", jacobian, covariance, jacobian) / 3)
    np.testing.assert_allclose(calibration.predicted_position_std(probe), expected, rtol=1e-5)
    np.testing.assert_allclose(
        predicted_position_std_m(problem, result.estimate, free, covariance), expected,
        rtol=1e-5)


def test_held_out_poses_far_from_the_data_are_named(irb6600, narrow_design):
    """Held out in the identification poses' own ranges, no pose is named; with 10 more over
    the whole workspace, the named poses are those whose standard error exceeds twice the
    largest at an identification pose (and their noise), all among the 10, each past the
    joint ranges it names (by more than the margin fk uses, and a whole number of turns); the
    calibrated model misses them by more than twice the others' RMS (2.6-7.2 times over seeds
    5-11)."""
    identification, held_out, true, rng = narrow_design
    data = ck.simulate_measurements(irb6600, identification, true, rng=rng, **SIGMAS)
    lower, upper = identification.min(axis=0), identification.max(axis=0)
    alike = rng.uniform(lower, upper, (20, 6))
    same_ranges = ck.identify(irb6600, data, validation=ck.simulate_measurements(
        irb6600, alike, true, rng=rng, **SIGMAS), warn=False)
    assert same_ranges.extrapolation is not None and same_ranges.extrapolation.lines == ()
    held_out = np.vstack([alike[:10], held_out[:10]])  # 10 alike, 10 over the workspace
    validation = ck.simulate_measurements(irb6600, held_out, true, rng=rng, **SIGMAS)
    calibration = ck.identify(irb6600, data, validation=validation, warn=False)
    found = calibration.extrapolation
    std = calibration.predicted_position_std(held_out)
    largest = calibration.predicted_position_std(identification).max()
    expected = np.flatnonzero((std > EXTRAPOLATION_FACTOR * largest)
                              & (std > np.sqrt(3 * calibration.result.variance_factor)
                                 * SIGMAS["sigma_position_m"]))
    assert 5 <= len(expected) and np.all(expected >= 10)
    assert found.lines == tuple(int(validation.line_numbers[i]) for i in expected)
    np.testing.assert_allclose(found.std_mm, std[expected] * 1e3)
    assert found.identification_std_max_mm == pytest.approx(largest * 1e3)
    errors = prediction_errors_m(calibration, ck.simulate_measurements(irb6600, held_out, true))
    kept = np.setdiff1d(np.arange(20), expected)
    assert np.sqrt(np.mean(errors[expected] ** 2)) > 2 * np.sqrt(np.mean(errors[kept] ** 2))
    assert found.rms_without_mm < found.rms_mm
    widen = np.maximum(0.05 * (upper - lower), 1e-3)  # the margin fk, ik and correct use
    for i, text in zip(expected, found.outside_range):
        turns = held_out[i] + 2 * np.pi * np.arange(-3, 4)[:, None]  # revolute: alike
        past = np.flatnonzero(~np.any((turns >= lower - widen) & (turns <= upper + widen),
                                      axis=0))
        assert [name.split(" = ")[0] for name in text.split("; ")] == \
            [irb6600.chain.joint_names[j] for j in past]
    assert found.warning in calibration.warnings
    assert f"lines {found.lines[0]}, {found.lines[1]}" in found.warning


def test_a_prismatic_joint_range_is_described_in_mm():
    ranges = JointRange.of(np.array([[0.1, -1.0], [0.3, 0.5]]))
    types = (JointType.PRISMATIC, JointType.REVOLUTE)
    assert ranges.outside(np.array([[0.2, 0.6], [0.05, -2.0], [0.2, 0.0]]), types) == \
        [[1], [0, 1], []]
    # a revolute joint a whole turn away places the arm alike: inside; a prismatic one is not
    turned = np.array([[0.2 + 2 * np.pi, 0.4 - 2 * np.pi], [0.2, 0.4 + 4 * np.pi]])
    assert ranges.outside(turned, types) == [[0], []]
    assert ranges.outside(turned, (JointType.REVOLUTE,) * 2) == [[], []]
    assert ranges.describe(0, 0.35, JointType.PRISMATIC, "torso") == \
        "torso = 350 mm, identified over 100...300"
    assert ranges.describe(1, 0.6, JointType.REVOLUTE, "q2") == \
        "q2 = 0.6 rad, identified over -1...0.5"


def test_an_uncertainty_below_the_noise_is_not_named(irb6600, tmp_path):
    """With 300 identification poses in the middle quarter of the ranges, most poses over the
    workspace are over twice as uncertain as any identification pose, but below the length
    of a measurement's noise (sqrt(3) x 0.25 mm): only those past that are named, also when
    the files state no sigmas and the fit finds the noise."""
    identification, held_out, true, rng = middle_quarter_design(irb6600, 300, 40)
    data, validation = (ck.simulate_measurements(irb6600, q, true, rng=rng, **SIGMAS)
                        for q in (identification, held_out))
    calibration = ck.identify(irb6600, data, validation=validation, warn=False)
    std = calibration.predicted_position_std(held_out)
    beyond = std > EXTRAPOLATION_FACTOR * calibration.predicted_position_std(
        identification).max()
    noisy = std > np.sqrt(3) * SIGMAS["sigma_position_m"]
    assert np.sum(beyond & ~noisy) >= 10 and np.sum(beyond & noisy) >= 1
    assert calibration.extrapolation.lines == tuple(
        int(validation.line_numbers[i]) for i in np.flatnonzero(beyond & noisy))
    # the same data in files without sigmas, read at 0.05 mm and 0.2 mrad (a fifth of each
    # true sigma): the fit's noise (a-posteriori, 5 times those) is the noise, and the same
    # poses are named
    unstated = []
    for name, measured in (("id.csv", data), ("val.csv", validation)):
        ck.write_measurements(tmp_path / name, measured, irb6600, sigmas=False)
        unstated.append(ck.read_measurements(tmp_path / name, irb6600,
                                             sigma_position_m=5e-5, sigma_rotation_rad=2e-4))
    refit = ck.identify(irb6600, unstated[0], validation=unstated[1], warn=False)
    assert refit.result.position_variance_factor == pytest.approx(25, rel=0.2)
    assert refit.extrapolation.lines == calibration.extrapolation.lines


@pytest.fixture(scope="module")
def narrow_calibration(irb6600, narrow_design, tmp_path_factory):
    """The narrow design's calibration, saved: (its folder, the calibration)."""
    identification, _, true, rng = narrow_design
    data = ck.simulate_measurements(irb6600, identification, true,
                                    rng=np.random.default_rng(2), **SIGMAS)
    calibration = ck.identify(irb6600, data, warn=False)
    folder = tmp_path_factory.mktemp("narrow")
    calibration.save(folder / "cal")
    return folder / "cal", calibration


def joints_file(path, rows):
    path.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in rows))
    return path


def test_the_identified_ranges_are_recorded_and_read_back(narrow_design, narrow_calibration):
    import json

    from calibkit.io.parameters_record import read_record

    folder, calibration = narrow_calibration
    identification = narrow_design[0]
    recorded = json.loads((folder / "parameters.json").read_text())["joints"]
    np.testing.assert_allclose([j["identified_range"] for j in recorded],
                               np.column_stack([identification.min(axis=0),
                                                identification.max(axis=0)]), rtol=1e-12)
    joint_range = read_record(folder / "parameters.csv").joint_range
    np.testing.assert_allclose(joint_range.lower, calibration.joint_range.lower, rtol=1e-12)
    np.testing.assert_allclose(joint_range.upper, calibration.joint_range.upper, rtol=1e-12)


def test_fk_ik_and_correct_name_the_rows_past_the_identified_ranges(
        irb6600, narrow_design, narrow_calibration, tmp_path, capsys):
    """A row inside the identification poses' ranges is not named; one with q2 past its
    range by more than RANGE_MARGIN_SHARE of the range's width is, by fk (its joints), ik and
    correct (the solved joints, seeded with the same rows), on its file line, with q2's value
    and range."""
    from calibkit.cli import main
    from calibkit.model.joint_range import RANGE_MARGIN_SHARE

    folder, calibration = narrow_calibration
    lower, upper = calibration.joint_range.lower, calibration.joint_range.upper
    inside = (lower + upper) / 2
    past = inside.copy()
    past[1] = upper[1] + 2 * RANGE_MARGIN_SHARE * (upper[1] - lower[1])
    barely = inside.copy()
    barely[1] = upper[1] + 0.5 * RANGE_MARGIN_SHARE * (upper[1] - lower[1])
    joints = joints_file(tmp_path / "j.csv", [inside, past, barely])
    parameters = str(folder / "parameters.csv")
    assert main(["fk", "--parameters", parameters, "--joints", str(joints), "--out",
                 str(tmp_path / "poses.csv")]) == 0
    expected = (f"1 of the 3 joint rows (on line 3) needs joints past the ranges the "
                f"calibration was identified over (first: q2 = {past[1]:.4g} rad, "
                f"identified over {lower[1]:.4g}...{upper[1]:.4g})")
    assert expected in capsys.readouterr().err
    poses = (tmp_path / "poses.csv").read_text().splitlines()
    targets = tmp_path / "targets.csv"
    targets.write_text("\n".join(",".join(line.split(",")[6:12]) for line in poses) + "\n")
    assert main(["ik", "--parameters", parameters, "--poses", str(targets), "--seed-joints",
                 str(joints), "--out", str(tmp_path / "ik.csv")]) == 0
    assert "1 of the 3 targets (on line 3) has a solution that needs joints past" in \
        capsys.readouterr().err
    # every branch: the other branches of each target leave the middle quarter of the ranges
    assert main(["ik", "--parameters", parameters, "--poses", str(targets), "--out",
                 str(tmp_path / "all.csv")]) == 0
    assert "3 of the 3 targets (on lines 2, 3, 4) have solutions that need joints past" in \
        capsys.readouterr().err
    assert main(["correct", "--parameters", parameters, "--targets", str(targets),
                 "--seed-joints", str(joints), "--out", str(tmp_path / "c.csv")]) == 0
    err = capsys.readouterr().err
    assert f"{targets}: 1 of the 3 targets (on line 3) needs joints past" in err
    assert main(["fk", "--parameters", parameters, "--joints",
                 str(joints_file(tmp_path / "in.csv", [inside, barely])), "--out",
                 str(tmp_path / "p2.csv")]) == 0
    assert "past the ranges" not in capsys.readouterr().err


def test_correct_in_python_warns_with_the_calibrations_range(irb6600, narrow_calibration):
    _, calibration = narrow_calibration
    lower, upper = calibration.joint_range.lower, calibration.joint_range.upper
    q = (lower + upper) / 2
    q[4] = lower[4] - 0.3 * (upper[4] - lower[4])
    target = calibration.model().fk(q)
    with pytest.warns(ck.CalibkitWarning, match=r"^1 of the 1 targets \(row, 0-based, 0\)"
                      r" needs joints past .* \(first: q5 = "):
        ck.correct(irb6600, calibration.chain_values, [target], seeds=q[None],
                   joint_range=calibration.joint_range)
    ck.correct(irb6600, calibration.chain_values, [target], seeds=q[None])  # no range: none


@pytest.mark.parametrize("recorded, shown", [("[1.0, 0.5]", "[1.0, 0.5]"),
                                             ('"wide"', "'wide'"), ("[0.1]", "[0.1]"),
                                             ("[true, 1.0]", "[True, 1.0]")])
def test_a_malformed_recorded_range_is_named(narrow_calibration, tmp_path, capsys, recorded,
                                             shown):
    import json
    import shutil

    from calibkit.cli import main

    folder, _ = narrow_calibration
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    document = json.loads((copy / "parameters.json").read_text())
    text = json.dumps(document).replace(
        json.dumps(document["joints"][1]["identified_range"]), recorded, 1)
    (copy / "parameters.json").write_text(text)
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "p.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and err.count("\n") == 1
    assert f"'identified_range' of joint 2 should be the range [low, high] of the " \
           f"identification poses (rad), got {shown}" in err
    assert not (tmp_path / "p.csv").exists()


def test_a_saved_calibrations_range_is_read_from_python(irb6600, narrow_calibration, tmp_path):
    folder, calibration = narrow_calibration
    joint_range = ck.read_joint_range(folder / "parameters.csv", irb6600)
    assert isinstance(joint_range, ck.JointRange)
    np.testing.assert_allclose(joint_range.upper, calibration.joint_range.upper, rtol=1e-12)
    lone = tmp_path / "parameters.csv"
    lone.write_bytes((folder / "parameters.csv").read_bytes())
    assert ck.read_joint_range(lone, irb6600) is None  # no parameters.json beside it
    with pytest.raises(ck.InvalidOption, match="joint_range"):
        ck.correct(irb6600, calibration.chain_values,
                   [calibration.model().fk(np.zeros(6))], joint_range=[0, 1])


def test_a_joint_held_still_is_not_past_its_range_at_its_own_values(tmp_path):
    """A joint that did not move while measured (a zero-width range; a prismatic one
    recorded in mm and read back in m, which may move it by a rounding) is past its range
    only beyond RANGE_MARGIN_FLOOR: the identification rows themselves are inside."""
    import json

    from calibkit.io.parameters_record import read_record
    from calibkit.model.joint_range import RANGE_MARGIN_FLOOR

    rows = np.array([[0.200000073, 0.1], [0.200000073, 0.4]])
    types = (JointType.PRISMATIC, JointType.REVOLUTE)
    entries = [{"name": n, "type": t.value, "identified_range": r} for n, t, r in
               zip(("torso", "arm"), types, JointRange.of(rows).record(types))]
    (tmp_path / "parameters.json").write_text(json.dumps({"joints": entries}))
    joint_range = read_record(tmp_path / "parameters.csv").joint_range
    assert joint_range.outside(rows, types) == [[], []]
    moved = rows + [[1.5 * RANGE_MARGIN_FLOOR, 0.0], [0.5 * RANGE_MARGIN_FLOOR, 0.0]]
    assert joint_range.outside(moved, types) == [[0], []]


@pytest.mark.parametrize("lower, upper", [([0.0, 0.0], [1.0]), ([0.0, np.nan], [1.0, 1.0]),
                                          ([1.0, 0.0], [0.0, 1.0]), ([], []),
                                          ("low", "high")])
def test_a_joint_range_that_is_not_one_is_refused(lower, upper):
    with pytest.raises(ck.InvalidOption, match="`joint_range` must be a JointRange of finite"):
        JointRange(lower, upper)


def test_the_kinematics_in_python_take_a_joint_range(irb6600, narrow_calibration):
    """forward_kinematics and inverse_kinematics warn as correct does; a range of another
    arm's joints is refused."""
    _, calibration = narrow_calibration
    ranges = calibration.joint_range
    q = (ranges.lower + ranges.upper) / 2
    q[2] = ranges.upper[2] + 0.2 * (ranges.upper[2] - ranges.lower[2])
    with pytest.warns(ck.CalibkitWarning, match=r"^1 of the 1 configurations .* q3 = "):
        [pose] = ck.forward_kinematics(irb6600, q, calibration.chain_values, joint_range=ranges)
    with pytest.warns(ck.CalibkitWarning, match=r"^1 of the 1 solutions .* q3 = "):
        ck.inverse_kinematics(irb6600, pose, calibration.chain_values, seed=q,
                              joint_range=ranges)
    with pytest.raises(ck.InvalidOption, match="the ranges of the robot's 6 joints, got 3"):
        ck.forward_kinematics(irb6600, q, joint_range=JointRange(ranges.lower[:3],
                                                                ranges.upper[:3]))


def test_joints_that_are_not_joint_objects_are_named(narrow_calibration, tmp_path, capsys):
    import json
    import shutil

    from calibkit.cli import main

    folder, _ = narrow_calibration
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    document = json.loads((copy / "parameters.json").read_text())
    document["joints"][0] = "q1"
    (copy / "parameters.json").write_text(json.dumps(document))
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "p.csv")]) == 2
    assert "'joints' should be a list of joint objects" in capsys.readouterr().err


def test_the_report_plots_each_held_out_error_against_its_standard_error(
        irb6600, narrow_design, tmp_path):
    """The report's figure is the plot of every held-out pose's error against its predicted
    standard error (each computed here on its own), the named poses marked, the threshold at
    twice the identification poses' largest."""
    from calibkit.visual import plots

    identification, held_out, true, rng = narrow_design
    data, validation = (ck.simulate_measurements(irb6600, q, true, rng=np.random.default_rng(4),
                                                 **SIGMAS) for q in (identification, held_out))
    calibration = ck.identify(irb6600, data, validation=validation, warn=False)
    std = calibration.predicted_position_std(held_out)
    errors = np.linalg.norm(CalibrationProblem(calibration.result.space, validation).residuals(
        calibration.result.estimate)[0].reshape(-1, 6)[:, :3], axis=1)
    largest = calibration.predicted_position_std(identification).max()
    named = np.isin(validation.line_numbers, calibration.extrapolation.lines)
    assert 0 < named.sum() < len(named)
    expected = plots.error_against_predicted_std(std * 1e3, errors * 1e3, 2 * largest * 1e3,
                                                 named)
    report = calibration.files({})["report.html"]
    title = "Held-out errors against the predicted standard errors"
    assert title in report and expected in report
    alone = ck.identify(irb6600, data, warn=False).files({})["report.html"]
    assert title not in alone  # no held-out poses, no figure


def test_a_noise_free_fit_names_no_pose(irb6600, narrow_design, tmp_path):
    """Noise-free files without sigmas: the fit's noise, and with it every standard error, is
    rounding (1e-13 mm); far held-out poses are over twice the identification poses' largest
    but no pose is named (MIN_STD_M, 1 um)."""
    from calibkit.identification.extrapolation import MIN_STD_M

    identification, held_out, true, _ = narrow_design
    read = []
    for name, q in (("id.csv", identification), ("val.csv", held_out)):
        ck.write_measurements(tmp_path / name, ck.simulate_measurements(irb6600, q, true),
                              irb6600, sigmas=False)
        read.append(ck.read_measurements(tmp_path / name, irb6600))
    calibration = ck.identify(irb6600, read[0], validation=read[1], warn=False)
    std = calibration.predicted_position_std(held_out)
    assert std.max() < MIN_STD_M
    assert np.any(std > 2 * calibration.predicted_position_std(identification).max())
    assert calibration.extrapolation.lines == ()


def test_one_named_pose_is_named_in_the_singular(irb6600, narrow_design):
    identification, held_out, true, rng = narrow_design
    data = ck.simulate_measurements(irb6600, identification, true, rng=np.random.default_rng(3),
                                    **SIGMAS)
    probe = ck.identify(irb6600, data, validation=ck.simulate_measurements(
        irb6600, held_out, true, rng=np.random.default_rng(3), **SIGMAS), warn=False)
    first = probe.extrapolation.lines[0] - 2  # the first named pose, alone
    calibration = ck.identify(irb6600, data, validation=ck.simulate_measurements(
        irb6600, held_out[first:first + 1], true, rng=np.random.default_rng(3), **SIGMAS),
        warn=False)
    warning = calibration.extrapolation.warning
    assert "the held-out pose on line 2 lies where" in warning
    assert warning.endswith("Identify on poses near it to use the calibration there")


def test_joint_range_edges(tmp_path, irb6600):
    with pytest.raises(ck.InvalidOption, match="`joints` must be configurations as rows"):
        JointRange.of(np.empty((0, 6)))
    ranges = JointRange.of(np.zeros((1, 6)))
    assert ranges == ranges and ranges != JointRange.of(np.zeros((1, 6)))  # by identity
    with pytest.raises(ck.InputError, match="file not found"):
        ck.read_joint_range(tmp_path / "parameterz.csv", irb6600)  # a typo: not None


def test_correct_names_a_prismatic_joint_in_the_targets_unit(tmp_path):
    """TIAGo's torso (prismatic) past a range in a targets file in metres: correct names
    it in m, as fk and ik do (the file's unit)."""
    from pathlib import Path

    data = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
    if shared_data_missing(data):
        pytest.skip("shared TIAGo data not present")
    robot = ck.load_robot(str(data / "tiago_48_schunk.urdf"), base="base_link",
                          tip="wrist_ft_tool_link")
    q = (robot.chain.lower + robot.chain.upper) / 2
    q[0] = 0.2  # m
    pose = ck.forward_kinematics(robot, q)[0]
    import pinocchio as pin

    cells = [*pose.translation, *pin.rpy.matrixToRpy(pose.rotation)]  # m; gx, gy, gz (Z-Y-X)
    (tmp_path / "t.csv").write_text("x,y,z,gx,gy,gz\n" + ",".join(repr(float(v))
                                                                 for v in cells) + "\n")
    targets = ck.read_targets(str(tmp_path / "t.csv"), robot, length_unit="m")
    lower, upper = q - 0.3, q + 0.3
    lower[0], upper[0] = 0.1, 0.101
    with pytest.warns(ck.CalibkitWarning, match=r"torso_lift_joint = 0\.2 m, identified over "
                                                 r"0\.1\.\.\.0\.101"):
        ck.correct(robot, robot.chain.table.nominal(), targets, seeds=q[None],
                   joint_range=JointRange(lower, upper))


ANOTHER_ROBOT_S_RANGE = (
    "`joint_range` must be the ranges of irb6600's joints q1, q2, q3, q4, q5, q6 (its "
    "calibration's), got one of the joints shoulder_pan_joint, shoulder_lift_joint, "
    "elbow_joint, wrist_1_joint, wrist_2_joint, wrist_3_joint")


def test_a_joint_range_of_another_robot_is_refused(irb6600, narrow_calibration):
    """A UR5 calibration's range (6 joints too) passed for the IRB 6600 switched the
    extrapolation warning off in silence (review r222): a calibration's range, made or read
    back, names its joints, and fk, ik and correct refuse one of other joints."""
    folder, calibration = narrow_calibration
    assert calibration.joint_range.joint_names == ("q1", "q2", "q3", "q4", "q5", "q6")
    assert ck.read_joint_range(folder / "parameters.csv", irb6600).joint_names == \
        irb6600.chain.joint_names
    ranges = calibration.joint_range
    ur5 = ck.load_robot("ur5").chain.joint_names
    other = JointRange(ranges.lower, ranges.upper, ur5)
    q = (ranges.lower + ranges.upper) / 2
    pose = calibration.model().fk(q)
    for call in (lambda: ck.forward_kinematics(irb6600, q, joint_range=other),
                 lambda: ck.inverse_kinematics(irb6600, pose, seed=q, joint_range=other),
                 lambda: ck.correct(irb6600, calibration.chain_values, [pose],
                                    joint_range=other)):
        with pytest.raises(ck.InvalidOption) as raised:
            call()
        assert str(raised.value) == ANOTHER_ROBOT_S_RANGE
    with pytest.raises(ck.InvalidOption, match="^`joint_names` must be None or the names of "
                                               "the 6 joints, one per range"):
        JointRange(ranges.lower, ranges.upper, ("q1", "q2"))


def test_a_joint_range_without_names_is_taken_as_before(irb6600, narrow_calibration):
    """A JointRange pickled before 0.2.22 (no joint_names in its state) reads back with None
    and still makes fk warn past it; so does one made without names."""
    import pickle

    _, calibration = narrow_calibration
    ranges = calibration.joint_range
    old = JointRange(ranges.lower, ranges.upper, ranges.joint_names)
    object.__delattr__(old, "joint_names")  # the state of a 0.2.21 JointRange
    assert "joint_names" not in vars(old)
    read = pickle.loads(pickle.dumps(old))
    assert read.joint_names is None
    np.testing.assert_array_equal(read.upper, ranges.upper)
    q = (ranges.lower + ranges.upper) / 2
    q[2] = ranges.upper[2] + 0.2 * (ranges.upper[2] - ranges.lower[2])
    for unnamed in (read, JointRange(ranges.lower, ranges.upper)):
        with pytest.warns(ck.CalibkitWarning, match=r"^1 of the 1 configurations .* q3 = "):
            ck.forward_kinematics(irb6600, q, calibration.chain_values, joint_range=unnamed)
