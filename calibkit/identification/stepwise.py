"""Model selection on the identification data alone: forward selection of parameters by the
leave-one-pose-out prediction error (PRESS).

For a weighted least-squares fit with Jacobian J and residuals e, leaving pose i out changes
its residual block to (I - H_ii)^-1 e_i, with H = J (J^T J)^-1 J^T (the linearised
leave-one-out identity), so one fit gives every pose's held-out error. Starting from a base
model (e.g. ``offsets``), the candidate that lowers the PRESS most is added, until none lowers
it by more than ``min_gain`` (relative). With joint compliance the base model has none and
the compliances of ``options.compliance`` are candidates like the geometric ones."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.errors import RankDeficient
from calibkit.identification.compliance import NONE
from calibkit.identification.identify import (
    IdentificationResult,
    IdentifyOptions,
    ModelStructure,
    identify,
    model_structure,
)
from calibkit.identification.models import Model
from calibkit.identification.problem import CalibrationProblem
from calibkit.measurements import MeasurementSet
from calibkit.model.chain import KinematicChain


def press(result: IdentificationResult, measurements: MeasurementSet) -> float:
    """Mean squared leave-one-pose-out residual (weighted units) of a fitted result."""
    problem = CalibrationProblem(result.space, measurements)
    r, jacobian = problem.weighted(result.estimate, jacobian=True)
    j = jacobian[:, list(result.free)]
    q, _ = np.linalg.qr(j)
    rows = measurements.rows_per_pose
    total = 0.0
    for i in range(len(measurements)):
        block = slice(i * rows, (i + 1) * rows)
        h = q[block] @ q[block].T
        try:
            loo = np.linalg.solve(np.eye(rows) - h, r[block])
        except np.linalg.LinAlgError:
            return np.inf
        total += float(loo @ loo)
    return total / problem.n_equations


@dataclass(frozen=True, eq=False)
class StepwiseResult:
    """The chosen fit, the parameters added to the base model in order, and the PRESS after each."""
    result: IdentificationResult
    added: list[str]
    press_history: list[float]


def forward_selection(chain: KinematicChain, measurements: MeasurementSet,
                      options: IdentifyOptions, start: np.ndarray, base_model: Model | str,
                      candidate_model: Model | str, min_gain: float = 0.01,
                      progress: Callable[[int], None] | None = None,
                      gravity: GravityTorques | None = None) -> StepwiseResult:
    """Grow ``base_model`` (without compliances or joint gains) with parameters of
    ``candidate_model``, ``options.compliance`` and ``options.joint_gains`` while the PRESS
    drops; ``progress(1)`` after each trial fit;
    ``gravity`` as for ``identify``."""
    geometric = replace(options, model=Model(base_model),
                        compliance=replace(options.compliance, joints=NONE), joint_gains=NONE)
    base = identify(chain, measurements, geometric, initial=start, gravity=gravity)
    # the candidate model's structure, not its fit: poses too few for the whole model (10
    # TIAGo postures, 30 equations for its 33 parameters) still grow the base model
    full = model_structure(chain, measurements, replace(options, model=Model(candidate_model)),
                           start, gravity)
    table = base.space.table
    in_model = set(base.free)
    pool = [i for i in full.free if i not in in_model]
    chosen: list[str] = []
    best, best_press = base, press(base, measurements)
    history = [best_press]
    while pool and len(in_model) + 1 < base.equations:  # a fit needs an equation to spare
        trials = []
        for i in pool:
            # the current set and candidate i free: the base model's parameters (in its
            # order) and those added from the candidate model (in its), whichever model
            # they come from (the candidate model alone lacks e.g. the base model's tool)
            wanted = in_model | {i}
            order = [k for k in base.structural.candidates if k in wanted]
            order += [k for k in full.structural.candidates if k in wanted and k not in order]
            try:
                trial = identify(chain, measurements,
                                 replace(options, model=Model(candidate_model)),
                                 initial=start, gravity=gravity, candidates=order)
            except RankDeficient:  # these poses do not determine it beside the others
                continue
            finally:
                if progress is not None:
                    progress(1)
            trials.append((press(trial, measurements), i, trial))
        if not trials:
            break
        value, index, trial = min(trials, key=lambda t: t[0])
        if value > best_press * (1.0 - min_gain):
            break
        best, best_press = trial, value
        history.append(value)
        chosen.append(table[index].name)
        in_model.add(index)
        pool.remove(index)
    # a fixed parameter is outside the selection's models only if neither the base model
    # (offsets: the tool's) nor the candidate model has it (a fit given its own candidates
    # would call every fixed one idle)
    idle = tuple(name for name in full.idle_fixed if name in base.idle_fixed)
    return StepwiseResult(_with_model_statuses(replace(best, idle_fixed=idle), full),
                          chosen, history)


def _with_model_statuses(chosen: IdentificationResult, full: ModelStructure
                         ) -> IdentificationResult:
    """``chosen`` with the compliances that the full model finds not identifiable (a joint
    that carries no gravity torque) marked N, as an identification without the selection
    marks them: they are in the model, the data cannot determine them (not '-', "not a
    candidate"); its compliance report names those the selection left out."""
    compliance = set(int(i) for i in full.space.compliance_indices)
    unseen = tuple(i for i in full.structural.not_identifiable
                   if i in compliance and i not in chosen.free
                   and i not in chosen.structural.not_identifiable)
    left_out = tuple(chosen.space.table[i].name for i in full.free
                     if i in compliance and i not in chosen.free)
    report = chosen.compliance
    if report is not None:
        names = {chosen.space.table[i].name for i in unseen}
        report = replace(report, left_out=left_out, estimates=tuple(
            replace(e, status="N") if e.name in names else e for e in report.estimates))
    if not unseen:
        return replace(chosen, compliance=report)
    structural = replace(chosen.structural, not_identifiable=tuple(
        sorted(chosen.structural.not_identifiable + unseen)))
    return replace(chosen, structural=structural, compliance=report)
