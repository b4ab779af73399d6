"""``calibkit calibrate`` on a measured file made by an independent code path."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.identification.accuracy import pose_errors
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import CalibrationProblem
from calibkit.measurements import read_measurements
from calibkit.selection.select import SelectionSettings
from calibkit.workflows.calibrate import calibrate
from tests.helpers import emitting
from tests.independent_irb6600 import ActualRobot, measured_file, random_joints

SIGMA_MM, SIGMA_RAD = 0.25, 1e-3  # N2


@pytest.fixture(scope="module")
def measured(tmp_path_factory):
    rng = np.random.default_rng(60)
    robot = ActualRobot(rng, base_mm_rad=np.array([2500.0, -800.0, -300.0, 0.02, -0.03, 2.4]),
                        tool_mm_rad=np.array([1.5, -2.0, 3.0, 0.004, -0.006, 0.003]))
    joints = random_joints(rng, 200)
    path = tmp_path_factory.mktemp("measured") / "measured.csv"
    path.write_text(measured_file(robot, joints, rng, SIGMA_MM, SIGMA_RAD))
    return path


def test_validation_error_is_what_the_cramer_rao_bound_predicts(irb6600, measured):
    data = read_measurements(str(measured), irb6600.chain)
    run = calibrate(irb6600, data, SelectionSettings(count=30),
                    IdentifyOptions(model="complete"), None)
    result = run.result
    assert len(result.free) == 30 and result.converged
    validation = run.prepared.measurements.subset(run.validation_rows)
    problem = CalibrationProblem(result.space, validation)
    _, jacobian = problem.residuals(result.estimate, jacobian=True)
    j = jacobian.reshape(len(validation), 6, -1)[:, :3, list(result.free)]
    # predicted squared position error: prediction variance + the validation noise
    prediction = np.einsum("nip,pq,niq->n", j, result.covariance, j)
    predicted_rms_mm = np.sqrt(np.mean(prediction) + 3 * (SIGMA_MM * 1e-3) ** 2) * 1e3
    position_error, _ = pose_errors(problem, result.estimate)
    actual_rms_mm = np.sqrt(np.mean(np.sum(position_error[:, 0] ** 2, axis=1))) * 1e3
    print(f"validation position RMS {actual_rms_mm:.4f} mm, CRB predicts {predicted_rms_mm:.4f}")
    assert actual_rms_mm <= 1.3 * predicted_rms_mm
    assert actual_rms_mm >= 0.7 * predicted_rms_mm  # and not suspiciously better


def test_calibrate_command_outputs(measured, tmp_path):
    out = tmp_path / "run"
    assert main(["calibrate", "--measurements", str(measured), "--select", "30",
                 "--model", "complete", "--out", str(out)]) == 0
    for name in ("parameters.csv", "parameters.json", "parameters.yaml", "summary.json",
                 "calibrated.urdf", "selected.csv", "validation.csv", "table65.csv",
                 "report.html"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_poses_identification"] == 30 and summary["n_poses_validation"] == 170
    assert summary["base_frame"] == "identified"
    assert len((out / "selected.csv").read_text().splitlines()) == 31
    assert len((out / "validation.csv").read_text().splitlines()) == 171
    table = (out / "table65.csv").read_text().splitlines()
    assert table[0] == "component,initial,after" and table[1].startswith("dPx (mm)")
    after = summary["rms_after"]["position_mm"]
    assert after < 0.1 * summary["rms_before"]["position_mm"]
    # the report's parameter table says what its columns are in, and they are: deviation in
    # um (mm rows) and mrad (rad rows), nominal and identified in the row's unit
    report = (out / "report.html").read_text()
    assert "<code>deviation</code> and <code>std_error</code> in um for lengths and mrad" \
        in report
    rows = {line.split(",")[0]: line.split(",")
            for line in (out / "parameters.csv").read_text().splitlines()}
    for name, unit in (("a3", "mm"), ("alpha3", "rad")):
        assert re.search(f"<tr><td>{name}</td><td>{unit}</td>", report)
        nominal, identified, deviation = (float(v) for v in rows[name][2:5])
        assert rows[name][1] == unit
        assert deviation == pytest.approx((identified - nominal) * 1e3, rel=1e-9)


def test_parameters_file_alone_reproduces_the_calibrated_urdf(irb6600, measured, tmp_path):
    """The guessed base is folded into base_x..base_rz: parameters.csv + the built-in chain
    give the same FK as calibrated.urdf."""
    from calibkit.io.parameters_csv import read_parameters
    from calibkit.model.parametric import ParametricModel
    from calibkit.model.urdf_chain import UrdfChain

    out = tmp_path / "run"
    assert main(["calibrate", "--measurements", str(measured), "--select", "30",
                 "--model", "complete", "--out", str(out)]) == 0
    model = ParametricModel(irb6600.chain, read_parameters(out / "parameters.csv",
                                                           irb6600.chain.table))
    frames = json.loads((out / "summary.json").read_text())["calibrated_urdf"]
    urdf = UrdfChain(out / "calibrated.urdf", frames["measurement_frame"], frames["tool_frame"])
    for q in random_joints(np.random.default_rng(1), 20):
        assert np.abs(model.fk(q).translation - urdf.fk(q).translation).max() < 1e-9


def test_select_leaving_no_validation_pose(measured, tmp_path, capsys):
    assert main(["calibrate", "--measurements", str(measured), "--select", "200",
                 "--out", str(tmp_path / "x")]) == 2
    assert "leaves no validation pose" in capsys.readouterr().err


def test_registration_expresses_the_data_in_the_robot_frame(irb6600, tmp_path):
    """Guides measured in the tracker frame give the frame; with --registration the base is
    known and only the model's own parameters are identified."""
    from scipy.spatial.transform import Rotation

    from calibkit.registration import TABLE_6_2_GUIDES_MM
    from tests.independent_irb6600 import homogeneous

    rng = np.random.default_rng(61)
    tracker_T_robot = homogeneous(Rotation.from_rotvec([0.01, -0.02, 1.1]).as_matrix(),
                                  [3000.0, 1200.0, -400.0])
    robot = ActualRobot(rng, base_mm_rad=None)
    robot.base = tracker_T_robot
    measured = tmp_path / "measured.csv"
    measured.write_text(measured_file(robot, random_joints(rng, 120), rng, SIGMA_MM, SIGMA_RAD))
    lines = ["point,x,y,z"]
    for name, p in TABLE_6_2_GUIDES_MM.items():
        tracker = tracker_T_robot @ np.array([*p, 1.0])
        lines.append(f"{name}," + ",".join(repr(float(v + rng.normal(0, 0.02)))
                                           for v in tracker[:3]))
    (tmp_path / "guides.csv").write_text("\n".join(lines) + "\n")
    assert main(["register", "--guides", str(tmp_path / "guides.csv"),
                 "--out", str(tmp_path / "frame.json")]) == 0
    out = tmp_path / "run"
    assert main(["calibrate", "--measurements", str(measured), "--select", "30",
                 "--registration", str(tmp_path / "frame.json"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["base_frame"] == "given" and summary["n_parameters"] == 26
    assert summary["inputs"]["registration"]["sha256"]
    assert summary["rms_after"]["position_mm"] < 0.1 * summary["rms_before"]["position_mm"]


def test_outputs_do_not_replace_inputs_in_the_out_folder(measured, tmp_path, capsys):
    out = tmp_path / "run"
    out.mkdir()
    inside = out / "validation.csv"  # the name calibrate gives its validation split
    inside.write_bytes(measured.read_bytes())
    assert main(["calibrate", "--measurements", str(inside), "--select", "30",
                 "--out", str(out)]) == 2
    assert "contains the input" in capsys.readouterr().err  # the folder is replaced whole
    assert inside.read_bytes() == measured.read_bytes()
    assert sorted(p.name for p in out.iterdir()) == ["validation.csv"]


def test_validation_on_repeats_of_selected_poses_is_named(tmp_path, capsys):
    """Each pose measured twice (new noise each time): the selection takes some of one
    pose's repeats and validation gets the others, whose errors are not independent of the
    fit. The rows are listed in summary.json and a warning says so; data without repeats
    gets neither."""
    rng = np.random.default_rng(61)
    robot = ActualRobot(rng)
    joints = random_joints(rng, 60)
    once = tmp_path / "once.csv"
    once.write_text(measured_file(robot, joints, rng, SIGMA_MM, SIGMA_RAD))
    twice = tmp_path / "twice.csv"
    lines = measured_file(robot, np.vstack([joints, joints]), rng, SIGMA_MM,
                          SIGMA_RAD).splitlines()
    twice.write_text("\n".join(lines) + "\n")
    capsys.readouterr()
    assert main(["calibrate", "--measurements", str(twice), "--select", "30", "--no-report",
                 "--out", str(tmp_path / "b")]) == 0
    err = capsys.readouterr().err
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    selected = set(summary["selection"]["rows"])
    repeated = summary["selection"]["validation_rows_repeating_selected_joints"]
    # independently: a validation row k repeats a selected row if k +- 60 was selected
    expected = sorted(k for k in range(120) if k not in selected
                      and (k + 60) % 120 in selected)
    assert repeated == expected and len(expected) > 0
    assert f"warning: {len(expected)} of the 90 validation poses repeat the joints" in err
    assert main(["calibrate", "--measurements", str(once), "--select", "30", "--no-report",
                 "--out", str(tmp_path / "a")]) == 0
    assert "repeat the joints" not in capsys.readouterr().err
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert "validation_rows_repeating_selected_joints" not in summary["selection"]
    # identify told to validate on its own file: every validation pose repeats (it said
    # nothing, and reported the training RMS as the validation RMS)
    assert main(["identify", "--measurements", str(once), "--validate", str(once),
                 "--no-report", "--out", str(tmp_path / "c")]) == 0
    assert "warning: 60 of the 60 validation poses repeat the joints of an identification " \
        "pose" in capsys.readouterr().err


def test_rows_pasted_twice_are_named_and_repeated_measurements_are_not(tmp_path, capsys):
    """Three rows of a file pasted again at its end count twice in the fit (standard errors
    optimistic): a warning names the copies' lines. A pose measured again (new noise) is a
    real measurement and is not named."""
    rng = np.random.default_rng(62)
    robot = ActualRobot(rng)
    joints = random_joints(rng, 40)
    lines = measured_file(robot, joints, rng, SIGMA_MM, SIGMA_RAD).splitlines()
    pasted = tmp_path / "pasted.csv"
    pasted.write_text("\n".join(lines + [lines[5], lines[1], lines[5]]) + "\n")
    again = tmp_path / "again.csv"
    again.write_text("\n".join(lines + measured_file(robot, joints[[5, 1]], rng, SIGMA_MM,
                                                    SIGMA_RAD).splitlines()[1:]) + "\n")
    capsys.readouterr()
    assert main(["identify", "--measurements", str(pasted), "--no-report",
                 "--out", str(tmp_path / "p")]) == 0
    # the lines are the file's, and the warning names it (it named no file)
    copied = [line for line in capsys.readouterr().err.splitlines() if "exactly" in line]
    assert len(copied) == 1 and copied[0].startswith(
        f"warning: {pasted}: 3 identification rows repeat an earlier row exactly, joints and "
        "measured values (lines 42, 43, 44): "), copied
    summary = json.loads((tmp_path / "p" / "summary.json").read_text())
    assert copied[0][len("warning: "):] in summary["warnings"]
    assert main(["identify", "--measurements", str(again), "--no-report",
                 "--out", str(tmp_path / "a")]) == 0
    assert "exactly" not in capsys.readouterr().err


def in_xyz_angles(lines: list[str]) -> str:
    """A measurement file's lines with gx, gy, gz rewritten as intrinsic X-Y-Z angles of the
    same rotations (not the Z-Y-X calibkit reads)."""
    from scipy.spatial.transform import Rotation  # noqa: PLC0415

    header = lines[0].split(",")
    g = [header.index(c) for c in ("gx", "gy", "gz")]
    rows = []
    for line in lines[1:]:
        cells = line.split(",")
        gx, gy, gz = (float(cells[k]) for k in g)
        matrix = Rotation.from_euler("ZYX", [gz, gy, gx]).as_matrix()
        for k, angle in zip(g, Rotation.from_matrix(matrix).as_euler("XYZ")):
            cells[k] = repr(float(angle))
        rows.append(",".join(cells))
    return "\n".join([lines[0], *rows]) + "\n"


def test_orientations_of_another_euler_convention_are_named(tmp_path, capsys):
    """gx, gy, gz written as intrinsic X-Y-Z angles of the same rotations (not Z-Y-X): the
    fit leaves hundreds of times the noise, and its warning said only "check the robot,
    frame, units and columns". The positions alone fit to the noise, so the warning now says
    the orientations disagree with them and names the convention, an input error (review
    r224 F3: it had been a warning, and a calibration was written); the right file has no
    such hint."""
    rng = np.random.default_rng(63)
    robot = ActualRobot(rng)
    text = measured_file(robot, random_joints(rng, 40), rng, 0.05, 2e-4)
    right = tmp_path / "right.csv"
    right.write_text(text)
    lines = text.splitlines()
    wrong = tmp_path / "xyz.csv"
    wrong.write_text(in_xyz_angles(lines))
    capsys.readouterr()
    assert main(["identify", "--measurements", str(wrong), "--model", "complete",
                 "--no-report", "--out", str(tmp_path / "w")]) == 2
    assert not (tmp_path / "w").exists()
    err = capsys.readouterr().err
    assert "xyz.csv: the positions alone fit to " in err and "the orientations disagree " \
        "with them; check that gx, gy, gz are Z-Y-X Euler angles, R = Rz(gz) Ry(gy) " \
        "Rx(gx)" in err
    alone = float(err.split("the positions alone fit to ")[1].split(" mm")[0])
    assert alone < 0.05 * np.sqrt(3) * 1.5  # the noise (0.05 mm a component)
    assert main(["identify", "--measurements", str(right), "--model", "complete",
                 "--no-report", "--out", str(tmp_path / "r")]) == 0
    assert "positions alone" not in capsys.readouterr().err
    # right angles, positions 2 mm off at random (40 times the noise): the positions alone
    # do not fit either, and there is no such hint
    header = lines[0].split(",")
    x = [header.index(c) for c in ("x", "y", "z")]
    cells = [line.split(",") for line in lines[1:]]
    for row in cells:
        for k in x:
            row[k] = repr(float(row[k]) + rng.normal(0.0, 2.0))
    shifted = tmp_path / "shifted.csv"
    shifted.write_text("\n".join([lines[0], *(",".join(c) for c in cells)]) + "\n")
    main(["identify", "--measurements", str(shifted), "--model", "complete", "--no-report",
          "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert "times the position RMS the stated sigmas predict" in err
    assert "positions alone" not in err


def test_a_registered_file_of_another_euler_convention_is_named(tmp_path, capsys):
    """The shipped IRB 6600 example (registered by its guides) with gx, gy, gz rewritten as
    X-Y-Z angles: the fit pulls the known base 56 mm away, refused as data in another frame
    (exit 2), which the orientation hint did not reach. The error now starts with it."""
    root = Path(__file__).resolve().parents[1] / "examples" / "irb6600"
    frame = tmp_path / "frame.json"
    assert main(["register", "--guides", str(root / "guides.csv"), "--out", str(frame)]) == 0
    lines = (root / "measurements.csv").read_text().splitlines()[:41]
    wrong = tmp_path / "xyz.csv"
    wrong.write_text(in_xyz_angles(lines))
    capsys.readouterr()
    assert main(["identify", "--measurements", str(wrong), "--registration", str(frame),
                 "--no-report", "--out", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {wrong}: the positions alone fit to ") and \
        "check that gx, gy, gz are Z-Y-X Euler angles" in err and \
        "the fit moves joint 1's frame" in err and err.count("\n") == 1
    assert not (tmp_path / "w").exists()


def test_a_blunder_among_the_held_out_poses_is_named():
    """A 2 mm blunder in one held-out pose made the validation RMS 5 times the noise, and
    nothing said why (the training outliers do not look at held-out poses). It is named by
    its line, with the RMS without it; over 35 clean data sets (5 with sigmas stated 3 times
    too small) nothing is flagged (the test is set for one false alarm in 10^6 sets)."""
    from dataclasses import replace

    import calibkit as ck

    robot = ck.load_robot("irb6600")
    flagged_clean = 0
    for seed in range(30):
        rng = np.random.default_rng(100 + seed)
        data = ck.simulate_measurements(robot, ck.candidate_poses(robot, 80, seed=seed).joints,
                                        rng=rng)
        # warn=False: a random split holds rows past the training ranges (identify names them)
        clean = ck.identify(robot, data.subset(range(40)), base_known=True,
                            validation=data.subset(range(40, 80)), warn=False)
        flagged_clean += len(clean.validation_outliers.lines)
        if seed < 5:  # sigmas stated 3 times too small: the fit's own residuals set the scale
            stated = replace(data, sigma_position=data.sigma_position / 3,
                             sigma_rotation=data.pose_sigma_rotation() / 3,
                             sigmas_from_file=True)
            understated = emitting(ck.identify, robot, stated.subset(range(40)), base_known=True,
                                      validation=stated.subset(range(40, 80)))
            flagged_clean += len(understated.validation_outliers.lines)
        if seed == 0:
            positions = data.positions.copy()
            positions[57, 0, 1] += 2e-3
            blundered = replace(data, positions=positions)
            fit = emitting(ck.identify, robot, blundered.subset(range(40)), base_known=True,
                              validation=blundered.subset(range(40, 80)))
            outliers = fit.validation_outliers
            assert outliers.lines == (blundered.line_numbers[57],)
            assert outliers.rms_mm == pytest.approx(fit.validation_rms()["position_mm"])
            assert outliers.rms_without_mm == pytest.approx(
                clean.validation_outliers.rms_mm, rel=0.05)
            assert "misses by far more than the fit's residuals" in outliers.warning
            assert fit.summary()["validation_outliers"]["lines"] == [blundered.line_numbers[57]]
            # a robust fit that resisted 3 training blunders (5 mm) still names it: the
            # scale is the one the loss left, not the plain sum of squares with them in it
            positions[[3, 11, 20], 0, 0] += 5e-3
            resisted = replace(data, positions=positions)
            robust = emitting(ck.identify, robot, resisted.subset(range(40)),
                              ck.IdentifyOptions(solver=ck.SolverSettings(loss="huber")),
                              base_known=True, validation=resisted.subset(range(40, 80)))
            assert robust.validation_outliers.lines == (blundered.line_numbers[57],)
    assert flagged_clean == 0
    # a fit with few redundant equations (6 poses, 26 parameters: 10) predicts held-out
    # poses poorly, as its covariance says: none of them is an outlier (all 40 had been,
    # against the training residual alone)
    rng = np.random.default_rng(99)
    data = ck.simulate_measurements(robot, ck.candidate_poses(robot, 46, seed=99).joints,
                                    rng=rng)
    few = emitting(ck.identify, robot, data.subset(range(6)), base_known=True,
                      validation=data.subset(range(6, 46)))
    assert few.result.equations - len(few.result.free) == 10
    assert few.validation_outliers.lines == ()
    # identified near one configuration (+-0.35 rad), validated over the workspace: the
    # estimate's own error grows far from the training poses (0.27 mm there), which the
    # test weighs (against the noise alone, 10 of the 40 held-out poses were "outliers")
    rng = np.random.default_rng(5)
    lower, upper = robot.chain.lower, robot.chain.upper
    joints = np.vstack([rng.uniform(-0.35, 0.35, (24, 6)),
                        rng.uniform(0.8 * lower, 0.8 * upper, (40, 6))])
    data = ck.simulate_measurements(robot, joints, rng=rng)
    near = emitting(ck.identify, robot, data.subset(range(24)), base_known=True,
                       validation=data.subset(range(24, 64)))
    assert near.validation_rms()["position_mm"] > 0.2 and near.validation_outliers.lines == ()


def test_held_out_poses_the_calibration_does_not_generalise_to_are_no_outliers():
    """Review r218 F2: a gear-ratio error (joint 2 reads 0.2 % short) the model cannot
    represent, absorbed over training poses with joint 2 within +-0.3 rad, leaves the
    held-out poses over the workspace millimetres off: more than half are flagged, and the
    warning said "outliers?" with a cherry-picked RMS "without them". Past a quarter it says
    the calibration does not generalise to them, with the RMS over all (checked against the
    held-out measurements minus the calibrated robot's FK), and summary.json has no RMS
    without them."""
    from dataclasses import replace

    import calibkit as ck
    from calibkit.identification.validation_outliers import ValidationOutliers

    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(1)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (80, 6))
    joints[:40, 1] = rng.uniform(-0.3, 0.3, 40)
    data = ck.simulate_measurements(robot, joints, rng=rng)
    reported = np.array(data.joints[:40])
    reported[:, 1] /= 1.002
    train, held = replace(data.subset(range(40)), joints=reported), data.subset(range(40, 80))
    fit = emitting(ck.identify, robot, train, base_known=True, validation=held)
    outliers = fit.validation_outliers
    reached = ck.forward_kinematics(robot, held.joints, fit.chain_values)
    error = np.array([p.translation for p in reached]) - held.positions[:, 0]
    rms_mm = 1e3 * np.sqrt(np.mean(np.sum(error ** 2, axis=1)))
    assert len(outliers.lines) > 40 / 4 and not outliers.generalises
    assert outliers.rms_mm == pytest.approx(rms_mm, rel=1e-9) and rms_mm > 1.0
    warning = next(w for w in fit.warnings if held.source in w and "held-out poses" in w)
    assert warning == outliers.warning
    assert warning.startswith(f"{held.source}: the calibration does not generalise to "
                              f"{len(outliers.lines)} of the 40 held-out poses (lines ")
    assert "the training data or the model are the likely problem" in warning
    assert warning.endswith(f"The validation RMS is {rms_mm:.4g} mm")
    assert "outliers?" not in warning and "without" not in warning
    summary = fit.summary()["validation_outliers"]
    assert summary["generalises"] is False and summary["rms_position_without_mm"] is None
    assert summary["outlier_share_max"] == 0.25
    # a quarter of the poses, or one of three, are still outliers; one more is not
    for flagged, poses, generalises in ((10, 40, True), (11, 40, False), (1, 3, True),
                                        (2, 3, False)):
        found = ValidationOutliers(tuple(range(2, 2 + flagged)), 1.0, 0.5, "v.csv", poses)
        assert found.generalises is generalises
        assert ("outliers?" in found.warning or "outlier?" in found.warning) is generalises


def test_the_f_quantile_is_scipy_stats(capsys):
    """The validation test's F quantile through the incomplete beta function is scipy.stats'
    (imported only here: it costs a command 0.2 s), down to the 1e-8 tails it is used at."""
    import scipy.stats

    from calibkit.identification.validation_outliers import f_quantile_above

    for probability, dfn, dfd in ((1e-8, 6, 94), (1e-6, 3, 12), (0.3, 2, 10), (1e-7, 9, 500)):
        assert f_quantile_above(probability, dfn, dfd) == pytest.approx(
            scipy.stats.f.isf(probability, dfn, dfd), rel=1e-8)


def test_a_probe_mounted_turned_and_offset_is_guessed_and_the_thesis_model_fits(
        irb6600, tmp_path, capsys):
    """A 6-DoF probe 180 mm off the flange and turned 1.3 rad, not in the robot's model:
    the thesis model has no tool rotation, and the fit turned theta6 by the mounting angle
    and refused the data (exit 3), while the complete model reported 179 mm before
    calibration. The measured frame is now guessed on the tip frame in closed form (checked
    against the probe's true mounting, within the robot's own errors), the tool parameters
    start there, the nominal robot with its set-up fitted is millimetres off, not 179; the
    thesis model fits, and since it keeps the guess, its complete-model check says to
    identify the tool (--model complete), which validates at the noise (0.087 mm)."""
    from scipy.spatial.transform import Rotation

    from calibkit.identification.initial_guess import initial_guess

    rng = np.random.default_rng(5)
    mounting = np.array([60.0, -90.0, 140.0, 1.1, -0.6, 0.4])  # mm, rotation vector (rad)
    robot = ActualRobot(rng, base_mm_rad=np.array([2500.0, -800.0, -300.0, 0.02, -0.03, 2.4]),
                        tool_mm_rad=mounting)
    paths = {}
    for name in ("measured", "validation"):
        paths[name] = tmp_path / f"{name}.csv"
        paths[name].write_text(measured_file(robot, random_joints(rng, 60), rng, 0.05,
                                             2.5e-4))
    data = read_measurements(str(paths["measured"]), irb6600.chain)
    guess = initial_guess(irb6600.chain, irb6600.chain.table.nominal(), data, False)
    assert guess.tip_T_tool is not None
    np.testing.assert_allclose(guess.tip_T_tool.translation * 1e3, mounting[:3], atol=5.0)
    true_rotation = Rotation.from_rotvec(mounting[3:]).as_matrix()
    assert np.linalg.norm(Rotation.from_matrix(true_rotation.T @ guess.tip_T_tool.rotation)
                          .as_rotvec()) < 0.01
    rms = {}
    for model in ("thesis", "complete"):
        out = tmp_path / model
        capsys.readouterr()
        assert main(["identify", "--measurements", str(paths["measured"]), "--validate",
                     str(paths["validation"]), "--model", model, "--no-report",
                     "--out", str(out)]) == 0
        advised = "identify with --model complete" in capsys.readouterr().err
        assert advised == (model == "thesis")
        summary = json.loads((out / "summary.json").read_text())
        assert summary["rms_before"]["position_mm"] < 10.0
        np.testing.assert_allclose(summary["tool_initial_guess"]["translation_mm"],
                                   guess.tip_T_tool.translation * 1e3)
        rms[model] = summary["rms_after"]["position_mm"]
        assert rms[model] < 0.1 * summary["rms_before"]["position_mm"]
    assert rms["complete"] < 1.2 * np.sqrt(3) * 0.05  # the noise's 0.087 mm


def test_a_tool_on_the_tip_frame_is_left_where_the_model_has_it(irb6600, measured):
    """The module's data: a tool 4 mm and 8 mrad off the tip frame, the robot's own errors'
    size: no tool is guessed (the fit starts from the model's, as before 0.2.9)."""
    from calibkit.identification.initial_guess import initial_guess

    data = read_measurements(str(measured), irb6600.chain)
    assert initial_guess(irb6600.chain, irb6600.chain.table.nominal(), data,
                         False).tip_T_tool is None
