"""The one place where library errors become command-line messages: backticked API option
names (``calibkit.errors``) are shown as the flags that set them, and each error class maps to
its exit status."""

from __future__ import annotations

import contextvars
import re
from dataclasses import dataclass

import click

from calibkit.errors import CalibkitError

# API option name -> command-line flag, where the flag is not the name with dashes.
FLAGS = {
    "max_iterations": "--max-iter",
    "fixed": "--fix",
    "start": "--set",
    "sigma_position_mm": "--sigma-pos",
    "sigma_rotation_mrad": "--sigma-rot",
    "sigma_position_m": "--sigma-pos",
    "sigma_rotation_rad": "--sigma-rot",
    "seeds": "--seed-joints",
    "robot_T_measurement": "--registration",
    "identify_base": "--base-known",
    "max_incline_rad": "--max-incline",
    "floor_z_m": "--floor",
    "max_z_m": "--max-z",
    "beam_radius_m": "--beam-radius",
    "spec": "--robot",
    "payload_mass_kg": "--payload",
    "payload_com_tip_m": "--payload",
    "payload_com_tip_mm": "--payload",
    "gravity_direction": "--gravity",
    "gravity_direction_base": "--gravity",
    "gravity_direction_measurement": "--gravity",
    "gravity_frame": "--gravity",
    "gravity_placed_by": "--gravity",
    "stiffness_nm_per_rad": "--stiffness",
    "true_gains_ppm": "--true-gains",
    "lower": "--bounds",
    "upper": "--bounds",
    "markers_m": "--marker",
    "marker_normals": "--marker",
    "min_markers": "--min-markers",
    "kind": "--measure",
    "deviations_file": "--deviations",
    "true_values": "--deviations",
    "values": "--parameters",
    "validation": "--validate",
    "validation_payload_mass_kg": "--validate-payload",
    "validation_payload_com_tip_m": "--validate-payload",
    "target": "--poses",
    "check_joint_limits": "--ignore-joint-limits",
    "sensor_m": "--sensor",
    "sensor_mm": "--sensor",
    "sigma_m": "--sigma-pos",
    "joint1_range_rad": "--joint1-range",
    "max_incline_deg": "--max-incline",
    "floor_mm": "--floor",
    "beam_radius_mm": "--beam-radius",
    "max_range_m": "--max-range",
    "max_range_mm": "--max-range",
    "markers_mm": "--marker",
    "module": "--rapid-module",
    "procedure": "--rapid-proc",
    "tool": "--rapid-tool",
    "nominal_tool": "--rapid-nominal-tool",
    "motion": "--rapid-motion",
    "tool_mass_kg": "--tool-mass",
    "tool_cog_mm": "--tool-cog",
    "out_dir": "--out",  # the API's folder argument (Calibration.save, Simulation.save)
}

# API options that no command-line flag sets (the command line always passes valid values
# for them): their names stay as they are in a message
LIBRARY_ONLY = frozenset({"form", "tolerance", "setup", "payload_mass_known", "initial",
                          "joint_error_prior_rad", "options", "settings", "rng", "sigmas",
                          "workcell", "data", "before", "progress", "complete", "report",
                          "corrections", "configurations", "target_prefix", "marker_ids",
                          "line_numbers", "rotations", "positions", "sigma_axes",
                          "point_is_frame", "warn", "calibration_payload", "source",
                          "chain", "unidentified", "calibration_loads", "indices",
                          "comment", "absorbed", "joint_range", "covariance",
                          "noise_m", "unexplained_position_rms_m", "model_error_ratio",
                          "sigmas_stated", "seen", "held_out",
                          "geometry", "base_identified", "joint_names",
                          "noise_position_m", "noise_rotation_rad", "link_inertials", "payloads"})

_OPTION = re.compile(r"`([A-Za-z_][A-Za-z0-9_]*)`")
# an API option's setting that the command line sets by a flag of its own (the library's
# message names the argument a script passes, review r221b): the option name of that flag
_SETTINGS = {"`check_joint_limits=False`": "`ignore_joint_limits`"}


def flag_of(name: str) -> str:
    """The command-line flag of API option ``name`` (the quoted name for a library-only
    option)."""
    if name in LIBRARY_ONLY:
        return f"`{name}`"
    return FLAGS.get(name, "--" + name.replace("_", "-"))


def one_line(text: str) -> str:
    """``text`` on one line: line breaks (e.g. echoed from an option value) escaped, and the
    bytes of a file name that is not UTF-8 (which Python holds as lone surrogates) shown as
    ``\\xff``, not as ``\\udcff``."""
    try:
        shown = text.encode("utf-8", "surrogateescape").decode("utf-8", "backslashreplace")
    except UnicodeEncodeError:  # a surrogate that is no escaped byte: shown as it is
        shown = text
    return shown.strip().replace("\r", "\\r").replace("\n", "\\n")


@dataclass(frozen=True)
class ConfigKeys:
    """The options of a command that the ``--config`` file set: {flag: key as written}."""

    path: str
    command: str
    keys: dict[str, str]


class ConfiguredOptionError(Exception):
    """A library error of a command run with ``--config``, and the options the file set."""

    def __init__(self, error: CalibkitError, config: ConfigKeys) -> None:
        super().__init__(str(error))
        self.error, self.config = error, config


# a flag as a message names an option: after a space, a bracket or the start, and not part
# of a path or a value (--set=a2=--x)
_FLAG = r"(?<![^\s(,;])--[A-Za-z][A-Za-z0-9-]*(?![\w/=-]|\.\w)"
# a quoted value ('--out' as a value is a value): its quote opens after a space, a bracket,
# an equals sign or the start and closes before anything but a letter or digit (not the
# apostrophes of "the robot's tip ... the file's positions")
_QUOTED = r"(?<![^\s(=,])'[^']*'(?!\w)"
_QUOTED_OR_FLAG = re.compile(f"({_QUOTED})|({_FLAG})")


def render(error: CalibkitError, config: ConfigKeys | None = None) -> str:
    """The message of ``error`` for the command line: one line, flags for option names; an
    option the ``config`` file set is named by its key and the file's table (``noise
    (run.toml [simulate]) takes ...``), not by a flag the user never typed."""
    return config_named(render_text(str(error)), config)


def config_named(text: str, config: ConfigKeys | None) -> str:
    """``text`` (a command-line message) with each flag of an option that ``config`` set
    replaced by that option's key and the file's table."""
    if config is None:
        return text

    def named(match: re.Match) -> str:
        key = None if match.group(1) else config.keys.get(match.group(0))
        return match.group(0) if key is None else f"{key} ({config.path} [{config.command}])"

    return _QUOTED_OR_FLAG.sub(named, text)


def render_text(text: str) -> str:
    """A library message (an error's, a warning's) for the command line: one line, flags for
    the quoted option names."""
    for setting, option in _SETTINGS.items():
        text = text.replace(setting, option)
    return one_line(_OPTION.sub(lambda m: flag_of(m.group(1)), text))


# the options the --config file set for the command running now (calibkit.cli.app sets it
# around each command), for the names in its warnings
CONFIG_KEYS: contextvars.ContextVar[ConfigKeys | None] = contextvars.ContextVar(
    "calibkit_config_keys", default=None)


def warning_line(text: str) -> str:
    """The ``warning:`` line of a library warning: flags for the quoted option names, the
    config file's keys for the options it set."""
    return f"warning: {command_line_wording(text)}"


def command_line_wording(text: str) -> str:
    """A library warning as the command line prints it (without ``warning:``), for the
    files a command writes too: summary.json and report.html named `sigma_position_m`
    where the terminal said --sigma-pos."""
    return config_named(render_text(text), CONFIG_KEYS.get())


def echo_warning(text: str) -> None:
    """Print a command-line warning (its options named by their flags; paths and values as
    they are, a backtick too) on standard error, one line, with the config file's keys
    for the options it set."""
    click.echo(f"warning: {config_named(one_line(text), CONFIG_KEYS.get())}", err=True)
