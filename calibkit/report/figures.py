"""The figures of each report, from what a run already computed.

The plots (:mod:`calibkit.visual.plots`, matplotlib: most of a second to import) are imported
where a figure is drawn, so that a command that draws none (``register``,
``identifiability``, ``view``, ``simulate --no-report``) does not wait for them, nor the fork
server of ``simulate --jobs N`` when it runs without a report: a worker that draws imports
them then."""

from __future__ import annotations

import csv
import importlib
import io
from dataclasses import dataclass

import numpy as np

from calibkit.identification.accuracy import pose_errors
from calibkit.identification.extrapolation import EXTRAPOLATION_FACTOR, Extrapolation
from calibkit.identification.problem import CalibrationProblem
from calibkit.simulation.parallel import run_tasks
from calibkit.units import m_to_mm


def position_error_norms_mm(problem: CalibrationProblem, values: np.ndarray) -> np.ndarray:
    """Distances (mm) between the measured and the computed positions for parameter ``values``
    (m, rad), one per pose and marker seen, pose after pose."""
    position_error, _ = pose_errors(problem, values)
    return m_to_mm(np.linalg.norm(position_error[problem.measurements.seen_mask()], axis=1))


PLOTTING_MODULE = "calibkit.visual.plots"


def _plots():
    """:mod:`calibkit.visual.plots`, imported on first use."""
    return importlib.import_module(PLOTTING_MODULE)


# parameters.csv's deviation column: um for lengths (mm), mrad for angles (rad); a
# compliance's deviation is in its own unit (urad/Nm, um/N)
DEVIATION_UNITS = {"mm": "um", "rad": "mrad"}


def identification_figures(summary: dict, parameters_csv: str, before_mm: np.ndarray,
                           after_mm: np.ndarray,
                           extrapolation: Extrapolation | None = None) -> dict[str, str]:
    """{title: base64 PNG} of an identify/calibrate report: sum of squares per iteration, the index
    during pose selection (if there was one), the identified deviations with 2-sigma bars, the
    position errors (mm) before and after, and with held-out poses (``extrapolation``) their
    errors against the calibration's predicted standard errors."""
    plots = _plots()
    rows = [r for r in csv.DictReader(io.StringIO(parameters_csv)) if r["identifiable"] == "I"]
    figures = {"Sum of squares per iteration": plots.ssq_per_iteration(summary["ssq_history"])}
    if "selection" in summary:
        figures["Observability index during pose selection (Figure A.10)"] = \
            plots.observability_history(summary["selection"]["history"])
    if rows:
        std = np.array([float(r["std_error"]) if r["std_error"] else np.nan for r in rows])
        figures["Identified deviations (2-sigma bars)"] = plots.deviations_with_bars(
            [r["name"] for r in rows], np.array([float(r["deviation"]) for r in rows]), std,
            [DEVIATION_UNITS.get(r["unit"], r["unit"]) for r in rows])
    figures[f"Position errors on the {summary['rms_on']} poses"] = plots.errors_before_after(
        before_mm, after_mm)
    if extrapolation is not None and len(extrapolation.pose_std_mm):
        figures["Held-out errors against the predicted standard errors"] = \
            plots.error_against_predicted_std(
                extrapolation.pose_std_mm, extrapolation.pose_error_mm,
                EXTRAPOLATION_FACTOR * extrapolation.identification_std_max_mm,
                extrapolation.flagged)
    return figures


@dataclass(frozen=True)
class FigureTask:
    """One figure, ``plots.<function>(*arguments)`` as base64 PNG, drawn in whichever process
    runs it (``simulation.parallel``: the figures of a report are independent)."""

    function: str
    arguments: tuple

    def __call__(self, _context: object) -> str:
        """The figure as base64 PNG (``_context``: unused; the task carries its data)."""
        return getattr(_plots(), self.function)(*self.arguments)


def simulation_figures(summary: dict, errors_csv: str, before_mm: np.ndarray,
                       after_mm: np.ndarray, jobs: int = 1) -> dict[str, str]:
    """{title: base64 PNG} of a ``calibkit simulate`` report: the index during pose selection, sum
    of squares per iteration, the selected and random sets' errors beside the Cramer-Rao bound, and
    the validation position errors (mm) before and after; ``jobs`` processes draw them (the same
    bytes for every count)."""
    rows = list(csv.DictReader(io.StringIO(errors_csv)))
    column = lambda key: np.array([float(r[key]) if r[key] else np.nan for r in rows])  # noqa
    tasks = {  # in the report's order
        "Observability index during pose selection (Figure A.10)":
            FigureTask("observability_history", (summary["selection_history"],)),
        "Sum of squares per iteration (selected set)":
            FigureTask("ssq_per_iteration", (summary["ssq_history"],)),
        "Selected set, random sets and the Cramer-Rao bound": FigureTask(
            "selected_random_bound", ([r["parameter"] for r in rows], column("selected"),
                                      column("random_mean"), column("crb_selected"),
                                      column("crb_random_mean"), [r["unit"] for r in rows])),
        "Position errors on the validation poses (selected set)":
            FigureTask("errors_before_after", (before_mm, after_mm)),
    }
    # the two slow figures last: the workers take the tasks from the end, so they start
    # first. With jobs > 1 this process draws none: it would import matplotlib for its
    # share (0.3 s), while the workers' fork server of `simulate --jobs N` has imported it
    # (cli/early_workers.py)
    titles = list(tasks)
    order = [titles[k] for k in (0, 1, 3, 2)]
    outcomes = run_tasks(None, [tasks[title] for title in order], jobs, here=False)
    drawn = {title: outcome.value for title, outcome in zip(order, outcomes)}
    return {title: drawn[title] for title in titles}
