"""A self-contained HTML report (no network, no scripts): settings, input hashes, the RMS
table in the layout of Tables 5.6/6.5, the parameter table and, with joint compliance, the
compliances with what they imply (deflections, payload shares, c x mass where only that is
identified, warnings) and the model error."""

from __future__ import annotations

import csv
import html
import io
import json
from collections.abc import Sequence

from calibkit.identification.accuracy import RMS_ROWS

_STYLE = """body{font-family:sans-serif;margin:2em;max-width:70em}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .6em;
text-align:right}th{background:#eee}td:first-child{text-align:left}pre{background:#f6f6f6;
padding:1em;overflow:auto}"""



def _shown(cell: str) -> str:
    """Numbers to 6 significant digits for reading (the CSV files keep them all)."""
    try:
        value = float(cell)
    except ValueError:
        return cell
    return cell if cell.strip().isdigit() else f"{value:.6g}"


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(_shown(str(c)))}</td>" for c in row)
                   + "</tr>" for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def rms_table(before: dict, after: dict, per_marker_before: dict | None = None,
              per_marker_after: dict | None = None) -> str:
    """HTML table of the RMS errors (mm, mrad) before and after calibration, in the row order of
    Tables 5.6/6.5; components absent from ``before`` are left out. With several markers, a
    row per marker follows (``|dP|`` is over all of them: a score of one marker is its own
    row)."""
    rows = [[label, f"{before[key]:.4f}", f"{after[key]:.4f}"]
            for key, label in RMS_ROWS if key in before]
    if per_marker_before and per_marker_after and len(per_marker_after) > 1:
        rows += [[f"|dP| {name.replace('marker', 'marker ')} (mm)",
                  f"{per_marker_before[name]:.4f}", f"{value:.4f}"]
                 for name, value in per_marker_after.items()]
    return _table(["component", "initial", "after"], rows)


def _number(value, digits: int = 4) -> str:
    return "-" if value is None else f"{value:.{digits}g}"


def _torque(value) -> str:
    """A torque or force for reading: round-off (below 1e-9) shown as 0."""
    return "0" if value is not None and abs(value) < 1e-9 else _number(value)


def model_error_paragraph(block: dict | None, label: str = "Model error") -> str:
    """The training RMS beside the RMS the stated noise predicts (summary ``model_error``)."""
    if not block:
        return ""
    without = block.get("without_lines")
    left_out = "" if not without else (
        f", both without the {'poses on lines' if len(without) > 1 else 'pose on line'} "
        f"{', '.join(str(line) for line in without)}, which the robust loss resisted")
    return (f"<p>{html.escape(label)}: training position RMS "
            f"{_number(block['training_position_rms_mm'])} mm against "
            f"{_number(block['noise_predicted_position_rms_mm'])} mm that the noise alone "
            f"predicts{left_out} (ratio {_number(block['ratio'], 3)}: about 1 when the noise "
            "explains the fit; well above 1 when the model does not).</p>")


def compliance_section(block: dict | None) -> str:
    """The identified compliances (summary ``compliance``): value and standard error, the
    stiffness where it means something and c x mass where only that is identified, the
    deflections they imply over the data, the torques, notes and warnings."""
    if not block:
        return ""
    payload = block["payload"]
    rows = []
    for entry in block["parameters"]:
        if entry["identifiable_as"] == "c*m":
            stiffness = (f"c x mass {_number(entry.get('c_times_payload_mass'))} "
                         f"{entry.get('c_times_payload_mass_unit', '')}")
        elif entry["stiffness"] is None:
            stiffness = "-"
        else:
            stiffness = (f"{_number(entry['stiffness'])} +- "
                         f"{_number(entry['stiffness_std_error'], 2)} {entry['stiffness_unit']}")
        identified = entry["status"] == "I"
        rows.append([entry["name"], entry["joint"], entry["status"],
                     f"{_number(entry['value'])} +- {_number(entry['std_error'], 2)} "
                     f"{entry['unit']}" if identified else "not identified", stiffness,
                     f"{_number(entry['deflection_min'], 3)} .. "
                     f"{_number(entry['deflection_max'], 3)} {entry['deflection_unit']}",
                     f"{_torque(entry['torque_rms'])} {entry['torque_unit']}",
                     _number(entry["payload_torque_share"], 2)])
    sessions = block.get("payload_sessions")
    payload_text = ("payloads per pose " + ", ".join(
        f"{entry['mass_kg']:g} kg at {', '.join(f'{v:g}' for v in entry['com_tip_mm'])} mm "
        f"({entry['poses']} poses)" for entry in sessions) + " in the tip frame"
        if sessions else f"payload {payload['mass_kg']:g} kg at "
        f"{', '.join(f'{v:g}' for v in payload['com_tip_mm'])} mm in the tip frame")
    parts = ["<h2>Joint compliance under gravity</h2>",
             f"<p>Torques from {html.escape(block['torque_source'])}; {payload_text}"
             "; gravity along "
             f"({', '.join(f'{v:g}' for v in block['gravity_direction_base'])}) in the base "
             f"frame; {html.escape(block['deflection_form'])} deflection.</p>",
             _table(["parameter", "joint", "status", "compliance", "stiffness",
                     "deflection over the data", "RMS torque", "payload share"], rows)]
    inertials = block.get("link_inertials")
    if inertials:  # two or more payloads (since 0.2.25)
        parts += ["<p>The links' gravity parameters (each chain joint's body, in its frame), "
                  "fitted with the compliances from the payloads' torques:</p>",
                  _table(["parameter", "joint", "status", "URDF", "identified"], [
                      [entry["name"], entry["joint"], entry["status"],
                       f"{_number(entry['nominal'])} {entry['unit']}",
                       f"{_number(entry['value'])} +- {_number(entry['std_error'], 2)} "
                       f"{entry['unit']}" if entry["status"] == "I" else "the URDF's"]
                      for entry in inertials])]
    parts += [f"<p>{html.escape(note)}</p>" for note in block["notes"]]
    if block.get("std_error_covers"):
        parts.append(f"<p>The standard errors cover {html.escape(block['std_error_covers'])}"
                     ".</p>")
    if block["warnings"]:
        parts.append("<p><strong>Warnings:</strong></p><ul>" + "".join(
            f"<li>{html.escape(w)}</li>" for w in block["warnings"]) + "</ul>")
    return "".join(parts)


def validation_payload_paragraph(block: dict | None) -> str:
    """The payload the held-out poses were evaluated with (summary ``validation_payload``):
    stated for them, or the identification's; "" without held-out poses or compliances."""
    if not block:
        return ""
    if block.get("per_pose"):
        return ("<p>Held-out poses evaluated each with its own payload: " + ", ".join(
            f"{entry['mass_kg']:g} kg at {', '.join(f'{v:g}' for v in entry['com_tip_mm'])} mm"
            f" ({entry['poses']} poses)" for entry in block["per_pose"]) + " in the tip "
            "frame.</p>")
    how = "stated for them" if block["stated"] else "the identification's, none stated for them"
    return (f"<p>Held-out poses evaluated with a payload of {block['mass_kg']:g} kg at "
            f"{', '.join(f'{v:g}' for v in block['com_tip_mm'])} mm in the tip frame "
            f"({how}).</p>")


def warnings_section(warnings: list[str], shown_elsewhere: Sequence[str] = ()) -> str:
    """The run's warnings (summary ``warnings``: blunders, held-out outliers, a model that
    misses the data, ...), those not shown in another section; "" without any. The report
    had shown only the compliance section's, so that a reader of the report alone took a
    validation RMS carried by three blunders for a bad calibration."""
    shown = set(shown_elsewhere)
    listed = [w for w in warnings if w not in shown]
    if not listed:
        return ""
    return ("<h2>Warnings</h2><ul class='warnings'>"
            + "".join(f"<li>{html.escape(w)}</li>" for w in listed) + "</ul>")


def identification_report(summary: dict, parameters_csv: str, figures: dict | None = None) -> str:
    """HTML text of an identify/calibrate report."""
    reader = list(csv.reader(io.StringIO(parameters_csv)))
    parts = [f"<h1>calibkit: {html.escape(summary['robot'])}, model "
             f"{html.escape(summary['model'])}</h1>",
             f"<p>{summary['n_parameters']} parameters from {summary['n_poses_identification']} "
             f"poses; RMS on the {summary['rms_on']} poses "
             f"({summary['n_poses_validation'] or summary['n_poses_identification']}). "
             f"Converged: {summary['converged']} after {summary['iterations']} iterations.</p>",
             validation_payload_paragraph(summary.get("validation_payload")),
             warnings_section(summary.get("warnings") or [], (summary.get("compliance") or {})
                              .get("warnings") or []),
             "<h2>Pose errors (Table 5.6 / 6.5 layout)</h2>",
             rms_table(summary["rms_before"], summary["rms_after"],
                       summary.get("rms_per_marker_before"),
                       summary.get("rms_per_marker_after")),
             model_error_paragraph(summary.get("model_error")),
             compliance_section(summary.get("compliance"))]
    for title, image in (figures or {}).items():
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
                     f"src='data:image/png;base64,{image}'/>")
    recorded = {k: summary[k] for k in ("settings", "inputs") if k in summary}
    parts += ["<h2>Parameters</h2>", PARAMETER_UNITS, _table(reader[0], reader[1:]),
              "<h2>Settings and inputs</h2>",
              f"<pre>{html.escape(json.dumps(recorded, indent=2))}</pre>"]
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>calibkit report</title>"
            f"<style>{_STYLE}</style></head><body>{''.join(parts)}</body></html>\n")


# what the parameters.csv columns are in (docs/interface.md): `unit` is that of nominal and
# identified, while deviation and std_error are in the thesis tables' units
PARAMETER_UNITS = ("<p><code>nominal</code> and <code>identified</code> are in the row's "
                   "<code>unit</code> (mm, rad); <code>deviation</code> and "
                   "<code>std_error</code> in um for lengths and mrad for angles, as the "
                   "thesis tables (a compliance's in its own unit).</p>")


def _csv_table(text: str) -> str:
    rows = list(csv.reader(io.StringIO(text)))
    return _table(rows[0], rows[1:])


def simulation_report(summary: dict, errors_csv: str, rms_csv: str,
                      figures: dict | None = None) -> str:
    """HTML text of a ``calibkit simulate`` report (Tables 5.3-5.6 layouts)."""
    noise = summary["noise"]
    robot = "IRB 6600" if summary["robot"] == "irb6600" else summary["robot"]
    parts = [f"<h1>calibkit simulate: {html.escape(robot)}, noise "
             f"{html.escape(noise['setting'])} ({noise['sigma_position_mm']:g} mm, "
             f"{noise['sigma_orientation_mrad']:g} mrad)</h1>",
             f"<p>{summary['n_parameters']} parameters ({html.escape(summary['model'])} model); "
             f"{summary['n_poses_identification']} selected poses, "
             f"{summary['random_sets']['count']} random sets; validation on "
             f"{summary['n_poses_validation']} poses against the true poses.</p>",
             warnings_section(summary.get("warnings") or []),
             "<h2>RMS pose errors on the validation poses (Table 5.6 layout)</h2>",
             _csv_table(rms_csv)]
    for title, image in (figures or {}).items():
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
                     f"src='data:image/png;base64,{image}'/>")
    efficiency = summary["efficiency"]
    if efficiency["mean"] is not None:
        parts.append(f"<p>Random-set estimation error / Cramer-Rao bound: mean "
                     f"{efficiency['mean']:.3f}, range {efficiency['min']:.3f} - "
                     f"{efficiency['max']:.3f}.</p>")
    bound = summary.get("design_bound")
    if bound:
        parts.append("<p>Predicted RMS over all candidates, selected set / lowest possible for "
                     f"any {summary['n_poses_identification']} of them (certified bound): "
                     f"position {bound['position_mm']['selected']:.4f} / "
                     f"{bound['position_mm']['lower_bound']:.4f} mm"
                     + (f", orientation {bound['orientation_mrad']['selected']:.4f} / "
                        f"{bound['orientation_mrad']['lower_bound']:.4f} mrad"
                        if "orientation_mrad" in bound else "") + ".</p>")
    if "true_compliance" in summary:
        parts.append(_simulated_compliance(summary))
    if "without_gains" in summary:
        parts.append(_simulated_gains(summary))
    recorded = {k: summary[k] for k in ("settings", "noise") if k in summary}
    parts += ["<h2>Absolute estimation errors (Tables 5.3-5.5 layout) and Cramer-Rao bound</h2>",
              _csv_table(errors_csv), "<h2>Settings</h2>",
              f"<pre>{html.escape(json.dumps(recorded, indent=2))}</pre>"]
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>calibkit simulate</title>"
            f"<style>{_STYLE}</style></head><body>{''.join(parts)}</body></html>\n")


def _simulated_gains(summary: dict) -> str:
    """``simulate --joint-gains`` (since 0.2.26): the true gains, the gains' efficiency and
    the fit of the same data without gains."""
    true_ppm = summary["settings"].get("true_gains_ppm") or []
    efficiency = {k: v for k, v in summary["efficiency_gains"].items() if k != "definition"}
    without = summary["without_gains"]
    ratio = without["rms_after_over_with_gains"]["position_mm"]
    parts = ["<h2>The simulated robot's joint gains</h2>",
             "<p>True gains (the joints move (1 + gain) q): "
             + ", ".join(f"gain{k} {_number(v)} ppm" for k, v in enumerate(true_ppm, start=1))
             + ".</p>"]
    if efficiency:
        parts.append("<p>Gains' estimation error over the random sets / Cramer-Rao bound: "
                     + ", ".join(f"{html.escape(k)} {v:.3f}" for k, v in efficiency.items())
                     + ".</p>")
    parts.append(f"<p>The same selected poses identified without gains "
                 f"({without['n_parameters']} parameters) validate at "
                 f"{_number(without['rms_after']['position_mm'])} mm position RMS"
                 + ("" if ratio is None else f", {_number(ratio, 3)} times the fit with them")
                 + ": the error that the gains explain.</p>")
    parts.append(model_error_paragraph(without.get("model_error"), "Model error without gains"))
    return "".join(parts)


def _simulated_compliance(summary: dict) -> str:
    """``simulate --compliance``: the true robot's stiffnesses and deflections, the selected
    set's fit, the compliances' efficiency and the geometric-only fit of the same data."""
    truth = summary["true_compliance"]
    rows = [[j["name"], j["joint"], _number(j["stiffness"]), j["stiffness_unit"],
             _torque(j["torque_rms"]), _number(j["deflection_rms"], 3),
             _number(j["deflection_max"], 3), j["deflection_unit"]] for j in truth["joints"]]
    efficiency = {k: v for k, v in summary["efficiency_compliance"].items()
                  if k != "definition"}
    geometric = summary["geometric_only"]
    parts = ["<h2>The simulated robot's joint compliance</h2>",
             f"<p>True stiffnesses: {html.escape(str(truth['stiffness_source']))} "
             f"({html.escape(str(truth['stiffness_rule']))}). The "
             f"deflection moves the measured point by {_number(truth['point_motion_rms_mm'])} mm"
             f" RMS (at most {_number(truth['point_motion_max_mm'])} mm) over "
             f"{html.escape(truth['statistics_over'])}.</p>",
             _table(["parameter", "joint", "stiffness", "unit", "RMS torque",
                     "RMS deflection", "largest deflection", "unit"], rows),
             model_error_paragraph(summary.get("model_error")),
             compliance_section(summary.get("compliance"))]
    if efficiency:
        parts.append("<p>Compliances' estimation error over the random sets / Cramer-Rao "
                     "bound: " + ", ".join(f"{html.escape(k)} {v:.3f}"
                                          for k, v in efficiency.items()) + ".</p>")
    parts.append(f"<p>The same selected poses identified without compliance "
                 f"({geometric['n_parameters']} parameters) validate at "
                 f"{_number(geometric['rms_after']['position_mm'])} mm position RMS, "
                 f"{_number(geometric['rms_after_over_compliant']['position_mm'], 3)} times "
                 "the compliant fit: the error that compliance explains.</p>")
    parts.append(model_error_paragraph(geometric.get("model_error"),
                                       "Model error without compliance"))
    return "".join(parts)
