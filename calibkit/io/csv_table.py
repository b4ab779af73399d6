"""A CSV file read as named columns, with numeric columns validated row by row."""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibkit.arguments import file_path
from calibkit.errors import InputError
from calibkit.io.files import check_input_file
from calibkit.io.numbers import parse_number


@dataclass(frozen=True, eq=False)
class CsvTable:
    """Header and text cells of a CSV file; ``source`` names it in error messages."""

    source: str
    header: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]

    @classmethod
    def read(cls, path: str | Path) -> CsvTable:
        """The CSV file at ``path`` (UTF-8, a BOM allowed); an InputError if it is missing,
        unreadable or malformed (see :meth:`parse`)."""
        path = Path(file_path("path", path))
        check_input_file(path, "a CSV file")
        try:
            text = path.read_text(encoding="utf-8-sig")
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"cannot read as UTF-8 text ({exc})", file=str(path)) from None
        return cls.parse(text, str(path))

    @classmethod
    def parse(cls, text: str, source: str) -> CsvTable:
        """The CSV ``text`` (named ``source`` in errors); blank rows are skipped. An InputError for
        an empty or repeated column name, a row with the wrong number of fields, or no data rows."""
        reader = csv.reader(io.StringIO(text))
        try:
            lines = [row for row in reader]
        except csv.Error as exc:  # a field longer than the csv module's limit (128 KiB)
            raise InputError(f"not a CSV table calibkit reads ({exc})", file=source,
                             row=reader.line_num) from None
        if not lines or not any(cell.strip() for cell in lines[0]):
            raise InputError("empty file; expected a header row", file=source)
        header = tuple(cell.strip() for cell in lines[0])
        _check_header_line(header, source)
        seen = set()
        for k, name in enumerate(header):
            if not name:
                beside = f" (after '{header[k - 1]}')" if k else \
                    " (the first; an index column written by pandas?)"
                raise InputError(f"column {k + 1} has no name in the header{beside}",
                                 file=source, row=1)
            if name in seen:
                raise InputError(f"column '{name}' appears twice in the header", file=source,
                                 row=1)
            seen.add(name)
        rows = []
        for number, row in enumerate(lines[1:], start=2):
            if not any(cell.strip() for cell in row):
                continue
            _refuse_second_header(row, header, source, number)
            if len(row) != len(header):
                raise InputError(f"{len(row)} fields, expected {len(header)} as in the header",
                                 file=source, row=number)
            rows.append((number, tuple(cell.strip() for cell in row)))
        if not rows:
            raise InputError("no data rows after the header", file=source)
        table = cls(source, header, tuple(r for _, r in rows))
        object.__setattr__(table, "_line_numbers", tuple(n for n, _ in rows))
        return table

    def __len__(self) -> int:
        return len(self.rows)

    def line_number(self, row_index: int) -> int:
        """Line in the file of data row ``row_index`` (0-based)."""
        return self._line_numbers[row_index]  # type: ignore[attr-defined]

    def has(self, name: str) -> bool:
        """Whether the header has a column ``name``."""
        return name in self.header

    def numbers(self, names: list[str] | tuple[str, ...], what: str = "a number",
                limit: float | None = None, hint: str = "",
                allow_blank: bool = False, skip: frozenset[int] = frozenset()) -> np.ndarray:
        """Columns ``names`` as a float array (rows, len(names)); every cell must be finite
        and, with ``limit``, at most ``limit`` in magnitude (``hint``: what a larger value
        suggests, e.g. "; are these degrees?"; ``allow_blank``: an empty or NaN cell, as a
        camera leaves for a marker it did not see, is NaN instead of an error; ``skip``: rows
        (0-based) not read, NaN: a line left out)."""
        missing = [n for n in names if n not in self.header]
        if missing:
            header = ", ".join(n if n.isprintable() else repr(n) for n in self.header)  # NUL
            raise InputError(
                f"missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
                f"(header has {header})", file=self.source)
        indices = [self.header.index(n) for n in names]
        values = np.empty((len(self.rows), len(names)))
        for i, row in enumerate(self.rows):
            if i in skip:
                values[i] = np.nan
                continue
            for j, k in enumerate(indices):
                value = parse_number(row[k])
                if value is None and allow_blank and is_blank(row[k]):
                    values[i, j] = np.nan
                    continue
                if value is None:
                    raise InputError(f"expected {what} (a finite decimal number), got "
                                     f"{_shown(row[k])}", file=self.source,
                                     row=self.line_number(i), column=names[j])
                if limit is not None and abs(value) > limit:
                    raise InputError(f"expected {what} within +-{limit:g}, got "
                                     f"{_shown(row[k])}{hint}", file=self.source,
                                     row=self.line_number(i), column=names[j])
                values[i, j] = value
        return values

    def column_text(self, name: str) -> list[str]:
        """The text cells of column ``name``, one per data row; a ValueError if there is no such
        column."""
        k = self.header.index(name)
        return [row[k] for row in self.rows]


def format_csv(header: list[str], rows: list[list[str]]) -> str:
    """CSV text with a header row and '\\n' line endings."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return buffer.getvalue()


def format_number(value: float) -> str:
    """Shortest text that reads back as the same float."""
    value = float(value)
    return "0" if value == 0.0 else repr(value)


def is_blank(text: str) -> bool:
    """Whether a cell holds no value: empty, or a NaN or NA as spreadsheets and numpy
    write a value that is missing."""
    return text.strip().lower() in ("", "nan", "-nan", "+nan", "na", "n/a", "null", "none")


def _shown(text: str) -> str:
    """A cell as an error message shows it: quoted, one line, at most 40 characters."""
    bom = text.startswith(_BOM)  # shown as a word, not as '\ufeff'
    text = text.removeprefix(_BOM)
    shown = repr(text if len(text) <= 40 else text[:37] + "...")
    return f"{shown} (after a byte order mark)" if bom else shown


_BOM = "\ufeff"


def _refuse_second_header(row: list[str], header: tuple[str, ...], source: str,
                          line: int) -> None:
    """An InputError for a data line that holds the header's column names again (a byte
    order mark before them too: an export's, where files were joined): a cell "expected a
    joint value, got 'q1'" had not said so (review r224 F10)."""
    cells = [cell.strip() for cell in row]
    bom = bool(cells) and cells[0].startswith(_BOM)
    if bom:
        cells[0] = cells[0].removeprefix(_BOM).strip()
    if len(cells) > 1 and set(cells) == set(header):
        raise InputError("a second header line (the column names of line 1 again"
                         f"{', after a byte order mark' if bom else ''}): files "
                         "concatenated? Keep one header, or read the files apart",
                         file=source, row=line)


def _check_header_line(header: tuple[str, ...], source: str) -> None:
    """An InputError for a first line that is a comment, is data (numbers only: a file written
    without its header) or is not split by commas (a table written with ';' or tabs): what
    the header needs, not a field count or a repeated column name of a later check."""
    if header[0].startswith("#"):
        raise InputError("the first line starts with '#'; it must be the header, the column "
                         "names comma-separated, without comment lines (numpy's savetxt "
                         "writes its header so unless given comments='')", file=source, row=1)
    if all(parse_number(cell) is not None for cell in header):  # a file without its header
        raise InputError("this looks like data (numbers), not a header: the first line must "
                         "name the columns (comma-separated, as docs/interface.md lists "
                         "them)", file=source, row=1)
    if len(header) == 1:
        for separator, name in ((";", "semicolons"), ("\t", "tabs")):
            if separator in header[0]:
                raise InputError(f"the header is separated by {name}; calibkit reads "
                                 "comma-separated files (with '.' as the decimal point)",
                                 file=source, row=1)
