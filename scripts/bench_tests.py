"""Benchmark: the test suite as the README runs it (``python -m pytest -q -n 2``), against the
60 s target of issue #15. Prints the wall time, the tests' own time (setup, call and teardown
of every test, summed, and that sum over the two processes: what each is busy at best), the
start-up and collection that remain, and the ten longest steps; before and after, how much
faster the machine runs two CPU-bound processes than one (2.0 on two free cores).

Usage: python scripts/bench_tests.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

from benchmark_timing import parallel_capacity

TARGET_S = 60.0
WORKERS = 2
ROOT = Path(__file__).resolve().parents[1]
DURATION = re.compile(r"^([0-9.]+)s (setup|call|teardown)\s+(\S+)", re.M)


def run_suite() -> tuple[float, list[tuple[float, str, str]], str]:
    """Wall time (s), every (seconds, phase, test) pytest reports, and its last line."""
    started = time.perf_counter()
    process = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-n", str(WORKERS), "-p", "no:cacheprovider",
         "--durations=0", "--durations-min=0"], cwd=ROOT, capture_output=True, text=True)
    wall = time.perf_counter() - started
    steps = [(float(s), phase, test) for s, phase, test in DURATION.findall(process.stdout)]
    last = process.stdout.strip().splitlines()[-1] if process.stdout.strip() else ""
    return wall, steps, last


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({WORKERS} cores); the machine runs "
          f"{WORKERS} CPU-bound processes {parallel_capacity(WORKERS):.2f}x faster than one")
    for _ in range(args.repeats):
        wall, steps, last = run_suite()
        busy = sum(s for s, _, _ in steps)
        print(f"test suite, {WORKERS} processes: {wall:5.1f} s  target {TARGET_S:.0f} s  ratio "
              f"{wall / TARGET_S:.2f}  ({last}; the tests' own time {busy:.1f} s, "
              f"{busy / WORKERS:.1f} s per process; start-up, collection and imbalance "
              f"{wall - busy / WORKERS:.1f} s)")
        for seconds, phase, test in sorted(steps, reverse=True)[:10]:
            print(f"  {seconds:5.2f} s {phase:8s} {test}")
    print(f"load average at end: {os.getloadavg()[0]:.2f}; the machine runs {WORKERS} CPU-bound "
          f"processes {parallel_capacity(WORKERS):.2f}x faster than one")


if __name__ == "__main__":
    main()
