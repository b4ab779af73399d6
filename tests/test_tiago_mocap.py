"""Real measurements: TIAGo motion capture (../shared/data/tiago_mocap), train on 2021-11-30,
validate on 2021-11-26, score = RMS of the BL point error norm (mm).

The registration-only (9 parameters) and joint-offset (14) results are checked against the
numbers a peer Pinocchio-based toolbox (FIGAROH) published for this split: 3.37 / 4.87 mm and
2.88 / 4.23 mm."""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from calibkit.cli import main

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
if not DATA.is_dir():
    if os.environ.get("CI"):
        raise RuntimeError(f"the shared TIAGo data are missing in CI: {DATA}")
    pytest.skip("shared TIAGo data not present", allow_module_level=True)

URDF = str(DATA / "tiago_48_schunk.urdf")
TRAIN = str(DATA / "qualisys_2021-11-30_static_postures.csv")
VALIDATE = str(DATA / "qualisys_2021-11-26_static_postures.csv")
COMMON = ["--robot", URDF, "--base", "base_link", "--tip", "wrist_ft_tool_link",
          "--length-unit", "m", "--sigma-pos", "0.3", "--no-report"]


def identify(tmp_path, *options):
    out = tmp_path / "_".join(o.strip("-") for o in options)
    assert main(["identify", *COMMON, "--measurements", TRAIN, "--validate", VALIDATE,
                 *options, "--out", str(out)]) == 0
    return json.loads((out / "summary.json").read_text())


def test_matches_the_peer_toolbox(tmp_path):
    summary = identify(tmp_path, "--markers", "1", "--model", "offsets")
    assert summary["n_parameters"] == 14
    assert summary["rms_per_marker_before"]["marker1"] == pytest.approx(4.87, abs=0.01)
    assert summary["rms_per_marker_after"]["marker1"] == pytest.approx(4.23, abs=0.01)
    assert summary["rms_per_marker_identification_after"]["marker1"] == pytest.approx(
        2.88, abs=0.01)


def test_press_selection_generalises_better_than_the_full_model(tmp_path):
    full = identify(tmp_path, "--markers", "1", "--model", "complete")
    press = identify(tmp_path, "--markers", "1", "--model", "complete",
                     "--parameter-selection", "press")
    assert full["n_parameters"] == 33  # 4R + 2P + 3: 7 x 4 + 2 + 3
    assert press["n_parameters"] < 31
    assert press["rms_per_marker_after"]["marker1"] < full["rms_per_marker_after"]["marker1"]
    assert press["rms_per_marker_after"]["marker1"] < 3.3


def test_four_markers(tmp_path):
    summary = identify(tmp_path, "--markers", "1,2,3,4", "--model", "thesis")
    assert set(summary["rms_per_marker_after"]) == {f"marker{k}" for k in range(1, 5)}
    assert summary["rms_per_marker_after"]["marker1"] < 4.0


def test_a_calibration_with_an_undetermined_compliance_is_used_as_written(tmp_path, capsys):
    """identify writes c8 = -3.8e5 +- 1.06e6 urad/Nm (undetermined, and said so): fk reads
    the record it wrote, predicted standard errors included (a bound on the standard
    errors by the bound on a compliance's value, 1e6 urad/Nm, had refused it)."""
    out = tmp_path / "cq"
    assert main(["identify", *COMMON[:-3], "--measurements", TRAIN, "--markers", "1",
                 "--model", "complete", "--compliance", "all", "--sigma-pos", "3",
                 "--variance-factor", "a-priori", "--no-report", "--out", str(out)]) == 0
    c8 = next(line.split(",") for line in (out / "parameters.csv").read_text().splitlines()
              if line.startswith("c8,"))
    assert float(c8[5]) > 1e6 and c8[6] == "I"  # its standard error past 1 rad/Nm
    capsys.readouterr()
    assert main(["fk", *COMMON[:-3], "--parameters", str(out / "parameters.csv"), "--joints",
                 VALIDATE, "--out", str(tmp_path / "fk.csv")]) == 0
    header = (tmp_path / "fk.csv").read_text().splitlines()[0]
    assert header.endswith(",predicted_std_mm,new_measurement_std_mm,x1_predicted,y1_predicted,"
                           "z1_predicted,predicted_std_mm_1,new_measurement_std_mm_1")
    # the tool frame's, then marker 1's


@pytest.mark.parametrize("edit, message", [
    (lambda h: h.replace("arm_3_joint,", ""), "missing joint column arm_3_joint; expected"),
    (lambda h: h.replace(",y2,", ",yy2,"), "marker 2 has x2 but no y2"),
    (lambda h: h.replace("arm_7_joint", "head_1_joint"),
     "missing joint column arm_7_joint; expected q1..q8 or the joint names torso_lift_joint, "
     "arm_1_joint, arm_2_joint, arm_3_joint, arm_4_joint, arm_5_joint, arm_6_joint, "
     "arm_7_joint (the file's head_1_joint: joint of the URDF on a side branch off the chain "
     "base_link -> wrist_ft_tool_link, read as data)"),
])
def test_bad_input(tmp_path, capsys, edit, message):
    lines = Path(TRAIN).read_text().splitlines()
    header = edit(lines[0])
    if header.count(",") != lines[0].count(","):  # a dropped column: drop its cells too
        dropped = lines[0].split(",").index("arm_3_joint")
        body = [",".join(c for k, c in enumerate(line.split(",")) if k != dropped)
                for line in lines[1:]]
    else:
        body = lines[1:]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join([header, *body]) + "\n")
    status = main(["identify", *COMMON, "--measurements", str(bad), "--out",
                   str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert status == 2 and message in err and err.count("\n") == 1


def test_side_branch_joint_columns_are_data_the_torso_above_a_base_is_not(tmp_path, capsys):
    """A joint-state dump holds every joint: the head's and the wheels' (side branches off the
    chain, which move neither the arm nor past its tip) are read as data, and the fit is the
    one without them, to the bit; so is the gripper's finger, past the tip (it was refused,
    and the documented command with it: review heldout.md), with a warning that a point
    measured on a link it moves needs that link as --tip; the torso's, above a base at the
    torso's link, moves the chain, and is refused."""
    lines = Path(TRAIN).read_text().splitlines()
    dump = tmp_path / "dump.csv"
    dump.write_text("\n".join([lines[0] + ",head_1_joint,head_2_joint,wheel_left_joint,"
                               "gripper_finger_joint"]
                              + [line + f",0.{k},-0.{k},{k},0.0{k % 5}" for k, line in
                                 enumerate(lines[1:], start=1)]) + "\n")
    summaries = []
    for name, measurements in (("plain", TRAIN), ("dump", str(dump))):
        out = tmp_path / name
        assert main(["identify", *COMMON, "--measurements", measurements, "--markers", "1",
                     "--model", "offsets", "--out", str(out)]) == 0
        summaries.append((out / "parameters.csv").read_text())
        err = capsys.readouterr().err
        past_tip = [line for line in err.splitlines() if "past the chain's last" in line]
        assert past_tip == ([] if name == "plain" else [
            f"warning: {dump}: gripper_finger_joint: joint of the URDF past the chain's last "
            "joint, beside or beyond the tip wrist_ft_tool_link (a gripper's?), read as data: "
            "it moves links beyond the chain, not its tip frame; if the measured points sit "
            "on such a link, give that link as --tip"]), err
    assert summaries[0] == summaries[1]
    torso_base = [("torso_lift_link" if c == "base_link" else c) for c in COMMON]
    status = main(["identify", *torso_base, "--measurements", TRAIN, "--markers", "1",
                   "--model", "offsets", "--out", str(tmp_path / "torso")])
    err = capsys.readouterr().err
    assert status == 2 and "'torso_lift_joint' is a joint of the URDF that is not on the " \
        "chain torso_lift_link -> wrist_ft_tool_link" in err and err.count("\n") == 1
    assert "above its base, where it moves the whole chain" in err


def test_view_without_meshes_falls_back_to_cylinders(tmp_path, capsys):
    run_dir = tmp_path / "fit"
    assert main(["identify", *COMMON, "--measurements", TRAIN, "--markers", "1", "--model",
                 "offsets", "--out", str(run_dir)]) == 0
    # the real TIAGo has errors beyond its joint zeros, which the offsets fit says
    assert "the offsets model leaves a training position RMS" in capsys.readouterr().err
    html = tmp_path / "scene.html"
    assert main(["view", "--robot", URDF, "--base", "base_link", "--tip", "wrist_ft_tool_link",
                 "--parameters", str(run_dir / "parameters.csv"), "--measurements", VALIDATE,
                 "--length-unit", "m", "--markers", "1", "--html", str(html)]) == 0
    err = capsys.readouterr().err
    assert err.startswith("warning: ") and "drawn as stick figures" in err
    assert "could not be found" in err and err.count("\n") == 1
    assert html.stat().st_size > 100_000


def test_the_torsos_constant_weight_is_not_an_unmodelled_load(tmp_path, capsys):
    """TIAGo's torso is a vertical prismatic joint: gravity loads it with the arm's weight
    alike at every pose, so c1 cannot be identified (N) and its deflection is in the torso's
    offset. fk with those parameters warned that the torso's load (the arm's weight) is not
    corrected; parameters.json records that load (the links above the torso times g, from the
    URDF's masses), and only a load beyond it at use is warned of."""
    import pinocchio as pin

    out = tmp_path / "fit"
    assert main(["identify", *COMMON, "--measurements", TRAIN, "--markers", "1", "--model",
                 "offsets", "--compliance", "all", "--out", str(out)]) == 0
    capsys.readouterr()
    record = json.loads((out / "parameters.json").read_text())["compliance"]["joints"]
    assert record[0]["status"] == "N" and record[0]["calibration_load_unit"] == "N"
    model = pin.buildModelFromUrdf(URDF)
    torso = model.getJointId("torso_lift_joint")
    above = [j for j in range(1, model.njoints) if torso in model.supports[j]]
    weight = 9.81 * sum(model.inertias[j].mass for j in above)
    low, high = record[0]["calibration_load_range"]
    assert abs(low) == pytest.approx(weight, rel=0.01) and high - low < 1e-6 * weight
    # and as calibkit 0.2.10 reads a constant load
    assert record[0]["absorbed_load"] == pytest.approx(low, rel=1e-9)
    for payload, warned in ((None, False), ("5", True)):
        options = [] if payload is None else ["--payload", payload]
        assert main(["fk", "--robot", URDF, "--base", "base_link", "--tip",
                     "wrist_ft_tool_link", "--parameters", str(out / "parameters.csv"),
                     "--joints", VALIDATE, "--length-unit", "m", *options,
                     "--out", str(tmp_path / "fk.csv")]) == 0
        err = capsys.readouterr().err
        assert ("c1 was not identified" in err) == warned, err


def test_the_postures_beyond_the_training_data_are_named(tmp_path):
    """The complete model names the two validation postures that its held-out protocol
    (tiago-mocap-heldout-protocol.md, section 5) calls "beyond anything in training", one
    with arm_3 at -3.14 and arm_7 at -1.58 rad, the other with arm_6 at -1.18 and arm_7 at
    +1.77 rad: there its predicted position is 4-6 times less certain than at any training
    posture, and it misses them by several times the other postures' RMS. The offsets
    model, 19 parameters fewer, names none."""
    import csv

    full = identify(tmp_path, "--markers", "1", "--model", "complete")
    found = full["extrapolation"]
    assert found["lines"] == [2, 6]
    with open(VALIDATE, newline="") as handle:
        rows = list(csv.DictReader(handle))
    named = [{k: round(float(rows[line - 2][k]), 2) for k in
              ("arm_3_joint", "arm_6_joint", "arm_7_joint")} for line in found["lines"]]
    assert named[0]["arm_3_joint"] == -3.14 and named[0]["arm_7_joint"] == -1.58
    assert named[1]["arm_6_joint"] == -1.18 and named[1]["arm_7_joint"] == 1.77
    assert min(found["predicted_std_mm"]) > 2 * found["identification_predicted_std_max_mm"]
    assert min(found["error_mm"]) > 3 * found["rms_position_without_mm"]
    assert any("extrapolates" in w for w in full["warnings"])
    offsets = identify(tmp_path, "--markers", "1", "--model", "offsets")
    assert offsets["extrapolation"]["lines"] == []


def test_the_torsos_identified_range_is_recorded_in_mm(tmp_path):
    """parameters.json records the prismatic torso's range over the training postures in
    mm (the file's joint column is in m here, as --length-unit m says), and reads it back in
    m."""
    import csv

    import numpy as np

    from calibkit.io.parameters_record import read_record

    identify(tmp_path, "--markers", "1", "--model", "offsets")
    folder = tmp_path / "markers_1_model_offsets"
    recorded = json.loads((folder / "parameters.json").read_text())["joints"]
    with open(TRAIN, newline="") as handle:
        torso = [float(row["torso_lift_joint"]) for row in csv.DictReader(handle)]
    assert recorded[0]["name"] == "torso_lift_joint" and recorded[0]["type"] == "prismatic"
    np.testing.assert_allclose(recorded[0]["identified_range"],
                               [1e3 * min(torso), 1e3 * max(torso)], rtol=1e-12)
    joint_range = read_record(folder / "parameters.csv").joint_range
    np.testing.assert_allclose([joint_range.lower[0], joint_range.upper[0]],
                               [min(torso), max(torso)], rtol=1e-12)


def test_fk_of_a_file_in_metres_read_as_mm_is_refused(tmp_path, capsys):
    """fk of the postures file (metres) without --length-unit m read the torso's 0.296 m as
    0.296 mm, inside its limits (from 0) and, with its margin, inside the identified
    range 14.9...350 mm: z came out 296 mm off, without a word. A prismatic joint a
    thousandth of its identified range in every row is an input error naming the option;
    with --length-unit m the same file goes through."""
    out = tmp_path / "cal"
    assert main(["identify", *COMMON, "--measurements", TRAIN, "--markers", "1", "--model",
                 "offsets", "--out", str(out)]) == 0
    capsys.readouterr()
    poses = tmp_path / "poses.csv"
    fk = ["fk", "--robot", URDF, "--base", "base_link", "--tip", "wrist_ft_tool_link",
          "--parameters", str(out / "parameters.csv"), "--joints", VALIDATE]
    assert main([*fk, "--out", str(poses)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {VALIDATE}: torso_lift_joint (prismatic) is ") and \
        "a thousandth of the" in err and "(check --length-unit; --ignore-joint-limits " \
        "accepts them as they are)?" in err \
        and err.count("\n") == 1 and not poses.exists()
    assert main([*fk, "--length-unit", "m", "--out", str(poses)]) == 0 and poses.exists()
    # one row, or the torso parked at one height (the normal arm job): still refused (review
    # r221d: a rule that let rows at one place through, for a track at its home, had let
    # these through too, 300 mm off in z); at one place inside the identified range as they
    # are, rows are a parked joint and pass
    lines = Path(VALIDATE).read_text().splitlines()
    torso = lines[0].split(",").index("torso_lift_joint")

    def torso_at(row: str, value: str) -> str:
        cells = row.split(",")
        cells[torso] = value
        return ",".join(cells)

    for name, rows in (("one_row.csv", lines[1:2]),
                       ("parked.csv", [torso_at(r, "0.29") for r in lines[1:9]]),
                       ("inside.csv", [torso_at(r, "120") for r in lines[1:9]])):
        path = tmp_path / name
        path.write_text("\n".join([lines[0], *rows]) + "\n")
        fk_joints = [*fk[:-1], str(path), "--out", str(tmp_path / f"fk_{name}")]
        refused = name != "inside.csv"
        assert main(fk_joints) == (2 if refused else 0), name
        err = capsys.readouterr().err
        assert ("torso_lift_joint (prismatic) is " in err) == refused, (name, err)


def pooled_split(folder: Path, count: int = 37, seed: int = 0) -> tuple[str, str]:
    """The review's pooled random split n{count}_s{seed} (/work/reviews/tiago_splits/
    make_splits.py, reviews/tiago2.md): both days' postures pooled, ``count`` drawn for
    training by numpy's default_rng(1000 count + seed), the rest held out; (train, test)."""
    import csv

    import numpy as np

    def rows(path: str) -> list[dict[str, str]]:
        with open(path, newline="") as handle:
            return list(csv.DictReader(handle))

    pool = rows(TRAIN) + rows(VALIDATE)
    columns = [c for c in pool[0] if c != "shipped_row"]
    order = np.random.default_rng(1000 * count + seed).permutation(len(pool))
    paths = []
    for name, part in (("train", sorted(order[:count])), ("test", sorted(order[count:]))):
        path = folder / f"n{count}_s{seed}_{name}.csv"
        with open(path, "w", newline="") as handle:
            writer = csv.DictWriter(handle, columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(pool[i] for i in part)
        paths.append(str(path))
    return paths[0], paths[1]


ONE_MARKER = [*COMMON, "--markers", "1", "--model", "complete"]


def alpha8_standard_error(train: str) -> float:
    """alpha8's standard error (rad) at the fit of ``train``, computed here: the fit's
    estimate from the workflow (which does not judge it), a central-difference Jacobian of
    the weighted residuals over the identified parameters there, and the a-posteriori
    covariance (J^T J)^-1 SSQ / (n - p)."""
    import numpy as np

    import calibkit as ck
    from calibkit.identification.problem import CalibrationProblem
    from calibkit.workflows.calibrate import calibrate

    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    data = ck.read_measurements(train, robot, length_unit="m", sigma_position_m=3e-4,
                                markers=[1])
    run = calibrate(robot, data, None, ck.IdentifyOptions(model="complete"), None)
    result, free = run.result, list(run.result.free)
    problem = CalibrationProblem(result.space, run.prepared.measurements)
    x = result.estimate
    jacobian = np.empty((problem.n_rows, len(free)))
    for k, index in enumerate(free):
        step = np.zeros_like(x)
        step[index] = 1e-6
        jacobian[:, k] = (problem.weighted(x + step)[0] - problem.weighted(x - step)[0]) / 2e-6
    residual = problem.weighted(x)[0]
    variance = residual @ residual / (problem.n_rows - len(free))
    covariance = np.linalg.inv(jacobian.T @ jacobian) * variance
    column = free.index(result.space.table.index("alpha8"))
    return float(np.sqrt(covariance[column, column]))


def test_a_fit_off_along_a_weak_direction_is_not_called_wrong_data(tmp_path, capsys):
    """reviews/tiago2.md finding 1: one marker on 37 real postures (split n37_s0), complete
    model: the fit ends at alpha8 = 2.096 rad (30 degrees off) at 2.2 of its standard
    errors, leaving 1.45 mm and no blunder. The error said the data were not of the robot
    and advised a robust loss (which made it worse: 6.47 mm held out); it says now that the
    poses barely determine alpha8, with its standard error, and the way out, which works."""
    train, test = pooled_split(tmp_path)
    out = str(tmp_path / "weak")
    assert main(["identify", *ONE_MARKER, "--measurements", train, "--validate", test,
                 "--out", out]) == 3
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "the fit ends at alpha8 = 2.09" in err
    assert "along a direction these poses barely determine" in err
    assert "correlation with d7" in err and "no blunder" in err
    assert "--parameter-selection press" in err and "add alpha8 to --fix" in err
    assert "not of tiago" not in err and "--loss" not in err and "robust" not in err
    printed = float(err.split("alpha8's standard error there is ")[1].split(" rad")[0])
    assert printed == pytest.approx(alpha8_standard_error(train), rel=5e-3)
    assert main(["identify", *ONE_MARKER, "--measurements", train, "--validate", test,
                 "--fix", "alpha8", "--out", out + "_fixed"]) == 0
    summary = json.loads((Path(out + "_fixed") / "summary.json").read_text())
    assert summary["n_parameters"] == 32  # the 33 of the complete model but alpha8
    # a tracker's 0.02 mm typed instead (the fit leaves 50 times it): the same fit, whose
    # standard errors scale with it (a-posteriori), and the same diagnosis (review r216)
    tracker_options = [a if a != "0.3" else "0.02" for a in ONE_MARKER]
    assert "0.02" in tracker_options
    assert main(["identify", *tracker_options, "--measurements", train,
                 "--validate", test, "--out", out + "_tracker"]) == 3
    tracker = capsys.readouterr().err.strip()
    assert "along a direction these poses barely determine" in tracker, tracker
    assert f"alpha8's standard error there is {printed:.3g} rad" in tracker


def test_blunders_that_send_a_weak_direction_off_are_still_called_blunders(tmp_path, capsys):
    """The same postures with four 30 mm blunders in x: alpha8 ends off at 1.1 standard
    errors, but the fit names the blunders, so the error keeps saying what it said (data
    not of the robot, or blunders, which a robust loss resists)."""
    import csv

    train, _ = pooled_split(tmp_path)
    with open(train, newline="") as handle:
        rows = list(csv.DictReader(handle))
    for row in (3, 10, 17, 25):
        rows[row]["x1"] = repr(float(rows[row]["x1"]) + 0.03)
    blundered = tmp_path / "blundered.csv"
    with open(blundered, "w", newline="") as handle:
        writer = csv.DictWriter(handle, list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    assert main(["identify", *ONE_MARKER, "--measurements", str(blundered),
                 "--out", str(tmp_path / "b")]) == 3
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "the fit ends at alpha8" in err
    assert "the measurements are not of tiago_48_schunk" in err
    assert "a robust --loss, soft_l1 or huber" in err and "barely determine" not in err


def test_press_grows_the_offsets_on_postures_too_few_for_the_complete_model(tmp_path):
    """10 postures give 30 equations: too few for the complete model's 33 parameters, which
    identify refuses, but PRESS grows the offsets model (14) from them; before, it fitted
    the complete model first and refused too. Each parameter it kept lowered the
    leave-one-posture-out error: the chosen model's PRESS is below the offsets model's on
    the same data, and it leaves equations to spare."""
    import calibkit as ck
    from calibkit.errors import NumericalError
    from calibkit.identification.identify import IdentifyOptions
    from calibkit.identification.stepwise import press

    lines = Path(TRAIN).read_text().splitlines()[:11]
    first = tmp_path / "first_10.csv"
    first.write_text("\n".join(lines) + "\n")
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    data = ck.read_measurements(first, robot, length_unit="m", sigma_position_m=3e-4,
                                markers=[1])
    with pytest.raises(NumericalError, match="10 poses give 30 equations for 33"):
        ck.identify(robot, data, IdentifyOptions(model="complete"), warn=False)
    chosen = ck.identify(robot, data, IdentifyOptions(model="complete"),
                         parameter_selection="press", warn=False)
    offsets = ck.identify(robot, data, IdentifyOptions(model="offsets"), warn=False)
    assert len(offsets.result.free) == 14 < len(chosen.result.free) < 30
    assert press(chosen.result, chosen.identification_data) < \
        0.99 * press(offsets.result, offsets.identification_data)
    # 5 postures, 15 equations: the offsets model's 14 leave one, a 15th would leave none
    five = tmp_path / "first_5.csv"
    five.write_text("\n".join(lines[:6]) + "\n")
    data = ck.read_measurements(five, robot, length_unit="m", sigma_position_m=3e-4,
                                markers=[1])
    chosen = ck.identify(robot, data, IdentifyOptions(model="complete"),
                         parameter_selection="press", warn=False)
    assert len(chosen.result.free) == 14
