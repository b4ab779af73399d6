"""Physical constraints on candidate poses: a floor, self-collision, and the sensor's line of
sight blocked by the robot itself.

- Floor: every joint frame origin of the chain and the measured point stay at or above
  ``floor_z_m`` in the reference frame (the frames are on the joint axes, not on the link
  surfaces; give the floor a margin for the links' thickness).
- Self-collision: the URDF's collision geometry on the chain's joints (other joints locked at
  zero), checked by Pinocchio/coal. Pairs on the same or on neighbouring joints are not
  checked, nor pairs that touch in at least 95 % of 200 seeded random configurations (they
  always touch: overlapping shapes at a joint), as a robot setup assistant would do.
- Line of sight: the beam from the sensor to the measured point (the tip frame's origin), as a
  capsule of ``beam_radius_m``, must not meet any collision geometry except that carried by
  the last joint (the tool holding the target).
- Range: the beam no longer than ``max_range_m`` (a laser tracker's range).
- Markers (a ``SensorConstraint`` with several reflectors): the beam and the range to each
  marker, and at least ``required`` markers in their cone, in range and with a clear beam.
  The shapes carried by the last joint (the tool holding the markers) are no obstacle: the
  cone about each marker's normal stands in for the tool hiding its own reflectors.

A sensor below the floor, or inside a collision shape that no joint of the chain moves (the
robot's base), is an input error: no pose could see it.

A link of the chain without <collision> geometry is invisible to both checks: warned of
(:func:`missing_collision_note`), naming the links.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from calibkit.arguments import flag, optional_number
from calibkit.blas_threads import one_blas_thread
from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.geometry import rotation_between
from calibkit.model.frames import frame_index, joint_id
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Robot
from calibkit.robots.urdf_geometry import chain_geometry_models, mesh_error_text
from calibkit.selection.candidates import SensorConstraint
from calibkit.units import m_to_mm, mm_to_m

ALWAYS_TOUCHING_SHARE = 0.95
_Z = np.array([0.0, 0.0, 1.0])  # a coal capsule lies along its z axis
SETUP_SAMPLES = 200
POINT_PROBE_M = 1e-6  # a point tested against a shape as a sphere of this radius
# a floor farther than this below or above the base is no work cell's
FLOOR_FARTHEST_M = 100.0
# a tracker range longer than this is no instrument's (the longest reach about 80 m): 5000
# was taken as 5 km and turned the range check off, while ``max_z_m`` refused 2500 (review
# r225 L2; since 0.2.25)
RANGE_FARTHEST_M = 100.0


@dataclass(frozen=True)
class WorkcellConstraint:
    """What a candidate must satisfy besides the joint limits and the sensor's cone."""

    floor_z_m: float | None = None
    self_collision: bool = False
    beam_radius_m: float | None = None  # None: the line of sight is not checked
    max_range_m: float | None = None  # None: any beam length (sensor to measured point)
    # a height (reference frame) no joint frame origin nor the tip may pass: a low ceiling,
    # or for a robot hung from the ceiling (its base frame's z pointing down) the floor
    max_z_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "floor_z_m", optional_number(
            "floor_z_m", self.floor_z_m, -FLOOR_FARTHEST_M, FLOOR_FARTHEST_M,
            unit="m; farther is millimetres given as metres"))
        object.__setattr__(self, "self_collision", flag("self_collision", self.self_collision))
        object.__setattr__(self, "beam_radius_m", optional_number(
            "beam_radius_m", self.beam_radius_m, 0.0, low_open=True, unit="m"))
        object.__setattr__(self, "max_range_m", optional_number(
            "max_range_m", self.max_range_m, 0.0, RANGE_FARTHEST_M, low_open=True,
            unit="m; longer is no tracker's: millimetres given as metres?"))
        object.__setattr__(self, "max_z_m", optional_number(
            "max_z_m", self.max_z_m, -FLOOR_FARTHEST_M, FLOOR_FARTHEST_M,
            unit="m; farther is millimetres given as metres"))
        if self.floor_z_m is not None and self.max_z_m is not None and \
                not self.floor_z_m < self.max_z_m:
            raise InvalidOption("max_z_m", self.max_z_m, f"a height above the floor "
                                f"(`floor_z_m`, {m_to_mm(self.floor_z_m):g} mm): no pose fits "
                                "between them", shown=f"{m_to_mm(self.max_z_m):g} mm")

    @classmethod
    def from_mm(cls, floor_mm: float | None, self_collision: bool,
                beam_radius_mm: float | None,
                max_range_mm: float | None = None,
                max_z_mm: float | None = None) -> WorkcellConstraint:
        """From the command-line units (mm); a radius is checked in mm (`beam_radius_mm`:
        simulate's, the command line's --beam-radius), also one so small it is 0 m."""
        range_mm = optional_number("max_range_mm", max_range_mm, 0.0,
                                   m_to_mm(RANGE_FARTHEST_M), low_open=True,
                                   unit="mm; longer is no tracker's")
        beam_mm = optional_number("beam_radius_mm", beam_radius_mm, 0.0, low_open=True,
                                  unit="mm")
        beam_m = None if beam_mm is None else mm_to_m(beam_mm)
        if beam_m == 0.0:  # 5e-324 mm: answered in mm, not as "> 0 (m), got 0.0"
            raise InvalidOption("beam_radius_mm", beam_radius_mm,
                                "a finite number > 0 (mm) that is not 0 in metres")
        return cls(None if floor_mm is None else mm_to_m(floor_mm), self_collision, beam_m,
                   None if range_mm is None else mm_to_m(range_mm),
                   None if max_z_mm is None else mm_to_m(max_z_mm))

    @property
    def checks(self) -> str:
        """The checks in force, for messages ("floor, beam")."""
        return ", ".join(name for name, on in (
            ("floor", self.floor_z_m is not None), ("self-collision", self.self_collision),
            ("beam", self.beam_radius_m is not None),
            ("range", self.max_range_m is not None),
            ("height", self.max_z_m is not None)) if on) or "none"

    @property
    def needs_geometry(self) -> bool:
        """Whether a check needs the URDF's collision geometry (self-collision or line of sight)."""
        return self.self_collision or self.beam_radius_m is not None

    @property
    def active(self) -> bool:
        """Whether any check is asked for."""
        return self.floor_z_m is not None or self.needs_geometry or \
            self.max_range_m is not None or self.max_z_m is not None


def frames_within_heights(model: ParametricModel, q: np.ndarray, floor_z_m: float | None,
                          max_z_m: float | None = None) -> bool:
    """All joint frame origins and the tip of one configuration at or above the floor (None:
    no floor) and at or below ``max_z_m`` (None: no such limit)."""
    heights = [frame.translation[2] for frame in model.joint_frames(q)]
    heights.append(model.fk(q).translation[2])
    return (floor_z_m is None or bool(min(heights) >= floor_z_m)) and \
        (max_z_m is None or bool(max(heights) <= max_z_m))


def _pair_indices(geometry: pin.GeometryModel) -> list[tuple[int, int]]:
    """The geometry's collision pairs as (first, second) shape indices, copied."""
    return [(int(pair.first), int(pair.second)) for pair in geometry.collisionPairs]


def bare_link_names(model: pin.Model, geometry: pin.GeometryModel,
                    joint_names: tuple[str, ...] | list[str]) -> list[str]:
    """The links moved by the chain's joints ``joint_names`` (the URDF link each joint moves,
    links fixed to it included) that carry no collision shape of ``geometry``."""
    carried = {int(o.parentJoint) for o in geometry.geometryObjects}
    names = []
    for name in joint_names:
        jid = joint_id(model, name)
        if jid not in carried:
            names.append(next(f.name for f in model.frames
                              if f.type == pin.FrameType.BODY and f.parentJoint == jid))
    return names


def missing_collision_note(urdf_path: object, names: list[str]) -> str | None:
    """The warning for the chain's links ``names`` without collision geometry (None for none)."""
    if not names:
        return None
    verb = "has" if len(names) == 1 else "have"
    return (f"{urdf_path}: {', '.join(names)} {verb} no <collision> geometry: the "
            "self-collision and line-of-sight checks ignore them (a pose where they hit the "
            "robot or block the beam is accepted)")


class RobotGeometry:
    """The URDF collision geometry of ``robot`` on its calibration chain, placements in the
    chain's reference frame."""

    @one_blas_thread
    def __init__(self, robot: Robot) -> None:
        try:
            model, geometry = chain_geometry_models(robot, pin.GeometryType.COLLISION)
        except ValueError as exc:  # Pinocchio or coal: a mesh file it cannot find or read
            raise InputError(f"{robot.urdf_path}: a collision mesh cannot be used "
                             f"({mesh_error_text(exc)}); self-collision and line-of-sight "
                             "checks need the collision meshes") from None
        if geometry.ngeoms == 0:
            raise InputError(f"{robot.urdf_path}: no <collision> geometry; self-collision and "
                             "line-of-sight checks need it (give a URDF with collision "
                             "elements as --robot, or leave out --self-collision and "
                             "--beam-radius: --floor needs none)")
        chain = robot.chain
        self.chain, self.model, self.geometry = chain, model, geometry
        self.data, self.geometry_data = model.createData(), pin.GeometryData(geometry)
        self.q_index = [model.idx_qs[joint_id(model, n)] for n in chain.joint_names]
        for frame in (chain.base_name, chain.tip_name):
            if not model.existFrame(frame):
                raise InputError(f"{robot.urdf_path}: no frame {frame} of the chain")
        self.base_frame = frame_index(model, chain.base_name)
        self.tip_frame = frame_index(model, chain.tip_name)
        self.last_joint = joint_id(model, chain.joint_names[-1])
        self._check_frames(ParametricModel(chain))
        self._set_pairs()
        self.bare_links = bare_link_names(model, geometry, chain.joint_names)
        note = missing_collision_note(robot.urdf_path, self.bare_links)
        if note is not None:
            warnings.warn(note, CalibkitWarning, stacklevel=2)

    def configuration(self, q: np.ndarray) -> np.ndarray:
        """Configuration of the full model: the chain's joint values ``q`` (rad, m) in place, every
        other joint at its neutral value (zero)."""
        full = pin.neutral(self.model)
        full[self.q_index] = q
        return full

    def _check_frames(self, nominal: ParametricModel) -> None:
        """The URDF's tip in its base frame must be the chain's tip (same joints, same zero)."""
        q = np.clip(np.zeros(self.chain.n_joints), self.chain.lower, self.chain.upper)
        _, tip = self._placements(q)
        expected = nominal.fk(q)
        if not np.allclose(tip.homogeneous, expected.homogeneous, atol=1e-6):
            raise InputError(f"the URDF's {self.chain.tip_name} in {self.chain.base_name} does "
                             "not match the calibration chain; collision checks need the nominal "
                             "URDF of this chain")

    def _placements(self, q: np.ndarray) -> tuple[pin.SE3, pin.SE3]:
        """(root_T_base, base_T_tip) after updating every geometry placement for ``q``."""
        full = self.configuration(q)
        pin.forwardKinematics(self.model, self.data, full)
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.geometry, self.geometry_data)
        root_T_base = pin.SE3(self.data.oMf[self.base_frame])
        return root_T_base, root_T_base.actInv(self.data.oMf[self.tip_frame])

    def _set_pairs(self) -> None:
        objects = self.geometry.geometryObjects
        parents = self.model.parents
        self.geometry.addAllCollisionPairs()
        # the pairs as index tuples: Pinocchio's collisionPairs hands out live views into its
        # vector, which a removal shifts (the views then name the next pairs)
        for first, second in _pair_indices(self.geometry):
            a, b = objects[first].parentJoint, objects[second].parentJoint
            if a == b or parents[a] == b or parents[b] == a:
                self.geometry.removeCollisionPair(pin.CollisionPair(first, second))
        rng = np.random.default_rng(0)
        lower, upper = self.chain.joints.sampling_bounds()
        pairs = _pair_indices(self.geometry)
        self.geometry_data = pin.GeometryData(self.geometry)
        touching = np.zeros(len(pairs))
        for _ in range(SETUP_SAMPLES):
            q = rng.uniform(lower, upper)
            pin.computeCollisions(self.model, self.data, self.geometry, self.geometry_data,
                                  self.configuration(q), False)
            touching += [r.isCollision() for r in self.geometry_data.collisionResults]
        for (first, second), count in zip(pairs, touching):
            if count >= ALWAYS_TOUCHING_SHARE * SETUP_SAMPLES:
                self.geometry.removeCollisionPair(pin.CollisionPair(first, second))
        self.geometry_data = pin.GeometryData(self.geometry)
        self.checked_pairs = [(objects[p.first].name, objects[p.second].name)
                              for p in self.geometry.collisionPairs]
        self.beam_obstacles = [k for k, o in enumerate(objects)
                               if o.parentJoint != self.last_joint]

    def shapes_around(self, point_m: np.ndarray) -> list[str]:
        """The collision shapes that no joint of the chain moves (the base's; other joints
        locked at zero) containing or touching ``point_m`` (reference frame, m)."""
        chain_joints = {joint_id(self.model, n) for n in self.chain.joint_names}
        root_T_base, _ = self._placements(np.clip(np.zeros(self.chain.n_joints),
                                                  self.chain.lower, self.chain.upper))
        point = coal.Transform3s(np.eye(3), root_T_base.act(np.asarray(point_m, dtype=float)))
        probe, inside = coal.Sphere(POINT_PROBE_M), []
        for k, shape in enumerate(self.geometry.geometryObjects):
            if chain_joints & {int(j) for j in self.model.supports[shape.parentJoint]}:
                continue  # moved by the chain
            placement = self.geometry_data.oMg[k]
            if coal.collide(probe, point, shape.geometry,
                            coal.Transform3s(placement.rotation, placement.translation),
                            coal.CollisionRequest(), coal.CollisionResult()):
                inside.append(shape.name)
        return inside

    def self_colliding(self, q: np.ndarray) -> bool:
        """Whether configuration ``q`` brings a checked pair of collision shapes into contact."""
        return bool(pin.computeCollisions(self.model, self.data, self.geometry,
                                          self.geometry_data, self.configuration(q), True))

    def beam_blocked(self, q: np.ndarray, sensor_m: np.ndarray, radius_m: float,
                     target_in_tip_m: np.ndarray | None = None) -> bool:
        """Whether the capsule of ``radius_m`` from the sensor (reference frame, m) to the
        target (a point of the tip frame, its origin by default) meets a collision shape not
        carried by the last joint."""
        root_T_base, base_T_tip = self._placements(q)
        start = root_T_base.act(np.asarray(sensor_m, dtype=float))
        target = np.zeros(3) if target_in_tip_m is None else np.asarray(target_in_tip_m, float)
        end = root_T_base.act(base_T_tip.act(target))
        direction = end - start
        length = float(np.linalg.norm(direction))
        beam = coal.Capsule(radius_m, length)
        placement = coal.Transform3s(rotation_between(_Z, direction), 0.5 * (start + end))
        request, objects = coal.CollisionRequest(), self.geometry.geometryObjects
        for k in self.beam_obstacles:
            result = coal.CollisionResult()
            shape_placement = self.geometry_data.oMg[k]
            if coal.collide(beam, placement, objects[k].geometry,
                            coal.Transform3s(shape_placement.rotation,
                                             shape_placement.translation), request, result):
                return True
        return False


class WorkcellFilter:
    """``accepts(q)`` for one configuration under a WorkcellConstraint."""

    def __init__(self, robot: Robot, constraint: WorkcellConstraint,
                 sensor_m: np.ndarray | None, sight: SensorConstraint | None = None) -> None:
        if (constraint.beam_radius_m is not None or constraint.max_range_m is not None) \
                and sensor_m is None:
            raise InputError("the line-of-sight and range checks need a sensor location")
        self.constraint, self.sensor_m, self.sight = constraint, sensor_m, sight
        self.model = ParametricModel(robot.chain)
        floor = constraint.floor_z_m
        if floor is not None and sensor_m is not None and sensor_m[2] < floor:
            raise InputError(
                f"the sensor (`sensor_m`) at z = {m_to_mm(sensor_m[2]):g} mm is below the "
                f"floor (`floor_z_m`) at z = {m_to_mm(floor):g} mm: its beam would pass "
                "through the floor in every pose; put the sensor above the floor")
        top = constraint.max_z_m
        if top is not None and sensor_m is not None and sensor_m[2] > top:
            raise InputError(
                f"the sensor (`sensor_m`) at z = {m_to_mm(sensor_m[2]):g} mm is above the "
                f"height limit (`max_z_m`) at z = {m_to_mm(top):g} mm (a ceiling, or the "
                "floor of a robot hung from one): its beam would pass through it in every "
                "pose; put the sensor below it")
        self.geometry = RobotGeometry(robot) if constraint.needs_geometry else None
        if self.geometry is not None and sensor_m is not None:
            inside = self.geometry.shapes_around(sensor_m)
            if inside:
                shown = ", ".join(f"{v:g}" for v in np.round(m_to_mm(sensor_m), 3) + 0.0)
                raise InputError(
                    f"the sensor (`sensor_m`) at ({shown}) mm lies inside the robot's own "
                    f"collision geometry ({', '.join(inside)} of {robot.urdf_path}), which "
                    "blocks its line of sight in every pose; move the sensor out of the robot")

    def accepts(self, q: np.ndarray) -> bool:
        """Whether configuration ``q`` (rad, m) passes the floor, self-collision, range and
        line-of-sight checks the constraint asks for; with markers (``sight``), range and
        line of sight per marker, and at least ``sight.required`` markers in their cone,
        within range and with a clear beam."""
        c = self.constraint
        if (c.floor_z_m is not None or c.max_z_m is not None) and \
                not frames_within_heights(self.model, q, c.floor_z_m, c.max_z_m):
            return False
        if c.self_collision and self.geometry is not None and self.geometry.self_colliding(q):
            return False
        if self.sensor_m is None or (c.max_range_m is None and c.beam_radius_m is None):
            return True
        return self.visible_markers(q) >= (1 if self.sight is None else self.sight.required)

    def visible_markers(self, q: np.ndarray) -> int:
        """How many markers of configuration ``q`` are in their cone (with ``sight``), within
        ``max_range_m`` and with a clear beam (the tip frame's origin alone without markers);
        stops counting once ``sight.required`` are."""
        c, tip, sensor_m = self.constraint, self.model.fk(q), self.sensor_m
        if sensor_m is None:
            return 0
        if self.sight is None:
            targets, in_cone = np.zeros((1, 3)), np.ones(1, dtype=bool)
        else:
            targets = self.sight.markers_m
            angles = self.sight.marker_inclinations(tip.translation[None],
                                                    tip.rotation[None])[0]
            in_cone = angles <= self.sight.max_incline_rad
        required = 1 if self.sight is None else self.sight.required
        seen = 0
        for target, facing in zip(targets, in_cone):
            if not facing:
                continue
            point = tip.translation + tip.rotation @ target
            if c.max_range_m is not None and float(np.linalg.norm(
                    point - sensor_m)) > c.max_range_m:
                continue
            if c.beam_radius_m is not None and self.geometry is not None \
                    and self.geometry.beam_blocked(q, sensor_m, c.beam_radius_m, target):
                continue
            seen += 1
            if seen >= required:
                break
        return seen


def workcell_predicate(robot: Robot, constraint: WorkcellConstraint,
                       sensor_m: np.ndarray, sight: SensorConstraint | None = None
                       ) -> Callable[[np.ndarray], bool] | None:
    """``accepts`` of the constraint for ``sample_candidates`` (per marker of ``sight``), or
    None when it checks nothing (then no geometry is loaded)."""
    if not constraint.active:
        return None
    return WorkcellFilter(robot, constraint, sensor_m, sight).accepts
