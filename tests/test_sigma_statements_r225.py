"""Stated sigmas beside the residual (review r225): sigmas of 100 m stated beside a 0.05 mm
residual warned of (M1: the noise-free rule had taken them for exact poses); no "position
sigmas too large" where the fit estimated the position factor (M2: a typed --sigma-pos);
from_arrays refuses the sigmas a measurement file may not state (M3). Data from
``tests.independent_irb6600`` (Table 3.2 with Table 5.1's deviations, plain numpy), noise
0.02 mm / 0.1 mrad unless said."""

from __future__ import annotations

import csv
import json
import re
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import calibkit as ck
from calibkit.cli import main
from calibkit.errors import InputError, InvalidOption
from tests.independent_irb6600 import ActualRobot, measured_file, random_joints


def _arrays(poses=40, seed=3, position_m=2e-5, rotation_rad=1e-4):
    rng = np.random.default_rng(seed)
    actual = ActualRobot(rng)
    q = random_joints(rng, poses) * 0.8
    exact = [actual.pose_mm(x) for x in q]
    positions = np.array([m[:3, 3] for m in exact]) / 1e3 + rng.normal(0.0, position_m,
                                                                        (poses, 3))
    rotations = np.array([Rotation.from_rotvec(rng.normal(0.0, rotation_rad, 3)).as_matrix()
                          @ m[:3, :3] for m in exact])
    return q, positions, rotations


def _warnings_of(robot, data, **options):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ck.identify(robot, data, base_known=True, **options).warnings


def test_sigmas_of_100_m_beside_a_real_residual_are_warned_of():
    """sigma_position_m 100 m (the file's range ends at 1 km) for 0.02 mm of noise, and
    sigma_rotation_rad 500 rad for 0.1 mrad (both 5e6 times the noise, so the rows weigh as
    the noise's): the standard errors are 5e6 times too large, which the warning says within
    its chi-square's spread (~120 position rows less the fit's: about 7 % in the RMS; the
    band 0.8-1.25 is over 3 of it); with the orientations stated at their 0.1 mrad, the
    positions are named as too large for them; exact poses (a noise-free fit, residual
    ~1e-13 mm) under the same sigmas stay quiet."""
    robot = ck.load_robot("irb6600")
    q, positions, rotations = _arrays()
    data = ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_position_m=100.0,
                                         sigma_rotation_rad=500.0)
    said = _warnings_of(robot, data)
    over = [w for w in said if "they are overstated" in w]
    assert len(over) == 1, said
    factor = float(re.search(r"about ([0-9.e+]+) times too large", over[0]).group(1))
    assert 0.8 < factor / (100.0 / 2e-5) < 1.25, over[0]
    data = ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_position_m=100.0,
                                         sigma_rotation_rad=1e-4)
    said = _warnings_of(robot, data)
    assert [w for w in said if "too large for the orientation ones" in w], said
    truth = robot.chain.table.nominal() + np.random.default_rng(4).normal(
        0.0, 1e-3, len(robot.chain.table))
    poses = ck.forward_kinematics(robot, q, truth)
    exact = ck.MeasurementSet.from_arrays(q, np.array([p.translation for p in poses]),
                                          np.array([p.rotation for p in poses]),
                                          sigma_position_m=100.0, sigma_rotation_rad=1e-4)
    quiet = _warnings_of(robot, exact, options=ck.IdentifyOptions(model="complete"))
    assert not [w for w in quiet if "overstated" in w or "too large for the" in w], quiet


def _file_without_sigmas(tmp_path, poses, seed):
    rng = np.random.default_rng(seed)
    text = measured_file(ActualRobot(rng), random_joints(rng, poses) * 0.8, rng, 0.015,
                         1.7e-4)
    rows = list(csv.DictReader(text.splitlines()))
    keep = [c for c in rows[0] if not c.startswith("s")]
    path = tmp_path / "none.csv"
    with open(path, "w", newline="") as handle:
        writer = csv.DictWriter(handle, keep, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    return path


def test_a_typed_sigma_pos_the_fit_estimates_is_not_called_too_large(tmp_path):
    """--sigma-pos 0.15 typed for 0.015 mm of noise (60 poses, no sigma columns): the fit
    estimates the position factor, whose sigma scale is the true 0.1 within 3.5 times its
    sampling error 1 / sqrt(2 rho) (false failure below 1e-3), and no warning calls the
    position sigmas too large (review r225 M2). The same sigma given to from_arrays is
    stated (a-priori): there the warning is right, and names the orientation sigmas as the
    default."""
    path = _file_without_sigmas(tmp_path, 60, 5)
    out = tmp_path / "o"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["identify", "--robot", "irb6600", "--measurements", str(path),
                     "--sigma-pos", "0.15", "--no-report", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    block = summary["variance_components"]
    assert block["estimated"] == ["position", "orientation"] and block["limited"] == []
    band = 3.5 / np.sqrt(2.0 * block["position_redundancy"])
    assert abs(block["position_sigma_scale"] / 0.1 - 1.0) < band, block
    assert not [w for w in summary["warnings"] if "too large for the orientation" in w]
    robot = ck.load_robot("irb6600")
    read = ck.read_measurements(str(path), robot)
    stated = ck.MeasurementSet.from_arrays(read.joints, read.positions[:, 0, :],
                                           read.rotations, sigma_position_m=1.5e-4)
    said = [w for w in _warnings_of(robot, stated) if "too large for the orientation" in w]
    assert len(said) == 1 and "the default orientation sigmas predict" in said[0], said


@pytest.mark.parametrize("name, low, high", [("sigma_position_m", 1e-9, 1e3),
                                             ("sigma_rotation_rad", 1e-9, 1e3)])
def test_from_arrays_refuses_the_sigmas_a_file_may_not_state(tmp_path, name, low, high):
    """The file reader's range (1e-6 to 1e6 mm, mrad) in SI: its ends accepted, a tenth
    below or ten times above refused with an InvalidOption naming the argument, one bad
    entry of an (n, 3) array too (review r225 M3: 1e-300 m had been blamed on the poses);
    the reader refuses the same values in a file."""
    robot = ck.load_robot("irb6600")
    q, positions, rotations = _arrays(poses=8)
    for value in (low, high, np.full((8, 3), 1e-4)):
        ck.MeasurementSet.from_arrays(q, positions, rotations, **{name: value})
    per_row = np.full((8, 3), 1e-4)
    per_row[5, 1] = high * 10
    for value in (low / 10, high * 10, per_row):
        with pytest.raises(InvalidOption) as raised:
            ck.MeasurementSet.from_arrays(q, positions, rotations, **{name: value})
        assert raised.value.option == name and f"from {low:g} to {high:g}" in str(raised.value)
    data = ck.MeasurementSet.from_arrays(q, positions, rotations,
                                         sigma_position_m=1e-4, sigma_rotation_rad=1e-4)
    path = tmp_path / "m.csv"
    ck.write_measurements(str(path), data, robot)
    text = path.read_text().splitlines()
    header = text[0].split(",")
    column = header.index("sx" if name == "sigma_position_m" else "sgx")
    scale = 1e3 if name == "sigma_position_m" else 1.0  # the file's mm; rad stays rad
    for value in (low / 10, high * 10):
        cells = text[1].split(",")
        cells[column] = repr(value * scale)
        path.write_text("\n".join([text[0], ",".join(cells), *text[2:]]) + "\n")
        with pytest.raises(InputError, match="a standard deviation must be between"):
            ck.read_measurements(str(path), robot)
