"""The certified bounds over all selections (selection/bound.py): the lower bound on the I
criterion and the upper bound on log det (O1), the continuous D-optimal design."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import scipy.optimize

from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.measurements import MeasurementKind
from calibkit.selection.bound import (
    _project,
    d_optimal_bound,
    i_optimal_bound,
    set_logdet,
    set_value,
    weighted_logdet,
)
from calibkit.selection.criteria import Criterion
from calibkit.selection.design import DesignBlocks, design_blocks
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


def relaxed_d_optimum_by_slsqp(design, count) -> float:
    """max log det(sum w_i B_i^T B_i), 0 <= w <= 1, sum w = count, by scipy's SLSQP with its
    finite-difference gradient: a second method for the relaxed optimum."""
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    n = design.n_candidates

    def negative_logdet(weights):
        sign, value = np.linalg.slogdet(np.einsum("n,nij->ij", weights, grams))
        return -value if sign > 0 else 1e6

    solution = scipy.optimize.minimize(
        negative_logdet, np.full(n, count / n), method="SLSQP", bounds=[(1e-9, 1.0)] * n,
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - count}],
        options={"maxiter": 1000, "ftol": 1e-14})
    assert solution.success, solution.message
    return -float(solution.fun)


def test_d_gradient_is_the_derivative_of_log_det(irb6600):
    """The gradient the D bound's certificate uses, against central differences."""
    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 14, np.random.default_rng(40))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "offsets")
    weights = np.random.default_rng(44).uniform(0.2, 0.8, 14)
    _, gradient = weighted_logdet(design, weights)
    for i in range(14):
        step = np.zeros(14)
        step[i] = 1e-6
        difference = (weighted_logdet(design, weights + step, False)[0]
                      - weighted_logdet(design, weights - step, False)[0]) / 2e-6
        assert gradient[i] == pytest.approx(difference, rel=1e-5)


def test_d_bound_is_above_every_subset_and_at_the_relaxed_optimum(irb6600):
    """14 candidates, choose 5, joint-offset model: the certified upper bound on log det is
    above the exhaustive maximum over all 2002 subsets, its gap closes to the tolerance, and
    the relaxed optimum it certifies is the one SLSQP finds."""
    space = ParameterSpace.build(irb6600.chain)
    for seed in range(40, 45):
        joints = random_joints(irb6600.chain, 14, np.random.default_rng(seed))
        design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2),
                               "offsets")
        bound = d_optimal_bound(design, 5)
        best = max(set_logdet(design, subset)
                   for subset in itertools.combinations(range(14), 5))
        assert bound.upper_bound >= best
        p = design.n_parameters
        assert bound.fractional <= bound.upper_bound <= bound.fractional + 2 * p * 1e-6
        slsqp = relaxed_d_optimum_by_slsqp(design, 5)
        assert slsqp <= bound.upper_bound + 1e-9
        assert slsqp == pytest.approx(bound.fractional, abs=1e-4)
        assert bound.weights.sum() == pytest.approx(5.0)
        assert np.all((bound.weights >= 0) & (bound.weights <= 1))
        assert bound.o1(best) <= bound.o1(bound.upper_bound)
        for iterations in (1, 3, 10):  # stopped early the certificate still holds
            early = d_optimal_bound(design, 5, max_iterations=iterations)
            assert early.fractional <= slsqp + 1e-9 <= early.upper_bound + 2e-9


def test_selected_sets_are_below_the_d_bound_and_near_it(irb6600):
    """300 candidates, 30 poses, thesis model: the exchange and the modified DETMAX are
    below the certified O1 bound (as every set must be) and within 1 % of it; the best of
    1000 random sets is further."""
    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")
    bound = d_optimal_bound(design, 30)
    upper = bound.o1(bound.upper_bound)
    for method in ("exchange", "modified-detmax"):
        o1 = bound.o1(set_logdet(design, select(Criterion(design, "O1"), 30, method).rows))
        assert 0.99 * upper <= o1 <= upper
    rng = np.random.default_rng(38)
    random_best = max(set_logdet(design, rng.choice(300, 30, replace=False))
                      for _ in range(1000))
    assert bound.o1(random_best) < 0.99 * upper


def test_a_set_that_is_the_relaxed_optimum_is_at_its_bound_not_above():
    """Eight random blocks and a ninth that carries nothing, choose eight: the eight are the
    best fractional design too, so the certified bound equals their log det up to rounding
    (it came out 7e-15 below on some draws, a reported O1 ratio of 1.0000000000000004). The
    bound beside the set is then the set's own log det, the ratio exactly 1; a bound below a
    set by more than rounding is left to show."""
    hit_rounding = 0
    for seed in range(40):
        blocks = np.random.default_rng(seed).normal(size=(9, 6, 12))
        blocks[8] = 0.0
        design = DesignBlocks(blocks, tuple(f"p{k}" for k in range(12)))
        bound = d_optimal_bound(design, 8)
        logdet = set_logdet(design, list(range(8)))
        assert logdet - bound.upper_bound < 1e-12 * abs(logdet)  # at the bound, as it must be
        hit_rounding += logdet > bound.upper_bound
        upper = bound.upper_bound_beside(logdet)
        assert upper >= logdet and bound.o1(logdet) / bound.o1(upper) <= 1.0
        assert upper == max(bound.upper_bound, logdet)
    assert hit_rounding  # the construction reaches the case it guards
    assert bound.upper_bound_beside(bound.upper_bound + 1e-3) == bound.upper_bound


def test_d_bound_needs_identifying_candidates(irb6600):
    from calibkit.errors import NumericalError

    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 40, np.random.default_rng(39))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")
    same_pose = type(design)(np.repeat(design.blocks[:1], 40, axis=0), design.names)
    with pytest.raises(NumericalError, match="do not identify"):
        d_optimal_bound(same_pose, 30)


def closest_point_by_slsqp(values: np.ndarray, count: int) -> np.ndarray:
    size = values.size
    return scipy.optimize.minimize(
        lambda w: 0.5 * np.sum((w - values) ** 2), np.full(size, count / size),
        jac=lambda w: w - values, bounds=[(0.0, 1.0)] * size, method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda w: w.sum() - count}],
        options={"ftol": 1e-14, "maxiter": 500}).x


@pytest.mark.parametrize("size", [1, 2, 7, 300])
def test_projection_onto_the_capped_simplex_is_the_closest_point(size):
    """The exact projection against a second formulation (SLSQP on the distance) and its
    optimality conditions: w = clip(v - t, 0, 1) for one shift t, sum w = count."""
    rng = np.random.default_rng(size)
    for count in sorted({1, max(1, size // 3), size}):
        for scale in (0.01, 1.0, 50.0):
            values = rng.normal(size=size) * scale
            values[: size // 4] = values[0]  # ties
            projected = _project(values, count)
            assert projected.sum() == pytest.approx(count, abs=1e-9)
            assert np.all((projected >= 0.0) & (projected <= 1.0))
            inside = (projected > 1e-9) & (projected < 1.0 - 1e-9)
            if inside.any():  # one common shift on the unclipped weights
                shifts = (values - projected)[inside]
                assert np.ptp(shifts) < 1e-9
                shift = shifts[0]
                assert np.all(values[projected <= 1e-9] <= shift + 1e-9)
                assert np.all(values[projected >= 1.0 - 1e-9] >= shift + 1.0 - 1e-9)
            if size <= 7:
                closest = closest_point_by_slsqp(values, count)
                np.testing.assert_allclose(projected, closest, atol=1e-6)


@pytest.mark.parametrize("robot_name", ["ur5", "irb6600"])
def test_the_design_is_the_jacobian_of_poses_that_equal_the_model(robot_name):
    """A design's rows are the derivatives of the measured pose (position; rotation vector
    omega with R(p + dp) = exp(omega) R(p)) over the sigmas, by central finite differences of
    the chain's FK: the candidates' placeholder rotations (identity) had entered through
    Jlog3(log R^T) and made the orientation rows up to 1.4 times too large (O1 of a UR5
    design 8 % high, and another set selected than from the same joints measured)."""
    import pinocchio as pin

    from calibkit.model.parametric import ParametricModel
    from calibkit.robots.registry import load_robot

    robot = load_robot(robot_name)
    space = ParameterSpace.build(robot.chain)
    rng = np.random.default_rng(4)
    joints = random_joints(robot.chain, 6, rng)
    sigmas = (5e-5, 2.5e-4)
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *sigmas),
                           "complete", identify_base=True)
    names = space.table.names
    values = space.table.nominal()
    step = 1e-6
    free = [names.index(n) for n in design.names]
    scale = unit_scale(CalibrationProblem(space, candidate_set(joints, MeasurementKind.POSE,
                                                               *sigmas)), free)
    for c, index in enumerate(free):
        plus, minus = values.copy(), values.copy()
        plus[index] += step
        minus[index] -= step
        up, down = ParametricModel(robot.chain, plus), ParametricModel(robot.chain, minus)
        for i, q in enumerate(joints):
            a, b = up.fk(q), down.fk(q)
            d_position = (a.translation - b.translation) / (2 * step)
            d_rotation = pin.log3(a.rotation @ b.rotation.T) / (2 * step)
            expected = -np.concatenate([d_position / sigmas[0], d_rotation / sigmas[1]])
            np.testing.assert_allclose(design.blocks[i, :, c] / scale[c], expected,
                                       rtol=1e-6, atol=1e-6 * np.abs(expected).max())
