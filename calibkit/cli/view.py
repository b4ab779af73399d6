"""``calibkit view``: the meshcat scene, live or as a static self-contained HTML file."""

from __future__ import annotations

import re
import signal
from collections import Counter
from pathlib import Path

import click
import numpy as np

from calibkit.cli.command import CalibkitCommand
from calibkit.cli.compliance_options import payload_options
from calibkit.cli.errors import echo_warning, flag_of, one_line
from calibkit.cli.interrupts import SIGNALS, Interrupted
from calibkit.cli.options import (
    input_files,
    joint_compliance_of,
    length_unit_option,
    parameters_option,
    parse_markers,
    parse_triple,
    robot_options,
    warn_of_options_without_effect,
)
from calibkit.cli.types import POSITIVE
from calibkit.errors import InputError
from calibkit.io.atomic import refuse_overwriting_inputs, write_text_atomic
from calibkit.io.csv_table import CsvTable
from calibkit.io.json_files import read_json
from calibkit.io.parameters_csv import identified_base_rows, parameters_table
from calibkit.io.parameters_record import record_path
from calibkit.measurements import lines_left_out_warning, measurements_from_table
from calibkit.robots.registry import load_robot
from calibkit.units import mm_to_m

ANIMATION_ROWS = 60  # without --selection, the animation goes through the first rows
_OPTION = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)`")


@click.command("view", cls=CalibkitCommand)
@robot_options
@parameters_option
@length_unit_option
@click.option("--measurements", "measurements_path", default=None,
              type=click.Path(dir_okay=False),
              help="Measurement CSV (in the robot's frame, or give --registration).")
@click.option("--registration", "registration_path", default=None,
              type=click.Path(dir_okay=False),
              help="JSON from 'calibkit register': the measurements are in the tracker frame; "
                   "draw them in the robot frame.")
@click.option("--joints", "joints_path", default=None, type=click.Path(dir_okay=False),
              help="Joints CSV (q1..qN, as for fk), e.g. candidate poses: show the calibrated "
                   "tip at each and animate the robot through them (no measurements).")
@click.option("--markers", "markers_text", default=None)
@click.option("--selection", "selection_path", default=None, type=click.Path(dir_okay=False),
              help="JSON with 'rows' (from select), or the summary.json of calibrate or "
                   "simulate: animate through its selected poses.")
@click.option("--sensor", default=None, help="Sensor X,Y,Z (mm, in the scene's frame) to draw.")
@click.option("--beam-radius", "beam_radius_mm", type=POSITIVE,
              default=None, help="Draw the beams from the sensor to the measured points, red "
                                 "where the robot blocks a capsule of this radius (mm).")
@click.option("--error-scale", type=POSITIVE, default=100.0,
              show_default=True, help="Error vectors are drawn this many times longer.")
@click.option("--html", "html_path", default=None, type=click.Path(dir_okay=False),
              help="Write a static, self-contained HTML file instead of a live viewer.")
@click.option("--host", default="127.0.0.1", show_default=True,
              help="Address the live viewer listens on; it has no authentication, so any "
                   "other than this machine's loopback is reachable by anyone on that network.")
@payload_options
def view_command(robot_spec, base, tip, parameters_path, length_unit, ignore_joint_limits,
                 measurements_path, registration_path, joints_path, markers_text,
                 selection_path, sensor, beam_radius_mm, error_scale, html_path, host,
                 payload_text, gravity_text):
    """Meshcat scene: nominal (ghost) and calibrated robot, measured/predicted frames."""
    from calibkit.cli.kinematics import joint_gains_of
    from calibkit.io.columns import read_joints
    from calibkit.io.parameters_csv import read_parameters, read_values_by_name
    from calibkit.io.parameters_record import read_record
    from calibkit.io.registration_json import read_registration
    from calibkit.visual.live_server import is_loopback
    from calibkit.visual.scene import SceneInputs, record_scene
    from calibkit.workflows.prepare import check_length_scale, in_robot_frame

    input_paths = input_files(robot_spec, measurements_path, selection_path,
                              registration_path, joints_path, parameters=parameters_path)
    refuse_overwriting_inputs({"html": html_path}, input_paths)
    if measurements_path is not None and joints_path is not None:
        raise InputError("--measurements and --joints both give the poses; give one of them")
    if registration_path is not None and measurements_path is None:
        raise InputError("--registration needs --measurements (it says where they are)")
    if measurements_path is None:
        warn_of_options_without_effect(("markers_text", "error_scale"), "without "
                                       "--measurements (the measured points they are for)")
    if html_path is not None:
        warn_of_options_without_effect(("host",), "with --html (a file, no live viewer)")
    elif not is_loopback(host):
        echo_warning(f"the live viewer listens on {host} without authentication: "
                     "anyone who can reach this address can open the scene")
    robot = load_robot(robot_spec, base, tip)
    values = robot.chain.table.nominal() if parameters_path is None else \
        read_parameters(parameters_path, robot.chain.table)
    measurements, offsets, joints, rows = None, None, None, ()
    if measurements_path is not None:
        table = CsvTable.read(measurements_path)
        measurements = measurements_from_table(table, robot.chain, length_unit,
                                               markers=parse_markers(markers_text),
                                               check_joint_limits=not ignore_joint_limits)
        check_length_scale(robot, measurements)  # as identify does: mm read as m, or m as mm
        left_out = lines_left_out_warning(measurements)
        if left_out is not None:
            echo_warning(left_out)
        if registration_path is not None:
            measurements = in_robot_frame(measurements, read_registration(registration_path))
        if parameters_path is not None and measurements.kind.value == "position":
            found = read_values_by_name(parameters_path, [
                f"marker{k}_{a}" for k in measurements.marker_ids for a in "xyz"])
            offsets = None if found is None else np.array(found).reshape(-1, 3)
        rows = tuple(range(min(len(measurements), ANIMATION_ROWS)))
    joints_lines = ()  # the joints file's lines, for a selection's
    if joints_path is not None:
        joints_table = CsvTable.read(joints_path)
        joints = read_joints(joints_table, robot.chain, length_unit, not ignore_joint_limits)
        joints_lines = tuple(joints_table.line_number(i) for i in range(len(joints_table)))
        rows = tuple(range(min(len(joints), ANIMATION_ROWS)))
    if selection_path is not None:
        if measurements is None and joints is None:
            raise InputError("--selection needs --measurements or --joints")
        if joints is None:
            rows = _selection_rows(selection_path, len(measurements),
                                   measurements.line_numbers)
        else:
            rows = _selection_rows(selection_path, len(joints), joints_lines, "--joints")
    if beam_radius_mm is not None and (sensor is None or measurements is None):
        raise InputError("--beam-radius needs --sensor and --measurements")
    record = read_record(parameters_path, robot.chain.joint_names)
    unknown_frame = _unknown_frame_warning(parameters_path)
    if unknown_frame is not None:
        echo_warning(unknown_frame)
    inputs = SceneInputs(robot=robot, calibrated_values=values, measurements=measurements,
                         compliance=joint_compliance_of(robot, parameters_path, payload_text,
                                                        gravity_text, record,
                                                        orientations=False)[0],
                         joint_gains=joint_gains_of(robot, parameters_path),
                         base_identified=record.base_identified is not False,
                         marker_offsets_m=offsets, error_scale=error_scale,
                         sensor_m=None if sensor is None else mm_to_m(parse_triple(sensor,
                                                                                  "--sensor")),
                         animation_rows=rows,
                         beam_radius_m=None if beam_radius_mm is None else mm_to_m(beam_radius_mm),
                         joints=joints)
    window, drawn = record_scene(inputs)
    for note in drawn["notes"]:
        echo_warning(_with_flags(note))
    if "beams" in drawn:
        click.echo(f"beams: {drawn['beams_blocked']} of {drawn['beams']} blocked")
    if html_path is not None:
        write_text_atomic(html_path, window.html(f"calibkit: {robot.name}"), option="html",
                          inputs=input_paths)
        click.echo(f"wrote {html_path}")
        return
    _serve(window.tree, host)


def _serve(tree, host: str) -> None:
    """Serve the recorded scene live until Ctrl-C, SIGTERM or SIGHUP (then raise
    :class:`calibkit.cli.Interrupted` as the signal handlers of calibkit.cli do); the ports
    are closed on every way out."""
    from calibkit.visual.live_server import LiveViewer

    try:
        viewer = LiveViewer(tree, host)
    except OSError as exc:  # includes socket.gaierror for a name that does not resolve
        raise InputError(f"--host {host}: cannot listen there ({exc.strerror or exc})") \
            from None
    try:
        click.echo(f"meshcat scene at {viewer.url} (Ctrl-C to stop)")
        stopped_by = viewer.serve_forever(stop_signals=tuple(
            signum for signum in SIGNALS if signal.getsignal(signum) != signal.SIG_IGN))
    finally:
        viewer.close()
    if stopped_by is not None:
        raise Interrupted(stopped_by)


def _with_flags(text: str) -> str:
    """A library note for the command line: backticked API options shown as their flags."""
    return one_line(_OPTION.sub(lambda m: flag_of(m.group(1)), text))


def _unknown_frame_warning(parameters_path: str | None) -> str | None:
    """The warning for a fit's parameters.csv (base rows identified) without the
    parameters.json that says in which frame its base is: the scene draws it as a
    calibration that identified its base (the tracker's frame), which a registered or
    base-known complete fit is not; None otherwise."""
    if parameters_path is None or record_path(parameters_path).exists() or \
            not identified_base_rows(parameters_table(parameters_path)):
        return None
    return (f"{parameters_path}: no parameters.json beside it, so calibkit does not know "
            "whether its base_* rows (identified, I) place the base in the tracker's frame (a "
            "calibration that identified its base) or only correct it in the robot's (the "
            "complete model with --registration or --base-known): the scene draws the first; "
            "keep parameters.json beside parameters.csv")


def _selection_rows(path: str, n: int, line_numbers: tuple[int, ...] = (),
                    rows_of: str = "--measurements") -> tuple[int, ...]:
    """The 0-based rows of a selection JSON (``rows``; ``selection.rows`` of a calibrate
    summary, ``selected_rows`` of a simulate summary); a calibrate summary's
    ``selection.lines`` (file lines) where given, found among ``line_numbers`` (those of the
    rows): its rows skip the lines that saw no marker. ``rows_of``: the option whose file's
    ``n`` rows they are."""
    if Path(path).suffix.lower() == ".csv":  # calibrate's selected.csv, select's sel.csv
        raise InputError("a CSV file, not a selection: give the .json beside select's CSV "
                         "(sel.csv -> sel.json) or the summary.json of calibrate or simulate",
                         file=path)
    document = read_json(path)
    rows = None
    if isinstance(document, dict):
        rows = document.get("rows", document.get("selected_rows"))
        if rows is None and isinstance(document.get("selection"), dict):
            rows = document["selection"].get("rows")
            lines = document["selection"].get("lines")
            if isinstance(lines, list) and line_numbers and all(
                    isinstance(v, int) and not isinstance(v, bool) for v in lines):
                row_of = {line: k for k, line in enumerate(line_numbers)}
                missing = [line for line in lines if line not in row_of]
                if missing:
                    raise InputError(f"selection line {missing[0]} is no row of the file "
                                     "viewed (another file's selection?)", file=path)
                rows = [row_of[line] for line in lines]
    if not isinstance(rows, list):
        raise InputError("expected a JSON object with a list 'rows' (or a summary's "
                         "'selection.rows' or 'selected_rows')", file=path)
    if not rows:
        raise InputError("'rows' is empty; a selection needs at least one row", file=path)
    for value in rows:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"'rows' must hold whole row numbers, got {value!r}", file=path)
        if not 0 <= value < n:
            raise InputError(f"row {value} is not a row of the {rows_of} file (0..{n - 1}: "
                             "another file's selection?)", file=path)
    twice = sorted(r for r, count in Counter(rows).items() if count > 1)
    if twice:
        raise InputError(f"'rows' lists row {twice[0]} more than once (a selection names each "
                         "pose once)", file=path)
    return tuple(rows)
