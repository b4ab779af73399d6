"""Benchmark: FK of frame L with a parameter vector applied, and closed-form IK (IRB 6600).

Targets (issue 2): FK <= 20 us single, 10,000 configurations <= 0.2 s; closed-form IK with all
branches <= 100 us per pose. Usage: python scripts/bench_kinematics.py
"""

from __future__ import annotations

import numpy as np
from benchmark_timing import best_of

from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot


def main() -> None:
    robot = load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(0)
    values = chain.table.nominal() + rng.normal(0.0, 1e-3, len(chain.table))
    model = ParametricModel(chain, values)
    q = rng.uniform(chain.lower, chain.upper, (10_000, 6))

    single = best_of(5, lambda: [model.fk(qi) for qi in q[:2000]]) / 2000
    batch = best_of(5, lambda: model.fk_batch(q))
    build = best_of(5, lambda: [ParametricModel(chain, values) for _ in range(100)]) / 100
    targets = [model.fk(qi) for qi in q[:2000]]
    nominal = ParametricModel(chain)
    targets = [nominal.fk(qi) for qi in q[:2000]]
    ik = best_of(3, lambda: [robot.closed_form_ik.solve(t) for t in targets]) / 2000

    print(f"FK single (parameters applied):  {single * 1e6:8.2f} us   target 20 us  "
          f"ratio {single / 20e-6:.2f}")
    print(f"FK batch of 10,000:               {batch:8.4f} s    target 0.2 s  "
          f"ratio {batch / 0.2:.2f}")
    print(f"apply a parameter vector (build): {build * 1e6:8.2f} us")
    print(f"closed-form IK, all branches:     {ik * 1e6:8.2f} us   target 100 us "
          f"ratio {ik / 100e-6:.2f}")


if __name__ == "__main__":
    main()
