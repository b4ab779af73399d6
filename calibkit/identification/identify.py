"""Identification from start to uncertainty: model candidates, identifiability on the model
and on the design, the solver, covariance, observability and suspected outliers."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from calibkit.errors import InputError, NumericalError
from calibkit.identification.identifiability import (
    Identifiability,
    classify_columns,
    structural_identifiability,
)
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import SolverSettings, solve, unit_scale
from calibkit.measurements import MeasurementSet
from calibkit.model.chain import KinematicChain
from calibkit.observability import observability_indices

VARIANCE_FACTORS = ("auto", "a-priori", "a-posteriori")


@dataclass(frozen=True)
class IdentifyOptions:
    """``fixed``: names kept at their start value; ``start``: name -> value (m, rad) replacing
    the nominal; ``outlier_threshold``: in standard deviations of the weighted residual."""

    model: str = "thesis"
    solver: SolverSettings = field(default_factory=SolverSettings)
    fixed: tuple[str, ...] = ()
    start: tuple[tuple[str, float], ...] = ()
    variance_factor: str = "auto"
    outlier_threshold: float = 4.0
    identify_base: bool = False

    def __post_init__(self) -> None:
        if self.variance_factor not in VARIANCE_FACTORS:
            raise InputError(f"--variance-factor must be one of {', '.join(VARIANCE_FACTORS)}")


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Everything an identification produced; values in m and rad, covariance over ``free``."""

    space: ParameterSpace
    model: str
    structural: Identifiability
    free: tuple[int, ...]
    start: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    variance_factor: float
    converged: bool
    iterations: int
    ssq_history: list[float]
    message: str
    condition_number: float
    observability: dict[str, float]
    outliers: list[dict]
    seconds: float

    @property
    def std_error(self) -> np.ndarray:
        """Standard error per parameter of the table (NaN for parameters not identified)."""
        out = np.full(len(self.space.table), np.nan)
        out[list(self.free)] = np.sqrt(np.diag(self.covariance))
        return out

    def status(self) -> list[str]:
        """Per parameter: I identified, N not identifiable, - not in the model (or fixed)."""
        free = set(self.free)
        return ["I" if i in free else ("N" if i in self.structural.not_identifiable else "-")
                for i in range(len(self.space.table))]

    def correlations(self) -> np.ndarray:
        s = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(s, s)


def identify(chain: KinematicChain, measurements: MeasurementSet,
             options: IdentifyOptions = IdentifyOptions(),
             initial: np.ndarray | None = None) -> IdentificationResult:
    """Identify ``options.model``'s parameters from ``measurements``.

    ``initial`` (full parameter vector) replaces the nominal start where given.
    Raises :class:`NumericalError` for too few poses or a rank-deficient design.
    """
    began = time.perf_counter()
    space = ParameterSpace.build(chain, measurements.marker_ids
                                 if measurements.kind.value == "position" else ())
    start = space.table.nominal().copy() if initial is None else np.array(initial, dtype=float)
    for name, value in options.start:
        start[space.table.index(name)] = value
    fixed = {space.table.index(name) for name in options.fixed}
    problem = CalibrationProblem(space, measurements)
    candidates = [i for i in candidate_parameters(space, options.model, measurements.kind,
                                                  options.identify_base) if i not in fixed]
    structural = structural_identifiability(space, measurements.kind, start, candidates)
    free = list(structural.identifiable)
    rows = problem.n_rows
    if rows < len(free):
        needed = -(-len(free) // measurements.rows_per_pose)
        raise NumericalError(
            f"{len(measurements)} poses give {rows} equations for {len(free)} identifiable "
            f"parameters; at least {needed} poses are needed (or --fix some parameters)")
    _, jacobian = problem.weighted(start, jacobian=True)
    design = classify_columns(jacobian * 1e-3, free)
    if design.not_identifiable or design.no_effect:
        names = [space.table[i].name for i in (*design.not_identifiable, *design.no_effect)]
        raise NumericalError(
            f"rank-deficient design: {', '.join(names)} cannot be identified from these "
            f"{len(measurements)} poses; add poses that move those joints, or --fix them")
    outcome = solve(problem, start, free, options.solver)
    r, jacobian = problem.weighted(outcome.values, jacobian=True)
    j_free = jacobian[:, free]
    dof = rows - len(free)
    ssq = float(r @ r)
    use_posterior = options.variance_factor == "a-posteriori" or (
        options.variance_factor == "auto" and not measurements.sigmas_from_file)
    factor = ssq / dof if (use_posterior and dof > 0) else 1.0
    scaled = j_free * unit_scale(problem, free)
    singular = np.linalg.svd(scaled, compute_uv=False)
    try:
        covariance = np.linalg.inv(j_free.T @ j_free) * factor
    except np.linalg.LinAlgError:
        raise NumericalError("the normal matrix J^T W J is singular at the solution; "
                             "--fix the parameters with the largest correlations") from None
    outliers = _outliers(problem, r, j_free, factor, options.outlier_threshold)
    return IdentificationResult(
        space=space, model=options.model, structural=structural, free=tuple(free),
        start=start, estimate=outcome.values, covariance=covariance, variance_factor=factor,
        converged=outcome.converged, iterations=outcome.iterations,
        ssq_history=outcome.ssq_history, message=outcome.message,
        condition_number=float(singular[0] / singular[-1]),
        observability=observability_indices(singular), outliers=outliers,
        seconds=time.perf_counter() - began)


def _outliers(problem: CalibrationProblem, weighted_residual: np.ndarray,
              weighted_jacobian: np.ndarray, factor: float, threshold: float) -> list[dict]:
    """Poses with a studentized residual component r_i / (sigma sqrt(1 - h_ii)) above
    ``threshold`` (h: leverage, the diagonal of the hat matrix), worst first."""
    q, _ = np.linalg.qr(weighted_jacobian)
    leverage = np.clip(np.sum(q * q, axis=1), 0.0, 1.0 - 1e-12)
    studentized = np.abs(weighted_residual) / np.sqrt(factor * (1.0 - leverage))
    worst = studentized.reshape(len(problem.measurements), -1).max(axis=1)
    flagged = sorted(np.flatnonzero(worst > threshold), key=lambda i: -worst[i])
    return [{"row": int(i), "line": int(problem.measurements.line_numbers[i]),
             "max_studentized_residual": float(worst[i])} for i in flagged]
