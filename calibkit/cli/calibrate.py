"""``calibkit calibrate`` (thesis chapter 6) and ``calibkit register``."""

from __future__ import annotations

from contextlib import nullcontext

import click
import numpy as np

from calibkit.api.calibration import calibrate
from calibkit.api.calibration_files import ALWAYS_WRITTEN, FOLDER_NAMES
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import joint_error_prior_option, joint_error_prior_rad
from calibkit.cli.errors import command_line_wording
from calibkit.cli.identify import (
    frame_options,
    identification_options,
    options_of,
    registration_of,
    stated_sigma_position_m,
    warn_of_unused_sigmas,
)
from calibkit.cli.options import (
    check_file_or_word,
    input_files,
    length_unit_option,
    parse_markers,
    robot_options,
    warn_of_options_without_effect,
)
from calibkit.cli.progress import progress_bar
from calibkit.cli.selection import refinement_words
from calibkit.cli.types import INTEGER, NON_NEGATIVE, integer_range, number_range
from calibkit.io.atomic import (
    check_output_folder,
    refuse_overwriting_inputs,
)
from calibkit.io.points_csv import read_points
from calibkit.io.registration_json import write_registration
from calibkit.measurements import read_measurements, warn_of_unread_payload_columns
from calibkit.registration import DEFAULT_WARN_MM, TABLE_6_2_GUIDES_MM, register
from calibkit.robots.registry import load_robot
from calibkit.selection.criteria import INDICES
from calibkit.selection.detmax import DEFAULT_METHOD
from calibkit.selection.select import SelectionSettings
from calibkit.units import mm_to_m, mrad_to_rad


@click.command("calibrate", cls=CalibkitCommand)
@robot_options
@length_unit_option
@click.option("--measurements", "measurements_path", required=True,
              type=click.Path(dir_okay=False))
@click.option("--select", "select_count", required=True, type=integer_range(1, 1_000_000),
              help="Poses to identify on (chosen as by `calibkit select`); the rest "
                   "validate.")
@click.option("--index", type=click.Choice(INDICES), default="O1", show_default=True)
@click.option("--restarts", type=integer_range(0, 10_000), default=0, show_default=True)
@click.option("--seed", type=INTEGER, default=0, show_default=True)
@frame_options
@identification_options
@joint_error_prior_option
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
def calibrate_command(robot_spec, base, tip, length_unit, ignore_joint_limits,
                      measurements_path, select_count, index, restarts, seed,
                      registration_path, base_known, model, solver,
                      max_iter, ftol, xtol, loss, f_scale, fix, assignments, sigma_pos,
                      sigma_rot, markers_text, variance_factor, outlier_threshold, no_report,
                      parameter_selection, joint_gains_text, compliance_text, payload_text,
                      gravity_text, joint_error_prior_mrad, out_dir):
    """Select M poses, identify on them, validate on the rest (Table 6.5 layout)."""
    read = input_files(robot_spec, measurements_path, registration_path)
    check_output_folder("out", out_dir, ALWAYS_WRITTEN, read, other_runs=FOLDER_NAMES)
    robot = load_robot(robot_spec, base, tip)
    measured = read_measurements(measurements_path, robot.chain, length_unit,
                                 stated_sigma_position_m(sigma_pos), mrad_to_rad(sigma_rot),
                                 parse_markers(markers_text), not ignore_joint_limits)
    warn_of_unread_payload_columns(measured)
    warn_of_unused_sigmas(measured)
    options = options_of(robot, measured, model, solver, max_iter, ftol, xtol, loss, f_scale,
                         fix, assignments, variance_factor, outlier_threshold, compliance_text,
                         payload_text, gravity_text, joint_gains_text)
    if restarts == 0:
        warn_of_options_without_effect(("seed",), "with --restarts 0 (the selection draws "
                                       "nothing at random)")
    selection = SelectionSettings(count=select_count, index=index, seed=seed,
                                  restarts=restarts, model=model,
                                  compliance=options.compliance.joints,
                                  joint_error_prior_rad=joint_error_prior_rad(
                                      joint_error_prior_mrad))
    with progress_bar("PRESS selection", None, "fit") if parameter_selection == "press" \
            else nullcontext(None) as advance:
        calibration = calibrate(robot, measured, selection, options,
                                registration=registration_of(registration_path),
                                base_known=base_known, parameter_selection=parameter_selection,
                                progress=advance, check_joint_limits=not ignore_joint_limits)
    inputs = {role: path for role, path in (("measurements", measurements_path),
                                            ("registration", registration_path)) if path}
    calibration.save(out_dir, inputs, report=not no_report, protected=tuple(read),
                     wording=command_line_wording)
    before = calibration.validation_rms(before=True) or {"position_mm": float("nan")}
    after = calibration.validation_rms() or {"position_mm": float("nan")}
    refined = selection_refinement_words(calibration.run.selection.robust, index,
                                         calibration.selection_settings.robust_prior_rad)
    click.echo(f"calibrated {robot.name}: {len(calibration.result.free)} parameters from "
               f"{select_count} selected poses; validation position RMS "
               f"{before['position_mm']:.3f} -> {after['position_mm']:.3f} mm on "
               f"{len(calibration.run.validation_rows)} poses{refined}; wrote {out_dir}")


def selection_refinement_words(robust: dict | None, index: str, prior_rad: float = 0.0
                               ) -> str:
    """The echo's note that the selected poses were refined by the model-robust prior (the
    selection's ``robust`` record), or that a negligible prior ``prior_rad`` was skipped, as
    select's; empty otherwise."""
    words = refinement_words(robust, index, DEFAULT_METHOD.value, prior_rad)
    return f"; selection{words}" if words else ""


# a base tilted less than this (mrad) from a levelled tracker is not mentioned: its torques
# differ from a level base's by a ten-thousandth
LEVEL_TILT_SHOWN_MRAD = 0.1


@click.command("register", cls=CalibkitCommand)
@click.option("--guides", "guides_path", required=True, type=click.Path(dir_okay=False),
              help="Measured reference points: point, x, y, z (mm, tracker frame).")
@click.option("--nominal", default="irb6600", show_default=True,
              help="irb6600 (Table 6.2 guides Pr1..Pr4) or a CSV point, x, y, z (mm, robot "
                   "frame).")
@click.option("--warn-mm", type=NON_NEGATIVE, default=DEFAULT_WARN_MM, show_default=True,
              help="Warn when a point's residual exceeds this (mm).")
@click.option("--sigma-pos", "sigma_pos_mm", type=number_range(1e-6, 1000.0), default=None,
              help="The instrument's point noise (mm, per coordinate): the frame's "
                   "uncertainty takes it where the residuals' noise is smaller (default: "
                   "the residuals' alone, at least 0.005 mm).")
@click.option("--out", "out_path", required=True, type=click.Path(dir_okay=False))
def register_command(guides_path, nominal, warn_mm, sigma_pos_mm, out_path):
    """Tracker-to-robot frame from measured reference guides (least squares)."""
    check_file_or_word(nominal, "--nominal", ("irb6600",), "a points CSV (point, x, y, z)")
    inputs = input_files(None, guides_path, None if nominal == "irb6600" else nominal)
    refuse_overwriting_inputs({"out": out_path}, inputs)
    measured = read_points(guides_path)
    if nominal == "irb6600":
        nominal_points = {k: mm_to_m(np.array(v)) for k, v in TABLE_6_2_GUIDES_MM.items()}
    else:
        nominal_points = read_points(nominal)
    registration = register(measured, nominal_points, source=guides_path,
                            nominal_source="Table 6.2" if nominal == "irb6600" else nominal,
                            sigma_m=None if sigma_pos_mm is None else mm_to_m(sigma_pos_mm),
                            warn_mm=warn_mm)  # which warns of each point beyond it
    document = write_registration(out_path, registration, warn_mm, inputs, option="out")
    click.echo(f"registered {len(measured)} points, RMS residual {document['rms_mm']:.4f} mm; "
               f"wrote {out_path}")
    tilt = document["base_tilt_from_level_tracker_mrad"]  # from a floor mount's, 0..pi
    # an upside-down base (ceiling mount) is said so, with its angle to the nearer of +-z
    # (review r224 L1: "tilted 3.14e+03 mrad" read as a gross error)
    upside_down = tilt > 500.0 * np.pi
    if tilt > LEVEL_TILT_SHOWN_MRAD:
        down = ",".join(f"{round(v, 6) + 0.0:.6f}"  # 1 urad; no -0.000000
                        for v in document["gravity_direction_base_if_tracker_level"])
        how = (f"upside down (ceiling mount), {1e3 * np.pi - tilt:.3g} mrad off the vertical"
               if upside_down else f"tilted {tilt:.3g} mrad from it")
        click.echo(f"if the tracker is levelled (its z vertical), the robot's base is {how}: "
                   f"calibrate compliances with --gravity {down} (or --gravity level with "
                   "this registration)")
