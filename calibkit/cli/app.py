"""The click application: the command group, its commands, and the translation of every
error into one ``error:`` line and an exit status."""

from __future__ import annotations

import contextlib
import functools
import importlib
import sys
import warnings
from collections.abc import Callable, Iterator
from typing import Any, TextIO, cast

import click
import numpy

from calibkit.blas_threads import single_blas_thread
from calibkit.cli.config import load_default_map
from calibkit.cli.errors import (
    CONFIG_KEYS,
    ConfigKeys,
    ConfiguredOptionError,
    one_line,
    render,
    warning_line,
)
from calibkit.errors import CalibkitError, CalibkitWarning

# command name -> (module, attribute, one line for `calibkit --help`): a command's module
# (and what it imports: Pinocchio, matplotlib, ...) loads only when that command runs or its
# own help is shown; the list of commands imports none of them.
COMMANDS = {
    "demo": ("calibkit.cli.demo", "demo_command",
             "FK of random IRB 6600 poses, then all closed-form IK."),
    "fk": ("calibkit.cli.kinematics", "fk_command",
           "Forward kinematics of every row of a joints CSV."),
    "ik": ("calibkit.cli.kinematics", "ik_command",
           "Inverse kinematics: every branch within the limits, or one."),
    "identify": ("calibkit.cli.identify", "identify_command",
                 "Identify the geometric parameters (and joint compliances)."),
    "identifiability": ("calibkit.cli.identify", "identifiability_command",
                        "Table 4.1 for any robot, model and measurement type."),
    "candidates": ("calibkit.cli.selection", "candidates_command",
                   "Random poses in the joint limits that face the sensor."),
    "select": ("calibkit.cli.selection", "select_command",
               "Optimal pose selection (thesis Sec. 4.3)."),
    "simulate": ("calibkit.cli.simulate", "simulate_command",
                 "Thesis chapter 5 on a simulated robot."),
    "calibrate": ("calibkit.cli.calibrate", "calibrate_command",
                  "Select poses, identify on them, validate on the rest."),
    "register": ("calibkit.cli.calibrate", "register_command",
                 "Tracker-to-robot frame from measured reference guides."),
    "correct": ("calibkit.cli.correct", "correct_command",
                "Compensated joint targets for desired poses (RAPID too)."),
    "view": ("calibkit.cli.view", "view_command",
             "Meshcat scene: nominal ghost and calibrated robot."),
}


class LazyGroup(click.Group):
    """A group whose commands are imported on first use (click's documented pattern)."""

    def list_commands(self, ctx: click.Context) -> list[str]:
        """Names of all commands, sorted, without importing them."""
        return sorted(COMMANDS)

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        """The command ``name``, its module imported now; None for an unknown name."""
        if name not in COMMANDS:
            return None
        module, attribute, _ = COMMANDS[name]
        command = cast(click.Command, getattr(importlib.import_module(module), attribute))
        if "invoke" not in vars(command):  # once per command object
            command.invoke = _naming_config_keys(command.invoke)  # type: ignore[method-assign,assignment]
        return command

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        """The "Commands" section of ``calibkit --help`` from :data:`COMMANDS`, as click
        writes it, without importing a command."""
        with formatter.section("Commands"):
            formatter.write_dl([(name, COMMANDS[name][2]) for name in self.list_commands(ctx)])


def _naming_config_keys(invoke: Callable[[click.Context], Any]) -> Callable[[click.Context], Any]:
    """A command's ``invoke`` whose library errors and warnings name the options that the
    ``--config`` file set by the file and key, not by a flag the user never typed."""
    @functools.wraps(invoke)
    def invoke_naming_config_keys(ctx: click.Context) -> Any:
        config = _config_keys(ctx)
        if config is None:
            return invoke(ctx)
        token = CONFIG_KEYS.set(config)
        try:
            return invoke(ctx)
        except CalibkitError as error:
            raise ConfiguredOptionError(error, config) from error
        finally:
            CONFIG_KEYS.reset(token)
    return invoke_naming_config_keys


def _config_keys(ctx: click.Context) -> ConfigKeys | None:
    """The options of the command of ``ctx`` that the ``--config`` file set ({flag: key as
    the file writes it}), or None without a config file."""
    root = ctx.find_root()
    path = root.meta.get("calibkit.config")
    if path is None:
        return None
    written = root.meta.get("calibkit.config_keys", {}).get(ctx.info_name, {})
    keys = {}
    for parameter in ctx.command.params:
        name = str(parameter.name)
        if ctx.get_parameter_source(name) is click.core.ParameterSource.DEFAULT_MAP:
            key = written.get(name, name)
            for option in (*parameter.opts, *parameter.secondary_opts):
                # the spelling the file wrote (report = false is --report's key, not
                # --no-report's: that would say the opposite)
                if option.lstrip("-").replace("-", "_") == key.replace("-", "_"):
                    keys[option] = key
    return ConfigKeys(path, str(ctx.info_name), keys)


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="calibkit")
@click.option("--config", "config_paths", multiple=True, type=click.Path(dir_okay=False),
              help="TOML file with option defaults per command ([simulate], [identify], ...).")
@click.pass_context
def cli(ctx: click.Context, config_paths: tuple[str, ...]) -> None:
    """Kinematic calibration of industrial robots (modified DH / Hayati)."""
    if len(config_paths) > 1:  # the last had won in silence
        raise click.UsageError(f"--config is given {len(config_paths)} times "
                               f"({', '.join(config_paths)}); give one file")
    config_path = config_paths[0] if config_paths else None
    ctx.meta["calibkit.config"] = config_path
    if config_path is not None:
        keys: dict[str, dict[str, str]] = {}
        ctx.meta["calibkit.config_keys"] = keys
        ctx.default_map = load_default_map(config_path, cli, keys)


def run(argv: list[str] | None = None) -> int:
    """Run one command; errors become one ``error:`` line and an exit status."""
    if argv is None:
        argv = sys.argv[1:]
    if not argv:
        click.echo("error: no command given; run 'calibkit --help' for the commands "
                   f"({', '.join(sorted(COMMANDS))})", err=True)
        return 2
    try:
        # every command's matrices are small (blas_threads.py); numpy's floating-point
        # warnings are not printed (they are lines of numpy's source): what they warn of
        # ends as a value calibkit checks and reports in its one line
        with single_blas_thread(), numpy.errstate(all="ignore"), _named_stdout(), \
                _warnings_as_lines():
            cli.main(args=argv, prog_name="calibkit", standalone_mode=False)
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except click.exceptions.NoArgsIsHelpError as exc:  # a group or command without arguments
        click.echo(exc.ctx.get_help() if exc.ctx else str(exc))
        return 2
    except click.ClickException as exc:
        click.echo(f"error: {one_line(_config_located(exc) or exc.format_message())}",
                   err=True)
        return 2
    except CalibkitError as exc:
        click.echo(f"error: {render(exc)}", err=True)
        return exc.exit_status
    except ConfiguredOptionError as exc:
        click.echo(f"error: {render(exc.error, exc.config)}", err=True)
        return exc.error.exit_status
    except OSError as exc:  # the file system refused (unwritable place, name too long, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        click.echo(f"error: {one_line(where + (exc.strerror or str(exc)))}", err=True)
        return 2
    except MemoryError:  # a problem too large for the memory this process may use
        click.echo("error: out of memory: the problem is too large for this machine (fewer "
                   "poses or candidates, or a machine with more memory)", err=True)
        return 3
    return 0


def _config_located(error: click.ClickException) -> str | None:
    """The message of click's check of a value the ``--config`` file set (a file option
    naming a folder, ...), located as the file's own checks are (``run.toml: [fk] out:
    ...``), not by the flag the user never typed; None for any other error."""
    if not isinstance(error, click.BadParameter) or error.ctx is None or error.param is None:
        return None
    context, name = error.ctx, str(error.param.name)
    path = context.find_root().meta.get("calibkit.config")
    if path is None or context.get_parameter_source(name) \
            is not click.core.ParameterSource.DEFAULT_MAP:
        return None
    key = context.find_root().meta.get("calibkit.config_keys", {}).get(
        context.info_name, {}).get(name, name)
    return f"{path}: [{context.info_name}] {key}: {error.message}"


@contextlib.contextmanager
def _warnings_as_lines() -> Iterator[None]:
    """The library's :class:`~calibkit.errors.CalibkitWarning`s printed as one ``warning:``
    line each on standard error, with flags for the option names, as errors are
    (``calibkit.cli.errors``; Python's own format adds the file and line of the call);
    every other warning is shown as Python shows it."""
    with warnings.catch_warnings():
        warnings.simplefilter("always", CalibkitWarning)
        shown = warnings.showwarning
        printed: set[str] = set()  # each once (a model built twice warns twice)

        def show(message, category, filename, lineno, file=None, line=None) -> None:
            if issubclass(category, CalibkitWarning):
                text = warning_line(str(message))
                if text not in printed:
                    printed.add(text)
                    click.echo(text, err=True)
            else:
                shown(message, category, filename, lineno, file, line)
        warnings.showwarning = show
        yield


class _NamedStdout:
    """Standard output whose write errors name it: the OSError of a failed write to a stream
    names no file, so a full disk or a closed pipe behind ``> out.txt`` would be reported as
    a bare "No space left on device". Everything else is the stream's own."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def write(self, text: str) -> int:
        """Write ``text``; an OSError names standard output."""
        try:
            return self._stream.write(text)
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, "standard output") from None

    def flush(self) -> None:
        """Flush; an OSError names standard output."""
        try:
            self._stream.flush()
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, "standard output") from None

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


@contextlib.contextmanager
def _named_stdout():
    """``sys.stdout`` as a :class:`_NamedStdout` while a command runs."""
    previous = sys.stdout
    sys.stdout = cast(TextIO, _NamedStdout(previous))
    try:
        yield
    finally:
        sys.stdout = previous
