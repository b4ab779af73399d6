"""``calibkit --config run.toml COMMAND``: option defaults per command from a TOML file
(stdlib ``tomllib``), one table per command, keys = long option names::

    [simulate]
    noise = "N2"
    random-sets = 50

    [identify]
    model = "complete"
    fix = ["a2", "d4"]
    compliance = ["J2", "J3"]    # the same as "J2,J3"
    payload = [5.0, 0, 0, 50]    # the same as "5.0,0,0,50"

An array of numbers or strings for an option that takes a comma-separated text (``X,Y,Z``,
``J2,J3``, ...) is that text; a repeatable option takes an array of them. A relative file name
(a measurements file, ``out``, a URDF for ``robot``, a file for ``nominal`` or ``deviations``)
is relative to the config file's folder.
Options given on the command line win. Unknown commands or options are errors."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import click

from calibkit.errors import InputError
from calibkit.io.files import check_input_file


def load_default_map(path: str, group: click.Group,
                     keys_written: dict[str, dict[str, str]] | None = None) -> dict:
    """click's ``default_map`` from the TOML file at ``path``: {command: {parameter name: value}};
    an InputError for a missing or malformed file, an unknown command or an unknown option.
    ``keys_written`` (if given) receives {command: {parameter name: the key as the file
    writes it}}, for messages about the values."""
    check_input_file(Path(path), "a TOML file", missing="config file not found")
    try:  # a BOM allowed, as in the CSV and JSON inputs
        document = tomllib.loads(Path(path).read_bytes().decode("utf-8-sig"))
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", file=path) from None
    except RecursionError:
        raise InputError("not valid TOML (arrays or tables nested too deeply)",
                         file=path) from None
    except UnicodeDecodeError:
        raise InputError("not a text file (expected TOML in UTF-8)", file=path) from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML ({exc})", file=path) from None
    default_map = {}
    context = click.get_current_context(silent=True)
    names = group.list_commands(context) if context is not None else sorted(group.commands)
    for command_name, table in document.items():
        command = group.get_command(context, command_name) if context is not None and \
            command_name in names else None
        if command is None or not isinstance(table, dict):
            raise InputError(f"[{command_name}] is not a calibkit command (expected one of "
                             f"{', '.join(names)})", file=path)
        # option name -> (its parameter, whether it is the off spelling of an on/off flag:
        # report = true for --no-report/--report sets no_report to false)
        by_option: dict[str, tuple[click.Parameter, bool]] = {}
        for parameter in command.params:
            for option in getattr(parameter, "opts", []):
                by_option[option.lstrip("-")] = (parameter, False)
            for option in getattr(parameter, "secondary_opts", []):
                by_option[option.lstrip("-")] = (parameter, True)
        defaults = {}
        keys: dict[str, str] = {}
        for key, value in table.items():
            entry = by_option.get(key) or by_option.get(key.replace("_", "-"))
            if entry is None:
                raise InputError(f"[{command_name}] has no option '{key}'", file=path)
            found, inverted = entry
            if found.name in keys:  # max_iter and max-iter: the last would win silently
                raise InputError(f"[{command_name}] sets one option twice, as "
                                 f"'{keys[found.name]}' and '{key}'", file=path)
            keys[str(found.name)] = key
            option_value = _option_value(found, value, f"[{command_name}] {key}", path)
            defaults[found.name] = not option_value if inverted else option_value
        default_map[command_name] = defaults
        if keys_written is not None:
            keys_written[command_name] = keys
    return default_map


def _option_value(parameter: click.Parameter, value, where: str, path: str):
    """A TOML value as the option takes it: true or false for a flag; a text for a file
    option; a text for a text option (an array of scalars joined by commas, for each element
    of a repeatable one; a number as written); a number or text the option's type accepts
    otherwise, checked here so that the error names the file and key (click named only the
    flag, which the user never typed, and showed Python's repr of the value). A repeatable
    option takes an array, one element per value, or one value: a scalar, or an array of
    numbers for a text option (``marker = [0, 0, 50]`` is one marker, as ``--marker
    0,0,50``; ``marker = [[0, 0, 50], [0, 60, 30]]`` two)."""
    if getattr(parameter, "is_flag", False):
        if not isinstance(value, bool):
            raise InputError(f"{where}: expected true or false, got {_shown(value)}", file=path)
        return value
    if getattr(parameter, "multiple", False):
        numbers = isinstance(value, list) and value and all(
            isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
        one = not isinstance(value, list) or (
            numbers and isinstance(parameter.type, click.types.StringParamType))
        values = [value] if one else value
        return [_one_value(parameter, v, where, path) for v in values]
    return _one_value(parameter, value, where, path)


# text options that take a file or one of these words (a built-in robot, the thesis's
# deviations, ...): a value that is none of the words is a file name if it has a suffix or
# a folder, or (SUFFIXLESS_FILE_OPTIONS) names a file beside the config file; else it stays
# a word, which the command refuses as a mistyped one
FILE_OR_WORD_OPTIONS = {"robot_spec": ("irb6600", "irb120", "ur5", "ur10", "panda"),
                        "nominal": ("irb6600",), "deviations": ("thesis", "random")}
# the options of FILE_OR_WORD_OPTIONS whose file may have no suffix (a robot's is a .urdf)
SUFFIXLESS_FILE_OPTIONS = frozenset({"nominal", "deviations"})


def _one_value(parameter: click.Parameter, value, where: str, path: str):
    words = FILE_OR_WORD_OPTIONS.get(str(parameter.name))
    if words is not None and isinstance(value, str) and value not in words and (
            Path(value).suffix or "/" in value or (
                parameter.name in SUFFIXLESS_FILE_OPTIONS
                and os.path.lexists(_beside_config(value, path)))):
        return _beside_config(value, path)  # a file (a typo stays a word)
    if isinstance(parameter.type, click.types.StringParamType):
        return _text(parameter, _joined(value), where, path)
    if isinstance(parameter.type, click.Path):
        return _beside_config(_text(parameter, value, where, path), path)
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise InputError(f"{where}: expected a number or a text, got {_shown(value)}",
                         file=path)
    try:
        parameter.type.convert(value, parameter, None)
    except click.BadParameter as exc:
        raise InputError(f"{where}: {exc.message}", file=path) from None
    return value


def _beside_config(file_name: str, config_path: str) -> str:
    """A file named in a config file: a relative name is relative to the config file's
    folder, as written there (it was taken from the current folder: a config run from
    elsewhere said "m40.csv: file not found")."""
    if not file_name or Path(file_name).is_absolute():
        return file_name
    return str(Path(config_path).parent / file_name)


def _text(parameter: click.Parameter, value, where: str, path: str) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool) and \
            not isinstance(parameter.type, click.Path):
        return str(value)
    if not isinstance(value, str):
        expected = "a file name" if isinstance(parameter.type, click.Path) else "a text"
        raise InputError(f"{where}: expected {expected}, got {_shown(value)}", file=path)
    return value


def _shown(value) -> str:
    kind = {bool: "a boolean", int: "a number", float: "a number", list: "an array",
            dict: "a table"}.get(type(value), type(value).__name__)
    return f"{kind} ({str(value)[:40]})"


def _joined(value):
    if isinstance(value, list) and value and all(
            isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in value):
        return ",".join(str(v) for v in value)
    return value
