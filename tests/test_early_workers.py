"""The head start of ``simulate --jobs N``'s workers (calibkit/cli/early_workers.py): which
command lines ask for it, and that it preloads the modules of the tasks they run."""

from __future__ import annotations

import os
import threading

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


@pytest.mark.parametrize("config, argv, jobs, plots", [
    ("[simulate]\njobs = 2\n", [], 2, True),
    ("[simulate]\njobs = 2\nno-report = true\n", [], 2, False),
    ("[simulate]\njobs = 2\nreport = false\n", [], 2, False),
    ("[simulate]\njobs = 2\nno_report = true\n", ["--report"], 2, True),  # the command line
    ("[simulate]\njobs = 2\n", ["--jobs", "1"], 1, True),                  # wins
    ("[simulate]\njobs = true\n", [], None, True),  # not a count: the command says so
    ("[simulate]\njobs = -2\n", [], None, True),
    ("[identify]\nmax-iter = 3\n", [], None, True),
    ("jobs = [", [], None, True),  # not TOML: the command says so
])
def test_a_config_files_jobs_and_report_start_the_workers_early(config, argv, jobs, plots,
                                                                 tmp_path):
    """The [simulate] table's jobs and report settings count as the command line's do
    (the command line wins); a file that is not TOML, or a value that is not a count, is
    left to the command."""
    path = tmp_path / "run.toml"
    path.write_text(config)
    line = ["--config", str(path), "simulate", *argv, "--out", "x"]
    assert requested_jobs(line) == jobs
    assert (PLOTTING_MODULE in preloaded_modules(line)) == plots


def test_a_config_that_is_not_a_regular_file_is_not_read_early(tmp_path):
    """A FIFO as the config would block the read for ever: it is not read here (the
    command refuses it in one line, test_hostile_inputs.py)."""
    fifo = tmp_path / "run.toml"
    os.mkfifo(fifo)
    found = []
    reading = threading.Thread(target=lambda: found.append(
        requested_jobs(["--config", str(fifo), "simulate"])), daemon=True)
    reading.start()
    reading.join(5.0)
    if reading.is_alive():  # blocked in the FIFO: a writer that closes at once ends it
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        reading.join(5.0)
        pytest.fail("the early reading waited on the FIFO")
    assert found == [None]
    assert requested_jobs([f"--config={fifo}", "simulate", "--jobs", "2"]) == 2
