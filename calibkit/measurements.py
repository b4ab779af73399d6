"""Measured data sets: joint values with full poses (position + orientation) or positions of
K markers, with per-row standard deviations; read from the CSV formats of INTERFACE.md."""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import Enum

import numpy as np

from calibkit.arguments import (
    ROTATION_TOLERANCE,
    described,
    marker_numbers,
    number,
    number_array,
)
from calibkit.dynamics.row_payloads import RowPayloads
from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.io.columns import (
    MAX_DISTANCE_M,
    UNIT_HINT,
    joint_columns,
    read_joints,
)
from calibkit.io.csv_table import CsvTable
from calibkit.io.marker_copies import copied_markers, copied_markers_message
from calibkit.io.orientation_columns import (
    EULER_COLUMNS,
    QUATERNION_COLUMNS,
    orientation_columns,
    read_rotations,
)
from calibkit.model.chain import KinematicChain
from calibkit.model.joint_range import UNIT_SLIP_SPREAD_SHARE, refuse_unit_slip
from calibkit.units import length_scale_to_m, mm_to_m, mrad_to_rad

_MARKER_X = re.compile(r"^x(\d+)$")
SIGMA_POSITION_COLUMNS = ("sx", "sy", "sz")
SIGMA_ROTATION_COLUMNS = ("sgx", "sgy", "sgz")
MEASUREMENT_COLUMNS = ("x", "y", "z", *EULER_COLUMNS, *QUATERNION_COLUMNS,
                       *SIGMA_POSITION_COLUMNS, *SIGMA_ROTATION_COLUMNS)
_MARKER_COLUMN = re.compile(r"^[xyz](0|[1-9]\d*)$")  # a number without leading zeros
# The standard deviations a measurement can have: a nanometre (nanoradian) to a kilometre
# (a thousand radians). Beyond them the weights 1/sigma (squared in the information matrix)
# overflow or vanish: a position sigma of 1e-308 m stopped the pose selection with numpy's
# "Eigenvalues did not converge".
# The ranges in the command line's units; in SI by the same conversions as its values.
SIGMA_POSITION_RANGE_MM = (1e-6, 1e6)
SIGMA_ROTATION_RANGE_MRAD = (1e-6, 1e6)
SIGMA_POSITION_RANGE_M = (mm_to_m(SIGMA_POSITION_RANGE_MM[0]), mm_to_m(SIGMA_POSITION_RANGE_MM[1]))
SIGMA_ROTATION_RANGE_RAD = (mrad_to_rad(SIGMA_ROTATION_RANGE_MRAD[0]),
                            mrad_to_rad(SIGMA_ROTATION_RANGE_MRAD[1]))


class MeasurementKind(Enum):
    """Full pose (6 residual rows per pose) or positions (3 per marker per pose)."""

    POSE = "pose"
    POSITION = "position"


_ARRAY_FIELDS = ("joints", "positions", "rotations", "sigma_position", "sigma_rotation")

# a marker farther than this from the tip frame is on no tool (millimetres given as metres)
MAX_MARKER_OFFSET_M = 10.0


def far_marker(offsets: Sequence[Sequence[float]], limit: float) -> tuple[int, float] | None:
    """(its number, 1-based, and its distance) of the first marker offset farther than
    ``limit`` from the tip (``offsets`` and ``limit`` in one unit); None if none is."""
    for k, offset in enumerate(offsets, 1):
        distance = math.hypot(*(float(v) for v in offset))  # no overflow: 1e308 mm is no inf
        if distance > limit:
            return k, distance
    return None


def _read_only_copy(values: object) -> np.ndarray:
    array = np.array(values, dtype=float)  # a copy, whatever was given
    array.flags.writeable = False
    return array


def _check_shapes(data: MeasurementSet) -> None:
    """An :class:`InvalidOption` naming the first field of ``data`` whose shape, values or
    presence do not fit its kind: finite joints (n, N), positions (n, K, 3) of the K markers,
    positive finite sigmas (n, 3), proper rotations (n, 3, 3) exactly for pose data, one line
    number per pose."""
    if not isinstance(data.kind, MeasurementKind):
        raise InvalidOption("kind", data.kind, [k.value for k in MeasurementKind])
    pose = data.kind is MeasurementKind.POSE
    n = data.joints.shape[0] if data.joints.ndim == 2 else -1
    markers = data.marker_ids
    if not (isinstance(markers, tuple) and markers and all(
            isinstance(k, int) and not isinstance(k, bool) and k >= 1 for k in markers)
            and len(set(markers)) == len(markers)) or (pose and len(markers) != 1):
        raise InvalidOption("marker_ids", markers, "distinct marker numbers >= 1 as a tuple "
                            "(one, (1,), for pose data)")
    expected = {"joints": (n, data.joints.shape[-1]), "positions": (n, len(markers), 3),
                "sigma_position": (n, 3)}
    if pose:
        expected.update(rotations=(n, 3, 3), sigma_rotation=(n, 3))
    for name in _ARRAY_FIELDS:
        value = getattr(data, name)
        if name not in expected:
            if value is not None:
                raise InvalidOption(name, "an array", "None for position data")
            continue
        if value is None or n < 0 or value.shape != expected[name]:
            shown = "None" if value is None else f"an array of shape {value.shape}"
            raise InvalidOption(name, value, f"an array of shape {expected[name]} for "
                                f"{n if n >= 0 else 'n'} {data.kind.value} measurements",
                                shown=shown)
        finite = np.isfinite(value)
        if name == "positions" and data.seen is not None:
            finite |= ~data.seen[:, :, None]  # a marker not seen has no position
        if not np.all(finite):
            raise InvalidOption(name, value, "finite numbers" + (
                " (NaN for all of x, y, z of a marker not seen)" if name == "positions"
                and not pose else ""), shown="an array with NaN or infinite entries")
    for name in ("sigma_position", "sigma_rotation"):
        value = getattr(data, name)
        if value is not None and not np.all(value > 0):
            raise InvalidOption(name, value, "standard deviations > 0 (m, rad)",
                                shown=f"a smallest value of {float(value.min()):g}")
    if pose:
        rotations = data.rotations
        assert rotations is not None
        error = np.abs(np.einsum("nji,njk->nik", rotations, rotations) - np.eye(3)).max() \
            if len(rotations) else 0.0
        if error > ROTATION_TOLERANCE or np.any(np.linalg.det(rotations) <= 0):
            raise InvalidOption("rotations", rotations, "rotation matrices (orthonormal, "
                                "determinant +1)", shown=f"one {error:.3g} from orthonormal"
                                if error > ROTATION_TOLERANCE else "a reflection")
    if data.point_is_frame is not False and (
            data.point_is_frame is not True or pose or markers != (1,)):
        raise InvalidOption("point_is_frame", data.point_is_frame, "False, or True for "
                            "position data of one point (marker_ids (1,))")
    if data.seen is not None:
        if pose or data.seen.shape != (n, len(markers)):
            raise InvalidOption("seen", data.seen, f"None, or for position data a boolean "
                                f"array of shape {(n, len(markers))}: which marker each pose "
                                "saw", shown=f"an array of shape {data.seen.shape}")
        blind = np.flatnonzero(~data.seen.any(axis=1))
        if len(blind):
            raise InvalidOption("seen", data.seen, "every pose seeing at least one marker",
                                shown=f"pose {int(blind[0])} with none seen")
    if len(data.line_numbers) != n:
        raise InvalidOption("line_numbers", data.line_numbers,
                            f"one line number per measurement ({n})",
                            shown=f"{len(data.line_numbers)} of them")
    if data.payloads is not None and (not isinstance(data.payloads, RowPayloads)
                                      or len(data.payloads) != n):
        raise InvalidOption("payloads", data.payloads, f"None or a RowPayloads of {n} rows",
                            shown=described(data.payloads))


@dataclass(frozen=True, eq=False)
class MeasurementSet:
    """n measured configurations, SI units, in the reference frame of the measurements.

    ``positions[i, k]`` is marker ``marker_ids[k]`` (for pose data: the origin of frame L);
    ``sigma_rotation`` is the standard deviation of each component of the orientation error
    vector u*alpha (rotation about the reference x, y, z axes). ``sigmas_from_file`` tells
    whether the sigmas were measured per row (else they are nominal defaults);
    ``sigmas_stated`` whether the position sigmas were stated: the file's sx, sy, sz, or a
    sigma given explicitly (an option typed, an argument passed), not the default
    DEFAULT_SIGMA_POSITION_M (True whenever ``sigmas_from_file`` is).
    ``position_sigmas_from_file`` / ``rotation_sigmas_from_file``: each kind's sigmas were
    the instrument's (a file's sx, sy, sz / sgx, sgy, sgz, or given to
    :meth:`from_arrays`): a fit takes that kind's a-priori and estimates the factor of the
    other (``identification.variance_components``; since 0.2.24); ``sigmas_from_file``
    means every kind's, whatever these say (:attr:`position_sigmas_a_priori`).
    """

    source: str
    joints: np.ndarray  # (n, N) rad / m
    kind: MeasurementKind
    positions: np.ndarray  # (n, K, 3) m
    rotations: np.ndarray | None  # (n, 3, 3)
    sigma_position: np.ndarray  # (n, 3) m
    sigma_rotation: np.ndarray | None  # (n, 3) rad
    marker_ids: tuple[int, ...]
    line_numbers: tuple[int, ...]
    sigmas_from_file: bool = False
    sigmas_stated: bool = False
    position_sigmas_from_file: bool = False
    rotation_sigmas_from_file: bool = False
    source_table: CsvTable | None = None  # the file's rows, when read from one
    # position data whose one point is the end-effector frame's origin (a file's x, y, z
    # columns), not a numbered marker: a calibration puts its identified offset into the
    # tool frame, so that the calibrated robot's tool is the measured point
    point_is_frame: bool = False
    # the rotation from the axes the sigmas are stated along (the measuring system's frame)
    # into the frame of the data (the robot's, once registered); None: the data's own axes
    sigma_axes: np.ndarray | None = None
    # a registration (robot_T_measurement) has been applied: the data are in the robot frame
    # (a Calibration's identification_data and validation_data), and none is applied again
    registered: bool = False
    # (n, K): which markers each pose saw (position data); None: every marker in every pose.
    # A marker not seen has NaN positions and no residual rows (its rows weigh nothing).
    seen: np.ndarray | None = None
    # the file's lines left out for seeing none of the markers (no pose of the set)
    lines_seeing_no_marker: tuple[int, ...] = ()
    # per pose, the payload it was measured with (a file's payload_kg and
    # payload_com_x_mm.. columns; since 0.2.25); None: the run's one payload
    payloads: RowPayloads | None = None

    def __post_init__(self) -> None:
        if self.sigmas_from_file:  # the file's (or a simulation's) sigmas are stated ones
            object.__setattr__(self, "sigmas_stated", True)
        # Own read-only copies: a set made from a caller's arrays (the API's) does not change
        # when the caller edits them later, nor can a fit or a report edit a set it was given.
        if isinstance(self.kind, str) and not isinstance(self.kind, MeasurementKind):
            kind = next((k for k in MeasurementKind if k.value == self.kind), None)
            if kind is None:
                raise InvalidOption("kind", self.kind, [k.value for k in MeasurementKind])
            object.__setattr__(self, "kind", kind)
        for name in _ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                try:
                    object.__setattr__(self, name, _read_only_copy(value))
                except (TypeError, ValueError):
                    raise InvalidOption(name, value, "an array of numbers",
                                        shown=type(value).__name__) from None
        self._normalise_seen()
        _check_shapes(self)
        if self.sigma_axes is not None:
            try:
                axes = _read_only_copy(self.sigma_axes)
            except (TypeError, ValueError):
                axes = np.full(1, np.nan)  # refused below
            if axes.shape != (3, 3) or not np.all(np.isfinite(axes)) or \
                    np.abs(axes.T @ axes - np.eye(3)).max() > ROTATION_TOLERANCE or \
                    np.linalg.det(axes) <= 0:
                raise InvalidOption("sigma_axes", self.sigma_axes, "None or a rotation "
                                    "matrix (3 x 3, orthonormal, determinant +1)",
                                    shown=described(self.sigma_axes))
            object.__setattr__(self, "sigma_axes", axes)

    @classmethod
    def from_arrays(cls, joints: object, positions: object, rotations: object = None, *,
                    sigma_position_m: object = None, sigma_rotation_rad: object = None,
                    marker_ids: Sequence[int] | None = None,
                    source: str = "arrays", payload_mass_kg: object = None,
                    payload_com_tip_m: object = None) -> MeasurementSet:
        """A set from a script's arrays (SI): ``joints`` (n, N) rad / m; ``positions`` (n, 3)
        m of the end-effector frame's origin, or (n, K, 3) of K markers (``marker_ids``,
        default 1..K; NaN: not seen); ``rotations`` (n, 3, 3) make it pose data (then
        ``positions`` is (n, 3)). ``sigma_position_m`` / ``sigma_rotation_rad``: one number,
        one per axis (3,), or one per row and axis (n, 3); None: the defaults
        (DEFAULT_SIGMA_POSITION_M, DEFAULT_SIGMA_ROTATION_RAD), which nobody stated. Stated
        sigmas are treated as a file's: the instrument's, and a fit's standard errors take
        them a-priori under ``variance_factor`` auto, as for the same data read from a
        file (review r223 api L4 and M1: nine positional fields had been needed, and the
        in-memory set's standard errors came out 8 % apart from the file's). Rows are
        numbered from 1 in messages. Text, objects, booleans, complex numbers, ragged lists
        and arguments that do not apply (``sigma_rotation_rad`` without rotations,
        ``marker_ids`` with rotations or with (n, 3) positions) are an
        :class:`InvalidOption` naming the argument. ``payload_mass_kg`` (n,) kg and
        ``payload_com_tip_m`` (n, 3) m in the tip frame (or one payload for every row; the
        centre of mass default 0): the payload each pose was measured with, as a file's
        payload_kg and payload_com_*_mm columns (since 0.2.25)."""
        if not isinstance(source, str) or not source:
            raise InvalidOption("source", source, "text naming the data in messages",
                                shown=described(source))
        q = number_array("joints", joints, "an array (poses, joints) of numbers (rad; m)")
        if q.ndim != 2:
            raise InvalidOption("joints", joints, "an array (poses, joints)",
                                shown=described(joints))
        n = len(q)
        points = number_array("positions", positions, "an array of numbers (m)")
        pose = rotations is not None
        _refuse_inapplicable(pose, points.ndim, sigma_rotation_rad, marker_ids)
        if points.ndim == 2:
            points = points[:, None, :]
        if points.ndim != 3 or points.shape[0] != n or points.shape[2] != 3 or (
                pose and points.shape[1] != 1):
            raise InvalidOption("positions", positions, f"an array ({n}, 3) m" + (
                "" if pose else f", or ({n}, K, 3) of K markers"), shown=described(positions))
        markers = tuple(range(1, points.shape[1] + 1)) if marker_ids is None \
            else _marker_ids(marker_ids, points.shape[1])

        def per_row(name: str, value: object, default: float) -> np.ndarray:
            if value is None:
                return np.full((n, 3), default)
            array = number_array(name, value, f"a number, 3 numbers (per axis) or an array "
                                 f"({n}, 3)")
            if array.ndim == 0 or array.shape == (3,):
                array = np.broadcast_to(array, (n, 3)).copy()
            elif array.shape != (n, 3):
                raise InvalidOption(name, value, f"a number, 3 numbers (per axis) or an "
                                    f"array ({n}, 3)", shown=described(value))
            _refuse_sigmas_out_of_range(name, array)
            return array

        # each kind's sigma stated only where given (a file's sx, sy, sz without sgx, sgy,
        # sgz is read so): a default rotation sigma had been taken as stated (review r224 F2)
        stated = sigma_position_m is not None
        rotation_stated = pose and sigma_rotation_rad is not None
        payloads = _row_payloads(payload_mass_kg, payload_com_tip_m, n)
        return cls(source, q, MeasurementKind.POSE if pose else MeasurementKind.POSITION,
                   points, None if not pose else number_array(
                       "rotations", rotations, f"an array ({n}, 3, 3) of rotation matrices"),
                   per_row("sigma_position_m", sigma_position_m, DEFAULT_SIGMA_POSITION_M),
                   per_row("sigma_rotation_rad", sigma_rotation_rad,
                           DEFAULT_SIGMA_ROTATION_RAD) if pose else None,
                   markers, tuple(range(1, n + 1)),
                   sigmas_from_file=stated and (rotation_stated or not pose),
                   sigmas_stated=stated, position_sigmas_from_file=stated,
                   rotation_sigmas_from_file=rotation_stated,
                   point_is_frame=not pose and np.asarray(positions).ndim == 2,
                   payloads=payloads)

    @property
    def position_sigmas_a_priori(self) -> bool:
        """Whether the position sigmas are the instrument's (``sigmas_from_file``, or
        ``position_sigmas_from_file``)."""
        return bool(self.sigmas_from_file or self.position_sigmas_from_file)

    @property
    def rotation_sigmas_a_priori(self) -> bool:
        """Whether the orientation sigmas are the instrument's, as the position ones."""
        return bool(self.sigmas_from_file or self.rotation_sigmas_from_file)

    def _normalise_seen(self) -> None:
        """``seen`` as a read-only boolean copy, or None when every marker was seen; for
        position data without one, the markers whose x, y and z are all NaN are not seen
        (the API's way to say so); unseen markers' positions NaN."""
        positions = self.positions
        seen = self.seen
        if seen is None and self.kind is MeasurementKind.POSITION and positions.ndim == 3 \
                and positions.shape[-1] == 3:
            blank = np.isnan(positions).all(axis=2)
            if blank.any():
                seen = ~blank
        if seen is None:
            return
        try:
            array = np.array(seen)
        except (TypeError, ValueError):
            array = None
        if array is None or array.dtype != bool:
            raise InvalidOption("seen", seen, "None or a boolean array (n poses, K markers)",
                                shown=described(seen))
        if array.shape == positions.shape[:2] and not array.all():
            filled = np.array(positions)
            filled[~array] = np.nan
            filled.flags.writeable = False
            object.__setattr__(self, "positions", filled)
        array.flags.writeable = False
        object.__setattr__(self, "seen", None if array.all() else array)

    def __len__(self) -> int:
        return len(self.joints)

    def seen_mask(self) -> np.ndarray:
        """(n, K) booleans: which markers each pose saw (all True for pose data and for
        data that saw every marker)."""
        if self.seen is None:
            return np.ones(self.positions.shape[:2], dtype=bool)
        return self.seen

    def seen_rows(self) -> np.ndarray:
        """(n, rows_per_pose) booleans: which residual rows hold a measurement (the rows of
        a marker not seen hold none)."""
        if self.kind is MeasurementKind.POSE:
            return np.ones((len(self), 6), dtype=bool)
        return np.repeat(self.seen_mask(), 3, axis=1)

    @property
    def n_points(self) -> int:
        """The measured points: poses times markers, less the markers not seen."""
        return int(self.seen_mask().sum())

    @property
    def n_equations(self) -> int:
        """The residual rows that hold a measurement: 6 per pose, or 3 per point seen."""
        return int(self.seen_rows().sum())

    @property
    def n_markers(self) -> int:
        """Number of measured points per pose, K (1 for pose data: the origin of frame L)."""
        return len(self.marker_ids)

    @property
    def fitted_marker_ids(self) -> tuple[int, ...]:
        """The markers whose offsets from frame L are parameters of the fit: all markers of
        position data, none for full poses (the frame L itself is measured)."""
        return self.marker_ids if self.kind is MeasurementKind.POSITION else ()

    @property
    def rows_per_pose(self) -> int:
        """Residual rows per pose: 6 for full poses, 3 per marker for positions."""
        return 6 if self.kind is MeasurementKind.POSE else 3 * self.n_markers

    def pose_rotations(self) -> np.ndarray:
        """``rotations`` of pose data; a ValueError for position data, which has none."""
        if self.rotations is None:
            raise ValueError(f"{self.source}: position measurements carry no orientation")
        return self.rotations

    def pose_sigma_rotation(self) -> np.ndarray:
        """``sigma_rotation`` of pose data (rad); a ValueError for position data."""
        if self.sigma_rotation is None:
            raise ValueError(f"{self.source}: position measurements carry no orientation")
        return self.sigma_rotation

    def subset(self, indices: Sequence[int] | np.ndarray) -> MeasurementSet:
        """The poses at ``indices`` (0-based, each within 0..n-1), in that order."""
        idx = _pose_indices(indices, len(self))
        return replace(
            self, joints=self.joints[idx], positions=self.positions[idx],
            rotations=None if self.rotations is None else self.rotations[idx],
            sigma_position=self.sigma_position[idx],
            sigma_rotation=None if self.sigma_rotation is None else self.sigma_rotation[idx],
            line_numbers=tuple(self.line_numbers[i] for i in idx),
            seen=None if self.seen is None else self.seen[idx],
            payloads=None if self.payloads is None else self.payloads.subset(idx),
            lines_seeing_no_marker=())  # some poses, not the file's

    def sigma_rows(self) -> np.ndarray:
        """Standard deviation of every residual row, (n, rows_per_pose), m and rad."""
        if self.kind is MeasurementKind.POSE:
            return np.hstack([self.sigma_position, self.pose_sigma_rotation()])
        return np.tile(self.sigma_position, (1, self.n_markers))


def _row_payloads(mass_kg: object, com_tip_m: object, n: int) -> RowPayloads | None:
    """:meth:`MeasurementSet.from_arrays`'s payload arguments as a RowPayloads of ``n``
    rows (None without ``mass_kg``); an InvalidOption naming the argument otherwise."""
    from calibkit.dynamics.setup import MAX_PAYLOAD_COM_DISTANCE_M, MAX_PAYLOAD_KG

    if mass_kg is None:
        if com_tip_m is not None:
            raise InvalidOption("payload_com_tip_m", com_tip_m, "None without "
                                "`payload_mass_kg` (a centre of mass needs its mass)",
                                shown=described(com_tip_m))
        return None
    mass = number_array("payload_mass_kg", mass_kg, f"a mass or {n} masses (kg)")
    if mass.ndim == 0:
        mass = np.full(n, float(mass))
    if mass.shape != (n,) or not np.all((mass >= 0) & (mass <= MAX_PAYLOAD_KG)):
        raise InvalidOption("payload_mass_kg", mass_kg, f"a mass or {n} masses, each 0 to "
                            f"{MAX_PAYLOAD_KG:g} kg", shown=described(mass_kg))
    com = np.zeros((n, 3)) if com_tip_m is None else number_array(
        "payload_com_tip_m", com_tip_m, f"3 numbers or an array ({n}, 3) (m, tip frame)")
    if com.shape == (3,):
        com = np.tile(com, (n, 1))
    if com.shape != (n, 3) or not np.all(np.linalg.norm(com, axis=1)
                                         <= MAX_PAYLOAD_COM_DISTANCE_M):
        raise InvalidOption("payload_com_tip_m", com_tip_m, f"3 numbers or an array ({n}, 3), "
                            f"each within {MAX_PAYLOAD_COM_DISTANCE_M:g} m of the tip frame",
                            shown=described(com_tip_m))
    return RowPayloads(mass, com)


def _refuse_sigmas_out_of_range(name: str, sigmas: np.ndarray) -> None:
    """An :class:`InvalidOption` naming ``name`` (``sigma_position_m``, m, or
    ``sigma_rotation_rad``, rad) when a finite positive sigma is outside the file reader's
    range (SIGMA_POSITION_RANGE_M, SIGMA_ROTATION_RANGE_RAD: beyond, the weights overflow or
    vanish; review r225 M3: 1e-300 m had been blamed on the poses, 1e-9 on the iteration
    budget); NaN, 0 and negative values are left to :func:`_check_shapes`'s message."""
    low, high = SIGMA_POSITION_RANGE_M if name == "sigma_position_m" else \
        SIGMA_ROTATION_RANGE_RAD
    unit = "m" if name == "sigma_position_m" else "rad"
    bad = np.isfinite(sigmas) & (sigmas > 0) & ((sigmas < low) | (sigmas > high))
    if bad.any():
        raise InvalidOption(name, sigmas, f"standard deviations from {low:g} to {high:g} {unit} "
                            "(a measurement file's range; beyond it the weights overflow)",
                            shown=f"{float(sigmas[bad][0]):g}")


def _refuse_inapplicable(pose: bool, positions_ndim: int, sigma_rotation_rad: object,
                         marker_ids: object) -> None:
    """An :class:`InvalidOption` for an argument of ``from_arrays`` that its data do not use:
    ``sigma_rotation_rad`` of position data (no rotations), ``marker_ids`` of pose data or of
    the end-effector frame's point (positions (n, 3)); dropped, they had left the caller
    believing them applied."""
    if not pose and sigma_rotation_rad is not None:
        raise InvalidOption("sigma_rotation_rad", sigma_rotation_rad, "None for position "
                            "data (no `rotations` given: nothing has an orientation sigma)")
    if marker_ids is not None and (pose or positions_ndim == 2):
        raise InvalidOption("marker_ids", marker_ids, "None for " + (
            "pose data (`rotations` given: the point is the tool frame's origin)" if pose
            else "positions (n, 3) of the end-effector frame's point (give them as (n, 1, 3) "
            "for one numbered marker)"), shown=described(marker_ids))


def _marker_ids(marker_ids: object, count: int) -> tuple[int, ...]:
    """``marker_ids`` of ``from_arrays`` as ``count`` marker numbers (one per marker of its
    ``positions``), each an integer >= 1, none twice."""
    checked = marker_numbers(marker_ids, "marker_ids")
    if len(checked) != count:
        raise InvalidOption("marker_ids", marker_ids, f"{count} marker number"
                            f"{'s' if count != 1 else ''}, one per marker of `positions` "
                            "(n, K, 3)",
                            shown=f"{len(checked)} of them")
    return checked


def _pose_indices(indices: object, count: int) -> np.ndarray:
    """``indices`` as an int array of pose indices within 0..count-1; an
    :class:`InvalidOption` (`indices`) for anything else (a negative index, one past the
    end, a float, a boolean mask)."""
    try:
        array = np.asarray(indices) if not isinstance(indices, str | bytes | dict) else None
    except ValueError:  # ragged
        array = None
    if array is not None and array.size == 0:
        array = array.astype(int).reshape(0)
    if array is None or array.ndim != 1 or array.dtype.kind not in "iu" \
            or np.any(array < 0) or np.any(array >= count):
        raise InvalidOption("indices", indices, f"pose indices (0-based integers within "
                            f"0..{count - 1})", shown=described(indices))
    return array.astype(int)


def geometry_only(joints: np.ndarray, kind: MeasurementKind, marker_ids: tuple[int, ...] = (1,),
                  sigma_position_m: float = 1.0, sigma_rotation_rad: float = 1.0,
                  source: str = "design") -> MeasurementSet:
    """Configurations without measured values (zero positions, identity rotations) and given
    sigmas: what Jacobians, designs and simulations need before anything is measured."""
    joints = np.asarray(joints, dtype=float)
    n = len(joints)
    pose = kind is MeasurementKind.POSE
    return MeasurementSet(
        source=source, joints=joints, kind=kind,
        positions=np.zeros((n, 1 if pose else len(marker_ids), 3)),
        rotations=np.tile(np.eye(3), (n, 1, 1)) if pose else None,
        sigma_position=np.full((n, 3), sigma_position_m),
        sigma_rotation=np.full((n, 3), sigma_rotation_rad) if pose else None,
        marker_ids=(1,) if pose else tuple(marker_ids),
        line_numbers=tuple(range(2, n + 2)), sigmas_from_file=True)


def _positions(table: CsvTable, columns: tuple[str, str, str], length_unit: str,
               scale: float, allow_unseen: bool = False) -> np.ndarray:
    """The columns' positions (rows, 3) in m; each within MAX_DISTANCE_M of the origin (a
    farther one is a typo or a unit mistake, named by its row and column).
    ``allow_unseen``: a row whose three cells are all empty (or NaN) is a marker not seen
    in that pose (NaN); one empty among given ones is an error."""
    values = table.numbers(list(columns), what=f"a position in {length_unit}",
                           limit=MAX_DISTANCE_M / scale,
                           hint=f"{UNIT_HINT} (check `length_unit`)", allow_blank=allow_unseen)
    blank = np.isnan(values)
    partial = np.flatnonzero(blank.any(axis=1) & ~blank.all(axis=1))
    if len(partial):
        i = int(partial[0])
        empty = columns[int(np.flatnonzero(blank[i])[0])]
        given = ", ".join(c for c, b in zip(columns, blank[i]) if not b)
        raise InputError(f"expected a position in {length_unit} (a finite decimal number), "
                         f"got an empty cell beside {given}: "
                         f"a marker not seen in a pose has all of {', '.join(columns)} empty",
                         file=table.source, row=table.line_number(i), column=empty)
    return values * scale


def refuse_markers_never_seen(data: MeasurementSet, poses: str = "line") -> None:
    """An InputError naming the first marker of ``data`` that none of its poses saw (its
    offset is then undetermined): what an identification cannot use. ``poses``: what the
    message calls a pose ("line" for a file's, "identification pose" for a selection)."""
    never = [k for k, column in zip(data.marker_ids, data.seen_mask().T) if not column.any()]
    if never and len(data):
        k = never[0]
        raise InputError(f"marker {k} is seen in no {poses} (x{k}, y{k}, z{k} empty in every "
                         "one): leave it out (`markers`)", file=data.source, column=f"x{k}")


def _lines_seeing_a_marker(positions: np.ndarray) -> np.ndarray:
    """The rows (indices) of ``positions`` (n, K, 3; NaN: a marker not seen) that saw at
    least one marker (the others are left out: ``MeasurementSet.lines_seeing_no_marker``)."""
    return np.flatnonzero(~np.isnan(positions).all(axis=2).all(axis=1))


def lines_left_out_warning(data: MeasurementSet) -> str | None:
    """One line naming the file's lines left out of ``data`` for seeing none of its markers
    (the first SHOWN_LEFT_OUT_LINES, and how many); None if there are none."""
    lines = data.lines_seeing_no_marker
    if not lines:
        return None
    shown = ", ".join(map(str, lines[:SHOWN_LEFT_OUT_LINES]))
    if len(lines) > SHOWN_LEFT_OUT_LINES:
        shown += f", ... ({len(lines)} lines)"
    markers = ", ".join(map(str, data.marker_ids))
    return (f"{data.source}: line{'s' if len(lines) > 1 else ''} {shown} "
            f"{'see' if len(lines) > 1 else 'sees'} none of the markers "
            f"{markers}; left out")


SHOWN_LEFT_OUT_LINES = 10


def marker_ids_in(table: CsvTable) -> list[int]:
    """Marker numbers k with columns xk (sorted)."""
    return sorted(int(m[1]) for c in table.header if (m := _MARKER_X.match(c)))


# Standard deviations assumed where a file has no sigma columns: a laser tracker's 0.05 mm
# per axis and 0.25 mrad per orientation component (thesis Table 5.2, level N1).
DEFAULT_SIGMA_POSITION_M = 5e-5
DEFAULT_SIGMA_ROTATION_RAD = 2.5e-4


def measurement_sigmas(sigma_position_m: object, sigma_rotation_rad: object
                       ) -> tuple[float, float]:
    """The two measurement sigmas (m, rad), each within its range (SIGMA_*_RANGE_*), else an
    :class:`InvalidOption` naming it."""
    return (number("sigma_position_m", sigma_position_m, *SIGMA_POSITION_RANGE_M, unit="m"),
            number("sigma_rotation_rad", sigma_rotation_rad, *SIGMA_ROTATION_RANGE_RAD,
                   unit="rad"))


def read_measurements(path: str, chain: KinematicChain, length_unit: str = "mm",
                      sigma_position_m: float | None = None,
                      sigma_rotation_rad: float = DEFAULT_SIGMA_ROTATION_RAD,
                      markers: list[int] | None = None,
                      check_joint_limits: bool = True,
                      markers_named: str = "`markers`",
                      held_out: bool = False) -> MeasurementSet:
    """Read a measurement CSV (positions in ``length_unit``); the sigmas (m, rad) apply
    where the file has no sigma columns (``sigma_position_m`` None: DEFAULT_SIGMA_POSITION_M,
    not stated: ``MeasurementSet.sigmas_stated``); ``markers`` selects marker columns
    (default: all); ``check_joint_limits``: joint values far outside the limits are an
    error; ``markers_named``: what chose ``markers``, as a missing column's error names it
    (e.g. "the identification's markers" for held-out data); ``held_out``: held-out data of
    an identification with ``markers``, which may lack the columns of markers it never saw
    (seen in no line, as with their cells empty) if it has those of one of them."""
    table = CsvTable.read(path)
    return measurements_from_table(table, chain, length_unit, sigma_position_m,
                                   sigma_rotation_rad, markers, check_joint_limits,
                                   markers_named, held_out)


def measurements_from_table(table: CsvTable, chain: KinematicChain, length_unit: str = "mm",
                            sigma_position_m: float | None = None,
                            sigma_rotation_rad: float = DEFAULT_SIGMA_ROTATION_RAD,
                            markers: list[int] | None = None,
                            check_joint_limits: bool = True,
                            markers_named: str = "`markers`",
                            held_out: bool = False) -> MeasurementSet:
    """:func:`read_measurements` of a table already read."""
    stated = sigma_position_m is not None
    sigma_position_m, sigma_rotation_rad = measurement_sigmas(
        DEFAULT_SIGMA_POSITION_M if sigma_position_m is None else sigma_position_m,
        sigma_rotation_rad)
    scale = length_scale_to_m(length_unit)
    _check_near_misses(table)
    joints = read_joints(table, chain, length_unit, check_joint_limits)
    columns = joint_columns(table, chain)
    if check_joint_limits:  # fk's rule, against the URDF's limits (UNIT_SLIP_SPREAD_SHARE)
        refuse_unit_slip(chain.lower, chain.upper, joints, chain.joint_names,
                         chain.joint_types, table.source, length_unit, "of its URDF limits",
                         UNIT_SLIP_SPREAD_SHARE, columns, "`check_joint_limits=False`")
    n = len(table)
    orientation = orientation_columns(table, columns)
    if orientation is None and any(table.has(c) for c in SIGMA_ROTATION_COLUMNS):
        raise InputError("orientation sigmas (sgx, sgy, sgz) without orientations (gx, gy, "
                         "gz or qw, qx, qy, qz): full-pose data needs both, position data "
                         "neither", file=table.source)
    if table.has("x") and marker_ids_in(table):
        raise InputError("both a frame's x, y, z and numbered markers x1, y1, z1, ...: which "
                         "are the measurements? (keep one set)", file=table.source)
    available = marker_ids_in(table)
    kept: np.ndarray | None = None  # the lines that saw a marker, when some saw none
    if orientation is not None or (table.has("x") and not available):
        kind = MeasurementKind.POSE if orientation is not None else MeasurementKind.POSITION
        if markers not in (None, [1]):
            raise InputError(f"{markers_named if held_out else f'`markers` {markers}'}: the "
                             "file has one frame (x, y, z), not numbered markers",
                             file=table.source)
        if markers == [1] and not held_out:  # as an option without effect is warned of
            warnings.warn(f"{table.source}: `markers` 1 has no effect: the file has one frame "
                          "(x, y, z), not numbered markers", CalibkitWarning, stacklevel=3)
        positions = _positions(table, ("x", "y", "z"), length_unit, scale)[:, None, :]
        marker_ids: tuple[int, ...] = (1,)
    elif available:
        kind = MeasurementKind.POSITION
        if available[0] == 0:  # (the marker_ids check named neither the file nor the column)
            raise InputError("markers are numbered from 1 (x1, y1, z1, ...): renumber the "
                             "marker columns", file=table.source, row=1, column="x0")
        for k in available:
            missing = [f"{a}{k}" for a in "yz" if not table.has(f"{a}{k}")]
            if missing:
                raise InputError(f"marker {k} has x{k} but no {', '.join(missing)}",
                                 file=table.source)
        chosen = available if markers is None else markers
        unknown = [k for k in chosen if k not in available]
        if unknown and held_out and len(unknown) == len(chosen):
            raise InputError(f"{markers_named}: the file has the columns of none of them "
                             f"(no x{unknown[0]}, y{unknown[0]}, z{unknown[0]}"
                             f"{', ...' if len(chosen) > 1 else ''}); "
                             f"markers in the file: {', '.join(map(str, available))}",
                             file=table.source)
        if unknown and not held_out:
            raise InputError(f"{markers_named}: no columns x{unknown[0]}, y{unknown[0]}, "
                             f"z{unknown[0]}; markers in the file: "
                             f"{', '.join(map(str, available))}", file=table.source)
        # held-out data: a marker without columns is seen in no line, as one with its
        # cells empty (an export that leaves out the markers it never saw)
        positions = np.stack([_positions(table, (f"x{k}", f"y{k}", f"z{k}"), length_unit,
                                         scale, allow_unseen=True) if k in available
                              else np.full((n, 3), np.nan) for k in chosen], axis=1)
        marker_ids = tuple(chosen)
        copies = copied_markers(positions)
        if copies:
            raise InputError(copied_markers_message(marker_ids, copies), file=table.source)
        kept = _lines_seeing_a_marker(positions)
        if not len(kept) and n:
            raise InputError(f"no line sees any of the markers {', '.join(map(str, chosen))} "
                             "(their cells are empty in every one)", file=table.source)
    else:
        raise InputError("no measurement columns: expected x, y, z (and gx, gy, gz or qw, "
                         "qx, qy, qz) or x1, y1, z1, ...", file=table.source)
    rotations = None
    if orientation is not None:
        rotations = read_rotations(table, orientation)
    sigmas_from_file = table.has("sx")
    # a line left out for seeing no marker need not have sigmas (a tracker leaves them out)
    rows = np.arange(n) if kept is None else kept
    left_out = frozenset(set(range(n)) - set(rows.tolist()))
    sigma_position = _sigmas(table, SIGMA_POSITION_COLUMNS, sigma_position_m, scale,
                             SIGMA_POSITION_RANGE_M, length_unit, left_out)
    sigma_rotation = None
    if kind is MeasurementKind.POSE:
        sigma_rotation = _sigmas(table, SIGMA_ROTATION_COLUMNS, sigma_rotation_rad, 1.0,
                                 SIGMA_ROTATION_RANGE_RAD, "rad")
        sigmas_from_file = sigmas_from_file and table.has("sgx")
    payloads = payloads_of_table(table)
    return MeasurementSet(
        payloads=None if payloads is None else payloads.subset(rows),
        source=table.source, joints=joints[rows], kind=kind, positions=positions[rows],
        rotations=rotations, sigma_position=sigma_position[rows],
        sigma_rotation=sigma_rotation, marker_ids=marker_ids,
        line_numbers=tuple(table.line_number(int(i)) for i in rows),
        sigmas_from_file=sigmas_from_file, sigmas_stated=stated or table.has("sx"),
        position_sigmas_from_file=table.has("sx"),
        rotation_sigmas_from_file=kind is MeasurementKind.POSE and table.has("sgx"),
        source_table=table,
        point_is_frame=kind is MeasurementKind.POSITION and table.has("x"),
        lines_seeing_no_marker=tuple(table.line_number(i) for i in sorted(left_out)))


def _check_near_misses(table: CsvTable) -> None:
    """An InputError for a column that is a measurement column but for its spelling ('SX',
    'X1', 'x_1', 'x01', 'Gx '): other columns are ignored, so such a column would silently
    drop the file's sigmas or a marker."""
    for column in table.header:
        if column in MEASUREMENT_COLUMNS or _MARKER_COLUMN.match(column):
            continue
        plain = re.sub(r"(?<=[a-z])0+(?=\d)", "", column.strip().lower().replace("_", ""))
        if plain in MEASUREMENT_COLUMNS or _MARKER_COLUMN.match(plain):
            raise InputError(f"column '{column}' would be ignored; did you mean "
                             f"'{plain}'? (measurement columns are x, y, z, gx, gy, gz or qw, "
                             "qx, qy, qz, sx, sy, sz, sgx, sgy, sgz and x1, y1, z1, ..., in "
                             "lower case; other columns are ignored)", file=table.source, row=1,
                             column=column)


def _sigmas(table: CsvTable, columns: tuple[str, ...], default: float, scale: float,
            allowed: tuple[float, float], unit: str,
            left_out: frozenset[int] = frozenset()) -> np.ndarray:
    """The sigma ``columns`` of ``table`` (file unit ``unit``, ``scale`` to m or rad), each
    within ``allowed`` (m or rad), else ``default`` for every row; the rows ``left_out``
    are not read (NaN)."""
    present = [table.has(c) for c in columns]
    if not any(present):
        return np.full((len(table), 3), default)
    if not all(present):
        missing = [c for c, p in zip(columns, present) if not p]
        raise InputError(f"sigma columns need {', '.join(columns)}; missing {', '.join(missing)}",
                         file=table.source)
    values = table.numbers(list(columns), what="a standard deviation", skip=left_out)
    low, high = allowed[0] / scale, allowed[1] / scale
    read = np.ones(len(values), dtype=bool)
    read[list(left_out)] = False
    bad = np.argwhere(~((values >= low) & (values <= high)) & read[:, None])
    if len(bad):
        i, j = bad[0]
        raise InputError(f"a standard deviation must be between {low:g} and {high:g} {unit}, "
                         f"got {values[i, j]:g}", file=table.source,
                         row=table.line_number(int(i)), column=columns[j])
    return values * scale


# column names that look like a payload per row
_PAYLOAD_COLUMN = re.compile(r"payload|mass|load_kg", re.IGNORECASE)
# each pose's payload (since 0.2.25): its mass, and its centre of mass in the tip frame
PAYLOAD_MASS_COLUMN = "payload_kg"
PAYLOAD_COM_COLUMNS = ("payload_com_x_mm", "payload_com_y_mm", "payload_com_z_mm")
PAYLOAD_COLUMNS = (PAYLOAD_MASS_COLUMN, *PAYLOAD_COM_COLUMNS)


def payloads_of_table(table: CsvTable) -> RowPayloads | None:
    """Each row's payload from the columns payload_kg (kg, 0 to MAX_PAYLOAD_KG) and
    payload_com_x_mm, payload_com_y_mm, payload_com_z_mm (mm, in the tip frame; all three or
    none: 0); None without a payload_kg column. An InputError naming the row and column for
    a cell that is not such a number."""
    from calibkit.dynamics.setup import MAX_PAYLOAD_COM_DISTANCE_M, MAX_PAYLOAD_KG

    com_given = [c for c in PAYLOAD_COM_COLUMNS if table.has(c)]
    if not table.has(PAYLOAD_MASS_COLUMN):
        if com_given:
            raise InputError(f"{com_given[0]} without {PAYLOAD_MASS_COLUMN}: a payload's "
                             "centre of mass needs its mass column", file=table.source)
        return None
    if com_given and len(com_given) != 3:
        missing = [c for c in PAYLOAD_COM_COLUMNS if c not in com_given]
        raise InputError(f"{', '.join(com_given)} without {', '.join(missing)}: a payload's "
                         "centre of mass needs all three (mm, in the tip frame)",
                         file=table.source)
    mass = table.numbers([PAYLOAD_MASS_COLUMN], "a payload mass in kg",
                         limit=MAX_PAYLOAD_KG)[:, 0]
    negative = np.flatnonzero(mass < 0)
    if len(negative):
        raise InputError(f"expected a payload mass >= 0 (kg), got {mass[negative[0]]:g}",
                         file=table.source, row=table.line_number(int(negative[0])),
                         column=PAYLOAD_MASS_COLUMN)
    com_mm = table.numbers(list(PAYLOAD_COM_COLUMNS), "a centre of mass in mm (tip frame)",
                           limit=1e3 * MAX_PAYLOAD_COM_DISTANCE_M) if com_given \
        else np.zeros((len(table), 3))
    return RowPayloads(mass, mm_to_m(com_mm))


def warn_of_unread_payload_columns(data: MeasurementSet) -> None:
    """A :class:`~calibkit.errors.CalibkitWarning` for columns of ``data``'s file that look
    like a payload per row (payload, mass, ...) other than the payload columns read
    (PAYLOAD_COLUMNS, since 0.2.25): a file that mixes payloads fitted compliances 30-50 %
    off without a word."""
    table = data.source_table
    named = [] if table is None else [c for c in table.header if _PAYLOAD_COLUMN.search(c)
                                      and c not in PAYLOAD_COLUMNS]
    if named:
        many = len(named) > 1
        warnings.warn(f"{data.source}: column{'s' if many else ''} {', '.join(named)} "
                      f"{'are' if many else 'is'} not read: each pose's payload is read from "
                      f"{PAYLOAD_MASS_COLUMN} (kg) and {', '.join(PAYLOAD_COM_COLUMNS)} (mm, "
                      "tip frame)", CalibkitWarning, stacklevel=2)
