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


def logdet_of(design, subsets) -> np.ndarray:
    """log det(M_S) of each subset (rows of ``subsets``), by the definition (-inf if singular)."""
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    sign, value = np.linalg.slogdet(grams[np.asarray(subsets)].sum(axis=1))
    return np.where(sign > 0, value, -np.inf)


def swap_optimal(design, rows) -> bool:
    """No single swap (pose out, candidate in) increases O1: every swap scored by the
    definition."""
    outside = sorted(set(range(design.n_candidates)) - set(rows))
    trials = [[r for r in rows if r != out] + [new] for out in rows for new in outside]
    return bool(np.all(logdet_of(design, trials) <= logdet_of(design, [rows])[0] + 1e-9))


# Rates of reaching the exhaustive optimum (14 candidates, choose 5, offsets model), measured
# once on 2,000 other instances (seeds 1000-2999, the same construction), and the rates of two
# broken versions: modified DETMAX without its swap phase (DETMAX from the decreased set) and
# the exchange without its exchange (the decreased initial set alone).
CALIBRATION_INSTANCES = 2000
RATES = {"modified-detmax": 0.729, "modified-detmax, 5 restarts": 0.946,
         "exchange": 0.746, "exchange, 5 restarts": 0.958}
BROKEN_RATES = {"no swap phase": 0.497, "no exchange": 0.448}
FALSE_FAILURE = 1e-3  # per assertion, if the true rate is p - 2 standard errors


def least_hits(n: int, rate: float) -> int:
    """The smallest number of hits in ``n`` instances that a method of true rate
    ``rate - 2 SE`` (SE of the calibration estimate) reaches with probability
    1 - FALSE_FAILURE."""
    import scipy.stats  # noqa: PLC0415 - 0.8 s: imported by the tests that use it

    low = rate - 2 * np.sqrt(rate * (1 - rate) / CALIBRATION_INSTANCES)
    return int(scipy.stats.binom.ppf(FALSE_FAILURE, n, low))


def test_selection_against_exhaustive_search(irb6600):
    """250 instances of 14 candidates, choose 5, joint-offset model (16 parameters), against
    the best of all 2002 subsets (the variants with 5 restarts, six times the work, on the
    first 140). Every method ends in a set that no single swap improves and never beats the
    optimum; the number of instances where it reaches the optimum is at least ``least_hits``
    (each assertion fails with probability <= 0.1 % for a method as good as measured, so
    <= 0.4 % in all). A broken version fails them: with the rates of ``BROKEN_RATES`` (plus
    2 SE) the chance of passing is < 0.1 %, and so it is for restarts that do nothing (the
    rate of one run, plus 2 SE), checked below."""
    import scipy.stats  # noqa: PLC0415 - 0.8 s: imported by the tests that use it

    n, n_restarts = 250, 140
    counts = {"modified-detmax": n, "modified-detmax, 5 restarts": n_restarts,
              "exchange": n, "exchange, 5 restarts": n_restarts}
    for broken in BROKEN_RATES.values():  # the test has the power to see the broken versions
        worst = min(least_hits(n, RATES["modified-detmax"]), least_hits(n, RATES["exchange"]))
        assert scipy.stats.binom.sf(worst - 1, n, broken + 0.02) < 1e-3
    for single in ("modified-detmax", "exchange"):  # ... and restarts that change nothing
        needed = least_hits(n_restarts, RATES[f"{single}, 5 restarts"])
        assert scipy.stats.binom.sf(needed - 1, n_restarts, RATES[single] + 0.02) < 1e-3
    space = ParameterSpace.build(irb6600.chain)
    subsets = np.array(list(itertools.combinations(range(14), 5)))
    settings = {"modified-detmax": {"method": "modified-detmax", "removal_fraction": 0.0},
                "modified-detmax, 5 restarts": {"method": "modified-detmax",
                                                "removal_fraction": 0.0, "restarts": 5},
                "exchange": {}, "exchange, 5 restarts": {"restarts": 5}}
    hits = dict.fromkeys(settings, 0)
    for seed in range(40, 40 + n):
        joints = random_joints(irb6600.chain, 14, np.random.default_rng(seed))
        design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2),
                               "offsets")
        best = logdet_of(design, subsets).max()
        criterion = Criterion(design, "O1")
        for name, options in settings.items():
            if seed - 40 >= counts[name]:
                continue
            rows = select(criterion, 5, **options).rows
            value = logdet_of(design, [rows])[0]
            assert value <= best + 1e-9 and swap_optimal(design, rows), (name, seed)
            hits[name] += value >= best - 1e-9
    needed = {name: least_hits(counts[name], RATES[name]) for name in settings}
    print({name: f"{count} of {counts[name]}, needed {needed[name]}"
           for name, count in hits.items()})
    for name, count in hits.items():
        assert count >= needed[name], (name, count, needed[name])


def reference_exchange(design, m: int) -> list[int]:
    """Greedy removal then Fedorov's exchange, every trial by the definition (log det of its
    p x p information matrix)."""
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)

    def logdets(matrices):
        sign, value = np.linalg.slogdet(matrices)
        return np.where(sign > 0, value, -np.inf)

    rows = list(range(design.n_candidates))
    information = grams.sum(axis=0)
    while len(rows) > m:
        k = int(np.argmax(logdets(information - grams[rows])))
        information = information - grams[rows.pop(k)]
    while True:
        outside = sorted(set(range(design.n_candidates)) - set(rows))
        trials = np.array([logdets(information - grams[k] + grams[outside]) for k in rows])
        k, i = np.unravel_index(int(np.argmax(trials)), trials.shape)
        if trials[k, i] <= logdets(information[None])[0] + 1e-12:
            return sorted(rows)
        information = information - grams[rows[k]] + grams[outside[i]]
        rows[k] = outside[i]


def removals_by_definition(design, m: int, removal_fraction) -> list[int]:
    """Steps 1-3 scoring every pose at every step by the definition (log det of the p x p
    information matrix without it), the same number removed at each step."""
    from calibkit.selection.removal import removal_count

    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    rows = np.arange(design.n_candidates)
    information = grams.sum(axis=0)
    while len(rows) > m:
        sign, scores = np.linalg.slogdet(information - grams[rows])
        scores = np.where(sign > 0, scores, -np.inf)
        gone = np.argsort(-scores, kind="stable")[:removal_count(len(rows), m, removal_fraction)]
        information = information - grams[rows[gone]].sum(axis=0)
        rows = np.delete(rows, gone)
    return [int(k) for k in rows]


@pytest.mark.parametrize("n, m, removal_fraction", [(300, 30, 0.0), (300, 30, 0.1),
                                                    (300, 30, 1.0), (300, 30, None),
                                                    (1000, 12, None)])
def test_removals_choose_what_scoring_every_pose_chooses(irb6600, n, m, removal_fraction):
    """The O1 shortcuts of the decreasing (trace intervals for batches, lazy bounds and
    Woodbury for single removals) remove the poses that the definition removes."""
    from calibkit.selection.removal import decreased_initial_set

    space = ParameterSpace.build(irb6600.chain)
    joints = random_joints(irb6600.chain, n, np.random.default_rng(45))
    design = design_blocks(space, candidate_set(joints, MeasurementKind.POSE, *N2), "thesis")
    assert decreased_initial_set(Criterion(design, "O1"), m, removal_fraction) == \
        removals_by_definition(design, m, removal_fraction)


@pytest.mark.parametrize("removal_fraction", [-0.1, 1.5, float("nan")])
def test_removal_fraction_outside_zero_to_one_is_refused(irb_design, removal_fraction):
    """Above 1 the decreasing removed more than the excess (no pose left)."""
    from calibkit.errors import InvalidOption

    _, design = irb_design
    with pytest.raises(InvalidOption, match="removal_fraction"):
        select(Criterion(design, "O1"), 30, removal_fraction=removal_fraction)


def test_default_is_the_textbook_exchange(irb_design):
    """On 60 and on all 300 candidates the default (``exchange``, one-by-one removal below
    10 m poses) chooses what greedy removal + Fedorov exchange by the definition chooses."""
    _, design = irb_design
    for n, m in ((60, 8), (300, 30)):
        small = type(design)(design.blocks[:n], design.names)
        assert select(Criterion(small, "O1"), m).rows == reference_exchange(small, m)


@pytest.mark.parametrize("method", ["exchange", "modified-detmax", "detmax"])
def test_every_step_of_a_history_has_its_colour_in_the_report(irb_design, method):
    """The report's Figure A.10 colours each step by its name: every name a selection
    records is one the figure knows (else it is drawn black, without a legend entry)."""
    from calibkit.visual.plots import STEP_COLOURS

    _, design = irb_design
    small = type(design)(design.blocks[:60], design.names)
    history = select(Criterion(small, "O1"), 8, method, "random", 1).history
    assert {step.step for step in history} <= set(STEP_COLOURS)
    assert len({step.step for step in history}) >= 2


@pytest.fixture(scope="module")
def o1_baselines(irb_design):
    """The best O1 of DETMAX from 20 random starts and of 1000 random sets of 30."""
    _, design = irb_design
    criterion = Criterion(design, "O1")
    detmax_best = max(index_of_set(design, select(criterion, 30, "detmax", "random", s).rows,
                                   "O1") for s in range(20))
    rng = np.random.default_rng(33)
    random_best = max(index_of_set(design, rng.choice(300, 30, replace=False), "O1")
                      for _ in range(1000))
    return detmax_best, random_best


@pytest.mark.parametrize("method", ["exchange", "modified-detmax"])
def test_methods_beat_random_starts_and_random_subsets(irb_design, o1_baselines, method):
    _, design = irb_design
    criterion = Criterion(design, "O1")
    chosen = select(criterion, 30, method)
    o1 = index_of_set(design, chosen.rows, "O1")
    assert o1 >= o1_baselines[0] and o1 >= o1_baselines[1]
    assert select(criterion, 30, method).rows == chosen.rows  # deterministic
    assert [h.step for h in chosen.history][0] == "initial"
    values = [h.index for h in chosen.history]
    assert all(b > a for a, b in zip(values, values[1:]))


def naive_o1(design, rows) -> float:
    return index_of_set(design, list(rows), "O1")


def test_detmax_step_adds_the_best_and_removes_the_least_useful(irb_design):
    """One DETMAX step (4-6) against the definition: the candidate added maximises O1 of the
    set plus it, the pose removed maximises O1 of what remains (the least useful pose, not
    the most useful); and ``least_useful`` ranks removals by the O1 left, largest first."""
    from calibkit.selection.detmax import _State, detmax_step
    from calibkit.selection.removal import least_useful

    _, design = irb_design
    small = type(design)(design.blocks[:40], design.names)
    criterion = Criterion(small, "O1")
    rng = np.random.default_rng(41)
    steps = 0
    for _ in range(10):
        rows = sorted(rng.choice(40, 8, replace=False).tolist())
        outside = [i for i in range(40) if i not in rows]
        added = max(outside, key=lambda i: naive_o1(small, rows + [i]))
        grown = rows + [added]
        removed = max(grown, key=lambda k: naive_o1(small, [r for r in grown if r != k]))
        state = _State(criterion, rows)
        information = small.information(grown)
        order = least_useful(criterion, information, grown, criterion.score(information), 9)
        left = [naive_o1(small, [r for r in grown if r != grown[k]]) for k in order]
        assert grown[order[0]] == removed and left == sorted(left, reverse=True)
        improved = naive_o1(small, [r for r in grown if r != removed]) > naive_o1(small, rows)
        assert detmax_step(state) == (improved and removed != added)
        if improved and removed != added:
            steps += 1
            assert sorted(state.rows) == sorted(r for r in grown if r != removed)
        else:
            assert sorted(state.rows) == rows
    assert steps >= 3  # the instances exercise the exchange, not only the refusals


def test_best_swap_is_the_best_pair_by_definition(irb_design):
    """``Criterion.best_swap`` (all pairs bounded at once, determinants for the hopeful ones)
    against every pair scored by the definition, on random and on good sets."""
    from calibkit.selection.detmax import _State, best_pair

    _, design = irb_design
    criterion = Criterion(design, "O1")
    rng = np.random.default_rng(42)
    sets = [sorted(rng.choice(300, 30, replace=False).tolist()) for _ in range(3)]
    sets.append(select(criterion, 30, "detmax", "random", 3).rows)
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    for rows in sets:
        outside = [i for i in range(300) if i not in rows]
        pairs = [(k, i) for k in rows for i in outside]
        information = design.information(rows)
        sign, scores = np.linalg.slogdet(np.concatenate(
            [information - grams[k] + grams[outside] for k in rows]))  # M_S - P_k + P_i
        scores = np.where(sign > 0, scores, -np.inf)
        best = int(np.argmax(scores))
        found = best_pair(_State(criterion, rows))
        if scores[best] <= logdet_of(design, [rows])[0] + 1e-12:
            assert found is None
            continue
        assert found is not None and (found[1], found[2]) == pairs[best]
        assert found[0] == pytest.approx(scores[best], abs=1e-9)
        products = criterion.swap_products(information)
        assert criterion.best_swap(products, information, criterion.score(information),
                                   np.array(rows), np.array(outside), scores[best] + 1e-6) \
            is None


@pytest.mark.parametrize("index", ["O1", "I", "O3"])
def test_swap_phases_end_swap_optimal(irb_design, index):
    """Whatever the path, the modified DETMAX's swaps (7-8) and the exchange end in a set
    that no single swap improves, checked by the definition of the index (O1 by the
    Woodbury swap scores, I and O3 by trials from the set without the pose)."""
    _, design = irb_design
    small = type(design)(design.blocks[:40], design.names)
    criterion = Criterion(small, index)
    sign = -1.0 if index == "I" else 1.0  # larger is better after the sign
    for seed in range(3):
        for method in ("modified-detmax", "exchange"):
            rows = select(criterion, 8, method, "random", seed).rows
            value = sign * index_of_set(small, rows, index)
            for out in rows:
                for new in set(range(40)) - set(rows):
                    trial = [r for r in rows if r != out] + [new]
                    assert sign * index_of_set(small, trial, index) <= value * (1 + 1e-9), \
                        (index, method, seed, out, new)


@pytest.mark.parametrize("index", ["I", "O1"])
def test_the_pooled_exchange_ends_swap_optimal_among_all_candidates(irb_design, index):
    """300 candidates and m = 8: more than POOL_SIZE m, so the exchange searches a pool of
    80 first (the 40-candidate design above never does). Its set admits no improving swap
    among all 8 x 292 pairs, scored from the definition: M = sum of B_i^T B_i of the set,
    I = trace(M^-1 A) with A the mean B_i^T B_i over all 300 candidates, O1 by log det M.
    (I scored with the pool's own A, not all the candidates', ended 14-26 % worse on I and
    not swap-optimal, review r224 G2.)"""
    from calibkit.selection.detmax import POOL_SIZE

    _, design = irb_design
    assert design.n_candidates > POOL_SIZE * 8
    grams = np.einsum("nri,nrj->nij", design.blocks, design.blocks)
    task = grams.mean(axis=0)

    def values(information):  # larger is better
        if index == "I":
            return -np.trace(np.linalg.solve(information, task), axis1=-2, axis2=-1)
        return np.linalg.slogdet(information)[1]

    for seed in range(3):
        rows = select(Criterion(design, index), 8, "exchange", "random", seed).rows
        information = grams[rows].sum(axis=0)
        if index == "I":
            assert -values(information) == pytest.approx(index_of_set(design, rows, "I"),
                                                         rel=1e-9)
        outside = np.setdiff1d(np.arange(design.n_candidates), rows)
        swaps = np.concatenate([information - grams[k] + grams[outside] for k in rows])
        best = values(swaps).max()
        assert best <= values(information) + 1e-9 * abs(values(information)), (index, seed)


def test_detmax_steps_strictly_increase_the_index_on_repeated_candidates(irb_design):
    """A candidate list that holds each of 8 poses twice, m = 8: once a pose's twin is the
    best addition, removing the other copy leaves a set of the same value. DETMAX steps 4-6
    keep a step only if the index increased: every "detmax" step of the history raises it,
    and the run ends at once (a step accepted on the tie had cycled for the 10,000 steps of
    max_steps, 2-20 s)."""
    _, design = irb_design
    twice = type(design)(np.concatenate([design.blocks[:8], design.blocks[:8]]), design.names)
    for index in ("O1", "O3"):
        for method in ("detmax", "modified-detmax"):
            run = select(Criterion(twice, index), 8, method, "random", 0)
            assert len(run.history) < 20, (index, method, len(run.history))
            assert all(later.index > earlier.index for earlier, later
                       in zip(run.history, run.history[1:]) if later.step == "detmax")


def test_progress_is_called_once_per_improvement(irb_design):
    _, design = irb_design
    calls: list[int] = []
    run = select(Criterion(design, "O1"), 30, "modified-detmax", restarts=2,
                 progress=calls.append)
    assert calls == [1] * (len(run.history) - 1) and len(calls) > 0


def test_i_index_is_the_predicted_variance_over_the_candidates(irb6600, irb_design):
    """I from the rank-k criterion equals, through the simulation's own path (residual
    Jacobian in SI units, Cramer-Rao covariance), the mean over all candidates of
    sum_component (predicted RMS / sigma)^2."""
    from calibkit.workflows.simulate import cramer_rao_covariance, predicted_rms

    space, design = irb_design
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    from dataclasses import replace

    from calibkit.model.parametric import ParametricModel

    # the simulation's path takes measurements: here those that equal the nominal model
    positions, rotations = ParametricModel(irb6600.chain).fk_batch(joints)
    candidates = replace(candidate_set(joints, MeasurementKind.POSE, *N2),
                         positions=positions[:, None, :], rotations=rotations)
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
    values = [h.index for h in chosen.history]
    assert all(b < a for a, b in zip(values, values[1:]))  # lower is better for I
    naive = select(NaiveCriterion(type(design)(design.blocks[:60], design.names), "I"), 12)
    fast = select(Criterion(type(design)(design.blocks[:60], design.names), "I"), 12)
    assert fast.rows == naive.rows


@pytest.mark.parametrize("method", ["exchange", "modified-detmax"])
def test_fast_and_naive_choose_the_same(irb_design, method):
    """The rank-k trials, the Woodbury swaps and the pair bounds change no choice: the same
    rows as recomputing every trial with an SVD (60 candidates, 12 poses)."""
    _, design = irb_design
    small = type(design)(design.blocks[:60], design.names)
    fast = select(Criterion(small, "O1"), 12, method)
    naive = select(NaiveCriterion(small, "O1"), 12, method)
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
    # as many equations as parameters (5 poses, the complete model's 30): identify refuses
    # such a set, so the selection does first (it selected it, then identify stopped)
    with pytest.raises(InputError, match="30 identifiable parameters need at least 6 poses"):
        select_poses(space, candidates, SelectionSettings(count=5, model="complete"))


def test_a_set_that_does_not_identify_is_refused(irb6600, irb_design):
    """50 copies of one pose (#16): the selection cannot identify the parameters, so
    ``select_poses`` raises RankDeficient naming them (as identify refuses such a set), and
    says that no set of these candidates could, naming the joints that barely move in them.
    A rank-deficient set of candidates that do identify together gets the other advice."""
    from calibkit.errors import RankDeficient
    from calibkit.selection.select import check_identifies

    space, design = irb_design
    joints = np.repeat(random_joints(irb6600.chain, 1, np.random.default_rng(43)), 50, axis=0)
    candidates = candidate_set(joints, MeasurementKind.POSE, *N2)
    with pytest.raises(RankDeficient, match="no set of these poses can") as caught:
        select_poses(space, candidates, SelectionSettings(count=10))
    assert caught.value.parameters and set(caught.value.parameters) <= set(design.names)
    assert all(name in str(caught.value) for name in caught.value.parameters)
    assert "joints 1, 2, 3, 4, 5, 6 barely move in them" in str(caught.value)
    # joint 4 held still: a4..theta5 cannot be identified, and joint 4 is named as the cause
    # (it said "the joints those parameters belong to": joint 5)
    still = random_joints(irb6600.chain, 100, np.random.default_rng(44))
    still[:, 3] = 0.3
    with pytest.raises(RankDeficient, match="joint 4 barely moves in them") as caught:
        select_poses(space, candidate_set(still, MeasurementKind.POSE, *N2),
                     SelectionSettings(count=30))
    assert "add poses that move joint 4" in str(caught.value)
    # joint 2 held still in 300 candidates: the default exchange searched them for more
    # than 5 minutes before it said so; all the candidates are checked first now
    still = random_joints(irb6600.chain, 300, np.random.default_rng(45))
    still[:, 1] = 0.3
    with pytest.raises(RankDeficient, match="the 300 candidates together do not identify"
                                            ".*joint 2 barely moves in them"):
        select_poses(space, candidate_set(still, MeasurementKind.POSE, *N2),
                     SelectionSettings(count=30))
    with pytest.raises(RankDeficient, match="select more poses") as caught:
        check_identifies(design, [7] * 6)  # one pose six times: rank 6 of 26
    assert len(caught.value.parameters) == design.n_parameters - 6
    check_identifies(design, select(Criterion(design, "O1"), 30).rows)  # a good set passes


def test_selection_seconds_add_up(irb6600, irb_design):
    """``PoseSelection.seconds``: the Jacobian, the phases and the indices, and a total that
    includes all of them (and the Jacobian: #15 found it smaller than its Jacobian)."""
    import time

    space, _ = irb_design
    joints = random_joints(irb6600.chain, 300, np.random.default_rng(30))
    started = time.perf_counter()
    selection = select_poses(space, candidate_set(joints, MeasurementKind.POSE, *N2),
                             SelectionSettings(count=30, restarts=1))
    wall = time.perf_counter() - started
    seconds = selection.seconds
    parts = ("jacobian", "initial", "detmax", "swaps", "exchange", "restarts", "indices")
    assert set(seconds) == {*parts, "total"} and all(seconds[k] >= 0 for k in parts)
    assert seconds["exchange"] > 0 and seconds["restarts"] > 0 and seconds["swaps"] == 0
    assert sum(seconds[k] for k in parts) <= seconds["total"] <= wall


def test_a_removal_with_two_negative_eigenvalues_is_not_updated():
    """S_k = I - B_k M^-1 B_k^T with two negative eigenvalues has a positive determinant:
    the rank-r update took it as usable and Cholesky raised a traceback (select and simulate
    with 5 poses of 2-3 markers, exit 1). Eigenvalues decide now."""
    from calibkit.selection.criteria import _updatable

    turn = np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    two_negative = turn @ np.diag([-1e-3, -2e-3, 0.5]) @ turn.T
    assert np.linalg.slogdet(two_negative)[0] > 0
    healthy = turn @ np.diag([0.2, 0.3, 0.5]) @ turn.T
    usable, logdet = _updatable(np.array([two_negative, healthy]))
    assert usable.tolist() == [False, True]
    assert logdet[1] == pytest.approx(np.log(0.2 * 0.3 * 0.5), rel=1e-12)


def test_a_nearly_saturated_marker_selection_ends_in_its_message(tmp_path, capsys):
    from calibkit.cli import main

    status = main(["simulate", "--measure", "position", "--marker", "50,0,20", "--marker",
                   "0,60,30", "--select", "5", "--candidates", "40", "--random-sets", "2",
                   "--no-report", "--out", str(tmp_path / "s")])
    err = capsys.readouterr().err
    assert status == 3 and err.startswith("error: the 5 selected poses do not identify"), err


def test_small_logdets_says_not_positive_definite_alike_for_any_stack_size():
    """A matrix with two negative eigenvalues (a positive determinant) scored -13.8 in a
    stack of fewer than 256 and -inf in a larger one: -inf in both now, as documented."""
    from calibkit.selection.criteria import small_logdets

    turn = np.linalg.qr(np.random.default_rng(2).normal(size=(3, 3)))[0]
    indefinite = turn @ np.diag([-1e-14, -2e-14, 0.5]) @ turn.T  # rounding-level
    healthy = turn @ np.diag([0.2, 0.3, 0.5]) @ turn.T
    for size in (2, 300):
        stack = np.array([indefinite] + [healthy] * (size - 1))
        logdets = small_logdets(stack, removal=True)
        assert logdets[0] == -np.inf
        np.testing.assert_allclose(logdets[1:], np.log(0.03), rtol=1e-12)


def test_the_exchange_stops_when_a_swaps_gain_does_not_hold(irb6600):
    """Five poses of two markers cannot identify the IRB 6600 (thesis model): the swaps'
    predicted gains are rounding there, and the exchange made 10,000 swaps that the set
    scored afresh did not confirm (35 s) before its rank message. Every recorded exchange
    step now raises the score of the set scored afresh, and the run ends."""
    from calibkit.selection.design import design_blocks
    from calibkit.selection.detmax import select
    from calibkit.selection.select import candidate_set

    space = ParameterSpace.build(irb6600.chain, (1, 2))
    values = space.table.nominal().copy()
    values[space.marker_start:] = [0.05, 0.0, 0.02, 0.0, 0.06, 0.03]
    lower, upper = irb6600.chain.joints.sampling_bounds()
    joints = np.random.default_rng(8).uniform(0.8 * lower, 0.8 * upper, (40, 6))
    candidates = candidate_set(joints, MeasurementKind.POSITION, 2e-5, 1.0, (1, 2))
    design = design_blocks(space, candidates, "thesis", values, True)
    run = select(Criterion(design, "O1"), 5)
    steps = [s for s in run.history if s.step == "exchange"]
    assert len(steps) < 100
    assert all(later.index > earlier.index for earlier, later in zip(run.history, run.history[1:])
               if later.step == "exchange")
