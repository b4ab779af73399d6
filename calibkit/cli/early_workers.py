"""The worker processes of ``simulate --jobs N`` started before the command's imports.

A worker must import numpy, scipy, Pinocchio and calibkit (about a second) before it can
take a random set; started when the Monte Carlo stage begins, that second is lost on every
run. The command line is read here, before the click application imports anything heavy:
for ``simulate`` with a ``--jobs`` other than 1 the fork server starts at once and imports
what the workers need while this process imports the same for itself. This is only a head
start (a ``jobs`` or ``no-report`` set in a ``--config`` file is read too, from a regular
file that is valid TOML): anything this reading misses starts the server when the sets
begin, with the same results.
"""

from __future__ import annotations

import os
import stat
from collections.abc import Sequence

# the modules of the tasks of `simulate` (the random sets, the report's figures), which the
# fork server preloads; with a report, matplotlib's plots too: the workers draw the figures,
# and this process (which does not import matplotlib) waits for them (report/figures.py).
# The server then takes 0.75 s to import instead of 0.5 s and the worker joins the random
# sets later, but nobody imports matplotlib once the sets are done: in
# scripts/bench_simulate.py, --jobs 2 went from 1.02x to 1.08-1.21x at 100 sets, from 1.22x
# to 1.36x at 400 (0.2.11 to 0.2.12)
SIMULATION_TASK_MODULES = ("calibkit.simulation.monte_carlo", "calibkit.report.figures")
PLOTTING_MODULE = "calibkit.visual.plots"


def _simulate_arguments(argv: Sequence[str]) -> tuple[list[str], str | None] | None:
    """The arguments after ``simulate`` and the ``--config`` file named before it, or None
    if ``argv`` is not a ``simulate`` command line."""
    args = list(argv)
    position, config = 0, None
    while position < len(args) and args[position].startswith("-"):
        if args[position].startswith("--config="):
            config = args[position].split("=", 1)[1]
        elif args[position] == "--config" and position + 1 < len(args):
            config = args[position + 1]
        position += 1 if "=" in args[position] else 2  # --config FILE, --config=FILE
    if position >= len(args) or args[position] != "simulate":
        return None
    rest = args[position + 1:]
    return (rest[:rest.index("--")] if "--" in rest else rest), config


# a config file larger than this is not read early (the command reads it, as always)
MAX_EARLY_CONFIG_BYTES = 1 << 20


def _config_table(config: str | None) -> dict:
    """The [simulate] table of the config file ``config``, or {} when there is none or it
    is not a regular file of at most MAX_EARLY_CONFIG_BYTES holding valid TOML (it is
    opened without blocking: a FIFO would have blocked the read). The command checks the
    file itself and reports what is wrong."""
    if config is None:
        return {}
    try:  # opened without blocking, then looked at: a FIFO never blocks this
        descriptor = os.open(config, os.O_RDONLY | os.O_NONBLOCK)
        with os.fdopen(descriptor, "rb") as stream:
            status = os.fstat(stream.fileno())
            if not stat.S_ISREG(status.st_mode) or status.st_size > MAX_EARLY_CONFIG_BYTES:
                return {}
            text = stream.read().decode("utf-8-sig")
        import tomllib  # noqa: PLC0415 - only for a config file

        table = tomllib.loads(text).get("simulate")
    except Exception:  # noqa: BLE001 - only a head start
        return {}
    return table if isinstance(table, dict) else {}


def _config_value(table: dict, *keys: str):
    """The value of the first of ``keys`` (or its spelling with underscores) in ``table``."""
    for key in keys:
        for spelling in (key, key.replace("-", "_")):
            if spelling in table:
                return table[spelling]
    return None


def requested_jobs(argv: Sequence[str]) -> int | None:
    """The ``--jobs`` value of a ``simulate`` command line (options of the group, such as
    ``--config FILE``, may come first), else the ``jobs`` of that config file's [simulate]
    table, or None if it is not one or names none."""
    parsed = _simulate_arguments(argv)
    if parsed is None:
        return None
    rest, config = parsed
    text = None
    for k, arg in enumerate(rest):
        if arg == "--jobs" and k + 1 < len(rest):
            text = rest[k + 1]
        elif arg.startswith("--jobs="):
            text = arg.split("=", 1)[1]
    if text is None:
        value = _config_value(_config_table(config), "jobs")
        return value if isinstance(value, int) and not isinstance(value, bool) and \
            value >= 0 else None
    return int(text) if text.isascii() and text.isdigit() else None


def preloaded_modules(argv: Sequence[str]) -> tuple[str, ...]:
    """What the fork server of the ``simulate`` command line ``argv`` imports: the tasks'
    modules, and the plots unless it says ``--no-report`` (``--report`` after it wins), or
    its config file's [simulate] table does (``no-report = true``, ``report = false``)."""
    parsed = _simulate_arguments(argv)
    rest, config = parsed if parsed is not None else (list(argv), None)
    flags = [arg for arg in rest if arg in ("--report", "--no-report")]
    if flags:
        report = flags[-1] == "--report"
    else:
        table = _config_table(config)
        off, on = _config_value(table, "no-report"), _config_value(table, "report")
        report = not (off is True or on is False)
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
