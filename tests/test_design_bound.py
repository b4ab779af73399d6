"""The certified lower bound on the I criterion over all selections (selection/bound.py)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.optimize

from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.selection.bound import i_optimal_bound, set_value
from calibkit.selection.criteria import Criterion
from calibkit.selection.design import design_blocks
from calibkit.selection.detmax import select
from calibkit.selection.select import candidate_set
from tests.helpers import N2, random_joints


def relaxed_optimum_by_slsqp(design, count, components) -> float:
    """The fractional-design optimum by a second method: scipy's SLSQP, finite differences."""
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    chosen = design.blocks[:, list(components)]
    task = np.einsum("nri,nrj->ij", chosen, chosen) / design.n_candidates
    n = design.n_candidates

    def value(weights):
        return np.trace(np.linalg.solve(np.einsum("n,nij->ij", weights, grams), task))

    solution = scipy.optimize.minimize(
        value, np.full(n, count / n), method="SLSQP", bounds=[(1e-9, 1.0)] * n,
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - count}],
        options={"maxiter": 1000, "ftol": 1e-14})
    assert solution.success, solution.message
    return float(solution.fun)


@pytest.mark.parametrize("components", [(0, 1, 2, 3, 4, 5), (0, 1, 2)])
def test_bound_is_below_every_subset_and_at_the_relaxed_optimum(irb6600, components):
    """14 candidates, choose 5, joint-offset model: the bound is below the exhaustive
    minimum over all 2002 subsets and equals the fractional optimum found by SLSQP."""
    space = ParameterSpace.build(irb6600.chain)
    for seed in range(40, 45):
        joints = random_joints(irb6600.chain, 14, np.random.default_rng(seed))
        design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2),
                               "offsets")
        bound = i_optimal_bound(design, 5, components)
        subsets = []
        for subset in itertools.combinations(range(14), 5):
            if np.linalg.matrix_rank(design.stacked(subset)) == design.n_parameters:
                subsets.append(set_value(design, subset, components))
        assert bound.lower_bound <= min(subsets)
        assert bound.lower_bound <= bound.fractional <= bound.lower_bound * (1 + 1e-5)
        slsqp = relaxed_optimum_by_slsqp(design, 5, components)
        assert bound.lower_bound <= slsqp * (1 + 1e-9)
        assert slsqp == pytest.approx(bound.fractional, rel=1e-4)
        assert bound.weights.sum() == pytest.approx(5.0)
        assert np.all((bound.weights >= 0) & (bound.weights <= 1))


def test_selected_sets_are_above_the_bound_and_near_it(irb6600):
    """300 candidates, 30 poses, thesis model: the O1 and I selections are above the bound
    (as every set must be) and within 10 % of it in variance; random sets are further."""
    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")
    bound = i_optimal_bound(design, 30)
    for index in ("O1", "I"):
        value = set_value(design, select(Criterion(design, index), 30).rows)
        assert bound.lower_bound <= value <= 1.1 * bound.lower_bound
    rng = np.random.default_rng(38)
    random_values = [set_value(design, rng.choice(300, 30, replace=False)) for _ in range(20)]
    assert min(random_values) > 1.1 * bound.lower_bound


def test_bound_needs_identifying_candidates(irb6600):
    from calibkit.errors import NumericalError

    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 40, np.random.default_rng(39))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")
    same_pose = type(design)(np.repeat(design.blocks[:1], 40, axis=0), design.names)
    with pytest.raises(NumericalError, match="do not identify"):
        i_optimal_bound(same_pose, 30)
