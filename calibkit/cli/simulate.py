"""``calibkit simulate``: thesis chapter 5 on a simulated robot (the IRB 6600 by default)."""

from __future__ import annotations

import warnings

import click
import numpy as np

from calibkit.api.simulation import (
    SIMULATION_FILES,
    simulate,
)
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import (
    compliance_options,
    joint_gains_option,
    parse_gravity,
    parse_payload,
)
from calibkit.cli.options import (
    check_file_or_word,
    input_files,
    measure_options,
    parse_triple,
    robot_options,
    warn_of_options_without_effect,
    workcell_options,
)
from calibkit.cli.progress import progress_bar
from calibkit.cli.types import integer_range, number_range
from calibkit.errors import CalibkitWarning, InputError
from calibkit.identification.compliance import compliance_joints
from calibkit.identification.models import MODELS
from calibkit.identification.solvers import SOLVERS
from calibkit.io.atomic import check_output_folder
from calibkit.io.numbers import parse_number
from calibkit.robots.registry import load_robot
from calibkit.selection.candidates import DEFAULT_SENSOR_MM
from calibkit.selection.criteria import INDICES
from calibkit.simulation.compliance import MIN_STIFFNESS
from calibkit.simulation.deviations import (
    MAX_SCALE_MM,
    MAX_SCALE_MRAD,
    TABLE_5_1_RMS_MM_MRAD,
    DeviationSource,
)
from calibkit.simulation.parallel import MAX_JOBS
from calibkit.workflows.simulate import SimulationSettings


def parse_scale(text: str | None) -> tuple[float, float] | None:
    """--scale MM,MRAD as two finite numbers >= 0."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 2 or not all(np.isfinite(v) and v >= 0 for v in values):
        raise InputError(f"--scale takes MM,MRAD (two numbers >= 0), got '{text}'")
    return values[0], values[1]


def deviation_choice(text: str | None) -> tuple[str | None, str | None]:
    """--deviations thesis|random|FILE -> (source, parameters file or None)."""
    if text is None or text in (DeviationSource.THESIS, DeviationSource.RANDOM):
        return text, None
    check_file_or_word(text, "--deviations", (DeviationSource.THESIS.value,
                                              DeviationSource.RANDOM.value),
                       "a parameters.csv (the true robot)")
    return DeviationSource.FILE.value, text


def parse_stiffness(text: str | None) -> tuple[float, ...] | None:
    """--stiffness K1,...,KN: numbers >= MIN_STIFFNESS or inf."""
    if text is None:
        return None
    parsed = [p.strip().lower() for p in text.split(",")]
    numbers = [float("inf") if p == "inf" else parse_number(p) for p in parsed]
    if not numbers or any(v is None or not v >= MIN_STIFFNESS for v in numbers):
        raise InputError(f"--stiffness takes K1,...,KN (Nm/rad or N/m, each >= "
                         f"{MIN_STIFFNESS:g} or inf), got '{text}'")
    return tuple(float(v) for v in numbers if v is not None)


def parse_true_gains(text: str | None) -> tuple[float, ...] | None:
    """--true-gains PPM1,...,PPMN: finite numbers (their count and range: the settings')."""
    if text is None:
        return None
    numbers = [parse_number(p) for p in text.split(",")]
    if not numbers or any(v is None for v in numbers):
        raise InputError(f"--true-gains takes PPM1,...,PPMN (the true joint gains in ppm, one "
                         f"number per chain joint), got '{text}'")
    return tuple(float(v) for v in numbers if v is not None)


def compliance_settings(compliance_text: str | None, payload_text: str | None,
                        gravity_text: str | None, stiffness_text: str | None) -> dict:
    """The compliance fields of `SimulationSettings` from --compliance, --payload, --gravity
    and --stiffness."""
    mass, com_mm = parse_payload(payload_text)
    return {"compliance": compliance_joints(compliance_text or "none"),
            "payload_mass_kg": mass, "payload_com_tip_mm": com_mm,
            "gravity": parse_gravity(gravity_text),
            "stiffness_nm_per_rad": parse_stiffness(stiffness_text)}


@click.command("simulate", cls=CalibkitCommand)
@robot_options
@click.option("--noise", default="N1", show_default=True,
              help="N1, N2, N3 (Table 5.2) or POS_MM,ROT_MRAD.")
@click.option("--deviations", "deviations", default=None,
              help="The true robot: thesis (Table 5.1, IRB 6600 only), random (normal, RMS "
                   "--scale, seeded), or a parameters.csv. Default: thesis for the IRB 6600, "
                   "random for other robots.")
@click.option("--scale", default=None,
              help="RMS of random deviations: MM,MRAD on lengths and angles (default "
                   f"{TABLE_5_1_RMS_MM_MRAD[0]:.3g},{TABLE_5_1_RMS_MM_MRAD[1]:.3g}: Table "
                   f"5.1's; at most {MAX_SCALE_MM:g},{MAX_SCALE_MRAD:g}, whose 3-sigma draws "
                   "stay within the 500 mm or 0.5 rad a link may deviate).")
@click.option("--candidates", "n_candidates", type=integer_range(2, 1_000_000), default=300,
              show_default=True)
@click.option("--select", "n_select", type=integer_range(1, 1_000_000), default=30,
              show_default=True)
@click.option("--random-sets", type=integer_range(0, 100_000), default=100, show_default=True)
@click.option("--index", type=click.Choice(INDICES), default="O1", show_default=True)
@click.option("--model", type=click.Choice(MODELS), default="thesis", show_default=True)
@measure_options
@click.option("--solver", type=click.Choice(SOLVERS), default="gauss-newton", show_default=True)
@click.option("--max-iter", "max_iter", type=integer_range(1, 1000), default=10,
              show_default=True)
@click.option("--sensor", default=None,
              help="Sensor location X,Y,Z (mm, base frame). Default: "
                   + ",".join(f"{v:g}" for v in DEFAULT_SENSOR_MM)
                   + " for the IRB 6600, (1.25 R, 0, 0.5 R) for another robot of reach R.")
@click.option("--max-incline", "max_incline", type=number_range(0, 180), default=30.0,
              show_default=True, help="deg")
@click.option("--restarts", type=integer_range(0, 10_000), default=0, show_default=True)
@workcell_options
@click.option("--seed", type=integer_range(0, None), default=0, show_default=True)
@click.option("--jobs", type=integer_range(0, MAX_JOBS), default=1, show_default=True,
              help="Processes sharing the random sets (0: one per core); the output does not "
                   "depend on it.")
@compliance_options
@click.option("--stiffness", "stiffness_text", default=None,
              help="With --compliance: the true joint stiffnesses K1,...,KN (Nm/rad; N/m for a "
                   "prismatic joint; inf: rigid). Default: the IRB 6600's assumed and the "
                   "IRB 120's stated values, else those that deflect each joint 0.5 mrad RMS "
                   "under gravity.")
@joint_gains_option
@click.option("--true-gains", "true_gains_text", default=None,
              help="With --joint-gains: the true robot's joint gains PPM1,...,PPMN (ppm, one "
                   "per chain joint; its joints move (1 + gain) q; each within 100000). "
                   "Default: 0 (a deviations file's gain rows, where it has them).")
@click.option("--no-report/--report", default=False,
              help="Do not write report.html (its figures are not drawn).")
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
def simulate_command(robot_spec, base, tip, noise, deviations, scale, n_candidates, n_select,
                     random_sets, index, model, measure, marker_offsets, solver, max_iter,
                     sensor, max_incline, restarts, floor_mm, self_collision, beam_radius_mm,
                     seed, jobs, compliance_text, payload_text, gravity_text, stiffness_text,
                     joint_gains_text, true_gains_text, no_report, out_dir):
    """Thesis chapter 5: select, identify and validate on a simulated robot (with
    --compliance: a robot whose joints deflect under gravity; with --joint-gains, one whose
    joints move (1 + gain) q)."""
    source, deviations_file = deviation_choice(deviations)
    inputs = input_files(robot_spec, deviations_file)
    check_output_folder("out", out_dir, SIMULATION_FILES, inputs)
    robot = load_robot(robot_spec, base, tip)
    if random_sets == 0 and no_report:  # the workers take random sets and figures only
        warn_of_options_without_effect(("jobs",), "with --random-sets 0 and --no-report "
                                       "(the workers take the random sets and the figures)")
    compliance = compliance_settings(compliance_text, payload_text, gravity_text, stiffness_text)
    settings = SimulationSettings(
        noise=noise, robot=robot_spec, base=base, tip=tip, deviations=source,
        scale=parse_scale(scale), deviations_file=deviations_file, candidates=n_candidates,
        select=n_select, random_sets=random_sets, index=index, seed=seed,
        sensor_mm=None if sensor is None else tuple(
            float(v) for v in parse_triple(sensor, "--sensor")),
        max_incline_deg=max_incline, model=model, solver=solver, max_iterations=max_iter,
        restarts=restarts, floor_mm=floor_mm, self_collision=self_collision,
        beam_radius_mm=beam_radius_mm, measure=measure,
        markers_mm=tuple(tuple(float(v) for v in parse_triple(text, "--marker"))
                         for text in marker_offsets),
        joint_gains=compliance_joints(joint_gains_text, "joint_gains"),
        true_gains_ppm=parse_true_gains(true_gains_text), **compliance)
    with progress_bar(f"simulate {noise}", random_sets + 1, "set") as advance:
        # a deviations file (its deviations, the rest nominal; its compliance rows the true
        # compliances) is read by simulate itself
        simulation = simulate(settings, robot=robot, jobs=jobs, progress=advance)
    summary = simulation.save(out_dir, protected=tuple(inputs), report=not no_report)
    after = summary["rms_after"]
    click.echo(f"{noise}: validation RMS after calibration {after['position_mm']:.4f} mm "
               f"(initial {summary['rms_initial']['position_mm']:.3f} mm); wrote {out_dir}")
    for warning in summary["warnings"]:  # of the summary just written, not a new one
        warnings.warn(warning, CalibkitWarning, stacklevel=1)  # each once, as every warning
