"""Atomic outputs: a file appears complete or not at all; a folder gets its files together."""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path


def write_text_atomic(path: str | Path, text: str) -> None:
    """Write ``text`` to a temporary file beside ``path``, then rename it over ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w", newline="") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # as an ordinary new file, not mkstemp's 0600
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@contextmanager
def staged_directory(out: str | Path):
    """Yield a temporary folder; on success its files move into ``out`` (created if needed),
    on error nothing reaches ``out``."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.", suffix=".tmp"))
    try:
        yield staging
        out.mkdir(parents=True, exist_ok=True)
        for item in sorted(staging.iterdir()):
            target = out / item.name
            if target.is_dir() and not target.is_symlink():
                shutil.rmtree(target)
            os.replace(item, target)
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def refuse_overwriting_inputs(outputs: dict[str, str | Path | None],
                              inputs: list[str | Path | None]) -> None:
    """Inputs are never modified: an output path that is one of the inputs is an error."""
    from calibkit.errors import InputError

    known = {Path(p).resolve() for p in inputs if p is not None}
    for option, path in outputs.items():
        if path is not None and Path(path).resolve() in known:
            raise InputError(f"{option} {path} is one of the input files; choose another name")
