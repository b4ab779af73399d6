"""The worker processes of ``simulate --jobs N`` started before the command's imports.

A worker must import numpy, scipy, Pinocchio and calibkit (about a second) before it can
take a random set; started when the Monte Carlo stage begins, that second is lost on every
run. The command line is read here, before the click application imports anything heavy:
for ``simulate`` with a ``--jobs`` other than 1 the fork server starts at once and imports
what the workers need while this process imports the same for itself. This is only a head
start: a ``jobs`` set in a ``--config`` file, or anything this reading misses, starts the
server when the sets begin, as before, with the same results.
"""

from __future__ import annotations

from collections.abc import Sequence

# the modules of the tasks of `simulate` (the random sets, the report's figures), which the
# fork server preloads; with a report, matplotlib's plots too: the workers draw the figures,
# and this process (which does not import matplotlib) waits for them (report/figures.py).
# The server then takes 0.75 s to import instead of 0.5 s and the worker joins the random
# sets later, but nobody imports matplotlib once the sets are done: in
# scripts/bench_simulate.py, --jobs 2 went from 1.02x to 1.15x at 100 sets, 1.25x to 1.32x
# at 400
SIMULATION_TASK_MODULES = ("calibkit.simulation.monte_carlo", "calibkit.report.figures")
PLOTTING_MODULE = "calibkit.visual.plots"


def requested_jobs(argv: Sequence[str]) -> int | None:
    """The ``--jobs`` value of a ``simulate`` command line (options of the group, such as
    ``--config FILE``, may come first), or None if it is not one or names none."""
    args = list(argv)
    position = 0
    while position < len(args) and args[position].startswith("-"):
        position += 1 if "=" in args[position] else 2  # --config FILE, --config=FILE
    if position >= len(args) or args[position] != "simulate":
        return None
    rest = args[position + 1:]
    text = None
    for k, arg in enumerate(rest):
        if arg == "--":
            break
        if arg == "--jobs" and k + 1 < len(rest):
            text = rest[k + 1]
        elif arg.startswith("--jobs="):
            text = arg.split("=", 1)[1]
    return int(text) if text is not None and text.isascii() and text.isdigit() else None


def preloaded_modules(argv: Sequence[str]) -> tuple[str, ...]:
    """What the fork server of the ``simulate`` command line ``argv`` imports: the tasks'
    modules, and the plots unless it says ``--no-report`` (``--report`` after it wins)."""
    flags = [arg for arg in argv if arg in ("--report", "--no-report")]
    report = not flags or flags[-1] == "--report"
    return SIMULATION_TASK_MODULES + ((PLOTTING_MODULE,) if report else ())


def start_workers_early(argv: Sequence[str]) -> None:
    """Start the fork server of ``simulate --jobs N`` now if ``argv`` asks for more than one
    process (``--jobs 0``: one per core)."""
    jobs = requested_jobs(argv)
    if jobs is None or jobs == 1:
        return
    from calibkit.simulation.parallel import resolve_jobs, start_worker_server  # noqa: PLC0415

    try:
        if resolve_jobs(jobs) > 1:
            start_worker_server(preloaded_modules(argv))
    except Exception:  # noqa: BLE001 - only a head start: the sets start the server again
        pass  # and report what stops it as one line, with the command's other errors
