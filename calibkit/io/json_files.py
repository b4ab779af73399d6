"""JSON as calibkit writes and reads it: strict (RFC 8259) both ways.

Python's json module writes ``NaN`` and ``Infinity`` (not JSON) and reads them back, reads
``1e400`` as infinity and recurses without limit. Written documents carry ``null`` where a
value is not a finite number; read documents may hold finite numbers only."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from calibkit.arguments import file_path
from calibkit.errors import InputError
from calibkit.io.files import check_input_file


def finite_or_null(value: Any) -> Any:
    """``value`` with every non-finite float (at any depth) replaced by None."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: finite_or_null(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [finite_or_null(v) for v in value]
    return value


def json_text(document: Any) -> str:
    """Indented strict JSON text with a final newline: objects and lists of lists or objects
    one entry per line (``json.dumps(indent=2)``'s layout), a list of plain values (numbers,
    texts, null) on one line, so that a matrix is a row per line."""
    return _indented(finite_or_null(document), "") + "\n"


def _indented(value: Any, margin: str) -> str:
    """``value`` as JSON, its nested lines indented by ``margin`` plus two spaces."""
    inner = margin + "  "
    if isinstance(value, dict) and value:
        entries = (f"{inner}{json.dumps(str(k))}: {_indented(v, inner)}"
                   for k, v in value.items())
        return "{\n" + ",\n".join(entries) + f"\n{margin}}}"
    if isinstance(value, list | tuple) and any(isinstance(v, dict | list | tuple) and v
                                               for v in value):
        return "[\n" + ",\n".join(inner + _indented(v, inner) for v in value) + f"\n{margin}]"
    if isinstance(value, list | tuple):  # plain values (an empty list or object is plain)
        return "[" + ", ".join(_indented(v, inner) for v in value) + "]"
    return json.dumps(value, allow_nan=False)


class _NotFinite(ValueError):
    pass


def _reject_constant(name: str) -> float:
    raise _NotFinite(f"{name} is not a JSON number")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise _NotFinite(f"{text} is too large for a number")
    return value


# an integer of more digits lies beyond a float's range (1.8e308) at any rate (and past
# Python's own limit, 4300 digits, its conversion raised a ValueError json does not name)
MAX_INTEGER_DIGITS = 400


def _bounded_int(text: str) -> int:
    """An integer within a float's range, as a number of a calibkit document is."""
    digits = len(text.lstrip("-"))
    value = int(text) if digits <= MAX_INTEGER_DIGITS else None
    if value is None or abs(value) > sys.float_info.max:
        raise _NotFinite(f"an integer of {digits} digits is too large for a number")
    return value


class _RepeatedKey(ValueError):
    pass


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict:
    """A JSON object as a dict; a key given twice (json keeps the last silently) raises."""
    document: dict = {}
    for key, value in pairs:
        if key in document:
            raise _RepeatedKey(key)
        document[key] = value
    return document


def read_json(path: str | Path) -> Any:
    """The document in a JSON file: an InputError naming the file for anything that is not
    strict JSON with finite numbers."""
    path = Path(file_path("path", path))
    check_input_file(path, "a JSON file")
    try:
        text = path.read_bytes().decode("utf-8-sig")
    except OSError as exc:
        raise InputError(f"cannot be read ({exc.strerror or exc})", file=str(path)) from None
    except UnicodeDecodeError:
        raise InputError("not a text file (expected JSON in UTF-8)", file=str(path)) from None
    return parse_json(text, str(path))


def parse_json(text: str, source: str) -> Any:
    """The document of a strict JSON ``text`` (read from the file ``source``): an InputError
    naming it for anything that is not strict JSON with finite numbers and distinct keys."""
    try:
        return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float,
                          parse_int=_bounded_int, object_pairs_hook=_unique_keys)
    except _NotFinite as exc:
        raise InputError(f"not valid JSON: {exc}", file=source) from None
    except _RepeatedKey as exc:
        raise InputError(f"key '{exc}' appears twice in one object (which one holds?)",
                         file=source) from None
    except json.JSONDecodeError as exc:
        raise InputError(f"not valid JSON ({exc.msg} at line {exc.lineno}, column "
                         f"{exc.colno})", file=source) from None
    except RecursionError:
        raise InputError("not a JSON document calibkit reads (nested too deeply)",
                         file=source) from None
