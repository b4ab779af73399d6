"""One root exception; bad input maps to exit status 2, numerical failure to 3."""

from __future__ import annotations


class CalibkitError(Exception):
    """Root of every error calibkit raises on purpose."""

    exit_status = 1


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
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


class NumericalError(CalibkitError):
    """The computation failed (rank deficiency, no convergence, unreachable pose).

    The message says what failed and what to try.
    """

    exit_status = 3
