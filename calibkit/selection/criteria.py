"""Set criteria for selection: the observability index of a set of poses, evaluated from
scratch (the definition) or by rank-k updates of the information matrix.

Besides the thesis's O1-O4 there is ``I`` (I-optimality, an extension): the mean over all
candidates of trace(B_i M^-1 B_i^T), i.e. the predicted variance of every pose component
after identification, in units of its measurement variance, averaged over the candidate
poses. It is what the validation RMS of chapter 5 measures, before any noise is drawn; lower
is better. Trials use M'^-1 = M^-1 - s M^-1 B^T (I + s B M^-1 B^T)^-1 B M^-1 (s = +-1):
trace(M'^-1 A) = trace(M^-1 A) - s trace((I + s K)^-1 Q), K = B C B^T, Q = B C A C B^T.

For O1 the evaluator works on log det(M) (O1 = det(M)^(1/2p) / sqrt(p), monotone in it) and
uses the matrix determinant lemma: det(M + B^T B) = det(M) det(I + B M^-1 B^T), with B a 6x p
(or 3K x p) pose block, so a trial costs a small determinant instead of an SVD. O2-O4 use the
eigenvalues of M +- B^T B.

Single swaps (pose k out, candidate i in) reuse one product G = B M^-1 of all candidates per
set: with S_k = I - B_k M^-1 B_k^T, Woodbury gives
B_i (M - B_k^T B_k)^-1 B_i^T = D_i + E_ik S_k^-1 E_ik^T, D_i = G_i B_i^T, E_ik = G_i B_k^T,
so trying every candidate in place of pose k costs N small r x r products, not a GEMM.

The best pair (``best_swap``, for the Fedorov exchange) does the same for every pose k of the
set at once: with F_ik = G_i B_k^T L_k (L_k L_k^T = S_k^-1), det(I + D_i + F_ik F_ik^T) is at
most det(I + D_i) exp(||F_ik||_F^2), and ||F_ik||_F^2 = <B_i^T B_i, H_k H_k^T>
(H_k = M^-1 B_k^T L_k) for all pairs is one GEMM of the candidates' packed Gram matrices with
the m packed H_k H_k^T; only the few pairs whose bound beats the best swap get a
determinant."""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from calibkit.observability import observability_indices
from calibkit.selection.design import DesignBlocks


def _updatable(s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For the matrices S_k = I - B_k M^-1 B_k^T (m, r, r): whether each is positive definite
    well enough for the rank-r update (its log det at least -20; positive definite, not only
    of positive determinant: :func:`small_logdets` of a removal) and its log det (-inf where
    not). Symmetrised first: rounding leaves S_k a little asymmetric."""
    logdet = small_logdets(0.5 * (s + s.transpose(0, 2, 1)), removal=True)
    return logdet >= -20.0, logdet


class Index(StrEnum):
    """The selection criteria: the thesis's observability indices O1-O4 (larger is better)
    and I-optimality (the mean predicted variance; smaller is better)."""

    O1 = "O1"
    O2 = "O2"
    O3 = "O3"
    O4 = "O4"
    I = "I"  # noqa: E741 (the criterion's name in the literature)


INDICES = tuple(m.value for m in Index)


def task_information(design: DesignBlocks) -> np.ndarray:
    """A = mean_i B_i^T B_i over all candidates, so that I = trace(M^-1 A)."""
    return design.information(range(design.n_candidates)) / design.n_candidates


def index_of_set(design: DesignBlocks, rows, index: str) -> float:
    """The index of the set ``rows``, straight from the definition: the SVD of the stacked J
    for O1-O4 (0 if rank deficient), trace((J^T J)^-1 A) for I (inf if rank deficient)."""
    stacked = design.stacked(rows)
    s = np.linalg.svd(stacked, compute_uv=False)
    deficient = len(s) < design.n_parameters or s[-1] <= s[0] * 1e-12
    if index == "I":
        if deficient:
            return np.inf
        return float(np.trace(np.linalg.solve(stacked.T @ stacked, task_information(design))))
    if len(s) < design.n_parameters:
        return 0.0
    return observability_indices(s)[index]


def small_logdets(matrices: np.ndarray, removal: bool = False) -> np.ndarray:
    """log det of each of a stack (n, r, r) of symmetric matrices, -inf where one is not
    positive definite. Large stacks go through a Cholesky factorisation written over the
    stack (each entry a contiguous vector of n), which beats n small LAPACK calls.
    ``removal``: the matrices are I - B M^-1 B^T (a pose removed), whose eigenvalues lie in
    [0, 1] but for rounding, so one that leaves M singular can come out with two negative
    eigenvalues and a positive determinant: small stacks are checked by a Cholesky
    factorisation (and, where it fails, each by its eigenvalues). I + X (a pose added) is
    positive definite by construction."""
    n, r, _ = matrices.shape
    if n < 256:
        sign, logdet = np.linalg.slogdet(matrices)
        positive = sign > 0
        if removal:
            try:
                np.linalg.cholesky(matrices[positive])
            except np.linalg.LinAlgError:  # some are not positive definite: which (rarely)
                positive[positive] = np.linalg.eigvalsh(matrices[positive]).min(axis=1) > 0.0
        return np.where(positive, logdet, -np.inf)
    a = matrices.transpose(1, 2, 0).copy()  # (r, r, n)
    out = np.zeros(n)
    bad = np.zeros(n, dtype=bool)
    for j in range(r):
        pivot = a[j, j]
        bad |= ~(pivot > 0)
        pivot = np.where(bad, 1.0, pivot)
        out += np.log(pivot)
        column = a[j + 1:, j] / np.sqrt(pivot)
        for i in range(j + 1, r):
            a[i, j + 1:i + 1] -= column[i - j - 1] * column[:i - j]
    out[bad] = -np.inf
    return out


def _index_from_eigenvalues(eigenvalues: np.ndarray, index: str) -> np.ndarray:
    """Index per row of eigenvalues of M (ascending), vectorized."""
    lam = np.clip(eigenvalues, 0.0, None)
    s_min, s_max = np.sqrt(lam[..., 0]), np.sqrt(lam[..., -1])
    if index == "O2":
        return s_min / s_max
    if index == "O3":
        return s_min
    if index == "O4":
        return s_min ** 2 / s_max
    p = lam.shape[-1]
    with np.errstate(divide="ignore"):
        return np.exp(0.5 * np.mean(np.log(lam), axis=-1)) / np.sqrt(p)


class Criterion:
    """Trial evaluations for one index on one design. ``score`` is log det(M) for O1, -I for
    I and the index itself otherwise; larger is better."""

    def __init__(self, design: DesignBlocks, index: str) -> None:
        if index not in INDICES:
            raise ValueError(f"index must be one of {INDICES}, got {index}")
        self.design, self.index = design, index
        self.blocks = design.blocks
        self.flat_blocks = design.blocks.reshape(-1, design.n_parameters)
        self.grams = None if index == "O1" else np.einsum("nri,nrj->nij", self.blocks,
                                                          self.blocks)
        self.task = task_information(design) if index == "I" else None
        self._packed_grams: np.ndarray | None = None  # for best_swap, computed when needed

    def score(self, information: np.ndarray) -> float:
        """Score of the information matrix (larger is better): log det for O1 (-inf unless positive
        definite), -I for I, the index itself otherwise."""
        if self.index == "O1":
            sign, logdet = np.linalg.slogdet(information)
            return float(logdet) if sign > 0 else -np.inf
        if self.index == "I":
            return float(self._task_scores(information[None])[0])
        return float(_index_from_eigenvalues(np.linalg.eigvalsh(information), self.index))

    def to_index(self, score: float, information: np.ndarray) -> float:
        """The index (O1-O4 or I) that ``score`` stands for; O1 is 0 for a singular set."""
        if self.index == "O1":
            p = self.design.n_parameters
            return float(np.exp(score / (2 * p)) / np.sqrt(p)) if np.isfinite(score) else 0.0
        if self.index == "I":
            return -score
        return score

    def _task_scores(self, informations: np.ndarray) -> np.ndarray:
        """-trace(M^-1 A) for a stack of information matrices, -inf where M is singular."""
        if self.task is None:
            raise ValueError(f"the {self.index} criterion has no task information")
        eigenvalues, vectors = np.linalg.eigh(informations)
        singular = eigenvalues[:, 0] <= eigenvalues[:, -1] * 1e-12
        inverse = np.einsum("nik,nk,njk->nij", vectors,
                            1.0 / np.where(singular[:, None], 1.0, eigenvalues), vectors)
        return np.where(singular, -np.inf, -np.einsum("nij,ji->n", inverse, self.task))

    def gram(self, row: int) -> np.ndarray:
        """B^T B of the pose block of candidate ``row`` (p x p)."""
        b = self.blocks[row]
        return b.T @ b

    def trial_scores(self, information: np.ndarray, current: list[int], rows: np.ndarray,
                     sign: float, base_score: float) -> np.ndarray:
        """Scores of M + sign * B_i^T B_i for every i in ``rows`` (M: information of the
        set ``current``)."""
        rows = np.asarray(rows, dtype=int)
        if self.index == "O1":
            try:
                cholesky = np.linalg.cholesky(np.linalg.inv(information))
            except np.linalg.LinAlgError:
                return self._trial_eigen(information, rows, sign)
            n, r, p = self.blocks.shape
            if len(rows) > n // 4:  # one GEMM over all blocks beats gathering the rows
                b = (self.flat_blocks @ cholesky).reshape(n, r, p)[rows]
            else:
                b = self.blocks[rows] @ cholesky
            small = np.matmul(b, b.transpose(0, 2, 1))  # B M^-1 B^T
            small *= sign
            small += np.eye(r)
            return base_score + small_logdets(small, removal=sign < 0)
        if self.index == "I":
            return self._trial_task(information, rows, sign, base_score)
        return self._trial_eigen(information, rows, sign)

    def _trial_task(self, information, rows, sign, base_score):
        """-I of M + sign B_i^T B_i for every i in ``rows`` (see the module docstring)."""
        if not np.isfinite(base_score):
            grams = self.grams[rows]
            return self._task_scores(information[None] + sign * grams)
        n, r, p = self.blocks.shape
        covariance = np.linalg.inv(information)
        b = self.blocks[rows].reshape(-1, p)
        g = (b @ covariance).reshape(len(rows), r, p)  # B C
        h = (b @ (covariance @ self.task @ covariance)).reshape(len(rows), r, p)  # B C A C
        blocks = self.blocks[rows].transpose(0, 2, 1)
        small = sign * np.matmul(g, blocks) + np.eye(r)  # I + s B C B^T
        q = np.matmul(h, blocks)
        definite = np.linalg.eigvalsh(small)[:, 0] > 1e-12
        small[~definite] = np.eye(r)
        change = np.einsum("nii->n", np.linalg.solve(small, q))
        return np.where(definite, base_score + sign * change, -np.inf)

    def swap_products(self, information: np.ndarray):
        """G = B_i M^-1 for every candidate and D_i = G_i B_i^T (O1 only), or None when M is
        not positive definite (then swaps fall back to ``trial_scores``)."""
        if self.index != "O1":
            return None
        try:
            cholesky = np.linalg.cholesky(information)
        except np.linalg.LinAlgError:
            return None
        n, r, p = self.blocks.shape
        inverse = np.linalg.inv(cholesky)
        inverse = inverse.T @ inverse
        g = (self.flat_blocks @ inverse).reshape(n, r, p)
        d = np.matmul(g, self.blocks.transpose(0, 2, 1))
        return g, d

    def swap_scores(self, products, base_score: float, row: int, rows: np.ndarray,
                    needed: float) -> np.ndarray | None:
        """log det of M - B_k^T B_k + B_i^T B_i (k = ``row`` in the set, i in ``rows``), from
        ``swap_products(M)`` and base_score = log det M, for the candidates that can reach
        ``needed``; the others get -inf (Hadamard: det(I + X) <= prod(1 + X_jj) rules them
        out without a determinant). None if M - B_k^T B_k is too badly conditioned for the
        update (the caller then recomputes)."""
        g, d = products
        n, r, p = self.blocks.shape
        b_k = self.blocks[row]
        s_k = np.eye(r) - g[row] @ b_k.T
        usable, logdet = _updatable(s_k[None])
        if not usable[0]:
            return None
        logdet_s = float(logdet[0])
        # E_ik S_k^-1 E_ik^T = F_i F_i^T with F_i = G_i B_k^T L, L L^T = S_k^-1
        factor = np.linalg.cholesky(np.linalg.inv(s_k))
        rows = np.asarray(rows, dtype=int)
        f = (g.reshape(-1, p) @ (b_k.T @ factor)).reshape(n, r, r)[rows]
        diagonal = np.einsum("nii->ni", d[rows]) + np.einsum("nij,nij->ni", f, f)
        scores = np.full(len(rows), -np.inf)
        base = base_score + logdet_s
        bound = base + np.sum(np.log1p(diagonal), axis=1)
        hopeful = np.flatnonzero(bound > needed)
        if not len(hopeful):
            return scores
        small = d[rows[hopeful]] + np.matmul(f[hopeful], f[hopeful].transpose(0, 2, 1))
        small += np.eye(r)
        scores[hopeful] = base + small_logdets(small)
        return scores

    def best_swap(self, products, information: np.ndarray, base_score: float,
                  set_rows: np.ndarray, rows: np.ndarray,
                  needed: float) -> tuple[float, int, int] | None:
        """The best single swap (O1): over every pose k of the set ``set_rows`` (information
        ``information``, log det ``base_score``, ``products = swap_products(information)``) and
        every candidate i of ``rows``, the largest log det(M - B_k^T B_k + B_i^T B_i), as
        (score, position of k in ``set_rows``, position of i in ``rows``); None if no pair
        exceeds ``needed``. Ties go to the smallest i, then the smallest k.

        With F_ik = G_i B_k^T L_k (L_k L_k^T = S_k^-1), the pair's score is
        log det(M - B_k^T B_k) + log det(I + D_i + F_ik F_ik^T), at most
        log det(M - B_k^T B_k) + log det(I + D_i) + ||F_ik||_F^2 (I + D_i >= I), and
        ||F_ik||_F^2 = <B_i^T B_i, H_k H_k^T> with H_k = M^-1 B_k^T L_k: one GEMM of the
        candidates' packed Gram matrices with the m packed H_k H_k^T bounds every pair; only
        the pairs whose bound beats ``needed`` get their determinant. A pose whose removal
        leaves M - B_k^T B_k too badly conditioned for the update is scored by eigenvalues."""
        g, d = products
        n, r, p = self.blocks.shape
        set_rows, rows = np.asarray(set_rows, dtype=int), np.asarray(rows, dtype=int)
        s = np.eye(r) - d[set_rows]  # S_k
        updatable, logdet_s = _updatable(s)
        usable = np.flatnonzero(updatable)
        best: tuple[float, int, int] | None = None
        for k in np.setdiff1d(np.arange(len(set_rows)), usable):  # ill-conditioned removals
            scores = self._trial_eigen(information - self.gram(set_rows[k]), rows, +1.0)
            i = int(np.argmax(scores))
            if scores[i] > needed and (best is None or scores[i] > best[0]):
                best, needed = (float(scores[i]), int(k), i), float(scores[i])
        if not len(usable):
            return best
        factors = np.linalg.cholesky(np.linalg.inv(s[usable]))  # L_k, (u, r, r)
        columns = np.matmul(self.blocks[set_rows[usable]].transpose(0, 2, 1), factors)
        h = np.matmul(g[set_rows[usable]].transpose(0, 2, 1), factors)  # H_k, (u, p, r)
        base = base_score + logdet_s[usable]  # log det(M - B_k^T B_k), per k
        add = small_logdets(np.eye(r) + d[rows])  # log det(I + D_i)
        frobenius = self._packed_inner(rows, np.matmul(h, h.transpose(0, 2, 1)))
        bound = base[None, :] + add[:, None] + frobenius * (1 + 1e-9) + 1e-9
        hopeful_i, hopeful_k = np.nonzero(bound > needed)
        if not len(hopeful_i):
            return best
        pair_f = np.matmul(g[rows[hopeful_i]], columns[hopeful_k])  # F_ik, (h, r, r)
        small = d[rows[hopeful_i]] + np.matmul(pair_f, pair_f.transpose(0, 2, 1))
        small += np.eye(r)
        scores = base[hopeful_k] + small_logdets(small)
        j = int(np.argmax(scores))
        if scores[j] > needed:
            best = (float(scores[j]), int(usable[hopeful_k[j]]), int(hopeful_i[j]))
        return best

    def _packed_inner(self, rows: np.ndarray, matrices: np.ndarray) -> np.ndarray:
        """<B_i^T B_i, X_k> for the candidates ``rows`` and the symmetric ``matrices`` X_k,
        (len(rows), len(matrices)): the upper triangles, off-diagonal entries doubled, in one
        GEMM. The candidates' packed Gram matrices are kept when they fit in 160 MB."""
        n, r, p = self.blocks.shape
        upper = np.triu_indices(p)
        weights = np.where(upper[0] == upper[1], 1.0, 2.0)
        packed = matrices[:, upper[0], upper[1]] * weights  # (u, p (p + 1) / 2)
        if self._packed_grams is None and n * len(weights) <= 20_000_000:
            self._packed_grams = self._grams_packed(np.arange(n))
        if self._packed_grams is not None:
            return (packed @ self._packed_grams).T[rows]
        out = np.empty((len(rows), len(matrices)))
        step = max(1, 20_000_000 // len(weights))
        for start in range(0, len(rows), step):
            out[start:start + step] = (packed @ self._grams_packed(rows[start:start + step])).T
        return out

    def _grams_packed(self, rows: np.ndarray) -> np.ndarray:
        """Upper triangles of B_i^T B_i for the candidates ``rows``, one row of the result
        per entry (the order of ``np.triu_indices``), one column per candidate."""
        columns = np.ascontiguousarray(self.blocks[rows].transpose(2, 0, 1))  # (p, n, r)
        p = columns.shape[0]
        out = np.empty((p * (p + 1) // 2, len(rows)))
        start = 0
        for a in range(p):
            out[start:start + p - a] = np.einsum("nj,bnj->bn", columns[a], columns[a:])
            start += p - a
        return out

    def _trial_eigen(self, information, rows, sign):
        grams = self.grams if self.grams is not None else np.einsum(
            "nri,nrj->nij", self.blocks[rows], self.blocks[rows])
        trial = information[None] + sign * (grams[rows] if self.grams is not None else grams)
        eigenvalues = np.linalg.eigvalsh(trial)
        if self.index == "O1":
            with np.errstate(divide="ignore", invalid="ignore"):
                return np.where(eigenvalues[:, 0] > 0,
                                np.sum(np.log(np.clip(eigenvalues, 1e-300, None)), axis=1),
                                -np.inf)
        return _index_from_eigenvalues(eigenvalues, self.index)


class NaiveCriterion(Criterion):
    """Reference evaluator: every trial recomputes the index with an SVD of the stacked
    Jacobian of the trial set (what the rank-k updates avoid); same choices, slower."""

    def score(self, information: np.ndarray) -> float:
        """Not available (NotImplementedError): this criterion scores sets of rows, see
        :meth:`score_rows`."""
        raise NotImplementedError("the naive criterion scores sets, not matrices")

    def score_rows(self, rows) -> float:
        """Score of the set ``rows`` from the definition (SVD of the stacked Jacobian), on the scale
        of :meth:`Criterion.score`."""
        value = index_of_set(self.design, rows, self.index)
        if self.index == "I":
            return -value
        if self.index == "O1":
            p = self.design.n_parameters
            return 2 * p * float(np.log(value * np.sqrt(p))) if value > 0 else -np.inf
        return value

    def trial_scores(self, information, current, rows, sign, base_score):
        """Scores of ``current`` with each of ``rows`` added (``sign`` > 0) or removed, each from
        the definition; ``information`` and ``base_score`` are not used."""
        scores = []
        for row in np.asarray(rows, dtype=int):
            trial = [*current, int(row)] if sign > 0 else [r for r in current if r != row]
            scores.append(self.score_rows(trial))
        return np.array(scores)
