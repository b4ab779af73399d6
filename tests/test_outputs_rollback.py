"""Several outputs of one run are replaced all or none (review r224 F1), the .json beside
select's and candidates' --out replaces only a record of that command (F5), an old output
folder that cannot be removed is named in a warning (F8), and the messages of review r224
F10 about --fix, view --selection and folder outputs.

Read-only files are made with ``chattr +i`` (root may write any file otherwise); those tests
are skipped where it is unavailable, and every flag is undone in a ``finally``."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
from contextlib import contextmanager
from pathlib import Path

import pytest

from calibkit.cli import main
from calibkit.errors import CalibkitWarning, InputError
from calibkit.io import atomic
from calibkit.io.atomic import write_files, write_folder


def run(args, capsys):
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def one_error_line(err: str) -> bool:
    return err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".ck-"))


def contents(*paths: Path) -> dict[str, bytes | None]:
    return {p.name: p.read_bytes() if p.exists() else None for p in paths}


@contextmanager
def immutable(path: Path):
    """``path`` made immutable (chattr +i) for the block; the test is skipped where that is
    not possible (not root, no chattr, a file system without the flag)."""
    if os.geteuid() != 0 or shutil.which("chattr") is None:
        pytest.skip("chattr +i needs root and chattr")
    made = subprocess.run(["chattr", "+i", str(path)], capture_output=True)
    if made.returncode != 0:
        pytest.skip(f"chattr +i failed here: {made.stderr.decode(errors='replace').strip()}")
    try:
        yield
    finally:
        subprocess.run(["chattr", "-i", str(path)], check=True)


def test_select_replaces_neither_file_when_its_json_cannot_be(workspace, tmp_path, capsys):
    """The repro of F1: with the .json read-only, the CSV had held the 25 new rows and the
    JSON the 30 old ones, after exit 2."""
    candidates, out, record = tmp_path / "c.csv", tmp_path / "s.csv", tmp_path / "s.json"
    shutil.copy(workspace / "base" / "candidates.csv", candidates)
    select = ["select", "--candidates", candidates, "--out", out, "--count"]
    assert run([*select, "30"], capsys)[0] == 0
    before = contents(out, record)
    with immutable(record):
        status, _, err = run([*select, "25"], capsys)
        assert contents(out, record) == before
    assert status == 2 and one_error_line(err), err
    assert f"error: --out {out}'s record {record}: cannot write it (" in err
    assert leftovers(tmp_path) == []
    assert run([*select, "25"], capsys)[0] == 0  # the run that was refused does change both
    assert len(out.read_text().splitlines()) == 26
    assert len(json.loads(record.read_text())["rows"]) == 25


def test_correct_keeps_its_out_when_the_rapid_module_cannot_be_replaced(workspace, tmp_path,
                                                                       capsys):
    out, module = tmp_path / "t.csv", tmp_path / "p.mod"
    correct = ["correct", "--parameters", workspace / "id" / "parameters.csv", "--branch", "2",
               "--rapid", module, "--out", out, "--targets"]
    assert run([*correct, workspace / "targets.csv"], capsys)[0] == 0
    three = tmp_path / "three.csv"
    three.write_text("\n".join((workspace / "targets.csv").read_text().splitlines()[:4]) + "\n")
    before = contents(out, module)
    with immutable(module):
        status, _, err = run([*correct, three], capsys)
        assert contents(out, module) == before
    assert status == 2 and err.splitlines()[-1].startswith(f"error: --rapid {module}: cannot")
    assert leftovers(tmp_path) == []
    assert run([*correct, three], capsys)[0] == 0
    assert len(out.read_text().splitlines()) == 4 and out.read_bytes() != before["t.csv"]


def _replace_failing(monkeypatch, failing):
    """os.replace raising EIO once, on the call ``failing(source, destination)`` picks."""
    original = os.replace
    calls = []

    def replace(source, destination, *args, **kwargs):
        calls.append((Path(source).name, Path(destination).name))
        if failing(Path(source), Path(destination)) and not getattr(replace, "done", False):
            replace.done = True
            raise OSError(5, "Input/output error")
        return original(source, destination, *args, **kwargs)
    monkeypatch.setattr(atomic.os, "replace", replace)
    return calls


@pytest.mark.parametrize("where", ["b moved in", "c moved in", "b moved aside"])
def test_a_failed_replace_puts_every_previous_file_back(where, tmp_path, monkeypatch):
    """a and b exist, c is new (written in the order a, c, b): whichever step fails, a and b
    keep their bytes (and b its permissions), c does not appear, and no hidden file stays
    behind."""
    a, b, c = tmp_path / "a.csv", tmp_path / "b.json", tmp_path / "c.mod"
    a.write_bytes(b"old a\n")
    b.write_bytes(b"old b\n")
    os.chmod(b, 0o640)
    name, step = where.split(" ", 1)
    if step == "moved in":
        def failing(source, destination):
            return source.name.startswith(".ck-") and destination.name.startswith(name)
    else:
        def failing(source, destination):
            return source.name.startswith(name)
    calls = _replace_failing(monkeypatch, failing)
    with pytest.raises(InputError) as caught:
        write_files({"out": (a, "new a\n"), "rapid": (c, "new c\n"),
                     "the .json beside --out": (b, "new b\n")})
    shown = {"b": f"the .json beside --out {b}", "c": f"`rapid` {c}"}[name]
    assert str(caught.value) == f"{shown}: cannot write it (Input/output error)"
    assert contents(a, b, c) == {"a.csv": b"old a\n", "b.json": b"old b\n", "c.mod": None}
    assert os.stat(b).st_mode & 0o777 == 0o640
    assert leftovers(tmp_path) == []
    assert any(s.startswith(".ck-") and s.endswith(".old") and d == "a.csv" for s, d in calls)
    monkeypatch.undo()
    write_files({"out": (a, "new a\n"), "sidecar": (b, "new b\n"), "rapid": (c, "new c\n")})
    assert contents(a, b, c) == {"a.csv": b"new a\n", "b.json": b"new b\n",
                                 "c.mod": b"new c\n"}
    assert leftovers(tmp_path) == []


def test_an_old_folder_that_cannot_be_removed_is_named(tmp_path, monkeypatch):
    out = tmp_path / "run"
    write_folder(out, {"a.csv": "old\n"})
    monkeypatch.setattr(atomic.shutil, "rmtree", lambda *args, **kwargs: None)
    with pytest.warns(CalibkitWarning) as caught:
        write_folder(out, {"a.csv": "new\n"})
    assert (out / "a.csv").read_text() == "new\n"
    (left,) = leftovers(tmp_path)
    assert (tmp_path / left / "a.csv").read_text() == "old\n"
    assert [str(w.message) for w in caught] == [
        f"`out` {out} is written, but its previous folder could not be removed and is left "
        f"as {tmp_path / left} (still holding a.csv); delete it yourself (it holds only the "
        "previous output)"]


def test_an_old_folder_with_an_immutable_file_is_warned_of(tmp_path, capsys):
    """The repro of F8: exit 0 and nothing said, the old folder hidden beside the new."""
    out = tmp_path / "d"
    assert run(["demo", "--count", "2", "--out", out], capsys)[0] == 0
    (kept,) = [p for p in out.iterdir() if p.is_file()][:1]
    try:
        with immutable(kept):
            status, _, err = run(["demo", "--count", "2", "--out", out], capsys)
            (left,) = leftovers(tmp_path)
            assert (tmp_path / left / kept.name).is_file()
    finally:
        for folder in tmp_path.glob(".ck-*"):
            subprocess.run(["chattr", "-i", str(folder / kept.name)])
            shutil.rmtree(folder)
    assert status == 0 and f"warning: --out {out} is written, but its previous folder could " \
        f"not be removed and is left as {tmp_path / left} (still holding " in err


@pytest.mark.parametrize("command", ["select", "candidates"])
def test_the_json_beside_out_replaces_only_its_own_record(command, workspace, tmp_path,
                                                         capsys):
    """F5: a user's notes.json beside notes.csv had been replaced without a word, and a
    symbolic link there had made the record overwrite the file it pointed to."""
    args = {"select": ["select", "--candidates", workspace / "base" / "candidates.csv",
                       "--count", "12"],
            "candidates": ["candidates", "--count", "12"]}[command]
    out, record = tmp_path / "notes.csv", tmp_path / "notes.json"
    record.write_text('{"my": "notes"}\n')
    status, _, err = run([*args, "--out", out], capsys)
    assert status == 2 and one_error_line(err)
    assert f"error: --out {out}: {record} beside it exists and is no record of calibkit " \
           f"{command}, and the record would replace it; move it or choose another --out" in err
    assert record.read_text() == '{"my": "notes"}\n' and not out.exists()
    record.unlink()
    victim = tmp_path / "victim.csv"
    victim.write_text("mine\n")
    record.symlink_to(victim)
    status, _, err = run([*args, "--out", out], capsys)
    assert status == 2 and one_error_line(err) and f"{record} beside it is a symbolic link" in err
    assert victim.read_text() == "mine\n" and not out.exists()
    record.unlink()
    for _ in range(2):  # its own record, of the run before, is replaced
        status, stdout, err = run([*args, "--out", out], capsys)
        assert status == 0, err
        assert stdout.rstrip().endswith(f"{out} and {record}") or \
            stdout.rstrip().endswith(f"{out} and their settings to {record}")
    assert leftovers(tmp_path) == []


def test_fix_with_commas_says_it_is_repeated(workspace, capsys):
    status, _, err = run(["identify", "--measurements", workspace / "sel.csv", "--fix",
                          "a1,d1,alpha1", "--no-report", "--out", workspace / "unused"], capsys)
    assert status == 2 and one_error_line(err)
    assert "error: --fix names an unknown parameter 'a1,d1,alpha1'; --fix takes one name and " \
           "is repeated once per name (--fix a1 --fix d1); expected names among base_x," in err
    status, _, err = run(["identify", "--measurements", workspace / "sel.csv", "--fix", "zz",
                          "--no-report", "--out", workspace / "unused"], capsys)
    assert status == 2 and "unknown parameter 'zz'; expected one of" in err
    assert not (workspace / "unused").exists()


def test_a_selection_row_past_the_joints_file_names_it(workspace, tmp_path, capsys):
    selection = tmp_path / "s.json"
    selection.write_text('{"rows": [0, 5]}')
    status, _, err = run(["view", "--joints", workspace / "j.csv", "--selection", selection,
                          "--html", tmp_path / "v.html"], capsys)
    assert status == 2 and one_error_line(err)
    assert f"{selection}: row 5 is not a row of the --joints file (0..0: another file's " \
           "selection?)" in err
    selection.with_name("t.json").write_text('{"rows": [0, 30]}')
    status, _, err = run(["view", "--measurements", workspace / "sel.csv", "--selection",
                          selection.with_name("t.json"), "--html", tmp_path / "v.html"], capsys)
    assert status == 2 and "row 30 is not a row of the --measurements file (0..29" in err


def test_a_symbolic_link_in_a_folder_output_is_named_as_one(workspace, tmp_path, capsys):
    out = tmp_path / "o"
    shutil.copytree(workspace / "id", out)
    (out / "parameters.csv").unlink()
    (out / "parameters.csv").symlink_to(workspace / "id" / "parameters.csv")
    status, _, err = run(["identify", "--measurements", workspace / "sel.csv", "--no-report",
                          "--out", out], capsys)
    assert status == 2 and one_error_line(err)
    assert f"error: --out {out} holds 'parameters.csv' as a symbolic link, where this command " \
           "writes a regular file of its own" in err
    assert (out / "parameters.csv").is_symlink()
