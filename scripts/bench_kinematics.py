"""Benchmark: FK of frame L with a parameter vector applied, and closed-form IK (IRB 6600).

Targets (issue 2): FK <= 20 us single, 10,000 configurations <= 0.2 s; closed-form IK with all
branches <= 100 us per pose. Also printed (no target): the analytic IK from the joint axes
(kinematics/screw_ik.py) of a UR5 and the IRB 6600, and the numerical IK of a calibrated UR5
with every configuration, from those solutions and 24 starts, with how many configurations
the 24 starts alone find. Usage: python scripts/bench_kinematics.py
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from benchmark_timing import best_of

from calibkit.kinematics.inverse import inverse_kinematics
from calibkit.kinematics.screw_ik import ScrewIk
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
    screw = ScrewIk.of(chain)
    screw_irb = best_of(3, lambda: [screw.solve(t) for t in targets[:500]]) / 500
    print(f"joint-axes analytic IK, IRB 6600: {screw_irb * 1e6:8.2f} us")
    ur5 = load_robot("ur5")
    ur_values = ur5.chain.table.nominal() + rng.normal(0.0, 1e-3, len(ur5.chain.table))
    ur_model = ParametricModel(ur5.chain, ur_values)
    lower, upper = ur5.chain.joints.sampling_bounds()
    ur_targets = [ur_model.fk(qi) for qi in rng.uniform(lower, upper, (30, 6))]
    nominal_targets = [ParametricModel(ur5.chain).fk(qi) for qi in rng.uniform(lower, upper,
                                                                                 (500, 6))]
    screw_ur = best_of(3, lambda: [ur5.screw_ik.solve(t) for t in nominal_targets]) / 500
    print(f"joint-axes analytic IK, UR5:      {screw_ur * 1e6:8.2f} us")
    found: list[int] = []
    numerical = best_of(1, lambda: found.extend(
        len(inverse_kinematics(ur5, ur_model, t)) for t in ur_targets)) / len(ur_targets)
    starts_only = [len(inverse_kinematics(replace(ur5, screw_ik=None), ur_model, t))
                   for t in ur_targets]
    print(f"numerical IK, calibrated UR5:     {numerical * 1e3:8.2f} ms per pose, "
          f"{sum(found)} configurations on {len(ur_targets)} poses "
          f"(the 24 starts alone: {sum(starts_only)})")


if __name__ == "__main__":
    main()
