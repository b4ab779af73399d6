"""Benchmark: one noise setting of ``calibkit simulate`` (300 candidates, selection, 101
identifications, validation), in-process, for N1, N2 and N3.

Targets (issue 5): <= 30 s per setting on a 2-core machine, <= 90 s for all three.
Usage: python scripts/bench_simulate.py
"""

from __future__ import annotations

import time

from calibkit.workflows.simulate import SimulationSettings, run_simulation


def main() -> None:
    total = 0.0
    for noise in ("N1", "N2", "N3"):
        start = time.perf_counter()
        result = run_simulation(SimulationSettings(noise=noise))
        seconds = time.perf_counter() - start
        total += seconds
        parts = ", ".join(f"{k} {v:.2f} s" for k, v in result.seconds.items() if k != "total")
        print(f"{noise}: {seconds:6.2f} s (target 30 s, ratio {seconds / 30:.2f}); {parts}")
    print(f"all three: {total:6.2f} s (target 90 s, ratio {total / 90:.2f})")


if __name__ == "__main__":
    main()
