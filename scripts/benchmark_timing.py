"""Timing helper shared by the benchmark scripts."""

from __future__ import annotations

import time


def best_of(repeats: int, function) -> float:
    """Smallest wall time (s) of ``repeats`` calls of ``function``."""
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        times.append(time.perf_counter() - start)
    return min(times)
