"""DETMAX (Mitchell) and the thesis's modified DETMAX (Sec. 4.3) for any index of
``criteria.INDICES`` (O1-O4, and I).

Modified DETMAX: 1. start from all candidates; 2-3. remove the pose whose removal decreases
the index least until m remain; 4-6. DETMAX: add the candidate that increases the index most,
remove the pose that decreases it least, until that no longer increases it; 7-8. for each
selected pose try every candidate in its place and keep a swap that increases the index;
repeat until no swap does. The Jacobian of all candidates is computed once (DesignBlocks).

Step 2-3 removes one pose at a time as in the thesis when ``removal_fraction`` is 0; with a
fraction f > 0 it removes the f (n - m) least useful poses at once (at least one), which keeps
10,000 candidates fast; the exchange steps that follow repair what the batching may miss.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from calibkit.errors import NumericalError
from calibkit.selection.criteria import Criterion, NaiveCriterion, index_of_set

METHODS = ("detmax", "modified-detmax")
INITS = ("random", "decreased")
_IMPROVEMENT = 1e-12


@dataclass
class SelectionRun:
    """Selected candidate rows (0-based, ascending), the index after each improvement with
    the step that made it, and timings (s)."""

    rows: list[int]
    history: list[dict] = field(default_factory=list)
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

    def remove_many(self, rows: list[int]) -> None:
        gone = set(int(r) for r in rows)
        self.rows = [r for r in self.rows if r not in gone]
        self.information = self.information - self.criterion.design.information(rows)
        self.score = self._score()

    def index(self) -> float:
        if self.naive:
            return index_of_set(self.criterion.design, self.rows, self.criterion.index)
        return self.criterion.to_index(self.score, self.information)


def _record(run: SelectionRun, state: _State, step: str, started: float) -> None:
    run.history.append({"step": step, "index": state.index(),
                        "seconds": time.perf_counter() - started})


def decreased_initial_set(criterion: Criterion, m: int, removal_fraction: float) -> list[int]:
    """Steps 1-3: from all candidates, remove the least useful poses until m remain."""
    state = _State(criterion, list(range(criterion.design.n_candidates)))
    while len(state.rows) > m:
        scores = state.trial(state.rows, -1.0)
        excess = len(state.rows) - m
        count = 1 if removal_fraction <= 0 else max(1, int(excess * removal_fraction))
        order = np.argsort(-scores, kind="stable")[:count]
        state.remove_many([state.rows[int(k)] for k in order])
    return state.rows


def _exchange(state: _State, run: SelectionRun, started: float, max_steps: int) -> None:
    """Steps 4-6 (DETMAX): add the best candidate, remove the least useful pose."""
    n = state.criterion.design.n_candidates
    for _ in range(max_steps):
        inside = np.zeros(n, dtype=bool)
        inside[state.rows] = True
        outside = np.flatnonzero(~inside)
        if not len(outside):
            return
        add_scores = state.trial(outside, +1.0)
        added = int(outside[int(np.argmax(add_scores))])
        before = state.score
        state.add(added)
        remove_scores = state.trial(state.rows, -1.0)
        removed = state.rows[int(np.argmax(remove_scores))]
        if removed == added or np.max(remove_scores) <= before + _IMPROVEMENT:
            state.remove(added)
            return
        state.remove(removed)
        _record(run, state, "detmax", started)


def _swaps(state: _State, run: SelectionRun, started: float, max_sweeps: int) -> None:
    """Steps 7-8: replace a selected pose by the candidate that increases the index most."""
    n = state.criterion.design.n_candidates
    products = None  # G = B M^-1 of the current set, for the Woodbury swap scores
    for _ in range(max_sweeps):
        improved = False
        for row in list(state.rows):
            inside = np.zeros(n, dtype=bool)
            inside[state.rows] = True
            outside = np.flatnonzero(~inside)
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
                _record(run, state, "modified", started)
                improved = True
        if not improved:
            return


def _without(state: _State, row: int) -> tuple:
    """(information, rows, score) of the current set without ``row``, for ``trial``."""
    rest = [r for r in state.rows if r != row]
    information = state.information - state.criterion.gram(row)
    if state.naive:
        return (information, rest, None)
    return (information, rest, state.criterion.score(information))


def select(criterion: Criterion, m: int, method: str = "modified-detmax",
           init: str = "decreased", seed: int = 0, removal_fraction: float = 0.1,
           max_steps: int = 10_000, restarts: int = 0) -> SelectionRun:
    """Choose ``m`` of the design's candidates; ``seed`` drives the random initial sets.

    ``restarts`` > 0 (an extension of the thesis) repeats the exchange steps from that many
    random initial sets and keeps the best set; the history then continues with the
    improvements of the restarts that beat the best so far ("restart" steps)."""
    started = time.perf_counter()
    best = _select_once(criterion, m, method, init, seed, removal_fraction, max_steps)
    if restarts <= 0:
        return best
    rng = np.random.default_rng([seed, 1])
    for _ in range(restarts):
        trial = _select_once(criterion, m, method, "random", int(rng.integers(2**31)),
                             removal_fraction, max_steps)
        if trial.score > best.score + _IMPROVEMENT:
            best.rows, best.score = trial.rows, trial.score
            best.history.append({"step": "restart", "index": trial.history[-1]["index"],
                                 "seconds": time.perf_counter() - started})
    best.seconds["total"] = time.perf_counter() - started
    return best


def _select_once(criterion: Criterion, m: int, method: str, init: str, seed: int,
                 removal_fraction: float, max_steps: int) -> SelectionRun:
    n = criterion.design.n_candidates
    p = criterion.design.n_parameters
    rows_per_pose = criterion.design.blocks.shape[1]
    if m > n:
        raise ValueError(f"cannot select {m} of {n} candidates")
    if m * rows_per_pose < p:
        raise ValueError(f"{m} poses give {m * rows_per_pose} equations for {p} parameters")
    started = time.perf_counter()
    run = SelectionRun(rows=[])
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
    run.seconds["initial"] = time.perf_counter() - started
    _record(run, state, "initial", started)
    _exchange(state, run, started, max_steps)
    run.seconds["detmax"] = time.perf_counter() - started - run.seconds["initial"]
    if method == "modified-detmax":
        _swaps(state, run, started, max_steps)
    run.seconds["total"] = time.perf_counter() - started
    run.rows = sorted(state.rows)
    run.score = state.score
    return run
