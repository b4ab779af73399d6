"""Benchmark: identification of the IRB 6600 and its Jacobian, against the targets of issues
#15 and #16 (and against FIGAROH's full_params calibration when FIGAROH is installed; it is
not a dependency).

Targets: identify 30 full poses, complete model (30 parameters) <= 5 ms and <= 0.05x FIGAROH;
thesis model <= 3 ms; the complete model with joint compliance (issue #12: IRB 6600 with
175 kg, data simulated with the assumed stiffnesses, c2..c6 identified) <= 2x the same fit
without compliance; residuals + Jacobian of all parameters, 10,000 full poses <= 0.15 s, 300
poses <= 5 ms; 100,000 full poses identified in <= 20 s and well under 1 GB peak memory.
The millisecond targets were set beside FIGAROH's 130 ms on the machine of #15; they are also
printed as fractions of FIGAROH's time (3/130 and 5/130), which hold on a faster or slower
machine when FIGAROH runs here (install it beside calibkit in a separate venv:
``pip install -e . figaroh``).
Identification times are ``IdentificationResult.seconds`` (what ``summary.json`` reports), best
of several runs, with the structural analysis's cache emptied before each run, as in a fresh
``calibkit identify`` process. The 100,000-pose run happens in a child process so that its peak
resident memory is its own.

Usage: python scripts/bench_identification.py [--skip-large]
"""

from __future__ import annotations

import importlib.util
import json
import resource
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
from benchmark_timing import best_of

from calibkit.blas_threads import single_blas_thread
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification import identifiability
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.robots.irb6600 import ASSUMED_STIFFNESS_NM_PER_RAD, TABLE_5_1_DEVIATIONS
from calibkit.robots.registry import Robot, load_robot
from calibkit.simulation.measurements import simulate_measurements

FIGAROH_REFERENCE_S = 0.130  # FIGAROH 1.0.2 full_params, 30 poses, as measured in issue #15
# (when FIGAROH is installed, it is measured here instead: the ratios then hold on any machine)
LARGE = 100_000


def measured(robot: Robot, count: int, seed: int = 0) -> MeasurementSet:
    space = ParameterSpace.build(robot.chain)
    true_values = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        true_values[space.table.index(name)] += deviation
    rng = np.random.default_rng(seed)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (count, robot.chain.n_joints))
    return simulate_measurements(space, true_values, joints, MeasurementKind.POSE, 0.25e-3,
                                 1e-3, rng)


def compliant_measured(robot: Robot, count: int, seed: int = 0
                       ) -> tuple[MeasurementSet, GravityTorques]:
    """Full poses of the Table 5.1 robot whose joints also deflect under 175 kg."""
    gravity = GravityTorques(robot, ComplianceSetup.from_mm(175.0, (0.0, 0.0, 200.0)))
    space = ParameterSpace.build(robot.chain, (), gravity)
    true_values = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        true_values[space.table.index(name)] += deviation
    true_values[space.compliance_indices] = 1.0 / np.asarray(ASSUMED_STIFFNESS_NM_PER_RAD)
    rng = np.random.default_rng(seed)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (count, robot.chain.n_joints))
    return simulate_measurements(space, true_values, joints, MeasurementKind.POSE, 0.25e-3,
                                 1e-3, rng), gravity


def best_seconds(robot: Robot, data: MeasurementSet, options: IdentifyOptions,
                 repeats: int = 40, gravity: GravityTorques | None = None
                 ) -> tuple[dict[str, float], int]:
    """Per-phase seconds of the fastest of ``repeats`` identifications, each on a new chain
    (as ``prepare`` makes) with the structural cache empty."""
    best: dict[str, float] | None = None
    iterations = 0
    for _ in range(repeats):
        identifiability._STRUCTURAL_CACHE.clear()
        result = identify(replace(robot.mdh).to_chain(), data, options, gravity=gravity)
        if best is None or result.seconds["total"] < best["total"]:
            best, iterations = result.seconds, result.iterations
    assert best is not None
    return best, iterations


def phases_text(seconds: dict[str, float]) -> str:
    return ", ".join(f"{k} {v * 1e3:.2f}" for k, v in seconds.items() if k != "total")


def large_child() -> None:
    """In the child: identify LARGE poses, print time, phases and memory as JSON."""
    robot = load_robot("irb6600")
    data = measured(robot, LARGE, seed=1)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    began = time.perf_counter()
    result = identify(robot.chain, data, IdentifyOptions(model="thesis"))
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"wall": wall, "seconds": result.seconds, "rss_before_mib": before,
                      "rss_peak_mib": after, "iterations": result.iterations,
                      "converged": result.converged}))


def figaroh_seconds(robot: Robot, data: MeasurementSet) -> float | None:
    """FIGAROH's full_params calibration on the same poses, if FIGAROH is installed."""
    if importlib.util.find_spec("figaroh") is None:
        return None
    from figaroh_bench import figaroh_full_params_seconds  # noqa: PLC0415 (optional)

    return figaroh_full_params_seconds(robot, data)


def main() -> None:
    robot = load_robot("irb6600")
    small = measured(robot, 30)
    identify(robot.chain, small)  # imports and first calls out of the way
    print(f"load average {Path('/proc/loadavg').read_text().split()[0]} "
          "(timings on a busy machine are slower; the lead re-measures on a quiet one)")
    cases = (("thesis, LM", IdentifyOptions(model="thesis"), 3e-3),
             ("thesis, Gauss-Newton", IdentifyOptions(
                 model="thesis", solver=SolverSettings(solver="gauss-newton")), 3e-3),
             ("complete, LM", IdentifyOptions(model="complete"), 5e-3))
    totals: dict[str, float] = {}
    for label, options, target in cases:
        seconds, iterations = best_seconds(robot, small, options)
        total = totals[label] = seconds["total"]
        print(f"identify 30 poses, {label:21s} {total * 1e3:6.2f} ms  target "
              f"{target * 1e3:.0f} ms  ratio {total / target:.2f}  ({iterations} iterations; "
              f"ms: {phases_text(seconds)})")

    compliant, gravity = compliant_measured(robot, 30)
    with_compliance = IdentifyOptions(model="complete", compliance=ComplianceOptions(
        "all", gravity.setup))
    rigid, rigid_iterations = best_seconds(robot, compliant, IdentifyOptions(model="complete"))
    seconds, iterations = best_seconds(robot, compliant, with_compliance, gravity=gravity)
    print(f"identify 30 poses with compliance (IRB 6600, 175 kg), complete + c1..c6: "
          f"{seconds['total'] * 1e3:6.2f} ms against {rigid['total'] * 1e3:.2f} ms without "
          f"compliance on the same data: ratio {seconds['total'] / rigid['total']:.2f}  target "
          f"2  ({iterations} and {rigid_iterations} iterations; ms: {phases_text(seconds)})")

    space = ParameterSpace.build(robot.chain)
    values = space.table.nominal() + 1e-4
    thesis = np.asarray(candidate_parameters(space, "thesis", MeasurementKind.POSE))
    for count, target in ((300, 5e-3), (10_000, 0.15)):
        problem = CalibrationProblem(space, measured(robot, count, seed=2))
        shifts = iter(np.arange(1, 1000) * 1e-9)  # new values each call: nothing cached
        with single_blas_thread():
            every = best_of(7, lambda p=problem, s=shifts: p.weighted(values + next(s),
                                                                      jacobian=True))
            chosen = best_of(7, lambda p=problem, s=shifts: p.weighted(
                values + next(s), jacobian=True, columns=thesis))
        print(f"residuals + Jacobian, {count:6d} poses, all {len(space.table)} columns "
              f"{every * 1e3:7.2f} ms  target {target * 1e3:.0f} ms  ratio {every / target:.2f}"
              f"  (the thesis model's {len(thesis)} candidate columns: {chosen * 1e3:.2f} ms)")

    reference = figaroh_seconds(robot, small)
    source = "FIGAROH here" if reference is not None else "FIGAROH 1.0.2 as measured in #15"
    reference = FIGAROH_REFERENCE_S if reference is None else reference
    # the targets in FIGAROH's time, which carries the machine's speed: #15 measured 130 ms
    # for FIGAROH beside its 3 ms (thesis) and 5 ms (complete) targets
    for label, _, target in cases:
        print(f"{label:21s} against {source} ({reference * 1e3:.0f} ms): "
              f"{totals[label] / reference:.4f}x  target {target / FIGAROH_REFERENCE_S:.4f}x "
              f"({target * 1e3:.0f} ms of #15's {FIGAROH_REFERENCE_S * 1e3:.0f} ms)")

    if "--skip-large" in sys.argv:
        return
    child = subprocess.run([sys.executable, __file__, "--large-child"], capture_output=True,
                           text=True, check=True, cwd=Path(__file__).parent)
    large = json.loads(child.stdout.strip().splitlines()[-1])
    print(f"identify {LARGE} poses, thesis, LM: {large['seconds']['total']:.2f} s  target 20 s"
          f"  ratio {large['seconds']['total'] / 20:.2f}  ({large['iterations']} iterations; "
          f"s: {', '.join(f'{k} {v:.2f}' for k, v in large['seconds'].items() if k != 'total')})"
          f"; peak resident memory {large['rss_peak_mib']:.0f} MiB (process, "
          f"{large['rss_before_mib']:.0f} MiB before identify)  target < 1024 MiB")


if __name__ == "__main__":
    if "--large-child" in sys.argv:
        large_child()
    else:
        main()
