"""Outputs (issue #16): only regular files are written or replaced, inputs are never touched,
several outputs of a run appear together or not at all, folder outputs whole or absent, and
every file-system refusal is one ``error:`` line with exit status 2."""

from __future__ import annotations

import os
import shutil
import stat

import pytest

from calibkit.cli import main
from calibkit.errors import InputError
from calibkit.io import atomic
from calibkit.io.atomic import write_files, write_folder


def run(args, capsys):
    status = main([str(a) for a in args])
    err = capsys.readouterr().err
    return status, err


def one_error_line(err: str) -> bool:
    return err.startswith("error: ") and err.count("\n") == 1 and "Traceback" not in err


def leftovers(folder) -> list[str]:
    """Temporary names calibkit may have left behind."""
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(".ck-"))


@pytest.mark.parametrize("command", [
    ["fk", "--joints", "{j}", "--out", "{f}/o.csv"],
    ["demo", "--count", "2", "--out", "{f}/d"],
    ["simulate", "--random-sets", "0", "--candidates", "40", "--select", "10", "--out",
     "{f}/s"],
])
def test_out_below_a_regular_file(command, workspace, tmp_path, capsys):
    blocker = tmp_path / "f"
    blocker.write_text("a file\n")
    args = [a.format(j=workspace / "j.csv", f=blocker) for a in command]
    status, err = run(args, capsys)
    assert status == 2 and one_error_line(err) and "is a file, not a folder" in err
    assert blocker.read_text() == "a file\n" and leftovers(tmp_path) == []


def test_out_a_dangling_symlink_writes_its_target(workspace, tmp_path, capsys):
    link = tmp_path / "out"
    link.symlink_to(tmp_path / "elsewhere" / "run")
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--out", link],
                      capsys)
    assert status == 0, err
    assert link.is_symlink() and (tmp_path / "elsewhere" / "run" / "summary.json").is_file()


def test_out_a_symlink_to_another_file_system(workspace, tmp_path, capsys):
    other = "/dev/shm"
    if not os.path.isdir(other) or os.stat(other).st_dev == os.stat(tmp_path).st_dev:
        pytest.skip("no second file system to link to")
    target = os.path.join(other, f"calibkit-test-{os.getpid()}.csv")
    link = tmp_path / "o.csv"
    link.symlink_to(target)
    try:
        status, err = run(["fk", "--joints", workspace / "j.csv", "--out", link], capsys)
        assert status == 0, err
        assert link.is_symlink() and open(target).read().startswith("q1,")
    finally:
        if os.path.exists(target):
            os.unlink(target)
    assert leftovers(tmp_path) == []


def test_unwritable_place_is_one_line(workspace, tmp_path, capsys):
    """One line naming the user's path (it named calibkit's temporary /proc/.ck-*.tmp)."""
    status, err = run(["fk", "--joints", workspace / "j.csv", "--out", "/proc/o.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert "--out /proc/o.csv: cannot write it (" in err and ".ck-" not in err
    status, err = run(["identify", "--measurements", workspace / "sel.csv", "--out",
                       "/proc/run"], capsys)
    assert status == 2 and one_error_line(err)
    assert "--out /proc/run: cannot write it (" in err and ".ck-" not in err


def test_an_output_that_is_the_folder_of_another_is_refused_first(workspace, tmp_path,
                                                                  capsys):
    """correct --out j/k.csv --rapid j made the folder j for k.csv, wrote it, then failed on
    the module ("Is a directory", naming a temporary file) and left k.csv behind."""
    status, err = run(["correct", "--parameters", workspace / "id" / "parameters.csv",
                       "--targets", workspace / "targets.csv", "--branch", "0",
                       "--out", tmp_path / "j" / "k.csv", "--rapid", tmp_path / "j"], capsys)
    assert status == 2 and one_error_line(err)
    assert f"--rapid {tmp_path / 'j'} is the folder of --out {tmp_path / 'j' / 'k.csv'}" in err
    assert os.listdir(tmp_path) == []


def test_a_replaced_output_keeps_its_permissions(workspace, tmp_path, capsys):
    """A private output (600; its folder 700) became world-readable when a run replaced it."""
    out = tmp_path / "o.csv"
    for mode in (0o600, 0o640):
        assert run(["fk", "--joints", workspace / "j.csv", "--out", out], capsys)[0] == 0
        out.chmod(mode)
        assert run(["fk", "--joints", workspace / "j.csv", "--out", out], capsys)[0] == 0
        assert stat.S_IMODE(out.stat().st_mode) == mode
    folder = tmp_path / "run"
    write_folder(folder, {"a.csv": "1\n"})
    folder.chmod(0o700)
    (folder / "a.csv").chmod(0o600)
    write_folder(folder, {"a.csv": "2\n", "b.csv": "3\n"})
    assert stat.S_IMODE(folder.stat().st_mode) == 0o700
    assert stat.S_IMODE((folder / "a.csv").stat().st_mode) == 0o600
    assert stat.S_IMODE((folder / "b.csv").stat().st_mode) == 0o666 & ~_umask()


def test_out_the_current_folder_is_refused(workspace, tmp_path, capsys, monkeypatch):
    """identify --out . in an empty folder replaced the current folder itself (the shell was
    left in a deleted folder); its parent would be replaced with everything in it."""
    inside = tmp_path / "here"
    inside.mkdir()
    monkeypatch.chdir(inside)
    for out in (".", ".."):
        status, err = run(["identify", "--measurements", workspace / "sel.csv", "--out", out],
                          capsys)
        assert status == 2 and one_error_line(err)
        assert f"--out {out} is the current folder or holds it" in err
    assert inside.is_dir() and os.listdir(inside) == []


@pytest.mark.parametrize("command", [
    ["fk", "--joints", "{j}", "--out", ""],
    ["simulate", "--random-sets", "0", "--out", ""],
])
def test_an_empty_out_is_not_the_current_folder(command, workspace, tmp_path, capsys,
                                                monkeypatch):
    """An empty --out (a shell variable left unset) would name the current folder, which a
    folder output would replace as a whole: it is refused as empty."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "keep.txt").write_text("mine\n")
    status, err = run([a.format(j=workspace / "j.csv") for a in command], capsys)
    assert status == 2 and one_error_line(err) and "--out is empty" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keep.txt"]


def test_a_long_legal_file_name(workspace, tmp_path, capsys):
    name = "x" * 240 + ".csv"  # 244 characters: the longest names leave no room for suffixes
    status, err = run(["fk", "--joints", workspace / "j.csv", "--out", tmp_path / name], capsys)
    assert status == 0, err
    assert (tmp_path / name).read_text().startswith("q1,") and leftovers(tmp_path) == []


def test_candidates_never_replaces_its_robot_urdf(tmp_path, capsys, irb6600):
    urdf = tmp_path / "r.urdf"
    shutil.copy(irb6600.urdf_path, urdf)
    before = urdf.read_bytes()
    status, err = run(["candidates", "--robot", urdf, "--base", "base_link", "--tip", "L",
                       "--count", "5", "--out", urdf], capsys)
    assert status == 2 and one_error_line(err) and "is one of the input files" in err
    assert urdf.read_bytes() == before


def test_rapid_and_out_may_not_be_the_same_file(workspace, tmp_path, capsys):
    same = tmp_path / "same.csv"
    status, err = run(["correct", "--parameters", workspace / "id" / "parameters.csv",
                       "--targets", workspace / "targets.csv", "--branch", "0", "--rapid", same,
                       "--out", same], capsys)
    assert status == 2 and one_error_line(err) and "give each output its own name" in err
    assert not same.exists()


@pytest.mark.parametrize("special", ["fifo", "device", "folder"])
def test_out_that_is_not_a_regular_file_is_refused(special, workspace, tmp_path, capsys):
    path = {"fifo": tmp_path / "pipe.csv", "device": "/dev/null",
            "folder": tmp_path / "dir.csv"}[special]
    if special == "fifo":
        os.mkfifo(path)
    elif special == "folder":
        path.mkdir()
    status, err = run(["fk", "--joints", workspace / "j.csv", "--out", path], capsys)
    assert status == 2 and one_error_line(err)
    assert "only regular files" in err or "is a directory" in err  # click checks folders
    mode = os.stat(path).st_mode
    assert {"fifo": stat.S_ISFIFO, "device": stat.S_ISCHR, "folder": stat.S_ISDIR}[special](mode)


def test_a_users_folder_inside_a_folder_output_is_kept(tmp_path, capsys):
    keep = tmp_path / "keep"
    (keep / "summary.json").mkdir(parents=True)
    (keep / "summary.json" / "mine.txt").write_text("my notes\n")
    status, err = run(["demo", "--count", "2", "--out", keep], capsys)
    assert status == 2 and one_error_line(err) and "summary.json" in err
    assert (keep / "summary.json" / "mine.txt").read_text() == "my notes\n"


def test_second_output_failing_leaves_no_first(tmp_path, workspace, capsys):
    (tmp_path / "c.json").mkdir()  # where candidates writes its settings
    status, err = run(["candidates", "--count", "5", "--out", tmp_path / "c.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert not (tmp_path / "c.csv").exists()
    blocker = tmp_path / "f"
    blocker.write_text("")
    status, err = run(["correct", "--parameters", workspace / "id" / "parameters.csv",
                       "--targets", workspace / "targets.csv", "--branch", "0", "--rapid",
                       blocker / "x.mod", "--out", tmp_path / "targets_out.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert not (tmp_path / "targets_out.csv").exists() and leftovers(tmp_path) == []


def _failing_on(name, exception):
    """A write_text that raises ``exception`` when the file ``name`` is written."""
    original = atomic.Path.write_text

    def write_text(self, text, *args, **kwargs):
        if self.name == name:
            raise exception
        return original(self, text, *args, **kwargs)
    return write_text


@pytest.mark.parametrize("exception, raised", [
    (OSError(28, "No space left on device"), InputError),  # named by the folder, not a temp
    (KeyboardInterrupt(), KeyboardInterrupt)])
def test_folder_output_whole_or_not_at_all(exception, raised, tmp_path, monkeypatch):
    out = tmp_path / "run"
    write_folder(out, {"a.csv": "old a\n", "b.csv": "old b\n"})
    monkeypatch.setattr(atomic.Path, "write_text", _failing_on("b.csv", exception))
    with pytest.raises(raised) as caught:
        write_folder(out, {"a.csv": "new a\n", "b.csv": "new b\n"})
    if raised is InputError:
        assert str(caught.value) == f"`out` {out}: cannot write it (No space left on device)"
    assert sorted(p.name for p in out.iterdir()) == ["a.csv", "b.csv"]
    assert (out / "a.csv").read_text() == "old a\n"  # the previous folder, untouched
    assert leftovers(tmp_path) == []
    with pytest.raises(raised):
        write_folder(tmp_path / "new", {"a.csv": "a\n", "b.csv": "b\n"})
    assert not (tmp_path / "new").exists() and leftovers(tmp_path) == []


def test_folder_output_replaces_a_previous_run_as_a_whole(tmp_path):
    out = tmp_path / "run"
    write_folder(out, {"a.csv": "1\n", "report.html": "x"}, names=["a.csv", "report.html"])
    write_folder(out, {"a.csv": "2\n"}, names=["report.html"])
    assert sorted(p.name for p in out.iterdir()) == ["a.csv"]  # no stale report
    assert (out / "a.csv").read_text() == "2\n"
    assert stat.S_IMODE(os.stat(out).st_mode) == 0o777 & ~_umask()


def test_a_file_of_other_runs_alone_is_the_users(tmp_path, capsys):
    """A name the command writes only on other runs (identify's validation.csv, a calibrate
    split) is an old output's only beside one of the files written now: a user's own
    validation.csv alone in the folder had been deleted by `identify --out` without a word.
    Beside an old output it goes with the folder, as before."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "validation.csv").write_text("my held-out data\n")
    with pytest.raises(InputError, match="holds a file 'validation.csv' beside none of the "
                                         "files an earlier run of this command wrote"):
        write_folder(out, {"a.csv": "1\n"}, names=["validation.csv"])
    assert (out / "validation.csv").read_text() == "my held-out data\n"
    # the commands refuse it before any work (their early check takes the same rule)
    from calibkit.cli import main

    assert main(["identify", "--measurements", str(tmp_path / "missing.csv"), "--out",
                 str(out)]) == 2
    assert "holds a file 'validation.csv' beside none" in capsys.readouterr().err
    (out / "a.csv").write_text("0\n")  # now an old output of the command
    write_folder(out, {"a.csv": "1\n"}, names=["validation.csv"])
    assert sorted(p.name for p in out.iterdir()) == ["a.csv"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def test_several_files_are_checked_before_any_is_written(tmp_path):
    (tmp_path / "b.json").mkdir()
    with pytest.raises(InputError, match="only regular files"):
        write_files({"out": (tmp_path / "a.csv", "a\n"), "sidecar": (tmp_path / "b.json", "b")})
    assert not (tmp_path / "a.csv").exists() and leftovers(tmp_path) == []


def test_an_input_too_large_for_a_calibration_is_refused_unread(tmp_path, capsys):
    """A 1 GiB file took 6.4 GB of memory to be found not a CSV (a MemoryError traceback
    under a memory limit); a file above MAX_INPUT_BYTES is refused before it is read."""
    huge = tmp_path / "huge.csv"
    with open(huge, "wb") as stream:  # sparse: no disk space taken
        stream.truncate(600 * 2**20)
    status, err = run(["fk", "--joints", huge, "--out", tmp_path / "o.csv"], capsys)
    assert status == 2 and one_error_line(err)
    assert "huge.csv: is 600 MiB; calibkit reads input files of up to 512 MiB" in err
    assert not (tmp_path / "o.csv").exists()


def test_identifiability_checks_its_out_before_printing(tmp_path, capsys, irb6600):
    """identifiability printed its table, then refused an --out that was its input URDF."""
    urdf = tmp_path / "arm.urdf"
    shutil.copy(irb6600.urdf_path, urdf)
    status = main(["identifiability", "--robot", str(urdf), "--base", "base_link", "--tip",
                   "L", "--out", str(urdf)])
    captured = capsys.readouterr()
    assert status == 2 and captured.out == "" and "is one of the input files" in captured.err


def test_a_deleted_current_folder_does_not_stop_a_run(tmp_path, capsys, monkeypatch):
    """The current-folder check read os.getcwd(), which fails in a deleted folder: "error:
    No such file or directory" for an output named by its absolute path."""
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    status, err = run(["demo", "--count", "2", "--out", tmp_path / "d"], capsys)
    assert status == 0, err
    assert (tmp_path / "d").is_dir()
