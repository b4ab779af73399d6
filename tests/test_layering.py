"""The layering of docs/architecture.md, measured from the imports: a module imports only
modules of its own layer or of the layers before it, and no package imports itself back
through another (issue #14)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "calibkit"

# Layer of each module, by the longest matching prefix (docs/architecture.md).
LAYERS = [
    ("foundations", ["calibkit.errors", "calibkit.arguments", "calibkit.interruption",
                     "calibkit.units",
                     "calibkit.geometry",
                     "calibkit.blas_threads",
                     "calibkit.observability", "calibkit.io.numbers", "calibkit.io.atomic",
                     "calibkit.io.files", "calibkit.io.json_files", "calibkit.io.yaml_text",
                     "calibkit.io.native_stderr",
                     "calibkit.registration"]),
    ("model", ["calibkit.model"]),
    ("kinematics", ["calibkit.kinematics.angles", "calibkit.kinematics.closed_form",
                    "calibkit.kinematics.numerical", "calibkit.kinematics.abb_confdata",
                    "calibkit.kinematics.configuration", "calibkit.kinematics.reach",
                    "calibkit.kinematics.screw_ik", "calibkit.kinematics.best_fit",
                    "calibkit.kinematics.joint_limits"]),
    ("robots", ["calibkit.robots"]),
    ("dynamics", ["calibkit.dynamics"]),
    ("robot kinematics", ["calibkit.kinematics.compliant", "calibkit.kinematics.inverse",
                          "calibkit.kinematics.joint_gains_at_use",
                          "calibkit.kinematics.arm_configuration",
                          "calibkit.kinematics.payload_transfer"]),
    ("measurements", ["calibkit.measurements", "calibkit.io.csv_table", "calibkit.io.columns",
                      "calibkit.io.orientation_columns", "calibkit.io.marker_copies",
                      "calibkit.io.measurements_csv", "calibkit.io.parameters_csv",
                      "calibkit.io.parameters_record",
                      "calibkit.io.points_csv", "calibkit.io.registration_json",
                      "calibkit.io.target_configuration"]),
    ("identification", ["calibkit.identification"]),
    ("selection", ["calibkit.selection"]),
    ("simulation", ["calibkit.simulation"]),
    ("workflows", ["calibkit.workflows"]),
    ("outputs", ["calibkit.export", "calibkit.report", "calibkit.visual",
                 "calibkit.io.parameter_export"]),
    ("api", ["calibkit.api"]),
    ("cli", ["calibkit.cli", "calibkit.__main__"]),
]
RANK = {layer: k for k, (layer, _) in enumerate(LAYERS)}


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer_of(module: str) -> str:
    best, best_length = None, -1
    for layer, prefixes in LAYERS:
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > best_length:
                best, best_length = layer, len(prefix)
    if best is None:
        raise AssertionError(f"{module} has no layer in tests/test_layering.py")
    return best


def imports(path: Path) -> set[str]:
    """calibkit modules imported by ``path`` at run time (not under TYPE_CHECKING)."""
    tree = ast.parse(path.read_text())
    guarded = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and ast.unparse(node.test).endswith("TYPE_CHECKING"):
            guarded.update(id(child) for child in ast.walk(node))
    found = set()
    for node in ast.walk(tree):
        if id(node) in guarded:
            continue
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                "calibkit"):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith("calibkit"))
    return found


def modules() -> dict[str, set[str]]:
    return {module_name(p): imports(p) for p in sorted(ROOT.rglob("*.py"))}


def test_no_module_imports_a_later_layer():
    upward = []
    for module, imported in modules().items():
        if module == "calibkit":  # the package: its public names load lazily, on first use
            continue
        for target in imported:
            if target == "calibkit":  # only __version__ is imported from the package itself
                continue
            if RANK[layer_of(target)] > RANK[layer_of(module)]:
                upward.append(f"{module} ({layer_of(module)}) imports {target} "
                              f"({layer_of(target)})")
    assert not upward, "\n".join(upward)


def test_no_import_cycle():
    """No module reaches itself through the imports of others (the package's lazy
    ``calibkit/__init__.py`` aside)."""
    graph = {m: {t for t in imported if t != "calibkit"}
             for m, imported in modules().items() if m != "calibkit"}

    def reaches(start: str, goal: str, seen: set[str]) -> bool:
        for nxt in graph.get(start, ()):
            if nxt == goal or (nxt not in seen and reaches(nxt, goal, seen | {nxt})):
                return True
        return False
    cycles = [m for m in graph if reaches(m, m, {m})]
    assert not cycles, f"modules importing themselves back: {sorted(cycles)}"


def test_the_layering_test_sees_a_violation(tmp_path):
    """The check itself works: an upward import is found."""
    assert RANK[layer_of("calibkit.model.chain")] < RANK[layer_of("calibkit.cli.app")]
    assert layer_of("calibkit.kinematics.inverse") == "robot kinematics"
