"""Checks of the Python API's arguments and settings fields.

Each check returns the value in its plain form (a Python ``int``, ``float``, ``bool``, a tuple
of floats, a float array) or raises :class:`InvalidOption` naming the argument, what it takes
and what it got, so that a wrong call fails at once with one line instead of a ``TypeError``
deep inside, or a result computed from nonsense. ``bool`` is no number here (``True`` is no
count of poses); numpy scalars are numbers.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Sequence
from typing import cast

import numpy as np

from calibkit.errors import InvalidOption, shown_value


def _is_integer(value: object) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def _is_real(value: object) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def _range_phrase(low: float | None, high: float | None, low_open: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>' if low_open else '>='} {low:g}")
    if high is not None:
        parts.append(f"<= {high:g}")
    return " and ".join(parts)


def integer(name: str, value: object, low: int | None = None, high: int | None = None) -> int:
    """``value`` as an int, which it must be (no float, no bool), within [low, high]."""
    whole = int(cast(numbers.Integral, value)) if _is_integer(value) else None
    if whole is None or (low is not None and whole < low) \
            or (high is not None and whole > high):
        raise InvalidOption(name, value,
                            f"an integer {_range_phrase(low, high, False)}".rstrip())
    return whole


def number(name: str, value: object, low: float | None = None, high: float | None = None, *,
           low_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float within [low, high] (``low_open``: above ``low``); ``unit``
    names its unit in the message."""
    try:
        real = float(cast(numbers.Real, value)) if _is_real(value) else float("nan")
    except OverflowError:  # an integer beyond any float
        real = float("inf")
    if not np.isfinite(real) or (low is not None and (real <= low if low_open else real < low)) \
            or (high is not None and real > high):
        limits = _range_phrase(low, high, low_open)
        expected = " ".join(p for p in ("a finite number", limits, f"({unit})" if unit else "")
                            if p)
        raise InvalidOption(name, value, expected)
    return real


def optional_number(name: str, value: object, low: float | None = None,
                    high: float | None = None, *, low_open: bool = False,
                    unit: str = "") -> float | None:
    """None, or ``value`` checked by :func:`number`."""
    return None if value is None else number(name, value, low, high, low_open=low_open,
                                             unit=unit)


def flag(name: str, value: object) -> bool:
    """``value``, which must be True or False."""
    if not isinstance(value, bool | np.bool_):
        raise InvalidOption(name, value, "True or False")
    return bool(value)


def point(name: str, value: object, size: int = 3, unit: str = "m") -> tuple[float, ...]:
    """``value`` as ``size`` finite floats (a sequence or an array of that many)."""
    return tuple(float(v) for v in vector(name, value, size, f"finite numbers ({unit})"))


def points(name: str, value: object, unit: str = "m") -> tuple[tuple[float, float, float], ...]:
    """``value`` as a tuple of points, each three finite floats."""
    array = _float_array(value)
    if array is not None and array.size == 0:
        return ()
    if array is None or array.ndim != 2 or array.shape[1] != 3 \
            or not np.all(np.isfinite(array)):
        raise InvalidOption(name, value, f"points of 3 finite numbers each ({unit})",
                            shown=described(value))
    return tuple((float(x), float(y), float(z)) for x, y, z in array)


def vector(name: str, value: object, size: int, what: str = "finite numbers") -> np.ndarray:
    """``value`` as a float array of shape (size,), every entry finite."""
    array = _float_array(value)
    if array is None or array.shape != (size,) or not np.all(np.isfinite(array)):
        raise InvalidOption(name, value, f"{size} {what}", shown=described(value))
    return array


def joint_rows(name: str, value: object, n_joints: int, *, single: bool = False) -> np.ndarray:
    """``value`` as a float array (n, n_joints) of finite joint values (rad; m for a
    prismatic joint), n >= 1; with ``single`` one configuration (n_joints,) is accepted too
    (returned as one row)."""
    array = _float_array(value)
    if array is not None and single and array.ndim == 1:
        array = array[None, :]
    if array is None or array.ndim != 2 or array.shape[1] != n_joints or len(array) == 0 \
            or not np.all(np.isfinite(array)):
        shape = f"(n, {n_joints})" + (f" or ({n_joints},)" if single else "")
        raise InvalidOption(name, value, f"an array {shape} of finite joint values (rad; m "
                            "for a prismatic joint), n >= 1", shown=described(value))
    return array


def instance(name: str, value: object, kind: type, what: str | None = None) -> object:
    """``value``, which must be a ``kind``."""
    if not isinstance(value, kind):
        article = "an" if kind.__name__[0] in "AEIOU" else "a"
        raise InvalidOption(name, value, what or f"{article} {kind.__name__}",
                            shown=described(value))
    return value


# the largest |R^T R - I| of a rotation given as a pose (float round-off of a product of
# many rotations is ~1e-15; a scaled or sheared matrix is far off)
ROTATION_TOLERANCE = 1e-6


def rigid_pose(name: str, value: object, what: str) -> object:
    """``value``, which must be a pinocchio SE3 with a finite translation and a proper
    rotation (orthonormal, det +1)."""
    import pinocchio as pin  # noqa: PLC0415 - the foundations load without Pinocchio

    instance(name, value, pin.SE3, what)
    rotation, translation = value.rotation, value.translation  # type: ignore[attr-defined]
    if not (np.all(np.isfinite(rotation)) and np.all(np.isfinite(translation))):
        raise InvalidOption(name, value, f"{what} with finite numbers",
                            shown="a pose with NaN or infinite entries")
    error = float(np.abs(rotation.T @ rotation - np.eye(3)).max())
    if error > ROTATION_TOLERANCE or np.linalg.det(rotation) <= 0:
        shown = f"a rotation {error:.3g} from orthonormal" if error > ROTATION_TOLERANCE \
            else "a reflection (an orthonormal matrix of determinant -1)"
        raise InvalidOption(name, value, f"{what} whose rotation is orthonormal with "
                            "determinant +1", shown=shown)
    return value


def parameter_names(name: str, value: object) -> tuple[str, ...]:
    """``value`` as a tuple of strings (a single string is refused: it is no list of
    names)."""
    if isinstance(value, str) or not isinstance(value, Sequence | set | frozenset) \
            or not all(isinstance(v, str) for v in value):
        raise InvalidOption(name, value, "a sequence of parameter names (strings)",
                            shown=described(value))
    return tuple(value)


def file_path(name: str, value: object,
              what: str = "a file path (text or a pathlib.Path)") -> str:
    """``value``, a file's path (text or a path object), as text."""
    if not isinstance(value, str | os.PathLike) or str(value) == "":
        raise InvalidOption(name, value, what, shown=described(value))
    return os.fspath(value) if isinstance(value, os.PathLike) else value


def marker_numbers(value: object, name: str = "markers") -> tuple[int, ...]:
    """``value`` (the argument ``name``) as marker numbers (the ``N`` of the columns ``xN,
    yN, zN``), each an integer >= 1, none twice."""
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
    if isinstance(value, str) or not isinstance(value, Sequence) or not value \
            or not all(_is_integer(v) and int(cast(int, v)) >= 1 for v in value) \
            or len(set(value)) != len(value):
        raise InvalidOption(name, value, "marker numbers (integers >= 1, each once)",
                            shown=described(value))
    return tuple(int(v) for v in value)


def number_array(name: str, value: object, what: str) -> np.ndarray:
    """``value`` as a float array (a copy), which must be numbers: integers or reals, not
    text, objects, booleans, complex numbers or a ragged nesting of lists (``what``: what
    ``name`` takes). Shapes and finiteness are the caller's to check."""
    array = _float_array(value)
    if array is None:
        raise InvalidOption(name, value, what, shown=described(value))
    return array


def _float_array(value: object) -> np.ndarray | None:
    """``value`` as a float array, None if it is not numbers (text, objects, ragged)."""
    if isinstance(value, str | bytes | dict) or value is None:
        return None
    try:
        array = np.asarray(value)
    except ValueError:  # ragged
        return None
    if array.dtype.kind not in "iuf":
        return None
    return array.astype(float)


def described(value: object) -> str:
    """A value as a message shows it: an array by its shape and type, a long sequence by its
    length, anything else as :class:`InvalidOption` shows it; numbers with NaN or infinite
    entries say how many (the shape alone looks right)."""
    shown = _described(value)
    array = None if isinstance(value, numbers.Number) else _float_array(value)
    if array is not None and array.size and not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array)))
        return f"{shown}, with {bad} NaN or infinite {'entries' if bad > 1 else 'entry'}"
    return shown


def _described(value: object) -> str:
    if isinstance(value, np.ndarray):
        if value.ndim == 1 and value.size <= 6 and value.dtype.kind in "iuf":
            return "(" + ", ".join(f"{v:g}" for v in value) + ")"
        return f"an array of shape {value.shape} ({value.dtype})"
    if isinstance(value, list | tuple) and len(value) > 4:
        return f"a {type(value).__name__} of {len(value)} items"
    if not isinstance(value, str | numbers.Number | list | tuple | None):
        name = type(value).__name__
        return f"{'an' if name[0] in 'AEIOUaeiou' else 'a'} {name}"
    return shown_value(value)
