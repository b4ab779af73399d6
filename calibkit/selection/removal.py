"""Steps 1-3 of the modified DETMAX (thesis Sec. 4.3), the initial set of the selection
methods: from all candidates, remove the pose whose removal decreases the index least until
m remain.

How many poses go at once (``removal_fraction``):
- a fraction f in [0, 1]: the f (n - m) least useful poses of the n left at once (at least
  one); 0 is the thesis's one by one;
- None (the default, "auto"): 10 % of the excess at once while more than 10 m poses are left,
  then one by one, so that the last 9 m removals (all of them from 10 m candidates or fewer)
  are the thesis's and 10,000 candidates stay fast.

A removal's score is log det(M) + log det(I - D_k), D_k = B_k M^-1 B_k^T (the matrix
determinant lemma), as ``Criterion.trial_scores`` computes it. For O1 two shortcuts choose
exactly the same poses as scoring every pose at every step:
- a batch only needs to know which poses are among the f (n - m) best: the score lies in
  [log(1 - t_k), r log(1 - t_k / r)] with t_k = trace(D_k) (one GEMM), and only the poses
  whose interval straddles the cut get a determinant (``_batch_top``);
- removing a pose only shrinks M, so no score can grow: between single removals a score
  computed earlier bounds the current one from above and only the poses whose bound could
  still win are recomputed (``_lazy_best``), M^-1 following by Woodbury (recomputed from
  scratch every ``_REFRESH`` removals).
"""

from __future__ import annotations

import numpy as np

from calibkit.selection.criteria import Criterion, NaiveCriterion, small_logdets
from calibkit.selection.design import DesignBlocks

AUTO_BATCH_FRACTION = 0.1  # the share removed at once above AUTO_SINGLE_BELOW * m poses
AUTO_SINGLE_BELOW = 10
_REFRESH = 64


def removal_count(n_left: int, m: int, removal_fraction: float | None) -> int:
    """How many of the ``n_left`` poses the next decreasing step removes."""
    if removal_fraction is None:
        if n_left <= AUTO_SINGLE_BELOW * m:
            return 1
        removal_fraction = AUTO_BATCH_FRACTION
    if removal_fraction <= 0:
        return 1
    return max(1, int((n_left - m) * removal_fraction))


def least_useful(criterion: Criterion, information: np.ndarray, rows: list[int],
                 score: float, count: int = 1) -> list[int]:
    """Positions in ``rows`` of the ``count`` poses whose removal leaves the largest score
    (the first such pose on ties), best first; ``information`` and ``score`` are the set's."""
    scores = criterion.trial_scores(information, rows, np.asarray(rows, dtype=int), -1.0, score)
    return [int(k) for k in np.argsort(-scores, kind="stable")[:count]]


def decreased_initial_set(criterion: Criterion, m: int,
                          removal_fraction: float | None = None) -> list[int]:
    """Steps 1-3: from all candidates, remove the least useful poses until m remain; the rows
    left, in candidate order."""
    design = criterion.design
    rows = list(range(design.n_candidates))
    if criterion.index == "O1" and not isinstance(criterion, NaiveCriterion):
        rows = _lazy_removals_o1(criterion, m, removal_fraction)
    information = design.information(rows)
    while len(rows) > m:  # other indices, or O1 once the set is singular
        count = removal_count(len(rows), m, removal_fraction)
        score = _score(criterion, information, rows)
        gone = set(rows[k] for k in least_useful(criterion, information, rows, score, count))
        information = information - design.information(sorted(gone))
        rows = [r for r in rows if r not in gone]
    return rows


def _score(criterion: Criterion, information: np.ndarray, rows: list[int]) -> float:
    if isinstance(criterion, NaiveCriterion):
        return criterion.score_rows(rows)
    return criterion.score(information)


def _lazy_removals_o1(criterion: Criterion, m: int,
                      removal_fraction: float | None) -> list[int]:
    """The removals of ``decreased_initial_set`` for O1 with lazy scores, until m poses are
    left or the set is no longer positive definite (then the poses left; the caller goes on
    with the general trials, which score singular sets by eigenvalues).

    First the batches (``_batch_top``), then single removals: removing poses only shrinks M,
    so every removal score log det(I - B_k M^-1 B_k^T) can only decrease; a score computed
    earlier bounds the current one from above, and only the poses whose bound could still be
    the best are recomputed (``_lazy_best``). The choices are those of recomputing every
    score (``least_useful``)."""
    blocks = criterion.blocks
    design = criterion.design
    left = np.arange(design.n_candidates)
    information = design.information(left)
    while len(left) > m:
        count = removal_count(len(left), m, removal_fraction)
        if count == 1:  # from here on one by one (removal_count never grows again)
            return [int(k) for k in left[_single_removals(blocks[left], design, left, m)]]
        covariance = _inverse(information)
        top = None if covariance is None else _batch_top(blocks[left], covariance, count)
        if top is None:
            break
        information = information - design.information(left[top])
        left = np.delete(left, top)
    return [int(k) for k in left]


def _inverse(information: np.ndarray) -> np.ndarray | None:
    """M^-1 through the Cholesky factor, None if M is not positive definite."""
    try:
        cholesky = np.linalg.cholesky(information)
    except np.linalg.LinAlgError:
        return None
    inverse = np.linalg.inv(cholesky)
    return inverse.T @ inverse


def _single_removals(blocks: np.ndarray, design: DesignBlocks, rows: np.ndarray,
                     m: int) -> np.ndarray:
    """Positions (into ``rows``, whose blocks are ``blocks``) of the poses left after removing
    the least useful one at a time until m are left or the set is singular. The arrays keep
    every pose (a removed one has bound -inf and counts as current), so a removal costs no
    copying; M^-1 follows by Woodbury, from scratch every ``_REFRESH`` removals."""
    n, r, _ = blocks.shape
    identity = np.eye(r)
    alive = np.ones(n, dtype=bool)
    bounds = np.full(n, np.inf)  # upper bounds on the removal scores (-inf: removed)
    current = np.zeros(n, dtype=bool)  # bounds that are the current scores
    left_count, downdates = n, _REFRESH
    covariance = np.empty((0, 0))
    while left_count > m:
        if downdates >= _REFRESH:
            inverse = _inverse(design.information(rows[alive]))
            if inverse is None:
                break
            covariance, downdates = inverse, 0
            kept = np.flatnonzero(alive)
            bounds[kept] = _removal_logdets(blocks[kept], covariance, identity)
            current[:] = True
        best = _lazy_best(blocks, covariance, bounds, current, identity)
        if not np.isfinite(bounds[best]):
            break
        # M^-1 of the set without pose j, by Woodbury
        b_j = blocks[best]
        g_j = b_j @ covariance
        covariance += g_j.T @ np.linalg.solve(identity - g_j @ b_j.T, g_j)
        downdates += 1
        alive[best] = False
        bounds[best] = -np.inf
        np.logical_not(alive, out=current)  # the removed are current, the others stale
        left_count -= 1
    return np.flatnonzero(alive)


def _removal_logdets(b: np.ndarray, covariance: np.ndarray,
                     identity: np.ndarray) -> np.ndarray:
    """log det(I - B_k M^-1 B_k^T) for the blocks ``b`` (-inf where not positive);
    ``identity``: I (r x r), built once by the caller."""
    n, r, p = b.shape
    g = (b.reshape(-1, p) @ covariance).reshape(n, r, p)
    return small_logdets(identity - np.matmul(g, b.transpose(0, 2, 1)), removal=True)


def _batch_top(b: np.ndarray, covariance: np.ndarray, count: int) -> np.ndarray | None:
    """Positions of the ``count`` largest removal scores log det(I - D_k) of the blocks ``b``
    (the first positions on ties; in no particular order), or None if one of them is -inf.

    With t_k = trace(D_k) and the eigenvalues of D_k in [0, 1), the score lies in
    [log(1 - t_k), r log(1 - t_k / r)] (all of t_k in one eigenvalue, or spread evenly); a pose
    whose upper end is below the count-th largest lower end cannot be among them, one whose
    lower end is above the (count + 1)-th largest upper end must be, and only the poses in
    between get a determinant."""
    n, r, p = b.shape
    y = (b.reshape(-1, p) @ np.linalg.cholesky(covariance)).reshape(n, r, p)  # D_k = Y_k Y_k^T
    trace = np.einsum("nrp,nrp->n", y, y)
    with np.errstate(divide="ignore", invalid="ignore"):
        lower = np.where(trace < 1.0, np.log1p(-trace), -np.inf)
        upper = np.where(trace < r, r * np.log1p(-trace / r), -np.inf)
    if count >= n:
        return np.arange(n)
    lowest_kept = np.partition(lower, n - count)[n - count]  # count-th largest lower end
    next_upper = np.partition(upper, n - count - 1)[n - count - 1]  # (count + 1)-th largest
    sure = np.flatnonzero(lower > next_upper)
    open_ = np.flatnonzero((upper >= lowest_kept) & ~(lower > next_upper))
    scores = small_logdets(np.eye(r) - np.matmul(y[open_], y[open_].transpose(0, 2, 1)),
                           removal=True)
    best = np.argsort(-scores, kind="stable")[:count - len(sure)]
    if len(sure) + len(best) != count or not np.all(np.isfinite(scores[best])):
        return None
    chosen = np.concatenate([sure, open_[best]])
    return np.sort(chosen)


def _lazy_best(blocks: np.ndarray, covariance: np.ndarray, bounds: np.ndarray,
               current: np.ndarray, identity: np.ndarray, batch: int = 32) -> int:
    """Candidate with the largest removal score (the first on ties), recomputing only the
    poses whose upper bound could beat it; ``bounds`` and ``current`` (over all candidates,
    removed ones -inf and current) are updated in place. The first largest bound is the
    answer once it is a current score: every other score is at most its bound, and the
    bounds before it are smaller."""
    batch = min(batch, len(bounds))
    while True:
        best = int(np.argmax(bounds))
        if current[best]:
            return best
        # the stale among the largest bounds (the best among them), recomputed together
        top = np.argpartition(bounds, -batch)[-batch:]
        stale = top[~current[top]]
        bounds[stale] = _removal_logdets(blocks[stale], covariance, identity)
        current[stale] = True
