"""identify's held-out rows past the joint ranges it was identified over (fk's rule and
wording), the validation RMS of those rows and of the others apart, and the warning when a
calibration validates worse than its start: on the real TIAGo (../shared/data/tiago_mocap)
and on a simulated IRB 6600 whose truth is known."""

from __future__ import annotations

import json
import os
import re
from pathlib import Path

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.identification.problem import ParameterSpace
from tests.helpers import table_5_1_robot

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
HAVE_DATA = DATA.is_dir()
if not HAVE_DATA and os.environ.get("CI"):
    raise RuntimeError(f"the shared TIAGo data are missing in CI: {DATA}")
needs_data = pytest.mark.skipif(not HAVE_DATA, reason="shared TIAGo data not present")

URDF = str(DATA / "tiago_48_schunk.urdf")
TRAIN = DATA / "qualisys_2021-11-30_static_postures.csv"
VALIDATE = DATA / "qualisys_2021-11-26_static_postures.csv"
CHAIN = ["--robot", URDF, "--base", "base_link", "--tip", "wrist_ft_tool_link",
         "--length-unit", "m"]
DOC = ["--markers", "1", "--model", "complete", "--parameter-selection", "press",
       "--sigma-pos", "0.3", "--no-report"]
JOINTS = ["torso_lift_joint", *(f"arm_{k}_joint" for k in range(1, 8))]
# fk's margin (docs/interface.md): 5 % of a joint's identified width, at least 1 mrad / 1 mm
SHARE, FLOOR = 0.05, 1e-3
WORSE = re.compile(r"validates worse than its start: ([0-9.]+) mm position RMS on the (\d+) "
                   r"held-out poses, against ([0-9.]+) mm for registration only")


def file_joints(path: Path) -> np.ndarray:
    """The joint columns of a TIAGo file (rad, m), read here on their own."""
    table = np.genfromtxt(path, delimiter=",", names=True)
    return np.column_stack([table[name] for name in JOINTS])


def lines_past(train: np.ndarray, held_out: np.ndarray) -> list[int]:
    """The file lines (header line 1) of the held-out rows with a joint past the training
    rows' min...max widened by the margin."""
    low, high = train.min(axis=0), train.max(axis=0)
    widen = np.maximum(SHARE * (high - low), FLOOR)
    past = np.any((held_out < low - widen) | (held_out > high + widen), axis=1)
    return [int(i) + 2 for i in np.flatnonzero(past)]


def rms(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def split_rms(extrapolation: dict, lines: list[int]) -> tuple[float, float]:
    """(past, inside) position RMS from the summary's per-row validation errors."""
    errors = dict(zip(extrapolation["validation_lines"], extrapolation["validation_error_mm"]))
    inside = [e for line, e in errors.items() if line not in lines]
    return rms([errors[line] for line in lines]), rms(inside)


@pytest.fixture(scope="module")
def tiago_runs(tmp_path_factory):
    """{name: (summary, warning lines printed)} of the documented command (37 training
    postures) and of its first 15 training postures."""
    if not HAVE_DATA:
        pytest.skip("shared TIAGo data not present")
    root = tmp_path_factory.mktemp("validation_range")
    first15 = root / "train15.csv"
    first15.write_text("".join(TRAIN.read_text().splitlines(keepends=True)[:16]))
    runs = {}
    for name, train in (("doc", TRAIN), ("first15", first15)):
        out = root / name
        assert main(["identify", *CHAIN, "--measurements", str(train), "--validate",
                     str(VALIDATE), *DOC, "--out", str(out)]) == 0
        runs[name] = (json.loads((out / "summary.json").read_text()), out, train)
    return runs


@needs_data
@pytest.mark.parametrize("name", ["doc", "first15"])
def test_tiago_held_out_rows_past_the_identified_ranges_are_named(tiago_runs, name):
    summary, _, train = tiago_runs[name]
    expected = lines_past(file_joints(train), file_joints(VALIDATE))
    if name == "doc":  # the protocol's 9 out-of-range postures
        assert expected == [2, 4, 5, 6, 7, 60, 61, 62, 63]
    block = summary["extrapolation"]
    assert block["past_range"]["lines"] == expected
    assert block["past_range"]["count"] == len(expected)
    assert block["in_range"]["count"] == 62 - len(expected)
    past, inside = split_rms(block, expected)
    assert block["past_range"]["rms_after"]["position_mm"] == pytest.approx(past, rel=1e-9)
    assert block["in_range"]["rms_after"]["position_mm"] == pytest.approx(inside, rel=1e-9)
    # the two parts make the whole
    whole = np.sqrt((len(expected) * past ** 2 + (62 - len(expected)) * inside ** 2) / 62)
    assert summary["rms_after"]["position_mm"] == pytest.approx(whole, rel=1e-9)
    named = [w for w in summary["warnings"] if "validation rows" in w]
    assert len(named) == 1
    shown = ", ".join(str(line) for line in expected[:10]) + (", ..." if len(expected) > 10
                                                              else "")
    assert f"{len(expected)} of the 62 validation rows (on lines {shown}) need joints past " \
        "the ranges the calibration was identified over" in named[0]
    assert f"validated at {past:.4g} mm position RMS there against {inside:.4g} mm" in named[0]


@needs_data
def test_tiago_fk_names_the_rows_identify_names(tiago_runs, tmp_path, capsys):
    summary, out, _ = tiago_runs["doc"]
    capsys.readouterr()
    assert main(["fk", *CHAIN, "--parameters", str(out / "parameters.csv"), "--joints",
                 str(VALIDATE), "--out", str(tmp_path / "fk.csv")]) == 0
    printed = capsys.readouterr().err
    lines = ", ".join(str(line) for line in summary["extrapolation"]["past_range"]["lines"])
    assert f"9 of the 62 joint rows (on lines {lines}) need joints past" in printed


@needs_data
def test_tiago_few_postures_validating_worse_than_the_registration_warn(tiago_runs):
    summary, _, _ = tiago_runs["first15"]
    found = [WORSE.search(w) for w in summary["warnings"]]
    match = next(m for m in found if m is not None)
    after, poses, before = float(match[1]), int(match[2]), float(match[3])
    assert poses == 62
    assert after == pytest.approx(summary["rms_after"]["position_mm"], abs=5e-4 * after)
    assert before == pytest.approx(summary["rms_before"]["position_mm"], abs=5e-4 * before)
    assert after > 1.1 * before  # 6.95 against 5.82 mm: 19 %, over the 10 % 62 poses allow
    text = next(w for w, m in zip(summary["warnings"], found) if m is not None)
    # PRESS chose these: the advice is not PRESS again (review r216 finding 3)
    assert summary["parameter_selection"] == "press"
    assert "PRESS kept these on too few poses" in text and "--model offsets" in text
    assert "--parameter-selection press" not in text


@needs_data
def test_tiago_documented_command_does_not_warn_of_a_worse_validation(tiago_runs):
    summary, _, _ = tiago_runs["doc"]
    assert summary["rms_after"]["position_mm"] < summary["rms_before"]["position_mm"]
    assert not any("validates worse than its start" in w for w in summary["warnings"])


def test_simulated_rows_past_the_training_range_are_named_with_their_own_rms(irb6600):
    """30 noisy poses in the middle quarter of each joint's range; 20 noise-free held-out
    poses, the first 10 inside the identification poses' range, the others over 80 % of the
    limits: the named rows are those past the range computed here, and the split RMS that
    of the true errors (true position minus the calibrated model's)."""
    rng = np.random.default_rng(11)
    lower, upper = irb6600.chain.lower, irb6600.chain.upper
    middle = (lower + upper) / 2
    train = rng.uniform(middle + 0.25 * (lower - middle), middle + 0.25 * (upper - middle),
                        (30, 6))
    inside = rng.uniform(train.min(axis=0), train.max(axis=0), (10, 6))
    far = rng.uniform(0.8 * lower, 0.8 * upper, (10, 6))
    held_out = np.vstack([inside, far])
    true = table_5_1_robot(ParameterSpace.build(irb6600.chain))
    data = ck.simulate_measurements(irb6600, train, true, rng=rng, sigma_position_m=2.5e-4,
                                    sigma_rotation_rad=1e-3)
    validation = ck.simulate_measurements(irb6600, held_out, true)
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(model="thesis"),
                              validation=validation, warn=False)
    summary = calibration.summary()
    block = summary["extrapolation"]
    # lines of API data: 2, 3, ... (a file's, header on line 1)
    expected = lines_past(train, held_out)
    assert expected and set(expected) <= set(range(12, 22))  # none of the 10 inside
    assert block["past_range"]["lines"] == expected
    assert [calibration.validation_data.line_numbers[i] for i in
            calibration.past_range_rows] == expected
    model = calibration.model()
    truth_mm = {line: 1e3 * float(np.linalg.norm(model.fk(q).translation - p[0]))
                for line, q, p in zip(validation.line_numbers, held_out, validation.positions)}
    assert block["validation_error_mm"] == pytest.approx(
        [truth_mm[line] for line in block["validation_lines"]], rel=1e-6, abs=1e-9)
    past, inside_rms = split_rms(block, expected)
    assert past == pytest.approx(rms([truth_mm[line] for line in expected]), rel=1e-6)
    assert block["past_range"]["rms_after"]["position_mm"] == pytest.approx(past, rel=1e-9)
    assert block["in_range"]["rms_after"]["position_mm"] == pytest.approx(inside_rms, rel=1e-9)
    assert past > 2 * inside_rms  # the calibration extrapolates there
    assert any(f"{len(expected)} of the 20 validation rows" in w for w in calibration.warnings)


@needs_data
@pytest.mark.parametrize("name, warned", [("first15", True), ("doc", False)])
def test_press_on_few_postures_says_its_choice_is_a_poor_guide(tiago_runs, name, warned):
    """15 postures (45 equations): PRESS kept 22 parameters, more than one per 3 equations,
    and validated worse than the registration alone; the warning says its leave-one-out
    over so few poses is a poor guide. The documented 37 postures (111 equations, 20
    parameters) get none."""
    summary, _, _ = tiago_runs[name]
    equations = 3 * summary["n_poses_identification"]
    found = [w for w in summary["warnings"] if w.startswith("PRESS kept ")]
    assert (summary["n_parameters"] * 3 > equations) == warned
    assert found == ([f"PRESS kept {summary['n_parameters']} parameters from {equations} "
                      f"equations ({summary['n_poses_identification']} poses), more than one "
                      "per 3: leaving one pose out of so few is a poor guide to which "
                      "parameters generalise; compare with the complete model (no "
                      "--parameter-selection) on held-out poses, or measure more poses"]
                     if warned else [])
