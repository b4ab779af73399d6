"""``calibkit fk`` / ``calibkit ik`` end to end, and their bad-input errors."""

from __future__ import annotations

import csv
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from calibkit.cli import main
from calibkit.registration import TABLE_6_2_GUIDES_MM
from calibkit.robots import example_robot_data


def write(path, text):
    path.write_text(text)
    return path


def read_rows(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def run(args, capsys):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


@pytest.fixture
def joints_csv(tmp_path):
    rng = np.random.default_rng(0)
    q = rng.uniform(-1.0, 1.0, (5, 6))
    lines = ["q1,q2,q3,q4,q5,q6,label"] + [",".join(repr(float(v)) for v in row) + f",p{i}"
                                            for i, row in enumerate(q)]
    return write(tmp_path / "joints.csv", "\n".join(lines) + "\n"), q


def test_fk_then_ik_round_trip(tmp_path, joints_csv, capsys):
    path, q = joints_csv
    status, err = run(["fk", "--joints", path, "--out", tmp_path / "poses.csv"], capsys)
    assert status == 0, err
    poses = read_rows(tmp_path / "poses.csv")
    assert [r["label"] for r in poses] == [f"p{i}" for i in range(5)]
    status, err = run(["ik", "--poses", tmp_path / "poses.csv", "--seed-joints", path,
                       "--out", tmp_path / "ik.csv"], capsys)
    assert status == 0, err
    rows = read_rows(tmp_path / "ik.csv")
    assert [int(r["pose"]) for r in rows] == list(range(5))
    got = np.array([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])
    np.testing.assert_allclose(got, q, atol=1e-9)
    status, err = run(["ik", "--poses", tmp_path / "poses.csv", "--out", tmp_path / "all.csv"],
                      capsys)
    assert status == 0, err
    assert len(read_rows(tmp_path / "all.csv")) > 5


def test_home_pose_in_mm(tmp_path, capsys):
    path = write(tmp_path / "home.csv", "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    assert run(["fk", "--joints", path, "--out", tmp_path / "p.csv"], capsys)[0] == 0
    row = read_rows(tmp_path / "p.csv")[0]
    np.testing.assert_allclose([float(row[c]) for c in "xyz"], [1767.65, 0, 2055], atol=1e-9)


@pytest.mark.parametrize("content, message", [
    ("q1,q2,q3,q4,q5\n0,0,0,0,0\n", "missing joint column q6"),
    ("q1,q2,q3,q4,q5,q6,q7\n0,0,0,0,0,0,0\n", "extra joint column q7"),
    ("q1,q2,q3,q4,q5,q6\n0,0,nan,0,0,0\n",
     "line 2, column 'q3': expected a joint value (a finite decimal number), got 'nan'"),
    ("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n0,x,0,0,0,0\n", "line 3, column 'q2'"),
    ("q1,q2,q3,q4,q5,q6\n0,0,0\n", "line 2: 3 fields, expected 6"),
    ("", "empty file"),
])
def test_bad_joint_files(tmp_path, capsys, content, message):
    path = write(tmp_path / "bad.csv", content)
    out = tmp_path / "out.csv"
    status, err = run(["fk", "--joints", path, "--out", out], capsys)
    assert status == 2
    assert err.startswith("error: ") and err.count("\n") == 1
    assert message in err and "bad.csv" in err
    assert not out.exists()


def test_a_joint_of_the_urdf_named_like_a_joint_column_is_read_by_its_name(tmp_path, capsys):
    """A 7-joint arm q1..q7 whose gripper finger past the tip is the URDF's joint q8: its
    column had been refused as an extra joint column (8 > 7), though a finger's column is
    data under any other name. Now it is read as data, with the past-tip warning, and fk is
    yourdfpy's with the finger anywhere; a q9, no joint of the URDF, is still extra. With the
    base above q1, the chain's q2..q7 are read by name (q7 past the 6 joints' q1..q6)."""
    import yourdfpy

    from tests.helpers import six_axis_urdf

    finger = ('<link name="finger"/><joint name="q8" type="prismatic"><parent link="l7"/>'
              '<child link="finger"/><origin xyz="0 0.02 0.05"/><axis xyz="0 1 0"/>'
              '<limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>')
    axes = ("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0", "0 0 1")
    urdf = write(tmp_path / "arm7.urdf",
                 six_axis_urdf(axes, extra=finger).replace('joint name="j', 'joint name="q'))
    q = np.random.default_rng(3).uniform(-1.0, 1.0, (4, 7))
    model = yourdfpy.URDF.load(str(urdf), build_scene_graph=True, load_meshes=False)
    for base, first in (("base_link", 1), ("l1", 2)):
        names = [f"q{k}" for k in range(first, 8)]
        joints = write(tmp_path / f"{base}.csv", ",".join([*names, "q8"]) + "\n" + "".join(
            ",".join(repr(float(v)) for v in row[first - 1:]) + f",0.0{i}\n"
            for i, row in enumerate(q)))
        out = tmp_path / f"{base}_poses.csv"
        status, err = run(["fk", "--robot", urdf, "--base", base, "--tip", "tool", "--joints",
                           joints, "--out", out], capsys)
        assert status == 0, err
        assert err == (f"warning: {joints}: q8: joint of the URDF past the chain's last joint, "
                       "beside or beyond the tip tool (a gripper's?), read as data: it moves "
                       "links beyond the chain, not its tip frame; if the measured points sit "
                       "on such a link, give that link as --tip\n")
        rows = read_rows(out)
        assert [r["q8"] for r in rows] == [f"0.0{i}" for i in range(4)]
        expected = []
        for row in q:  # the finger at 0.02 m: it moves no tool frame
            model.update_cfg({f"q{k}": v for k, v in enumerate(row, start=1)} | {"q8": 0.02})
            expected.append(model.get_transform("tool", base)[:3, 3] * 1e3)
        got = np.array([[float(r[c]) for c in "xyz"] for r in rows])
        np.testing.assert_allclose(got, np.array(expected), atol=1e-9)
    extra = write(tmp_path / "extra.csv", "q1,q2,q3,q4,q5,q6,q7,q9\n0,0,0,0,0,0,0,0\n")
    status, err = run(["fk", "--robot", urdf, "--base", "base_link", "--tip", "tool",
                       "--joints", extra, "--out", tmp_path / "x.csv"], capsys)
    assert status == 2 and err == (f"error: {extra}: extra joint column q9: robot 'arm7' has "
                                   "7 joints (q1..q7)\n")


def test_bad_urdf_chain_and_frame(tmp_path, joints_csv, capsys):
    path, _ = joints_csv
    panda, _, _ = example_robot_data.urdf("panda")
    for base, tip, message in (("panda_link0", "nope", "unknown frame 'nope'"),
                               ("panda_leftfinger", "panda_rightfinger", "no serial chain")):
        status, err = run(["fk", "--robot", panda, "--base", base, "--tip", tip,
                           "--joints", path, "--out", tmp_path / "o.csv"], capsys)
        assert status == 2 and message in err and err.count("\n") == 1


def test_unreachable_pose_exits_3(tmp_path, capsys):
    home = "1767.65,0,2055,1.5707963267948966,0,1.5707963267948966"
    path = write(tmp_path / "far.csv", f"x,y,z,gx,gy,gz\n{home}\n9000,0,0,0,0,0\n")
    out = tmp_path / "ik.csv"
    status, err = run(["ik", "--poses", path, "--out", out], capsys)
    assert status == 3 and "line 3" in err and "out of reach" in err
    assert "check the target's units (mm) and frame" in err  # the file's, not the API's m
    assert not out.exists()


def test_a_pose_outside_the_limits_asks_for_seed_joints(tmp_path, capsys, irb6600):
    """The command line's seeds are --seed-joints (the library's message names `seeds` for
    it, the API's `seed` for inverse_kinematics)."""
    import calibkit as ck

    q = np.zeros(6)
    q[1] = irb6600.chain.upper[1] + 0.3
    pose = ck.forward_kinematics(irb6600, q, check_joint_limits=False)[0]
    quaternion = pin.Quaternion(pose.rotation)
    cells = [*(pose.translation * 1e3), quaternion.w, quaternion.x, quaternion.y, quaternion.z]
    path = write(tmp_path / "outside.csv",
                 "x,y,z,qw,qx,qy,qz\n" + ",".join(repr(float(v)) for v in cells) + "\n")
    status, err = run(["ik", "--poses", path, "--out", tmp_path / "ik.csv"], capsys)
    assert status == 3 and "give --seed-joints near a solution" in err, err


def test_unknown_option_is_exit_2(capsys):
    status, err = run(["fk", "--jointz", "x"], capsys)
    assert status == 2 and err.startswith("error: ")


def test_console_script_runs(tmp_path):
    path = write(tmp_path / "j.csv", "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    done = subprocess.run([sys.executable, "-m", "calibkit", "fk", "--joints", str(path),
                           "--out", str(tmp_path / "p.csv")], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    done = subprocess.run([sys.executable, "-m", "calibkit", "fk", "--joints",
                           str(tmp_path / "missing.csv"), "--out", str(tmp_path / "p.csv")],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr


def test_config_file_sets_option_defaults(tmp_path, capsys):
    import json

    config = tmp_path / "run.toml"
    config.write_text('[simulate]\nnoise = "N2"\nrandom-sets = 2\ncandidates = 60\n'
                      'no-report = true\n')
    out = tmp_path / "sim"
    assert main(["--config", str(config), "simulate", "--candidates", "70", "--out",
                 str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["noise"]["setting"] == "N2" and summary["random_sets"]["count"] == 2
    assert summary["settings"]["candidates"] == 70  # the command line wins
    assert not (out / "report.html").exists()  # a flag from the file
    config.write_text("[simulate]\nnoize = 'N2'\n")
    status, err = run(["--config", config, "simulate", "--out", tmp_path / "x"], capsys)
    assert status == 2 and "[simulate] has no option 'noize'" in err
    # two files: one is refused (the last had won in silence), before anything runs
    other = tmp_path / "other.toml"
    other.write_text('[simulate]\nnoise = "N3"\n')
    status, err = run(["--config", config, "--config", other, "simulate", "--out",
                       tmp_path / "y"], capsys)
    assert status == 2 and err == f"error: --config is given 2 times ({config}, {other}); " \
        "give one file\n"
    assert not (tmp_path / "y").exists()


def test_config_arrays_are_the_comma_separated_texts(tmp_path, capsys):
    """An array for an option that takes X,Y,Z or J2,J3 is that text; the run records the
    same settings as with the text on the command line."""
    import json

    config = tmp_path / "run.toml"
    config.write_text('[simulate]\nsensor = [3400, 0, 1500.5]\ncompliance = ["J2", "J3"]\n'
                      'payload = [100, 0, 0, 200]\nrandom-sets = 0\ncandidates = 60\n'
                      'select = 12\nno-report = true\n')
    assert main(["--config", str(config), "simulate", "--out", str(tmp_path / "a")]) == 0
    assert main(["simulate", "--sensor", "3400,0,1500.5", "--compliance", "J2,J3",
                 "--payload", "100,0,0,200", "--random-sets", "0", "--candidates", "60",
                 "--select", "12", "--no-report", "--out", str(tmp_path / "b")]) == 0
    settings = [json.loads((tmp_path / x / "summary.json").read_text())["settings"]
                for x in "ab"]
    assert settings[0] == settings[1] and settings[0]["sensor_mm"] == [3400.0, 0.0, 1500.5]
    assert settings[0]["compliance"] == ["J2", "J3"]
    config.write_text('[simulate]\ncompliance = [["J2"], 3]\n')  # not an array of scalars
    status, err = run(["--config", config, "simulate", "--out", tmp_path / "c"], capsys)
    assert status == 2 and "[simulate] compliance: expected a text, got an array" in err
    assert not (tmp_path / "c").exists()


def test_an_output_may_not_overwrite_an_input(tmp_path, capsys):
    path = write(tmp_path / "j.csv", "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    before = path.read_bytes()
    status, err = run(["fk", "--joints", path, "--out", path], capsys)
    assert status == 2 and "is one of the input files" in err and path.read_bytes() == before


def test_fk_keeps_an_input_pose_beside_the_computed_one(tmp_path, joints_csv, capsys):
    """fk of a file that has pose columns (a measurement file: its measured pose) keeps them
    as input_x, ... beside the computed x, ... (they were dropped for the computed ones);
    a column already named input_x is refused rather than written twice."""
    path, _ = joints_csv
    assert run(["fk", "--joints", path, "--out", tmp_path / "poses.csv"], capsys)[0] == 0
    computed = read_rows(tmp_path / "poses.csv")
    assert run(["fk", "--joints", tmp_path / "poses.csv", "--out", tmp_path / "again.csv"],
               capsys)[0] == 0
    again = read_rows(tmp_path / "again.csv")
    pose = ["x", "y", "z", "gx", "gy", "gz"]
    assert list(again[0]) == ["q1", "q2", "q3", "q4", "q5", "q6", "label",
                              *(f"input_{c}" for c in pose), *pose]
    for first, second in zip(computed, again):
        assert [second[f"input_{c}"] for c in pose] == [first[c] for c in pose]
        assert [second[c] for c in pose] == [first[c] for c in pose]
    status, err = run(["fk", "--joints", tmp_path / "again.csv", "--out", tmp_path / "x.csv"],
                      capsys)
    assert status == 2 and "column 'input_x' would appear twice in the output" in err
    assert not (tmp_path / "x.csv").exists()


def test_fk_keeps_a_measured_quaternion_as_input_columns(tmp_path, capsys):
    """A measurement file's orientation as qw, qx, qy, qz is kept as input_qw, ... like its
    gx, gy, gz (it had stayed unprefixed beside the computed pose: the output then held two
    orientations, which ik refused)."""
    path = write(tmp_path / "m.csv", "q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz\n"
                                     "0,0,0,0,0,0,1,2,3,1,0,0,0\n")
    assert run(["fk", "--joints", path, "--out", tmp_path / "poses.csv"], capsys)[0] == 0
    assert list(read_rows(tmp_path / "poses.csv")[0]) == [
        "q1", "q2", "q3", "q4", "q5", "q6", "input_x", "input_y", "input_z", "input_qw",
        "input_qx", "input_qy", "input_qz", "x", "y", "z", "gx", "gy", "gz"]
    status, err = run(["ik", "--poses", tmp_path / "poses.csv", "--out", tmp_path / "q.csv"],
                      capsys)
    assert status == 0, err


def test_a_config_marker_is_one_array_of_numbers_several_an_array_of_arrays(tmp_path, capsys):
    """marker = [0, 0, 50] is one marker, as --marker 0,0,50 (it was read as three markers
    and refused: "--marker takes X,Y,Z, got '0'"); an array of arrays is several."""
    import json

    for text, markers in (("[50, 0, 20]", ["50,0,20"]),
                          ("[[50, 0, 20], [0, 60, 30]]", ["50,0,20", "0,60,30"])):
        config = tmp_path / "run.toml"
        config.write_text(f"[simulate]\nmeasure = \"position\"\nmarker = {text}\n"
                          "random-sets = 0\ncandidates = 60\nselect = 20\nno-report = true\n")
        out = tmp_path / f"c{len(markers)}"
        assert main(["--config", str(config), "simulate", "--out", str(out)]) == 0, \
            capsys.readouterr().err
        by_options = tmp_path / f"o{len(markers)}"
        assert main(["simulate", "--measure", "position",
                     *[a for m in markers for a in ("--marker", m)], "--random-sets", "0",
                     "--candidates", "60", "--select", "20", "--no-report", "--out",
                     str(by_options)]) == 0
        settings = [json.loads((folder / "summary.json").read_text())["settings"]
                    for folder in (out, by_options)]
        assert settings[0] == settings[1] and len(settings[0]["markers_mm"]) == len(markers)


def test_every_flag_a_config_file_sets_can_be_turned_off_on_the_command_line(tmp_path):
    """A flag set true in a --config file is undone by its off switch (--report,
    --no-base-known, ...): there was no way back from `base-known = true` but to edit the
    file."""
    import json

    from calibkit.cli.app import COMMANDS, cli

    context = cli.make_context("calibkit", ["fk", "--help"], resilient_parsing=True)
    for name in COMMANDS:
        command = cli.get_command(context, name)
        for parameter in command.params:
            if getattr(parameter, "is_flag", False) and parameter.name != "help":
                assert parameter.secondary_opts, f"{name} {parameter.opts[0]} has no off switch"
    config = tmp_path / "run.toml"
    config.write_text("[simulate]\nrandom-sets = 0\ncandidates = 60\nselect = 12\n"
                      "no-report = true\n")
    out = tmp_path / "sim"
    assert main(["--config", str(config), "simulate", "--report", "--out", str(out)]) == 0
    assert (out / "report.html").exists()
    assert json.loads((out / "summary.json").read_text())["settings"]["candidates"] == 60


def test_fk_ik_and_correct_write_lengths_in_the_length_unit(tmp_path, capsys):
    """`--length-unit m` is the files' unit: fk wrote x, y, z in mm beside a torso in m, and
    ik a prismatic joint in mm, so fk's output fed back to ik --length-unit m was a target
    675 m away. Every length they write is in that unit now (TIAGo: a prismatic torso);
    the numbers are those of the mm run divided by 1000, and the round trip finds the
    joints again."""
    from calibkit.robots import example_robot_data

    urdf = example_robot_data.robots_directory() / "tiago_description" / "robots" / \
        "tiago_no_hand.urdf"
    robot = ["--robot", str(urdf), "--base", "base_link", "--tip", "arm_7_link"]
    header = "torso_lift_joint,arm_1_joint,arm_2_joint,arm_3_joint,arm_4_joint,arm_5_joint," \
             "arm_6_joint,arm_7_joint\n"
    q = [0.2, 1.0, 0.3, -1.0, 1.2, 0.5, 0.4, -0.3]
    write(tmp_path / "q_m.csv", header + ",".join(map(str, q)) + "\n")
    write(tmp_path / "q_mm.csv", header + ",".join(map(str, [200.0, *q[1:]])) + "\n")
    for unit, joints in (("m", "q_m.csv"), ("mm", "q_mm.csv")):
        assert run(["fk", *robot, "--length-unit", unit, "--joints", tmp_path / joints,
                    "--out", tmp_path / f"p_{unit}.csv"], capsys)[0] == 0
    in_m, in_mm = (read_rows(tmp_path / f"p_{u}.csv")[0] for u in ("m", "mm"))
    for axis in "xyz":
        assert float(in_m[axis]) == pytest.approx(float(in_mm[axis]) / 1000.0, rel=1e-12)
    for axis in ("gx", "gy", "gz"):
        assert float(in_m[axis]) == pytest.approx(float(in_mm[axis]), rel=1e-12)
    status, err = run(["ik", *robot, "--length-unit", "m", "--poses", tmp_path / "p_m.csv",
                       "--seed-joints", tmp_path / "q_m.csv", "--out", tmp_path / "ik.csv"],
                      capsys)
    assert status == 0, err
    found = read_rows(tmp_path / "ik.csv")[0]
    assert [float(found[f"q{k}"]) for k in range(1, 9)] == pytest.approx(q, abs=1e-7)


def test_a_configs_file_names_are_relative_to_its_folder(tmp_path, monkeypatch, capsys):
    """A config naming `joints = "j.csv"` beside it failed when run from another folder
    ("j.csv: file not found"); its relative names are the config folder's now, the command
    line's the current folder's, absolute names as they are."""
    project = tmp_path / "project"
    project.mkdir()
    write(project / "j.csv", "q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    write(project / "run.toml", '[fk]\njoints = "j.csv"\nout = "poses.csv"\n')
    monkeypatch.chdir(tmp_path)
    status, err = run(["--config", "project/run.toml", "fk"], capsys)
    assert status == 0, err
    assert (project / "poses.csv").exists() and not (tmp_path / "poses.csv").exists()
    status, err = run(["--config", "project/run.toml", "fk", "--out", "here.csv"], capsys)
    assert status == 0 and (tmp_path / "here.csv").exists(), err
    # a text option that takes a file or a word: register's --nominal guides
    guides = Path(__file__).resolve().parents[1] / "examples" / "irb6600" / "guides.csv"
    write(project / "guides.csv", guides.read_text())
    write(project / "nominal.csv", "point,x,y,z\n" + "\n".join(
        f"{name},{x},{y},{z}" for name, (x, y, z) in TABLE_6_2_GUIDES_MM.items()) + "\n")
    write(project / "run.toml", '[register]\nguides = "guides.csv"\nnominal = "nominal.csv"\n'
                                'out = "frame.json"\n')
    status, err = run(["--config", "project/run.toml", "register"], capsys)
    assert status == 0 and (project / "frame.json").exists(), err
    # a word that is no built-in stays a word (a typo), not a file beside the config
    write(project / "run.toml", '[fk]\nrobot = "UR5"\njoints = "j.csv"\nout = "p.csv"\n')
    status, err = run(["--config", "project/run.toml", "fk"], capsys)
    assert status == 2 and "got 'UR5'" in err, err


def test_the_configs_built_in_robot_names_are_the_registrys():
    from calibkit.cli.config import FILE_OR_WORD_OPTIONS
    from calibkit.robots.registry import BUILT_IN

    assert FILE_OR_WORD_OPTIONS["robot_spec"] == BUILT_IN


def test_a_warning_raised_twice_is_printed_once(capsys):
    """A model built twice (a URDF's mount under another gravity, at fit and at use) warned
    twice, line for line; each distinct warning is one line."""
    import warnings

    from calibkit.cli.app import _warnings_as_lines
    from calibkit.errors import CalibkitWarning

    with _warnings_as_lines():
        for text in ("the same", "the same", "another"):
            warnings.warn(text, CalibkitWarning, stacklevel=1)
    assert capsys.readouterr().err.splitlines() == ["warning: the same", "warning: another"]


def test_ik_of_a_redundant_arm_says_its_rows_are_a_few_of_a_continuum(tmp_path, capsys):
    """The Panda (7 joints) reaches a pose in a continuum of configurations: without seeds,
    ik's distinct rows are a few of them, and a warning says so (it had read as every
    configuration); with seeds, and for a 6-joint arm, no such warning."""
    for robot, q in (("panda", [0.1, -0.3, 0.2, -1.8, 0.1, 1.6, 0.5]),
                     ("ur5", [0.1, -1.2, 1.0, -1.4, -1.5, 0.3])):
        header = ",".join(f"q{k}" for k in range(1, len(q) + 1))
        joints = write(tmp_path / f"{robot}_q.csv", f"{header}\n{','.join(map(str, q))}\n")
        assert run(["fk", "--robot", robot, "--joints", joints, "--out",
                    tmp_path / f"{robot}_p.csv"], capsys)[0] == 0
        status, err = run(["ik", "--robot", robot, "--poses", tmp_path / f"{robot}_p.csv",
                           "--out", tmp_path / f"{robot}_ik.csv"], capsys)
        assert status == 0
        warned = "in a continuum of configurations, of which the rows are the distinct ones " \
                 "numerical IK found from its starts, not all" in err
        assert warned is (robot == "panda"), err
        assert len(read_rows(tmp_path / f"{robot}_ik.csv")) >= 1
        status, err = run(["ik", "--robot", robot, "--poses", tmp_path / f"{robot}_p.csv",
                           "--seed-joints", joints, "--out", tmp_path / f"{robot}_s.csv"],
                          capsys)
        assert status == 0 and "continuum" not in err
