"""Joint and pose columns of the CSV formats (INTERFACE.md): joints in rad (prismatic mm),
positions in mm, orientation as Z-Y-X Euler angles in rad."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pinocchio as pin

from calibkit.errors import CalibkitWarning, InputError
from calibkit.geometry import euler_zyx_from_rotation
from calibkit.io.csv_table import CsvTable
from calibkit.io.orientation_columns import (
    EULER_COLUMNS,
    orientation_columns,
    read_rotations,
)
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.joint_range import joint_unit
from calibkit.units import length_scale_to_m

POSE_COLUMNS = ("x", "y", "z", *EULER_COLUMNS)
# what a measured or commanded pose can hold: positions within 1 km of the robot (a laser
# tracker measures tens of metres); Z-Y-X angles within one turn (MAX_EULER_ANGLE_RAD)
MAX_DISTANCE_M = 1000.0
UNIT_HINT = "; a unit mistake?"
_JOINT_COLUMN = re.compile(r"^q(\d+)$")


def joint_columns(table: CsvTable, chain: KinematicChain) -> list[str]:
    """The joint column names used by ``table``: q1..qN, else the URDF joint names."""
    n = chain.n_joints
    numbered = [f"q{i}" for i in range(1, n + 1)]
    # a joint of the URDF named q<k> (a gripper's q8 past a 7-joint chain's tip) is read by
    # its name below, as any joint name is
    urdf_joints = {*chain.joint_names, *chain.other_joint_names}
    extra = sorted((c for c in table.header if (m := _JOINT_COLUMN.match(c)) and int(m[1]) > n
                    and c not in urdf_joints), key=lambda c: int(c[1:]))
    if extra:
        raise InputError(f"extra joint column {', '.join(extra)}: robot '{chain.name}' has {n} "
                         f"joints (q1..q{n})", file=table.source)
    # a side branch's joint (a head's, a wheel's) is data; one above the base moves the
    # chain; one past the tip (a gripper's) is data that would matter if the measured point
    # moved with it (a --tip short of the tool), which the warning asks about
    off_chain = [c for c in table.header if c in chain.other_joint_names
                 and c not in chain.side_joint_names and c not in chain.past_tip_joint_names]
    if off_chain:
        raise InputError(f"column '{off_chain[0]}' is a joint of the URDF that is not on the "
                         f"chain {chain.base_name} -> {chain.tip_name} (its joints: "
                         f"{', '.join(chain.joint_names)}) but above its base, where it moves "
                         f"the whole chain: a --base short of the robot's? If it does not move "
                         f"the chain, rename the column (as '{off_chain[0]}_value') to keep "
                         f"it as data", file=table.source)
    past_tip = [c for c in table.header if c in chain.past_tip_joint_names]
    if past_tip:
        warnings.warn(f"{table.source}: {', '.join(past_tip[:3])}"
                      f"{', ...' if len(past_tip) > 3 else ''}: "
                      f"joint{'s' if len(past_tip) > 1 else ''} of the URDF past the chain's "
                      f"last joint, beside or beyond the tip {chain.tip_name} (a gripper's?), "
                      "read as data: "
                      f"{'they move' if len(past_tip) > 1 else 'it moves'} links beyond the "
                      "chain, not its tip frame; if the measured points sit on such a link, "
                      "give that link as --tip", CalibkitWarning, stacklevel=2)
    named_too = [c for c in chain.joint_names if table.has(c) and c not in numbered]
    if all(table.has(c) for c in numbered) and named_too:
        raise InputError(f"both q1..q{n} and joint name column(s) {', '.join(named_too)}: "
                         "which are the joint values? (keep one set)", file=table.source)
    if all(table.has(c) for c in numbered):
        return numbered
    if all(table.has(c) for c in chain.joint_names):
        return list(chain.joint_names)
    missing = [c for c in numbered if not table.has(c)]
    named = "" if chain.joint_names == tuple(numbered) else \
        f" or the joint names {', '.join(chain.joint_names)}"
    if named and any(table.has(c) for c in chain.joint_names):  # by name, some missing
        missing = [c for c in chain.joint_names if not table.has(c)]
    side = [c for c in table.header if c in chain.side_joint_names]
    read_as_data = "" if not side else (
        f" (the file's {', '.join(side[:3])}{', ...' if len(side) > 3 else ''}: joint"
        f"{'s' if len(side) > 1 else ''} of the URDF on a side branch off the chain "
        f"{chain.base_name} -> {chain.tip_name}, read as data)")
    fixed = [c for c in table.header if c in chain.joints.fixed_names]
    not_read = "" if not fixed else (
        f" ({', '.join(fixed)} {'is a fixed joint' if len(fixed) == 1 else 'are fixed joints'} "
        f"of the chain, not read as {'a joint value' if len(fixed) == 1 else 'joint values'}: "
        f"q1..q{n} number the moving joints only)")
    # q0..q6 for a 7-joint chain: the unread q0 is the clue that the numbering is shifted
    zero_based = "" if not table.has("q0") or "q0" in urdf_joints else (
        f" (the file's column q0 is not read: q1..q{n} number the joints from 1; are the "
        "file's joint columns numbered from 0?)")
    raise InputError(f"missing joint column{'s' if len(missing) > 1 else ''} "
                     f"{', '.join(missing)}; expected q1..q{n}{named}{read_as_data}{not_read}"
                     f"{zero_based}", file=table.source)


# Joint values may lie this share of a joint's range outside its limits (URDF limits can be
# conservative, encoders read a little past them); farther out they are a unit mistake.
LIMIT_MARGIN_SHARE = 0.05


def read_joints(table: CsvTable, chain: KinematicChain, length_unit: str = "mm",
                check_limits: bool = True) -> np.ndarray:
    """Joint values (rows, N) in rad and m; with ``check_limits`` every value must lie
    within the joint's limits widened by LIMIT_MARGIN_SHARE of its range."""
    columns = joint_columns(table, chain)
    q = table.numbers(columns, what="a joint value")
    scale = length_scale_to_m(length_unit)
    for k, joint_type in enumerate(chain.joint_types):
        if joint_type is JointType.PRISMATIC:
            q[:, k] *= scale
    if check_limits:
        _check_limits(q, table, chain, columns, length_unit)
    return q


def _check_limits(q: np.ndarray, table: CsvTable, chain: KinematicChain,
                  columns: list[str], length_unit: str) -> None:
    outside = outside_limits(q, chain, length_unit)
    if outside is not None:
        i, k, message = outside
        raise InputError(f"{message} (`check_joint_limits=False` accepts them)", file=table.source,
                         row=table.line_number(i), column=columns[k])


def outside_limits(q: np.ndarray, chain: KinematicChain,
                   length_unit: str | None = None) -> tuple[int, int, str] | None:
    """The first joint value of ``q`` (rows, N; rad, m) outside its joint's limits widened by
    LIMIT_MARGIN_SHARE of the range, as (row, joint, what is wrong with it), or None.
    ``length_unit``: a file's (mm, m), in which a prismatic joint's value is shown and whose
    option the hint names; None: the API's SI arrays (m)."""
    lower, upper = np.asarray(chain.lower, float), np.asarray(chain.upper, float)
    bounded = np.isfinite(lower) & np.isfinite(upper)
    margin = np.where(bounded, LIMIT_MARGIN_SHARE * (upper - lower), 0.0)
    with np.errstate(invalid="ignore"):
        outside = bounded & ((q < lower - margin) | (q > upper + margin))
    if not outside.any():
        return None
    i, k = (int(v) for v in np.argwhere(outside)[0])
    revolute = chain.joint_types[k] is JointType.REVOLUTE
    shown, unit = joint_unit(chain.joint_types[k], length_unit or "m")

    # a prismatic joint's unit is suspected where the value is over ten times the limits'
    # magnitude and would fit them in mm (a file in mm read as m, the API's arrays, in m,
    # given in mm; the reverse makes values too small to leave the limits): -0.1 m or
    # 0.6 m for [0, 0.31] m are out of range, not in mm (review r218b)
    value = float(q[i, k])
    suspect = abs(value) > 10.0 * max(abs(lower[k]), abs(upper[k])) and \
        lower[k] - margin[k] <= value / 1e3 <= upper[k] + margin[k]
    if revolute:
        hint = "; are these degrees?"
    elif not suspect:
        hint = ""
    else:  # the API has no length unit to check: its prismatic joints are in m
        hint = "; check `length_unit`" if length_unit else \
            "; prismatic joints are in m (mm given?)"
    return i, k, (
        f"{q[i, k] * shown:g} {unit} is outside the joint's limits [{lower[k] * shown:g}, "
        f"{upper[k] * shown:g}] {unit} (by more than {LIMIT_MARGIN_SHARE:.0%} of its range; "
        f"{int(outside.sum())} value(s) in all){hint}")


def read_poses(table: CsvTable, length_unit: str = "mm") -> list[pin.SE3]:
    """Poses from x, y, z and gx, gy, gz (Eq. 4.15) or qw, qx, qy, qz columns
    (:mod:`calibkit.io.orientation_columns`), positions in m."""
    scale = length_scale_to_m(length_unit)
    positions = table.numbers(list(POSE_COLUMNS[:3]), what=f"a position in {length_unit}")
    rotations = read_rotations(table, orientation_columns(table) or EULER_COLUMNS)
    return [pin.SE3(r, p * scale) for p, r in zip(positions, rotations)]


def pose_cells(pose: pin.SE3, length_unit: str = "mm") -> list[float]:
    """x, y, z in ``length_unit`` (mm or m: the files' unit) and gx, gy, gz in rad of a pose
    given in m."""
    scale = 1.0 / length_scale_to_m(length_unit)
    return [*(pose.translation * scale), *euler_zyx_from_rotation(pose.rotation)]


def joint_cells(q: np.ndarray, chain: KinematicChain, length_unit: str = "mm") -> list[float]:
    """Joint values for a file: rad, and ``length_unit`` (mm or m) for prismatic joints."""
    scale = 1.0 / length_scale_to_m(length_unit)
    return [v * scale if t is JointType.PRISMATIC else v for v, t in zip(q, chain.joint_types)]
