"""The chain's segment transforms multiplied out together (calibkit.model.segment_products)
against a second formulation, the SE3 product of each segment's elements in turn
(KinematicChain.segment_transform); and the evaluator that one chain shares with every
KinematicJacobian built on it, used from several threads at once (review r220b: a shared
buffer gave 7,661 of 24,000 calls from 8 threads another thread's values)."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.robots.registry import load_robot


def perturbed_values(chain, count: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [chain.table.nominal() + rng.normal(0.0, 1e-2, len(chain.table))
            for _ in range(count)]


@pytest.mark.parametrize("name", ["irb6600", "ur5"])
def test_placements_are_the_product_of_each_segments_elements(name):
    chain = load_robot(name).chain
    for values in perturbed_values(chain, 5, seed=3):
        together = chain.placements(values)
        one_by_one = [chain.segment_transform(k, values) for k in range(chain.n_joints + 1)]
        for a, b in zip(together, one_by_one):
            np.testing.assert_allclose(a.homogeneous, b.homogeneous, rtol=0, atol=1e-14)


def test_one_chains_evaluator_serves_several_threads():
    """8 threads, each with its own values, calling chain.placements and the tip poses of
    their own KinematicJacobian on one shared chain: every result is the one computed
    alone beforehand."""
    chain = load_robot("irb6600").chain
    values = perturbed_values(chain, 8, seed=5)
    q = np.random.default_rng(6).uniform(chain.lower, chain.upper, (4, chain.n_joints))
    expected = [([p.homogeneous for p in chain.placements(v)],
                 KinematicJacobian(chain, v).evaluate(q, jacobian=False).positions)
                for v in values]
    wrong = [0] * len(values)

    def work(k: int) -> None:
        kinematics = KinematicJacobian(chain, values[k])
        for _ in range(400):
            placements = [p.homogeneous for p in chain.placements(values[k])]
            kinematics._values = None  # evaluate the segments anew every time
            kinematics.set_values(values[k])
            positions = kinematics.evaluate(q, jacobian=False).positions
            if not (all(np.array_equal(a, b) for a, b in zip(placements, expected[k][0]))
                    and np.array_equal(positions, expected[k][1])):
                wrong[k] += 1

    threads = [threading.Thread(target=work, args=(k,)) for k in range(len(values))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert wrong == [0] * len(values)
