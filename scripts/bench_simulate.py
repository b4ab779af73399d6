"""Benchmark: ``calibkit simulate`` (300 candidates, selection, design bounds, 101
identifications, validation) in one process and with ``--jobs 2``, for N1, N2 and N3.

Each run is the whole command in a fresh process (imports, report and files included), as a
user runs it; runs alternate serial / parallel and the best of ``--repeats`` is kept. Printed:
wall time of the command and of its Monte Carlo stage (design bounds and the 101 sets, the
part that ``--jobs`` spreads: ``seconds.monte_carlo`` of summary.json), the speed-ups, and
whether the outputs are byte-identical.

Targets: --jobs 2 at least 1.7x faster than one process on 2 cores (issue 15); <= 30 s per
setting (issue 5).
A run of 400 random sets (N1) shows how the speed-up grows once the fixed costs (imports,
selection, the worker's start, the report) weigh less. Each line also prints the command's
speed-up if the Monte Carlo stage took exactly half its serial time and the rest stayed as it
is (Amdahl's law for splitting the stage alone). Since 0.2.12 the workers also draw the
report's figures, so the command can beat that figure: its gain is in the figures, while
the fork server's longer start (it imports matplotlib too) makes the worker join the sets
later (at 100 sets, too late to take many).
``--compliance`` adds N1 runs of ``simulate --compliance all --payload 175,0,0,200`` (the
IRB 6600 deflecting under gravity, c2..c5 identified with the thesis model), printed with
their time over the geometric N1 run's (no target of its own: the 30 s per setting holds).
The machine's own limit is printed first and last: how much faster it runs two copies of a
CPU-bound loop side by side than one after the other (2.0 on two free cores; less when the
cores are shared with other work, and then no --jobs 2 run can do better).
Usage: python scripts/bench_simulate.py [--repeats 3] [--noise N1 N2 N3] [--random-sets 100 400]
       [--compliance]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from benchmark_timing import parallel_capacity

SPEED_UP_TARGET = 1.7
SECONDS_TARGET = 30.0
COMPARED = ("estimation_errors.csv", "rms.csv", "candidates.csv")
# the console script, as a user runs it (else the module)
SCRIPT = Path(sys.executable).parent / "calibkit"
COMMAND = [str(SCRIPT)] if SCRIPT.exists() else [sys.executable, "-m", "calibkit"]


COMPLIANCE = ("--compliance", "all", "--payload", "175,0,0,200")


def run(noise: str, jobs: int, out: Path, random_sets: int,
        extra: tuple[str, ...] = ()) -> tuple[float, float]:
    """Wall time of the command and its Monte Carlo stage (s)."""
    start = time.perf_counter()
    subprocess.run([*COMMAND, "simulate", "--noise", noise, "--jobs",
                    str(jobs), "--random-sets", str(random_sets), *extra, "--out", str(out)],
                   check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - start
    seconds = json.loads((out / "summary.json").read_text())["seconds"]
    return wall, seconds["monte_carlo"]


def same_outputs(a: Path, b: Path) -> bool:
    summaries = []
    for folder in (a, b):
        summary = json.loads((folder / "summary.json").read_text())
        summary.pop("seconds")
        summaries.append(summary)
    return summaries[0] == summaries[1] and all(
        (a / name).read_bytes() == (b / name).read_bytes() for name in COMPARED)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--noise", nargs="*", default=["N1", "N2", "N3"])
    parser.add_argument("--random-sets", type=int, nargs="*", default=[100, 400],
                        help="runs of this many random sets (N1 only beyond the first)")
    parser.add_argument("--compliance", action="store_true",
                        help="also N1 with --compliance all --payload 175,0,0,200")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} (2 cores); the machine runs two "
          f"CPU-bound processes {parallel_capacity():.2f}x faster than one")
    serial_times: dict[tuple[str, int, bool], float] = {}
    with tempfile.TemporaryDirectory() as folder:
        runs = [(noise, args.random_sets[0], False) for noise in args.noise]
        runs += [("N1", count, False) for count in args.random_sets[1:]]
        if args.compliance:
            runs += [("N1", args.random_sets[0], True)]
        for noise, count, compliant in runs:
            best: dict[int, tuple[float, float]] = {}
            label = f"{noise}-{count}-{'c' if compliant else 'g'}"
            for repeat in range(args.repeats):
                for jobs in (1, 2):
                    out = Path(folder) / f"{label}-{jobs}-{repeat}"
                    wall, stage = run(noise, jobs, out, count, COMPLIANCE if compliant else ())
                    old = best.get(jobs, (float("inf"), float("inf")))
                    best[jobs] = (min(old[0], wall), min(old[1], stage))
            identical = same_outputs(Path(folder) / f"{label}-1-0",
                                     Path(folder) / f"{label}-2-0")
            (serial, serial_stage), (parallel, parallel_stage) = best[1], best[2]
            serial_times[(noise, count, compliant)] = serial
            geometric = serial_times.get((noise, count, False))
            versus = f" ({serial / geometric:.2f}x the geometric run)" \
                if compliant and geometric else ""
            print(f"{noise}, {count} random sets{', compliance' if compliant else ''}{versus}: "
                  f"command {serial:5.2f} s serial, "
                  f"{parallel:5.2f} s --jobs 2, speed-up {serial / parallel:.2f} (target "
                  f"{SPEED_UP_TARGET}); Monte Carlo stage {serial_stage:5.2f} s -> "
                  f"{parallel_stage:5.2f} s, speed-up {serial_stage / parallel_stage:.2f}; "
                  f"the command's speed-up with the stage alone halved "
                  f"{serial / (serial - serial_stage / 2):.2f}; "
                  f"serial {serial / SECONDS_TARGET:.2f} of the {SECONDS_TARGET:.0f} s target; "
                  f"outputs {'identical' if identical else 'DIFFERENT'}", flush=True)
    print(f"load average at end: {os.getloadavg()[0]:.2f}; the machine runs two CPU-bound "
          f"processes {parallel_capacity():.2f}x faster than one")


if __name__ == "__main__":
    main()
