"""The Monte Carlo part of a simulation (Sec. 5.3): identify a set of the measured candidates,
validate on the true poses of the others, and compare with what the Cramer-Rao covariance
(J^T W J)^-1 at the reference parameters predicts. Each set (and each design bound) is a task
of :mod:`calibkit.simulation.parallel`, so the sets can run in several processes.

Random set k draws its rows from its own seed, derived from the run's seed and k alone
(:func:`random_set_rows`): the sets do not depend on how many there are, on the order they
run in or on the number of processes.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from calibkit.errors import RankDeficient
from calibkit.identification.accuracy import rms_report
from calibkit.identification.identify import IdentificationResult, IdentifyOptions, identify
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import KinematicChain
from calibkit.model.equivalent_charts import nearest_equivalent
from calibkit.selection.bound import d_optimal_bound, i_optimal_bound, set_logdet, set_value
from calibkit.selection.design import DesignBlocks
from calibkit.units import MRAD_PER_RAD, m_to_mm

# Streams of the run's seed (np.random.SeedSequence spawn keys): what each random step draws.
STREAM_DEVIATIONS, STREAM_CANDIDATES, STREAM_NOISE, STREAM_RANDOM_SETS = 0, 1, 2, 3


def seeded_stream(seed: int, *key: int) -> np.random.Generator:
    """The generator of stream ``key`` of the run's ``seed``: the same as
    ``np.random.default_rng(seed).spawn(...)[key[0]]`` (and its children for longer keys)."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


def random_set_rows(seed: int, set_index: int, n_candidates: int, count: int) -> list[int]:
    """Rows (sorted, 0-based) of random set ``set_index``: ``count`` of ``n_candidates``
    without replacement, from its own seed (stream 3, child ``set_index``)."""
    rng = seeded_stream(seed, STREAM_RANDOM_SETS, set_index)
    return sorted(int(r) for r in rng.choice(n_candidates, count, replace=False))


@dataclass(frozen=True, eq=False)
class SetOutcome:
    """One identified set: rows used, estimate, its errors and its Cramer-Rao bound."""

    rows: list[int]
    result: IdentificationResult
    absolute_error: np.ndarray  # |estimate - reference| per identified parameter (m, rad)
    cramer_rao_std: np.ndarray  # per identified parameter (m, rad)
    rms_after: dict[str, float]
    rms_predicted: dict[str, float]  # what the Cramer-Rao covariance predicts for rms_after


@dataclass(frozen=True, eq=False)
class MonteCarloContext:
    """What every task needs (sent once to each worker process).

    :attr:`measured_jacobian` is the weighted Jacobian of the measured candidates and
    :attr:`exact_jacobian` the unweighted one of their true poses, both at the reference
    parameters, rows pose after pose: a set's Cramer-Rao covariance and its predicted
    validation RMS are row subsets of them. Each process computes them once, on first use
    (they are not sent: computing them costs less than sending them).
    """

    chain: KinematicChain
    space: ParameterSpace
    measured: MeasurementSet
    exact: MeasurementSet
    options: IdentifyOptions
    start: np.ndarray  # nominal chain parameters and marker offsets (m, rad)
    reference: np.ndarray  # the model's best fit to the true poses of all candidates
    # that fit's space: its compliances' torques those of its own geometry and placed gravity
    # (the Cramer-Rao Jacobians'; None: ``space``'s, the URDF's geometry, whose tilt-borne
    # torque of joint 1 had put c1's bound 3.5 times too high: review r226e M1)
    reference_space: ParameterSpace | None = None

    @cached_property
    def measured_jacobian(self) -> np.ndarray:
        """Weighted Jacobian of the measured candidates at the reference parameters, rows pose after
        pose."""
        return CalibrationProblem(self._at_reference, self.measured).weighted(
            self.reference, jacobian=True)[1]

    @cached_property
    def exact_jacobian(self) -> np.ndarray:
        """Unweighted Jacobian of the candidates' true poses at the reference parameters, rows pose
        after pose."""
        return CalibrationProblem(self._at_reference, self.exact).residuals(
            self.reference, jacobian=True)[1]

    @property
    def _at_reference(self) -> ParameterSpace:
        return self.space if self.reference_space is None else self.reference_space

    def __getstate__(self) -> dict:
        return {k: v for k, v in self.__dict__.items()
                if k not in ("measured_jacobian", "exact_jacobian")}

    def rows_of(self, poses) -> np.ndarray:
        """Jacobian row indices of ``poses``."""
        per_pose = self.measured.rows_per_pose
        return (np.asarray(poses, dtype=int)[:, None] * per_pose
                + np.arange(per_pose)[None, :]).ravel()


def predicted_rms(context: MonteCarloContext, validation: np.ndarray, free: list[int],
                  covariance: np.ndarray) -> dict[str, float]:
    """RMS per pose component (mm, mrad) that parameter errors of ``covariance`` cause on the
    true poses of ``validation``: sqrt(mean_i diag(J_i C J_i^T)); positions pooled over the
    markers, as ``rms_report`` does."""
    j = context.exact_jacobian[context.rows_of(validation)][:, free]
    variance = np.einsum("ip,ip->i", j @ covariance, j)  # one GEMM, not einsum's triple loop
    if context.exact.kind is MeasurementKind.POSE:
        per_component = variance.reshape(len(validation), 6).mean(axis=0)
        position, orientation = per_component[:3], per_component[3:]
    else:
        position = variance.reshape(len(validation), -1, 3).mean(axis=(0, 1))
        orientation = None
    out = {f"p{axis}_mm": float(m_to_mm(np.sqrt(v))) for axis, v in zip("xyz", position)}
    if orientation is not None:
        out.update({f"o{axis}_mrad": float(np.sqrt(v) * MRAD_PER_RAD)
                    for axis, v in zip("xyz", orientation)})
    return out


def evaluate_set(context: MonteCarloContext, rows: list[int]) -> SetOutcome:
    """Identify from the measured ``rows``; errors against the reference, validation on the
    true poses of the other candidates, Cramer-Rao bound of the set."""
    try:
        result = identify(context.chain, context.measured.subset(rows), context.options,
                          initial=context.start, gravity=context.space.gravity)
    except RankDeficient as error:  # its advice (poses to add, `fixed`) is identify's
        still = f" (joints {', '.join(map(str, error.joints))} barely move in it)" \
            if error.joints else ""
        raise RankDeficient(
            f"rank-deficient design: {', '.join(error.parameters)} cannot be identified from "
            f"a set of {len(rows)} of the candidates{still}; raise `select` (poses per set) or "
            "`candidates`, or choose another `model`", error.parameters, error.joints) from None
    free = list(result.free)
    validation = np.setdiff1d(np.arange(len(context.exact)), rows)
    j = context.measured_jacobian[context.rows_of(rows)][:, free]
    covariance = np.linalg.inv(j.T @ j)
    return SetOutcome(
        rows=list(rows), result=result,
        # in the chart nearest the reference: a theta 2 pi, or a coaxial joint's half turn,
        # away is the same robot (model.equivalent_charts)
        absolute_error=np.abs(nearest_equivalent(context.space.table, result.estimate,
                                                  context.reference, free)
                              - context.reference)[free],
        cramer_rao_std=np.sqrt(np.diag(covariance)),
        rms_after=rms_report(CalibrationProblem(context.space, context.exact.subset(validation)),
                             result.estimate),
        rms_predicted=predicted_rms(context, validation, free, covariance))


@dataclass(frozen=True)
class SetTask:
    """Identify and validate one set of rows."""

    rows: tuple[int, ...]

    def __call__(self, context: MonteCarloContext) -> SetOutcome:
        """The outcome of the set :attr:`rows` (:func:`evaluate_set`)."""
        return evaluate_set(context, list(self.rows))


@dataclass(frozen=True, eq=False)
class DesignBoundTask:
    """Predicted RMS over all candidates (quadratic mean over ``components``, in the unit of
    ``sigma`` times ``scale``) of the selected ``rows``, and the certified lower bound for any
    set of as many candidates (``selection.bound``), for the candidates' ``design``."""

    design: DesignBlocks
    rows: tuple[int, ...]
    components: tuple[int, ...]
    sigma: float
    scale: float

    def __call__(self, context: MonteCarloContext) -> dict[str, float]:
        """``selected``: the predicted RMS of :attr:`rows`; ``lower_bound``: the certified lower
        bound for any set of as many candidates; both in the unit of ``sigma`` times ``scale``."""
        bound = i_optimal_bound(self.design, len(self.rows), self.components)
        factor = self.sigma * self.scale
        return {"selected": bound.rms(set_value(self.design, list(self.rows),
                                                self.components)) * factor,
                "lower_bound": bound.rms(bound.lower_bound) * factor}


@dataclass(frozen=True, eq=False)
class DOptimalBoundTask:
    """O1 of the selected ``rows`` beside the certified upper bound on O1 for any set of as
    many candidates (the continuous D-optimal design, Kiefer-Wolfowitz)."""

    design: DesignBlocks
    rows: tuple[int, ...]

    def __call__(self, context: MonteCarloContext) -> dict[str, float | str]:
        """O1 of :attr:`rows`, the certified upper bound, their ratio and both log dets, with the
        definition as text."""
        bound = d_optimal_bound(self.design, len(self.rows))
        logdet = set_logdet(self.design, list(self.rows))
        upper = bound.upper_bound_beside(logdet)
        return {"definition": "O1 of the selected set and the certified upper bound on O1 "
                              "for any set of as many candidates (continuous D-optimal "
                              "design, Kiefer-Wolfowitz); ratio = selected / upper_bound",
                "selected": bound.o1(logdet), "upper_bound": bound.o1(upper),
                "ratio": bound.o1(logdet) / bound.o1(upper),
                "logdet_selected": logdet, "logdet_upper_bound": upper}
