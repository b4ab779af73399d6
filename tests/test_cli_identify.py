"""``calibkit identify`` and ``calibkit identifiability`` end to end."""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

from calibkit.cli import main
from calibkit.identification.problem import ParameterSpace
from calibkit.io.measurements_csv import format_measurements
from calibkit.io.parameters_csv import read_parameters
from calibkit.model.parametric import ParametricModel
from calibkit.model.urdf_chain import UrdfChain
from tests.helpers import pose_data, random_joints, table_5_1_robot

# Table 4.1, transcribed: link -> statuses of a, d, alpha, theta, beta
TABLE_4_1 = {
    "0": "- N - N -", "1": "I I I I -", "2": "I I I I -", "3": "I - I I I",
    "4": "I I I I -", "5": "I I I I -", "6": "I I I I -", "L": "I N I N -",
}


def run(args, capsys):
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture(scope="module")
def data_files(tmp_path_factory, irb6600):
    folder = tmp_path_factory.mktemp("identify")
    space = ParameterSpace.build(irb6600.chain)
    rng = np.random.default_rng(20)
    true_values = table_5_1_robot(space)
    train = pose_data(space, true_values, random_joints(irb6600.chain, 30, rng), rng=rng)
    test = pose_data(space, true_values, random_joints(irb6600.chain, 50, rng), rng=rng)
    (folder / "train.csv").write_text(format_measurements(train, irb6600.chain))
    (folder / "test.csv").write_text(format_measurements(test, irb6600.chain))
    return folder, true_values


def test_identifiability_reproduces_table_4_1(capsys):
    status, out, _ = run(["identifiability", "--robot", "irb6600"], capsys)
    assert status == 0
    rows = {line.split()[0]: " ".join(line.split()[1:]) for line in out.splitlines()
            if line.split() and line.split()[0] in TABLE_4_1}
    assert rows == TABLE_4_1
    assert "26 identifiable" in out


def test_identifiability_with_the_base_identified_is_what_identify_fits(capsys, tmp_path):
    """--identify-base: the table of the fit identify runs on data in a frame of their own
    (review r221: Table 4.1 assumes the robot's frame, identify then fits the six base
    parameters with fewer of link 1's): its I set is the one identify reports on the
    tracker-frame example, and the thesis table without the flag is not."""
    out_csv = tmp_path / "status.csv"
    status, out, _ = run(["identifiability", "--identify-base", "--out", out_csv], capsys)
    assert status == 0 and "base identified" in out
    with open(out_csv) as stream:
        table = {row["name"]: row["status"] for row in csv.DictReader(stream)}
    assert main(["identify", "--measurements", "examples/irb6600/measurements.csv",
                 "--no-report", "--out", str(tmp_path / "id")]) == 0
    capsys.readouterr()
    with open(tmp_path / "id" / "parameters.csv") as stream:
        fitted = {row["name"]: row["identifiable"] for row in csv.DictReader(stream)}
    assert {n for n, s in table.items() if s == "I"} == {n for n, s in fitted.items()
                                                        if s == "I"}
    assert {n for n in table if n.startswith("base_") and table[n] == "I"} == {
        f"base_{axis}" for axis in ("x", "y", "z", "rx", "ry", "rz")}
    assert run(["identifiability", "--out", out_csv], capsys)[0] == 0
    with open(out_csv) as stream:
        thesis = {row["name"]: row["status"] for row in csv.DictReader(stream)}
    assert thesis != table


def test_complete_model_has_rank_30(capsys, tmp_path):
    out_csv = tmp_path / "status.csv"
    status, out, _ = run(["identifiability", "--model", "complete", "--out", out_csv], capsys)
    assert status == 0 and "30 identifiable" in out
    with open(out_csv) as stream:
        statuses = [row["status"] for row in csv.DictReader(stream)]
    assert statuses.count("I") == 30


def test_identify_outputs(data_files, irb6600, capsys, tmp_path):
    folder, true_values = data_files
    out = tmp_path / "run"
    status, _, err = run(["identify", "--base-known", "--measurements", folder / "train.csv",
                          "--validate", folder / "test.csv", "--out", out], capsys)
    assert status == 0, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_parameters"] == 26 and summary["converged"]
    assert summary["n_poses_validation"] == 50
    assert summary["rms_after"]["position_mm"] < summary["rms_before"]["position_mm"] / 10
    assert len(summary["ssq_history"]) == summary["iterations"] + 1
    assert summary["inputs"]["measurements"]["sha256"]
    values = read_parameters(out / "parameters.csv", irb6600.chain.table)
    identified = ParametricModel(irb6600.chain, values)
    frames = summary["calibrated_urdf"]
    assert (frames["base_link"], frames["tip_link"]) == ("base_link", "L")
    urdf = UrdfChain(out / "calibrated.urdf", frames["measurement_frame"], frames["tool_frame"])
    for q in random_joints(irb6600.chain, 50, np.random.default_rng(1)):
        difference = identified.fk(q).actInv(urdf.fk(q))
        assert np.linalg.norm(difference.translation) < 1e-9
        assert np.linalg.norm(pin.log3(difference.rotation)) < 1e-9
    # the identified deviations are close to Table 5.1 (within 5 standard errors)
    with open(out / "parameters.csv") as stream:
        rows = {r["name"]: r for r in csv.DictReader(stream)}
    for name in ("theta2", "a4", "d1"):
        k = irb6600.chain.table.index(name)
        scale = 1e6 if irb6600.chain.table[k].is_length else 1e3
        deviation_true = (true_values[k] - irb6600.chain.table.nominal()[k]) * scale
        assert abs(float(rows[name]["deviation"]) - deviation_true) < \
            5 * float(rows[name]["std_error"])
    assert rows["dL"]["identifiable"] == "N" and rows["base_x"]["identifiable"] == "-"


@pytest.mark.parametrize("edit, status_expected, message", [
    (lambda t: t.replace(t.splitlines()[3].split(",")[7], "nan", 1), 2, "expected a position"),
    (lambda t: t.replace(",0.25,0.25,0.25,", ",0.25,-0.25,0.25,", 1), 2,
     "column 'sy': a standard deviation must be between 1e-06 and 1e+06 mm, got -0.25"),
    # weights of 1e300 overflowed the information matrix (a traceback from numpy before)
    (lambda t: t.replace(",0.25,0.25,0.25,", ",0.25,1e-300,0.25,", 1), 2,
     "column 'sy': a standard deviation must be between 1e-06 and 1e+06 mm, got 1e-300"),
])
def test_bad_measurement_files(data_files, capsys, tmp_path, edit, status_expected, message):
    folder, _ = data_files
    text = (folder / "train.csv").read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text(edit(text))
    out = tmp_path / "run"
    status, _, err = run(["identify", "--measurements", bad, "--out", out], capsys)
    assert status == status_expected and message in err and "bad.csv" in err
    assert err.count("\n") == 1 and not out.exists()


def test_unknown_fixed_parameter_and_too_few_poses(data_files, capsys, tmp_path):
    folder, _ = data_files
    status, _, err = run(["identify", "--measurements", folder / "train.csv", "--fix",
                          "joint1", "--out", tmp_path / "a"], capsys)
    assert status == 2 and "error: --fix names an unknown parameter 'joint1'; " in err
    status, _, err = run(["identify", "--measurements", folder / "train.csv", "--set",
                          "joint1=2", "--out", tmp_path / "a"], capsys)
    assert status == 2 and "error: --set names an unknown parameter 'joint1'; " in err
    lines = (folder / "train.csv").read_text().splitlines()
    few = tmp_path / "few.csv"
    few.write_text("\n".join(lines[:4]) + "\n")
    status, _, err = run(["identify", "--measurements", few, "--out", tmp_path / "b"], capsys)
    assert status == 3 and "at least 5 poses" in err and not (tmp_path / "b").exists()


def test_input_is_not_modified(data_files, capsys, tmp_path):
    folder, _ = data_files
    before = (folder / "train.csv").read_bytes()
    run(["identify", "--measurements", folder / "train.csv", "--out", tmp_path / "c"], capsys)
    assert (folder / "train.csv").read_bytes() == before


def test_parameters_with_marker_offsets_feed_fk(irb6600, tmp_path, capsys):
    from calibkit.identification.problem import ParameterSpace
    from calibkit.io.parameters_csv import format_parameters

    space = ParameterSpace.build(irb6600.chain, (1, 2))
    values = table_5_1_robot(space)
    values[space.n_chain:] = [0.01, 0.02, 0.03, -0.01, 0.0, 0.05]
    (tmp_path / "p.csv").write_text(format_parameters(space.table, values))
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    status, _, err = run(["fk", "--parameters", tmp_path / "p.csv", "--joints",
                          tmp_path / "j.csv", "--out", tmp_path / "o.csv"], capsys)
    assert status == 0, err
    expected = ParametricModel(irb6600.chain, values[: space.n_chain]).fk(np.zeros(6))
    with open(tmp_path / "o.csv") as stream:
        row = next(csv.DictReader(stream))
    np.testing.assert_allclose([float(row[c]) for c in "xyz"], expected.translation * 1e3,
                               atol=1e-9)


def test_no_convergence_is_exit_3(data_files, capsys, tmp_path):
    folder, _ = data_files
    out = tmp_path / "run"
    status, _, err = run(["identify", "--base-known", "--measurements", folder / "train.csv",
                          "--solver", "gauss-newton", "--max-iter", "1", "--out", out], capsys)
    assert status == 3 and "no convergence after 1 iterations" in err
    assert err.count("\n") == 1 and not out.exists()


def test_identifiability_says_when_its_default_marker_is_on_the_last_axis(capsys):
    """The default marker, the tip frame's origin, is on joint 6's axis for a UR5 (tool0) or
    a TALOS wrist: the table then drops that link's parameters, which the user's markers,
    off the axis, identify; a warning says so. A marker off the axis gets none."""
    assert main(["identifiability", "--robot", "ur5", "--measure", "position",
                 "--model", "complete"]) == 0
    default = capsys.readouterr()
    assert "a6, d6, alpha6" in default.out.splitlines()[-1]
    assert default.err.startswith("warning: the default marker, the origin of the tip frame, "
                                  "is on joint 6's axis")
    assert main(["identifiability", "--robot", "ur5", "--measure", "position",
                 "--model", "complete", "--marker", "30,0,50"]) == 0
    off_axis = capsys.readouterr()
    assert off_axis.err == "" and "a6, alpha6" in off_axis.out


def test_a_set_arm_parameter_keeps_the_robots_nominal(data_files, irb6600, capsys, tmp_path):
    """--set a2=300 wrote 300 into parameters.csv's nominal column, and fk, ik, correct and
    simulate then refused the file as another robot's. The arm's links keep the robot's
    nominal (the deviation is from it); the set-up's (base_*) keep their start, as set."""
    folder, _ = data_files
    out = tmp_path / "set"
    status, _, err = run(["identify", "--measurements", folder / "train.csv", "--model",
                          "complete", "--base-known", "--set", "a2=300", "--set", "base_x=60",
                          "--no-report", "--out", out], capsys)
    assert status == 0, err
    rows = {r["name"]: r for r in csv.DictReader((out / "parameters.csv").open())}
    table = irb6600.chain.table
    assert float(rows["a2"]["nominal"]) == pytest.approx(1e3 * table[table.index("a2")].nominal)
    assert float(rows["a2"]["deviation"]) == pytest.approx(
        1e3 * (float(rows["a2"]["identified"]) - float(rows["a2"]["nominal"])), rel=1e-9)
    assert float(rows["base_x"]["nominal"]) == 60.0
    joints = tmp_path / "q.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    status, _, err = run(["fk", "--parameters", out / "parameters.csv", "--joints", joints,
                          "--out", tmp_path / "fk.csv"], capsys)
    assert status == 0, err
