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
``J2,J3``, ...) is that text; a repeatable option takes an array of them. Options given on
the command line win. Unknown commands or options are errors."""

from __future__ import annotations

import tomllib
from pathlib import Path

import click

from calibkit.errors import InputError


def load_default_map(path: str, group: click.Group) -> dict:
    """click's ``default_map`` from the TOML file at ``path``: {command: {parameter name: value}};
    an InputError for a missing or malformed file, an unknown command or an unknown option."""
    try:
        document = tomllib.loads(Path(path).read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise InputError("config file not found", file=path) from None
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
        by_option: dict[str, click.Parameter] = {}
        for parameter in command.params:
            for option in getattr(parameter, "opts", []):
                by_option[option.lstrip("-")] = parameter
        defaults = {}
        for key, value in table.items():
            found = by_option.get(key) or by_option.get(key.replace("_", "-"))
            if found is None:
                raise InputError(f"[{command_name}] has no option '{key}'", file=path)
            defaults[found.name] = _option_value(found, value)
        default_map[command_name] = defaults
    return default_map


def _option_value(parameter: click.Parameter, value):
    """A TOML value as the option takes it: an array of scalars joined by commas for a text
    option (each element of a repeatable one); anything else as it is, for click to check."""
    if not isinstance(parameter.type, click.types.StringParamType):
        return value
    if getattr(parameter, "multiple", False) and isinstance(value, list):
        return [_joined(v) for v in value]
    return _joined(value)


def _joined(value):
    if isinstance(value, list) and value and all(
            isinstance(v, (int, float, str)) and not isinstance(v, bool) for v in value):
        return ",".join(str(v) for v in value)
    return value
