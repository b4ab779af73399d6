"""A self-contained HTML report (no network, no scripts): settings, input hashes, the RMS
table in the layout of Tables 5.6/6.5 and the parameter table."""

from __future__ import annotations

import csv
import html
import io
import json

_STYLE = """body{font-family:sans-serif;margin:2em;max-width:70em}
table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .6em;
text-align:right}th{background:#eee}td:first-child{text-align:left}pre{background:#f6f6f6;
padding:1em;overflow:auto}"""

RMS_ROWS = (("px_mm", "dPx (mm)"), ("py_mm", "dPy (mm)"), ("pz_mm", "dPz (mm)"),
            ("ox_mrad", "dgx (mrad)"), ("oy_mrad", "dgy (mrad)"), ("oz_mrad", "dgz (mrad)"),
            ("position_mm", "|dP| (mm)"))


def _table(header: list[str], rows: list[list[str]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in row) + "</tr>"
                   for row in rows)
    return f"<table><tr>{head}</tr>{body}</table>"


def rms_table(before: dict, after: dict) -> str:
    rows = [[label, f"{before[key]:.4f}", f"{after[key]:.4f}"]
            for key, label in RMS_ROWS if key in before]
    return _table(["component", "initial", "after"], rows)


def identification_report(summary: dict, parameters_csv: str, figures: dict | None = None) -> str:
    """HTML text of an identify/calibrate report."""
    reader = list(csv.reader(io.StringIO(parameters_csv)))
    parts = [f"<h1>calibkit: {html.escape(summary['robot'])}, model "
             f"{html.escape(summary['model'])}</h1>",
             f"<p>{summary['n_parameters']} parameters from {summary['n_poses_identification']} "
             f"poses; RMS on the {summary['rms_on']} poses "
             f"({summary['n_poses_validation'] or summary['n_poses_identification']}). "
             f"Converged: {summary['converged']} after {summary['iterations']} iterations.</p>",
             "<h2>Pose errors (Table 5.6 / 6.5 layout)</h2>",
             rms_table(summary["rms_before"], summary["rms_after"])]
    for title, image in (figures or {}).items():
        parts.append(f"<h2>{html.escape(title)}</h2><img alt='{html.escape(title)}' "
                     f"src='data:image/png;base64,{image}'/>")
    recorded = {k: summary[k] for k in ("settings", "inputs") if k in summary}
    parts += ["<h2>Parameters</h2>", _table(reader[0], reader[1:]),
              "<h2>Settings and inputs</h2>",
              f"<pre>{html.escape(json.dumps(recorded, indent=2))}</pre>"]
    return ("<!DOCTYPE html><html><head><meta charset='utf-8'><title>calibkit report</title>"
            f"<style>{_STYLE}</style></head><body>{''.join(parts)}</body></html>\n")
