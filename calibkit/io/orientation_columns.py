"""The orientation columns of a pose CSV, read into rotation matrices: Z-Y-X Euler angles
``gx, gy, gz`` (rad, R = Rz(gz) Ry(gy) Rx(gx), thesis Eq. 4.15) or a unit quaternion
``qw, qx, qy, qz`` (scalar first by name, in any column order; q and -q are the same
rotation), as laser trackers and motion-capture systems export it.

Columns of another orientation convention (``rx, ry, rz``, ``roll, pitch, yaw``, KUKA's
``a, b, c``) are refused rather than ignored: a file with only them would be read as
position data, and a 6-DoF measurement silently lose its orientation.
"""

from __future__ import annotations

from collections.abc import Collection

import numpy as np
import pinocchio as pin

from calibkit.errors import InputError
from calibkit.geometry import rotation_from_euler_zyx
from calibkit.io.csv_table import CsvTable

EULER_COLUMNS = ("gx", "gy", "gz")
QUATERNION_COLUMNS = ("qw", "qx", "qy", "qz")
# a quaternion written with 4 decimals is unit to ~1e-4; one farther from unit is not a
# rotation (a column mix-up, a scaled or a missing component), and is named by its row
QUATERNION_NORM_TOLERANCE = 1e-3
# what a Z-Y-X angle can be: within one turn (larger: degrees, or not an angle)
MAX_EULER_ANGLE_RAD = 2.0 * np.pi
DEGREES_HINT = "; are these degrees?"
# orientation columns of other conventions, by their names in lower case without "_" and
# spaces: a file with all of one of them and neither of the above is refused (its
# orientation would be ignored). Controllers' and trackers' exports: rx, ry, rz or rot_x..;
# roll, pitch, yaw; KUKA's A, B, C; Fanuc's W, P, R; alpha, beta, gamma; quat_w..quat_z.
OTHER_CONVENTIONS = (("rx", "ry", "rz"), ("rotx", "roty", "rotz"), ("roll", "pitch", "yaw"),
                     ("a", "b", "c"), ("w", "p", "r"), ("alpha", "beta", "gamma"),
                     ("quatw", "quatx", "quaty", "quatz"))
ACCEPTED = ("gx, gy, gz (Z-Y-X Euler angles, rad) or qw, qx, qy, qz (a unit quaternion, "
            "scalar first)")


def orientation_columns(table: CsvTable, joint_columns: Collection[str] = ()
                        ) -> tuple[str, ...] | None:
    """The orientation columns of ``table``: EULER_COLUMNS, QUATERNION_COLUMNS, or None
    (positions only). An InputError for a partial set, for both sets, and, without either,
    for a triple of another convention (``joint_columns``, the joints' own names, excepted)."""
    found = []
    for columns in (EULER_COLUMNS, QUATERNION_COLUMNS):
        present = [c for c in columns if table.has(c) and c not in joint_columns]
        if present and len(present) < len(columns):
            missing = [c for c in columns if c not in present]
            raise InputError(f"orientation needs {', '.join(columns)}; missing "
                             f"{', '.join(missing)}", file=table.source)
        if present:
            found.append(columns)
    if len(found) > 1:
        raise InputError("two orientations: gx, gy, gz and qw, qx, qy, qz (keep one)",
                         file=table.source)
    if found:
        return found[0]
    names = {_plain(c): c for c in table.header if c not in joint_columns}
    for convention in OTHER_CONVENTIONS:
        if all(c in names for c in convention):
            shown = ", ".join(names[c] for c in convention)
            raise InputError(f"columns {shown} look like an orientation, which calibkit does "
                             f"not read (the rows would have none): give {ACCEPTED}, or "
                             "rename them", file=table.source)
    return None


def _plain(column: str) -> str:
    """A column name in lower case without "_", "-" and spaces (rot_x -> rotx)."""
    return "".join(ch for ch in column.lower() if ch not in "_- ")


def read_rotations(table: CsvTable, columns: tuple[str, ...]) -> np.ndarray:
    """(rows, 3, 3) rotation matrices from ``columns`` (EULER_COLUMNS or
    QUATERNION_COLUMNS) of ``table``."""
    if columns == QUATERNION_COLUMNS:
        quaternions = table.numbers(list(columns), what="a quaternion component")
        norms = np.linalg.norm(quaternions, axis=1)
        bad = np.flatnonzero(np.abs(norms - 1.0) > QUATERNION_NORM_TOLERANCE)
        if len(bad):
            i = int(bad[0])
            raise InputError(f"qw, qx, qy, qz must be a unit quaternion (norm 1 within "
                             f"{QUATERNION_NORM_TOLERANCE:g}), got norm {norms[i]:.6g}",
                             file=table.source, row=table.line_number(i), column="qw")
        return np.array([pin.Quaternion(*(q / n)).toRotationMatrix()
                         for q, n in zip(quaternions, norms)])
    angles = table.numbers(list(columns), what="an angle in rad", limit=MAX_EULER_ANGLE_RAD,
                           hint=DEGREES_HINT)
    return np.array([rotation_from_euler_zyx(*a) for a in angles])
