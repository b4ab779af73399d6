"""An option typed on the command line that changes nothing in that run is named in a
warning (it had passed in silence); the same option with what it needs, or set by a config
file, is not."""

from __future__ import annotations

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
    }


@pytest.mark.parametrize("option", ["rapid-module", "f-scale", "removal-fraction", "host"])
def test_an_option_without_effect_is_named(workspace, tmp_path, capsys, option):
    arguments, given, needs, warning = commands(workspace, tmp_path)[option]
    status, err = run(arguments + given, capsys)
    assert status == 0 and f"{warning} " in err, err
    assert err.count(warning) == 1
    status, err = run(arguments, capsys)  # not typed: nothing to say
    assert status == 0 and "no effect" not in err
    if needs is not None:  # with what it needs it has its effect
        status, err = run(arguments + given + needs, capsys)
        assert status == 0 and "no effect" not in err
    config = tmp_path / "run.toml"
    config.write_text(f"[{arguments[0]}]\n{given[0][2:]} = {given[1]!r}\n".replace(
        "'2'", "2").replace("'0.2'", "0.2"))
    status, err = run(["--config", config] + arguments, capsys)  # a file for several runs
    assert status == 0 and "no effect" not in err
