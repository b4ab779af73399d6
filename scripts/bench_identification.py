"""Benchmark: identification of the IRB 6600 (thesis model) and its Jacobian.

Targets (issue 3): 30 full poses, LM to convergence <= 20 ms in all; identification Jacobian of
300 poses <= 10 ms; and the ratio against a central finite-difference Jacobian.
Usage: python scripts/bench_identification.py
"""

from __future__ import annotations

import numpy as np
from benchmark_timing import best_of

from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.measurements import MeasurementKind
from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS
from calibkit.robots.registry import load_robot
from calibkit.simulation.measurements import simulate_measurements


def main() -> None:
    robot = load_robot("irb6600")
    space = ParameterSpace.build(robot.chain)
    true_values = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        true_values[space.table.index(name)] += deviation
    rng = np.random.default_rng(0)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (300, 6))
    data = simulate_measurements(space, true_values, joints, MeasurementKind.POSE, 0.25e-3,
                                 1e-3, rng)
    small = data.subset(range(30))
    identify(robot.chain, small)  # warm-up (and the structural analysis, cached per model)
    lm = best_of(10, lambda: identify(robot.chain, small))
    gauss_newton = IdentifyOptions(solver=SolverSettings(solver="gauss-newton"))
    gn = best_of(10, lambda: identify(robot.chain, small, gauss_newton))
    result = identify(robot.chain, small)

    problem = CalibrationProblem(space, data)
    free = candidate_parameters(space, "thesis", MeasurementKind.POSE)
    values = space.table.nominal()
    analytic = best_of(10, lambda: problem.residuals(values + 1e-9, jacobian=True))

    def finite_differences():
        columns = []
        for k in free:
            plus, minus = values.copy(), values.copy()
            plus[k] += 1e-6
            minus[k] -= 1e-6
            columns.append((problem.residuals(plus)[0] - problem.residuals(minus)[0]) / 2e-6)
        return np.array(columns)

    numeric = best_of(3, finite_differences)
    print(f"identify, 30 poses, thesis model, LM:   {lm * 1e3:7.2f} ms  target 20 ms  "
          f"ratio {lm / 20e-3:.2f} ({result.iterations} iterations)")
    print(f"identify, 30 poses, Gauss-Newton:        {gn * 1e3:7.2f} ms")
    print(f"residual Jacobian, 300 poses, analytic: {analytic * 1e3:7.2f} ms  target 10 ms  "
          f"ratio {analytic / 10e-3:.2f} (all {len(space.table)} parameters)")
    print(f"same, central finite differences ({len(free)} columns): {numeric * 1e3:7.2f} ms  "
          f"analytic is {numeric / analytic:.1f}x faster")


if __name__ == "__main__":
    main()
