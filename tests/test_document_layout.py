"""The layout of calibkit's JSON and YAML outputs: the same data as Python's json and YAML's
safe dumper write (read back equal), objects and lists of lists one entry per line, and a
list of plain values (a matrix's row) on one line, so that parameters.json's correlation
matrix is a row per line (it had been a number per line: 970 lines for 26 parameters)."""

from __future__ import annotations

import json

import numpy as np
import yaml

from calibkit.io.json_files import json_text
from calibkit.io.yaml_text import yaml_text

DOCUMENT = {"name": "irb6600", "units": {"length": "mm", "angle": "rad"},
            "range": [-3.14, 3.14], "empty": [], "nothing": {}, "flag": True, "none": None,
            "matrix": [[1.0, -0.5, 0.0], [-0.5, 1.0, 0.25], [0.0, 0.25, 1.0]],
            "joints": [{"name": "q1", "identified_range": [-1.0, 1.0]}, {}],
            "mixed": [1, "two", None, 3.5e-12], "nested": [[[1, 2]], []],
            "text": "a \"quoted\" line\nand a second, naïve"}


def test_json_reads_back_as_python_writes_it():
    assert json.loads(json_text(DOCUMENT)) == json.loads(json.dumps(DOCUMENT)) == DOCUMENT
    assert json_text(DOCUMENT).endswith("}\n")


def test_json_writes_objects_indented_and_a_row_of_values_on_a_line():
    text = json_text(DOCUMENT)
    lines = text.splitlines()
    assert '  "range": [-3.14, 3.14],' in lines
    assert '  "units": {' in lines and '    "length": "mm",' in lines
    assert '    [-0.5, 1.0, 0.25],' in lines and '  "matrix": [' in lines
    assert '  "joints": [' in lines and '      "identified_range": [-1.0, 1.0]' in lines
    assert '  "empty": [],' in lines and '  "nothing": {},' in lines
    assert '  "mixed": [1, "two", null, 3.5e-12],' in lines
    assert '      [1, 2]' in lines and '    []' in lines
    # what json.dumps(indent=2) writes, but for the rows of plain values
    expected = json.dumps(DOCUMENT, indent=2)
    for row in ("range", "mixed"):
        expected = expected.replace(json.dumps(DOCUMENT[row], indent=2).replace("\n", "\n  "),
                                    json.dumps(DOCUMENT[row]))
    for row in DOCUMENT["matrix"]:
        expected = expected.replace(json.dumps(row, indent=2).replace("\n", "\n    "),
                                    json.dumps(row))
    expected = expected.replace(json.dumps([-1.0, 1.0], indent=2).replace("\n", "\n      "),
                                json.dumps([-1.0, 1.0]))
    expected = expected.replace(json.dumps([1, 2], indent=2).replace("\n", "\n      "),
                                json.dumps([1, 2]))
    assert text == expected + "\n"


def test_json_stays_strict():
    text = json_text({"nan": float("nan"), "row": [float("inf"), 1.0]})
    assert json.loads(text) == {"nan": None, "row": [None, 1.0]}
    assert "NaN" not in text and "Infinity" not in text


def test_yaml_reads_back_and_writes_a_row_of_values_on_a_line():
    text = yaml_text(DOCUMENT)
    assert yaml.safe_load(text) == DOCUMENT
    lines = text.splitlines()
    assert "range: [-3.14, 3.14]" in lines
    assert "- [-0.5, 1.0, 0.25]" in lines and "matrix:" in lines
    assert "units:" in lines and "  length: mm" in lines  # mappings stay in block style
    assert "- name: q1" in lines and "  identified_range: [-1.0, 1.0]" in lines
    assert list(yaml.safe_load(text)) == list(DOCUMENT)  # keys in their order


def test_a_correlation_matrix_of_30_parameters_is_a_row_per_line():
    rng = np.random.default_rng(5)
    factor = rng.normal(size=(30, 30))
    covariance = factor @ factor.T
    std = np.sqrt(np.diag(covariance))
    rows = [[float(v) for v in row] for row in covariance / np.outer(std, std)]
    lines = json_text({"correlation": rows}).splitlines()
    assert len(lines) == 30 + 4  # {, "correlation": [, the rows, ], }
    assert json.loads("\n".join(lines)) == {"correlation": rows}
    parsed = yaml.safe_load(yaml_text({"correlation": rows}))
    assert parsed == {"correlation": rows}
