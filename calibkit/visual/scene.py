"""The meshcat scene of a calibration: the calibrated robot (the calibrated copy of the user's
URDF, its own meshes), the nominal robot as a translucent ghost on the same base, measured and
predicted frames as triads (markers as points), error vectors scaled by a factor written on a
label below the robot, the sensor as a grey cylinder, the z-axes of the measured poses as blue
lines (thesis Figures 6.6/6.7), and an animation of the calibrated robot through chosen
poses. Joint values alone (candidate poses) are drawn as the calibrated tip's positions and
the animation, without error vectors. Everything in the frame of the measurements (the
measurement frame), metres; the camera looks at the robot's reach and the measured points."""

from __future__ import annotations

import io
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import meshcat.animation
import meshcat.geometry as g
import numpy as np
import pinocchio as pin

from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.errors import InputError
from calibkit.identification.initial_guess import initial_guess
from calibkit.identification.problem import (
    COMPLIANCE_LINK,
    CalibrationProblem,
    ParameterSpace,
)
from calibkit.kinematics.compliant import CalibratedModel, calibrated_model
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.base_fold import BASE_NAMES
from calibkit.model.chain import KinematicChain
from calibkit.robots.registry import Robot
from calibkit.selection.workcell import RobotGeometry
from calibkit.visual.framing import (
    LABEL_ASPECT,
    Framing,
    Label,
    frame_scene,
    reach_m,
)
from calibkit.visual.mesh_geometry import loaded_mesh_geometry
from calibkit.visual.meshcat_visualizer import meshcat_visualizer_class
from calibkit.visual.robot_models import SceneRobot, scene_robots
from calibkit.visual.static_window import deterministic_ids, recording_visualizer

if TYPE_CHECKING:
    from pinocchio.visualize import MeshcatVisualizer

_MeshcatVisualizer = meshcat_visualizer_class()

GHOST = [0.75, 0.75, 0.8, 0.35]
CALIBRATED = [0.95, 0.55, 0.15, 1.0]
FAR_SHARE = 1.5  # measured points farther than this times the reach are in another frame
MISPLACED_SHARE = 0.1  # and so are points this share of the reach off the prediction


@dataclass(frozen=True, eq=False)
class SceneInputs:
    """What a scene shows: ``robot`` with its calibrated chain parameters (m, rad) and either
    ``measurements`` (in the scene's frame) or bare ``joints`` (an InputError if both); the marker
    offsets in frame L and the sensor location (m), the factor the error vectors are magnified by,
    the rows to animate, and the radius (m) of the sensor's beams to draw (blocked ones in red)."""

    robot: Robot
    calibrated_values: np.ndarray  # chain parameters, m and rad
    measurements: MeasurementSet | None = None  # in the scene's frame
    marker_offsets_m: np.ndarray | None = None  # (K, 3) in frame L
    sensor_m: np.ndarray | None = None
    error_scale: float = 100.0
    animation_rows: tuple[int, ...] = ()
    beam_radius_m: float | None = None  # draw the sensor's beams, blocked ones in red
    joints: np.ndarray | None = None  # (n, N) configurations without measurements
    # the calibration's joint compliances under the payload at use: the calibrated robot is
    # drawn at, and predicts from, the deflected joints of the commanded ones
    compliance: JointCompliance | None = None
    # the calibration's joint gains k (N,), dimensionless (since 0.2.26): the calibrated
    # robot is drawn at the moved joints (1 + k) q of the commanded ones (then deflected)
    joint_gains: np.ndarray | None = None
    # base_* place the measurement frame the fit found; False: the base was given (a known
    # base, a registration) and they place joint 1 on the base link, where the ghost is nominal
    base_identified: bool = True

    def __post_init__(self) -> None:
        if self.measurements is not None and self.joints is not None:
            raise InputError("give `measurements` or `joints`, not both")


# more poses than this make a scene of tens of megabytes (200,000: 780 MB of HTML, 44 s)
MANY_POSES = 10_000
BYTES_PER_POSE = 3_900  # of the static HTML, measured on 200,000 poses


def record_scene(inputs: SceneInputs):
    """The scene drawn into a recording window with deterministic object ids: (window, what
    was drawn); ``window.html()`` is the static page, ``window.tree`` the scene tree."""
    with deterministic_ids():
        vis, window = recording_visualizer()
        drawn = build_scene(vis, inputs)
    return window, drawn


def build_scene(vis, inputs: SceneInputs) -> dict:
    """Draw into ``vis`` (a meshcat.Visualizer); returns what was drawn: counts, the error
    scale, the reach and framing, and ``notes`` (warnings for the user)."""
    robot = inputs.robot
    chain = robot.chain
    values = np.asarray(inputs.calibrated_values, dtype=float)
    inputs = replace(inputs, marker_offsets_m=_marker_offsets(inputs, chain, values))
    reach = reach_m(chain)
    robots = scene_robots(robot, values, reach, inputs.marker_offsets_m,
                          _marker_ids(inputs.measurements), inputs.base_identified)
    configurations = _configurations(inputs, chain)
    q0 = configurations[inputs.animation_rows[0] if inputs.animation_rows else 0] \
        if len(configurations) else np.clip(np.zeros(chain.n_joints), chain.lower, chain.upper)
    compliance = inputs.compliance
    calibrated = calibrated_model(chain, values, compliance, inputs.joint_gains)

    def deflected(q: np.ndarray) -> np.ndarray:
        # the joints the calibrated links take: moved by the gains, deflected by gravity
        effective = getattr(calibrated, "effective", None)
        return q if effective is None else effective(q)
    _show(vis, "nominal", robots.nominal, q0, GHOST, override_materials=True)
    solid = _show(vis, "calibrated", robots.calibrated, deflected(q0),
                  None if robots.meshes else CALIBRATED, override_materials=False)
    drawn: dict = {"error_scale": inputs.error_scale, "poses": 0, "meshes": robots.meshes,
                   "reach_m": reach, "notes": [] if robots.note is None else [robots.note]}
    base = _measurement_T_base(chain, values).translation
    points = np.zeros((0, 3))
    if inputs.measurements is not None:
        predicted = _draw_measurements(vis, inputs, calibrated, reach)
        drawn["poses"] = len(inputs.measurements)
        if drawn["poses"] > MANY_POSES:
            drawn["notes"].append(
                f"{drawn['poses']} poses drawn, each with its frames and error vector: the "
                f"scene is large (about {drawn['poses'] * BYTES_PER_POSE / 1e6:.0f} MB of "
                "HTML) and slow to open; a file of some of the rows draws fewer")
        points = inputs.measurements.positions[inputs.measurements.seen_mask()]
        misplaced = _misplaced_points_note(points, predicted, base, reach)
        if misplaced:
            drawn["notes"].append(misplaced)
    elif inputs.joints is not None:
        points, _ = calibrated.fk_batch(inputs.joints)
        _draw_points(vis, "tips", points, [0.95, 0.55, 0.15], 0.012 * reach)
        drawn["poses"] = len(points)
    if inputs.animation_rows:
        animation = meshcat.animation.Animation(default_framerate=2)
        for k, row in enumerate(inputs.animation_rows):
            with animation.at_frame(vis, k) as frame:
                solid.viewer = frame
                solid.display(robots.calibrated.configuration(
                    deflected(configurations[row])))
        solid.viewer = vis
        vis.set_animation(animation, play=False)
        drawn["animation_frames"] = len(inputs.animation_rows)
    if inputs.beam_radius_m is not None:
        drawn["beams"], drawn["beams_blocked"] = _draw_beams(vis, inputs)
    if inputs.sensor_m is not None:
        sensor = vis["sensor"]
        sensor.set_object(g.Cylinder(0.1 * reach, 0.04 * reach),
                          g.MeshLambertMaterial(color=0x888888))
        rotation = pin.exp3(np.array([np.pi / 2, 0.0, 0.0]))  # meshcat cylinders lie along y
        sensor.set_transform(pin.SE3(rotation, np.asarray(inputs.sensor_m)).homogeneous)
        points = np.vstack([points, np.asarray(inputs.sensor_m, float).reshape(1, 3)])
    drawn_poses = [q0, *(configurations[row] for row in inputs.animation_rows)]
    robot_points = np.vstack([base, *(robots.calibrated.frame_positions(deflected(q))
                                      for q in drawn_poses)])
    view, label = frame_scene(robot_points, reach, points,
                              with_label=inputs.measurements is not None)
    drawn["framing"], drawn["label"] = view, label
    if label is not None:
        _draw_label(vis, label, f"error vectors x {inputs.error_scale:g}")
    _set_camera(vis, view)
    return drawn


def _marker_offsets(inputs: SceneInputs, chain: KinematicChain,
                    values: np.ndarray) -> np.ndarray | None:
    """The marker offsets (K, 3) in frame L to draw the markers with: those given, else (no
    parameters file, or one fitted on other markers) the best guess from the measurements at
    ``values``, as identification starts from."""
    markers = _marker_ids(inputs.measurements)
    given = inputs.marker_offsets_m
    if not markers or inputs.measurements is None:
        return given
    if given is not None and np.shape(given) == (len(markers), 3):
        return np.asarray(given, dtype=float)
    return initial_guess(chain, values, inputs.measurements, base_known=True).marker_offsets


def _marker_ids(measurements: MeasurementSet | None) -> tuple[int, ...]:
    if measurements is None or measurements.kind is not MeasurementKind.POSITION:
        return ()
    return measurements.marker_ids


def _configurations(inputs: SceneInputs, chain: KinematicChain) -> np.ndarray:
    if inputs.measurements is not None:
        return inputs.measurements.joints
    if inputs.joints is not None:
        return np.asarray(inputs.joints, dtype=float).reshape(-1, chain.n_joints)
    return np.zeros((0, chain.n_joints))


def _show(vis, name: str, robot: SceneRobot, q_chain: np.ndarray, color,
          override_materials: bool) -> MeshcatVisualizer:
    """Load ``robot`` below node ``name`` at its place in the scene and show it at
    ``q_chain``; ``override_materials`` paints every mesh in ``color``, COLLADA ones too
    (Pinocchio sends those with their own materials, which meshcat then keeps)."""
    visual = robot.visual.copy()
    if override_materials:
        for geometry in visual.geometryObjects:
            geometry.overrideMaterial = True
            geometry.meshColor = np.array(color, dtype=float)
    viewer = _MeshcatVisualizer(robot.model, None, visual)
    viewer.initViewer(viewer=vis)
    viewer.loadViewerModel(rootNodeName=name, visual_color=color)
    if override_materials:
        material = g.MeshPhongMaterial(color=_rgb_int(color), transparent=color[3] < 1.0,
                                       opacity=float(color[3]))
        for geometry in visual.geometryObjects:
            if geometry.meshPath.lower().endswith(".dae"):
                node = vis[viewer.getViewerNodeName(geometry, pin.GeometryType.VISUAL)]
                triangles = loaded_mesh_geometry(geometry)
                if triangles is None:
                    with open(geometry.meshPath, encoding="utf-8") as stream:
                        node.set_object(_ColladaGeometry(stream.read(), "dae"), material)
                else:  # its triangles: a third of the size, no XML for the browser to parse
                    node.set_object(triangles, material)
    viewer.display(robot.configuration(q_chain))
    vis[name].set_transform(robot.scene_T_root.homogeneous)
    return viewer


class _ColladaGeometry(g.MeshGeometry):
    """A mesh file as geometry only, under the type name meshcat's viewer expects (meshcat's
    Python writes the deprecated ``_meshfile``, which the viewer warns about)."""

    def lower(self, object_data):
        return {**super().lower(object_data), "type": "_meshfile_geometry"}


def _rgb_int(color) -> int:
    red, green, blue = (int(round(255 * float(c))) for c in color[:3])
    return (red << 16) | (green << 8) | blue


def _measurement_T_base(chain: KinematicChain, values: np.ndarray) -> pin.SE3:
    """The robot's base in the measurement frame: ``base_fixed`` and the base parameters
    before the nominal ``base_fixed`` (identity when the base was not identified)."""
    elements = chain.segments[0]
    base_indices = {chain.table.index(n) for n in BASE_NAMES if n in chain.table.names}
    transform = pin.SE3.Identity()
    for element in elements:
        if isinstance(element, pin.SE3):
            transform = transform * element
        elif element in base_indices:
            transform = transform * chain.table[element].transform(float(values[element]))
        else:
            break
    fixed = elements[0] if isinstance(elements[0], pin.SE3) else pin.SE3.Identity()
    return transform * fixed.inverse()


def _misplaced_points_note(points: np.ndarray, predicted: np.ndarray, base: np.ndarray,
                           reach: float) -> str | None:
    """A warning when the measured points are not where the robot can be: some farther than
    FAR_SHARE times the reach from the base, or half of them farther than MISPLACED_SHARE of
    the reach from where the calibrated robot puts them. The data are then in another frame
    than the robot's (or the parameters are another robot's)."""
    distances = np.linalg.norm(points - base, axis=1)
    far = int(np.sum(distances > FAR_SHARE * reach))
    errors = np.linalg.norm(points - predicted, axis=1)
    median_error = float(np.median(errors))
    if not far and median_error <= MISPLACED_SHARE * reach:
        return None
    where = (f"{far} of {len(points)} measured points lie farther than {FAR_SHARE:g} times the "
             f"robot's reach ({reach:.2f} m) from its base (up to {distances.max():.2f} m)"
             if far else
             f"the measured points lie {median_error:.2f} m (median) from where the robot "
             f"puts them, more than {MISPLACED_SHARE:.0%} of its reach ({reach:.2f} m)")
    return (f"{where}: are they in another frame? Give it (`robot_T_measurement`) or "
            "parameters whose base was identified in that frame")


def _label_png(text: str) -> bytes:
    """``text`` centred on a white picture of LABEL_ASPECT, its font small enough to fit."""
    height_in, dpi = 0.7, 100
    width_px = LABEL_ASPECT * height_in * dpi
    fontsize_pt = min(24.0, width_px / (0.62 * max(len(text), 1)) * 72 / dpi)
    from matplotlib.figure import Figure  # noqa: PLC0415 - a second: imported to draw one

    figure = Figure(figsize=(LABEL_ASPECT * height_in, height_in), dpi=dpi)
    figure.text(0.5, 0.5, text, ha="center", va="center", fontsize=fontsize_pt)
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", metadata={"Software": None})  # Agg, no pyplot
    return buffer.getvalue()


def _draw_label(vis, label: Label, text: str) -> None:
    """The label: a thin box showing ``text`` on its face towards the camera."""
    texture = g.ImageTexture(image=g.PngImage(_label_png(text)))
    vis["label"].set_object(g.Box([label.width, 0.002 * label.height, label.height]),
                            g.MeshBasicMaterial(map=texture))
    vis["label"].set_transform(label.placement.homogeneous)


def _set_camera(vis, view: Framing) -> None:
    """meshcat's camera orbits about the origin of its world: the scene (with meshcat's grid
    and axes) is shifted by -``view.center`` so that the camera looks at that center. The
    camera sits in a y-up frame turned by pi/2 about x."""
    shift = pin.SE3(np.eye(3), -np.asarray(view.center, float)).homogeneous
    for path in ("/meshcat", "/Grid", "/Axes"):
        vis[path].set_transform(shift)
    offset = view.camera - view.center
    vis["/Cameras/default/rotated/<object>"].set_property(
        "position", [float(offset[0]), float(offset[2]), float(-offset[1])])


def _segments(vis, name: str, starts: np.ndarray, ends: np.ndarray, color: int) -> None:
    if not len(starts):
        return
    points = np.empty((3, 2 * len(starts)))
    points[:, 0::2], points[:, 1::2] = starts.T, ends.T
    vis[name].set_object(g.LineSegments(g.PointsGeometry(points),
                                        g.LineBasicMaterial(color=color, linewidth=2)))


def _draw_points(vis, name: str, points: np.ndarray, rgb: list[float], size: float) -> None:
    colors = np.tile(np.array(rgb, dtype=float)[:, None], len(points))
    vis[name].set_object(g.Points(g.PointsGeometry(np.asarray(points).T, color=colors),
                                  g.PointsMaterial(size=size)))


def _draw_beams(vis, inputs: SceneInputs) -> tuple[int, int]:
    """Lines from the sensor to every measured point: green when the nominal robot leaves
    the beam (a capsule of ``beam_radius_m``) clear, red when its collision geometry blocks
    it. Returns (beams, blocked)."""
    m, sensor, radius = inputs.measurements, inputs.sensor_m, inputs.beam_radius_m
    if m is None or sensor is None or radius is None:
        raise InputError("drawing the beams needs measurements, a sensor and a beam radius")
    geometry = RobotGeometry(inputs.robot)
    offsets = inputs.marker_offsets_m
    ends: dict[bool, list[np.ndarray]] = {True: [], False: []}  # by "blocked"
    for i in range(len(m)):
        for k in range(m.positions.shape[1]):
            if not m.seen_mask()[i, k]:  # a marker not seen has no beam
                continue
            target = None if offsets is None or m.kind is MeasurementKind.POSE else offsets[k]
            blocked = geometry.beam_blocked(m.joints[i], sensor, radius, target)
            ends[blocked].append(m.positions[i, k])
    for blocked, name, color in ((False, "beams/clear", 0x30A030),
                                 (True, "beams/blocked", 0xDD2222)):
        if ends[blocked]:
            points = np.array(ends[blocked])
            _segments(vis, name, np.tile(np.asarray(sensor, float), (len(points), 1)), points,
                      color)
    return len(ends[True]) + len(ends[False]), len(ends[True])


def _draw_measurements(vis, inputs: SceneInputs, calibrated: CalibratedModel,
                       reach: float) -> np.ndarray:
    """Draw the measured and predicted frames or points and the error vectors; returns the
    predicted points (n * K, 3)."""
    m = inputs.measurements
    if m is None:
        raise ValueError("no measurements to draw")
    markers = _marker_ids(m)
    compliance = inputs.compliance
    gains = inputs.joint_gains
    space = ParameterSpace.build(calibrated.chain, markers,
                                 None if compliance is None else compliance.gravity,
                                 joint_gains=gains is not None)
    values = space.table.nominal().copy()
    values[: space.n_chain] = calibrated.values
    if compliance is not None:
        values[[i for i, p in enumerate(space.table) if p.link == COMPLIANCE_LINK]] = \
            compliance.values
    if gains is not None:
        values[space.gain_indices] = gains
    if markers and inputs.marker_offsets_m is not None:  # after the compliances, if any
        values[space.marker_start:] = np.asarray(inputs.marker_offsets_m).ravel()
    prediction = CalibrationProblem(space, m).predict(values)
    predicted, rotations = prediction.positions, prediction.rotations
    measured = m.positions
    scale = inputs.error_scale
    if m.kind is MeasurementKind.POSE:
        measured_rotations = m.pose_rotations()
        for i in range(len(m)):
            vis[f"measured/{i}"].set_object(g.triad(0.04 * reach))
            vis[f"measured/{i}"].set_transform(pin.SE3(measured_rotations[i],
                                                       measured[i, 0]).homogeneous)
            vis[f"predicted/{i}"].set_object(g.triad(0.02 * reach))
            vis[f"predicted/{i}"].set_transform(pin.SE3(rotations[i],
                                                        predicted[i, 0]).homogeneous)
        _segments(vis, "z_axes", measured[:, 0],
                  measured[:, 0] + 0.1 * reach * measured_rotations[:, :, 2], 0x2050ff)
    else:
        _draw_points(vis, "measured", measured[m.seen_mask()], [0.1, 0.7, 0.2], 0.01 * reach)
        _draw_points(vis, "predicted", predicted[m.seen_mask()], [0.95, 0.55, 0.15],
                     0.007 * reach)
    seen = m.seen_mask()  # the points measured (a marker not seen: none)
    flat_measured, flat_predicted = measured[seen], predicted[seen]
    _segments(vis, "errors", flat_predicted,
              flat_predicted + scale * (flat_measured - flat_predicted), 0xdd2222)
    return flat_predicted
