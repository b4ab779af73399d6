"""Benchmark: modified DETMAX on the IRB 6600 thesis model, selecting 30 poses (O1).

Targets (issue 4): 300 candidates <= 50 ms, 10,000 candidates <= 2 s, Jacobian included and
reported separately; ratio against a naive implementation that recomputes the index with an
SVD for every trial exchange (run on 300 candidates in the same script).
Usage: python scripts/bench_selection.py
"""

from __future__ import annotations

import time

import numpy as np

from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.robots.registry import load_robot
from calibkit.selection.criteria import NaiveCriterion
from calibkit.selection.detmax import select
from calibkit.selection.select import SelectionSettings, candidate_set, select_poses


def main() -> None:
    robot = load_robot("irb6600")
    space = ParameterSpace.build(robot.chain)
    rng = np.random.default_rng(0)
    settings = SelectionSettings(count=30)
    warm = candidate_set(rng.uniform(robot.chain.lower, robot.chain.upper, (50, 6)),
                         MeasurementKind.POSE, 0.25e-3, 1e-3)
    select_poses(space, warm, SelectionSettings(count=10))  # imports and structural cache
    results = {}
    for n in (300, 10_000):
        joints = rng.uniform(robot.chain.lower, robot.chain.upper, (n, 6))
        candidates = candidate_set(joints, MeasurementKind.POSE, 0.25e-3, 1e-3)
        times = []
        for _ in range(3 if n == 300 else 1):
            start = time.perf_counter()
            selection = select_poses(space, candidates, settings)
            times.append((time.perf_counter() - start, selection))
        total, selection = min(times, key=lambda t: t[0])
        results[n] = selection
        target = 0.05 if n == 300 else 2.0
        print(f"{n:6d} candidates: total {total * 1e3:8.1f} ms (Jacobian "
              f"{selection.seconds_jacobian * 1e3:6.1f} ms, selection "
              f"{selection.run.seconds['total'] * 1e3:7.1f} ms)  target {target * 1e3:.0f} ms  "
              f"ratio {total / target:.2f}  O1 = {selection.indices['O1']:.5f}")
    design = results[300].design
    start = time.perf_counter()
    naive = select(NaiveCriterion(design, "O1"), 30)
    naive_seconds = time.perf_counter() - start
    fast = results[300].run.seconds["total"]
    print(f"naive SVD-per-trial selection on 300 candidates: {naive_seconds * 1e3:.0f} ms, "
          f"{naive_seconds / fast:.0f}x slower; same rows: {naive.rows == results[300].run.rows}")


if __name__ == "__main__":
    main()
