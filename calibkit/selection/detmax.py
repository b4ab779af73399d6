"""Selection methods for any index of ``criteria.INDICES`` (O1-O4, and I): DETMAX (Mitchell),
the thesis's modified DETMAX (Sec. 4.3) and the best-pair (Fedorov) exchange.

Modified DETMAX: 1. start from all candidates; 2-3. remove the pose whose removal decreases
the index least until m remain (``removal.py``); 4-6. DETMAX: add the candidate that increases
the index most, remove the pose that decreases it least, until that no longer increases it;
7-8. for each selected pose in turn try every candidate in its place and keep the best swap
if it increases the index; repeat until no swap does. ``detmax`` is steps 4-6 alone, from a
random initial set by default.

Exchange (the default, ``DEFAULT_METHOD``): steps 1-3, then at every step the best swap over
all pairs (k in the set, i outside), until no pair increases the index (Fedorov's exchange).
For O1 every pair is scored at once by the determinant lemma and Woodbury
(``Criterion.best_swap``); for the other indices one pose k at a time, vectorised over the
candidates. With more than 10 m candidates the pairs are searched first among a pool of 10 m
(``candidate_pool``), then among all; the set returned has no improving pair among all.

Modified DETMAX and the exchange both end in a set that no single swap improves, but they
reach different local optima: on chapter-5 instances their O1 differ by up to 0.1 % either
way, and on small instances (14 candidates, choose 5) they reach the exhaustive optimum
about as often (0.75 and 0.73 of 2,000 instances; 0.96 and 0.95 with 5 restarts). The
default is the exchange because, with the one-by-one removal of ``removal.py`` below 10 m
poses, it is exactly the textbook greedy removal plus Fedorov exchange (same rows as the
independent implementation in ``scripts/bench_selection.py``) and so reaches its O1, with the
thesis's steps 1-3 as its start. The Jacobian of all candidates is computed once
(DesignBlocks).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from calibkit.errors import InvalidOption, NumericalError
from calibkit.selection.criteria import Criterion, NaiveCriterion, index_of_set
from calibkit.selection.design import DesignBlocks
from calibkit.selection.removal import decreased_initial_set, least_useful


@dataclass(frozen=True)
class SelectionStep:
    """One entry of a selection's history: the ``step`` that improved the set (initial,
    detmax, modified, exchange, restart, robust), the index after it and the seconds since
    the start."""

    step: str
    index: float
    seconds: float


class Method(StrEnum):
    """The selection algorithms (module docstring)."""

    EXCHANGE = "exchange"
    MODIFIED_DETMAX = "modified-detmax"
    DETMAX = "detmax"


class Init(StrEnum):
    """The initial set: random, or decreased from all candidates (steps 1-3)."""

    RANDOM = "random"
    DECREASED = "decreased"


METHODS = tuple(m.value for m in Method)
DEFAULT_METHOD = Method.EXCHANGE
INITS = tuple(m.value for m in Init)
PHASES = ("initial", "detmax", "swaps", "exchange", "restarts")
POOL_SIZE = 10  # the exchange's candidate pool holds POOL_SIZE m candidates
_IMPROVEMENT = 1e-12

Progress = Callable[[int], None] | None


@dataclass
class SelectionRun:
    """Selected candidate rows (0-based, ascending), the index after each improvement with
    the step that made it ("initial", "detmax", "modified" (steps 7-8), "exchange",
    "restart"), and ``seconds``: the time of each phase of ``PHASES`` (initial set, steps 4-6,
    steps 7-8, best-pair exchange, restarts; 0 if not run) and ``selection``, their sum
    (everything after the Jacobian)."""

    rows: list[int]
    history: list[SelectionStep] = field(default_factory=list)
    seconds: dict = field(default_factory=dict)
    score: float = -np.inf  # the criterion's score of ``rows`` (larger is better)


class _State:
    """The current set, its information matrix and its score. A NaiveCriterion scores the
    set itself (its trials ignore the information matrix)."""

    def __init__(self, criterion: Criterion, rows: list[int]) -> None:
        self.criterion = criterion
        self.rows = list(rows)
        self.naive = isinstance(criterion, NaiveCriterion)
        self.information = criterion.design.information(self.rows)
        self.score = self._score()

    def _score(self) -> float:
        if isinstance(self.criterion, NaiveCriterion):
            return self.criterion.score_rows(self.rows)
        return self.criterion.score(self.information)

    def trial(self, rows, sign: float, base=None) -> np.ndarray:
        information = self.information if base is None else base[0]
        current = self.rows if base is None else base[1]
        base_score = self.score if base is None else base[2]
        return self.criterion.trial_scores(information, current, np.asarray(rows, dtype=int),
                                           sign, base_score)

    def add(self, row: int) -> None:
        self.rows.append(int(row))
        self.information = self.information + self.criterion.gram(row)
        self.score = self._score()

    def remove(self, row: int) -> None:
        self.rows.remove(int(row))
        self.information = self.information - self.criterion.gram(row)
        self.score = self._score()

    def swap(self, row: int, new: int) -> None:
        """Pose ``row`` out, candidate ``new`` in its place (the order of the others kept)."""
        self.rows[self.rows.index(int(row))] = int(new)
        self.information = (self.information - self.criterion.gram(row)
                            + self.criterion.gram(new))
        self.score = self._score()

    def outside(self) -> np.ndarray:
        inside = np.zeros(self.criterion.design.n_candidates, dtype=bool)
        inside[self.rows] = True
        return np.flatnonzero(~inside)

    def index(self) -> float:
        if self.naive:
            return index_of_set(self.criterion.design, self.rows, self.criterion.index)
        return self.criterion.to_index(self.score, self.information)


class _Recorder:
    """The run's history and the optional progress callback (one call per improvement)."""

    def __init__(self, run: SelectionRun, started: float, progress: Progress) -> None:
        self.run, self.started, self.progress = run, started, progress

    def __call__(self, state: _State, step: str) -> None:
        self.run.history.append(SelectionStep(step, state.index(),
                                              time.perf_counter() - self.started))
        if self.progress is not None:
            self.progress(1)


def detmax_step(state: _State) -> bool:
    """One step of DETMAX (4-6): add the candidate that increases the score most, then
    remove the pose whose removal leaves the largest score; kept only if the score increased
    (returns whether it did; otherwise the set is left as it was)."""
    outside = state.outside()
    if not len(outside):
        return False
    added = int(outside[int(np.argmax(state.trial(outside, +1.0)))])
    before = state.score
    state.add(added)
    position = least_useful(state.criterion, state.information, state.rows, state.score)[0]
    removed = state.rows[position]
    remaining = state.trial([removed], -1.0)[0]
    if removed == added or remaining <= before + _IMPROVEMENT:
        state.remove(added)
        return False
    state.remove(removed)
    return True


def _detmax(state: _State, record: _Recorder, max_steps: int) -> None:
    """Steps 4-6 until a step no longer increases the index."""
    for _ in range(max_steps):
        if not detmax_step(state):
            return
        record(state, "detmax")


def _swaps(state: _State, record: _Recorder, max_sweeps: int) -> None:
    """Steps 7-8: replace a selected pose by the candidate that increases the index most."""
    products = None  # G = B M^-1 of the current set, for the Woodbury swap scores
    for _ in range(max_sweeps):
        improved = False
        for row in list(state.rows):
            outside = state.outside()
            if not len(outside):
                return
            scores = None
            if not state.naive:
                if products is None:
                    products = state.criterion.swap_products(state.information)
                if products is not None:
                    scores = state.criterion.swap_scores(products, state.score, row, outside,
                                                         state.score + _IMPROVEMENT)
            if scores is None:
                scores = state.trial(outside, +1.0, _without(state, row))
            best = int(np.argmax(scores))
            if scores[best] > state.score + _IMPROVEMENT:
                state.remove(row)
                state.add(int(outside[best]))
                products = None
                record(state, "modified")
                improved = True
        if not improved:
            return


def best_pair(state: _State) -> tuple[float, int, int] | None:
    """The best single swap of the set over all pairs: (score, pose out, candidate in), or
    None if no swap increases the score."""
    outside = state.outside()
    if not len(outside):
        return None
    needed = state.score + _IMPROVEMENT
    products = None if state.naive else state.criterion.swap_products(state.information)
    if products is not None:
        found = state.criterion.best_swap(products, state.information, state.score,
                                          np.asarray(state.rows), outside, needed)
        if found is None:
            return None
        return found[0], state.rows[found[1]], int(outside[found[2]])
    best = None
    for row in state.rows:  # one pose at a time, vectorised over the candidates
        scores = state.trial(outside, +1.0, _without(state, row))
        i = int(np.argmax(scores))
        if scores[i] > needed:
            best, needed = (float(scores[i]), row, int(outside[i])), float(scores[i])
    return best


def candidate_pool(state: _State) -> np.ndarray | None:
    """The set and the ``POOL_SIZE`` m - m candidates whose addition increases the score
    most (ascending rows), or None when that is every candidate (and for the naive reference
    criterion, which scores every set from scratch anyway)."""
    size = POOL_SIZE * len(state.rows)
    if state.criterion.design.n_candidates <= size or state.naive:
        return None
    outside = state.outside()
    scores = state.trial(outside, +1.0)
    best = outside[np.argsort(-scores, kind="stable")[:size - len(state.rows)]]
    return np.sort(np.concatenate([np.asarray(state.rows, dtype=int), best]))


def _pool_state(state: _State, pool: np.ndarray) -> _State:
    """The current set as a set of the sub-design of the candidates ``pool``."""
    design = state.criterion.design
    sub = DesignBlocks(design.blocks[pool], design.names)
    criterion = type(state.criterion)(sub, state.criterion.index)
    if criterion.task is not None:  # I averages over all the candidates, not the pool
        criterion.task = state.criterion.task
    return _State(criterion, [int(k) for k in np.searchsorted(pool, state.rows)])


def _exchange(state: _State, record: _Recorder, max_steps: int) -> None:
    """The best-pair (Fedorov) exchange until no pair increases the index. With more than
    ``POOL_SIZE`` m candidates, the pairs are first searched among a pool (``candidate_pool``)
    and only when no pair there improves among all candidates; a swap found there renews the
    pool. The set returned has no improving pair among all candidates either way."""
    pool = candidate_pool(state)
    sub = None if pool is None else _pool_state(state, pool)
    for _ in range(max_steps):
        if sub is not None and pool is not None:
            found = best_pair(sub)
            if found is not None:
                before = state.score
                sub.swap(found[1], found[2])
                state.swap(int(pool[found[1]]), int(pool[found[2]]))
                if not state.score > before:  # see below
                    state.swap(int(pool[found[2]]), int(pool[found[1]]))
                    return
                record(state, "exchange")
                continue
        found = best_pair(state)
        if found is None:
            return
        before = state.score
        state.swap(found[1], found[2])
        if not state.score > before:
            # the update's gain did not hold when the set is scored afresh (a set that cannot
            # identify the model, its scores at rounding level): undone, and the exchange
            # ends (it had cycled through 10,000 such swaps for 35 s)
            state.swap(found[2], found[1])
            return
        record(state, "exchange")
        pool = candidate_pool(state)
        sub = None if pool is None else _pool_state(state, pool)


def _without(state: _State, row: int) -> tuple:
    """(information, rows, score) of the current set without ``row``, for ``trial``."""
    rest = [r for r in state.rows if r != row]
    information = state.information - state.criterion.gram(row)
    if state.naive:
        return (information, rest, None)
    return (information, rest, state.criterion.score(information))


def select(criterion: Criterion, m: int, method: str = DEFAULT_METHOD,
           init: str = "decreased", seed: int = 0, removal_fraction: float | None = None,
           max_steps: int = 10_000, restarts: int = 0,
           progress: Progress = None) -> SelectionRun:
    """Choose ``m`` of the design's candidates; ``seed`` drives the random initial sets;
    ``removal_fraction`` as in ``removal.decreased_initial_set`` (None: automatic);
    ``progress(1)`` is called after each improvement, if given.

    ``restarts`` > 0 (an extension of the thesis) repeats the method's exchange steps from
    that many random initial sets and keeps the best set; the history then continues with
    the improvements of the restarts that beat the best so far ("restart" steps)."""
    if method not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {method}")
    if removal_fraction is not None and not 0.0 <= removal_fraction <= 1.0:
        raise InvalidOption("removal_fraction", removal_fraction,
                            "from 0 (one by one) to 1 (every excess pose at once)")
    started = time.perf_counter()
    best = _select_once(criterion, m, method, init, seed, removal_fraction, max_steps,
                        progress)
    restarted = time.perf_counter()
    if restarts > 0:
        rng = np.random.default_rng([seed, 1])
        for _ in range(restarts):
            trial = _select_once(criterion, m, method, "random", int(rng.integers(2**31)),
                                 removal_fraction, max_steps, None)
            if trial.score > best.score + _IMPROVEMENT:
                best.rows, best.score = trial.rows, trial.score
                best.history.append(SelectionStep("restart", trial.history[-1].index,
                                                   time.perf_counter() - started))
                if progress is not None:
                    progress(1)
    best.seconds["restarts"] = time.perf_counter() - restarted
    best.seconds["selection"] = time.perf_counter() - started
    return best


def _select_once(criterion: Criterion, m: int, method: str, init: str, seed: int,
                 removal_fraction: float | None, max_steps: int,
                 progress: Progress) -> SelectionRun:
    n = criterion.design.n_candidates
    p = criterion.design.n_parameters
    rows_per_pose = criterion.design.blocks.shape[1]
    if m > n:
        raise ValueError(f"cannot select {m} of {n} candidates")
    if m * rows_per_pose < p:
        raise ValueError(f"{m} poses give {m * rows_per_pose} equations for {p} parameters")
    started = time.perf_counter()
    run = SelectionRun(rows=[], seconds=dict.fromkeys(PHASES, 0.0))
    record = _Recorder(run, started, progress)
    if init == "decreased":
        rows = decreased_initial_set(criterion, m, removal_fraction)
    else:
        rng = np.random.default_rng(seed)
        for _ in range(100):
            rows = sorted(rng.choice(n, m, replace=False).tolist())
            if np.isfinite(_State(criterion, rows).score) and _State(criterion, rows).index() > 0:
                break
        else:
            raise NumericalError("100 random initial sets were all singular; the candidates "
                                 "do not identify the parameters (check the joint ranges)")
    state = _State(criterion, rows)
    run.history.append(SelectionStep("initial", state.index(), time.perf_counter() - started))
    phases = {"detmax": ("detmax", "modified-detmax"), "swaps": ("modified-detmax",),
              "exchange": ("exchange",)}
    steps = {"detmax": _detmax, "swaps": _swaps, "exchange": _exchange}
    clock = time.perf_counter()
    run.seconds["initial"] = clock - started
    for phase, methods in phases.items():
        if method in methods:
            steps[phase](state, record, max_steps)
            run.seconds[phase] = time.perf_counter() - clock
            clock = time.perf_counter()
    run.seconds["selection"] = time.perf_counter() - started
    run.rows = sorted(state.rows)
    run.score = state.score
    return run
