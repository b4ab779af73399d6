"""The head start of ``simulate --jobs N``'s workers (calibkit/cli/early_workers.py): which
command lines ask for it, and that it preloads the modules of the tasks they run."""

from __future__ import annotations

import pytest

from calibkit.cli import early_workers
from calibkit.cli.early_workers import preloaded_modules, requested_jobs
from calibkit.report.figures import PLOTTING_MODULE, FigureTask
from calibkit.simulation.monte_carlo import SetTask


@pytest.mark.parametrize("argv, jobs", [
    (["simulate", "--jobs", "2", "--out", "x"], 2),
    (["simulate", "--out", "x", "--jobs=3"], 3),
    (["simulate", "--jobs", "0"], 0),
    (["--config", "c.toml", "simulate", "--jobs", "2"], 2),
    (["--config=c.toml", "simulate", "--jobs", "4"], 4),
    (["simulate", "--out", "x"], None),  # the default, one process
    (["simulate", "--jobs"], None),  # click reports the missing value
    (["simulate", "--jobs", "two"], None),  # click reports the bad value
    (["simulate", "--jobs", "-1"], None),
    (["simulate", "--", "--jobs", "2"], None),
    (["identify", "--jobs", "2"], None),  # not simulate
    (["--config", "simulate", "identify", "--jobs", "2"], None),  # a file named simulate
    ([], None),
])
def test_the_command_lines_that_start_workers_early(argv, jobs):
    assert requested_jobs(argv) == jobs


@pytest.mark.parametrize("argv, plots", [
    (["simulate", "--jobs", "2"], True),
    (["simulate", "--jobs", "2", "--report"], True),
    (["simulate", "--no-report", "--jobs", "2"], False),
    (["simulate", "--no-report", "--jobs", "2", "--report"], True),  # the last one wins
    (["simulate", "--report", "--jobs", "2", "--no-report"], False),
])
def test_the_server_preloads_the_modules_of_the_tasks_and_the_plots_for_a_report(argv, plots):
    """The sets' and the figures' modules, and the plots (matplotlib) when the workers will
    draw a report's figures; not without a report, where they would only make the worker
    join the sets later (scripts/bench_simulate.py)."""
    tasks = {SetTask.__module__, FigureTask.__module__}
    assert set(preloaded_modules(argv)) == (tasks | {PLOTTING_MODULE} if plots else tasks)
    assert early_workers.PLOTTING_MODULE == PLOTTING_MODULE


def test_a_server_that_cannot_start_early_is_left_to_the_sets(monkeypatch):
    """The head start is best effort: a fork server that fails to start here (no sockets,
    no /dev/shm...) raises nothing before the command's own error handling."""
    from calibkit.simulation import parallel

    def refuse(modules):
        raise OSError("no fork server here")

    monkeypatch.setattr(parallel, "start_worker_server", refuse)
    early_workers.start_workers_early(["simulate", "--jobs", "2"])  # no exception
