"""Outputs that appear whole or not at all, and never destroy what is not theirs.

Rules (docs/interface.md, "Outputs"):
- Only regular files are written or replaced: a directory, FIFO, device or socket where an
  output file should go is an input error. A symbolic link is followed: the file it points to
  is replaced, and the temporary file is made beside that file (same file system).
- Input files are never modified: an output that resolves to an input is an error.
- Several output files of one run are all checked before any is written, then written to
  temporary files, then moved into place together, all or none: each previous file is first
  renamed aside (hidden, beside it) and all are put back if any step fails.
- A folder output is staged as a sibling folder and renamed into place as a whole; a previous
  folder stays until the new one is complete (one that cannot then be removed is left
  hidden beside it, with a warning naming it). An existing folder may only hold regular files
  with names that the command writes (a previous run's output); anything else in it is the
  user's and makes the run refuse the folder. No input may lie inside it.
- Interrupts (SIGINT, SIGTERM, SIGHUP) are held off while files are moved into place.
"""

from __future__ import annotations

import os
import shutil
import signal
import stat
import tempfile
import warnings
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

from calibkit.arguments import file_path
from calibkit.errors import CalibkitWarning, InputError
from calibkit.interruption import SIGNALS, raise_if_pending
from calibkit.io.files import file_kind

_PREFIX = ".ck-"  # short, so that a long output name still leaves room for temporary names

PathLike = str | os.PathLike


def _resolved(path: PathLike) -> Path:
    return Path(os.path.realpath(os.fspath(path)))


def _check_parent(option: str, shown: PathLike, target: Path) -> None:
    for parent in (target.parent, *target.parent.parents):
        if parent.exists():
            if not parent.is_dir():
                raise InputError(f"{_named(option)} {shown}: {parent} is a file, not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise InputError(f"{_named(option)} {shown}: cannot write into {parent} "
                                 "(permission denied)")
            return


def _input_set(inputs: Iterable[PathLike | None]) -> set[Path]:
    return {_resolved(p) for p in inputs if p is not None}


def check_output_file(option: str, path: PathLike, inputs: Iterable[PathLike | None] = ()
                      ) -> Path:
    """The real path an output file will be written to; an InputError if it may not be."""
    if str(path) == "":
        raise InputError(f"{_named(option)} is empty; give the name of the file to write")
    file_path(option, path, "the file to write (text or a pathlib.Path)")
    text = os.fspath(path)
    if text.endswith(("/", os.sep)) or os.path.basename(text) in (".", ".."):
        # a folder's name (the path resolves without the separator: "f.csv/" wrote f.csv)
        raise InputError(f"{_named(option)} {path} names a folder; give the name of the file to "
                         "write")
    target = _resolved(path)
    if target in _input_set(inputs):
        raise InputError(f"{_named(option)} {path} is one of the input files; choose another name")
    _check_parent(option, path, target)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise InputError(f"{_named(option)} {path}: {exc.strerror}") from None
    if mode is not None and not stat.S_ISREG(mode):
        raise InputError(f"{_named(option)} {path} is {file_kind(mode)}; only regular files are "
                         "written or replaced")
    return target


def refuse_overwriting_inputs(outputs: Mapping[str, PathLike | None],
                              inputs: Iterable[PathLike | None]) -> None:
    """Inputs are never modified: an output path that is one of the inputs is an error."""
    known = list(inputs)
    seen: dict[Path, tuple[str, PathLike]] = {}
    for option, path in outputs.items():
        if path is not None:
            target = check_output_file(option, path, known)
            if target in seen:
                raise InputError(f"{_named(option)} {path} is also "
                                 f"{_named(seen[target][0])}; give each output its own name")
            seen[target] = (option, path)
    _refuse_nested(seen)


def _refuse_nested(targets: Mapping[Path, tuple[str, PathLike]]) -> None:
    """An output file may not be the folder of another ({target: (option, path)})."""
    for target, (option, path) in targets.items():
        for other, (other_option, other_path) in targets.items():
            if target in other.parents:
                raise InputError(f"{_named(option)} {path} is the folder of {_named(other_option)} "
                                 f"{other_path}; give each output its own name")


@contextmanager
def _interrupts_held() -> Iterator[None]:
    """The block that commits outputs: the interrupts wait until it is done (main thread
    only), and an interrupt whose exception was dropped before it stops it from starting, so
    nothing is written."""
    signals = set(SIGNALS)
    try:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    except (ValueError, OSError):  # not the main thread
        raise_if_pending()
        yield
        return
    try:
        raise_if_pending()
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _umask() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return umask


def _make_parents(target: Path) -> list[Path]:
    """Create the missing folders above ``target``; returns them, outermost first."""
    missing = [p for p in (target.parent, *target.parent.parents) if not p.exists()]
    missing.reverse()
    for folder in missing:
        folder.mkdir()
    return missing


def write_files(outputs: Mapping[str, tuple[PathLike, str]],
                inputs: Iterable[PathLike | None] = ()) -> None:
    """Write ``{option: (path, text)}``: every path is checked first, then all texts go to
    temporary files beside their targets, then all are moved into place, all or none
    (:func:`_commit`). ``option`` is an API option's name (shown in backticks) or a phrase
    that names the file on its own ("the .json beside --out")."""
    known = list(inputs)
    targets: dict[Path, tuple[str, PathLike, str]] = {}
    for option, (path, text) in outputs.items():
        target = check_output_file(option, path, known)
        if target in targets:
            raise InputError(f"{_named(option)} {path} is also {_named(targets[target][0])}; "
                             "give each output its own name")
        targets[target] = (option, path, text)
    _refuse_nested({target: (option, path) for target, (option, path, _) in targets.items()})
    created: list[Path] = []
    staged: list[tuple[str, Path]] = []
    writing: tuple[str, PathLike] | None = None
    try:
        new_mode = 0o666 & ~_umask()
        for target, (option, path, text) in targets.items():
            writing = (option, path)
            created += _make_parents(target)
            handle, temporary = tempfile.mkstemp(dir=target.parent, prefix=_PREFIX,
                                                 suffix=".tmp")
            staged.append((temporary, target))
            with os.fdopen(handle, "w", newline="", encoding="utf-8") as stream:
                stream.write(text)
            os.chmod(temporary, _mode_of(target, new_mode))
        writing = None
        with _interrupts_held():
            _commit(staged, {target: (option, path) for target, (option, path, _)
                             in targets.items()})
    except BaseException as exc:
        for temporary, _ in staged:
            Path(temporary).unlink(missing_ok=True)
        _remove_folders(created)
        if isinstance(exc, OSError) and writing is not None:
            raise _write_error(*writing, exc) from None
        raise


def _commit(staged: list[tuple[str, Path]], shown: Mapping[Path, tuple[str, PathLike]]) -> None:
    """Move each staged ``(temporary, target)`` into place, all or none: every existing
    target is first moved aside (a hidden name beside it; a file that cannot be renamed, say
    immutable or held open, stops the run before any is replaced), then the new files are
    moved in; on any failure every target gets its previous file back (or none, where it had
    none) and the error names the output (``shown``: {target: (option, path)})."""
    aside: dict[Path, Path] = {}  # target -> the hidden name of its previous file
    placed: list[Path] = []
    current = staged[0][1] if staged else None
    try:
        for _, current in staged:
            if os.path.lexists(current):
                aside[current] = _moved_aside(current)
        for temporary, current in staged:
            os.replace(temporary, current)
            placed.append(current)
    except BaseException as exc:
        kept = _put_back(aside, placed)
        if isinstance(exc, OSError) and current is not None:
            error = _write_error(*shown[current], exc)
            if kept:
                error = InputError(f"{error}; the previous files could not all be put back: "
                                   f"move {', '.join(f'{h} to {t}' for t, h in kept)}")
            raise error from None
        raise
    for target, hidden in aside.items():
        try:
            hidden.unlink()
        except OSError:
            _warn_of_leftover(*shown[target], hidden, "file")


def _moved_aside(target: Path) -> Path:
    """Rename ``target`` to a new hidden name beside it; that name."""
    handle, name = tempfile.mkstemp(dir=target.parent, prefix=_PREFIX, suffix=".old")
    os.close(handle)
    try:
        os.replace(target, name)
    except BaseException:
        Path(name).unlink(missing_ok=True)
        raise
    return Path(name)


def _put_back(aside: Mapping[Path, Path], placed: list[Path]) -> list[tuple[Path, Path]]:
    """Undo a partial :func:`_commit`: the new files in ``placed`` removed, each previous
    file renamed back; the ``(target, hidden)`` pairs that could not be renamed back."""
    kept = []
    for target in placed:
        if target not in aside:
            target.unlink(missing_ok=True)
    for target, hidden in aside.items():
        try:
            os.replace(hidden, target)
        except OSError:
            kept.append((target, hidden))
    return kept


def _named(option: str) -> str:
    """An output as a message names it: an option's name in backticks (the command line
    shows its flag), a phrase as it is."""
    return f"`{option}`" if option.isidentifier() else option


def _warn_of_leftover(option: str, path: PathLike, leftover: Path, what: str,
                      held: str = "") -> None:
    """The output ``path`` is complete, but the hidden ``leftover`` (its previous ``what``;
    ``held``: what is still in it) could not be removed."""
    warnings.warn(f"{_named(option)} {path} is written, but its previous {what} could not be "
                  f"removed and is left as {leftover}{held}; delete it yourself (it holds "
                  "only the previous output)", CalibkitWarning, stacklevel=4)


def _still_in(folder: Path) -> str:
    """What a folder that could not be removed still holds, for a message."""
    try:
        names = sorted(os.listdir(folder))
    except OSError:
        return ""
    shown = ", ".join(names[:3]) + (", ..." if len(names) > 3 else "")
    return f" (still holding {shown})" if names else ""


def _remove_folders(created: list[Path]) -> None:
    """Remove the folders a failed write created (outermost first in ``created``)."""
    for folder in reversed(created):
        try:
            folder.rmdir()
        except OSError:
            pass


def _mode_of(target: Path, new_mode: int) -> int:
    """The permissions an output gets: those of the file or folder it replaces (a private
    output stays private), else ``new_mode``."""
    try:
        return stat.S_IMODE(os.stat(target).st_mode) & 0o777  # not set-user-ID and the like
    except OSError:
        return new_mode


def _write_error(option: str, path: PathLike, error: OSError) -> InputError:
    """An OS error while writing ``path``, named by the user's path rather than by the
    temporary name it was raised for."""
    return InputError(f"{_named(option)} {path}: cannot write it ({error.strerror or error})")


def write_text_atomic(path: PathLike, text: str, option: str = "out",
                      inputs: Iterable[PathLike | None] = ()) -> None:
    """One output file (see :func:`write_files`)."""
    write_files({option: (path, text)}, inputs)


def check_output_folder(option: str, path: PathLike, names: Iterable[str],
                        inputs: Iterable[PathLike | None] = (),
                        other_runs: Iterable[str] = ()) -> Path:
    """The real path of a folder output; an InputError if it may not be (re)placed there.
    ``names`` are the file names the command writes into it; ``other_runs`` those it writes
    on other runs, which an existing folder may hold only beside one of ``names`` (an old
    output of the command: a user's own validation.csv alone in the folder had been
    replaced without a word)."""
    if str(path) == "":
        raise InputError(f"{_named(option)} is empty; give the name of the folder to write")
    file_path(option, path, "the folder to write (text or a pathlib.Path)")
    target = _resolved(path)
    allowed, others = set(names), set(other_runs) - set(names)
    try:
        here: Path | None = _resolved(os.getcwd())
    except OSError:  # the current folder was deleted: the output cannot hold it
        here = None
    if here is not None and (target == here or target in here.parents):
        raise InputError(f"{_named(option)} {path} is the current folder or holds it; the output "
                         "folder is replaced as a whole, so name a folder inside it")
    _check_parent(option, path, target / "x")
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise InputError(f"{_named(option)} {path}: {exc.strerror}") from None
    for known in _input_set(inputs):
        if known == target or target in known.parents:
            raise InputError(f"{_named(option)} {path} contains the input {known}; the folder is "
                             "replaced as a whole, so choose another")
    if mode is not None:
        if not stat.S_ISDIR(mode):
            kind = "a file" if stat.S_ISREG(mode) else file_kind(mode)
            raise InputError(f"{_named(option)} {path} is {kind}; a folder output needs a new or "
                             "existing folder")
        entries = sorted(os.scandir(target), key=lambda e: e.name)
        old_output = any(entry.name in allowed for entry in entries)
        if old_output:
            allowed |= others  # an old output's: its other runs' files go with it
        for entry in entries:
            if entry.name in allowed and (entry.is_symlink() or not entry.is_file()):
                kind = "a symbolic link" if entry.is_symlink() else \
                    file_kind(entry.stat(follow_symlinks=False).st_mode)
                raise InputError(f"{_named(option)} {path} holds '{entry.name}' as {kind}, "
                                 "where this command writes a regular file of its own; "
                                 "choose a new or empty folder (the folder is replaced as a "
                                 "whole)")
            if entry.name not in allowed:
                what = "a folder" if entry.is_dir(follow_symlinks=False) else "a file"
                how = "that this command does not write" if entry.name not in others \
                    or old_output else \
                    "beside none of the files an earlier run of this command wrote (a name " \
                    "it writes on other runs)"
                raise InputError(f"{_named(option)} {path} holds {what} '{entry.name}' {how}; "
                                 "choose a new or empty folder (the folder is replaced as a "
                                 "whole)")
    return target


def write_folder(path: PathLike, files: Mapping[str, str], inputs: Iterable[PathLike | None] = (),
                 option: str = "out", names: Iterable[str] = ()) -> None:
    """Write ``{name: text}`` as the folder ``path``, whole or not at all. ``names``: further
    file names the command writes on other runs (an old folder may hold them)."""
    for name in files:
        if not name or "/" in name or name in (".", ".."):
            raise ValueError(f"not a plain file name: {name!r}")
    target = check_output_folder(option, path, list(files), inputs, other_runs=names)
    created: list[Path] = []
    try:
        created = _make_parents(target)
        staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=_PREFIX))
    except OSError as exc:
        _remove_folders(created)
        raise _write_error(option, path, exc) from None
    old: Path | None = None
    try:
        umask = _umask()
        for name, text in files.items():
            (staging / name).write_text(text, encoding="utf-8")
            os.chmod(staging / name, _mode_of(target / name, 0o666 & ~umask))
        os.chmod(staging, _mode_of(target, 0o777 & ~umask))
        with _interrupts_held():
            if target.exists():
                old = Path(tempfile.mkdtemp(dir=target.parent, prefix=_PREFIX))
                os.replace(target, old)
            try:
                os.replace(staging, target)
            except BaseException:
                if old is not None:
                    os.replace(old, target)
                    old = None
                raise
    except BaseException as exc:
        shutil.rmtree(staging, ignore_errors=True)
        _remove_folders(created)
        if isinstance(exc, OSError):
            raise _write_error(option, path, exc) from None
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
            if os.path.lexists(old):  # a file in it immutable, held open (NFS), ...
                _warn_of_leftover(option, path, old, "folder", _still_in(old))
