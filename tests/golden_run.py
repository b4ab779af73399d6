"""The commands whose outputs are pinned (tests/golden/expected): each runs on the fixed
inputs of tests/golden/inputs, and every output file is read back, normalised only where
runs differ by design: the temporary folder's path and every value under a key named
``seconds`` (timings), which are removed. ``scripts/update_golden.py`` rewrites the expected
files; an intentional change of outputs is committed together with them."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

from calibkit.cli import main

INPUTS = Path(__file__).resolve().parent / "golden" / "inputs"
EXPECTED = Path(__file__).resolve().parent / "golden" / "expected"

COMMANDS = [
    ["demo", "--count", "4", "--seed", "1", "--out", "demo"],
    ["fk", "--joints", "joints.csv", "--out", "fk.csv"],
    ["ik", "--poses", "poses.csv", "--out", "ik.csv"],
    ["candidates", "--count", "30", "--seed", "2", "--out", "cand.csv"],
    ["select", "--candidates", "cand.csv", "--count", "8", "--bound", "--out", "sel.csv"],
    ["identifiability", "--model", "complete", "--out", "ident.csv"],
    ["identify", "--measurements", "measured.csv", "--base-known", "--out", "id"],
    ["identify", "--measurements", "measured.csv", "--model", "complete", "--out", "idc"],
    ["calibrate", "--measurements", "measured.csv", "--select", "25", "--base-known",
     "--out", "cal"],
    ["register", "--guides", "guides.csv", "--out", "frame.json"],
    ["correct", "--parameters", "id/parameters.csv", "--targets", "targets.csv", "--rapid",
     "prog.mod", "--out", "corr.csv"],
    ["simulate", "--noise", "N1", "--candidates", "60", "--select", "10", "--random-sets",
     "2", "--out", "sim"],
]
SKIPPED = {"report.html"}  # reports embed the timings; their content is tested elsewhere


def strip_seconds(value):
    """``value`` (parsed JSON) without its ``seconds`` objects: the timings, the only part
    of a summary that differs between runs."""
    if isinstance(value, dict):
        return {k: strip_seconds(v) for k, v in value.items() if k != "seconds"}
    if isinstance(value, list):
        return [strip_seconds(v) for v in value]
    return value


def normalised(path: Path, folder: Path) -> str:
    text = path.read_text().replace(str(folder), "<tmp>")
    if path.suffix == ".json":
        text = json.dumps(strip_seconds(json.loads(text)), indent=2) + "\n"
    return text


def run_all(folder: Path) -> dict[str, str]:
    """Run COMMANDS in ``folder`` (the inputs copied there); {relative path: text}, plus
    each command's stdout as ``<index>.stdout``."""
    for item in INPUTS.iterdir():
        shutil.copy(item, folder / item.name)
    inputs = {p.name for p in INPUTS.iterdir()}
    outputs: dict[str, str] = {}
    for index, command in enumerate(COMMANDS):
        stdout = io.StringIO()
        with contextlib.chdir(folder), contextlib.redirect_stdout(stdout):
            status = main(command)
        if status != 0:
            raise AssertionError(f"{' '.join(command)} exited {status}")
        outputs[f"{index:02d}-{command[0]}.stdout"] = stdout.getvalue().replace(
            str(folder), "<tmp>")
    for path in sorted(folder.rglob("*")):
        relative = path.relative_to(folder).as_posix()
        if path.is_file() and relative not in inputs and path.name not in SKIPPED:
            outputs[relative] = normalised(path, folder)
    return outputs
