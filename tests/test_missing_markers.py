"""Markers not seen in some poses (an empty or NaN cell: a camera's dropout) give no
equations, and the rest of the pose is used.

The truth is a second formulation of the same equations with no marker missing: a pose
whose markers are split over two lines of the same joints (markers 1, 2 on one, 3, 4 on the
other, the rest of each line empty) gives exactly the equations of the pose on one line. So
every estimate, standard error, degree of freedom and RMS of the split file must equal the
whole file's; the split file's fit sees only masked rows."""

from __future__ import annotations

import csv
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.errors import InputError
from calibkit.measurements import MeasurementKind, MeasurementSet
from tests.helpers import shared_data_missing

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
URDF = str(DATA / "tiago_48_schunk.urdf")
TRAIN = DATA / "qualisys_2021-11-30_static_postures.csv"
VALIDATE = DATA / "qualisys_2021-11-26_static_postures.csv"
COMMON = ["--robot", URDF, "--base", "base_link", "--tip", "wrist_ft_tool_link",
          "--length-unit", "m", "--sigma-pos", "0.3", "--no-report"]
MARKER_COLUMNS = {k: [f"{a}{k}" for a in "xyz"] for k in range(1, 5)}

pytestmark = pytest.mark.skipif(shared_data_missing(DATA), reason="shared TIAGo data not present")


def read_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    rows = list(csv.reader(path.open(newline="")))
    return rows[0], rows[1:]


def write_rows(path: Path, header: list[str], rows: list[list[str]]) -> Path:
    with path.open("w", newline="") as f:
        csv.writer(f).writerows([header, *rows])
    return path


def blanked(header: list[str], row: list[str], markers) -> list[str]:
    """``row`` with the cells of ``markers`` empty."""
    out = list(row)
    for k in markers:
        for column in MARKER_COLUMNS[k]:
            out[header.index(column)] = ""
    return out


def split_file(source: Path, target: Path, every: int = 3, nan: bool = False) -> Path:
    """Every ``every``-th pose on two lines: markers 1, 2 on the first, 3, 4 on the second
    (the other cells empty, or "nan")."""
    header, rows = read_rows(source)
    out = []
    for i, row in enumerate(rows):
        if i % every:
            out.append(row)
            continue
        first, second = blanked(header, row, (3, 4)), blanked(header, row, (1, 2))
        if nan:
            first = [c if c else "nan" for c in first]
            second = [c if c else "NaN" for c in second]
        out += [first, second]
    return write_rows(target, header, out)


def identify(tmp_path: Path, name: str, measurements: Path, *options: str) -> Path:
    out = tmp_path / name
    assert main(["identify", *COMMON, "--measurements", str(measurements), "--validate",
                 str(VALIDATE), *options, "--out", str(out)]) == 0
    return out


def parameters(out: Path) -> dict[str, tuple[float, float]]:
    rows = list(csv.DictReader((out / "parameters.csv").open()))
    return {r["name"]: (float(r["identified"]), float(r["std_error"])) for r in rows
            if r["identifiable"] == "I"}


@pytest.mark.parametrize("options", [("--model", "thesis"),
                                     ("--model", "complete", "--variance-factor", "a-priori"),
                                     ("--model", "offsets"),
                                     ("--model", "offsets", "--loss", "huber")],
                         ids=["thesis", "complete-a-priori", "offsets", "huber"])
def test_a_pose_split_over_two_lines_is_the_same_fit(tmp_path, options):
    whole = identify(tmp_path, "whole", TRAIN, "--markers", "1,2,3,4", *options)
    split = identify(tmp_path, "split", split_file(TRAIN, tmp_path / "split.csv"),
                     "--markers", "1,2,3,4", *options)
    a, b = parameters(whole), parameters(split)
    assert a.keys() == b.keys() and len(a) > 20
    robust = "--loss" in options
    for name in a:
        # to 1e-7 of the value; a robust fit's to 1e-9 of its standard error where that is
        # larger (base_x and the markers' y trade off along a valley 1000 mm wide on TIAGo:
        # the rows' order moves the robust fit's end along it by 1e-7 mm, 1e-10 standard
        # errors, which a tighter ftol/xtol does not shrink; least squares agree to 1e-12)
        assert b[name][0] == pytest.approx(
            a[name][0], rel=1e-7, abs=max(1e-9, 1e-9 * a[name][1]) if robust else 1e-9), name
        assert b[name][1] == pytest.approx(a[name][1], rel=1e-6), name  # std: same dof
    sa, sb = (json.loads((o / "summary.json").read_text()) for o in (whole, split))
    assert sb["n_poses_identification"] == sa["n_poses_identification"] + 13
    assert sb["variance_factor"] == pytest.approx(sa["variance_factor"], rel=1e-7)
    for key in ("rms_identification_after", "rms_per_marker_identification_after",
                "rms_after"):
        for entry, value in sa[key].items():
            assert sb[key][entry] == pytest.approx(value, rel=1e-7), (key, entry)
    for entry in ("training_position_rms_mm", "noise_predicted_position_rms_mm",
                  "unexplained_position_rms_mm", "ratio"):
        assert sb["model_error"][entry] == pytest.approx(sa["model_error"][entry], rel=1e-7)
    # the complete model's F test (offsets only: not of a robust fit, nor the complete one)
    check = sa["model_error"]["complete_model"]
    assert (check is not None) == (options == ("--model", "offsets"))
    if check is not None:
        for entry in ("extra_parameters", "f_statistic", "p_value",
                      "predicted_position_rms_mm"):
            assert sb["model_error"]["complete_model"][entry] == pytest.approx(
                check[entry], rel=1e-6), entry
    assert sb["points_not_seen_identification"] == {"marker1": 13, "marker2": 13,
                                                    "marker3": 13, "marker4": 13}
    assert sa["points_not_seen_identification"] == {f"marker{k}": 0 for k in range(1, 5)}


def test_nan_cells_are_markers_not_seen_too(tmp_path):
    whole = identify(tmp_path, "whole", TRAIN, "--markers", "1,2,3,4", "--model", "offsets")
    split = identify(tmp_path, "split", split_file(TRAIN, tmp_path / "nan.csv", every=5,
                                                   nan=True),
                     "--markers", "1,2,3,4", "--model", "offsets")
    a, b = parameters(whole), parameters(split)
    for name in a:
        assert b[name][0] == pytest.approx(a[name][0], rel=1e-7, abs=1e-9), name


def test_a_held_out_pose_split_over_two_lines_validates_the_same(tmp_path):
    """The validation RMS, per marker too, is over the points seen."""
    split_validation = split_file(VALIDATE, tmp_path / "val.csv", every=2)
    out = tmp_path / "v"
    assert main(["identify", *COMMON, "--measurements", str(TRAIN), "--markers", "1,2,3,4",
                 "--model", "thesis", "--validate", str(split_validation),
                 "--out", str(out)]) == 0
    whole = identify(tmp_path, "whole", TRAIN, "--markers", "1,2,3,4", "--model", "thesis")
    sa, sb = (json.loads((o / "summary.json").read_text()) for o in (whole, out))
    for key in ("rms_after", "rms_before", "rms_per_marker_after"):
        for entry, value in sa[key].items():
            assert sb[key][entry] == pytest.approx(value, rel=1e-9), (key, entry)
    assert sb["points_not_seen_validation"]["marker1"] == 31
    # the per-pose prediction of the split lines is their pose's (the same joints)
    lines = sb["extrapolation"]["validation_lines"]
    errors = dict(zip(lines, sb["extrapolation"]["validation_error_mm"]))
    assert len(lines) == 62 + 31 and all(np.isfinite(list(errors.values())))


def test_markers_not_seen_cost_accuracy_only_as_their_equations_do(tmp_path):
    """A fifth of the marker cells dropped at random (this draw: 26 of 148 points, in 21 of
    the 37 lines): the fit uses the rest, and validates within 10 % of the whole file
    (4.20 mm; this draw 3.98 mm). Leaving out every line with a dropout instead keeps 16
    poses, which validate at 5.97 mm."""
    header, rows = read_rows(TRAIN)
    rng = np.random.default_rng(3)
    dropped = [blanked(header, row, [k for k in range(1, 5) if rng.random() < 0.2] or ())
               for row in rows]
    out = identify(tmp_path, "drop", write_rows(tmp_path / "drop.csv", header, dropped),
                   "--markers", "1,2,3,4", "--model", "thesis")
    whole = identify(tmp_path, "whole", TRAIN, "--markers", "1,2,3,4", "--model", "thesis")
    sa, sb = (json.loads((o / "summary.json").read_text()) for o in (whole, out))
    unseen = sum(sb["points_not_seen_identification"].values())
    assert 20 <= unseen <= 40
    assert sb["rms_after"]["position_mm"] == pytest.approx(sa["rms_after"]["position_mm"],
                                                           rel=0.1)


def test_a_line_that_sees_no_marker_is_left_out_with_a_warning(tmp_path, capsys):
    header, rows = read_rows(TRAIN)
    rows[4] = blanked(header, rows[4], (1, 2, 3, 4))
    path = write_rows(tmp_path / "blind.csv", header, rows)
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    data = ck.read_measurements(path, robot, length_unit="m")
    assert len(data) == len(rows) - 1 and 6 not in data.line_numbers
    assert data.line_numbers[:5] == (2, 3, 4, 5, 7) and data.lines_seeing_no_marker == (6,)
    np.testing.assert_array_equal(data.joints[4], [float(c) for c in rows[5][12:20]])
    # named on stderr, in summary.json (its warnings and the whole list) and the API's
    out = tmp_path / "out"
    assert main(["identify", *COMMON, "--measurements", str(path), "--markers", "1,2,3,4",
                 "--model", "offsets", "--out", str(out)]) == 0
    expected = f"{path}: line 6 sees none of the markers 1, 2, 3, 4; left out"
    assert expected in capsys.readouterr().err
    summary = json.loads((out / "summary.json").read_text())
    assert expected in summary["warnings"]
    assert summary["lines_seeing_no_marker_identification"] == [6]
    calibration = ck.identify(robot, data, ck.IdentifyOptions(model="offsets"), warn=False)
    assert expected in calibration.warnings
    # calibrate's held-out split: the file's own lines, the blind one in neither file
    assert main(["calibrate", *COMMON, "--measurements", str(path), "--select", "25",
                 "--model", "offsets", "--out", str(tmp_path / "cal")]) == 0
    written = [read_rows(tmp_path / "cal" / name)[1] for name in ("selected.csv",
                                                                 "validation.csv")]
    assert sorted(map(tuple, written[0] + written[1])) == sorted(
        tuple(r) for i, r in enumerate(rows) if i != 4)
    summary = json.loads((tmp_path / "cal" / "summary.json").read_text())
    assert summary["lines_seeing_no_marker_identification"] == [6]
    assert summary["lines_seeing_no_marker_validation"] == []
    # the selection's file lines are selected.csv's rows; view finds them among its rows
    from calibkit.cli.view import _selection_rows

    lines = summary["selection"]["lines"]
    assert sorted(tuple(rows[line - 2]) for line in lines) == sorted(map(tuple, written[0]))
    assert any(line > 6 for line in lines) and 6 not in lines
    picked = _selection_rows(str(tmp_path / "cal" / "summary.json"), len(data),
                             data.line_numbers)
    joints = [header.index(c) for c in header if c.endswith("_joint")]
    np.testing.assert_allclose(data.joints[list(picked)],
                               [[float(rows[line - 2][j]) for j in joints] for line in lines])
    # ... and among a joints file's rows, which keep the blind line (view --joints)
    every_line = tuple(range(2, 2 + len(rows)))
    assert _selection_rows(str(tmp_path / "cal" / "summary.json"), len(rows),
                           every_line) == tuple(line - 2 for line in lines)


def test_every_line_blind_is_an_error(tmp_path, capsys):
    header, rows = read_rows(TRAIN)
    path = write_rows(tmp_path / "blind.csv", header,
                      [blanked(header, row, (1, 2)) for row in rows])
    assert main(["identify", *COMMON, "--measurements", str(path), "--markers", "1,2",
                 "--out", str(tmp_path / "o")]) == 2
    assert "no line sees any of the markers 1, 2" in capsys.readouterr().err


def test_a_held_out_file_that_never_sees_a_marker_validates_the_others(tmp_path):
    """Its offset comes from the identification: the held-out RMS is over the markers it
    saw, and the per-marker table has no row for the other (no NaN)."""
    header, rows = read_rows(VALIDATE)
    path = write_rows(tmp_path / "val.csv", header,
                      [blanked(header, row, (4,)) for row in rows])
    out = tmp_path / "o"
    assert main(["identify", *COMMON[:-1], "--measurements", str(TRAIN), "--validate",
                 str(path), "--model", "thesis", "--out", str(out)]) == 0  # with its report
    summary = json.loads((out / "summary.json").read_text())
    whole = identify(tmp_path, "whole", TRAIN, "--model", "thesis")
    reference = json.loads((whole / "summary.json").read_text())
    assert set(summary["rms_per_marker_after"]) == {"marker1", "marker2", "marker3"}
    for k in (1, 2, 3):
        assert summary["rms_per_marker_after"][f"marker{k}"] == pytest.approx(
            reference["rms_per_marker_after"][f"marker{k}"], rel=1e-9)
    report = (out / "report.html").read_text()
    assert "marker 3 (mm)" in report and "marker 4 (mm)" not in report
    assert not re.search(r">\s*nan\s*<", report, re.IGNORECASE)  # no table cell


def test_the_api_refuses_identification_data_that_never_see_a_marker():
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    data = ck.read_measurements(TRAIN, robot, length_unit="m")
    seen = np.ones((len(data), 4), dtype=bool)
    seen[:, 3] = False
    never = MeasurementSet(**{**vars(data), "seen": seen})
    with pytest.raises(InputError, match="marker 4 is seen in no line"):
        ck.identify(robot, never, warn=False)
    # the identification itself, as calibrate's selections and PRESS's trials call it
    from calibkit.identification.identify import identify as identify_chain

    with pytest.raises(InputError, match="marker 4 is seen in no pose"):
        identify_chain(robot.chain, never)


def test_a_marker_seen_in_no_line_is_an_error(tmp_path, capsys):
    header, rows = read_rows(TRAIN)
    path = write_rows(tmp_path / "never.csv", header,
                      [blanked(header, row, (3,)) for row in rows])
    assert main(["identify", *COMMON, "--measurements", str(path), "--model", "offsets",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "never.csv" in err and "marker 3 is seen in no line" in err and "--markers" in err
    assert not (tmp_path / "o").exists()
    # without it, the file is used
    assert main(["identify", *COMMON, "--measurements", str(path), "--markers", "1,2,4",
                 "--model", "offsets", "--out", str(tmp_path / "o")]) == 0


def test_one_empty_cell_of_a_seen_marker_is_an_error(tmp_path, capsys):
    header, rows = read_rows(TRAIN)
    rows[2][header.index("y2")] = ""
    path = write_rows(tmp_path / "partial.csv", header, rows)
    assert main(["identify", *COMMON, "--measurements", str(path), "--model", "offsets",
                 "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert "partial.csv" in err and "line 4" in err and "y2" in err
    assert "empty cell beside x2, z2" in err and "all of x2, y2, z2 empty" in err
    assert "Traceback" not in err


def test_written_measurements_read_back_with_the_same_markers_not_seen(tmp_path):
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    data = ck.read_measurements(split_file(TRAIN, tmp_path / "s.csv"), robot,
                                length_unit="m")
    assert data.seen is not None and int((~data.seen).sum()) == 52  # 13 poses, 2 lines
    ck.write_measurements(tmp_path / "back.csv", data, robot)
    text = (tmp_path / "back.csv").read_text()
    assert "nan" not in text.lower() and ",,," in text  # empty cells, as read
    back = ck.read_measurements(tmp_path / "back.csv", robot)
    np.testing.assert_array_equal(back.seen, data.seen)
    np.testing.assert_allclose(back.positions[back.seen], data.positions[data.seen],
                               rtol=1e-12)


def test_the_api_takes_nan_positions_as_markers_not_seen():
    joints = np.zeros((2, 3))
    positions = np.array([[[0.1, 0.2, 0.3], [np.nan] * 3], [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]])
    data = MeasurementSet("api", joints, MeasurementKind.POSITION, positions, None,
                          np.full((2, 3), 1e-4), None, (1, 2), (2, 3))
    np.testing.assert_array_equal(data.seen, [[True, False], [True, True]])
    assert data.n_points == 3 and data.n_equations == 9
    assert data.subset([0]).n_points == 1 and data.subset([1]).seen is None
    with pytest.raises(ck.InvalidOption, match="positions"):  # one coordinate missing
        MeasurementSet("api", joints, MeasurementKind.POSITION,
                       np.where(np.arange(3) == 1, np.nan, positions), None,
                       np.full((2, 3), 1e-4), None, (1, 2), (2, 3))
    with pytest.raises(ck.InvalidOption, match="seen"):  # a pose that saw nothing
        MeasurementSet("api", joints, MeasurementKind.POSITION, positions, None,
                       np.full((2, 3), 1e-4), None, (1, 2), (2, 3),
                       seen=np.array([[False, False], [True, True]]))


def test_the_residual_rows_of_a_marker_not_seen_are_zero_in_value_and_jacobian(tmp_path):
    """Against the problem with the marker present: the seen rows are the same numbers,
    the unseen ones zero (weighted and not)."""
    from calibkit.identification.problem import CalibrationProblem, ParameterSpace

    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    whole = ck.read_measurements(TRAIN, robot, length_unit="m")
    seen = np.ones((len(whole), 4), dtype=bool)
    seen[::4, 2] = False
    masked = MeasurementSet(**{**vars(whole), "seen": seen})
    space = ParameterSpace.build(robot.chain, whole.marker_ids)
    values = space.table.nominal_vector() if hasattr(space.table, "nominal_vector") else \
        np.array([p.nominal for p in space.table])
    values[space.marker_start:] = 0.05
    rows = np.repeat(seen, 3, axis=1).ravel()
    for weighted in (False, True):
        a = CalibrationProblem(space, whole)
        b = CalibrationProblem(space, masked)
        ra, ja = a.weighted(values, True) if weighted else a.residuals(values, True)
        rb, jb = b.weighted(values, True) if weighted else b.residuals(values, True)
        np.testing.assert_array_equal(rb[rows], ra[rows])
        np.testing.assert_array_equal(jb[rows], ja[rows])
        assert not rb[~rows].any() and not jb[~rows].any()
    assert b.n_equations == a.n_rows - 3 * int((~seen).sum())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ck.read_measurements(TRAIN, robot, length_unit="m")  # no dropout: no warning


def test_a_pose_file_with_an_empty_cell_is_still_an_error(tmp_path, irb6600):
    """Full poses need every value: an empty x is refused, naming its line and column."""
    joints = np.tile(np.linspace(-0.3, 0.3, 6), (4, 1)) * np.arange(1, 5)[:, None]
    data = ck.simulate_measurements(irb6600, joints, kind="pose")
    ck.write_measurements(tmp_path / "pose.csv", data, irb6600)
    header, rows = read_rows(tmp_path / "pose.csv")
    rows[1][header.index("x")] = ""
    write_rows(tmp_path / "pose.csv", header, rows)
    with pytest.raises(InputError, match=r"pose\.csv, line 3, column 'x': expected a position"):
        ck.read_measurements(tmp_path / "pose.csv", irb6600)


def test_a_held_out_pose_with_a_marker_not_seen_is_judged_on_its_rows(ur5):
    """A held-out pose that saw one of three markers has 3 rows: its statistic is F(3, dof)
    over those. A 6.3-sigma blunder there (r^T r about 45 sigma^2) is past F(3)'s limit
    (37 sigma^2 at 327 degrees of freedom) but not past the 9 rows' (54) that counting the
    unseen markers' zero rows would take; the same blunder on a pose that saw all three
    stays below its 9 rows' limit."""
    markers = [(0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    sigma = 5e-5
    joints = ck.candidate_poses(ur5, 50, seed=11).joints
    data = ck.simulate_measurements(ur5, joints, kind=ck.MeasurementKind.POSITION,
                                    markers_m=markers, sigma_position_m=sigma,
                                    rng=np.random.default_rng(5))
    train, held = data.subset(np.arange(40)), data.subset(np.arange(40, 50))
    positions = np.array(held.positions)
    positions[3, 0, 0] += 6.3 * sigma  # pose 3's marker 1, along x
    positions[6, 0, 0] += 6.3 * sigma  # pose 6's too: it sees all three
    seen = np.zeros((10, 3), dtype=bool)
    seen[:, 0] = True
    seen[6] = True
    held = MeasurementSet(**{**vars(held), "positions": positions, "seen": seen})
    calibration = ck.identify(ur5, train, ck.IdentifyOptions(model="complete"),
                              base_known=True, validation=held, warn=False)
    outliers = calibration.validation_outliers
    assert outliers is not None
    assert outliers.lines == (held.line_numbers[3],)


def test_a_held_out_pose_split_over_two_lines_keeps_its_error_and_standard_error():
    """Per held-out line, the position error and the predicted standard error are RMS over
    the points it saw: for a pose split into lines A (markers 1, 2) and B (3, 4),
    e_A^2 + e_B^2 = 2 e^2 and s_A^2 + s_B^2 = 2 s^2 of the pose on one line."""
    import tempfile

    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    train = ck.read_measurements(TRAIN, robot, length_unit="m", sigma_position_m=3e-4)
    with tempfile.TemporaryDirectory() as folder:
        split_path = split_file(VALIDATE, Path(folder) / "val.csv", every=2)
        held = {"whole": ck.read_measurements(VALIDATE, robot, length_unit="m",
                                              sigma_position_m=3e-4),
                "split": ck.read_measurements(split_path, robot, length_unit="m",
                                              sigma_position_m=3e-4)}
    found = {}
    for name, validation in held.items():
        calibration = ck.identify(robot, train, ck.IdentifyOptions(model="thesis"),
                                  validation=validation, warn=False)
        found[name] = calibration.extrapolation
    whole, split = found["whole"], found["split"]
    k = 0
    for i in range(len(whole.pose_error_mm)):
        if i % 2:
            assert split.pose_error_mm[k] == pytest.approx(whole.pose_error_mm[i], rel=1e-9)
            k += 1
            continue
        for values in ("pose_error_mm", "pose_std_mm"):
            a, b = getattr(split, values)[k:k + 2]
            assert a ** 2 + b ** 2 == pytest.approx(2 * getattr(whole, values)[i] ** 2,
                                                    rel=1e-9), (values, i)
        k += 2
    assert k == len(split.pose_error_mm) == 93


def test_the_extrapolation_rms_is_over_the_points_seen_as_the_summarys():
    """Held-out poses that saw different numbers of markers: the extrapolation block's
    validation RMS is the summary's (over points), not a mean over poses."""
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    train = ck.read_measurements(TRAIN, robot, length_unit="m", sigma_position_m=3e-4)
    whole = ck.read_measurements(VALIDATE, robot, length_unit="m", sigma_position_m=3e-4)
    rng = np.random.default_rng(7)
    seen = rng.random((len(whole), 4)) > 0.4
    seen[~seen.any(axis=1), 0] = True
    held = MeasurementSet(**{**vars(whole), "seen": seen})
    calibration = ck.identify(robot, train, validation=held, warn=False)
    extrapolated = calibration.extrapolation
    assert extrapolated.rms_mm == pytest.approx(calibration.validation_rms()["position_mm"],
                                                rel=1e-12)
    kept = ~extrapolated.flagged
    assert kept.sum() < len(held)
    without = ck.identify(robot, train, validation=held.subset(np.flatnonzero(kept)),
                          warn=False).validation_rms()["position_mm"]
    assert extrapolated.rms_without_mm == pytest.approx(without, rel=1e-12)


def test_a_marker_seen_in_one_or_two_poses_is_named(tmp_path):
    """Its offset is fitted through its one pose's point exactly (a training RMS of 1e-13
    mm), while it validates like the others' millimetres; two poses: named too; three:
    not."""
    header, rows = read_rows(TRAIN)
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    validation = ck.read_measurements(VALIDATE, robot, length_unit="m",
                                      sigma_position_m=3e-4)
    found = {}
    for count in (1, 2, 3):
        path = write_rows(tmp_path / f"m{count}.csv", header,
                          [row if i < count else blanked(header, row, (4,))
                           for i, row in enumerate(rows)])
        data = ck.read_measurements(path, robot, length_unit="m", sigma_position_m=3e-4)
        calibration = ck.identify(robot, data, validation=validation, warn=False)
        found[count] = calibration
        warned = [w for w in calibration.warnings if "only: its offset" in w]
        if count == 3:
            assert not warned
            continue
        lines = ", ".join(str(line) for line in range(2, 2 + count))
        assert warned == [f"{path}: of the 37 identification poses, marker 4 in {count} "
                          f"(line{'s' if count > 1 else ''} {lines}) only: its offset is "
                          "fitted through so few points that its training RMS says little "
                          "of it (through one pose's, exactly); measure it in more poses, "
                          "or leave it out (`markers`)"]
    one = found[1]
    training = one.summary()["rms_per_marker_identification_after"]["marker4"]
    assert training < 1e-6 < 1.0 < one.summary()["rms_per_marker_after"]["marker4"]


def test_too_few_equations_count_the_poses_needed_at_the_markers_seen(tmp_path, capsys):
    """12 poses that each saw one of four markers: 36 equations for 42 parameters; at 3
    equations a pose, 15 poses are needed (not the 4 that four markers a pose would
    need)."""
    header, rows = read_rows(TRAIN)
    path = write_rows(tmp_path / "few.csv", header,
                      [blanked(header, row, [k for k in range(1, 5) if k != 1 + i % 4])
                       for i, row in enumerate(rows[:12])])
    assert main(["identify", *COMMON, "--measurements", str(path), "--model", "thesis",
                 "--out", str(tmp_path / "o")]) == 3
    err = capsys.readouterr().err
    assert "12 poses give 36 equations for 42 identifiable parameters" in err
    assert "at least 15 poses are needed" in err


def test_a_held_out_file_without_a_markers_columns_validates_the_others(tmp_path, capsys):
    """Review r218 F5: a held-out file without marker 4's columns was refused, the same file
    with them empty validated markers 1-3. Missing columns are markers not seen too: every
    validation number is the empty cells' (and markers 1-3 validate as in the whole file).
    A held-out file with none of the identification's markers' columns is an error, and an
    identification file must have every marker it names."""
    header, rows = read_rows(VALIDATE)
    keep = [i for i, c in enumerate(header) if c not in MARKER_COLUMNS[4]]
    cut = write_rows(tmp_path / "val3.csv", [header[i] for i in keep],
                     [[row[i] for i in keep] for row in rows])
    empty = write_rows(tmp_path / "empty4.csv", header,
                       [blanked(header, row, (4,)) for row in rows])
    found = {}
    for name, path in (("cut", cut), ("empty", empty)):
        out = tmp_path / name
        assert main(["identify", *COMMON, "--measurements", str(TRAIN), "--validate",
                     str(path), "--model", "thesis", "--out", str(out)]) == 0
        found[name] = json.loads((out / "summary.json").read_text())
    capsys.readouterr()
    assert [w.replace(str(cut), "V") for w in found["cut"]["warnings"]] == \
        [w.replace(str(empty), "V") for w in found["empty"]["warnings"]]
    for key in ("rms_after", "rms_before", "rms_per_marker_after", "points_not_seen_validation",
                "n_poses_validation", "validation_outliers"):
        assert found["cut"][key] == found["empty"][key], key
    assert found["cut"]["points_not_seen_validation"]["marker4"] == len(rows)
    whole = identify(tmp_path, "whole", TRAIN, "--model", "thesis")
    reference = json.loads((whole / "summary.json").read_text())["rms_per_marker_after"]
    for k in (1, 2, 3):
        assert found["cut"]["rms_per_marker_after"][f"marker{k}"] == pytest.approx(
            reference[f"marker{k}"], rel=1e-9)
    capsys.readouterr()
    assert main(["identify", *COMMON, "--measurements", str(TRAIN), "--markers", "4",
                 "--validate", str(cut), "--out", str(tmp_path / "o4")]) == 2
    err = capsys.readouterr().err
    assert err == (f"error: {cut}: the identification's markers 4: the file has the columns "
                   "of none of them (no x4, y4, z4); markers in the file: 1, 2, 3\n")
    assert main(["identify", *COMMON, "--measurements", str(cut), "--markers", "1,2,3,4",
                 "--out", str(tmp_path / "o")]) == 2
    assert capsys.readouterr().err == (f"error: {cut}: --markers: no columns x4, y4, z4; "
                                       "markers in the file: 1, 2, 3\n")
    # the API reads it alike with held_out (and refuses it without)
    robot = ck.load_robot(URDF, base="base_link", tip="wrist_ft_tool_link")
    sets = [ck.read_measurements(path, robot, length_unit="m", markers=[1, 2, 3, 4],
                                 held_out=True) for path in (cut, empty)]
    np.testing.assert_array_equal(sets[0].positions, sets[1].positions)
    np.testing.assert_array_equal(sets[0].seen, sets[1].seen)
    with pytest.raises(ck.InputError, match="`markers`: no columns x4, y4, z4"):
        ck.read_measurements(cut, robot, length_unit="m", markers=[1, 2, 3, 4])
    with pytest.raises(ck.InvalidOption, match="`held_out` must be False without `markers`"):
        ck.read_measurements(cut, robot, length_unit="m", held_out=True)


def test_a_line_left_out_needs_no_sigmas_but_a_line_used_does(tmp_path, capsys):
    """A tracker that saw no marker leaves the line's sigma cells empty too: the line is left
    out, its sigmas unread; an empty sigma on a line that saw a marker is still an error."""
    example = Path(__file__).resolve().parents[1] / "examples" / "ur5" / "measurements.csv"
    header, rows = read_rows(example)
    rows[5] = [("" if c in ("x1", "y1", "z1", "x2", "y2", "z2", "x3", "y3", "z3", "sx", "sy",
                            "sz") else v) for c, v in zip(header, rows[5])]
    path = write_rows(tmp_path / "m.csv", header, rows)
    ur5 = ck.load_robot("ur5")
    data = ck.read_measurements(path, ur5)
    assert data.lines_seeing_no_marker == (7,) and len(data) == len(rows) - 1
    whole = ck.read_measurements(example, ur5)
    np.testing.assert_array_equal(data.sigma_position, np.delete(whole.sigma_position, 5, 0))
    rows[6][header.index("sy")] = ""
    write_rows(path, header, rows)
    assert main(["identify", "--robot", "ur5", "--measurements", str(path), "--no-report",
                 "--out", str(tmp_path / "o")]) == 2
    assert "line 8, column 'sy': expected a standard deviation" in capsys.readouterr().err
