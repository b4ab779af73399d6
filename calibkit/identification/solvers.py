"""Least-squares solvers on the weighted residuals: the thesis's Gauss-Newton (Eq. 4.8, 4.29)
and Levenberg-Marquardt / trust-region through ``scipy.optimize.least_squares``.

The unknowns are the free parameters' deviations from the start in mm and mrad, a unit
scaling that keeps the columns of comparable size; a joint compliance moves in units of the
compliance that deflects its joint by 1 mrad (1 mm for a prismatic joint) at the RMS gravity
torque of the problem's poses (:func:`unit_scale`)."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, replace
from enum import StrEnum

import numpy as np
import scipy.linalg
import scipy.optimize

from calibkit.arguments import integer, number
from calibkit.errors import InvalidOption, NoConvergence, NumericalError, choice
from calibkit.identification.problem import CalibrationProblem
from calibkit.identification.tall_qr import (
    block_factor,
    combined_factor,
    reduced_problem,
    triangular_factor,
)
from calibkit.model.parameters import LINK_DEVIATION_TEXT


class Solver(StrEnum):
    """Levenberg-Marquardt (scipy; trust-region reflective with a robust loss) or the
    thesis's Gauss-Newton."""

    LM = "lm"
    GAUSS_NEWTON = "gauss-newton"


class Loss(StrEnum):
    """scipy.optimize.least_squares's losses: plain least squares or robust ones."""

    LINEAR = "linear"
    HUBER = "huber"
    SOFT_L1 = "soft_l1"


SOLVERS = tuple(m.value for m in Solver)
LOSSES = tuple(m.value for m in Loss)


# MINPACK counts LM's evaluations, (parameters + 1) per iteration, in a C int
MAX_ITERATIONS = 100_000
# the default iteration budgets: least squares, and a robust loss
DEFAULT_ITERATIONS = 50
ROBUST_ITERATIONS = 200
MACHINE_EPSILON = float(np.finfo(float).eps)


@dataclass(frozen=True)
class SolverSettings:
    """``ftol``: stop when the sum of squares changes by less than ftol times itself;
    ``xtol``: when the step is below xtol * (xtol + |x|) (x in mm/mrad); Appendix A.1.4.
    ``max_iterations`` 0 (the default): DEFAULT_ITERATIONS, ROBUST_ITERATIONS for a robust
    loss (its least-squares start and re-weighting: 53-63 iterations on data with 20-30 %
    blunders)."""

    solver: Solver = Solver.LM
    max_iterations: int = 0
    ftol: float = 1e-10
    xtol: float = 1e-10
    loss: Loss = Loss.LINEAR
    f_scale: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "solver", choice(Solver, "solver", self.solver))
        object.__setattr__(self, "loss", choice(Loss, "loss", self.loss))
        if self.solver == "gauss-newton" and self.loss != "linear":
            raise InvalidOption("loss", self.loss, "linear with `solver` gauss-newton (plain "
                                "least squares); huber and soft_l1 need `solver` lm")
        iterations = integer("max_iterations", self.max_iterations)
        if iterations == 0:
            iterations = DEFAULT_ITERATIONS if self.loss == "linear" else ROBUST_ITERATIONS
        if not 1 <= iterations <= MAX_ITERATIONS:
            raise InvalidOption("max_iterations", self.max_iterations,
                                f"from 1 to {MAX_ITERATIONS}, or 0 for the default (3 to 10 "
                                "usually suffice)")
        object.__setattr__(self, "max_iterations", iterations)
        # the tolerances above machine epsilon (scipy's LM refuses smaller ones, and a
        # relative change below it cannot be seen)
        for name, low in (("ftol", MACHINE_EPSILON), ("xtol", MACHINE_EPSILON),
                          ("f_scale", 0.0)):
            object.__setattr__(self, name, number(name, getattr(self, name), low,
                                                  low_open=True))


@dataclass(frozen=True, eq=False)
class Evaluation:
    """Weighted residuals at one point and the least-squares system min |matrix d + vector|
    of the free parameters' step d in solver units (columns times :func:`unit_scale`): the
    whole weighted Jacobian and the residuals for a problem of at most
    :data:`REDUCE_ABOVE_ROWS` rows, else their reduced form ([R; 0], [z; rho]) built block by
    block (``tall_qr``), so that a large problem never holds its whole Jacobian."""

    residual: np.ndarray
    matrix: np.ndarray
    vector: np.ndarray
    reduced: bool

    @property
    def jacobian(self) -> np.ndarray | None:
        """The whole scaled weighted Jacobian, None for a reduced evaluation."""
        return None if self.reduced else self.matrix

    def r_factor(self) -> np.ndarray:
        """Triangular R (c x c) of the scaled weighted Jacobian = Q R."""
        return self.matrix[:-1] if self.reduced else triangular_factor(self.matrix)


@dataclass(frozen=True, eq=False)
class SolverOutcome:
    """The solution and the :class:`Evaluation` at it."""

    values: np.ndarray
    converged: bool
    iterations: int
    at_solution: Evaluation
    ssq_history: list[float] = field(default_factory=list)
    message: str = ""


# Problems with more residual rows than this are evaluated block by block and reach the
# solvers reduced to c + 1 rows (tall_qr): the same steps, without the whole Jacobian in memory
# nor MINPACK's unblocked QR of it at every iteration. Robust losses act row by row and always
# get the whole problem.
REDUCE_ABOVE_ROWS = 20_000


# a compliance whose joint carries no torque over the poses (below this fraction of the
# largest joint's RMS torque) gets this scale (rad/Nm, m/N): its column is zero anyway
COMPLIANCE_FALLBACK_SCALE = 1e-6


# the solver units of a link's mass (kg) and of its first moment (kg m: 1 kg at 0.1 m)
MASS_UNIT_KG, FIRST_MOMENT_UNIT_KG_M = 1.0, 0.1


def gain_scale(joints: np.ndarray) -> np.ndarray:
    """The solver unit of each joint's gain: 1e-3 / rms(q_j) over the poses ``joints`` (n, N)
    (the gain that moves joint j by 1 mrad or 1 mm RMS); 1e-3 for a joint that stays at 0."""
    rms = np.sqrt(np.mean(np.square(np.atleast_2d(joints)), axis=0))
    moved = rms > 1e-9
    return np.where(moved, 1e-3 / np.where(moved, rms, 1.0), 1e-3)


def unit_scale(problem: CalibrationProblem, free: list[int]) -> np.ndarray:
    """Solver unit of each parameter in ``free`` (SI per unit): 1e-3 for the geometric
    parameters and marker offsets (mm, mrad); for compliance c_i, 1e-3 / rms(tau_i) (the
    compliance that deflects joint i by 1 mrad or 1 mm RMS over the problem's poses), so that
    every column of the scaled Jacobian is of the size of a millimetre-class effect whatever
    the robot's torques (10 Nm on an IRB 120, 5,000 Nm on an IRB 6600); for a link's mass
    and first moment, MASS_UNIT_KG and FIRST_MOMENT_UNIT_KG_M; for a joint gain,
    :func:`gain_scale`."""
    scale = np.full(len(free), 1e-3)
    space = problem.space
    index = np.asarray(free, dtype=int)
    if space.joint_gains:
        gain = (index >= space.marker_start - space.n_gain) & (index < space.marker_start)
        scale[gain] = gain_scale(problem.measurements.joints)[
            index[gain] - (space.marker_start - space.n_gain)]
    if space.n_compliance == 0:
        return scale
    compliance = (index >= space.n_chain) & (index < space.n_chain + space.n_compliance)
    inertial = (index >= space.n_chain + space.n_compliance) & (index < space.marker_start)
    scale[inertial] = np.where((index[inertial] - space.n_chain - space.n_compliance) % 4 == 0,
                               MASS_UNIT_KG, FIRST_MOMENT_UNIT_KG_M)
    if not np.any(compliance):
        return scale
    rms = problem.column_torque_rms()[index[compliance] - space.n_chain]
    carried = rms > 1e-9 * max(float(problem.column_torque_rms().max(initial=0.0)), 1e-300)
    scale[compliance] = np.where(carried, 1e-3 / np.where(carried, rms, 1.0),
                                 COMPLIANCE_FALLBACK_SCALE)
    return scale


def robust_psi(weighted_residual: np.ndarray, settings: SolverSettings
               ) -> tuple[np.ndarray, np.ndarray] | None:
    """(psi, psi') per row of the robust loss at the solution, for rows r (in sigmas): the
    loss is f^2 rho(z) / 2 with z = (r / f)^2 (scipy's huber: rho'(z) = min(1, z^-1/2);
    soft_l1: (1 + z)^-1/2), so psi = rho'(z) r and psi' = rho'(z) + 2 z rho''(z); None for
    the linear loss (psi = r)."""
    if settings.loss == "linear":
        return None
    r = np.asarray(weighted_residual, dtype=float)
    z = (r / settings.f_scale) ** 2
    if settings.loss == "huber":
        inside = z <= 1.0
        return np.where(inside, r, np.sign(r) * settings.f_scale), inside.astype(float)
    return r / np.sqrt(1.0 + z), (1.0 + z) ** -1.5  # soft_l1


def robust_variance_ratio(settings: SolverSettings) -> float:
    """E[psi^2] / E[psi']^2 for unit Gaussian rows: the variance of a robust estimate over
    the least-squares one's when the stated sigmas are the noise (huber, f = 1: 1.107)."""
    psi_square, slope = robust_gaussian_moments(settings)
    return psi_square / slope ** 2


def robust_gaussian_moments(settings: SolverSettings) -> tuple[float, float]:
    """(E[psi^2], E[psi']) of the robust loss for unit Gaussian rows (huber, f = 1: 0.5161,
    0.6827 = P(|r| < 1)); (1, 1) for the linear loss."""
    return _robust_gaussian_moments(str(settings.loss), float(settings.f_scale))


@functools.lru_cache(maxsize=16)
def _robust_gaussian_moments(loss: str, f_scale: float) -> tuple[float, float]:
    settings = SolverSettings(loss=Loss(loss), f_scale=f_scale)
    def terms(r: float) -> tuple[float, float]:
        found = robust_psi(np.array([r]), settings)
        return (r, 1.0) if found is None else (float(found[0][0]), float(found[1][0]))

    import scipy.integrate  # noqa: PLC0415 - robust losses only (0.25 s to import)

    def expectation(function) -> float:
        return float(scipy.integrate.quad(
            lambda r: function(r) * np.exp(-r * r / 2) / np.sqrt(2 * np.pi), -np.inf,
            np.inf)[0])

    return expectation(lambda r: terms(r)[0] ** 2), expectation(lambda r: terms(r)[1])


def reduces(problem: CalibrationProblem, settings: SolverSettings) -> bool:
    """Whether ``problem`` is evaluated in reduced form (see :data:`REDUCE_ABOVE_ROWS`)."""
    return problem.n_rows > REDUCE_ABOVE_ROWS and settings.loss == "linear"


def evaluate(problem: CalibrationProblem, values: np.ndarray, free: list[int],
             reduced: bool) -> Evaluation:
    """The :class:`Evaluation` at ``values`` (only the ``free`` columns are computed)."""
    columns = np.asarray(free, dtype=int)
    scale = unit_scale(problem, free)
    if not reduced:
        r, jac = problem.weighted(values, jacobian=True, columns=columns)
        jac *= scale
        return Evaluation(r, jac, r, reduced=False)
    residual = np.empty(problem.n_rows)
    factors = []
    for rows, r, jac in problem.weighted_blocks(values, columns):
        jac *= scale
        residual[rows] = r
        factors.append(block_factor(np.column_stack((jac, r))))
    matrix, vector = reduced_problem(combined_factor(factors))
    return Evaluation(residual, matrix, vector, reduced=True)


def check_finite_start(first: Evaluation) -> None:
    """A NumericalError where the residuals or the Jacobian at the start are not finite
    (scipy's least_squares raised a bare ValueError, "Residuals are not finite in the initial
    point", for a simulated robot of 1e308 mm deviations)."""
    if not (np.all(np.isfinite(first.residual)) and np.all(np.isfinite(first.matrix))):
        raise NumericalError(
            "the residuals at the start are not finite: measurements or parameter values so "
            "large that the poses overflow (check their units; a robot's parameters are "
            "within 100 m or rad and its links within "
            f"{LINK_DEVIATION_TEXT} of the nominal ones)")


def solve(problem: CalibrationProblem, start: np.ndarray, free: list[int],
          settings: SolverSettings, at_start: Evaluation | None = None) -> SolverOutcome:
    """Minimise the weighted sum of squares over the parameters ``free`` from ``start``;
    ``at_start``: the :func:`evaluate` at ``start`` if the caller has it already."""
    reduced = reduces(problem, settings)
    first = at_start if at_start is not None else evaluate(problem, start, free, reduced)
    check_finite_start(first)
    if settings.solver == "gauss-newton":
        return _gauss_newton(problem, start, free, settings, first, reduced)
    if settings.loss != "linear":
        return _robust_from_least_squares(problem, start, free, settings, first)
    return _least_squares(problem, start, free, settings, first, reduced)


def _robust_from_least_squares(problem, start, free, settings, first) -> SolverOutcome:
    """A robust loss from the least-squares solution: from a start millimetres off, every
    row is past the loss's scale and the robust fit creeps (25-50 iterations for 10-60 poses
    where least squares takes 3-4); started at the least-squares fit it only re-weights the
    rows it finds outlying. The two stages share the iteration budget and the history."""
    linear = _least_squares(problem, start, free, replace(settings, loss=Loss.LINEAR), first,
                            reduced=False)
    budget = settings.max_iterations
    spent = f"the maximum number of iterations ({budget}) is reached"
    done = linear.iterations
    if done >= budget:
        return replace(linear, converged=False, message=spent)
    # a least-squares fit that stopped short of its budget (MINPACK gave up): the robust
    # fit from the start, as before, with what the budget has left
    origin, at = (linear.values, linear.at_solution) if linear.converged else (start, first)
    robust = _least_squares(problem, origin, free, replace(settings, max_iterations=budget - done),
                            at, reduced=False)
    history = linear.ssq_history + robust.ssq_history[1:] if linear.converged \
        else robust.ssq_history
    out_of_budget = not robust.converged and done + robust.iterations >= budget
    return SolverOutcome(robust.values, robust.converged, done + robust.iterations,
                         robust.at_solution, history, spent if out_of_budget else robust.message)


def step_with_jacobian(problem: CalibrationProblem, start: np.ndarray, free: list[int],
                       jacobian: Evaluation, scale: np.ndarray) -> SolverOutcome:
    """One Gauss-Newton step on ``problem`` from ``start`` with the scaled Jacobian of
    ``jacobian`` (units ``scale``): the solution of a nearby problem (the same data, the
    model's torques changed by a thousandth) and its Jacobian, which changed as little. Two
    residual evaluations and no Jacobian; for a whole, not reduced, evaluation."""
    if jacobian.reduced:
        raise ValueError("a reduced evaluation holds no Jacobian to step with")
    before = problem.weighted(start)[0]
    values = _values(start, free, scale, gauss_newton_step(jacobian.matrix, before))
    after = problem.weighted(values)[0]
    return SolverOutcome(values, True, 1, Evaluation(after, jacobian.matrix, after, False),
                         [float(before @ before), float(after @ after)],
                         "one Gauss-Newton step from a nearby problem's solution")


def _values(start, free, scale, x):
    values = np.array(start, dtype=float)
    values[free] += x * scale
    return values


def gauss_newton_step(matrix: np.ndarray, vector: np.ndarray) -> np.ndarray:
    """The step d minimising |matrix d + vector|, i.e. -(J^T W J)^-1 J^T W r (Eq. 4.29),
    from the QR of [matrix | vector] = Q [[R, z], [0, rho]]: d = -R^-1 z (half the time of an
    SVD least squares on a pose-sized problem). Where R is numerically singular (a column
    dependence that appeared during the iterations), the minimum-norm least-squares step."""
    columns = matrix.shape[1]
    factor = triangular_factor(matrix, vector)
    r, z = factor[:columns, :columns], factor[:columns, columns]
    diagonal = np.abs(np.diag(r))
    if len(diagonal) < columns or not diagonal.min() > \
            len(matrix) * np.finfo(float).eps * diagonal.max():
        return -np.linalg.lstsq(matrix, vector, rcond=None)[0]
    return -scipy.linalg.solve_triangular(r, z, check_finite=False)


def _gauss_newton(problem, start, free, settings, first, reduced) -> SolverOutcome:
    scale = unit_scale(problem, free)
    x = np.zeros(len(free))
    at = first
    ssq = float(at.residual @ at.residual)
    history = [ssq]
    converged, message = False, "maximum number of iterations reached"
    iterations = 0
    for _ in range(settings.max_iterations):
        iterations += 1
        step = gauss_newton_step(at.matrix, at.vector)
        x = x + step
        at = evaluate(problem, _values(start, free, scale, x), free, reduced)
        new_ssq = float(at.residual @ at.residual)
        history.append(new_ssq)
        small_f = abs(ssq - new_ssq) <= settings.ftol * max(ssq, 1e-300)
        small_x = np.linalg.norm(step) <= settings.xtol * (settings.xtol + np.linalg.norm(x))
        ssq = new_ssq
        if small_f or small_x:
            converged = True
            message = "sum of squares changed less than ftol" if small_f else \
                "step smaller than xtol"
            break
    return SolverOutcome(_values(start, free, scale, x), converged, iterations, at, history,
                         message)


def _least_squares(problem, start, free, settings, first, reduced) -> SolverOutcome:
    scale = unit_scale(problem, free)
    history: list[float] = []
    last: dict = {"x": np.zeros(len(free)), "at": first, "jacobian_x": np.zeros(len(free))}

    def at(x) -> Evaluation:
        # one forward pass gives both; scipy asks for jac at the x it just evaluated
        if not np.array_equal(last["x"], x):
            last.update(x=x.copy(), at=evaluate(problem, _values(start, free, scale, x), free,
                                                reduced))
        return last["at"]

    def fun(x):
        # a trial step to compliances so large that the deflection does not settle (a weakly
        # loaded joint's, LM wandering to -1.4 rad/Nm) is a failed step: a residual far
        # larger than the start's makes the solver shrink it, where the error stopped the fit
        try:
            return at(x).vector
        except NoConvergence:
            if not np.any(x):
                raise
            return np.full(len(first.vector), _REJECTED_SCALE * max(
                float(np.linalg.norm(first.vector)), 1.0) / np.sqrt(len(first.vector)))

    def jac(x):
        # the budget: one Jacobian per step, from the start's to the last step's (scipy asks
        # for one more at the point MINPACK returns, for its result); a Jacobian beyond it
        # means a step past the budget, which is undone (the fit stops where it was)
        if len(history) > settings.max_iterations:
            raise _BudgetSpent(last["jacobian_x"])
        evaluation = at(x)
        last["jacobian_x"] = np.array(x, dtype=float)
        history.append(float(evaluation.residual @ evaluation.residual))
        return evaluation.matrix

    method = "lm" if settings.loss == "linear" else "trf"
    try:
        result = scipy.optimize.least_squares(
            fun, np.zeros(len(free)), jac=jac, method=method, loss=settings.loss,
            f_scale=settings.f_scale, ftol=settings.ftol, xtol=settings.xtol, gtol=1e-15,
            x_scale=1.0,  # unknowns in solver units already (scipy >= 1.16 defaults to jac)
            # scipy counts function evaluations only (MINPACK's finite-difference ones, trf's
            # rejected steps); the iterations are counted above, as Jacobians
            max_nfev=settings.max_iterations * (len(free) + 1))
        x, converged, message = result.x, bool(result.status > 0), str(result.message)
    except _BudgetSpent as spent:
        x, converged = spent.x, False
        message = f"the maximum number of iterations ({settings.max_iterations}) is reached"
    final = at(x)
    ssq = float(final.residual @ final.residual)
    if not history or history[-1] != ssq:
        history.append(ssq)
    return SolverOutcome(_values(start, free, scale, x), converged,
                         max(len(history) - 1, 0), final, history, message)


# a rejected trial's residual norm, as a multiple of the start's (finite: MINPACK squares it)
_REJECTED_SCALE = 1e6


class _BudgetSpent(Exception):  # noqa: N818 - a signal to stop, not an error
    """Raised inside scipy's least_squares when the iterations' budget is spent, with the
    point it had reached."""

    def __init__(self, x: np.ndarray) -> None:
        super().__init__("iteration budget spent")
        self.x = np.array(x, dtype=float)
