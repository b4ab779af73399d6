"""An option typed on the command line that changes nothing in that run is named in a
warning (it had passed in silence); the same option with what it needs, or set by a config
file, is not."""

from __future__ import annotations

import json

import pytest

from calibkit.cli import main


def run(args, capsys):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def commands(workspace, tmp_path):
    """(arguments without the option, the option's arguments, what it needs, the warning)."""
    candidates = workspace / "base" / "candidates.csv"
    parameters = workspace / "id" / "parameters.csv"
    targets = tmp_path / "targets.csv"  # the first, on its branch 0
    targets.write_text("".join((workspace / "targets.csv").open().readlines()[:2]))
    return {
        "rapid-module": (["correct", "--parameters", parameters, "--targets",
                          targets, "--branch", "0", "--out",
                          tmp_path / "c.csv"], ["--rapid-module", "Cell1", "--zone", "z10"],
                         ["--rapid", tmp_path / "c.mod"],
                         "warning: --rapid-module, --zone have no effect without --rapid"),
        "f-scale": (["identify", "--measurements", workspace / "sel.csv", "--no-report",
                     "--out", tmp_path / "id"], ["--f-scale", "2"], ["--loss", "huber"],
                    "warning: --f-scale has no effect with --loss linear"),
        "removal-fraction": (["select", "--candidates", candidates, "--count", "30",
                              "--method", "detmax", "--out", tmp_path / "s.csv"],
                             ["--removal-fraction", "0.2"], ["--init", "decreased"],
                             "warning: --removal-fraction has no effect with a random "
                             "initial set"),
        "host": (["view", "--parameters", parameters, "--html", tmp_path / "v.html"],
                 ["--host", "127.0.0.2"], None,
                 "warning: --host has no effect with --html"),
        "error-scale": (["view", "--parameters", parameters, "--html", tmp_path / "v.html"],
                        ["--error-scale", "5"], ["--measurements", workspace / "sel.csv"],
                        "warning: --error-scale has no effect without --measurements"),
        # the selected rows carry the simulation's sigma columns
        "sigma-pos": (["identify", "--measurements", workspace / "sel.csv", "--no-report",
                       "--out", tmp_path / "id"], ["--sigma-pos", "0.2"], None,
                      "warning: --sigma-pos has no effect where the file gives each row's "
                      "sigmas (sx, sy, sz)"),
        "sigma-rot": (["select", "--candidates", candidates, "--count", "30", "--measure",
                       "position", "--marker", "100,0,0", "--out", tmp_path / "s.csv"],
                      ["--sigma-rot", "5"], None,
                      "warning: --sigma-rot has no effect with --measure position"),
        "seed": (["select", "--candidates", candidates, "--count", "30", "--out",
                  tmp_path / "s.csv"], ["--seed", "7"], ["--restarts", "1"],
                 "warning: --seed has no effect with the decreased initial set and "
                 "--restarts 0"),
        "calibrate seed": (["calibrate", "--measurements", workspace / "sel.csv", "--select",
                            "20", "--no-report", "--out", tmp_path / "cal"], ["--seed", "7"],
                           ["--restarts", "1"],
                           "warning: --seed has no effect with --restarts 0"),
        "jobs": (["simulate", "--noise", "N1", "--random-sets", "0", "--no-report",
                  "--candidates", "60", "--out", tmp_path / "sim"], ["--jobs", "2"], None,
                 "warning: --jobs has no effect with --random-sets 0 and --no-report"),
        "path-steps": (["candidates", "--count", "5", "--seed", "1", "--out",
                        tmp_path / "p.csv"],  # seed 0's five poses do not chain
                       ["--path-steps", "30"], ["--path"],
                       "warning: --path-steps has no effect without --path"),
    }


@pytest.mark.parametrize("option", ["rapid-module", "f-scale", "removal-fraction", "host",
                                    "error-scale", "sigma-pos", "sigma-rot", "seed",
                                    "calibrate seed", "path-steps", "jobs"])
def test_an_option_without_effect_is_named(workspace, tmp_path, capsys, option):
    arguments, given, needs, warning = commands(workspace, tmp_path)[option]
    status, err = run(arguments + given, capsys)
    assert status == 0 and any(line.startswith(warning) for line in err.splitlines()), err
    assert err.count(warning) == 1
    status, err = run(arguments, capsys)  # not typed: nothing to say
    assert status == 0 and "no effect" not in err
    if needs is not None:  # with what it needs it has its effect
        status, err = run(arguments + given + needs, capsys)
        assert status == 0 and "no effect" not in err
    config = tmp_path / "run.toml"
    try:  # a number as a number (2, 0.2), else a text
        value = str(json.loads(given[1]))
    except ValueError:
        value = repr(given[1])
    config.write_text(f"[{arguments[0]}]\n{given[0][2:]} = {value}\n")
    status, err = run(["--config", config] + arguments, capsys)  # a file for several runs
    assert status == 0 and "no effect" not in err


def test_the_sigmas_are_named_only_where_no_file_takes_them(workspace, tmp_path, capsys):
    """--sigma-pos and --sigma-rot have their effect on a file without sigma columns, and on
    a validation file without them beside one with them."""
    import csv

    with (workspace / "sel.csv").open() as stream:
        rows = list(csv.DictReader(stream))
    kept = [c for c in rows[0] if c not in ("sx", "sy", "sz", "sgx", "sgy", "sgz")]
    plain = tmp_path / "plain.csv"
    plain.write_text(",".join(kept) + "\n" + "".join(
        ",".join(row[c] for c in kept) + "\n" for row in rows))
    sigmas = ["--sigma-pos", "0.2", "--sigma-rot", "1"]
    for files in (["--measurements", plain], ["--measurements", workspace / "sel.csv",
                                               "--validate", plain]):
        status, err = run(["identify", *files, *sigmas, "--no-report", "--out",
                           tmp_path / f"id{len(files)}"], capsys)
        assert status == 0 and "no effect" not in err, err
    status, err = run(["identify", "--measurements", workspace / "sel.csv", *sigmas,
                       "--no-report", "--out", tmp_path / "both"], capsys)
    assert "--sigma-pos has no effect" in err and "--sigma-rot has no effect where the " \
        "file gives each row's sigmas (sgx, sgy, sgz)" in err
