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


# Under pytest-xdist: the modules whose tests took longest (the 0.2.25 suite's --durations,
# summed per module), sent to the workers first, so that the last work left is short
# (longest-first balances two workers; pytest-xdist's default order, by the number of tests
# a group has, had sent a long module last).
LONGEST_MODULES = (
    "test_sigma_rejection.py", "test_simulate_compliance.py", "test_hostile_inputs.py",
    "test_selection.py", "test_identification.py", "test_simulate_robots.py",
    "test_workcell.py", "test_progress.py", "test_visual.py", "test_validation_range.py",
    "test_variance_components.py", "test_docs_api.py", "test_resisted_rows_covariance.py",
    "test_identification_statistics.py", "test_stepwise.py", "test_examples.py",
    "test_view_server.py", "test_simulate.py", "test_golden_outputs.py",
    "test_inverse_kinematics.py", "test_screw_ik.py", "test_workcell_envelope.py",
    "test_registration_std.py", "test_api_arguments.py", "test_view_scene.py",
)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    """Each test without an xdist_group is grouped with its module's (--dist loadgroup
    sends a group to one worker), so a module's module-scoped fixtures are made once, not
    once per worker (test_validation_range's Tiago runs had been made twice, 7 s each under
    load); the longest modules come first."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::")[0]))
    rank = {name: k for k, name in enumerate(LONGEST_MODULES)}

    def order(indexed):
        index, item = indexed
        return rank.get(Path(str(item.fspath)).name, len(rank)), index
    items[:] = [item for _, item in sorted(enumerate(items), key=order)]
