"""Shared fixtures: robots are loaded once per session."""

from __future__ import annotations

import os
import sys
from pathlib import Path

# Bytecode as a default Python keeps it, in the source tree's __pycache__ (git ignores it):
# this machine sets PYTHONDONTWRITEBYTECODE, so every process the tests start (the xdist
# workers, each command run in a subprocess, each `simulate --jobs` server) compiled
# calibkit's modules from source again, 0.3 s each (importing the simulate command: 0.86 s
# without its bytecode, 0.55 s with). Set before calibkit is first imported, below.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import pytest  # noqa: E402 (after the bytecode setting)

from calibkit.robots.registry import load_robot  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


@pytest.fixture(scope="session", autouse=True)
def one_blas_thread():
    """The tests' own matrices are small too: one BLAS thread, as the library uses (a second
    thread only spins when another process holds the other core)."""
    from calibkit.blas_threads import single_blas_thread

    with single_blas_thread():
        yield


@pytest.fixture(scope="session")
def irb6600():
    return load_robot("irb6600")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def workspace(tmp_path_factory):
    """The set-up of issue #16's hostile-input cases, made once: a chapter-5 simulation
    (base/candidates.csv), 30 selected poses (sel.csv), their identification (id/), a joints
    file (j.csv) and six targets (targets.csv)."""
    from calibkit.cli import main

    folder = tmp_path_factory.mktemp("workspace")
    assert main(["simulate", "--noise", "N1", "--random-sets", "0", "--no-report", "--out",
                 str(folder / "base")]) == 0
    assert main(["select", "--candidates", str(folder / "base" / "candidates.csv"), "--count",
                 "30", "--out", str(folder / "sel.csv")]) == 0
    assert main(["identify", "--measurements", str(folder / "sel.csv"), "--no-report",
                 "--out", str(folder / "id")]) == 0
    (folder / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    lines = (folder / "base" / "candidates.csv").read_text().splitlines()[:6]
    (folder / "targets.csv").write_text(
        "\n".join(",".join(line.split(",")[12:18]) for line in lines) + "\n")
    return folder
