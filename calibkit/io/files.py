"""File facts: hashes of the inputs recorded next to outputs, and what an input path is."""

from __future__ import annotations

import hashlib
import stat
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from calibkit.errors import InputError


def file_kind(mode: int) -> str:
    """What a ``stat`` mode that is not a regular file's is, for a message."""
    if stat.S_ISDIR(mode):
        return "a folder"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


# an input this large is not a calibration's (a million poses are ~250 MB of CSV): reading
# one took six times its size in memory (a 1 GiB file: 6.4 GB, a MemoryError under a limit)
MAX_INPUT_BYTES = 512 * 2**20


def check_input_file(path: Path, expected: str, missing: str = "file not found") -> None:
    """An InputError naming ``path`` unless it is a regular file (``expected``: e.g. "a CSV
    file"): ``missing`` if there is none; a folder, FIFO, device or socket by its kind (a
    FIFO's read blocks until something writes to it, a device's may never end, and calibkit
    reads an input twice: once for its content, once for the hash of the run record); a
    file larger than MAX_INPUT_BYTES."""
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise InputError(missing, file=str(path)) from None
    except OSError as exc:  # a symbolic-link loop, a permission on the way
        raise InputError(f"cannot be read ({exc.strerror or exc})", file=str(path)) from None
    if not stat.S_ISREG(mode):
        raise InputError(f"is {file_kind(mode)}, expected {expected}", file=str(path))
    size = path.stat().st_size
    if size > MAX_INPUT_BYTES:
        raise InputError(f"is {size / 2**20:,.0f} MiB; calibkit reads input files of up to "
                         f"{MAX_INPUT_BYTES // 2**20} MiB (a million measured poses take "
                         "about 250 MB)", file=str(path))


def sha256_of(path: str | Path) -> str:
    """The SHA-256 digest (hex) of the file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def arrays_sha256(arrays: Iterable[np.ndarray | None]) -> str:
    """The SHA-256 digest (hex) of ``arrays`` as float64 little-endian bytes in C order, one
    after the other (None left out): the fingerprint of data given in memory, as a file's
    bytes are of a file's."""
    digest = hashlib.sha256()
    for array in arrays:
        if array is not None:
            digest.update(np.ascontiguousarray(array, dtype="<f8").tobytes())
    return digest.hexdigest()


def describe_inputs(inputs: dict[str, str]) -> dict[str, dict[str, str]]:
    """{role: {"path": ..., "sha256": ...}} for the input files of a run."""
    return {role: {"path": str(path), "sha256": sha256_of(path)} for role, path in inputs.items()}
