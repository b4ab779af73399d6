"""Thesis chapter 5 from Python: :func:`simulate` runs the Monte Carlo study on any robot
and returns a :class:`Simulation`, whose files are those of ``calibkit simulate``."""

from __future__ import annotations

import json
import multiprocessing
import sys
import warnings
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from calibkit.api.argument_checks import optional_instance, progress_argument
from calibkit.arguments import flag, instance
from calibkit.errors import CalibkitWarning, InputError
from calibkit.identification.compliance import NONE
from calibkit.identification.problem import CalibrationProblem
from calibkit.io.atomic import write_folder
from calibkit.io.json_files import json_text
from calibkit.io.parameters_csv import (
    parameters_table,
    read_compliances,
    read_joint_gains,
    read_parameters,
)
from calibkit.model.joint_gains import is_gain_name
from calibkit.model.segment_change import ANOTHER_FRAME_M, ANOTHER_FRAME_RAD, set_up_change
from calibkit.report.figures import (
    FigureTask,
    position_error_norms_mm,
    simulation_figures,
)
from calibkit.report.html import simulation_report
from calibkit.robots.registry import Robot, is_loaded_from, load_robot
from calibkit.simulation.compliance import stiffness_from_compliances
from calibkit.simulation.deviations import DeviationSource
from calibkit.simulation.monte_carlo import SetTask
from calibkit.simulation.parallel import checked_jobs, resolve_jobs, start_worker_server
from calibkit.units import PPM_PER_UNIT
from calibkit.workflows.simulate import SimulationResult, SimulationSettings, run_simulation
from calibkit.workflows.simulation_tables import (
    candidates_csv,
    estimation_errors_csv,
    rms_csv,
    simulation_summary,
)

SIMULATION_FILES = ("summary.json", "estimation_errors.csv", "rms.csv", "candidates.csv",
                    "report.html")


@dataclass(frozen=True, eq=False)
class Simulation:
    """One chapter-5 study: ``result`` has the true robot, the candidates, the selected and
    the random sets with their estimation errors, Cramer-Rao bounds and validation RMS."""

    result: SimulationResult
    jobs: int = 1  # processes that draw the report's figures, as they ran the sets

    @property
    def worse_than_nominal_warning(self) -> str | None:
        """:func:`worse_than_nominal` of this simulation's summary."""
        return worse_than_nominal(self.summary())

    def summary(self) -> dict:
        """The content of summary.json; its ``warnings`` are what to look at in the run (a
        selected set worse than the nominal robot, a true robot the model cannot represent,
        a URDF mount under another gravity), one line each, as the command line prints them
        and report.html lists them."""
        summary = simulation_summary(self.result)
        gravity = self.result.space.gravity
        summary["warnings"] = [w for w in (worse_than_nominal(summary), model_misfit(summary),
                                           None if gravity is None else gravity.mount_note)
                               if w is not None]
        return summary

    def files(self, report: bool = True) -> dict[str, str]:
        """{file name: text} of the output folder of ``calibkit simulate``; without
        ``report``, no report.html (its figures are not drawn)."""
        report = flag("report", report)
        result = self.result
        summary = self.summary()
        errors, rms = estimation_errors_csv(result), rms_csv(result)
        files = {"summary.json": json_text(summary), "estimation_errors.csv": errors,
                 "rms.csv": rms, "candidates.csv": candidates_csv(result)}
        if report:
            selected = set(result.selected.rows)
            validation = [i for i in range(result.settings.candidates) if i not in selected]
            problem = CalibrationProblem(result.space, result.exact.subset(validation))
            figures = simulation_figures(
                summary, errors, position_error_norms_mm(problem, result.selected.result.start),
                position_error_norms_mm(problem, result.selected.result.estimate), self.jobs)
            files["report.html"] = simulation_report(summary, errors, rms, figures)
        return files

    def save(self, out_dir: str | Path, protected: tuple[str | Path, ...] = (),
             report: bool = True) -> dict:
        """Write :meth:`files` as the folder ``out_dir``, whole or not at all (an old
        report.html goes with the old folder when ``report`` is off); the ``protected`` files
        (inputs) may not be replaced. Returns the summary."""
        files = self.files(report)
        write_folder(out_dir, files, protected, option="out_dir", names=SIMULATION_FILES)
        return json.loads(files["summary.json"])


# what a worker that re-ran an unguarded script says (the run itself goes on without it)
JOBS_IN_A_WORKER = (
    "simulate(jobs=N) ran again in a worker process, which imports the calling script (as "
    "Python's multiprocessing does): put the script's work under `if __name__ == "
    "\"__main__\":`; this worker stops, the run goes on with the others")


def simulate(settings: SimulationSettings | None = None, *, robot: Robot | None = None,
             true_values: np.ndarray | None = None, jobs: int = 1,
             progress: Callable[[int], None] | None = None) -> Simulation:
    """Run the study of ``settings`` (default: the thesis's IRB 6600, N1 noise): true robot,
    candidates, selection, random sets, identification, validation; with ``deviations``
    "file" the true robot is ``settings.deviations_file`` (a parameters.csv: its deviations,
    the rest nominal; its compliance rows the true compliances); ``true_values`` (the
    robot's chain parameters, m and rad) give it instead, with ``deviations`` unset or
    "values" (recorded as such, with the values' SHA-256, in the summary's ``inputs``);
    ``jobs`` processes for the sets and the report's figures (the same numbers for every
    count; 0: one per core; at most 1024, as --jobs); ``progress(1)`` per set.

    With ``jobs`` other than 1 the worker processes import the calling script again, as
    Python's multiprocessing does: a script calls this under
    ``if __name__ == "__main__":`` (a call at its top level would run again in each worker,
    which stops there with one line saying so)."""
    settings = SimulationSettings() if settings is None else settings
    instance("settings", settings, SimulationSettings)
    if settings.implausible_noise_warning is not None:
        warnings.warn(settings.implausible_noise_warning, CalibkitWarning, stacklevel=2)
    optional_instance("robot", robot, Robot, "None (the settings' robot) or a Robot")
    progress_argument(progress)
    settings = _with_given_truth(settings, true_values)
    if settings.deviations == DeviationSource.FILE.value and true_values is None \
            and settings.deviations_file is not None and (robot is None or is_loaded_from(
                robot, settings.robot, settings.base, settings.tip)):  # else: run_simulation
        if robot is None:                                              # says robot is not it
            robot = load_robot(settings.robot, settings.base, settings.tip)
        settings, true_values = deviations_of_file(settings, robot)
    jobs = checked_jobs(jobs)  # a plain int on: the Simulation keeps it for its figures
    if resolve_jobs(jobs) > 1 and getattr(multiprocessing.current_process(), "_inheriting",
                                          False):
        # a worker re-running the script that started it (multiprocessing imports it in
        # each worker while it starts, the flag its own check reads): the script calls
        # this outside its main guard. The worker ends with one line (an exception here
        # would print its traceback, from the worker's start); the run goes on without it
        sys.stderr.write(f"error: {JOBS_IN_A_WORKER}\n")
        raise SystemExit(1)
    if resolve_jobs(jobs) > 1 and settings.random_sets > 0:
        # the workers' server imports what the sets and the figures need, from now on; not
        # the plots (matplotlib), which would make the worker join the sets 0.25 s later
        # while a script may draw no report: the workers that draw import them then
        start_worker_server([SetTask.__module__, FigureTask.__module__])
    return Simulation(run_simulation(settings, progress=progress, jobs=jobs,
                                     true_values=true_values, robot=robot), jobs)


# A true robot's base or tool segment farther than this from the nominal one is not a
# robot's error but another frame: the tracker's base that a calibration with the base
# identified writes into base_x..base_rz (its parameters.csv as deviations simulated a robot
# 1.7 m away and validated at 20 mm, exit 0)
SET_UP_DEVIATION_M = ANOTHER_FRAME_M
SET_UP_DEVIATION_RAD = ANOTHER_FRAME_RAD


def _check_set_up_deviations(robot: Robot, values: np.ndarray, path: str) -> None:
    """An InputError where the deviations move the base or tool segment by more than
    SET_UP_DEVIATION_M or _RAD (a joint's zero offset, about its own axis, not counted:
    ``model.segment_change``)."""
    for tool, what, names in ((False, "base", "base_x..base_rz, theta0, d0, link 1's"),
                              (True, "tool", "tool_x..tool_rz, the L rows, link N's")):
        shift, turn = set_up_change(robot.chain, values, tool)
        if shift > SET_UP_DEVIATION_M or turn > SET_UP_DEVIATION_RAD:
            raise InputError(
                f"the deviations move the {what} {shift * 1e3:.4g} mm and {turn * 1e3:.4g} mrad "
                f"from the robot's nominal one ({names}), more than a robot's error "
                f"({SET_UP_DEVIATION_M * 1e3:.0f} mm or {SET_UP_DEVIATION_RAD * 1e3:.0f} mrad): "
                "a calibration whose base was identified carries the tracker's frame there; "
                "give a true robot's deviations (delete those rows, or set them to nominal)",
                file=path)


# the selected set's validation RMS beyond this many times its Cramer-Rao prediction: the
# model does not represent the true robot (a deviations file's tool tilt about y6 with the
# thesis model validated at 2 mrad against 0.08 predicted, exit 0)
MISFIT_RATIO = 3.0


def model_misfit(summary: dict) -> str | None:
    """A warning when a simulation's selected set validates (on the noise-free held-out
    poses) more than MISFIT_RATIO times worse than its Cramer-Rao prediction, for the
    position or the orientation components (quadratic mean over the axes): the true robot
    has errors the identified model cannot represent; None otherwise."""
    after, predicted = summary["rms_after"], summary.get("rms_after_cramer_rao") or {}
    for keys, unit in ((("px_mm", "py_mm", "pz_mm"), "mm"),
                       (("ox_mrad", "oy_mrad", "oz_mrad"), "mrad")):
        if not all(k in after and k in predicted for k in keys):
            continue
        got = float(np.sqrt(np.mean([after[k] ** 2 for k in keys])))
        expected = float(np.sqrt(np.mean([predicted[k] ** 2 for k in keys])))
        if expected > 0 and got > MISFIT_RATIO * expected:
            return (f"the selected set validates at {got:.4g} {unit} per axis against the "
                    f"{expected:.3g} {unit} its Cramer-Rao bound predicts ({got / expected:.3g} "
                    f"times): the true robot has errors the {summary['model']} model cannot "
                    f"represent ({_misfit_remedy(summary)})")
    return None


def _misfit_remedy(summary: dict) -> str:
    """What to simulate with instead: the complete model, unless it is the model already;
    the compliances of the joints the true robot deflects (summary.json's
    ``true_compliance``) that the run does not identify; and in any case, the deviations to
    check."""
    remedies = [] if summary.get("model") == "complete" else ["`model` complete"]
    compliance = (summary.get("settings") or {}).get("compliance")
    if isinstance(compliance, list):
        asked = {int(str(j).lstrip("Jj")) for j in compliance if str(j).lstrip("Jj").isdigit()}
        entries = ((summary.get("true_compliance") or {}).get("joints")) or []
        deflected = {int(e["name"][1:]) for e in entries
                     if str(e.get("name", "")).startswith("c") and e["name"][1:].isdigit()
                     and float(e.get("deflection_rms") or 0.0) > DEFLECTION_SEEN_MRAD}
        missing = sorted(deflected - asked)
        if missing:
            named = ", ".join(f"J{k}" for k in missing)
            remedies.append(f"`compliance` {','.join(f'J{k}' for k in sorted(asked | deflected))}"
                            f" (the true robot deflects {named} too)")
    return (f"simulate with {' or '.join(remedies)}, or check the deviations" if remedies
            else "check the deviations")


# a true joint deflection (RMS over the poses; mrad, mm for a prismatic joint) below this
# is none worth identifying
DEFLECTION_SEEN_MRAD = 0.01


def worse_than_nominal(summary: dict) -> str | None:
    """A warning when a simulation's selected set (its ``summary``) validates worse
    (position RMS) than the nominal robot: the noise is too large for the poses to
    calibrate anything; None otherwise."""
    after = summary["rms_after"]["position_mm"]
    before = summary["rms_initial"]["position_mm"]
    if not after > before:
        return None
    return (f"the calibrated robot validates worse than the nominal one ({after:.4g} mm "
            f"against {before:.4g} mm): the noise is too large for "
            f"{summary['settings']['select']} poses to calibrate this robot")


def _with_given_truth(settings: SimulationSettings, true_values: np.ndarray | None
                      ) -> SimulationSettings:
    """``settings`` whose ``deviations`` say where the true robot comes from: "values" for
    ``true_values`` (given with ``deviations`` unset or "values"); an InputError for
    ``true_values`` beside another source of the true robot, and for "values" without
    them."""
    values = DeviationSource.VALUES.value
    if true_values is None:
        if settings.deviations == values:
            raise InputError("`deviations` 'values' take the true robot from `true_values` "
                             "(simulate(settings, true_values=...), the chain parameters in "
                             "m and rad): give them, or choose another `deviations`")
        return settings
    if settings.deviations not in (None, values):
        source = f"`deviations_file` {settings.deviations_file}" \
            if settings.deviations_file is not None else f"'{settings.deviations}' `deviations`"
        raise InputError(f"`true_values` and {source} both give the true robot: keep one "
                         "(with `true_values`, leave `deviations` unset or 'values')")
    return replace(settings, deviations=values)


def deviations_of_file(settings: SimulationSettings, robot: Robot
                       ) -> tuple[SimulationSettings, np.ndarray]:
    """The true robot of ``settings.deviations_file``: its chain values (the deviations the
    file lists, the rest nominal) and the settings with its compliance rows as the true
    stiffnesses (1/c; a joint without a row is rigid) and its gain rows as the true gains
    (``true_gains_ppm``, since 0.2.26). An InputError where those cannot be used: no
    `compliance` (`joint_gains`) to simulate them with, or `stiffness_nm_per_rad`
    (`true_gains_ppm`) given as well."""
    path = str(settings.deviations_file)
    values = read_parameters(path, robot.chain.table, complete=False)
    _check_set_up_deviations(robot, values, path)
    gains = [i for i, name in enumerate(parameters_table(path).column_text("name"))
             if is_gain_name(name)]
    if gains and settings.joint_gains == NONE:  # review r226 M2: they had been dropped
        raise InputError("the deviations file has joint-gain rows (gain1..gainN): add "
                         "`joint_gains` (the joints whose gains to identify) to simulate a "
                         "robot whose joints move (1 + gain) q, or delete those rows",
                         file=path, row=parameters_table(path).line_number(gains[0]),
                         column="name")
    if gains:  # since 0.2.26: the true gains (ppm), as the compliance rows below
        if settings.true_gains_ppm is not None:
            raise InputError("the true joint gains come from `true_gains_ppm` or from the "
                             "deviations file's gain rows, not both", file=path)
        file_gains = read_joint_gains(path, robot.chain)
        assert file_gains is not None
        settings = replace(settings, true_gains_ppm=tuple(
            float(v) for v in file_gains.values * PPM_PER_UNIT))
    compliances = read_compliances(path, robot.chain, complete=False)
    if compliances is None:
        return settings, values
    if not settings.compliance_options.enabled:
        raise InputError("the deviations file has joint compliances (c1..cN): add "
                         "`compliance` (the joints to identify) to simulate a robot that "
                         "deflects, or delete those rows", file=path)
    if settings.stiffness_nm_per_rad is not None:
        raise InputError("the true stiffnesses come from `stiffness_nm_per_rad` or from the "
                         "deviations file's compliance rows, not both", file=path)
    return replace(settings, stiffness_nm_per_rad=stiffness_from_compliances(
        compliances, path)), values
