"""Test helpers: true robots with known deviations and their simulated measurements."""

from __future__ import annotations

import numpy as np

from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS
from calibkit.simulation.measurements import simulate_measurements

N2 = (0.25e-3, 1.0e-3)  # position m, orientation rad (Table 5.2)


def table_5_1_robot(space: ParameterSpace) -> np.ndarray:
    values = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        values[space.table.index(name)] += deviation
    return values


def random_joints(chain, count, rng, fraction=1.0):
    return rng.uniform(chain.lower * fraction, chain.upper * fraction, (count, chain.n_joints))


def pose_data(space, true_values, joints, noise=N2, rng=None):
    return simulate_measurements(space, true_values, joints, MeasurementKind.POSE, noise[0],
                                 noise[1], rng)
