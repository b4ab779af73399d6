"""Timing helpers shared by the benchmark scripts."""

from __future__ import annotations

import multiprocessing
import time

SPIN_STEPS = 6_000_000  # a pure-Python loop of about 0.3-0.6 s: no BLAS, no memory traffic


def best_of(repeats: int, function) -> float:
    """Smallest wall time (s) of ``repeats`` calls of ``function``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)


def _spin(steps: int = SPIN_STEPS) -> int:
    total = 0
    for i in range(steps):
        total += i
    return total


def _spin_in_processes(count: int) -> None:
    context = multiprocessing.get_context("fork")
    processes = [context.Process(target=_spin) for _ in range(count)]
    for process in processes:
        process.start()
    for process in processes:
        process.join()


def parallel_capacity(processes: int = 2, repeats: int = 3) -> float:
    """How much faster this machine runs ``processes`` copies of one CPU-bound task than it
    runs them one after the other: ``processes`` x (one copy's time) / (the copies' wall time
    side by side), each the best of ``repeats``. A machine whose cores are all free gives
    ``processes``; cores shared with other work (a virtual machine's host) give less, and no
    program run with ``processes`` processes can beat it."""
    alone = best_of(repeats, lambda: _spin_in_processes(1))
    together = best_of(repeats, lambda: _spin_in_processes(processes))
    return processes * alone / together
