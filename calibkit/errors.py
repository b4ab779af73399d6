"""One root exception; bad input maps to exit status 2, numerical failure to 3.

Messages speak the library's words: where a message points at an option, it names the option
as the Python API does, in backticks (``"raise `max_iterations`"``). The command line shows the
same message with its own flag in place of each backticked name (``calibkit.cli.errors``), so
the translation lives in one place. Each error carries its data as attributes.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum
from numbers import Real
from typing import TypeVar


class CalibkitError(Exception):
    """Root of every error calibkit raises on purpose."""

    exit_status = 1

    def __reduce__(self) -> tuple:
        """Pickled as its message and attributes, without calling ``__init__`` again (whose
        arguments differ per class): an error raised in a ``simulate --jobs`` worker reaches
        the command's process as it was raised."""
        return (_rebuilt_error, (type(self), self.args, self.__dict__))


def _rebuilt_error(cls: type, args: tuple, state: dict) -> CalibkitError:
    error = cls.__new__(cls, *args)
    error.args = args
    error.__dict__.update(state)
    return error


class CalibkitWarning(UserWarning):
    """A result that stands but may mislead (``warnings.warn``; the command line prints it
    as one ``warning:`` line)."""


class InputError(CalibkitError):
    """A file, column, row, value or option the user gave is not what was expected.

    The message names where (file, line, column or option) and what was expected;
    ``row`` is the line number in the file (the header is line 1).
    """

    exit_status = 2

    def __init__(self, message: str, *, file: str | None = None, row: int | None = None,
                 column: str | None = None) -> None:
        where = []
        if file is not None:
            where.append(str(file))
        if row is not None:
            where.append(f"line {row}")
        if column is not None:
            where.append(f"column '{column}'")
        self.file, self.row, self.column = file, row, column
        self.detail = message
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class InvalidOption(InputError):
    """An option's value is not one it accepts: ``option`` (its API name), ``value`` and
    ``expected`` (a phrase, or the list of accepted values); ``shown``: how the message shows
    the value (default: itself, text quoted, at most 80 characters)."""

    def __init__(self, option: str, value: object, expected: str | Sequence[str], *,
                 shown: str | None = None) -> None:
        self.option, self.value = option, value
        self.expected = expected if isinstance(expected, str) else tuple(expected)
        wanted = expected if isinstance(expected, str) else \
            f"one of {', '.join(str(e) for e in expected)}"
        got = shown if shown is not None else shown_value(value)  # shown: e.g. an array's shape
        super().__init__(f"`{option}` must be {wanted}, got {got}")


Choice = TypeVar("Choice", bound=StrEnum)


def choice(options: type[Choice], option: str, value: object) -> Choice:
    """``value`` (a member of ``options`` or its string) as a member; an
    :class:`InvalidOption` naming ``option`` and the accepted values otherwise."""
    if isinstance(value, options):
        return value
    if isinstance(value, str):
        try:
            return options(value)
        except ValueError:
            pass
    raise InvalidOption(option, value, [m.value for m in options])


class UnknownParameter(InputError):
    """A parameter name that the model does not have; ``valid`` lists the names it has;
    ``option``: the option that named it (None: a file's row)."""

    def __init__(self, name: str, valid: Sequence[str], *, file: str | None = None,
                 row: int | None = None, column: str | None = None,
                 option: str | None = None) -> None:
        self.name, self.valid, self.option = name, tuple(valid), option
        what = f"unknown parameter '{name}'" if option is None else \
            f"`{option}` names an unknown parameter '{name}'"
        super().__init__(f"{what}; expected one of {', '.join(valid)}", file=file, row=row,
                         column=column)


class NumericalError(CalibkitError):
    """The computation failed (rank deficiency, no convergence, unreachable pose).

    The message says what failed and what to try.
    """

    exit_status = 3


class RankDeficient(NumericalError):
    """The design does not identify ``parameters``; ``joints`` are the joints (1-based
    numbers) whose values do not vary enough in the data to excite them, if any."""

    def __init__(self, message: str, parameters: Sequence[str] = (),
                 joints: Sequence[int] = ()) -> None:
        self.parameters, self.joints = tuple(parameters), tuple(joints)
        super().__init__(message)


class NoConvergence(NumericalError):
    """The solver stopped without meeting its tolerances after ``iterations``."""

    def __init__(self, message: str, iterations: int, solver_message: str = "") -> None:
        self.iterations, self.solver_message = iterations, solver_message
        super().__init__(message)


class UnreachableTargets(NumericalError):
    """Targets (0-based ``rows``) that no joint solution inside the limits reaches."""

    def __init__(self, message: str, rows: Sequence[int]) -> None:
        self.rows = tuple(int(r) for r in rows)
        super().__init__(message)


class UnsafeTargets(UnreachableTargets):
    """Targets (0-based ``rows``) without a compensated solution that is safe to send: each
    of ``problems`` is (row, check, detail) with check one of ``unreachable``, ``limit`` (a
    joint past its limit), ``configuration`` (another arm configuration than the one asked)
    and ``jump`` (a joint farther than the allowed jump from its seed)."""

    CHECKS = ("unreachable", "limit", "configuration", "jump")

    def __init__(self, message: str, problems: Sequence[tuple[int, str, str]]) -> None:
        self.problems = tuple((int(row), str(check), str(detail))
                              for row, check, detail in problems)
        super().__init__(message, sorted({row for row, _, _ in self.problems}))


def shown_value(value: object) -> str:
    """A value as a message shows it: text quoted (a text choice, a StrEnum member, as its
    text), one line, at most 80 characters."""
    if isinstance(value, str):
        text = repr(str(value))
    elif isinstance(value, tuple | list) and value and all(
            isinstance(v, Real) and not isinstance(v, bool) for v in value):
        text = "(" + ", ".join(f"{float(v):g}" for v in value) + ")"  # not np.float64(...)
    else:
        text = str(value)
    text = text.replace("\n", "\\n").replace("\r", "\\r")
    return text if len(text) <= 80 else text[:77] + "..."
