"""fk of a calibration from marker positions writes each marker's predicted position and
standard error (x<k>_predicted, ..., predicted_std_mm_<k>) beside the tool frame's pose, and
ck.predicted_marker_positions gives them in Python (review tiago2.md, finding 9)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main
from tests.helpers import columns, read_rows, shared_data_missing
from tests.test_extrapolation import middle_quarter_design

MARKERS_M = [[0.3, 0.0, 0.1], [0.0, 0.35, 0.15], [-0.25, -0.1, 0.3]]  # a marker tree
IDS = (1, 2, 3)


@pytest.fixture(scope="module")
def marker_fk(irb6600, tmp_path_factory):
    """Three markers measured (0.05 mm per axis) at 30 poses in the middle quarter of each
    joint's range, calibrated by the command line; fk on 20 held-out poses over 90 % of the
    limits (most extrapolate), given as a measurement file with their true (noise-free)
    marker positions x1..z3, written in mm."""
    identification, held_out, true, rng = middle_quarter_design(irb6600, 30, 20)
    folder = tmp_path_factory.mktemp("fk_markers")
    data = ck.simulate_measurements(irb6600, identification, true,
                                    kind=ck.MeasurementKind.POSITION, markers_m=MARKERS_M,
                                    rng=rng, sigma_position_m=5e-5)
    ck.write_measurements(folder / "id.csv", data, irb6600)
    truth = ck.simulate_measurements(irb6600, held_out, true,
                                     kind=ck.MeasurementKind.POSITION, markers_m=MARKERS_M)
    ck.write_measurements(folder / "truth.csv", truth, irb6600)
    assert main(["identify", "--measurements", str(folder / "id.csv"), "--no-report",
                 "--out", str(folder / "cal")]) == 0
    assert main(["fk", "--parameters", str(folder / "cal" / "parameters.csv"), "--joints",
                 str(folder / "truth.csv"), "--out", str(folder / "fk.csv")]) == 0
    return folder, held_out, truth


def test_fk_writes_each_markers_predicted_position_and_std(irb6600, marker_fk):
    """The marker columns are the tool frame's pose (fk's own x, y, z, gx, gy, gz, Z-Y-X)
    composed with the identified offsets of parameters.csv, lie within a few predicted
    standard errors of the true markers, and the input's measured x1..z3 are kept as they
    were; Python's predicted_marker_positions gives the same (SI)."""
    folder, held_out, truth = marker_fk
    header, rows = read_rows(folder / "fk.csv")
    predicted = [f"{a}{k}_predicted" for k in IDS for a in "xyz"]
    stds = [f"predicted_std_mm_{k}" for k in IDS]
    # each marker's standard error, then the spread of a new measurement's error there
    spreads = [c for k in IDS for c in (f"predicted_std_mm_{k}", f"new_measurement_std_mm_{k}")]
    assert header[-17:] == ["predicted_std_mm", "new_measurement_std_mm", *predicted, *spreads]
    assert len(set(header)) == len(header)
    with (folder / "cal" / "parameters.csv").open(newline="") as file:
        identified = {row["name"]: float(row["identified"]) for row in csv.DictReader(file)}
    offsets_mm = np.array([[identified[f"marker{k}_{a}"] for a in "xyz"] for k in IDS])
    poses = columns(rows, ["x", "y", "z", "gx", "gy", "gz"])
    expected = np.array([[pin.rpy.rpyToMatrix(*pose[3:]) @ offset + pose[:3]
                          for offset in offsets_mm] for pose in poses])
    written = columns(rows, predicted).reshape(len(rows), 3, 3)
    np.testing.assert_allclose(written, expected, atol=1e-6)
    # the measured columns are the input's, as they were
    measured = columns(rows, [f"{a}{k}" for k in IDS for a in "xyz"]).reshape(len(rows), 3, 3)
    np.testing.assert_allclose(measured, truth.positions * 1e3, atol=1e-9)
    error_mm = np.linalg.norm(written - truth.positions * 1e3, axis=2)
    std_mm = columns(rows, stds)
    assert np.all(error_mm < 5 * std_mm), error_mm / std_mm
    ratio = np.sqrt(np.mean(error_mm ** 2) / np.mean(std_mm ** 2))
    assert 0.5 < ratio < 2.0, ratio
    # Python, SI
    parameters = folder / "cal" / "parameters.csv"
    markers = ck.read_marker_offsets(parameters, irb6600)
    assert sorted(markers) == list(IDS)
    np.testing.assert_allclose([markers[k] for k in IDS], offsets_mm / 1e3, atol=1e-15)
    prediction = ck.predicted_marker_positions(
        irb6600, held_out, ck.read_parameters(parameters, irb6600), markers,
        ck.read_covariance(parameters, irb6600))
    assert prediction.marker_ids == IDS
    np.testing.assert_allclose(prediction.positions_m * 1e3, written, atol=1e-9)
    np.testing.assert_allclose(prediction.std_m * 1e3, std_mm, rtol=1e-9)


def test_the_markers_std_is_the_spread_over_the_calibrations_covariance(irb6600, marker_fk):
    """Parameters drawn from the calibration's recorded covariance (parameters.json) put each
    marker, by forward kinematics of the drawn chain and the drawn offset, with an RMS spread
    equal to fk's predicted_std_mm_<k> (4000 draws: within 3 %; the tool point's is up to
    20 % off)."""
    folder, held_out, _ = marker_fk
    parameters = folder / "cal" / "parameters.csv"
    covariance = ck.read_covariance(parameters, irb6600)
    values = ck.read_parameters(parameters, irb6600)
    offsets = ck.read_marker_offsets(parameters, irb6600)
    chain_names = irb6600.chain.table.names
    rng = np.random.default_rng(3)
    draws = rng.multivariate_normal(np.zeros(len(covariance.names)), covariance.matrix, 4000)
    joints = held_out[:5]
    positions = []
    for draw in draws:
        chain = values.copy()
        markers = {k: np.array(offsets[k], dtype=float) for k in IDS}
        for name, delta in zip(covariance.names, draw):
            if name.startswith("marker"):
                k, axis = int(name[len("marker"):].split("_")[0]), "xyz".index(name[-1])
                markers[k][axis] += delta
            else:
                chain[chain_names.index(name)] += delta
        frames = ck.forward_kinematics(irb6600, joints, chain)
        positions.append([[frame.act(markers[k]) for k in IDS] for frame in frames])
    spread = np.array(positions)  # (draws, poses, markers, 3)
    spread_mm = 1e3 * np.sqrt(np.mean(np.sum((spread - spread.mean(axis=0)) ** 2, axis=3),
                                      axis=0))
    _, rows = read_rows(folder / "fk.csv")
    std_mm = columns(rows[:5], [f"predicted_std_mm_{k}" for k in IDS])
    np.testing.assert_allclose(spread_mm, std_mm, rtol=0.03)


DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"


@pytest.mark.skipif(shared_data_missing(DATA), reason="shared TIAGo data not present")
def test_tiago_fk_scores_marker_1_as_identify_validates_it(tmp_path):
    """On the real TIAGo (markers 1 and 2, complete model, PRESS), fk's marker 1 minus the
    validation file's measured x1, y1, z1 has the RMS identify reports for marker 1 on that
    file (summary.json's rms_per_marker_after), to 1e-6 mm; the tool frame fk writes as x, y,
    z is not marker 1 (tens of mm away)."""
    urdf = str(DATA / "tiago_48_schunk.urdf")
    validate = str(DATA / "qualisys_2021-11-26_static_postures.csv")
    common = ["--robot", urdf, "--base", "base_link", "--tip", "wrist_ft_tool_link",
              "--length-unit", "m"]
    assert main(["identify", *common, "--measurements",
                 str(DATA / "qualisys_2021-11-30_static_postures.csv"), "--validate", validate,
                 "--markers", "1,2", "--model", "complete", "--parameter-selection", "press",
                 "--sigma-pos", "0.3", "--no-report", "--out", str(tmp_path / "cal")]) == 0
    summary = json.loads((tmp_path / "cal" / "summary.json").read_text())
    assert summary["rms_on"] == "validation"
    assert main(["fk", *common, "--parameters", str(tmp_path / "cal" / "parameters.csv"),
                 "--joints", validate, "--out", str(tmp_path / "fk.csv")]) == 0
    header, rows = read_rows(tmp_path / "fk.csv")
    assert "x4" in header and "x4_predicted" not in header  # only the calibrated markers
    for k in (1, 2):
        error_mm = 1e3 * (columns(rows, [f"{a}{k}_predicted" for a in "xyz"])
                          - columns(rows, [f"{a}{k}" for a in "xyz"]))
        rms_mm = float(np.sqrt(np.mean(np.sum(error_mm ** 2, axis=1))))
        assert rms_mm == pytest.approx(summary["rms_per_marker_after"][f"marker{k}"],
                                       abs=1e-6)
    tool_mm = 1e3 * np.linalg.norm(columns(rows, ["x", "y", "z"])
                                   - columns(rows, ["x1_predicted", "y1_predicted",
                                                    "z1_predicted"]), axis=1)
    assert np.all(tool_mm > 50)


def test_measured_markers_in_another_unit_are_warned_of(marker_fk, tmp_path, capsys):
    """The held-out file's measured x1..z3 in metres, fk run in mm: x1_predicted in mm sat
    beside the file's metres with no word (identify refuses such a file); fk now says the
    spreads differ a thousandfold. In the file's own unit, nothing."""
    folder, _, _ = marker_fk
    lines = (folder / "truth.csv").read_text().splitlines()
    header = lines[0].split(",")
    marker_cells = [header.index(f"{a}{k}") for k in IDS for a in "xyz"]
    rows = []
    for line in lines[1:]:
        cells = line.split(",")
        for i in marker_cells:
            cells[i] = repr(float(cells[i]) / 1000.0)
        rows.append(",".join(cells))
    metres = tmp_path / "metres.csv"
    metres.write_text("\n".join([lines[0], *rows]) + "\n")
    for joints, warned in ((folder / "truth.csv", False), (metres, True)):
        capsys.readouterr()
        assert main(["fk", "--parameters", str(folder / "cal" / "parameters.csv"), "--joints",
                     str(joints), "--out", str(tmp_path / "fk.csv")]) == 0
        err = capsys.readouterr().err
        found = [line for line in err.splitlines() if "in another length unit" in line]
        assert len(found) == int(warned), err
        if warned:
            spread = float(found[0].split("x1_predicted over ")[1].split(" mm")[0])
            measured = float(found[0].split("spread over ")[1].split(" and")[0])
            assert spread / measured == pytest.approx(1000.0, rel=1e-3)


def test_a_marker_with_an_empty_cell_leaves_the_others_judged(marker_fk, tmp_path, capsys):
    """One NaN in x1 of a metres file: marker 1's columns judge nothing, markers 2 and 3
    still give the unit warning (it was switched off for all)."""
    folder, _, _ = marker_fk
    lines = (folder / "truth.csv").read_text().splitlines()
    header = lines[0].split(",")
    marker_cells = [header.index(f"{a}{k}") for k in IDS for a in "xyz"]
    rows = []
    for n, line in enumerate(lines[1:]):
        cells = line.split(",")
        for i in marker_cells:
            cells[i] = repr(float(cells[i]) / 1000.0)
        if n == 3:
            cells[header.index("x1")] = "nan"
        rows.append(",".join(cells))
    metres = tmp_path / "metres.csv"
    metres.write_text("\n".join([lines[0], *rows]) + "\n")
    capsys.readouterr()
    assert main(["fk", "--parameters", str(folder / "cal" / "parameters.csv"), "--joints",
                 str(metres), "--out", str(tmp_path / "fk.csv")]) == 0
    found = [line for line in capsys.readouterr().err.splitlines()
             if "in another length unit" in line]
    assert len(found) == 1 and "its measured x2, y2, z2 spread over" in found[0]
