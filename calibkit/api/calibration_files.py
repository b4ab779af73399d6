"""The output folder of a :class:`~calibkit.api.calibration.Calibration`: parameters.csv/
.json/.yaml (the robot's own chain, a guessed base folded into base_*), summary.json,
calibrated.urdf, report.html, and for a selection selected.csv, validation.csv, table65.csv.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from calibkit.export.compliance_companion import COMPANION_NAME, compliance_companion
from calibkit.identification.accuracy import RMS_ROWS, rms_report
from calibkit.identification.problem import CalibrationProblem
from calibkit.identification.summary import identification_summary, seconds_summary
from calibkit.identification.tip_orientation import tip_orientation_rms
from calibkit.io.atomic import write_folder
from calibkit.io.csv_table import format_csv, format_number
from calibkit.io.files import arrays_sha256, describe_inputs
from calibkit.io.json_files import json_text
from calibkit.io.measurements_csv import format_measurements
from calibkit.io.parameter_export import parameter_document, parameters_json, parameters_yaml
from calibkit.io.parameters_csv import format_parameters, is_arm_link
from calibkit.measurements import MeasurementSet
from calibkit.report.figures import identification_figures, position_error_norms_mm
from calibkit.report.html import identification_report
from calibkit.robots.registry import user_urdf
from calibkit.units import m_to_mm, mm_to_m

if TYPE_CHECKING:
    from calibkit.api.calibration import Calibration
    from calibkit.selection.select import SelectionSettings

# the files every identify or calibrate run writes, and every file such a folder can hold
# (a previous run's folder may be replaced; the others go with it)
ALWAYS_WRITTEN = ("parameters.csv", "parameters.json", "parameters.yaml", "summary.json",
                  "calibrated.urdf")
FOLDER_NAMES = ("parameters.csv", "parameters.json", "parameters.yaml", "summary.json",
                "calibrated.urdf", COMPANION_NAME, "report.html", "selected.csv",
                "validation.csv", "table65.csv")

RMS_BEFORE_MEANS = ("the nominal robot with only its set-up fitted to the identification "
                    "poses (the base frame when it is identified, the marker offsets)")


def frame_summary(calibration: Calibration) -> dict:
    """How the measurement frame was handled, and the closed-form start of base and markers."""
    prepared = calibration.run.prepared
    base = prepared.guess.measurement_T_robot
    tool = prepared.guess.tip_T_tool
    return {"base_frame": "identified" if prepared.identify_base else "given",
            "base_initial_guess": {"translation_mm": m_to_mm(base.translation).tolist(),
                                   "rpy_rad": pin.rpy.matrixToRpy(base.rotation).tolist()},
            "marker_initial_guess_mm": m_to_mm(prepared.guess.marker_offsets).tolist(),
            # the measured frame on the tip frame, when it is another (the tool's start)
            "tool_initial_guess": None if tool is None else {
                "translation_mm": m_to_mm(tool.translation).tolist(),
                "rpy_rad": pin.rpy.matrixToRpy(tool.rotation).tolist()}}


def _evaluated(calibration: Calibration) -> tuple[MeasurementSet, MeasurementSet | None]:
    """(identification data, validation data) as the summary evaluates them."""
    run = calibration.run
    if calibration.selection_settings is None:
        return run.prepared.measurements, calibration.validation
    return calibration.identification_data, calibration.validation_data


def recorded_inputs(calibration: Calibration, given: dict[str, str]) -> dict[str, str]:
    """{role: path} of the run's input files: those it knows itself (measurement and
    validation sets read from a file, a URDF the user named), then ``given`` (what it
    cannot know, such as a registration file; a role given replaces the one found)."""
    found: dict[str, str] = {}
    for role, data in (("measurements", calibration.measurements),
                       ("validation", calibration.validation)):
        if data is not None and data.source_table is not None and Path(data.source).is_file():
            found[role] = data.source
    urdf = user_urdf(calibration.robot)
    if urdf is not None:
        found["robot"] = str(urdf)
    return {**found, **given}


# what the SHA-256 of a measurement set given in memory is of (summary.json's inputs)
IN_MEMORY_SHA256_OF = ("joints, positions, rotations, sigma_position, sigma_rotation: float64 "
                       "little-endian bytes, SI, one after the other (an absent one left out)")


def measurement_set_sha256(data: MeasurementSet) -> str:
    """The fingerprint of a measurement set given in memory: :data:`IN_MEMORY_SHA256_OF`."""
    return arrays_sha256((data.joints, data.positions, data.rotations, data.sigma_position,
                          data.sigma_rotation))


def in_memory_inputs(calibration: Calibration, recorded: dict[str, str]
                     ) -> dict[str, dict[str, str]]:
    """{role: {"source", "sha256", "sha256_of"}} of the measurement and validation sets that
    came from no file (built from arrays, or from a file since changed; ``recorded``: the
    roles with a file), so that a run's summary names its data as a file's run does."""
    found = {}
    for role, data in (("measurements", calibration.measurements),
                       ("validation", calibration.validation)):
        if data is not None and role not in recorded:
            found[role] = {"source": data.source, "sha256": measurement_set_sha256(data),
                           "sha256_of": IN_MEMORY_SHA256_OF}
    return found


def selection_settings_summary(settings: SelectionSettings) -> dict:
    """summary.json's ``selection.settings``: ``settings.record()``, as select's JSON
    records them."""
    return settings.record()


def _calibration_loads(calibration: Calibration) -> dict[int, tuple[float, float]] | None:
    """The range of load over the calibration poses of each joint whose compliance was not
    identified (chain joint, 0-based -> (low, high), Nm or N), None for a geometric
    calibration."""
    compliance = calibration.joint_compliance()
    if compliance is None:
        return None
    return dict(zip(compliance.unidentified, compliance.calibration_loads))


def calibration_summary(calibration: Calibration, inputs: dict[str, str]) -> dict:
    """summary.json: the identification's summary, then the set-up, the selection (if any)
    and the calibrated URDF's frame names."""
    run, result = calibration.run, calibration.result
    identification, validation = _evaluated(calibration)
    summary = identification_summary(calibration.robot.name, result, identification,
                                     validation, calibration.options, before=run.before,
                                     validation_space=calibration.held_out_space)
    # the payload the held-out poses were evaluated with (null: no held-out poses, or rigid)
    summary["validation_payload"] = calibration.validation_payload_record
    summary["rms_before_means"] = RMS_BEFORE_MEANS
    if calibration.selection_settings is not None:  # both roles are lines of one file
        summary["lines_seeing_no_marker_identification"] = list(
            calibration.measurements.lines_seeing_no_marker)
    check = calibration.complete_model_check
    if summary.get("model_error") is not None:
        summary["model_error"]["complete_model"] = None if check is None else check.summary()
        serial = result.serial_correlation
        summary["model_error"]["serial_correlation"] = None if serial is None else \
            serial.summary()
        if check is not None and check.selected:  # PRESS: its own warning, and the evidence
            rms = calibration.press_step_held_out_rms_mm
            summary["model_error"]["complete_model"].update(
                warning=calibration.press_left_out_warning,
                held_out_position_rms_mm=None if rms is None else {"fit": rms[0],
                                                                   "step": rms[1]})
    tilt = calibration.gravity_tilt_check
    if summary.get("compliance") is not None:
        summary["compliance"]["gravity_tilt_check"] = None if tilt is None else tilt.summary()
        if tilt is not None and tilt.warning is not None:  # a compliance's warning too
            summary["compliance"]["warnings"] = [*summary["compliance"]["warnings"],
                                                 tilt.warning]
    outliers = calibration.validation_outliers
    summary["validation_outliers"] = None if outliers is None else outliers.summary()
    extrapolated = calibration.extrapolation
    summary["extrapolation"] = None if extrapolated is None else extrapolated.summary()
    split = calibration.validation_by_range
    if summary["extrapolation"] is not None and split is not None:
        summary["extrapolation"].update(split)
    summary["warnings"] = list(calibration.warnings)  # as the command line prints them
    files = recorded_inputs(calibration, inputs)
    summary["inputs"] = {**describe_inputs(files), **in_memory_inputs(calibration, files)}
    summary.update(frame_summary(calibration))
    if result.space.marker_ids:  # marker data: the coordinates held at their start
        summary["held_markers"] = [held.summary() for held in calibration.held_markers]
    summary["parameter_selection"] = calibration.parameter_selection
    if run.selection is not None and calibration.selection_settings is not None:
        lines = calibration.measurements.line_numbers
        summary["selection"] = {"rows": run.identification_rows,
                                # the selected poses' file lines (rows skip the lines that
                                # saw no marker)
                                "lines": [int(lines[i]) for i in run.identification_rows],
                                "index": run.selection.indices,
                                "history": [asdict(step) for step in run.selection.run.history],
                                "seconds": run.selection.seconds,
                                "method": calibration.selection_settings.method,
                                "settings": {**selection_settings_summary(
                                    calibration.selection_settings),
                                    # what ran: a negligible prior's refinement is skipped
                                    "robust_refinement": run.selection.robust is not None}}
        if run.selection.robust is not None:
            summary["selection"]["robust"] = run.selection.robust
        repeated = calibration.repeated_validation_rows
        if repeated:
            summary["selection"]["validation_rows_repeating_selected_joints"] = list(repeated)
        summary["seconds"] = seconds_summary(result, run.selection.seconds["total"])
    urdf = calibration.to_urdf()
    summary["calibrated_urdf"] = {"base_link": urdf.base_link, "tip_link": urdf.tip_link,
                                  "measurement_frame": urdf.measurement_frame,
                                  "tool_frame": urdf.tool_frame,
                                  "marker_frames": list(urdf.marker_frames),
                                  # since 0.2.26: what the URDF cannot hold (null: nothing)
                                  "joint_gains_left_out": calibration.joint_gains_in_urdf_note()}
    return summary


def table65(calibration: Calibration) -> str | None:
    """Table 6.5 layout: RMS of each component before and after, on the validation poses."""
    validation = calibration.validation_data
    if validation is None:
        return None
    problem = CalibrationProblem(calibration.held_out_space, validation)
    before = rms_report(problem, calibration.run.before)
    after = rms_report(problem, calibration.result.estimate)
    return format_csv(["component", "initial", "after"], [
        [label, format_number(before[key]), format_number(after[key])]
        for key, label in RMS_ROWS if key in before])


def split_csv(calibration: Calibration, rows: list[int]) -> str:
    """The measurement rows ``rows``: the input file's own lines (every column kept) when
    the data came from a file, else the measurement CSV format."""
    data = calibration.measurements
    table = data.source_table
    if table is None:
        return format_measurements(data.subset(rows), calibration.robot.chain)
    # the file's row of each pose by its line (a line that saw no marker is no pose)
    row_of_line = {table.line_number(i): i for i in range(len(table))}
    return format_csv(list(table.header),
                      [list(table.rows[row_of_line[data.line_numbers[i]]]) for i in rows])


def _nominal_column(calibration: Calibration) -> np.ndarray:
    """parameters.csv's ``nominal``: the robot's own for the arm's links 1..N (a --set value
    there had become the file's nominal, which every later reader refused as another
    robot's), the start for the set-up's (base, tool, markers: guessed or set)."""
    nominal = np.array(calibration.start_values, dtype=float)
    for k, parameter in enumerate(calibration.space.table):
        if is_arm_link(parameter.link):
            nominal[k] = parameter.nominal
    return nominal


def _unexplained_position_rms_m(calibration: Calibration) -> float | None:
    """The position error the fit leaves per point (m; ``model_error``'s
    ``unexplained_position_rms_mm``), None where not known."""
    indicator = calibration.result.model_error
    if indicator is None or indicator.unexplained_position_rms_mm is None:
        return None
    return mm_to_m(indicator.unexplained_position_rms_mm)


def calibration_files(calibration: Calibration, inputs: dict[str, str],
                      report: bool = True,
                      wording: Callable[[str], str] | None = None) -> dict[str, str]:
    """{file name: text} of the output folder; ``wording`` rewrites each warning of
    summary.json and the report (the command line's: its options' flags for the API's
    argument names)."""
    result = calibration.result
    summary = calibration_summary(calibration, inputs)
    if wording is not None:
        summary["warnings"] = [wording(text) for text in summary["warnings"]]
        if summary.get("compliance"):
            summary["compliance"]["warnings"] = [
                wording(text) for text in summary["compliance"].get("warnings") or []]
    space = calibration.space
    parameters = format_parameters(space.table.with_nominal(_nominal_column(calibration)),
                                   calibration.values, calibration.std_error, calibration.status())
    document = parameter_document(calibration.robot.name, calibration.robot.chain, space.table,
                                  calibration.values, result.model,
                                  calibration.compliance_setup, calibration.status(),
                                  calibration.run.prepared.identify_base,
                                  tip_orientation_rms(calibration.tip_orientation_std_rad),
                                  _calibration_loads(calibration), calibration.joint_range,
                                  calibration.parameter_covariance,
                                  calibration.registration is not None,
                                  _unexplained_position_rms_m(calibration),
                                  calibration.tip_orientation_turns,
                                  None if result.model_error is None else
                                  (result.model_error.ratio, result.model_error.sigmas_stated),
                                  () if result.compliance is None
                                  else result.compliance.payload_sessions)
    files = {"parameters.csv": parameters, "parameters.json": parameters_json(document),
             "parameters.yaml": parameters_yaml(document), "summary.json": json_text(summary),
             "calibrated.urdf": calibration.to_urdf().text}
    companion = compliance_companion(result)
    if companion is not None:
        files[COMPANION_NAME] = companion
    run = calibration.run
    if calibration.selection_settings is not None:
        files["selected.csv"] = split_csv(calibration, run.identification_rows)
        files["validation.csv"] = split_csv(calibration, run.validation_rows)
        table = table65(calibration)
        if table is not None:
            files["table65.csv"] = table
    if report:
        identification, validation = _evaluated(calibration)
        evaluated = CalibrationProblem(result.space, identification) if validation is None \
            else CalibrationProblem(calibration.held_out_space, validation)
        figures = identification_figures(
            summary, parameters, position_error_norms_mm(evaluated, run.before),
            position_error_norms_mm(evaluated, result.estimate), calibration.extrapolation)
        files["report.html"] = identification_report(summary, parameters, figures)
    return files


def save_calibration(calibration: Calibration, out_dir: str | Path, inputs: dict[str, str],
                     report: bool = True, protected=(),
                     wording: Callable[[str], str] | None = None) -> dict:
    """Write the folder whole or not at all (warnings in ``wording``: calibration_files);
    returns the summary written."""
    files = calibration.files(inputs, report, wording)
    write_folder(out_dir, files, [*inputs.values(), *protected, calibration.robot.urdf_path],
                 option="out_dir", names=FOLDER_NAMES)
    import json

    return json.loads(files["summary.json"])
