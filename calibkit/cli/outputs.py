"""Writing the outputs of identify/calibrate into a folder, all or nothing."""

from __future__ import annotations

import json

from calibkit.identification.identify import IdentificationResult, IdentifyOptions
from calibkit.identification.summary import identification_summary
from calibkit.io.atomic import staged_directory
from calibkit.io.files import describe_inputs
from calibkit.io.parameters_csv import format_parameters
from calibkit.measurements import MeasurementSet
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.report.html import identification_report
from calibkit.robots.registry import Robot


def write_identification_outputs(out_dir, robot: Robot, result: IdentificationResult,
                                 measured: MeasurementSet, validation: MeasurementSet | None,
                                 options: IdentifyOptions, inputs: dict[str, str],
                                 report: bool = True, extra_files: dict[str, str] | None = None,
                                 extra_summary: dict | None = None) -> dict:
    summary = identification_summary(robot.name, result, measured, validation, options)
    summary["inputs"] = describe_inputs(inputs)
    if extra_summary:
        summary.update(extra_summary)
    table = result.space.table.with_nominal(result.start)
    parameters = format_parameters(table, result.estimate, result.std_error,
                                   result.status())
    urdf = chain_to_urdf(robot.chain, result.space.chain_values(result.estimate),
                         comment=f"calibrated by calibkit ({result.model} model)")
    with staged_directory(out_dir) as staging:
        (staging / "parameters.csv").write_text(parameters)
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        (staging / "calibrated.urdf").write_text(urdf)
        for name, text in (extra_files or {}).items():
            (staging / name).write_text(text)
        if report:
            (staging / "report.html").write_text(identification_report(summary, parameters))
    return summary
