"""Pinned text outputs compared as text with numbers in it: every character outside the
numbers must be the same, and every number the same up to floating-point rounding.

Why not bytes: the last digits of a computed number depend on the numpy, scipy and
Pinocchio builds a fresh install gets (SIMD paths, BLAS kernels, libm). Moving from numpy 2.3
to 2.4 (and pin / scipy releases of the same month) changed the pinned outputs by at most
2e-9 relative (an identification of the complete model, ill-conditioned by design; most
numbers by 1e-16) and by 1e-13 absolute near zero. A change of behaviour moves the numbers by
far more. ``RTOL`` and ``ATOL`` sit between the two. Comparisons within one install (same
seed, ``--jobs`` N against one process) stay byte-exact elsewhere in the tests.
"""

from __future__ import annotations

import math
import re

RTOL = 1e-7
ATOL = 1e-10  # in the file's own units (mm, mrad, m, rad): far below any reported digit
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?|nan|inf")


def _close(expected: str, actual: str) -> bool:
    if expected == actual:
        return True
    a, b = float(expected), float(actual)
    return math.isclose(a, b, rel_tol=RTOL, abs_tol=ATOL)


def first_difference(expected: str, actual: str) -> str | None:
    """None when ``actual`` is ``expected`` up to rounding, else where they first differ."""
    if expected == actual:
        return None
    text_expected, text_actual = _NUMBER.split(expected), _NUMBER.split(actual)
    if text_expected != text_actual:
        for line, (x, y) in enumerate(zip(expected.splitlines(), actual.splitlines()), 1):
            if _NUMBER.split(x) != _NUMBER.split(y):
                return f"line {line}: text differs: {x!r} != {y!r}"
        return "the number of lines differs"
    for x, y in zip(_NUMBER.findall(expected), _NUMBER.findall(actual)):
        if not _close(x, y):
            return f"number {x} became {y}"
    return None

