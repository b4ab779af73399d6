"""docs/chapter6.md runs as written on the shipped examples, and the examples are what
scripts/make_examples.py makes.

Every command of the page's ```bash blocks runs, in order, in a fresh folder that holds the
repository's ``examples/``; each must exit 0, and the numbers the page promises are checked
against the examples' truth (truth.json, true_parameters.csv). ``calibkit correct`` and the
commands that read its outputs run in a separate test: ``correct`` must keep each target's
arm configuration (the ``branch`` column of targets.csv), which the new ``correct`` does.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import re
import shlex

import numpy as np
import pinocchio as pin
import pytest

from calibkit.cli import main
from calibkit.geometry import rotation_from_euler_zyx
from calibkit.io.columns import read_joints
from calibkit.io.csv_table import CsvTable
from calibkit.io.parameters_csv import read_parameters
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot
from tests.numeric_text import first_difference

FENCE = re.compile(r"```bash\n(.*?)```", re.S)
OUTPUT_OPTIONS = ("--out", "--rapid", "--html")


def doc_commands(root) -> list[list[str]]:
    """The commands of the page's bash blocks, continuation lines joined."""
    text = (root / "docs" / "chapter6.md").read_text()
    commands = []
    for block in FENCE.findall(text):
        for line in block.replace("\\\n", " ").splitlines():
            if line.strip():
                commands.append(shlex.split(line))
    return commands


def outputs_of(command: list[str]) -> set[str]:
    return {command[k + 1] for k, word in enumerate(command[:-1]) if word in OUTPUT_OPTIONS}


def split_on_correct(commands):
    """(commands independent of ``calibkit correct``, ``correct`` and those reading its
    outputs, directly or through another command's)."""
    independent, dependent, tainted = [], [], set()
    for command in commands:
        reads_tainted = any(word in tainted for word in command)
        if command[1] == "correct" or reads_tainted:
            dependent.append(command)
            tainted |= outputs_of(command)
        else:
            independent.append(command)
    return independent, dependent


@pytest.fixture(scope="module")
def workspace(root, tmp_path_factory):
    folder = tmp_path_factory.mktemp("walkthrough")
    (folder / "examples").symlink_to(root / "examples", target_is_directory=True)
    return folder


def run_all(commands, folder, monkeypatch):
    monkeypatch.chdir(folder)
    for command in commands:
        assert command[0] == "calibkit", command
        assert main(command[1:]) == 0, shlex.join(command)


def read_rows(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def test_the_page_has_the_walkthrough(root):
    commands = doc_commands(root)
    independent, dependent = split_on_correct(commands)
    steps = [c[1] for c in commands]
    assert steps[:5] == ["candidates", "register", "calibrate", "view", "correct"]
    assert [c[1] for c in dependent] == ["correct", "fk", "view"]
    assert "fk" not in [c[1] for c in independent]


def test_every_command_before_correct_runs(root, workspace, monkeypatch):
    independent, _ = split_on_correct(doc_commands(root))
    run_all(independent, workspace, monkeypatch)
    truth = json.loads((root / "examples" / "irb6600" / "truth.json").read_text())
    # step 2: the registration recovers where the tracker stood
    frame = json.loads((workspace / "frame.json").read_text())["robot_T_tracker"]
    np.testing.assert_allclose(frame["translation_mm"],
                               truth["robot_T_tracker"]["translation_mm"], atol=0.05)
    error = pin.log3(np.array(frame["rotation"]).T @ np.array(truth["robot_T_tracker"]
                                                               ["rotation"]))
    assert np.linalg.norm(error) < 2e-5
    # step 3: the validation error is the tracker's noise, and the calibrated model is the
    # true robot within a few hundredths of a millimetre over the measured configurations
    # (FK of both in the robot frame; the nominal misses by millimetres)
    summary = json.loads((workspace / "runs" / "set1" / "summary.json").read_text())
    assert summary["rms_before"]["position_mm"] > 10.0
    assert summary["rms_after"]["position_mm"] < 0.035
    robot = load_robot("irb6600")
    true = read_parameters(root / "examples" / "irb6600" / "true_parameters.csv",
                           robot.chain.table)
    calibrated = read_parameters(workspace / "runs" / "set1" / "parameters.csv",
                                 robot.chain.table)
    joints = read_joints(CsvTable.read(root / "examples" / "irb6600" / "measurements.csv"),
                         robot.chain, "mm", True)
    gaps = {}
    for name, values in (("calibrated", calibrated), ("nominal", robot.chain.table.nominal())):
        positions = ParametricModel(robot.chain, values).fk_batch(joints)[0]
        true_positions = ParametricModel(robot.chain, true).fk_batch(joints)[0]
        gaps[name] = np.linalg.norm(positions - true_positions, axis=1) * 1e3
    assert np.sqrt(np.mean(gaps["calibrated"] ** 2)) < 0.04 and gaps["calibrated"].max() < 0.08
    assert np.sqrt(np.mean(gaps["nominal"] ** 2)) > 5.0
    # the UR5: base and markers identified, validation at the noise of three axes
    ur5 = json.loads((workspace / "runs" / "ur5" / "summary.json").read_text())
    assert ur5["rms_after"]["position_mm"] < 0.1 and ur5["rms_before"]["position_mm"] > 4.0
    simulated = json.loads((workspace / "runs" / "ur5-sim" / "summary.json").read_text())
    assert simulated["robot"] == "ur5" and simulated["measure"] == "position"
    assert (workspace / "scene.html").stat().st_size > 10_000


def test_correct_and_the_check_on_the_true_robot(root, workspace, monkeypatch):
    independent, dependent = split_on_correct(doc_commands(root))
    if not (workspace / "runs" / "set1" / "parameters.csv").exists():
        run_all([c for c in independent if c[1] in ("register", "calibrate")], workspace,
                monkeypatch)
    run_all(dependent, workspace, monkeypatch)
    targets = read_rows(root / "examples" / "irb6600" / "targets.csv")
    corrected = read_rows(workspace / "corrected.csv")
    reached = read_rows(workspace / "reached.csv")
    assert [r["branch"] for r in corrected] == [t["branch"] for t in targets]
    for target, pose in zip(targets, reached):
        gap = np.linalg.norm([float(pose[a]) - float(target[a]) for a in "xyz"])
        rotation = [rotation_from_euler_zyx(*(float(row[a]) for a in ("gx", "gy", "gz")))
                    for row in (target, pose)]
        assert gap < 0.1 and np.linalg.norm(pin.log3(rotation[0].T @ rotation[1])) < 2e-4
    assert (workspace / "Targets.mod").read_text().startswith("MODULE")


def test_the_examples_are_what_the_script_makes(root, tmp_path):
    spec = importlib.util.spec_from_file_location("make_examples",
                                                  root / "scripts" / "make_examples.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    module.irb6600(tmp_path / "irb6600")
    module.ur5(tmp_path / "ur5")
    made = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    shipped = sorted(p.relative_to(root / "examples") for p in (root / "examples").rglob("*")
                     if p.is_file() and p.name != "README.md")
    assert made == shipped
    for name in made:
        difference = first_difference((root / "examples" / name).read_text(),
                                      (tmp_path / name).read_text())
        assert difference is None, \
            f"examples/{name} is stale ({difference}): run python scripts/make_examples.py"
        assert (root / "examples" / name).stat().st_size < 200_000
