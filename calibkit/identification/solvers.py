"""Least-squares solvers on the weighted residuals: the thesis's Gauss-Newton (Eq. 4.8, 4.29)
and Levenberg-Marquardt / trust-region through ``scipy.optimize.least_squares``.

The unknowns are the free parameters' deviations from the start in mm and mrad, a unit
scaling that keeps the columns of comparable size."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.optimize

from calibkit.errors import InputError
from calibkit.identification.problem import CalibrationProblem

SOLVERS = ("lm", "gauss-newton")
LOSSES = ("linear", "huber", "soft_l1")


@dataclass(frozen=True)
class SolverSettings:
    """``ftol``: stop when the sum of squares changes by less than ftol times itself;
    ``xtol``: when the step is below xtol * (xtol + |x|) (x in mm/mrad); Appendix A.1.4."""

    solver: str = "lm"
    max_iterations: int = 50
    ftol: float = 1e-10
    xtol: float = 1e-10
    loss: str = "linear"
    f_scale: float = 1.0

    def __post_init__(self) -> None:
        if self.solver not in SOLVERS:
            raise InputError(f"--solver must be one of {', '.join(SOLVERS)}, got '{self.solver}'")
        if self.loss not in LOSSES:
            raise InputError(f"--loss must be one of {', '.join(LOSSES)}, got '{self.loss}'")
        if self.solver == "gauss-newton" and self.loss != "linear":
            raise InputError("--loss huber/soft_l1 needs --solver lm (Gauss-Newton is plain "
                             "least squares)")
        if self.max_iterations < 1:
            raise InputError(f"--max-iter must be >= 1, got {self.max_iterations}")
        for name, value in (("--ftol", self.ftol), ("--xtol", self.xtol),
                            ("--f-scale", self.f_scale)):
            if not (np.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number, got {value}")


@dataclass(frozen=True)
class SolverOutcome:
    values: np.ndarray
    converged: bool
    iterations: int
    ssq_history: list[float] = field(default_factory=list)
    message: str = ""


def unit_scale(problem: CalibrationProblem, free: list[int]) -> np.ndarray:
    """1e-3: the free parameters move in mm and mrad."""
    return np.full(len(free), 1e-3)


def solve(problem: CalibrationProblem, start: np.ndarray, free: list[int],
          settings: SolverSettings) -> SolverOutcome:
    """Minimise the weighted sum of squares over the parameters ``free`` from ``start``."""
    if settings.solver == "gauss-newton":
        return _gauss_newton(problem, start, free, settings)
    return _least_squares(problem, start, free, settings)


def _values(start, free, scale, x):
    values = np.array(start, dtype=float)
    values[free] += x * scale
    return values


def _gauss_newton(problem, start, free, settings) -> SolverOutcome:
    scale = unit_scale(problem, free)
    x = np.zeros(len(free))
    r, jac = problem.weighted(start, jacobian=True)
    ssq = float(r @ r)
    history = [ssq]
    converged, message = False, "maximum number of iterations reached"
    iterations = 0
    for _ in range(settings.max_iterations):
        iterations += 1
        j_free = jac[:, free] * scale
        step = -np.linalg.lstsq(j_free, r, rcond=None)[0]  # (J^T W J)^-1 J^T W r
        x = x + step
        r, jac = problem.weighted(_values(start, free, scale, x), jacobian=True)
        new_ssq = float(r @ r)
        history.append(new_ssq)
        small_f = abs(ssq - new_ssq) <= settings.ftol * max(ssq, 1e-300)
        small_x = np.linalg.norm(step) <= settings.xtol * (settings.xtol + np.linalg.norm(x))
        ssq = new_ssq
        if small_f or small_x:
            converged = True
            message = "sum of squares changed less than ftol" if small_f else \
                "step smaller than xtol"
            break
    return SolverOutcome(_values(start, free, scale, x), converged, iterations, history, message)


def _least_squares(problem, start, free, settings) -> SolverOutcome:
    scale = unit_scale(problem, free)
    history: list[float] = []
    last: dict = {}

    def evaluate(x):
        # one forward pass gives both; scipy asks for jac at the x it just evaluated
        if last.get("x") is None or not np.array_equal(last["x"], x):
            r, j = problem.weighted(_values(start, free, scale, x), jacobian=True)
            last.update(x=x.copy(), r=r, j=j[:, free] * scale)
        return last["r"], last["j"]

    def fun(x):
        return evaluate(x)[0]

    def jac(x):
        r, j = evaluate(x)
        history.append(float(r @ r))
        return j

    method = "lm" if settings.loss == "linear" else "trf"
    result = scipy.optimize.least_squares(
        fun, np.zeros(len(free)), jac=jac, method=method, loss=settings.loss,
        f_scale=settings.f_scale, ftol=settings.ftol, xtol=settings.xtol, gtol=1e-15,
        max_nfev=settings.max_iterations * (len(free) + 1) if method == "lm"
        else settings.max_iterations)
    r = fun(result.x)
    if not history or history[-1] != float(r @ r):
        history.append(float(r @ r))
    return SolverOutcome(_values(start, free, scale, result.x), bool(result.status > 0),
                         max(len(history) - 1, 0), history, str(result.message))
