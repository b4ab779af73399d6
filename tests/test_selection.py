"""Observability indices, DETMAX and modified DETMAX, and their effect on identification."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from calibkit.identification.accuracy import rms_report
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.observability import observability_indices
from calibkit.selection.criteria import Criterion, NaiveCriterion, index_of_set
from calibkit.selection.design import design_blocks
from calibkit.selection.detmax import select
from calibkit.selection.select import SelectionSettings, candidate_set, select_poses
from tests.helpers import N2, pose_data, random_joints, table_5_1_robot


def definitions(jacobian: np.ndarray) -> dict[str, float]:
    """O1-O4 typed from Sec. 4.3 with numpy's SVD."""
    s = np.linalg.svd(jacobian, compute_uv=False)
    k = len(s)
    return {"O1": np.prod(s) ** (1.0 / k) / np.sqrt(k), "O2": s.min() / s.max(),
            "O3": s.min(), "O4": s.min() ** 2 / s.max()}


@pytest.fixture(scope="module")
def irb_design(irb6600):
    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    return space, design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")


def test_indices_match_their_definitions(irb_design):
    _, design = irb_design
    rng = np.random.default_rng(31)
    for _ in range(5):
        rows = sorted(rng.choice(design.n_candidates, 25, replace=False))
        expected = definitions(design.stacked(rows))
        got = observability_indices(np.linalg.svd(design.stacked(rows), compute_uv=False))
        for name in expected:
            assert got[name] == pytest.approx(expected[name], rel=1e-12)
            criterion = Criterion(design, name)
            information = design.information(rows)
            assert criterion.to_index(criterion.score(information), information) == \
                pytest.approx(expected[name], rel=1e-9)


@pytest.mark.parametrize("index", ["O1", "O2", "O3", "O4", "I"])
def test_rank_k_trials_equal_recomputation(irb_design, index):
    _, design = irb_design
    rng = np.random.default_rng(32)
    rows = sorted(rng.choice(design.n_candidates, 20, replace=False).tolist())
    criterion, naive = Criterion(design, index), NaiveCriterion(design, index)
    information = design.information(rows)
    base = criterion.score(information)
    outside = np.setdiff1d(np.arange(design.n_candidates), rows)[:40]
    fast = criterion.trial_scores(information, rows, outside, +1.0, base)
    slow = naive.trial_scores(None, rows, outside, +1.0, None)
    np.testing.assert_allclose(fast, slow, rtol=1e-8)
    fast = criterion.trial_scores(information, rows, np.array(rows), -1.0, base)
    slow = naive.trial_scores(None, rows, np.array(rows), -1.0, None)
    np.testing.assert_allclose(fast, slow, rtol=1e-8)


def test_woodbury_swap_scores_equal_recomputation(irb_design):
    """Pose k out, candidate i in: the Woodbury scores equal log det recomputed from the
    definition, and the Hadamard pruning only drops candidates that cannot reach ``needed``."""
    _, design = irb_design
    rng = np.random.default_rng(34)
    rows = sorted(rng.choice(design.n_candidates, 30, replace=False).tolist())
    criterion, naive = Criterion(design, "O1"), NaiveCriterion(design, "O1")
    information = design.information(rows)
    base = criterion.score(information)
    products = criterion.swap_products(information)
    outside = np.setdiff1d(np.arange(design.n_candidates), rows)
    for k in rows[:5]:
        rest = [r for r in rows if r != k]
        exact = naive.trial_scores(None, rest, outside, +1.0, None)
        everything = criterion.swap_scores(products, base, k, outside, -np.inf)
        np.testing.assert_allclose(everything, exact, rtol=1e-9)
        needed = np.quantile(exact, 0.9)
        pruned = criterion.swap_scores(products, base, k, outside, needed)
        kept = np.isfinite(pruned)
        np.testing.assert_allclose(pruned[kept], exact[kept], rtol=1e-9)
        assert np.all(exact[~kept] <= needed + 1e-9)
        assert kept.sum() < len(outside)  # the bound does prune


def swap_optimal(design, rows) -> bool:
    value = index_of_set(design, rows, "O1")
    for out in rows:
        for new in set(range(design.n_candidates)) - set(rows):
            trial = [r for r in rows if r != out] + [new]
            if index_of_set(design, trial, "O1") > value * (1 + 1e-12):
                return False
    return True


def test_modified_detmax_against_exhaustive_search(irb6600):
    """20 instances of 14 candidates, choose 5, joint-offset model (16 parameters).

    The modified DETMAX is a local search: its result is always single-swap optimal and, on
    these instances, the exhaustive optimum 14 times in 20; with 5 random restarts (our
    extension) 19 times in 20."""
    space = ParameterSpace.build(irb6600.chain)
    plain_hits = restart_hits = 0
    for seed in range(40, 60):
        joints = random_joints(irb6600.chain, 14, np.random.default_rng(seed))
        design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2),
                               "offsets")
        best = max(index_of_set(design, rows, "O1")
                   for rows in itertools.combinations(range(14), 5))
        plain = select(Criterion(design, "O1"), 5, removal_fraction=0.0)
        restarted = select(Criterion(design, "O1"), 5, removal_fraction=0.0, restarts=5)
        plain_value = index_of_set(design, plain.rows, "O1")
        restart_value = index_of_set(design, restarted.rows, "O1")
        assert swap_optimal(design, plain.rows)
        assert plain_value <= best * (1 + 1e-12) and restart_value >= plain_value
        plain_hits += plain_value >= best * (1 - 1e-12)
        restart_hits += restart_value >= best * (1 - 1e-12)
    assert plain_hits >= 14 and restart_hits >= 19


def test_modified_detmax_beats_random_starts_and_random_subsets(irb_design):
    _, design = irb_design
    criterion = Criterion(design, "O1")
    modified = select(criterion, 30)
    o1 = index_of_set(design, modified.rows, "O1")
    detmax_best = max(index_of_set(design, select(criterion, 30, "detmax", "random", s).rows,
                                     "O1") for s in range(20))
    rng = np.random.default_rng(33)
    random_best = max(index_of_set(design, rng.choice(300, 30, replace=False), "O1")
                      for _ in range(1000))
    assert o1 >= detmax_best and o1 >= random_best
    assert select(criterion, 30).rows == modified.rows  # deterministic
    assert [h["step"] for h in modified.history][0] == "initial"
    values = [h["index"] for h in modified.history]
    assert all(b > a for a, b in zip(values, values[1:]))


def test_i_index_is_the_predicted_variance_over_the_candidates(irb6600, irb_design):
    """I from the rank-k criterion equals, through the simulation's own path (residual
    Jacobian in SI units, Cramer-Rao covariance), the mean over all candidates of
    sum_component (predicted RMS / sigma)^2."""
    from calibkit.workflows.simulate import cramer_rao_covariance, predicted_rms

    space, design = irb_design
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    candidates = candidate_set(joints, MeasurementKind.POSE, *N2)
    rows = sorted(np.random.default_rng(36).choice(300, 30, replace=False).tolist())
    criterion = Criterion(design, "I")
    information = design.information(rows)
    value = criterion.to_index(criterion.score(information), information)
    assert value == pytest.approx(index_of_set(design, rows, "I"), rel=1e-9)
    nominal = space.table.nominal()
    free = tuple(space.table.index(name) for name in design.names)
    covariance = cramer_rao_covariance(space, candidates.subset(rows), nominal, free)
    rms = predicted_rms(space, candidates, nominal, free, covariance)
    sigma_mm_mrad = [N2[0] * 1e3] * 3 + [N2[1] * 1e3] * 3
    expected = sum((r / s) ** 2 for r, s in zip(rms.values(), sigma_mm_mrad))
    assert value == pytest.approx(expected, rel=1e-9)


def test_i_optimal_selection_beats_o1_and_random_sets_on_i(irb_design):
    _, design = irb_design
    chosen = select(Criterion(design, "I"), 30)
    value = index_of_set(design, chosen.rows, "I")
    o1_rows = select(Criterion(design, "O1"), 30).rows
    rng = np.random.default_rng(37)
    random_best = min(index_of_set(design, rng.choice(300, 30, replace=False), "I")
                      for _ in range(1000))
    assert value <= index_of_set(design, o1_rows, "I") and value < random_best
    values = [h["index"] for h in chosen.history]
    assert all(b < a for a, b in zip(values, values[1:]))  # lower is better for I
    naive = select(NaiveCriterion(type(design)(design.blocks[:60], design.names), "I"), 12)
    fast = select(Criterion(type(design)(design.blocks[:60], design.names), "I"), 12)
    assert fast.rows == naive.rows


def test_fast_and_naive_choose_the_same(irb_design):
    _, design = irb_design
    small = type(design)(design.blocks[:60], design.names)
    fast = select(Criterion(small, "O1"), 12)
    naive = select(NaiveCriterion(small, "O1"), 12)
    assert fast.rows == naive.rows


def test_selected_set_identifies_better_than_random_sets(irb6600, irb_design):
    """Monte Carlo, N2 noise, 100 trials: validation position RMS (against the true poses of
    the poses not used) of the selected set vs a random set of the same size."""
    space, design = irb_design
    chain = irb6600.chain
    true_values = table_5_1_robot(space)
    joints = random_joints(chain, 300, np.random.default_rng(30))
    selected = select(Criterion(design, "O1"), 30).rows
    rng = np.random.default_rng(34)
    exact = pose_data(space, true_values, joints, rng=None)
    selected_rms, random_rms = [], []
    for _ in range(100):
        noisy = pose_data(space, true_values, joints, noise=N2, rng=rng)
        random_rows = sorted(rng.choice(300, 30, replace=False))
        for rows, out in ((selected, selected_rms), (random_rows, random_rms)):
            result = identify(chain, noisy.subset(rows), IdentifyOptions(model="thesis"))
            validation = np.setdiff1d(np.arange(300), rows)
            problem = CalibrationProblem(space, exact.subset(validation))
            out.append(rms_report(problem, result.estimate)["position_mm"])
    ratio = np.mean(selected_rms) / np.mean(random_rms)
    print(f"selected / random mean validation position RMS: {ratio:.3f}")
    assert ratio < 1.0


def test_selection_settings_errors(irb6600, irb_design):
    from calibkit.errors import InputError

    space, _ = irb_design
    joints = random_joints(irb6600.chain, 20, np.random.default_rng(35))
    candidates = candidate_set(joints, MeasurementKind.POSE, *N2)
    with pytest.raises(InputError, match="more than the 20 candidates"):
        select_poses(space, candidates, SelectionSettings(count=21))
    with pytest.raises(InputError, match="need at least 5 poses"):
        select_poses(space, candidates, SelectionSettings(count=4))
