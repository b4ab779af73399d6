"""Candidate poses under measurement-system constraints: random configurations inside the
joint limits (or user bounds) whose tool z-axis points towards the sensor within a maximum
angle, an optional joint-1 work-cell range, and optionally an ordered path along which the
line of sight also holds between consecutive poses (checked on the joint-space segment).
``accept`` (one configuration -> bool, e.g. ``WorkcellFilter.accepts``: floor, self-collision,
beam blocked by the robot) is applied to the poses and to the points of the path segments."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from calibkit.blas_threads import one_blas_thread
from calibkit.errors import InputError, NumericalError
from calibkit.model.chain import KinematicChain
from calibkit.model.parametric import ParametricModel

# Our choice of sensor location for the IRB 6600 (the thesis does not give its own): 3.5 m in
# front of the robot, 1.5 m up, in the base frame (mm).
DEFAULT_SENSOR_MM = (3500.0, 0.0, 1500.0)


TOOL_Z = (0.0, 0.0, 1.0)  # a marker's normal by default: the tool z-axis (tip frame)


@dataclass(frozen=True)
class SensorConstraint:
    """Sensor at ``location_m`` (reference frame); each marker's normal within
    ``max_incline_rad`` of the direction from the marker to the sensor.

    The markers (reflectors) are points ``markers_m`` (k, 3) of the tip frame with unit normals
    ``normals`` (k, 3, tip frame; by default all the tool z-axis, the reflectors' common
    normal); without markers the one point is the tip frame's origin with the tool z-axis.
    ``min_markers``: how many markers must be in their cones (None: all of them)."""

    location_m: np.ndarray
    max_incline_rad: float
    markers_m: np.ndarray = field(default_factory=lambda: np.zeros((1, 3)))
    normals: np.ndarray = field(default_factory=lambda: np.array([TOOL_Z]))
    min_markers: int | None = None

    @property
    def required(self) -> int:
        """How many markers a pose must see (all by default)."""
        return len(self.markers_m) if self.min_markers is None else self.min_markers

    def marker_inclinations(self, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """Angle (rad, (n, k)) between each marker's normal and the direction from the
        marker to the sensor, for tip positions (n, 3) in m and rotations (n, 3, 3)."""
        angles = np.empty((len(positions), len(self.markers_m)))
        for k, (marker, normal) in enumerate(zip(self.markers_m, self.normals)):
            # the tip frame's origin and the tool z-axis: the formula before markers
            points = positions + np.einsum("nij,j->ni", rotations, marker) \
                if np.any(marker) else positions
            axes = rotations[:, :, 2] if tuple(normal) == TOOL_Z \
                else np.einsum("nij,j->ni", rotations, normal)
            to_sensor = self.location_m[None, :] - points
            to_sensor /= np.linalg.norm(to_sensor, axis=1, keepdims=True)
            cosine = np.einsum("ni,ni->n", axes, to_sensor)
            angles[:, k] = np.arccos(np.clip(cosine, -1.0, 1.0))
        return angles

    def inclinations(self, positions: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """The ``required``-th smallest marker inclination (rad) of each pose: without
        markers the angle between the tool z-axis and the direction from the tool to the
        sensor; with all markers required, the worst marker's."""
        angles = self.marker_inclinations(positions, rotations)
        return np.sort(angles, axis=1)[:, self.required - 1]

    def satisfied(self, positions, rotations) -> np.ndarray:
        """Whether at least ``required`` markers of each pose (tip positions (n, 3) in m and
        rotations (n, 3, 3), reference frame) have their normal within ``max_incline_rad``
        of the direction to the sensor."""
        return self.inclinations(positions, rotations) <= self.max_incline_rad


def joint_bounds(chain: KinematicChain, lower=None, upper=None, joint1_range_rad=None):
    """Sampling bounds: the chain's limits (a revolute joint without limits, such as a URDF
    continuous joint: one turn, -pi..pi), narrowed by user bounds and the joint-1 range."""
    sampling_lower, sampling_upper = chain.joints.sampling_bounds()
    revolute = chain.joints.revolute
    limit_lower = np.where(revolute, sampling_lower, chain.lower)
    limit_upper = np.where(revolute, sampling_upper, chain.upper)
    lo = np.array(limit_lower, dtype=float) if lower is None else np.maximum(lower, limit_lower)
    hi = np.array(limit_upper, dtype=float) if upper is None else np.minimum(upper, limit_upper)
    if joint1_range_rad is not None:
        lo[0] = max(lo[0], joint1_range_rad[0])
        hi[0] = min(hi[0], joint1_range_rad[1])
    if np.any(~np.isfinite(lo)) or np.any(~np.isfinite(hi)):
        raise InputError("joint bounds must be finite; bound the unbounded joints (`bounds`)")
    if np.any(lo > hi):
        k = int(np.argmax(lo > hi))
        unit = "rad" if revolute[k] else "m"
        raise InputError(f"empty range for joint q{k + 1}: [{lo[k]:g}, {hi[k]:g}] {unit} (the "
                         f"bounds asked for and the joint's limits [{limit_lower[k]:g}, "
                         f"{limit_upper[k]:g}] {unit} do not overlap)")
    return lo, hi


Accept = Callable[[np.ndarray], bool]
Progress = Callable[[int], None]
EARLY_DRAWS = 200_000  # draws after which a rate too low for max_draws gives up
MAX_CANDIDATES = 10_000_000  # candidate poses asked for at once (0.5 GB of joint values)


@one_blas_thread
def sample_candidates(model: ParametricModel, count: int, sensor: SensorConstraint,
                      lower: np.ndarray, upper: np.ndarray, seed: int,
                      max_draws: int = 5_000_000, accept: Accept | None = None,
                      progress: Progress | None = None, checks: str = "work-cell",
                      path_length: int | None = None) -> np.ndarray:
    """``count`` random configurations (rad, m) satisfying the sensor constraint (and
    ``accept``, in the order drawn; ``checks`` names what it checks in messages);
    ``progress(k)`` after k more are kept. ``path_length``: the poses asked for when the
    ``count`` drawn are to be ordered as a path of them (messages name both)."""
    wanted = f"{count}" if path_length is None else (
        f"{count} (the {path_length} poses asked for, drawn {count / path_length:g} times "
        "over to choose a path from)")
    rng = np.random.default_rng(seed)
    kept: list[np.ndarray] = []
    total, drawn, checked, faced = 0, 0, 0, 0
    tool_axes: np.ndarray | None = None  # the first batch's tool z-axes
    tip_positions: np.ndarray | None = None  # and tip positions
    max_checks = 100 * count + 10_000  # work-cell checks: give up below about 1 % accepted
    batch = max(1000, 4 * count)
    while total < count:
        if checked >= max_checks:
            raise NumericalError(
                f"only {total} of {wanted} random configurations pass the work-cell checks "
                f"({checks}) out of {checked} that face the sensor; relax the checks or move "
                "the sensor" + (beam_advice(sensor) if "beam" in checks else ""))
        if drawn >= max_draws or (drawn >= EARLY_DRAWS and faced * max_draws < count * drawn):
            # at the rate so far, max_draws would not give count (a planar arm whose tool
            # never faces the default sensor: 30 s of draws before)
            fixed = fixed_direction(tool_axes)
            still = fixed_point(tip_positions)
            raise NumericalError(
                f"only {faced} of {drawn} random configurations face the sensor, a rate at "
                f"which {wanted} would take more than {max_draws} draws; " + (
                    "the tip stays at ("
                    f"{', '.join(f'{v:.4g}' for v in np.round(1e3 * still, 3) + 0.0)}) mm in "
                    "every configuration (the joints do not move it): the robot has no reach "
                    "(are the joint origins between its base and tip all zero in the URDF?), "
                    "and no sensor place helps" if still is not None else
                    "move the sensor or raise `max_incline_rad`" + marker_advice(sensor)
                    if fixed is None else
                    "the tool z-axis points the same way in every configuration, "
                    f"({', '.join(f'{v:g}' for v in np.round(fixed, 3) + 0.0)}) in the "
                    "reference frame "
                    "(the joints do not turn it), so no `max_incline_rad` helps: move the "
                    f"sensor to where that axis points{facing_place(fixed)}"))
        q = rng.uniform(lower, upper, (batch, len(lower)))
        drawn += batch
        positions, rotations = model.fk_batch(q)
        if tool_axes is None:
            tool_axes, tip_positions = rotations[:, :, 2], positions
        good = q[sensor.satisfied(positions, rotations)]
        faced += len(good)
        if accept is not None:
            chosen: list[np.ndarray] = []
            for row in good:
                if len(chosen) == count - total or checked >= max_checks:
                    break
                checked += 1
                if accept(row):
                    chosen.append(row)
                    if progress is not None:
                        progress(1)
            good = np.array(chosen).reshape(-1, len(lower))
        kept.append(good[: count - total])
        total += len(kept[-1])
        if progress is not None and accept is None:
            progress(len(kept[-1]))
    return np.vstack(kept)


def beam_advice(sensor: SensorConstraint) -> str:
    """What the too-few-poses message adds when the beam is checked."""
    if len(sensor.markers_m) == 1 and not np.any(sensor.markers_m):
        return ("; the beam's capsule reaches the tip frame's origin, so a tip frame on or "
                "next to the robot's collision geometry blocks it in every pose (a smaller "
                "`beam_radius_m`, or a tip farther out)")
    return ("; the beam's capsule reaches each marker, so a marker on or next to the robot's "
            "collision geometry (other than the tool's) is blocked in every pose (a smaller "
            "`beam_radius_m`, markers farther out, or fewer required, `min_markers`)")


def marker_advice(sensor: SensorConstraint) -> str:
    """What the too-few-facing message adds for several markers required at once."""
    if sensor.required < 2:
        return ""
    return (f", or require fewer of the {len(sensor.markers_m)} markers at once "
            f"(`min_markers`, now {sensor.required}: markers whose normals differ by more "
            "than twice `max_incline_rad` are never in their cones together)")


# tool z-axes of the sampled configurations all within this of their mean direction (rad)
# point one way: a SCARA's, whose every joint turns about or moves along the vertical
FIXED_DIRECTION_RAD = 1e-3


# tip positions of the sampled configurations all within this of each other (m) stand
# still: a chain without reach (a URDF whose joint origins are all zero)
FIXED_POINT_M = 1e-6


def fixed_point(positions: np.ndarray | None) -> np.ndarray | None:
    """The tip's place (m) when ``positions`` (rows x, y, z) are all within FIXED_POINT_M of
    each other (the joints do not move it), else None."""
    if positions is None or not len(positions):
        return None
    positions = np.asarray(positions, dtype=float).reshape(len(positions), -1)[:, :3]
    return positions.mean(axis=0) if float(np.ptp(positions, axis=0).max()) <= FIXED_POINT_M \
        else None


def fixed_direction(axes: np.ndarray | None) -> np.ndarray | None:
    """The common direction of the unit vectors ``axes`` (n, 3) when they all lie within
    FIXED_DIRECTION_RAD of it; None otherwise."""
    if axes is None or not len(axes):
        return None
    mean = np.mean(axes, axis=0)
    norm = float(np.linalg.norm(mean))
    if norm < 0.5:
        return None
    mean /= norm
    spread = np.arccos(np.clip(axes @ mean, -1.0, 1.0))
    return mean if float(spread.max()) <= FIXED_DIRECTION_RAD else None


def facing_place(direction: np.ndarray) -> str:
    """' (above the robot)', ' (below the robot)' or '' for a fixed tool direction."""
    if direction[2] > 0.9:
        return " (above the robot)"
    if direction[2] < -0.9:
        return " (below the robot)"
    return ""


def segment_in_sight(model: ParametricModel, sensor: SensorConstraint, q_from: np.ndarray,
                     q_to: np.ndarray, steps: int, accept: Accept | None = None) -> bool:
    """Line of sight (and ``accept``) at ``steps`` points of the joint-space segment between
    two poses."""
    t = np.linspace(0.0, 1.0, steps + 2)[1:-1, None]
    points = q_from[None] + t * (q_to - q_from)[None]
    positions, rotations = model.fk_batch(points)
    if not np.all(sensor.satisfied(positions, rotations)):
        return False
    return accept is None or all(accept(q) for q in points)


@one_blas_thread
def order_as_path(model: ParametricModel, sensor: SensorConstraint, joints: np.ndarray,
                  steps: int = 20, accept: Accept | None = None,
                  progress: Progress | None = None, length: int | None = None) -> np.ndarray:
    """Greedy nearest-neighbour path through ``joints`` in which every segment keeps the line
    of sight; poses that cannot be joined are left out. Returns the row order, stopped at
    ``length`` poses when given (the greedy path's first poses do not depend on the rest);
    ``progress(1)`` after each pose joined."""
    remaining = list(range(1, len(joints)))
    path = [0]
    while remaining and (length is None or len(path) < length):
        here = joints[path[-1]]
        distances = [np.max(np.abs(joints[r] - here)) for r in remaining]
        for k in np.argsort(distances, kind="stable"):
            candidate = remaining[int(k)]
            if segment_in_sight(model, sensor, here, joints[candidate], steps, accept):
                path.append(candidate)
                remaining.pop(int(k))
                if progress is not None:
                    progress(1)
                break
        else:
            break
    return np.array(path)
