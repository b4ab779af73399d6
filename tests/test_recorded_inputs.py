"""A run records the files it read (path and SHA-256) next to what it produced, from the
Python API as from the command line: the API's save recorded nothing unless told, and
simulate recorded neither a URDF robot nor a deviations file."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import numpy as np

import calibkit as ck
from calibkit.robots import irb6600 as irb6600_files

ROOT = Path(__file__).resolve().parents[1]


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_an_api_calibration_records_its_measurement_files_and_urdf(tmp_path):
    urdf = tmp_path / "irb6600.urdf"  # the user's file, though named like the built-in
    shutil.copy(irb6600_files.URDF_PATH, urdf)
    robot = ck.load_robot(str(urdf), base="base_link", tip="L")
    joints = ck.candidate_poses(robot, 40, seed=5).joints
    data = ck.simulate_measurements(robot, joints, rng=np.random.default_rng(3))
    measured, held_out = tmp_path / "m.csv", tmp_path / "v.csv"
    ck.write_measurements(measured, data.subset(range(30)), robot)
    ck.write_measurements(held_out, data.subset(range(30, 40)), robot)
    fit = ck.identify(robot, ck.read_measurements(measured, robot), base_known=True,
                      validation=ck.read_measurements(held_out, robot))
    summary = fit.save(tmp_path / "out", report=False)
    assert summary["inputs"] == {
        "measurements": {"path": str(measured), "sha256": digest(measured)},
        "validation": {"path": str(held_out), "sha256": digest(held_out)},
        "robot": {"path": str(urdf), "sha256": digest(urdf)}}
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert written["inputs"] == summary["inputs"]
    # data made in memory has no file to record, but its arrays' SHA-256 (since 0.2.23,
    # tests/test_api_run_records.py); the built-in robot's file is calibkit's
    in_memory = ck.identify(ck.load_robot("irb6600"),
                            ck.simulate_measurements(ck.load_robot("irb6600"), joints),
                            base_known=True)
    recorded = in_memory.summary()["inputs"]
    assert list(recorded) == ["measurements"] and "path" not in recorded["measurements"]


def test_a_simulation_records_its_urdf_and_deviations_file(tmp_path):
    urdf = tmp_path / "arm.urdf"
    shutil.copy(irb6600_files.URDF_PATH, urdf)
    deviations = ROOT / "examples" / "irb6600" / "true_parameters.csv"
    settings = ck.SimulationSettings(robot=str(urdf), base="base_link", tip="L",
                                     candidates=40, select=30, random_sets=0,
                                     deviations="file", deviations_file=str(deviations))
    summary = ck.simulate(settings).summary()  # the file read by simulate, as the CLI's
    assert summary["inputs"] == {
        "robot": {"path": str(urdf), "sha256": digest(urdf)},
        "deviations": {"path": str(deviations), "sha256": digest(deviations)}}
    assert ck.simulate(ck.SimulationSettings(candidates=40, select=30, random_sets=0)
                       ).summary()["inputs"] == {}
