"""``calibkit identify`` and ``calibkit identifiability``."""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import replace

import click
import numpy as np

from calibkit.api.calibration import identify
from calibkit.api.calibration_files import ALWAYS_WRITTEN, FOLDER_NAMES
from calibkit.api.poses import identifiability
from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import (
    compliance_options,
    compliance_options_of,
    joint_gains_option,
    validation_payload_of,
)
from calibkit.cli.errors import command_line_wording, echo_warning
from calibkit.cli.options import (
    SIGMA_POSITION_MM,
    SIGMA_ROTATION_MRAD,
    input_files,
    length_unit_option,
    marker_offsets_m,
    measure_options,
    option_stated,
    parse_markers,
    robot_options,
    warn_of_options_without_effect,
)
from calibkit.cli.progress import progress_bar
from calibkit.cli.types import INTEGER, POSITIVE, integer_range
from calibkit.errors import InputError, UnknownParameter
from calibkit.identification.compliance import (
    ComplianceOptions,
    compliance_joints,
    gravity_model,
)
from calibkit.identification.identify import VARIANCE_FACTORS, IdentifyOptions, fixed_indices
from calibkit.identification.initial_guess import joints_phrase, trailing_axes
from calibkit.identification.models import MODELS
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.solvers import LOSSES, MAX_ITERATIONS, SOLVERS, SolverSettings
from calibkit.identification.table_layout import format_layout, identifiability_rows
from calibkit.io.atomic import check_output_folder, refuse_overwriting_inputs, write_text_atomic
from calibkit.io.csv_table import format_csv
from calibkit.io.numbers import parse_number
from calibkit.io.registration_json import load_registration
from calibkit.measurements import (
    MeasurementKind,
    MeasurementSet,
    read_measurements,
    warn_of_unread_payload_columns,
)
from calibkit.model.parameters import LINK_DEVIATION_TEXT
from calibkit.registration import Registration
from calibkit.robots.registry import load_robot
from calibkit.units import mm_to_m, mrad_to_rad


def parse_settings(space: ParameterSpace, assignments: tuple[str, ...]):
    """--set NAME=VALUE (in the parameters file's unit: mm, rad, urad/Nm, um/N) as (name,
    SI value) pairs."""
    pairs = []
    for text in assignments:
        name, sep, value_text = text.partition("=")
        if not sep:
            raise InputError(f"--set takes NAME=VALUE, got '{text}'")
        index = space.table.index(name.strip(), "start")
        value = parse_number(value_text)
        if value is None:
            raise InputError(f"--set {name}: expected a finite number, got '{value_text}'")
        parameter = space.table[index]
        value_si = parameter.from_file_unit(value)
        if not (parameter.plausible(value_si) and parameter.plausible_deviation(value_si)):
            raise InputError(f"--set {name}={value_text}: not a plausible value "
                             f"({parameter.unit.file_unit}; a link's within "
                             f"{LINK_DEVIATION_TEXT} of its nominal "
                             f"{parameter.to_file_unit(parameter.nominal):g})")
        pairs.append((name.strip(), value_si))
    return tuple(pairs)


def identification_options(function):
    """Options shared by identify and calibrate."""
    decorators = [
        click.option("--model", type=click.Choice(MODELS), default="thesis", show_default=True),
        click.option("--solver", type=click.Choice(SOLVERS), default="lm", show_default=True),
        click.option("--max-iter", "max_iter", type=integer_range(1, MAX_ITERATIONS),
                     default=None, help="Iteration budget (default: 50; 200 with a robust "
                     "--loss)."),
        click.option("--ftol", type=POSITIVE, default=1e-10, show_default=True),
        click.option("--xtol", type=POSITIVE, default=1e-10, show_default=True),
        click.option("--loss", type=click.Choice(LOSSES), default="linear", show_default=True),
        click.option("--f-scale", "f_scale", type=POSITIVE, default=1.0, show_default=True,
                     help="Robust loss scale, in standard deviations."),
        click.option("--fix", multiple=True, help="Keep parameter NAME at its start value."),
        click.option("--set", "assignments", multiple=True,
                     help="NAME=VALUE: start/nominal value (mm or rad; a compliance c1..cN "
                          "in urad/Nm, um/N for a prismatic joint; a joint gain gain1..gainN "
                          "in ppm)."),
        click.option("--sigma-pos", "sigma_pos", type=SIGMA_POSITION_MM, default=0.05,
                     show_default=True,
                     help="Position sigma (mm) where the file has no sx, sy, sz."),
        click.option("--sigma-rot", "sigma_rot", type=SIGMA_ROTATION_MRAD, default=0.25,
                     show_default=True,
                     help="Orientation sigma (mrad) where the file has no sgx, sgy, sgz."),
        click.option("--markers", "markers_text", default=None,
                     help="Marker columns to use, e.g. 1 or 1,2,3,4 (default: all)."),
        click.option("--variance-factor", type=click.Choice(VARIANCE_FACTORS), default="auto",
                     show_default=True,
                     help="a-posteriori unless the file gives per-row sigmas (auto)."),
        click.option("--outlier-threshold", type=POSITIVE, default=4.0, show_default=True,
                     help="Standardized residual above which a pose is a suspected outlier."),
        click.option("--no-report/--report", default=False, help="Do not write report.html."),
        click.option("--parameter-selection", type=click.Choice(["qr", "press"]), default="qr",
                     show_default=True,
                     help="qr: every identifiable parameter of --model; press: start from the "
                          "offsets model and add --model's parameters while the "
                          "leave-one-pose-out error (PRESS) of the identification data drops."),
    ]
    for decorator in reversed(decorators):
        function = decorator(function)
    return joint_gains_option(compliance_options(function))


def options_of(robot, measured, model, solver, max_iter, ftol, xtol, loss, f_scale, fix,
               assignments, variance_factor, outlier_threshold, compliance_text, payload_text,
               gravity_text, joint_gains_text: str = "none") -> IdentifyOptions:
    """The IdentifyOptions of the identification, compliance and joint-gain options, the
    names of --fix and --set checked in the parameter space of ``measured`` (with the
    compliances c1..cN when --compliance is on, the gains gain1..gainN with --joint-gains)."""
    compliance = compliance_options_of(compliance_text, payload_text, gravity_text,
                                       measured=True)
    gains = compliance_joints(joint_gains_text, "joint_gains")
    space = ParameterSpace.build(robot.chain, measured.fitted_marker_ids,
                                 gravity_model(robot, compliance, warn=False),
                                 measured.payloads, joint_gains=gains != "none")
    return replace(build_options(space, model, solver, max_iter, ftol, xtol, loss, f_scale,
                                 fix, assignments, variance_factor, outlier_threshold,
                                 compliance), joint_gains=gains)


def build_options(space, model, solver, max_iter, ftol, xtol, loss, f_scale, fix, assignments,
                  variance_factor, outlier_threshold,
                  compliance: ComplianceOptions | None = None) -> IdentifyOptions:
    """IdentifyOptions from the command line's identification options (``assignments``:
    NAME=VALUE in the file units); a name in ``fix`` that ``space`` lacks raises
    UnknownParameter."""
    try:
        fixed_indices(space, fix)
    except UnknownParameter as exc:
        if "," not in exc.name:
            raise
        example = " ".join(f"--fix {name}" for name in
                           [n.strip() for n in exc.name.split(",") if n.strip()][:2])
        raise InputError(f"--fix names an unknown parameter '{exc.name}'; --fix takes one name "
                         f"and is repeated once per name ({example}); expected names among "
                         f"{', '.join(exc.valid)}") from None
    if loss == "linear":
        warn_of_options_without_effect(("f_scale",), "with --loss linear (plain least "
                                       "squares; a robust --loss takes it)")
    return IdentifyOptions(
        compliance=ComplianceOptions() if compliance is None else compliance,
        model=model,
        solver=SolverSettings(solver=solver, max_iterations=max_iter or 0, ftol=ftol, xtol=xtol,
                              loss=loss, f_scale=f_scale),
        fixed=tuple(fix), start=parse_settings(space, assignments),
        variance_factor=variance_factor, outlier_threshold=outlier_threshold)


def read_inputs(robot, measurements_path, validate_path, length_unit, sigma_pos, sigma_rot,
                markers_text, check_limits=True):
    """The measurements and the optional validation data (sigmas given in mm, mrad)."""
    sigmas = (stated_sigma_position_m(sigma_pos), mrad_to_rad(sigma_rot))
    measured = read_measurements(measurements_path, robot.chain, length_unit, *sigmas,
                                 parse_markers(markers_text), check_limits)
    warn_of_unread_payload_columns(measured)
    validation = None
    if validate_path is not None:
        fitted = list(measured.fitted_marker_ids)
        validation = read_measurements(
            validate_path, robot.chain, length_unit, *sigmas, fitted or None, check_limits,
            markers_named=f"the identification's markers {', '.join(map(str, fitted))}",
            held_out=True)
        warn_of_unread_payload_columns(validation)
    warn_of_unused_sigmas(measured, validation)
    return measured, validation


def stated_sigma_position_m(sigma_pos: float) -> float | None:
    """--sigma-pos (mm) in m where it was given (typed, or set by the config file); None at
    its default, which the data then take as not stated (``MeasurementSet.sigmas_stated``)."""
    return mm_to_m(sigma_pos) if option_stated("sigma_pos") else None


def warn_of_unused_sigmas(*datasets: MeasurementSet | None) -> None:
    """A warning when --sigma-pos or --sigma-rot, typed, applies to none of ``datasets``: each
    file gives per-row sigmas (sx, sy, sz; sgx, sgy, sgz), or (--sigma-rot) holds positions
    only."""
    read = [d for d in datasets if d is not None]
    if all(d.source_table is not None and d.source_table.has("sx") for d in read):
        warn_of_options_without_effect(("sigma_pos",), "where the file gives each row's "
                                       "sigmas (sx, sy, sz)")
    if all(d.kind is MeasurementKind.POSITION for d in read):
        warn_of_options_without_effect(("sigma_rot",), "on position data (no orientations)")
    elif all(d.kind is MeasurementKind.POSITION or (
            d.source_table is not None and d.source_table.has("sgx")) for d in read):
        warn_of_options_without_effect(("sigma_rot",), "where the file gives each row's "
                                       "sigmas (sgx, sgy, sgz)")


def frame_options(function):
    """Adds --registration and --base-known (which frame the measurements are in) to a command."""
    function = click.option("--base-known/--no-base-known", default=False,
                            help="The measurements are already in the robot frame (no "
                                 "registration needed, base not identified).")(function)
    return click.option("--registration", "registration_path", default=None,
                        type=click.Path(dir_okay=False),
                        help="JSON from 'calibkit register': expresses the measurements in "
                             "the robot frame. Without it (and without --base-known) the "
                             "base frame is identified.")(function)


def registration_of(registration_path: str | None) -> Registration | None:
    """robot_T_measurement from --registration, if given (:func:`load_registration`: the
    frame and the file's covariance)."""
    return None if registration_path is None else load_registration(registration_path)


@click.command("identify", cls=CalibkitCommand)
@robot_options
@length_unit_option
@click.option("--measurements", "measurements_path", required=True,
              type=click.Path(dir_okay=False), help="Measurement CSV (docs/interface.md).")
@click.option("--validate", "validate_path", default=None, type=click.Path(dir_okay=False),
              help="Held-out measurement CSV for the rms_* blocks.")
@click.option("--validate-payload", "validate_payload_text", default=None,
              help="Payload the --validate poses were measured with, when not --payload's: "
                   "KG[,X,Y,Z], mass in kg and centre of mass in the tip frame in mm (a "
                   "second payload session; needs --compliance).")
@frame_options
@identification_options
@click.option("--out", "out_dir", required=True, type=click.Path(file_okay=False))
def identify_command(robot_spec, base, tip, length_unit, ignore_joint_limits, measurements_path,
                     validate_path, validate_payload_text,
                     registration_path, base_known, model, solver, max_iter, ftol, xtol, loss,
                     f_scale, fix, assignments, sigma_pos, sigma_rot, markers_text,
                     variance_factor, outlier_threshold, no_report, parameter_selection,
                     joint_gains_text, compliance_text, payload_text, gravity_text, out_dir):
    """Identify the geometric parameters (and joint compliances, joint gains) from measured
    poses or marker positions."""
    read = input_files(robot_spec, measurements_path, validate_path, registration_path)
    check_output_folder("out", out_dir, ALWAYS_WRITTEN, read, other_runs=FOLDER_NAMES)
    validation_payload_kg, validation_com_tip_m = validation_payload_of(validate_payload_text)
    robot = load_robot(robot_spec, base, tip)
    measured, validation = read_inputs(robot, measurements_path, validate_path, length_unit,
                                       sigma_pos, sigma_rot, markers_text,
                                       not ignore_joint_limits)
    options = options_of(robot, measured, model, solver, max_iter, ftol, xtol, loss, f_scale,
                         fix, assignments, variance_factor, outlier_threshold, compliance_text,
                         payload_text, gravity_text, joint_gains_text)
    with progress_bar("PRESS selection", None, "fit") if parameter_selection == "press" \
            else nullcontext(None) as advance:
        calibration = identify(robot, measured, options,
                               registration=registration_of(registration_path),
                               base_known=base_known, validation=validation,
                               validation_payload_mass_kg=validation_payload_kg,
                               validation_payload_com_tip_m=validation_com_tip_m,
                               parameter_selection=parameter_selection, progress=advance,
                               check_joint_limits=not ignore_joint_limits)
    inputs = {role: path for role, path in (("measurements", measurements_path),
                                            ("validation", validate_path),
                                            ("registration", registration_path)) if path}
    calibration.save(out_dir, inputs, report=not no_report, protected=tuple(read),
                     wording=command_line_wording)
    click.echo(f"identified {len(calibration.result.free)} parameters of {robot.name} "
               f"({model}) from {len(measured)} poses; wrote {out_dir}")


@click.command("identifiability", cls=CalibkitCommand)
@robot_options
@click.option("--model", type=click.Choice(MODELS), default="thesis", show_default=True)
@measure_options
@click.option("--poses", default=60, show_default=True, type=integer_range(2, 100_000),
              help="Random configurations for the QR analysis.")
@click.option("--seed", default=0, show_default=True, type=INTEGER)
@click.option("--identify-base/--base-known", default=False, show_default=True,
              help="Data in a measurement frame of their own (identify without "
                   "--registration or --base-known): the six base parameters join the model; "
                   "--base-known: data in the robot frame (the thesis's Table 4.1).")
@click.option("--out", "out_path", default=None, type=click.Path(dir_okay=False),
              help="CSV with name, status.")
@compliance_options
@joint_gains_option
def identifiability_command(robot_spec, base, tip, model, measure, marker_offsets, poses,
                            seed, identify_base, out_path, compliance_text, payload_text,
                            gravity_text, joint_gains_text):
    """Table 4.1 for any robot, model and measurement type."""
    inputs = input_files(robot_spec)
    refuse_overwriting_inputs({"out": out_path}, inputs)  # before the table is printed
    robot = load_robot(robot_spec, base, tip)
    space, result = identifiability(
        robot, model, MeasurementKind(measure), marker_offsets_m(measure, marker_offsets), poses,
        seed, compliance_options_of(compliance_text, payload_text, gravity_text),
        identify_base=identify_base, joint_gains=joint_gains_text)
    frame = ", base identified" if identify_base else ""
    click.echo(format_layout(space, result, f"{robot.name}, model {model}, {measure} "
                                            f"measurements{frame} ({poses} random poses, "
                                            f"seed {seed})"))
    on_axes = trailing_axes(robot.chain, robot.chain.table.nominal(), np.zeros((1, 3)), 1e-9) \
        if measure == "position" and not marker_offsets else ()
    if len(on_axes) == 1:
        echo_warning(f"the default marker, the origin of the tip frame, is on joint "
                     f"{on_axes[0]}'s axis, so that joint's link is not seen; give "
                     "--marker X,Y,Z (mm, tip frame) where the markers are")
    elif on_axes:
        echo_warning(f"the default marker, the origin of the tip frame, is on the axes of "
                     f"{joints_phrase(on_axes)}, so "
                     "those joints do not move it and their offsets are not seen; give "
                     "--marker X,Y,Z (mm, tip frame) where the markers are")
    if out_path is not None:
        rows = [[p.name, result.status(i)] for i, p in enumerate(space.table)]
        write_text_atomic(out_path, format_csv(["name", "status"], rows), inputs=inputs)
    return identifiability_rows(space, result)


