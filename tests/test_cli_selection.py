"""``calibkit candidates`` and ``calibkit select``: constraints hold, errors are clean."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.selection.candidates import SensorConstraint, segment_in_sight
from calibkit.selection.design import design_blocks
from calibkit.selection.select import candidate_set


def run(args, capsys):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def read_joints(path, n=6):
    with open(path) as stream:
        rows = list(csv.DictReader(stream))
    return np.array([[float(r[f"q{k}"]) for k in range(1, n + 1)] for r in rows]), rows


def test_candidates_respect_limits_and_inclination(irb6600, tmp_path, capsys):
    out = tmp_path / "c.csv"
    status, err = run(["candidates", "--count", 200, "--sensor", "3000,500,1200",
                       "--max-incline", 25, "--joint1-range", "-60,60", "--seed", 3,
                       "--out", out], capsys)
    assert status == 0, err
    q, _ = read_joints(out)
    assert len(q) == 200
    assert irb6600.chain.within_limits(q).all()
    assert np.all(np.abs(q[:, 0]) <= np.deg2rad(60) + 1e-12)
    positions, rotations = ParametricModel(irb6600.chain).fk_batch(q)
    to_sensor = np.array([3.0, 0.5, 1.2]) - positions
    cosine = np.einsum("ni,ni->n", rotations[:, :, 2], to_sensor) / np.linalg.norm(
        to_sensor, axis=1)
    assert np.all(np.degrees(np.arccos(np.clip(cosine, -1, 1))) <= 25 + 1e-9)
    settings = json.loads((tmp_path / "c.json").read_text())
    assert settings["seed"] == 3
    again = tmp_path / "again.csv"
    run(["candidates", "--count", 200, "--sensor", "3000,500,1200", "--max-incline", 25,
         "--joint1-range", "-60,60", "--seed", 3, "--out", again], capsys)
    assert again.read_bytes() == out.read_bytes()


def test_candidates_default_sensor_is_simulates_for_the_robot(tmp_path, capsys, ur5):
    """Without --sensor, candidates face the sensor simulate puts for the robot: for a UR5
    (reach about 0.93 m) 1.25 R in front and 0.5 R up, not the IRB 6600's 3.5 m, where
    most poses face away from a small arm's work space; the settings record it."""
    from calibkit.simulation.sensor import SENSOR_IN_REACHES, horizontal_reach_m

    out = tmp_path / "c.csv"
    status, err = run(["candidates", "--robot", "ur5", "--count", 50, "--max-incline", 20,
                       "--out", out], capsys)
    assert status == 0, err
    reach = horizontal_reach_m(ur5)
    assert 0.8 < reach < 1.0
    sensor = np.array(SENSOR_IN_REACHES) * reach
    q, _ = read_joints(out)
    positions, rotations = ParametricModel(ur5.chain).fk_batch(q)
    to_sensor = sensor - positions
    cosine = np.einsum("ni,ni->n", rotations[:, :, 2], to_sensor) / np.linalg.norm(
        to_sensor, axis=1)
    assert np.all(np.degrees(np.arccos(np.clip(cosine, -1, 1))) <= 20 + 1e-9)
    recorded = [float(v) for v in json.loads((tmp_path / "c.json").read_text())[
        "sensor_mm"].split(",")]
    np.testing.assert_allclose(recorded, sensor * 1e3, atol=0.06)


def test_candidate_path_keeps_line_of_sight(irb6600, tmp_path, capsys):
    out = tmp_path / "path.csv"
    bounds = "-180:180,-65:85,-180:70,-120:120,-120:120,-180:180"
    status, err = run(["candidates", "--count", 30, "--path", "--max-incline", 45,
                       "--joint1-range", "-60,60", f"--bounds={bounds}", "--out", out], capsys)
    assert status == 0, err
    q, _ = read_joints(out)
    model = ParametricModel(irb6600.chain)
    sensor = SensorConstraint(np.array([3.5, 0.0, 1.5]), np.deg2rad(45))
    for a, b in zip(q[:-1], q[1:]):  # check on a finer grid than the generator used
        assert segment_in_sight(model, sensor, a, b, steps=60)


def test_select_writes_rows_and_history(tmp_path, capsys):
    candidates = tmp_path / "c.csv"
    run(["candidates", "--count", 120, "--out", candidates], capsys)
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", 20, "--out", out],
                      capsys)
    assert status == 0, err
    report = json.loads((tmp_path / "sel.json").read_text())
    assert report["rows"] == sorted(report["rows"]) and len(report["rows"]) == 20
    assert report["history"][0]["step"] == "initial"
    assert set(report["index"]) == {"O1", "O2", "O3", "O4", "I"}
    _, all_rows = read_joints(candidates)
    _, selected = read_joints(out)
    assert selected == [all_rows[i] for i in report["rows"]]
    assert list(selected[0]) == ["q1", "q2", "q3", "q4", "q5", "q6", "incline_deg"]
    seconds = report["seconds"]
    parts = ("jacobian", "initial", "detmax", "swaps", "exchange", "restarts", "indices")
    assert set(seconds) == {*parts, "total"}
    assert seconds["jacobian"] > 0 and seconds["total"] >= sum(seconds[k] for k in parts)
    assert "total" in report["seconds_definition"]
    assert report["settings"]["method"] == "exchange"


def test_select_refuses_candidates_that_do_not_identify(tmp_path, capsys):
    """#16: 50 copies of one pose; identify would refuse any set of them, so select does,
    exit 3, naming the parameters, and writes nothing."""
    candidates = tmp_path / "c.csv"
    run(["candidates", "--count", 1, "--out", candidates], capsys)
    lines = candidates.read_text().splitlines()
    candidates.write_text("\n".join([lines[0]] + [lines[1]] * 50) + "\n")
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", 10, "--out", out],
                      capsys)
    assert status == 3 and err.count("\n") == 1 and not out.exists(), err
    assert "do not identify" in err and "theta" in err


def test_select_bound_certifies_i_and_o1(irb6600, tmp_path, capsys):
    """--bound: I of the I-selected set is above the certified bound; a random set of the
    same size, scored through the library's definition, is above it too. The same for O1
    below its certified upper bound."""
    from calibkit.selection.bound import set_logdet, set_value

    candidates = tmp_path / "c.csv"
    run(["candidates", "--count", 120, "--out", candidates], capsys)
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", 20, "--index", "I",
                       "--bound", "--out", out], capsys)
    assert status == 0, err
    report = json.loads((tmp_path / "sel.json").read_text())
    bound = report["design_bound"]
    assert bound["I_selected"] == report["index"]["I"]
    assert 0 < bound["I_lower_bound"] <= bound["I_selected"] <= 1.2 * bound["I_lower_bound"]
    space = ParameterSpace.build(irb6600.chain)
    q, _ = read_joints(candidates)
    design = design_blocks(space, candidate_set(q, MeasurementKind.POSE, 0.05e-3, 0.25e-3),
                           "thesis")
    assert set_value(design, report["rows"]) == pytest.approx(bound["I_selected"], rel=1e-9)
    random_rows = np.random.default_rng(3).choice(120, 20, replace=False)
    assert set_value(design, random_rows) > bound["I_lower_bound"]
    # O1: the selected set's log det, recomputed, is below the certified upper bound, and
    # so is every random set; O1 is the same monotone function of both
    assert set_logdet(design, report["rows"]) == pytest.approx(bound["logdet_selected"],
                                                               rel=1e-12)
    assert bound["O1_selected"] == pytest.approx(report["index"]["O1"], rel=1e-9)
    assert bound["logdet_selected"] <= bound["logdet_upper_bound"]
    assert bound["O1_ratio"] == pytest.approx(bound["O1_selected"] / bound["O1_upper_bound"])
    assert 0.9 < bound["O1_ratio"] <= 1
    assert set_logdet(design, random_rows) < bound["logdet_upper_bound"]
    assert "warnings" not in report  # within twice its bound: no word


@pytest.mark.parametrize("count, message", [(500, "more than the 120 candidates"),
                                            (3, "need at least 5 poses")])
def test_select_bad_counts(tmp_path, capsys, count, message):
    candidates = tmp_path / "c.csv"
    run(["candidates", "--count", 120, "--out", candidates], capsys)
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", count, "--out", out],
                      capsys)
    assert status == 2 and message in err and err.count("\n") == 1 and not out.exists()


def test_select_without_joint_columns(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    status, err = run(["select", "--candidates", bad, "--count", 5, "--out",
                       tmp_path / "s.csv"], capsys)
    assert status == 2 and "missing joint columns" in err and "bad.csv" in err


def test_select_for_reflectors(tmp_path, capsys):
    candidates = tmp_path / "c.csv"
    run(["candidates", "--count", 120, "--out", candidates], capsys)
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", 20, "--measure",
                       "position", "--model", "complete", "--marker", "60,0,30", "--marker",
                       "-40,50,20", "--marker", "0,-70,50", "--out", out], capsys)
    assert status == 0, err
    report = json.loads((tmp_path / "sel.json").read_text())
    assert len(report["parameters"]) == 24 + 9  # 4R + 2P + 3 per reflector
    assert sum(name.startswith("marker") for name in report["parameters"]) == 9


def test_bounds_of_a_prismatic_joint_are_in_mm(tmp_path, capsys):
    """TIAGo's torso (joint 1, prismatic, 0..350 mm): --bounds 0:10 and --joint1-range
    100,200 are millimetres (read as degrees before: q1 up to 174 mm, and "empty range" for
    100,200 in mixed units); the candidates' torso values lie inside them."""
    from calibkit.robots import example_robot_data

    urdf = example_robot_data.robots_directory() / "tiago_description" / "robots" / \
        "tiago_no_hand.urdf"
    robot = ["--robot", str(urdf), "--base", "base_link", "--tip", "arm_6_link"]
    for limits, (low, high) in ((["--bounds", "0:10," + ",".join(["-60:60"] * 6)], (0, 10)),
                                (["--joint1-range", "100,200"], (100, 200))):
        out = tmp_path / "c.csv"
        assert main(["candidates", *robot, "--count", "30", *limits, "--out", str(out)]) == 0
        torso = np.loadtxt(out, delimiter=",", skiprows=1)[:, 0]  # q1 in mm
        assert low <= torso.min() and torso.max() <= high and np.ptp(torso) > 0.5 * (high - low)
    assert main(["candidates", *robot, "--count", "30", "--joint1-range", "400,500", "--out",
                 str(tmp_path / "d.csv")]) == 2
    assert "--joint1-range 400,500 (mm) lies outside joint 1 (torso_lift_joint)'s limits " \
        "0,350 mm" in capsys.readouterr().err and not (tmp_path / "d.csv").exists()


def test_a_json_out_name_is_refused_before_any_work(tmp_path, capsys):
    """`select --out cand.json` wrote CSV into cand.json and the record as cand.json.json;
    candidates and select ask for a .csv name, and nothing is written."""
    for command in (["candidates", "--count", "5"], ["select", "--candidates",
                                                     str(tmp_path / "missing.csv"), "--count",
                                                     "3"]):
        assert main([*command, "--out", str(tmp_path / "cand.json")]) == 2
        err = capsys.readouterr().err
        assert "the joints are written as CSV" in err and "give a .csv name" in err, err
        assert not list(tmp_path.iterdir())


def test_the_commands_own_limit_options_reach_the_library(tmp_path, capsys):
    """`select --ignore-joint-limits` refused its candidates again in the library ("`joints`
    row 0 ... outside the joint's limits"), and `candidates --bounds` in degrees (a box wider
    than the limits, which narrows nothing) was taken for degrees given as radians."""
    assert main(["candidates", "--count", "40", "--bounds=-400:400,-60:60,-60:60,-300:300,"
                 "-100:100,-300:300", "--joint1-range=-400,400", "--out",
                 str(tmp_path / "c.csv")]) == 0, capsys.readouterr().err
    lines = (tmp_path / "c.csv").read_text().splitlines()
    cells = lines[1].split(",")
    cells[0] = "4.0"  # q1 past its limit (+-3.14)
    lines[1] = ",".join(cells)
    (tmp_path / "wide.csv").write_text("\n".join(lines) + "\n")
    assert main(["select", "--candidates", str(tmp_path / "wide.csv"), "--count", "30",
                 "--out", str(tmp_path / "s.csv")]) == 2
    assert "--ignore-joint-limits" in capsys.readouterr().err
    assert main(["select", "--candidates", str(tmp_path / "wide.csv"), "--count", "30",
                 "--ignore-joint-limits", "--out", str(tmp_path / "s.csv")]) == 0, \
        capsys.readouterr().err


# 12 candidates (review r223 item 8) where the exchange stops at a single-swap local optimum
TWELVE_CANDIDATES = (
    "q1,q2,q3,q4,q5,q6\n"
    "-2.34309875852,-0.463046001555,0.319164078521,0.774358946711,-1.53009897101,-0.756316487794\n"
    "-0.118462118153,-0.644641661879,0.0572443397218,-3.64105543227,-0.410060061188,0.189327005075\n"
    "-0.392289302577,0.361593948459,0.0700488268917,4.3002175676,-0.813542446344,1.6800293321\n"
    "1.10957532058,-0.331310596428,-2.82158184398,4.46225796292,-0.760009484091,-2.10376875411\n"
    "2.21507391823,0.357740082419,-0.976604661104,2.57557513772,-1.77055383847,2.34072008662\n"
    "-0.711134367998,-0.806950949439,-0.233655688822,4.06645102903,-1.10386329032,1.47128549742\n"
    "-1.14136083291,0.726705390226,0.00850118169463,-2.65104466723,1.24364421688,1.78300449901\n"
    "1.03370347083,0.911240351675,-1.14443152864,2.43824152862,1.42683668121,-4.49765572237\n"
    "1.977893351,-0.0928482017322,-0.943719025542,-3.33321815243,0.748049697077,-2.35266642649\n"
    "2.09874244761,-0.372182022711,-0.62121178188,-0.94571783559,0.425658756338,-3.43092936859\n"
    "-1.80793136331,0.738730713194,0.126541068028,0.631251595003,1.58743298487,-3.32760580915\n"
    "1.98429911128,-0.622850640555,0.959590526012,1.16577649776,0.40294238784,5.32189423202\n"
)


def test_select_bound_warns_of_a_gap_past_twice_and_suggests_restarts(irb6600, tmp_path, capsys):
    """12 candidates, 5 poses, --index I: the exchange stops at I = 87.68, where the best of
    all 792 sets (brute force through the library's definition) has 50.32 and the certified
    bound is 5.13; --bound says the set is 17.1 times from its bound (the JSON's numbers) and
    suggests --restarts, which finds the brute-force optimum. A gap below 2 (the 120
    candidates above) is not warned of."""
    import itertools

    from calibkit.selection.bound import set_value

    candidates = tmp_path / "c.csv"
    candidates.write_text("".join(TWELVE_CANDIDATES))
    out = tmp_path / "sel.csv"
    status, err = run(["select", "--candidates", candidates, "--count", 5, "--index", "I",
                       "--bound", "--out", out], capsys)
    assert status == 0, err
    report = json.loads((tmp_path / "sel.json").read_text())
    bound = report["design_bound"]
    gap = bound["I_selected"] / bound["I_lower_bound"]
    assert gap == pytest.approx(17.08, abs=0.01)
    warning = (f"--bound: the selected set's I = {bound['I_selected']:.4g} is {gap:.3g} times "
               f"from its certified lower bound {bound['I_lower_bound']:.4g}")
    assert report["warnings"][0].startswith(warning)
    assert report["warnings"][0].endswith("select again with --restarts 5 (random initial "
                                          "sets, the best kept) and compare")
    assert f"warning: {warning}" in err
    space = ParameterSpace.build(irb6600.chain)
    q, _ = read_joints(candidates)
    design = design_blocks(space, candidate_set(q, MeasurementKind.POSE, 0.05e-3, 0.25e-3),
                           "thesis")
    best = min(set_value(design, list(rows)) for rows in itertools.combinations(range(12), 5))
    assert best == pytest.approx(50.32, abs=0.01) and best < bound["I_selected"]
    status, err = run(["select", "--candidates", candidates, "--count", 5, "--index", "I",
                       "--restarts", 5, "--bound", "--out", out], capsys)
    again = json.loads((tmp_path / "sel.json").read_text())
    assert again["index"]["I"] == pytest.approx(best, rel=1e-9)
    assert "--restarts 10" in again["warnings"][0]  # the bound itself is loose here (9.8)
