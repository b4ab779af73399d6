"""Named points (reference guides, targets of a registration): CSV ``point, x, y, z`` in mm."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from calibkit.arguments import file_path
from calibkit.errors import InputError
from calibkit.io.columns import MAX_DISTANCE_M, UNIT_HINT
from calibkit.io.csv_table import CsvTable
from calibkit.units import m_to_mm, mm_to_m


def read_points(path: str | Path) -> dict[str, np.ndarray]:
    """Named points (m) from a CSV with columns point, x, y, z (mm)."""
    path = file_path("path", path)
    table = CsvTable.read(path)
    if not table.has("point"):
        raise InputError("missing column 'point' (expected point, x, y, z in mm)", file=path)
    values = mm_to_m(table.numbers(["x", "y", "z"], what="a coordinate in mm",
                                   limit=m_to_mm(MAX_DISTANCE_M), hint=UNIT_HINT))
    names = table.column_text("point")
    points = {}
    for i, name in enumerate(names):
        if name in points:
            raise InputError(f"point '{name}' appears twice", file=path,
                             row=table.line_number(i), column="point")
        points[name] = values[i]
    return points
