"""Every API option name that a library error message quotes (in backticks) is shown on the
command line as a flag that exists: calibkit.cli.errors translates the names, and a name
without a flag would send the user looking for an option that is not there."""

from __future__ import annotations

import ast
import importlib
import re
from pathlib import Path

from calibkit.cli.app import COMMANDS
from calibkit.cli.errors import LIBRARY_ONLY, flag_of

PACKAGE = Path(__file__).resolve().parents[1] / "calibkit"
QUOTED = re.compile(r"(?<!`)`([A-Za-z_][A-Za-z0-9_]*)`(?!`)")
# option names of InvalidOption(name, value, expected): rendered as `name` too
OPTION_ERRORS = {"InvalidOption", "UnknownParameter", "InvalidField"}
# the argument checks (calibkit.arguments, calibkit.api.argument_checks), whose first text
# argument is the name their InvalidOption quotes
ARGUMENT_CHECKS = {"integer", "number", "checked_number", "optional_number", "flag", "point",
                   "points", "vector", "joint_rows", "instance", "optional_instance",
                   "parameter_names", "file_path"}
# ... and those taking the robot first: their name is the third argument (or their default)
ROBOT_ARGUMENT_CHECKS = {"chain_values": "values", "joints_argument": "joints",
                         "measurements_argument": "data"}


def quoted_names_in_raises() -> dict[str, str]:
    """name -> a place (file:line) of every backticked name in the string literals of a
    ``raise`` outside cli/, of the first argument of InvalidOption(...), and of the name
    given to an argument check."""
    found: dict[str, str] = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        if "cli" in path.relative_to(PACKAGE).parts:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            function = getattr(node, "func", None)
            check = getattr(function, "id", None)
            if isinstance(node, ast.Call) and check in ARGUMENT_CHECKS | set(
                    ROBOT_ARGUMENT_CHECKS):
                position = 2 if check in ROBOT_ARGUMENT_CHECKS else 0
                name = node.args[position] if len(node.args) > position else None
                if isinstance(name, ast.Constant) and isinstance(name.value, str):
                    found.setdefault(name.value, f"{path.name}:{node.lineno}")
                elif check in ROBOT_ARGUMENT_CHECKS and name is None:
                    found.setdefault(ROBOT_ARGUMENT_CHECKS[check], f"{path.name}:{node.lineno}")
            if not isinstance(node, ast.Raise) or node.exc is None:
                continue
            for inner in ast.walk(node.exc):
                if isinstance(inner, ast.Constant) and isinstance(inner.value, str):
                    for name in QUOTED.findall(inner.value):
                        found.setdefault(name, f"{path.name}:{node.lineno}")
            call = node.exc
            if isinstance(call, ast.Call) and getattr(call.func, "id", None) in OPTION_ERRORS \
                    and call.args and isinstance(call.args[0], ast.Constant):
                found.setdefault(str(call.args[0].value), f"{path.name}:{node.lineno}")
    return found


def every_flag() -> set[str]:
    flags = set()
    for module, attribute, _ in COMMANDS.values():
        command = getattr(importlib.import_module(module), attribute)
        for parameter in command.params:
            flags.update(o for o in parameter.opts if o.startswith("--"))
    return flags


def test_every_quoted_option_name_has_its_flag():
    """Each name is a flag of some command, or one of the options only the Python API sets
    (kept quoted); none of those is a flag (it would then be rendered wrongly)."""
    names = quoted_names_in_raises()
    assert len(names) > 30  # the scan sees the messages
    flags = every_flag()
    missing = {name: place for name, place in names.items()
               if name not in LIBRARY_ONLY and flag_of(name) not in flags}
    assert not missing, missing
    assert not {"--" + name.replace("_", "-") for name in LIBRARY_ONLY} & flags
    assert LIBRARY_ONLY <= set(names)  # no stale entries
