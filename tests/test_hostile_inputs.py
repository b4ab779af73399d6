"""Bad input is one ``error:`` line and exit status 2, never a traceback, a partial output or
a silent wrong result (issue #16); interrupts are one line too."""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.io.parameters_csv import format_parameters
from tests.golden_run import strip_seconds
from tests.helpers import SIX_AXES, six_axis_urdf

SHARED = Path(__file__).resolve().parents[2] / "shared"


def run(args, capsys):
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.err


def one_error_line(err: str) -> bool:
    return err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err


def rewrite_column(source: Path, target: Path, column: str, function) -> Path:
    lines = source.read_text().splitlines()
    header = lines[0].split(",")
    k = header.index(column)
    rows = []
    for line in lines[1:]:
        cells = line.split(",")
        cells[k] = function(cells[k])
        rows.append(",".join(cells))
    target.write_text("\n".join([lines[0], *rows]) + "\n")
    return target


def test_no_arguments_is_one_line(capsys):
    status, err = run([], capsys)
    assert status == 2 and one_error_line(err) and "calibkit --help" in err


def test_an_option_value_with_a_line_break_stays_on_one_line(tmp_path, capsys):
    status, err = run(["simulate", "--noise", "N1\nN2", "--out", tmp_path / "s"], capsys)
    assert status == 2 and one_error_line(err) and "N1\\nN2" in err


def test_a_file_name_that_is_not_utf8_is_shown_by_its_bytes(tmp_path, capsys):
    """A name's undecodable byte (held by Python as a lone surrogate, printed as \\udcff)
    is shown as \\xff; its UTF-8 characters stay as they are."""
    name = os.fsdecode(b"bad\xff\xc3\xa9.csv")
    status, err = run(["fk", "--joints", tmp_path / name, "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err) and "bad\\xff\u00e9.csv: file not found" in err


@pytest.mark.parametrize("text, expected", [
    ("1_0", "'1_0'"), ("\u0661\u0660", "expected a joint value"), ("1e400", "'1e400'"),
    ("0x10", "'0x10'"), ("inf", "'inf'"),
])
def test_only_ascii_decimal_numbers_in_files(text, expected, tmp_path, capsys):
    joints = tmp_path / "j.csv"
    joints.write_text(f"q1,q2,q3,q4,q5,q6\n0,{text},0,0,0,0\n", encoding="utf-8")
    status, err = run(["fk", "--joints", joints, "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err) and "line 2, column 'q2'" in err
    assert expected in err and not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("value", ["1_0", "\u0661\u0660", "nan", "-1"])
def test_only_ascii_decimal_numbers_in_options(value, workspace, tmp_path, capsys):
    status, err = run(["identify", "--measurements", workspace / "sel.csv",
                       "--outlier-threshold", value, "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "--outlier-threshold" in err


def test_warn_mm_must_be_a_non_negative_number(tmp_path, capsys):
    guides = tmp_path / "g.csv"
    guides.write_text("point,x,y,z\nPr1,282.8427,282.8427,110.5\nPr2,-282.8427,282.8427,110.5\n"
                      "Pr3,-282.8427,-282.8427,110.5\n")
    for value in ("nan", "-0.1"):
        status, err = run(["register", "--guides", guides, "--warn-mm", value, "--out",
                           tmp_path / "r.json"], capsys)
        assert status == 2 and one_error_line(err) and "--warn-mm" in err
    assert run(["register", "--guides", guides, "--out", tmp_path / "r.json"], capsys)[0] == 0
    json.loads((tmp_path / "r.json").read_text(), parse_constant=_no_constants)


def _no_constants(name):
    raise AssertionError(f"{name} in a JSON output")


@pytest.mark.parametrize("config, option", [
    ("[select]\ncount = [1, 2]\n", "[select] count: expected a number or a text, got an array"),
    ("[select]\ncount = 2.5\n", "[select] count: "),
    ("[select]\nsigma-pos = \"0.05mm\"\n", "[select] sigma-pos: "),
    ("[select]\ncount = true\n", "[select] count: expected a number or a text, got a boolean"),
    ("[select]\nmodel = 1979-05-27\n", "[select] model: expected a number or a text, got date"),
    ("[select]\nmodel = \"bogus\"\n", "[select] model: 'bogus' is not one of"),
])
def test_config_values_of_the_wrong_type(config, option, workspace, tmp_path, capsys):
    """Each names the config file and its key (click named the flag, which the user never
    typed, and showed Python's repr: datetime.date(1979, 5, 27))."""
    path = tmp_path / "run.toml"
    path.write_text(config)
    status, err = run(["--config", path, "select", "--candidates",
                       workspace / "base" / "candidates.csv", "--count", "30", "--out",
                       tmp_path / "s.csv"] if "count" not in config else
                      ["--config", path, "select", "--candidates",
                       workspace / "base" / "candidates.csv", "--out", tmp_path / "s.csv"],
                      capsys)
    assert status == 2 and one_error_line(err) and f"{path}: {option}" in err, err


@pytest.mark.parametrize("config, expected", [
    ("[identify]\nbase-known = 1\n",
     "[identify] base-known: expected true or false, got a number"),
    ("[identify]\nmeasurements = 5\n",
     "[identify] measurements: expected a file name, got a number"),
    ("[identify]\nmeasurements = [\"a.csv\", \"b.csv\"]\n",
     "[identify] measurements: expected a file name, got an array"),
    ("[identify]\nout = {}\n", "[identify] out: expected a file name, got a table"),
    ("[identify]\nmax_iter = 1\nmax-iter = 2\n",
     "[identify] sets one option twice, as 'max_iter' and 'max-iter'"),
    ("[identify]\nmax-iter = 99999999999999999999\n", "[identify] max-iter: "),
    ("x = " + "[" * 100_000 + "\n", "not valid TOML (arrays or tables nested too deeply)"),
])
def test_config_values_that_click_would_not_check(config, expected, workspace, tmp_path, capsys):
    """A flag, a file name or a table where click expects a text: each was a traceback
    (AttributeError, TypeError, OverflowError, RecursionError) before."""
    path = tmp_path / "run.toml"
    path.write_text(config)
    arguments = ["--config", path, "identify", "--out", tmp_path / "id"]
    if "measurements" not in config:
        arguments[3:3] = ["--measurements", workspace / "sel.csv"]
    status, err = run(arguments, capsys)
    assert status == 2 and one_error_line(err) and expected in err, err
    assert not (tmp_path / "id").exists()


@pytest.mark.parametrize("config, arguments, expected", [
    ('[simulate]\nnoise = "N7"\n', [], "error: noise ({path} [simulate]) takes N1, N2, N3"),
    ('[simulate]\nmarker = [[1, 2]]\nmeasure = "position"\n', [],
     "error: marker ({path} [simulate]) takes X,Y,Z (three numbers), got '1,2'"),
    # the file's scale, the default deviations: the key and the flag
    ('[simulate]\nscale = "1,2"\n', [],
     "error: scale ({path} [simulate]) goes with random --deviations, not with 'thesis'"),
    ('[simulate]\ndeviations = "thesis"\n', ["--scale", "1,2"],
     "error: --scale goes with random deviations ({path} [simulate]), not with 'thesis'"),
    # the command line's value wins, and is named by its flag
    ('[simulate]\nnoise = "N2"\n', ["--noise", "N8"], "error: --noise takes N1, N2, N3"),
    # a value that looks like a flag is a value ('--seed'), not an option the file set
    ('[simulate]\nseed = 3\n', ["--noise=--seed"],
     "error: --noise takes N1, N2, N3 or POS_MM,ROT_MRAD, got '--seed'"),
    ('[simulate]\nseed = 3\n', ["--noise", "N1 --seed"],
     "error: --noise takes N1, N2, N3 or POS_MM,ROT_MRAD, got 'N1 --seed'"),
    # a mistyped word, not a file not found
    ('[simulate]\ndeviations = "thesiss"\n', [],
     "error: deviations ({path} [simulate]) takes thesis, random or the path of a "
     "parameters.csv (the true robot), got 'thesiss'"),
])
def test_values_the_command_checks_name_the_configs_key(config, arguments, expected, tmp_path,
                                                          capsys):
    """A value the command itself refuses (not click's type check) is named by the key the
    user wrote and the config file's table, not by a flag the user never typed; the command
    line's values by their flags."""
    path = tmp_path / "run.toml"
    path.write_text(config)
    status, err = run(["--config", path, "simulate", *arguments, "--out", tmp_path / "o"],
                      capsys)
    assert status == 2 and one_error_line(err) and expected.format(path=path) in err, err
    assert not (tmp_path / "o").exists()


def test_possessives_are_no_quotes(tmp_path, capsys):
    """"Gauss-Newton's ... the file's": the text between two apostrophes is no quoted value,
    and the options the file set are named by its keys there too."""
    path = tmp_path / "run.toml"
    path.write_text('[simulate]\nsolver = "gauss-newton"\nmax-iter = 1\n')
    status, err = run(["--config", path, "simulate", "--random-sets", "1", "--out",
                       tmp_path / "o"], capsys)
    assert status == 3 and one_error_line(err), err
    assert f"raise max-iter ({path} [simulate]), or take solver ({path} [simulate]) lm " \
        "(Gauss-Newton's" in err, err


def test_a_word_or_a_file_beside_the_config(tmp_path, monkeypatch, capsys):
    """A config's file without a suffix is the file beside the config when there is one
    (a typo stays a word); a dangling link is a file, not found, not a mistyped word."""
    folder = tmp_path / "cfg"
    folder.mkdir()
    guides = Path(__file__).resolve().parents[1] / "examples" / "irb6600" / "guides.csv"
    (folder / "points").write_text(guides.read_text())
    (folder / "run.toml").write_text(f'[register]\nnominal = "points"\nguides = "{guides}"\n')
    assert run(["--config", folder / "run.toml", "register", "--out", tmp_path / "r.json"],
               capsys)[0] == 0
    os.symlink(tmp_path / "nowhere.csv", tmp_path / "dangling")
    monkeypatch.chdir(tmp_path)
    # a name the config gives that is beside the current folder only: not that file
    (tmp_path / "elsewhere").write_text(guides.read_text())
    (folder / "run.toml").write_text(f'[register]\nnominal = "elsewhere"\n'
                                     f'guides = "{guides}"\n')
    status, err = run(["--config", folder / "run.toml", "register", "--out",
                       tmp_path / "t.json"], capsys)
    assert status == 2 and f"nominal ({folder / 'run.toml'} [register]) takes irb6600" in err, \
        err
    status, err = run(["register", "--guides", guides, "--nominal", "dangling", "--out",
                       tmp_path / "s.json"], capsys)
    assert status == 2 and "takes irb6600" not in err, err
    status, err = run(["register", "--guides", guides, "--nominal", "irb6601", "--out",
                       tmp_path / "s.json"], capsys)
    assert status == 2 and "--nominal takes irb6600 or the path of" in err, err


def test_a_flag_in_a_path_or_a_value_is_left_as_it_is(tmp_path, capsys):
    """A config in a folder named --out and a measurements file named --loss: the paths in
    the message are the paths (the flags in them were replaced by the keys, and the command
    line's file was said to be the config's)."""
    folder = tmp_path / "--out"
    folder.mkdir()
    (folder / "run.toml").write_text('[identify]\nloss = "linear"\nout = "o"\n')
    joints = tmp_path / "--loss"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    status, err = run(["--config", folder / "run.toml", "identify", "--measurements", joints],
                      capsys)
    assert status == 2 and one_error_line(err) and f"error: {joints}: " in err, err
    (folder / "run.toml").write_text('[identify]\nmeasurements = "m.csv"\nout = "o"\n')
    status, err = run(["--config", folder / "run.toml", "identify"], capsys)
    assert status == 2 and f"error: {folder / 'm.csv'}: file not found" in err, err


def test_clicks_checks_of_a_configs_value_name_its_key(workspace, tmp_path, capsys):
    """A file option given a folder (click's own check) is located as the file's own
    checks are: run.toml: [fk] out: ..."""
    path = tmp_path / "run.toml"
    path.write_text(f'[fk]\njoints = "{workspace / "j.csv"}"\nout = "{tmp_path}"\n')
    status, err = run(["--config", path, "fk"], capsys)
    assert status == 2 and one_error_line(err), err
    assert f"error: {path}: [fk] out: File '{tmp_path}' is a directory" in err, err
    status, err = run(["--config", path, "fk", "--out", tmp_path], capsys)  # typed: the flag
    assert status == 2 and "error: Invalid value for '--out'" in err, err


def test_the_off_spelling_of_an_on_off_option_is_a_key(tmp_path, capsys):
    """report = false for --no-report/--report (refused as no option before); both
    spellings at once are one option set twice."""
    path = tmp_path / "run.toml"
    path.write_text("[simulate]\nreport = false\nrandom-sets = 2\ncandidates = 60\n"
                    "select = 20\n")
    assert run(["--config", path, "simulate", "--out", tmp_path / "a"], capsys)[0] == 0
    assert not (tmp_path / "a" / "report.html").exists()
    path.write_text("[simulate]\nreport = true\nno-report = true\n")
    status, err = run(["--config", path, "simulate", "--out", tmp_path / "b"], capsys)
    assert status == 2 and "sets one option twice, as 'report' and 'no-report'" in err, err


@pytest.mark.parametrize("config, named", [
    ("check-joint-limits = true", "(--ignore-joint-limits accepts them)"),  # not its key
    ("ignore-joint-limits = false", "(ignore-joint-limits ({path} [fk]) accepts them)"),
])
def test_an_on_off_option_is_named_by_the_spelling_the_file_wrote(config, named, tmp_path,
                                                                   capsys):
    """The joints' limits message names --ignore-joint-limits: a file that wrote
    check-joint-limits did not set that spelling (naming it by check-joint-limits would say
    the opposite)."""
    path = tmp_path / "run.toml"
    path.write_text(f"[fk]\n{config}\n")
    joints = tmp_path / "far.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n10,0,0,0,0,0\n")
    status, err = run(["--config", path, "fk", "--joints", joints, "--out", tmp_path / "o.csv"],
                      capsys)
    assert status == 2 and named.format(path=path) in err, err


def test_a_warning_names_the_configs_key(workspace, tmp_path, capsys):
    """fk's --payload without compliances, set by the file: the key and the file's table."""
    path = tmp_path / "run.toml"
    path.write_text('[fk]\npayload = "5"\n')
    status, err = run(["--config", path, "fk", "--joints", workspace / "j.csv", "--out",
                       tmp_path / "o.csv"], capsys)
    assert status == 0 and f"warning: payload ({path} [fk]) deflects nothing" in err, err


def test_a_library_warning_names_the_configs_key(workspace, tmp_path, capsys):
    """The fit's own warning (the library's, its option quoted) names the option the file
    set by the file's key: the offsets model that the complete model would improve."""
    path = tmp_path / "run.toml"
    path.write_text('[identify]\nmodel = "offsets"\n')
    status, err = run(["--config", path, "identify", "--measurements", workspace / "sel.csv",
                       "--no-report", "--out", tmp_path / "id"], capsys)
    assert status == 0 and f"identify with model ({path} [identify]) complete" in err, err


def test_a_config_that_is_not_a_regular_file(tmp_path, capsys):
    """A FIFO would block the read for ever."""
    fifo = tmp_path / "run.toml"
    os.mkfifo(fifo)
    status, err = run(["--config", fifo, "demo", "--out", tmp_path / "d"], capsys)
    assert status == 2 and one_error_line(err) and "is a FIFO, expected a TOML file" in err


def test_a_config_with_a_byte_order_mark_is_read(workspace, tmp_path):
    """As the CSV and JSON inputs: a UTF-8 BOM (an editor's) is not part of the TOML (it was
    "Invalid statement (at line 1, column 1)")."""
    path = tmp_path / "run.toml"
    path.write_bytes(b"\xef\xbb\xbf[select]\ncount = 12\n")
    out = tmp_path / "s.csv"
    assert main(["--config", str(path), "select", "--candidates",
                 str(workspace / "base" / "candidates.csv"), "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 13  # header and the 12 poses of the config


def test_a_binary_config_file(tmp_path, capsys):
    path = tmp_path / "run.toml"
    path.write_bytes(bytes(range(256)))
    status, err = run(["--config", path, "demo", "--out", tmp_path / "d"], capsys)
    assert status == 2 and one_error_line(err) and "not a text file" in err


def _registration(rotation, translation=(0.0, 0.0, 0.0)) -> str:
    return json.dumps({"robot_T_tracker": {"rotation": rotation,
                                           "translation_mm": list(translation)}})


@pytest.mark.parametrize("text, expected", [
    (_registration(np.eye(3).tolist()).replace("0.0]", "NaN]", 1), "NaN is not a JSON number"),
    (_registration(np.eye(3).tolist(), (1e400, 0, 0)).replace("Infinity", "1e400"),
     "too large"),
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    (_registration(np.eye(3).tolist(), (0, 0, 0)).replace("[0, 0, 0]", "[1" + "0" * 400 +
                                                           ", 0, 0]"),  # an integer, 1e400
     "an integer of 401 digits is too large for a number"),
    (_registration(np.eye(3).tolist(), (0, 0, 0)).replace("[0, 0, 0]", "[" + "9" * 5000 +
                                                           ", 0, 0]"),  # Python's limit: 4300
     "an integer of 5000 digits is too large for a number"),  # a ValueError's traceback
    (_registration(np.eye(3).tolist(), (0, 0, 0)).replace("[0, 0, 0]", "[2" + "0" * 308 +
                                                           ", 0, 0]"),  # 2e308: past a float
     "an integer of 309 digits is too large for a number"),
    (_registration(np.eye(3).tolist(), (0, 0, 0)).replace("[0, 0, 0]", "[1" + "0" * 308 +
                                                           ", 0, 0]"),  # 1e308: a float's
     "puts the tracker 1e+305 m from the robot"),
    (_registration(np.eye(3).tolist(), (1e300, 0, 0)),
     "puts the tracker 1e+297 m from the robot along an axis, more than 1000 m"),
    (_registration(np.diag([1.0, 1.0, -1.0]).tolist()), "reflection"),
    (_registration([[1, 0, 0], [0, 1, 0]]), "robot_T_tracker.rotation (3x3)"),
    (_registration([["1", 0, 0], [0, 1, 0], [0, 0, 1]]), "robot_T_tracker.rotation (3x3)"),
    ('{"robot_T_tracker": 5}', "robot_T_tracker.rotation (3x3)"),
])
def test_bad_registration_files(text, expected, workspace, tmp_path, capsys):
    path = tmp_path / "frame.json"
    path.write_text(text)
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--registration",
                       path, "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and expected in err and "frame.json" in err
    assert not (tmp_path / "id").exists()


def test_registration_and_base_known_together(workspace, tmp_path, capsys):
    path = tmp_path / "frame.json"
    path.write_text(_registration(np.eye(3).tolist()))
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--registration",
                       path, "--base-known", "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "--base-known" in err


@pytest.mark.parametrize("text, expected", [
    ('{"rows": [1, 2, 1e400]}', "too large"),
    ('{"rows": [1, 2.5]}', "whole row numbers"),
    ('{"rows": []}', "'rows' is empty"),
    ('{"rows": [1, 900]}', "row 900 is not a row"),
    ('{"rows": [4, 1, 4, 2]}', "lists row 4 more than once"),
    ('{"rows": "1,2"}', "a list 'rows'"),
    ('[1, 2]', "a list 'rows'"),
])
def test_bad_selection_files(text, expected, workspace, tmp_path, capsys):
    path = tmp_path / "sel.json"
    path.write_text(text)
    status, err = run(["view", "--measurements", workspace / "sel.csv", "--selection", path,
                       "--html", tmp_path / "scene.html"], capsys)
    assert status == 2 and one_error_line(err) and expected in err
    assert not (tmp_path / "scene.html").exists()


def test_a_selected_csv_given_as_the_selection_says_which_file_to_give(workspace, tmp_path,
                                                                       capsys):
    """calibrate's selected.csv or select's sel.csv had been called "not valid JSON
    (Expecting value at line 1, column 1)"."""
    status, err = run(["view", "--measurements", workspace / "sel.csv", "--selection",
                       workspace / "sel.csv", "--html", tmp_path / "scene.html"], capsys)
    assert status == 2 and one_error_line(err)
    assert f"{workspace / 'sel.csv'}: a CSV file, not a selection: give the .json beside " \
           "select's CSV (sel.csv -> sel.json)" in err
    assert not (tmp_path / "scene.html").exists()


def test_view_animates_the_selection_of_a_simulate_summary(workspace, tmp_path, capsys):
    """A simulate summary keeps its selection as 'selected_rows' (refused before, though the
    help offered a run's summary): the scene is the one of a select file with those rows."""
    summary = workspace / "base" / "summary.json"
    rows = json.loads(summary.read_text())["selected_rows"]
    (tmp_path / "sel.json").write_text(json.dumps({"rows": rows}))
    scenes = []
    for selection in (summary, tmp_path / "sel.json"):
        html = tmp_path / f"{len(scenes)}.html"
        status, err = run(["view", "--measurements", workspace / "base" / "candidates.csv",
                           "--selection", selection, "--html", html], capsys)
        assert status == 0, err
        scenes.append(html.read_bytes())
    assert scenes[0] == scenes[1] and len(rows) == 30


def test_view_of_measurements_in_the_wrong_length_unit(workspace, tmp_path, capsys):
    """Metres read as millimetres put the markers within millimetres of the base, and
    millimetres read as metres kilometres away: view refuses both as identify does (it drew
    the scene before). (The second is caught where the file is read, by its first cell
    beyond 1 km; the first only by comparing the spread with the robot's.)"""
    data = workspace / "sel.csv"
    for column in ("x", "y", "z"):
        data = rewrite_column(data, tmp_path / f"m_{column}.csv", column,
                              lambda v: repr(float(v) / 1000.0))
    for measured, unit in ((data, "mm"), (workspace / "sel.csv", "m")):
        status, err = run(["view", "--measurements", measured, "--length-unit", unit,
                           "--html", tmp_path / "scene.html"], capsys)
        assert status == 2 and one_error_line(err) and "check --length-unit" in err
        assert not (tmp_path / "scene.html").exists()


def _parameters_with(workspace, tmp_path, name: str, column: str, value: str) -> Path:
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    header = lines[0].split(",")
    out = [lines[0]]
    for line in lines[1:]:
        cells = line.split(",")
        if cells[0] == name:
            cells[header.index(column)] = value
        out.append(",".join(cells))
    path = tmp_path / "parameters.csv"
    path.write_text("\n".join(out) + "\n")
    return path


def test_implausible_parameter_values(workspace, tmp_path, capsys):
    path = _parameters_with(workspace, tmp_path, "a2", "identified", "1e308")
    status, err = run(["correct", "--parameters", path, "--targets", workspace / "targets.csv",
                       "--branch", "0", "--out", tmp_path / "c.csv"], capsys)
    assert status == 2 and one_error_line(err) and "a2 = 1e+308 mm cannot be" in err


@pytest.mark.parametrize("name, value, scale, unit", [("alpha2", -90.0, 1.0, "rad"),
                                                    ("theta3", 5.0, 1.0, "rad"),
                                                    ("a3", 1.075, 1e3, "mm"),
                                                    ("d4", 99000.0, 1e3, "mm")])
def test_a_link_far_from_its_nominal(name, value, scale, unit, irb6600, workspace, tmp_path,
                                     capsys):
    """Degrees, metres or a typo in a link's identified value were read as they stood (the
    check was only below 100 m and 100 rad); a link is calibrated by millimetres."""
    path = _parameters_with(workspace, tmp_path, name, "identified", repr(value))
    status, err = run(["fk", "--parameters", path, "--joints", workspace / "j.csv", "--out",
                       tmp_path / "o.csv"], capsys)
    table = irb6600.chain.table
    nominal = table[table.index(name)].nominal * scale
    assert status == 2 and one_error_line(err)
    assert f"{name} = {value:g} {unit} is {value - nominal:+g} {unit} from this robot's " \
        f"nominal {nominal:g} {unit}" in err
    assert "column 'identified'" in err and "degrees or metres" in err


@pytest.mark.parametrize("turns", [1, -1])
def test_a_link_turned_by_one_turn_is_the_same_link(turns, workspace, tmp_path, capsys):
    """pi and -pi are one angle: a theta written one turn away, up or down, is read as it
    stands."""
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    row = next(k for k, line in enumerate(lines) if line.startswith("theta3,"))
    cells = lines[row].split(",")
    column = lines[0].split(",").index("identified")
    cells[column] = repr(float(cells[column]) + turns * 2 * np.pi)
    lines[row] = ",".join(cells)
    (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
    assert run(["fk", "--parameters", tmp_path / "p.csv", "--joints", workspace / "j.csv",
                "--out", tmp_path / "o.csv"], capsys)[0] == 0


def test_a_deviation_that_is_not_identified_minus_nominal(workspace, tmp_path, capsys):
    """A deviation column that says another value than identified - nominal (a hand-made
    deviations file: 5000 um in `deviation`, the nominal copied into `identified`) was
    ignored, and the nominal robot used with exit 0. It names the row now; a deviation
    within 1 % of it (rounded by hand), or an empty cell, is read."""
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    header = lines[0].split(",")
    row = next(k for k, line in enumerate(lines) if line.startswith("d4,"))
    cells = lines[row].split(",")
    identified = float(cells[header.index("identified")])
    nominal = float(cells[header.index("nominal")])
    for deviation, status in (("5000", 2), (repr(1000 * (identified - nominal) * 1.005), 0),
                              ("", 0)):
        cells[header.index("deviation")] = deviation
        lines[row] = ",".join(cells)
        (tmp_path / "p.csv").write_text("\n".join(lines) + "\n")
        code, err = run(["fk", "--parameters", tmp_path / "p.csv", "--joints",
                         workspace / "j.csv", "--out", tmp_path / "o.csv"], capsys)
        assert code == status, err
        if status:
            assert one_error_line(err) and f"line {row + 1}, column 'deviation'" in err
            assert f"deviation 5000 um of d4 is not identified - nominal = " \
                   f"{1000 * (identified - nominal):g} um" in err


def test_duplicate_parameter_rows(workspace, tmp_path, capsys):
    path = tmp_path / "parameters.csv"
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    path.write_text("\n".join([*lines, lines[3]]) + "\n")
    status, err = run(["fk", "--parameters", path, "--joints", workspace / "j.csv", "--out",
                       tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err) and "appears twice (also on line 4)" in err


def test_parameters_of_another_robot(workspace, tmp_path, capsys, ur5):
    status, err = run(["fk", "--robot", "ur5", "--parameters",
                       workspace / "id" / "parameters.csv", "--joints", workspace / "j.csv",
                       "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err) and "describes another robot" in err
    ur5_file = tmp_path / "ur5_parameters.csv"  # same parameter names as a UR10, other lengths
    ur5_file.write_text(format_parameters(ur5.chain.table, ur5.chain.table.nominal()))
    assert run(["fk", "--robot", "ur5", "--parameters", ur5_file, "--joints",
                workspace / "j.csv", "--out", tmp_path / "o.csv"], capsys)[0] == 0
    status, err = run(["fk", "--robot", "ur10", "--parameters", ur5_file, "--joints",
                       workspace / "j.csv", "--out", tmp_path / "o10.csv"], capsys)
    assert status == 2 and one_error_line(err) and "describes another robot" in err
    assert not (tmp_path / "o10.csv").exists()


@pytest.mark.parametrize("command", ["identify", "select", "identifiability"])
@pytest.mark.parametrize("extra", [["--payload", "5"], ["--gravity", "ceiling"],
                                   ["--compliance", "none", "--payload", "5,0,0,50"]])
def test_a_payload_without_compliance(command, extra, workspace, tmp_path, capsys):
    """A payload or a gravity direction changes nothing without --compliance (identify took
    it silently; simulate refused it already)."""
    data = {"identify": ["--measurements", workspace / "sel.csv"],
            "select": ["--candidates", workspace / "base" / "candidates.csv", "--count", "30"],
            "identifiability": []}[command]
    out = tmp_path / {"identify": "id", "select": "s.csv", "identifiability": "t.csv"}[command]
    status, err = run([command, *data, *extra, "--out", out], capsys)
    assert status == 2 and one_error_line(err) and "go with --compliance" in err
    assert not out.exists()


@pytest.mark.parametrize("repeated", [["--set", "a2=1", "--set", "a2=2"],
                                      ["--fix", "d4", "--fix", "d4"]])
def test_a_parameter_set_or_fixed_twice(repeated, workspace, tmp_path, capsys):
    """The last --set of a parameter won silently."""
    status, err = run(["identify", "--measurements", workspace / "sel.csv", *repeated,
                       "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and f"{repeated[0]} must be given once" in err
    assert repeated[1].split("=")[0] in err and not (tmp_path / "id").exists()


def test_measurements_of_another_robot(workspace, tmp_path, capsys):
    """IRB 6600 poses identified as a UR5 ended with d2 = 538 m and exit 0, in a
    parameters.csv that fk then refused to read: now exit 3, nothing written."""
    status, err = run(["identify", "--robot", "ur5", "--measurements", workspace / "sel.csv",
                       "--out", tmp_path / "id"], capsys)
    assert status == 3 and one_error_line(err) and "which no calibration of ur5 gives" in err
    assert "the measurements are not of ur5" in err and not (tmp_path / "id").exists()
    # stopped by its iteration budget there: said so, not "raise --max-iter"
    status, err = run(["identify", "--robot", "ur5", "--measurements", workspace / "sel.csv",
                       "--max-iter", "10", "--out", tmp_path / "id"], capsys)
    assert status == 3 and one_error_line(err)
    assert "the fit, stopped without converging, is at" in err and "--max-iter" not in err


def test_a_fit_far_beyond_any_model_error_warns(workspace, tmp_path, capsys):
    """One x cell off by 2.5 m: every pose an outlier and 400 mm RMS, silently; now the
    outputs are written (to inspect) with one warning line on stderr."""
    lines = (workspace / "sel.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[5].split(",")
    cells[header.index("x")] = "0.5"
    lines[5] = ",".join(cells)
    (tmp_path / "bad.csv").write_text("\n".join(lines) + "\n")
    status, err = run(["identify", "--measurements", tmp_path / "bad.csv", "--out",
                       tmp_path / "id"], capsys)
    assert status == 0 and err.count("\n") == 1 and err.startswith("warning: the fit leaves")
    assert "times what the measurement noise predicts" in err
    assert (tmp_path / "id" / "parameters.csv").is_file()
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--out",
                       tmp_path / "good"], capsys)
    assert status == 0 and err == ""


def test_ambiguous_columns(workspace, tmp_path, capsys):
    """Two sets of columns for one quantity were resolved silently (q1..q6 won over the joint
    names, x, y, z over markers); orientation sigmas without orientations made position
    data."""
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6,shoulder_pan_joint\n0,0,0,0,0,0,1\n")
    status, err = run(["fk", "--robot", "ur5", "--joints", tmp_path / "j.csv", "--out",
                       tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert "both q1..q6 and joint name column(s) shoulder_pan_joint" in err
    lines = (workspace / "sel.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert {"sgx", "sgy", "sgz"} <= set(header)  # simulate writes each pose's sigmas
    keep = [k for k, name in enumerate(header) if name not in ("gx", "gy", "gz")]
    rows = [[header[k] for k in keep]] + [[line.split(",")[k] for k in keep]
                                          for line in lines[1:]]
    (tmp_path / "sg.csv").write_text("\n".join(",".join(r) for r in rows) + "\n")
    status, err = run(["identify", "--measurements", tmp_path / "sg.csv", "--out",
                       tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "sgx, sgy, sgz) without orientations" in err
    both = [lines[0] + ",x1,y1,z1"] + [line + ",1,2,3" for line in lines[1:]]
    (tmp_path / "both.csv").write_text("\n".join(both) + "\n")
    status, err = run(["identify", "--measurements", tmp_path / "both.csv", "--out",
                       tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "numbered markers x1, y1, z1" in err
    assert not (tmp_path / "id").exists()


def test_an_invisible_character_in_a_header_is_shown(tmp_path, capsys):
    """A NUL in a column name was printed as is: "missing column x (header has  x, ...)"."""
    (tmp_path / "g.csv").write_text("point,x\x00,y,z\nPr1,1,2,3\n")
    status, err = run(["register", "--guides", tmp_path / "g.csv", "--out",
                       tmp_path / "r.json"], capsys)
    assert status == 2 and one_error_line(err) and "\x00" not in err
    assert "missing column x (header has point, 'x\\x00', y, z)" in err


def test_a_key_twice_in_a_json_file(workspace, tmp_path, capsys):
    """json keeps the last of two equal keys silently."""
    path = tmp_path / "frame.json"
    path.write_text('{"robot_T_tracker": {"rotation": [[1,0,0],[0,1,0],[0,0,1]], '
                    '"translation_mm": [0,0,0], "translation_mm": [5,0,0]}}')
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--registration",
                       path, "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err)
    assert "key 'translation_mm' appears twice in one object" in err


@pytest.mark.parametrize("name", ["A" * 33, "MODULE", "endproc"])
def test_rapid_names_are_identifiers(name, workspace, tmp_path, capsys):
    """RAPID allows 32 characters and no reserved word (case-insensitive)."""
    status, err = run(["correct", "--parameters", workspace / "id" / "parameters.csv",
                       "--targets", workspace / "targets.csv", "--branch", "0",
                       "--rapid", tmp_path / "t.mod", "--rapid-module", name, "--out",
                       tmp_path / "c.csv"], capsys)
    assert status == 2 and one_error_line(err) and "--rapid-module" in err
    assert "at most 32 characters; not a reserved word" in err
    assert not (tmp_path / "t.mod").exists() and not (tmp_path / "c.csv").exists()


@pytest.mark.parametrize("option, name", [
    ("--rapid-proc", "JointTarget_1"), ("--rapid-tool", "jointtarget_12"),
    ("--rapid-tool", "tool0"), ("--rapid-proc", "v80"), ("--rapid-tool", "MoveAbsJ"),
    ("--rapid-tool", "calibkitpath"),  # the procedure's name (case-insensitive)
])
def test_rapid_names_that_clash_are_refused(option, name, workspace, tmp_path, capsys):
    """Names the module declares twice, or that shadow what it uses (a target, the system's
    tool0, the speed v80, MoveAbsJ): the controller would not load it (exit 0 before)."""
    status, err = run(["correct", "--parameters", workspace / "id" / "parameters.csv",
                       "--targets", workspace / "targets.csv", "--branch", "0",
                       "--rapid", tmp_path / "t.mod", option, name, "--out",
                       tmp_path / "c.csv"], capsys)
    assert status == 2 and one_error_line(err) and f"{option} must be a name the module " \
        "does not use otherwise" in err, err
    assert not (tmp_path / "t.mod").exists() and not (tmp_path / "c.csv").exists()


def test_a_compliance_that_is_not_physical_warns_on_the_terminal(tmp_path, capsys):
    """An IRB 120 whose joint 2 holds only 300 Nm/rad (142 mrad of sag): the fit is
    written, and the warning that summary.json carries is also one line on stderr."""
    compliant = ["--robot", "irb120", "--compliance", "all", "--payload", "3,0,0,50"]
    assert main(["simulate", *compliant, "--stiffness", "22000,300,4000,2000,2000,2000",
                 "--candidates", "60", "--select", "30", "--random-sets", "0", "--no-report",
                 "--out", str(tmp_path / "sim")]) == 0
    capsys.readouterr()
    status, err = run(["identify", *compliant, "--measurements",
                       tmp_path / "sim" / "candidates.csv", "--no-report", "--out",
                       tmp_path / "id"], capsys)
    summary = json.loads((tmp_path / "id" / "summary.json").read_text())
    assert status == 0 and summary["compliance"]["warnings"]
    assert err.splitlines() == [f"warning: {w}" for w in summary["compliance"]["warnings"]]
    assert "c2 deflects joint 2 by up to" in err and "not a physical joint compliance" in err


def test_a_large_deflection_of_an_undetermined_compliance_says_so():
    """TIAGo's wrist c8 = -377000 +- 301000 urad/Nm "deflected by 28 mrad": the warning
    called that not physical, where the data just do not determine it; a determined one
    keeps the warning."""
    from calibkit.identification.compliance_report import _warnings  # noqa: PLC0415

    undetermined = _warnings("c8", 7, True, "I", -0.377, 0.301, -0.0285, 0.01)
    assert len(undetermined) == 1 and "c8 = -3.77e+05 +- 3.01e+05 urad/Nm is not determined " \
        "by these data" in undetermined[0] and "not a physical" not in undetermined[0]
    determined = _warnings("c2", 1, True, "I", 3.3e-3, 1e-5, -0.142, 0.0)
    assert len(determined) == 1 and determined[0].endswith("not a physical joint compliance")


def test_a_fit_with_few_redundant_equations_warns(workspace, tmp_path, capsys):
    """6 poses for 28 parameters: 8 spare equations; the fit nearly interpolates the data
    (33 parameters from 33 equations ran silently, its residual 3e-13 mm); 12 poses do not
    warn."""
    lines = (workspace / "sel.csv").read_text().splitlines()
    for count, warned in ((6, True), (12, False)):
        path = tmp_path / f"first{count}.csv"
        path.write_text("\n".join(lines[: count + 1]) + "\n")
        status, err = run(["identify", "--measurements", path, "--no-report", "--out",
                           tmp_path / f"id{count}"], capsys)
        assert status == 0
        assert err == ("warning: only 8 redundant equations for 28 parameters (rows 36): the "
                       "fit nearly passes through the data, so its residual and standard "
                       "errors say little; measure more poses or identify fewer parameters\n"
                       if warned else "")


def test_two_names_of_one_compliance(workspace, tmp_path, capsys):
    """c2 and c02 both parse as joint 2 (the later row silently won)."""
    path = tmp_path / "p.csv"
    complete = (workspace / "id" / "parameters.csv").read_text()
    path.write_text(complete + "c2,urad/Nm,0,5,5,,\nc02,urad/Nm,0,7,7,,\n")
    line = len(complete.splitlines()) + 2
    status, err = run(["fk", "--parameters", path, "--joints", workspace / "j.csv", "--out",
                       tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err) and f"line {line}, column 'name'" in err, err
    assert "c02 and c2 both name the compliance of joint 2" in err


def test_a_parameters_file_that_lost_a_row(workspace, tmp_path, capsys):
    """A calibration's parameters file without its a2 row (the nominal a2 was silently
    applied: corrected joints 8 mrad off) names the missing row; a true robot for simulate
    may list only its deviations."""
    rows = (workspace / "id" / "parameters.csv").read_text().splitlines(keepends=True)
    path = tmp_path / "p.csv"
    path.write_text("".join(r for r in rows if not r.startswith("a2,")))
    for command in (["fk", "--joints", workspace / "j.csv"],
                    ["correct", "--targets", workspace / "targets.csv"]):
        out = tmp_path / f"{command[0]}.csv"
        status, err = run([*command, "--parameters", path, "--out", out], capsys)
        assert status == 2 and one_error_line(err) and "p.csv" in err, err
        assert "no row for a2: a calibration's parameters file lists every parameter of the " \
               f"robot ({len(rows) - 1};" in err and not out.exists()
    deviations = tmp_path / "true.csv"
    deviations.write_text("name,unit,identified\na2,mm,320.5\n")
    status, err = run(["simulate", "--deviations", deviations, "--random-sets", "0",
                       "--candidates", "60", "--select", "20", "--no-report", "--out",
                       tmp_path / "sim"], capsys)
    assert status == 0, err
    summary = json.loads((tmp_path / "sim" / "summary.json").read_text())
    assert summary["settings"]["deviations"] == "file"


@pytest.mark.parametrize("value", ["-1", "2", "nan"])
def test_removal_fraction_is_a_share(value, workspace, tmp_path, capsys):
    """-1 ran as 0 and 2 removed every pose ("the 0 selected poses do not identify")."""
    status, err = run(["select", "--candidates", workspace / "base" / "candidates.csv",
                       "--count", "30", "--removal-fraction", value, "--out",
                       tmp_path / "s.csv"], capsys)
    assert status == 2 and one_error_line(err) and "'--removal-fraction'" in err
    assert "in [0, 1]" in err


def test_implausible_set_values(workspace, tmp_path, capsys):
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--set",
                       "a2=1e300", "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "a2=1e300" in err


def test_degrees_read_as_radians(workspace, tmp_path, capsys):
    data = rewrite_column(workspace / "sel.csv", tmp_path / "deg.csv", "q2",
                          lambda v: repr(float(v) * 180 / np.pi))
    status, err = run(["identify", "--measurements", data, "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "column 'q2'" in err
    assert "are these degrees?" in err and "--ignore-joint-limits" in err
    status, err = run(["fk", "--joints", data, "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and "column 'q2'" in err
    status, _ = run(["fk", "--joints", data, "--ignore-joint-limits", "--out",
                     tmp_path / "o.csv"], capsys)
    assert status == 0


def test_orientations_in_degrees(workspace, tmp_path, capsys):
    """Z-Y-X angles beyond one turn in a measurement or a pose file are not radians (a fit
    ran to 1,000 mrad RMS, and ik solved the wrong orientations, both exiting 0)."""
    measured = rewrite_column(workspace / "sel.csv", tmp_path / "deg.csv", "gx",
                              lambda v: repr(float(v) * 180 / np.pi + 360.0))
    status, err = run(["identify", "--measurements", measured, "--out", tmp_path / "id"],
                      capsys)
    assert status == 2 and one_error_line(err) and "column 'gx'" in err
    assert "expected an angle in rad within +-6.28319" in err and "are these degrees?" in err
    targets = rewrite_column(workspace / "targets.csv", tmp_path / "t.csv", "gz",
                             lambda v: repr(float(v) * 180 / np.pi + 360.0))
    status, err = run(["ik", "--poses", targets, "--out", tmp_path / "ik.csv"], capsys)
    assert status == 2 and one_error_line(err) and "column 'gz'" in err
    assert "are these degrees?" in err and not (tmp_path / "ik.csv").exists()


def test_huge_coordinates_are_one_line(workspace, tmp_path, capsys):
    """1e300 mm: the guides are refused by their magnitude (register wrote a frame 1e299 mm
    away with exit 0), an ik target by its distance (overflow warnings came first)."""
    guides = tmp_path / "g.csv"
    guides.write_text("point,x,y,z\nPr1,1e300,282.8427,110.5\nPr2,-282.8427,282.8427,110.5\n"
                      "Pr3,-282.8427,-282.8427,110.5\n")
    status, err = run(["register", "--guides", guides, "--out", tmp_path / "r.json"], capsys)
    assert status == 2 and one_error_line(err) and "line 2, column 'x'" in err
    assert "expected a coordinate in mm within +-1e+06, got '1e300'" in err
    targets = rewrite_column(workspace / "targets.csv", tmp_path / "far.csv", "x",
                             lambda v: "1e300")
    status, err = run(["ik", "--poses", targets, "--out", tmp_path / "ik.csv"], capsys)
    assert status == 2 and one_error_line(err) and "target 1e+297 m" in err


@pytest.mark.parametrize("change, option, named", [
    (lambda v: repr(float(v) / 1000.0), [], "--length-unit"),  # metres in a mm file
    (lambda v: v, ["--length-unit", "m"], "line 2, column 'x': expected a position in m "
                                          "within +-1000"),  # a mm file read as metres
    # named by its cell (it was "the measured positions spread over an infinite length")
    (lambda v: "1e308", [], "line 2, column 'x': expected a position in mm within +-1e+06, "
                            "got '1e308'"),
])
def test_implausible_length_scales(change, option, named, workspace, tmp_path, capsys):
    data = workspace / "sel.csv"
    for column in ("x", "y", "z"):
        data = rewrite_column(data, tmp_path / f"scaled_{column}.csv", column, change)
    for command in ("identify", "calibrate"):
        extra = ["--select", "20"] if command == "calibrate" else []
        status, err = run([command, "--measurements", data, *option, *extra, "--out",
                           tmp_path / command], capsys)
        assert status == 2 and one_error_line(err) and "--length-unit" in err and named in err
        assert not (tmp_path / command).exists()


TRANSMISSION = ('<transmission name="t"><type>transmission_interface/SimpleTransmission</type>'
                '<joint name="{joint}"><hardwareInterface>EffortJointInterface</hardwareInterface>'
                '</joint><actuator name="a"/></transmission></robot>')


@pytest.mark.parametrize("transmission", [False, True])
@pytest.mark.parametrize("variant, joint, expected", [
    ("zero_axis", "j2", "joint 'j2' has axis"),
    ("inverted_limits", "j1", "joint 'j1' has lower limit"),
    ("mimic", "j3", "joint 'j3' mimics joint 'j1'"),
])
def test_odd_urdfs(variant, joint, expected, transmission, tmp_path, capsys):
    """Each odd joint is named; also when a <transmission> names it too (its <joint>
    element hid the robot's joint from the checks: a mimic joint was calibrated as an
    independent one, and the other two were tracebacks)."""
    urdf = tmp_path / f"{variant}.urdf"
    text = subprocess.run([sys.executable, str(SHARED / "tools" / "odd_urdf.py"), variant],
                          capture_output=True, text=True, check=True).stdout
    if transmission:
        text = text.replace("</robot>", TRANSMISSION.format(joint=joint))
    urdf.write_text(text)
    status, err = run(["identifiability", "--robot", urdf, "--base", "base_link", "--tip",
                       "tool"], capsys)
    assert status == 2 and one_error_line(err) and expected in err


def odd_variant(change: str, joints: int = 6) -> str:
    """The 6R arm of odd_urdf.py, made here with ``change``: tiny_axis, huge_axis,
    two_parents, loop, or the first ``joints`` joints only."""
    first = {"tiny_axis": "1e-300 0 0", "huge_axis": "1e308 1e308 0"}.get(change)
    axes = ((first,) + SIX_AXES[1:] if first else SIX_AXES)[:joints]
    extra = {"two_parents": '<joint name="jx" type="fixed"><parent link="l2"/>'
                            '<child link="l4"/></joint>',
             # a loop back from the last link, which Pinocchio's parser fails on first
             "loop": '<joint name="jx" type="fixed"><parent link="l6"/><child link="l2"/>'
                     '</joint>'}.get(change, "")
    return six_axis_urdf(axes, extra=extra)


@pytest.mark.parametrize("change, expected", [
    ("tiny_axis", "joint 'j1' has axis xyz=\"1e-300 0 0\"; a joint axis needs three numbers "
                  "of length at least 1e-06 and at most 1e+06"),
    ("huge_axis", "joint 'j1' has axis xyz=\"1e308 1e308 0\"; a joint axis needs three "
                  "numbers of length at least 1e-06 and at most 1e+06"),
    ("two_parents", "link 'l4' is the child of 2 joints (j4, jx); a URDF is a tree"),
    ("loop", "link 'l2' is the child of 2 joints (j2, jx); a URDF is a tree"),
])
def test_urdfs_pinocchio_reads_but_no_chain_can_use(change, expected, tmp_path, capsys):
    """A vanishing or a huge axis (NaN directions before: a traceback for 1e308) and a link
    with two parents (Pinocchio's "Several frames match the filter" before; a loop back from
    the last link was "Model does not have any body named l6", review r219): one line
    each."""
    urdf = tmp_path / f"{change}.urdf"
    urdf.write_text(odd_variant(change))
    status, err = run(["identifiability", "--robot", urdf, "--base", "base_link", "--tip",
                       "tool"], capsys)
    assert status == 2 and one_error_line(err) and expected in err


def test_a_joint_origin_kilometres_away_is_a_unit_error(tmp_path, capsys):
    """A joint origin 1e300 m away overflowed numpy on the way to an exit 3 ("the MDH model
    misses the URDF"), and 1e7 m missed it by round-off alone: both are a typo or a unit
    error, named as such (exit 2); 1e3 m is a long link, not an error."""
    for far, expected in (("1e300", 2), ("1e7", 2), ("1e3", 0)):
        urdf = tmp_path / f"far{far}.urdf"
        urdf.write_text(odd_variant("").replace('xyz="0.1 0 0.3"', f'xyz="{far} 0 0.3"', 1))
        status, err = run(["identifiability", "--robot", urdf, "--base", "base_link",
                           "--tip", "tool"], capsys)
        assert status == expected, err
        if expected == 2:
            assert one_error_line(err) and f"joint 'j1' has origin xyz=\"{far} 0 0.3\"" in err
            assert "more than 10000 m" in err and f"far{far}.urdf" in err


def test_a_urdf_written_in_millimetres_is_named_not_the_measurements(tmp_path, capsys):
    """One joint origin of the URDF in mm (300 m): the spread check had blamed the measured
    file's `--length-unit` (review r219 F5); it names the URDF's joint now. The same data
    with the file's own unit wrong still name --length-unit."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(odd_variant(""))
    robot = ck.load_robot(str(urdf), "base_link", "tool")
    joints = ck.candidate_poses(robot, 20, seed=1).joints
    data = ck.simulate_measurements(robot, joints, kind=ck.MeasurementKind.POSITION)
    measurements = tmp_path / "points.csv"
    ck.write_measurements(measurements, data, robot)
    in_mm = tmp_path / "arm_mm.urdf"
    in_mm.write_text(odd_variant("").replace('<joint name="j3" type="revolute"><parent '
                                             'link="l2"/><child link="l3"/><origin '
                                             'xyz="0.1 0 0.3"/>',
                                             '<joint name="j3" type="revolute"><parent '
                                             'link="l2"/><child link="l3"/><origin '
                                             'xyz="100 0 300"/>'))
    status, err = run(["identify", "--robot", in_mm, "--base", "base_link", "--tip", "tool",
                       "--measurements", measurements, "--out", tmp_path / "out"], capsys)
    assert status == 2 and one_error_line(err), err
    assert f"{in_mm}: " in err and "joint 'j3' is 316.2 m from the joint before it" in err
    assert "URDF lengths are in metres" in err and "--length-unit" not in err
    assert not (tmp_path / "out").exists()
    status, err = run(["identify", "--robot", urdf, "--base", "base_link", "--tip", "tool",
                       "--measurements", measurements, "--length-unit", "m", "--out",
                       tmp_path / "out"], capsys)
    assert status == 2 and "--length-unit" in err and "URDF lengths" not in err, err


def test_numpy_warnings_do_not_reach_the_terminal(monkeypatch, capsys):
    """A command whose numbers overflow on the way to its report (here a stand-in for the
    identifiability analysis): the report is the only line; numpy's RuntimeWarning, with its
    line of source, is not printed."""
    from calibkit.cli import identify as identify_command
    from calibkit.errors import NumericalError

    def overflowing(*args, **kwargs):
        big = np.full(3, 1e300)
        raise NumericalError(f"the analysis overflowed ({float(np.sum(big * big))})")

    monkeypatch.setattr(identify_command, "identifiability", overflowing)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")  # as on a terminal, where each would be printed
        status, err = run(["identifiability", "--robot", "irb6600"], capsys)
    assert status == 3 and one_error_line(err) and "overflowed (inf)" in err
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)], caught


def test_compliance_without_any_gravity_torque(tmp_path, capsys):
    """A URDF without link inertials and no payload: no joint carries a torque, so no
    compliance can be identified (identify and simulate ran on, all compliances N); with a
    payload the same arm's compliances are analysed."""
    urdf = tmp_path / "bare.urdf"
    urdf.write_text(odd_variant(""))
    robot = ["--robot", urdf, "--base", "base_link", "--tip", "tool"]
    status, err = run(["identifiability", *robot, "--compliance", "all"], capsys)
    assert status == 2 and one_error_line(err) and "bare.urdf" in err
    assert "no joint of" in err and "carries a gravity torque" in err and "--payload" in err
    status, err = run(["simulate", *robot, "--compliance", "all", "--candidates", "40",
                       "--random-sets", "0", "--out", tmp_path / "s"], capsys)
    assert status == 2 and one_error_line(err) and not (tmp_path / "s").exists()
    status, err = run(["identifiability", *robot, "--compliance", "all", "--payload",
                       "5,0,0,50"], capsys)
    assert status == 0, err


def test_a_one_joint_chain(tmp_path, capsys):
    """One revolute joint (Pinocchio's Jacobian of one column came back flat: a traceback):
    its identifiability table and its forward kinematics."""
    urdf = tmp_path / "one.urdf"
    urdf.write_text(odd_variant("", joints=1))
    robot = ["--robot", urdf, "--base", "base_link", "--tip", "tool"]
    status, err = run(["identifiability", *robot, "--model", "complete"], capsys)
    assert status == 0, err
    (tmp_path / "q.csv").write_text("q1\n0.5\n")
    assert run(["fk", *robot, "--joints", tmp_path / "q.csv", "--out", tmp_path / "p.csv"],
               capsys)[0] == 0
    row = (tmp_path / "p.csv").read_text().splitlines()[1].split(",")
    # the tool 0.1 m above the joint, which is 0.1 m along x and 0.3 m up: turning about z by
    # 0.5 rad moves nothing of the tool off the joint's axis
    assert [float(v) for v in row[1:4]] == pytest.approx([100.0, 0.0, 400.0], abs=1e-9)


def _console(*args, **kwargs):
    script = Path(sys.executable).parent / "calibkit"
    return subprocess.Popen([str(script), *map(str, args)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kwargs)


def test_urdf_parser_messages_become_our_one_line(tmp_path):
    urdf = tmp_path / "broken.urdf"
    urdf.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                    '<parent link="a"/><child link="b"/></joint></robot>')
    process = _console("identifiability", "--robot", urdf, "--base", "a", "--tip", "b")
    _, err = process.communicate(timeout=60)
    assert process.returncode == 2 and one_error_line(err)
    assert "does not specify limits" in err  # urdfdom's own reason, inside our line


def _calibkit_handles_signals(pid: int, timeout_s: float = 30.0,
                              signum: int = signal.SIGTERM) -> None:
    """Wait until process ``pid`` has calibkit's signal handlers in place. calibkit installs
    them first thing (SIGINT, SIGTERM, then SIGHUP); before that, during the interpreter's own
    start-up (about 40 ms on a quiet machine, longer when the cores are busy), a Ctrl-C is
    Python's KeyboardInterrupt, which no program can catch. Python itself catches SIGINT from
    its start, but not SIGTERM: calibkit's handlers are in place once the SigCgt mask of
    /proc/PID/status (Linux) has SIGTERM (or ``signum``)."""
    status = Path(f"/proc/{pid}/status")
    started = time.monotonic()
    while time.monotonic() - started < timeout_s:
        try:
            masks = dict(line.split(":", 1) for line in status.read_text().splitlines())
        except (OSError, ValueError):
            return  # no /proc (or the process has ended): nothing to wait for
        if int(masks["SigCgt"].strip(), 16) >> (signum - 1) & 1:
            return
        time.sleep(0.005)
    pytest.fail(f"process {pid} installed no handler for signal {signum}")


@pytest.mark.parametrize("delay_s", [0.0, 0.35, 1.0])
def test_interrupt_is_one_line(delay_s, tmp_path):
    """Ctrl-C while importing (as soon as the handlers are in place: numpy, Pinocchio and the
    commands are imported after them), while selecting and while simulating: one line, exit
    130, nothing written. With 1,000 random sets the run takes over 3 s on the fastest
    machine seen (the default 100 took 1.3 s there, so the last Ctrl-C could come after
    the run); a Ctrl-C after it has written its outputs is ignored
    (test_interrupt_after_the_run_has_finished...)."""
    process = _console("simulate", "--random-sets", "1000", "--out", tmp_path / "s")
    _calibkit_handles_signals(process.pid)
    time.sleep(delay_s)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130 and err == "error: interrupted\n"
    assert not (tmp_path / "s").exists()
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".ck-")]


def test_a_hang_up_is_an_interrupt(tmp_path):
    """A closed terminal or ssh session (SIGHUP) ended the run by its default action, exit
    129 with no word and a half-written temporary file beside the output; it is now an
    interrupt like Ctrl-C: one line, nothing written."""
    process = _console("candidates", "--count", "20000", "--out", tmp_path / "c.csv",
                       preexec_fn=_hang_up_default)
    _calibkit_handles_signals(process.pid, signum=signal.SIGHUP)
    time.sleep(0.5)
    process.send_signal(signal.SIGHUP)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 128 + signal.SIGHUP and err == "error: hung up\n"
    assert os.listdir(tmp_path) == []


def _hang_up_default() -> None:
    signal.signal(signal.SIGHUP, signal.SIG_DFL)  # as a terminal's shell starts a command


def _hang_up_ignored() -> None:
    signal.signal(signal.SIGHUP, signal.SIG_IGN)  # as nohup starts a command


def test_a_run_started_under_nohup_outlives_the_hang_up(tmp_path):
    """nohup asks a run to go on when the terminal closes: calibkit keeps the ignored
    SIGHUP (handling it as an interrupt stopped such runs)."""
    process = _console("candidates", "--count", "300", "--out", tmp_path / "c.csv",
                       preexec_fn=_hang_up_ignored)
    _calibkit_handles_signals(process.pid)
    process.send_signal(signal.SIGHUP)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err
    assert len((tmp_path / "c.csv").read_text().splitlines()) == 301


# 0.25 s: while the fork server imports its modules (0.47 s since 0.2.8, which no longer
# preloads matplotlib; before that, 0.6 s fell in that window too)
@pytest.mark.parametrize("signum, delay_s", [(signal.SIGINT, 0.0), (signal.SIGINT, 0.25),
                                             (signal.SIGINT, 0.6), (signal.SIGINT, 1.4),
                                             (signal.SIGHUP, 1.0)])
def test_ctrl_c_to_the_process_group_with_jobs_is_one_line(signum, delay_s, tmp_path):
    """A Ctrl-C (or a hang-up) at a terminal goes to the whole process group: with --jobs 2
    that includes the fork server (from the start: it imports the workers' modules
    meanwhile), its workers and multiprocessing's resource tracker. Only calibkit's own line
    is printed (they ignore both signals; before, a Ctrl-C during the server's imports printed
    its KeyboardInterrupt traceback, and a hang-up killed the resource tracker: its warning
    and KeyError tracebacks), exit 128 + the signal, nothing written, no process left
    behind."""
    # 1,000 sets: the run outlasts the last signal on a fast machine (see above)
    process = _console("simulate", "--jobs", "2", "--random-sets", "1000", "--out",
                       tmp_path / "s", start_new_session=True, preexec_fn=_hang_up_default)
    _calibkit_handles_signals(process.pid, signum=signal.SIGHUP)
    time.sleep(delay_s)
    os.killpg(process.pid, signum)
    _, err = process.communicate(timeout=60)
    message = "interrupted" if signum == signal.SIGINT else "hung up"
    assert process.returncode == 128 + signum and err == f"error: {message}\n"
    assert not (tmp_path / "s").exists()
    deadline = time.monotonic() + 10
    while _group_members(process.pid) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _group_members(process.pid)


def _group_members(group: int) -> list[int]:
    """The live processes of process group ``group`` (Linux /proc; [] elsewhere)."""
    members = []
    for entry in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = entry.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == group and fields[0] != "Z":
            members.append(int(entry.parent.name))
    return members


class _DropsItsException:
    """Raises in ``__del__``, as the signal handler does when Python runs it inside a
    weakref callback or a finaliser: Python prints "Exception ignored" and drops it."""

    def __init__(self, raise_now):
        self.raise_now = raise_now

    def __del__(self):
        self.raise_now()


@pytest.mark.parametrize("where", ["selection", "report"])
def test_an_interrupt_whose_exception_is_dropped_still_stops_the_run(where, tmp_path,
                                                                      capsys, monkeypatch):
    """Seen about once in twenty Ctrl-C during the imports on a busy machine: the handler's
    exception was raised in importlib's module-lock callback and dropped, and the run went on
    to write its outputs and exit 0. The handler records the signal; the outputs are not
    committed, the command exits 130 with its one line, and Python's "Exception ignored"
    report is not printed."""
    from calibkit.api import simulation as api
    from calibkit.cli.interrupts import raise_interrupted
    from calibkit.workflows import simulate as workflow

    target, name = (workflow, "select_poses") if where == "selection" else \
        (api, "simulation_report")
    original = getattr(target, name)

    hooks = []

    def interrupted_inside_a_finaliser(*args, **kwargs):
        hooks.append(sys.unraisablehook)  # Python reports the dropped exception through it
        _DropsItsException(lambda: raise_interrupted(signal.SIGINT, None))  # dropped at once
        return original(*args, **kwargs)

    monkeypatch.setattr(target, name, interrupted_inside_a_finaliser)
    status = main(["simulate", "--candidates", "40", "--select", "10", "--random-sets", "2",
                   "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert status == 130 and err == "error: interrupted\n"
    assert not (tmp_path / "s").exists()
    assert hooks and hooks[0].__qualname__.startswith("_quiet_about_interrupts")
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".ck-")]
    monkeypatch.undo()
    assert main(["simulate", "--candidates", "40", "--select", "10", "--random-sets", "0",
                 "--no-report", "--out", str(tmp_path / "t")]) == 0  # the next one starts afresh


def test_an_interrupt_turned_into_another_exception_is_still_one_line(tmp_path, capsys,
                                                                       monkeypatch):
    """Also seen: the handler ran inside a C extension's module initialisation (scipy's
    HiGHS wrapper), which reported its exception as "ImportError: initialization failed",
    a traceback and exit 1. With the signal recorded, it is the interrupt's line and 130."""
    from calibkit.cli.interrupts import raise_interrupted
    from calibkit.workflows import simulate as workflow

    def initialisation_that_converts(*args, **kwargs):
        try:
            raise_interrupted(signal.SIGINT, None)
        except BaseException:  # noqa: BLE001 - what the extension's initialisation does
            raise ImportError("initialization failed") from None

    monkeypatch.setattr(workflow, "select_poses", initialisation_that_converts)
    status = main(["simulate", "--candidates", "40", "--select", "10", "--random-sets", "2",
                   "--out", str(tmp_path / "s")])
    assert status == 130 and capsys.readouterr().err == "error: interrupted\n"
    assert not (tmp_path / "s").exists()


def test_the_quiet_hook_drops_only_interrupts():
    """The command's unraisable-exception hook drops an Interrupted (recorded, raised again
    later) and hands any other dropped exception to the previous hook."""
    from types import SimpleNamespace

    from calibkit.cli import _quiet_about_interrupts
    from calibkit.interruption import Interrupted

    seen = []
    hook = _quiet_about_interrupts(seen.append)
    hook(SimpleNamespace(exc_value=Interrupted(signal.SIGINT)))
    other = SimpleNamespace(exc_value=ValueError("a real bug in a finaliser"))
    hook(other)
    assert seen == [other]


def test_interrupt_after_the_run_has_finished_changes_nothing(tmp_path):
    """A Ctrl-C that arrives once the command has returned (outputs in place) neither
    prints a traceback nor changes the exit status."""
    from calibkit import cli

    previous = signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(SystemExit) as exited:
            _console_in_process(cli, ["fk"])  # a finished run: here a usage error
        assert exited.value.code == 2
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
        os.kill(os.getpid(), signal.SIGINT)  # ignored: no KeyboardInterrupt here
    finally:
        signal.signal(signal.SIGINT, previous)


def _console_in_process(cli, argv):
    saved = sys.argv
    sys.argv = ["calibkit", *argv]
    try:
        cli.console()
    finally:
        sys.argv = saved


def test_terminate_is_one_line(tmp_path):
    process = _console("simulate", "--random-sets", "1000", "--out", tmp_path / "s")
    _calibkit_handles_signals(process.pid)
    time.sleep(0.9)
    process.terminate()
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143 and err == "error: terminated\n"
    assert not (tmp_path / "s").exists()


def test_summaries_differ_between_runs_only_in_seconds(workspace, tmp_path, capsys):
    for k in (1, 2):
        assert run(["calibrate", "--measurements", workspace / "base" / "candidates.csv",
                    "--select", "30", "--out", tmp_path / f"c{k}"], capsys)[0] == 0
        assert run(["select", "--candidates", workspace / "base" / "candidates.csv",
                    "--count", "30", "--out", tmp_path / f"s{k}.csv"], capsys)[0] == 0
    for first, second in ((tmp_path / "c1" / "summary.json", tmp_path / "c2" / "summary.json"),
                          (tmp_path / "s1.json", tmp_path / "s2.json")):
        one = json.loads(first.read_text(), parse_constant=_no_constants)
        two = json.loads(second.read_text(), parse_constant=_no_constants)
        assert one != two  # the timings differ
        one, two = strip_seconds(one), strip_seconds(two)
        if "inputs" in one:  # the paths differ by design; the hashes must not
            for role in one["inputs"]:
                assert one["inputs"][role]["sha256"] == two["inputs"][role]["sha256"]
                one["inputs"][role].pop("path"), two["inputs"][role].pop("path")
        assert json.dumps(one) == json.dumps(two)
    for name in ("parameters.csv", "calibrated.urdf", "table65.csv", "selected.csv"):
        assert (tmp_path / "c1" / name).read_bytes() == (tmp_path / "c2" / name).read_bytes()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs Linux's /dev/full")
def test_a_full_standard_output_is_named(tmp_path):
    """``calibkit demo > /dev/full``: the one error line says that standard output refused
    the text (a bare "No space left on device" named nothing), exit 2."""
    with open("/dev/full", "w") as full:
        process = subprocess.run([sys.executable, "-m", "calibkit", "demo", "--count", "2",
                                  "--out", str(tmp_path / "demo")], stdout=full,
                                 stderr=subprocess.PIPE, text=True)
    assert process.returncode == 2
    assert process.stderr == "error: standard output: No space left on device\n"


@pytest.mark.parametrize("arguments, flag", [
    (["demo", "--seed", "-1"], "--seed"),  # numpy's ValueError with a traceback before
    (["select", "--candidates", "{w}/base/candidates.csv", "--count", "30", "--sigma-pos",
      "1e-308"], "--sigma-pos"),  # numpy's "Eigenvalues did not converge" before
    (["identify", "--measurements", "{w}/sel.csv", "--ftol", "1e-308"], "--ftol"),
])
def test_options_numpy_or_scipy_refused_are_one_line(workspace, tmp_path, capsys, arguments,
                                                     flag):
    """Values that numpy or scipy refused inside, with a traceback (a negative seed, a sigma
    whose weight overflows, a tolerance below machine epsilon): one line naming the option,
    exit 2, nothing written."""
    out = tmp_path / "out"
    status, err = run([a.format(w=workspace) for a in arguments] + ["--out", out], capsys)
    assert status == 2 and one_error_line(err) and flag in err, err
    assert not out.exists()


FIFO_INPUTS = """
import sys
from calibkit.cli import main
w, fifo, out = sys.argv[1:]
for arguments in (["identify", "--measurements", f"{w}/sel.csv", "--registration", fifo],
                  ["fk", "--joints", fifo], ["identifiability", "--robot", fifo, "--base",
                                             "base_link", "--tip", "tool"],
                  ["fk", "--joints", f"{w}/j.csv", "--parameters", fifo],
                  # a FIFO as the parameters.json beside a parameters file (it was read
                  # without a look, and fk waited for a writer)
                  ["fk", "--joints", f"{w}/j.csv", "--parameters", fifo[:-len("pipe.urdf")]
                   + "fit/parameters.csv"]):
    print("status", main([*arguments, "--out", out]), flush=True)
"""


def test_a_fifo_as_an_input_is_refused_not_waited_on(workspace, tmp_path):
    """A FIFO (or a device) given for a JSON, CSV or URDF input is named as such (a JSON
    input waited for a writer forever; CSV and URDF inputs said "file not found"): each read
    would block until something writes, and an input is read twice (its hash)."""
    fifo = tmp_path / "pipe.urdf"  # the suffix --robot asks of a URDF; the others take it
    os.mkfifo(fifo)
    (tmp_path / "fit").mkdir()
    shutil.copy(workspace / "id" / "parameters.csv", tmp_path / "fit" / "parameters.csv")
    os.mkfifo(tmp_path / "fit" / "parameters.json")
    process = subprocess.run([sys.executable, "-c", FIFO_INPUTS, str(workspace), str(fifo),
                              str(tmp_path / "out")], capture_output=True, text=True,
                             timeout=120)
    assert process.stdout.split() == ["status", "2"] * 5
    lines = process.stderr.splitlines()
    assert lines == [f"error: {path}: is a FIFO, expected a {kind} file"
                     for path, kind in ((fifo, "JSON"), (fifo, "CSV"), (fifo, "URDF"),
                                        (fifo, "CSV"),  # a parameters file too
                                        (tmp_path / "fit" / "parameters.json", "JSON"))]
    assert not (tmp_path / "out").exists()


def test_a_csv_field_beyond_the_csv_modules_limit_is_one_line(tmp_path, capsys):
    """A field of 200,000 characters (csv.Error from inside the reader before: a traceback
    in every command reading a CSV)."""
    joints = tmp_path / "long.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n" + "1" * 200_000 + ",0,0,0,0,0\n")
    status, err = run(["fk", "--joints", joints, "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert err.startswith(f"error: {joints}, line 2: not a CSV table calibkit reads (field "
                          "larger than field limit")
    assert not (tmp_path / "o.csv").exists()


@pytest.mark.parametrize("option, value", [("--gravity", "0,0,0"), ("--payload", "nan")])
def test_payload_options_are_checked_where_they_change_nothing(workspace, tmp_path, capsys,
                                                               option, value):
    """fk of nominal parameters (no compliances: --payload only warns that it changes nothing)
    still refuses a payload or gravity it could not use (they passed with exit 0)."""
    out = tmp_path / "o.csv"
    status, err = run(["fk", "--joints", workspace / "j.csv", option, value, "--out", out],
                      capsys)
    assert status == 2 and one_error_line(err) and option in err
    assert not out.exists()


@pytest.mark.parametrize("command", [
    ["fk", "--joints", "{w}/j.csv"],  # wrote the file without the slash, exit 0
    ["select", "--candidates", "{w}/base/candidates.csv", "--count", "30"],  # named a temp file
])
def test_an_output_file_named_as_a_folder_is_refused(workspace, tmp_path, capsys, command):
    """--out out.csv/ (a trailing separator: a folder's name) is one line naming the option,
    for every command alike, and nothing is written."""
    out = f"{tmp_path}/out.csv/"
    status, err = run([c.format(w=workspace) for c in command] + ["--out", out], capsys)
    assert status == 2 and one_error_line(err)
    assert err == f"error: --out {out} names a folder; give the name of the file to write\n"
    assert list(tmp_path.iterdir()) == []


def test_a_validation_file_in_other_units_is_refused_as_the_measurements_are(
        workspace, tmp_path, capsys):
    """identify --validate with positions in metres, read as mm: named like the same mistake
    in --measurements (it validated at 1180 mm, exit 0)."""
    validation = workspace / "base" / "candidates.csv"
    for column in "xyz":
        validation = rewrite_column(validation, tmp_path / "in_m.csv", column,
                                    lambda cell: repr(float(cell) / 1000))
    out = tmp_path / "id"
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--validate",
                       validation, "--out", out], capsys)
    assert status == 2 and one_error_line(err) and str(validation) in err
    assert "check --length-unit" in err
    assert not out.exists()


@pytest.mark.parametrize("first_line, expected", [
    ("# measured on 2026-12-01", "the first line starts with '#'; it must be the header"),
    ("q1;q2;q3;q4;q5;q6;x;y;z", "the header is separated by semicolons; calibkit reads "
                                "comma-separated files"),
    ("q1\tq2\tq3\tq4\tq5\tq6\tx\ty\tz", "the header is separated by tabs"),
])
def test_a_header_that_is_no_comma_separated_header(first_line, expected, tmp_path, capsys):
    """A comment line first, or a table separated by ';' or tabs, was reported as a field
    count of line 2 ("18 fields, expected 1") or as missing joint columns."""
    path = tmp_path / "m.csv"
    separator = ";" if ";" in first_line else "\t" if "\t" in first_line else ","
    path.write_text(first_line + "\n" + separator.join(["0.1"] * 9) + "\n")
    status, err = run(["identify", "--measurements", path, "--out", tmp_path / "o"], capsys)
    assert status == 2 and one_error_line(err) and "m.csv, line 1: " + expected in err, err


@pytest.mark.parametrize("first_line, expected", [
    (",q1,q2,q3,q4,q5,q6,x,y,z", "column 1 has no name in the header (the first; an index "
                                 "column written by pandas?)"),
    ("q1,q2,q3,q4,q5,q6,x,y,z,", "column 10 has no name in the header (after 'z')"),
])
def test_a_header_cell_without_a_name_is_located(first_line, expected, tmp_path, capsys):
    """An empty header cell (a pandas index column, a trailing comma) was "empty column name
    in the header", with no column to look at."""
    path = tmp_path / "m.csv"
    path.write_text(first_line + "\n" + ",".join(["0.1"] * first_line.count(",")) + ",0.1\n")
    status, err = run(["identify", "--measurements", path, "--out", tmp_path / "o"], capsys)
    assert status == 2 and one_error_line(err) and "m.csv, line 1: " + expected in err, err


def test_one_pose_is_named_with_its_file(workspace, tmp_path, capsys):
    """A one-row file ended with "1 poses give 6 equations ..." naming no file."""
    lines = (workspace / "sel.csv").read_text().splitlines()
    path = tmp_path / "one.csv"
    path.write_text("\n".join(lines[:2]) + "\n")
    status, err = run(["identify", "--measurements", path, "--out", tmp_path / "o"], capsys)
    assert status == 3 and one_error_line(err) and f"{path}: 1 pose gives 6 equations" in err


@pytest.mark.parametrize("rename, marker", [
    ({"sx": "SX", "sy": "SY", "sz": "SZ"}, False), ({"sgx": "Sgx"}, False),
    ({"x1": "X1", "y1": "Y1", "z1": "Z1"}, True), ({"x1": "x01", "y1": "y01", "z1": "z01"}, True),
    ({"x1": "x_1"}, True),
])
def test_a_measurement_column_spelled_otherwise_is_named(rename, marker, workspace, tmp_path,
                                                          capsys):
    """Sigma or marker columns in other capitals or with a leading zero or an underscore
    were ignored as unknown columns: the file's sigmas silently gave way to the defaults,
    or a marker was left out of the fit (exit 0 both)."""
    root = Path(__file__).resolve().parents[1]
    source = root / "examples" / "ur5" / "measurements.csv" if marker \
        else workspace / "sel.csv"
    lines = source.read_text().splitlines()
    header = [rename.get(c, c) for c in lines[0].split(",")]
    path = tmp_path / "m.csv"
    path.write_text("\n".join([",".join(header), *lines[1:]]) + "\n")
    robot = ["--robot", "ur5"] if marker else []
    status, err = run(["identify", *robot, "--measurements", path, "--out", tmp_path / "o"],
                      capsys)
    first = next(iter(rename.values()))
    assert status == 2 and one_error_line(err) and f"column '{first}' would be ignored; " \
        f"did you mean '{next(iter(rename))}'?" in err, err
    assert not (tmp_path / "o").exists()


def test_a_prismatic_joint_in_metres_is_named_in_the_gross_error_warning(tmp_path, capsys):
    """TIAGo's torso written in metres in a file read in mm (0.1-0.3 'mm' of a 350 mm
    stroke): refused as fk refuses it (exit 2, nothing written, review r221); with
    --ignore-joint-limits the fit warns of a residual far beyond the noise and names the
    joint."""
    urdf = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap" / \
        "tiago_48_schunk.urdf"
    robot = ["--robot", urdf, "--base", "base_link", "--tip", "wrist_ft_tool_link"]
    assert main([str(a) for a in ["simulate", *robot, "--measure", "position", "--candidates",
                                  "60", "--random-sets", "0", "--no-report", "--out",
                                  tmp_path / "sim"]]) == 0
    capsys.readouterr()
    metres = rewrite_column(tmp_path / "sim" / "candidates.csv", tmp_path / "m.csv", "q1",
                            lambda mm: repr(float(mm) / 1000))
    status, err = run(["identify", *robot, "--model", "offsets", "--measurements", metres,
                       "--no-report", "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "column 'q1': torso_lift_joint " \
        "(prismatic) is 0.0137...0.348 mm in every row, a thousandth of the 0...350 mm of its " \
        "URDF limits: is the file in another length unit (check --length-unit" in err, err
    assert not (tmp_path / "id").exists()
    status, err = run(["identify", *robot, "--model", "offsets", "--measurements", metres,
                       "--ignore-joint-limits", "--no-report", "--out", tmp_path / "id"],
                      capsys)
    assert status == 0 and err.startswith("warning: the fit leaves a position RMS of"), err
    assert "prismatic joint 1 (torso_lift_joint) spans" in err and "(in metres in a file " \
        "read in mm?)" in err


def test_an_option_given_twice_is_a_usage_error(tmp_path, capsys):
    """click keeps the last of a repeated option: `simulate --noise N1 --noise N2` simulated
    N2 alone with exit 0. Every command refuses a single-valued option given twice (exit 2,
    one line, nothing written); options that take several (--fix) and flags may repeat."""
    import click

    from calibkit.cli.app import COMMANDS, LazyGroup
    from calibkit.cli.command import CalibkitCommand

    group = LazyGroup()
    for name in COMMANDS:
        assert isinstance(group.get_command(click.Context(group), name), CalibkitCommand), name
    out = tmp_path / "sim"
    assert main(["simulate", "--noise", "N1", "--noise", "N2", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err == "error: option '--noise' is given 2 times; it takes one value (the last one " \
                  "would win)\n" and not out.exists()
    joints = tmp_path / "j.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    assert main(["fk", "--joints", str(joints), "--out", str(tmp_path / "a.csv"), "--out",
                 str(tmp_path / "b.csv")]) == 2
    assert "option '--out' is given 2 times" in capsys.readouterr().err
    assert not (tmp_path / "a.csv").exists() and not (tmp_path / "b.csv").exists()
    assert main(["identifiability", "--fix", "a2", "--fix", "d4"]) in (0, 2)
    assert "given 2 times" not in capsys.readouterr().err


def test_a_utf8_urdf_reads_under_an_ascii_locale(tmp_path):
    """A URDF declaring UTF-8 (a comment in it: "Gelenk für Achse 1") was read with the
    locale's encoding: under LANG=C "not a readable URDF ('ascii' codec ...)"."""
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(six_axis_urdf(SIX_AXES).replace(
        "<robot", '<?xml version="1.0" encoding="UTF-8"?>\n<!-- Gelenk für Achse 1 -->\n<robot',
        1), encoding="utf-8")
    script = ("import sys, pinocchio as pin; from calibkit.robots.registry import load_robot; "
              "from calibkit.robots.urdf_geometry import chain_geometry_models; "
              "robot = load_robot(sys.argv[1], 'base_link', 'tool'); "
              "chain_geometry_models(robot, pin.GeometryType.VISUAL); "
              "print(robot.chain.n_joints)")
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0",
           "PYTHONCOERCECLOCALE": "0"}
    done = subprocess.run([sys.executable, "-c", script, str(urdf)], capture_output=True,
                          text=True, env=env)
    assert done.returncode == 0 and done.stdout.split() == ["6"], done.stderr


def compliant_parameters(workspace, tmp_path, compliance_urad_per_nm) -> Path:
    """The workspace's identified parameters.csv with compliance rows c1..c6 (urad/Nm) added,
    in tmp_path/run (a parameters.json may be put beside it)."""
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    compliant = tmp_path / "run" / "parameters.csv"
    compliant.parent.mkdir()
    compliant.write_text("\n".join(
        [*lines, *(f"c{k},urad/Nm,0,{c},0,,I"
                   for k, c in enumerate(compliance_urad_per_nm, start=1))]) + "\n")
    return compliant


def without_frame_warning(err: str) -> str:
    """``err`` without fk's warning that its poses are in the tracker's frame, or may be
    (the workspace's calibration identified its base; without its parameters.json that is
    not known: test_correct.py checks those warnings)."""
    return "\n".join(line for line in err.splitlines()
                     if "so the poses are written in its measurement frame" not in line
                     and "so calibkit does not know whether its base_* rows" not in line)


def test_fk_warns_of_a_payload_forgotten_or_without_effect(workspace, tmp_path, capsys):
    """Compliances identified with a payload (parameters.json beside the file records it)
    and no --payload deflect under the links alone (a 175 kg calibration then ran 2.8 mm off
    at use, silently); a --payload without compliances deflects nothing. Each is a warning,
    and the run goes on; compliances identified without a payload (TIAGo's) warn of
    nothing. Compliances without a parameters.json beside them do not know their gravity
    direction: floor is assumed, and said (since 0.2.9)."""
    compliant = compliant_parameters(workspace, tmp_path, (0.0, 0.5, 0.0, 0.0, 0.0, 0.0))
    record = compliant.with_name("parameters.json")
    forgotten = "the compliances were identified with a payload of 175 kg"
    geometric = workspace / "id" / "parameters.csv"
    for payload_kg, parameters, extra, warned in (
            (175.0, compliant, [], forgotten),
            (175.0, compliant, ["--payload", "175,0,0,200"], None),
            (0.0, compliant, [], None),
            (None, compliant, [], "no parameters.json beside it records the gravity"),
            (None, compliant, ["--gravity", "floor"], None),
            (None, geometric, ["--payload", "175"], "--payload deflects nothing"),
            (None, geometric, ["--gravity", "ceiling"], "--gravity deflects nothing"),
            (None, geometric, ["--payload", "175", "--gravity", "ceiling"],
             "--payload and --gravity deflect nothing"),
            (None, geometric, [], None)):
        record.unlink(missing_ok=True)
        if payload_kg is not None:
            record.write_text(json.dumps({"compliance": {"identified_with": {
                "payload_mass_kg": payload_kg, "gravity_direction_base": [0, 0, -1]}}}))
        status, err = run(["fk", "--parameters", parameters, "--joints", workspace / "j.csv",
                           *extra, "--out", tmp_path / "o.csv"], capsys)
        assert status == 0
        err = without_frame_warning(err)
        assert (warned in err) if warned else "warning" not in err, err


def test_fk_keeps_the_mount_the_compliances_were_identified_on(workspace, tmp_path, capsys):
    """Compliances identified on a ceiling-mounted robot (parameters.json records gravity
    along +z): fk without --gravity took the floor's, 13 mm off under 175 kg, silently. It
    now takes the recorded direction; a --gravity more than 0.01 deg from it is warned of
    (0.573 deg too since 0.2.22, review r222), one within it (0.0057 deg) is not."""
    compliant = compliant_parameters(workspace, tmp_path, (0.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    compliant.with_name("parameters.json").write_text(json.dumps({"compliance": {
        "identified_with": {"payload_mass_kg": 175.0, "gravity_direction_base": [0, 0, 2]}}}))
    outputs = {}
    for label, extra in (("default", []), ("ceiling", ["--gravity", "ceiling"]),
                         ("near", ["--gravity", "0,0.0001,1"]),
                         ("tilted", ["--gravity", "0,0.01,1"]),
                         ("floor", ["--gravity", "floor"])):
        out = tmp_path / f"{label}.csv"
        status, err = run(["fk", "--parameters", compliant, "--joints", workspace / "j.csv",
                           "--payload", "175,0,0,200", *extra, "--out", out], capsys)
        assert status == 0
        outputs[label] = (out.read_text(), without_frame_warning(err))
    assert outputs["default"] == outputs["ceiling"]
    assert "warning" not in outputs["default"][1] and "warning" not in outputs["near"][1]
    assert "--gravity 0,0.01,1 is 0.573 deg from the direction" in outputs["tilted"][1]
    assert outputs["floor"][0] != outputs["ceiling"][0]
    assert "--gravity floor is 180 deg from the direction the compliances were identified " \
        "with (0,0,1 in the base frame" in outputs["floor"][1]


def test_a_payload_centre_of_mass_in_metres_is_warned_of(workspace, tmp_path, capsys):
    """--payload 175,0,0,0.2 (metres for 0,0,200 mm) identified the wrist compliances 50 %
    off, silently: a centre of mass within 1 mm of the tip but not at it is warned of, once,
    by every command that takes a payload."""
    compliant = compliant_parameters(workspace, tmp_path, (0.0, 1.0, 1.0, 0.0, 0.0, 0.0))
    for payload, warned in (("175,0,0,0.2", True), ("175,0,0,200", False), ("175", False),
                            ("0,0,0,0.2", False)):
        status, err = run(["fk", "--parameters", compliant, "--joints", workspace / "j.csv",
                           "--payload", payload, "--out", tmp_path / "o.csv"], capsys)
        assert status == 0
        assert err.count("the centre of mass is 0.2 mm from the tip frame") == int(warned), err


def test_a_payload_column_that_is_not_read_is_warned_of(workspace, tmp_path, capsys):
    """Rows measured with 175 kg and with none, marked in a column calibkit does not read
    (mass_kg; since 0.2.25 it reads payload_kg): a file that mixed payloads had fitted the
    compliances 30-50 % off, without a word. A column that looks like a payload per row is
    named as not read (identify and calibrate)."""
    lines = (workspace / "sel.csv").read_text().splitlines()
    marked = tmp_path / "marked.csv"
    marked.write_text("\n".join([lines[0] + ",mass_kg",
                                 *(line + (",175" if k % 2 else ",0")
                                   for k, line in enumerate(lines[1:]))]) + "\n")
    for command, extra in (("identify", []), ("calibrate", ["--select", "20"])):
        status, err = run([command, "--measurements", marked, *extra, "--no-report",
                           "--out", tmp_path / command], capsys)
        assert status == 0
        assert "column mass_kg is not read: each pose's payload is read from payload_kg " \
            "(kg) and payload_com_x_mm, payload_com_y_mm, payload_com_z_mm (mm, tip frame)" \
            in err, err
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--no-report",
                       "--out", tmp_path / "plain"], capsys)
    assert status == 0 and "is not read" not in err
    # the library's reader says the same, as a CalibkitWarning naming its own argument
    import calibkit as ck
    robot = ck.load_robot("irb6600")
    with pytest.warns(ck.CalibkitWarning, match=r"mass_kg is not read: each pose's payload"):
        ck.read_measurements(marked, robot)
    ck.read_measurements(workspace / "sel.csv", robot)  # an unexpected warning fails here


def test_a_deviations_file_that_moves_the_base_to_another_frame_is_refused(root, tmp_path,
                                                                          capsys):
    """A calibration's parameters.csv with the base identified carries the tracker's frame
    in base_x..base_rz (1.7 m, 2.6 rad on the UR5 example): as deviations it simulated a
    robot that far away, validated at 20 mm, exit 0. Refused (exit 2, nothing written); a
    true robot's millimetres pass, in the base as elsewhere."""
    lines = (root / "examples" / "irb6600" / "true_parameters.csv").read_text().splitlines()
    theta1 = next(line for line in lines if line.startswith("theta1,")).split(",")
    for base_x_mm, status in (("1500", 2), ("3", 0), ("theta1 + 60 mrad", 0),
                              ("base_z 1500", 2)):
        if base_x_mm.startswith("base_z"):  # along joint 1's axis: still another frame
            edited = [line if not line.startswith("base_z,") else
                      "base_z,mm,0,1500,1500000,," for line in lines]
        elif base_x_mm.startswith("theta1"):  # a joint zero, about joint 1's own axis
            value = float(theta1[3]) + 0.06
            edited = [line if not line.startswith("theta1,") else
                      f"theta1,rad,{theta1[2]},{value},{(value - float(theta1[2])) * 1e3},,"
                      for line in lines]
        else:
            edited = [line if not line.startswith("base_x,") else
                      f"base_x,mm,0,{base_x_mm},{float(base_x_mm) * 1e3},," for line in lines]
        path = tmp_path / f"deviations_{base_x_mm.replace(' ', '_')}.csv"
        path.write_text("\n".join(edited) + "\n")
        out = tmp_path / f"sim_{base_x_mm.replace(' ', '_')}"
        got, err = run(["simulate", "--deviations", path, "--candidates", "60", "--select",
                        "12", "--random-sets", "2", "--no-report", "--out", out], capsys)
        assert got == status, err
        if status == 2:
            assert re.search(r"the deviations move the base 150\d mm and [\d.]+ mrad", err), err
            assert not out.exists()


def test_simulate_takes_the_true_compliances_of_a_deviations_file(root, tmp_path, capsys):
    """A deviations file's compliance rows were ignored (the true robot took the default
    stiffnesses); now they are its stiffnesses (1/c, a zero rigid), and refused where they
    cannot be used."""
    lines = (root / "examples" / "irb6600" / "true_parameters.csv").read_text().splitlines()
    compliances = {2: 0.8, 3: 1.5, 5: 4.0}  # urad/Nm
    # the rigid joints' rows left out: a deviations file lists what deviates
    rows = [f"c{k},urad/Nm,0,{c},{c},,I" for k, c in compliances.items()]
    true_file = tmp_path / "true.csv"
    true_file.write_text("\n".join([*lines, *rows]) + "\n")
    small = ["--candidates", "40", "--select", "30", "--random-sets", "0", "--no-report"]
    args = ["simulate", "--deviations", true_file, *small, "--payload", "175,0,0,200"]
    assert run([*args, "--compliance", "2,3,5", "--out", tmp_path / "a"], capsys)[0] == 0
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    expected = [1e6 / compliances[k] if k in compliances else float("inf") for k in range(1, 7)]
    written = [float("inf") if k is None else k  # JSON has no inf: null, a rigid joint
               for k in summary["settings"]["stiffness_nm_per_rad"]]
    assert written == pytest.approx(expected, rel=1e-12)
    rigid = ["simulate", "--deviations", true_file, *small]  # no --payload: no deflection
    for command, message in ((rigid, "add --compliance"),
                             ([*args, "--compliance", "all", "--stiffness",
                               "1e6,1e6,1e6,1e6,1e6,1e6"],
                              "from --stiffness or from the deviations file's compliance "
                              "rows")):
        status, err = run([*command, "--out", tmp_path / "b"], capsys)
        assert status == 2 and one_error_line(err) and message in err
        assert not (tmp_path / "b").exists()


def test_running_out_of_memory_is_one_line(workspace, tmp_path, capsys, monkeypatch):
    """A problem too large for the memory the process may use ended in a MemoryError
    traceback (exit 1); it is a numerical failure with what to do about it."""
    from calibkit.io.csv_table import CsvTable  # noqa: PLC0415

    def exhausted(cls, path):
        raise MemoryError

    monkeypatch.setattr(CsvTable, "read", classmethod(exhausted))
    status, err = run(["fk", "--joints", workspace / "j.csv", "--out", tmp_path / "o.csv"],
                      capsys)
    assert status == 3 and one_error_line(err) and err.startswith("error: out of memory")
    assert not (tmp_path / "o.csv").exists()


def test_a_broken_or_stale_parameters_json_is_named_not_ignored(workspace, tmp_path, capsys):
    """The parameters.json beside a parameters file records the gravity and payload its
    compliances were identified with. Truncated, a folder, another robot's, or with a
    malformed gravity, it was ignored and floor gravity used (a ceiling calibration 19 mm off
    in fk, exit 0); each is now exit 2 naming it, as are a key given twice (the last had
    won), JSON nested too deeply (a traceback) and an integer too long for Python (called
    "not UTF-8 text"). An output may not replace it (fk, ik,
    correct and view wrote over it, exit 0). A negative compliance, which no joint has, is
    used as it is, with a warning naming it (it was silent)."""
    compliant = compliant_parameters(workspace, tmp_path, (0.0, 0.5, 0.0, 0.0, 0.0, 0.0))
    record = compliant.with_name("parameters.json")
    good = {"robot": "irb6600", "compliance": {"identified_with": {
        "payload_mass_kg": 175.0, "gravity_direction_base": [0, 0, 1]}}}
    joints = workspace / "j.csv"
    for label, write, expected in (
            ("truncated", lambda: record.write_text('{"robot": "irb6600", "compliance": {'),
             "not valid JSON (Expecting"),
            ("nested too deeply", lambda: record.write_text(
                '{"covariance": ' + "[" * 100_000 + "]" * 100_000 + "}"),
             "nested too deeply"),  # a RecursionError's traceback
            ("a key twice", lambda: record.write_text(json.dumps(good)[:-1]
                                                      + ', "compliance": null}'),
             "key 'compliance' appears twice"),  # the second had won in silence
            ("5000 digits", lambda: record.write_text('{"compliance": ' + "9" * 5000 + "}"),
             "an integer of 5000 digits is too large"),  # had been "not UTF-8 text"
            ("infinity", lambda: record.write_text(json.dumps(  # json.dumps writes Infinity
                {**good, "joints": [{"name": "c2", "calibration_load_range": [0.0, math.inf]}]})),
             "not valid JSON: Infinity is not a JSON number"),
            ("another robot", lambda: record.write_text(json.dumps(
                {**good, "robot": "ur5", "joints": [{"name": f"shoulder_{k}", "type":
                                                     "revolute"} for k in range(6)]})),
             "records a calibration of the joints shoulder_0, shoulder_1"),
            ("gravity not a list", lambda: record.write_text(json.dumps(
                {"compliance": {"identified_with": {"payload_mass_kg": 175.0,
                                                    "gravity_direction_base": "up"}}})),
             "'gravity_direction_base' should be a non-zero direction"),
            ("a folder", lambda: record.mkdir(), "is a folder, expected a JSON file")):
        write()
        out = tmp_path / f"{label}.csv"
        status, err = run(["fk", "--parameters", compliant, "--joints", joints, "--payload",
                           "175,0,0,200", "--out", out], capsys)
        assert status == 2 and err.startswith(f"error: {record}") and expected in err, err
        assert not out.exists()
        if record.is_dir():
            record.rmdir()
        else:
            record.unlink()
    record.write_text(json.dumps(good))
    before = record.read_bytes()
    status, err = run(["fk", "--parameters", compliant, "--joints", joints, "--payload",
                       "175,0,0,200", "--out", record], capsys)
    assert status == 2 and "is one of the input files" in err and record.read_bytes() == before
    (tmp_path / "neg").mkdir()
    negative = compliant_parameters(workspace, tmp_path / "neg",
                                    (0.0, -5.0, 0.0, 0.0, 0.0, 0.0))
    negative.with_name("parameters.json").write_text(json.dumps(good))
    status, err = run(["fk", "--parameters", negative, "--joints", joints, "--payload",
                       "175,0,0,200", "--out", tmp_path / "neg.csv"], capsys)
    assert status == 0 and "c2 = -5 urad/Nm negative, beyond its standard error" in err, err


def test_a_blunder_that_moves_a_known_base_is_named_beside_the_frame(root, tmp_path, capsys):
    """One row of the shipped IRB 6600 example with q2 typed as 1.6118 rad, 1.48 rad off and
    beyond its limit by 4.9 % of the range (the limits check allows 5 %): with its
    registration the fit moved joint 1's frame 56 mm, and the refusal blamed the registration
    alone. It names the row as the likely cause too."""
    example = root / "examples" / "irb6600"
    lines = (example / "measurements.csv").read_text().splitlines()
    cells = lines[5].split(",")
    cells[1] = "1.6118115642167634"
    lines[5] = ",".join(cells)
    edited = tmp_path / "m.csv"
    edited.write_text("\n".join(lines) + "\n")
    frame = tmp_path / "frame.json"
    assert run(["register", "--guides", example / "guides.csv", "--out", frame], capsys)[0] == 0
    status, err = run(["identify", "--measurements", edited, "--registration", frame,
                       "--no-report", "--out", tmp_path / "run"], capsys)
    assert status == 2 and one_error_line(err), err
    assert "check the --registration; or the pose of line 6 has by far the largest" in err


def test_a_calibration_is_used_with_the_same_arm_loaded_from_its_urdf(tmp_path, capsys):
    """A UR10 calibrated as the built-in robot and used through its URDF file: the robot's
    name differs (the file's stem), its joints do not, and fk reads the calibration (the
    record's check compared the names and refused it, exit 2)."""
    import calibkit as ck

    robot = ck.load_robot("ur10")
    rng = np.random.default_rng(4)
    joints = rng.uniform(-2.0, 2.0, (30, 6))
    data = ck.simulate_measurements(robot, joints, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    ck.identify(robot, data, ck.IdentifyOptions(model="complete"),
                base_known=True).save(tmp_path / "run", report=False)
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,-1,1,0.2,0.3,0.4\n")
    for spec in (["--robot", "ur10"], ["--robot", str(robot.urdf_path), "--base",
                                       "base_link", "--tip", "tool0"]):
        status, err = run(["fk", *spec, "--parameters", tmp_path / "run" / "parameters.csv",
                           "--joints", tmp_path / "j.csv", "--out", tmp_path / "fk.csv"],
                          capsys)
        assert status == 0, err


def test_a_negative_compliance_within_its_error_and_a_stale_record(workspace, tmp_path,
                                                                  capsys):
    """A fit's c3 of -0.03 +- 0.08 urad/Nm is noise about 0 and is not warned of at use
    (every fk warned, and claimed the calibration had); -5 with no standard error is. A
    parameters.json without a compliance record beside compliance rows (another,
    geometric calibration's) records no gravity: floor is assumed, and said (it was silent)."""
    lines = (workspace / "id" / "parameters.csv").read_text().splitlines()
    for label, rows, warned in (
            ("noise", ["c3,urad/Nm,0,-0.03,-0.03,0.08,I"], None),
            ("significant", ["c3,urad/Nm,0,-0.5,-0.5,0.1,I"], "c3 = -0.5 urad/Nm negative"),
            ("edited", ["c3,urad/Nm,0,-5,-5,,I"], "c3 = -5 urad/Nm negative")):
        folder = tmp_path / label
        folder.mkdir()
        compliant = folder / "parameters.csv"
        others = [f"c{k},urad/Nm,0,0.5,0.5,0.1,I" for k in (1, 2, 4, 5, 6)]
        compliant.write_text("\n".join([*lines, *others, *rows]) + "\n")
        (folder / "parameters.json").write_text(json.dumps({"robot": "irb6600"}))
        status, err = run(["fk", "--parameters", compliant, "--joints", workspace / "j.csv",
                           "--payload", "175,0,0,200", "--out", folder / "fk.csv"], capsys)
        assert status == 0
        assert ("negative, beyond" in err) == (warned is not None), err
        if warned:
            assert warned in err
        assert "no parameters.json beside it records the gravity direction" in err



@pytest.mark.parametrize("cell, hinted", [("", True), ("NaN", True), ("x", False)])
def test_a_marker_not_seen_in_a_pose_is_named_with_what_to_do(cell, hinted, ur5, tmp_path,
                                                              capsys):
    """One empty (or NaN) cell of a marker whose other two are given is named by its line
    and column with what a marker not seen looks like (all three empty); emptied so, the
    file calibrates (a typo's cell gets no such hint)."""
    joints = ck.candidate_poses(ur5, 12, seed=4).joints
    data = ck.simulate_measurements(ur5, joints, kind=ck.MeasurementKind.POSITION,
                                    markers_m=[(0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)],
                                    rng=np.random.default_rng(1))
    path = tmp_path / "m.csv"
    ck.write_measurements(path, data, ur5)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    row = lines[5].split(",")
    row[header.index("y2")] = cell
    lines[5] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    status, err = run(["identify", "--robot", "ur5", "--measurements", path, "--no-report",
                       "--out", tmp_path / "id"], capsys)
    assert status == 2 and one_error_line(err) and "line 6, column 'y2'" in err
    assert ("empty cell beside x2, z2: a marker not seen in a pose has all of x2, y2, z2 "
            "empty" in err) == hinted
    assert not (tmp_path / "id").exists()
    if hinted:
        for column in ("x2", "z2"):
            row[header.index(column)] = cell
        lines[5] = ",".join(row)
        path.write_text("\n".join(lines) + "\n")
        assert main(["identify", "--robot", "ur5", "--measurements", str(path),
                     "--no-report", "--out", str(tmp_path / "id2")]) == 0
        summary = json.loads((tmp_path / "id2" / "summary.json").read_text())
        assert summary["points_not_seen_identification"] == {"marker1": 0, "marker2": 1,
                                                             "marker3": 0}
