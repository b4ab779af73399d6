"""Marker columns that repeat another marker's coordinates in every row: a copy of one point.

Two labels tracking one reflector, or a pasted column, give two "markers" whose measured
positions coincide to the last digit in every pose. A fit takes them as independent points:
each copy adds the same residuals again, and the standard errors shrink by sqrt(copies)
(review r224 F6: 200 copies of a UR5's marker 1 gave errors 8.2 times smaller; one copy
13-15 % smaller, sqrt(4/3) for three markers) with nothing to show for it. Two distinct
reflectors are never at one point, and two measurements of one reflector differ by their
noise, so coordinates equal in every row are a mistake: refused, not warned of (a warning
beside standard errors that are wrong had left them in the output files as if they held).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def copied_markers(positions: np.ndarray) -> list[tuple[int, int]]:
    """(first, copy) index pairs (0-based, first < copy) of the markers of ``positions``
    ((n, K, 3); NaN for a marker not seen) whose coordinates are the same, to the bit, as an
    earlier marker's in every row, seen in the same rows; a marker seen in no row copies
    nothing (held-out data's markers never seen)."""
    array = np.asarray(positions, dtype=float)
    if array.ndim != 3 or array.shape[1] < 2:
        return []
    first_of: dict[bytes, int] = {}
    pairs = []
    for k in range(array.shape[1]):
        column = array[:, k, :]
        seen = ~np.isnan(column).all(axis=1)
        if not seen.any():
            continue
        # + 0.0 makes -0.0 the same as 0.0; unseen rows all NaN, the same bytes
        key = seen.tobytes() + np.where(seen[:, None], column + 0.0, 0.0).tobytes()
        if key in first_of:
            pairs.append((first_of[key], k))
        else:
            first_of[key] = k
    return pairs


def copied_markers_message(marker_ids: Sequence[int], pairs: list[tuple[int, int]],
                           remedy: str = "remove the copies, or choose the markers "
                                         "(`markers`)") -> str:
    """What is wrong with the copied markers ``pairs`` (indices into ``marker_ids``, from
    :func:`copied_markers`), and ``remedy``, what to do: one line."""
    first, copy = (marker_ids[i] for i in pairs[0])
    more = len(pairs) - 1
    others = f"; {more} more marker{'s' if more > 1 else ''} repeat{'' if more > 1 else 's'} " \
        "another's" if more else ""
    return (f"markers {first} and {copy} have the same coordinates in every row (columns "
            f"x{copy}, y{copy}, z{copy} repeat x{first}, y{first}, z{first}{others}): two "
            "labels of one reflector, or a pasted column? A point counted k times shrinks the "
            f"standard errors by up to sqrt(k), wrongly; {remedy}")


# two reflectors' centres closer than this (m) are one point given twice: a reflector is
# larger (a 0.5 inch SMR's centre is 6.35 mm in from its surface, a photogrammetry dot a few
# mm across), so markers of a design (candidates, select) this close are a copy (review r225
# M4: `--marker 0,0,50` twice met `--min-markers 2` with one reflector and raised select's O1
# from 9.37 to 12.10)
COINCIDENT_MARKERS_M = 1e-3


def coincident_markers(points_m: Sequence[Sequence[float]],
                       tolerance_m: float = COINCIDENT_MARKERS_M) -> tuple[int, int] | None:
    """The first pair (i, j), i < j (0-based), of the points ``points_m`` (m) closer than
    ``tolerance_m`` to each other; None when every two are farther apart."""
    points = np.asarray(points_m, dtype=float).reshape(-1, 3)
    for j in range(1, len(points)):
        distances = np.linalg.norm(points[:j] - points[j], axis=1)
        close = np.flatnonzero(distances < tolerance_m)
        if close.size:
            return int(close[0]), j
    return None
