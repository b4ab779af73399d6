"""docs/api.md runs as written (issue #14: the API's examples are executed by the suite) and
the top-level namespace is what the document lists."""

from __future__ import annotations

import json
import os
import re

import numpy as np
import pytest

import calibkit
from calibkit import _EXPORTS
from tests.helpers import expecting_orientation_warning


def python_blocks(text: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_api_examples_run(root, tmp_path):
    blocks = python_blocks((root / "docs" / "api.md").read_text())
    assert len(blocks) >= 8
    namespace = {"out": tmp_path}
    previous = os.getcwd()
    os.chdir(root)
    try:
        with expecting_orientation_warning():  # the marker calibrations'
            for block in blocks:
                exec(compile(block, "docs/api.md", "exec"), namespace)  # noqa: S102
    finally:
        os.chdir(previous)
    assert (tmp_path / "set1" / "calibrated.urdf").is_file()
    assert (tmp_path / "simulation" / "summary.json").is_file()


def test_every_public_name_resolves_and_has_a_docstring():
    assert sorted(calibkit.__all__) == sorted([*_EXPORTS, "__version__"])
    for name in _EXPORTS:
        value = getattr(calibkit, name)
        assert (value.__doc__ or "").strip(), name


def test_dir_lists_the_public_names_and_submodules_only():
    """dir(ck) showed the package's own imports and tables (Any, TYPE_CHECKING, importlib,
    _EXPORTS) and not the submodules the docs reach as attributes (ck.registration)."""
    names = dir(calibkit)
    assert names == sorted(set(calibkit.__all__) | {"errors", "registration", "units"})
    assert all(hasattr(calibkit, name) for name in names)
    assert calibkit.registration.TABLE_6_2_GUIDES_MM


def test_a_type_checker_sees_every_public_name_from_its_module(root):
    """The module ``__getattr__`` made every ``ck.`` name ``Any`` under mypy, and four names of
    ``__all__`` (predicted_marker_positions, read_marker_offsets, MarkerPrediction,
    CalibkitWarning) had no TYPE_CHECKING import. Parsed from the file: every exported name is
    imported there from the module that defines it at run time, and ``__getattr__`` exists only
    when not TYPE_CHECKING (so a misspelt ``ck.`` name is a type error)."""
    import ast

    tree = ast.parse((root / "calibkit" / "__init__.py").read_text())
    checking = [node for node in tree.body if isinstance(node, ast.If)
                and isinstance(node.test, ast.Name) and node.test.id == "TYPE_CHECKING"]
    assert len(checking) == 1
    imported = {alias.asname or alias.name: node.module for node in checking[0].body
                if isinstance(node, ast.ImportFrom) for alias in node.names}
    assert {name: imported.get(name) for name in _EXPORTS} == _EXPORTS
    submodules = ("errors", "registration", "units")
    assert {name: imported.get(name) for name in submodules} == dict.fromkeys(submodules,
                                                                              "calibkit")
    top_level_functions = {node.name for node in tree.body if isinstance(node, ast.FunctionDef)}
    assert "__getattr__" not in top_level_functions
    guarded = [node for node in tree.body if isinstance(node, ast.If)
               and isinstance(node.test, ast.UnaryOp) and isinstance(node.test.op, ast.Not)
               and isinstance(node.test.operand, ast.Name)
               and node.test.operand.id == "TYPE_CHECKING"]
    assert [fn.name for node in guarded for fn in node.body if isinstance(fn, ast.FunctionDef)] == [
        "__getattr__"]


def test_the_readme_example_runs(root, tmp_path):
    """The README's Python snippet, from a folder that holds the examples: the main job (the
    chapter-5 simulation with the command line's defaults) and a calibration of the UR5
    example (3 reflectors, 0.05 mm noise per axis) down to its noise, both written."""
    (block,) = python_blocks((root / "README.md").read_text())
    (tmp_path / "examples").symlink_to(root / "examples")
    namespace: dict = {}
    previous = os.getcwd()
    os.chdir(tmp_path)
    try:
        with expecting_orientation_warning():  # the UR5 example's reflectors
            exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102
    finally:
        os.chdir(previous)
    summary = json.loads((tmp_path / "runs" / "ur5" / "summary.json").read_text())
    noise_norm_mm = 0.05 * np.sqrt(3.0)  # the 3-D norm of the per-axis noise
    after = namespace["calibration"].validation_rms()["position_mm"]
    assert summary["rms_after"]["position_mm"] == pytest.approx(after, rel=1e-12)
    assert noise_norm_mm < after < 1.2 * noise_norm_mm < 0.1 * summary["rms_before"]["position_mm"]
    assert (tmp_path / "runs" / "ur5" / "calibrated.urdf").is_file()
    demo = json.loads((tmp_path / "runs" / "demo" / "summary.json").read_text())
    assert demo["settings"] == {**demo["settings"], "noise": "N1", "candidates": 300,
                                "select": 30, "random_sets": 100, "seed": 0}
    assert demo["rms_after"]["position_mm"] < 0.01 * demo["rms_initial"]["position_mm"]
    assert (tmp_path / "runs" / "demo" / "report.html").is_file()
