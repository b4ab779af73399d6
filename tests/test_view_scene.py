"""The scene of the user's robot, checked on the recorded meshcat commands (no browser): the
calibrated robot is the calibrated URDF with its own meshes standing where the MDH chain puts
its tip, the camera sees everything drawn, the label lies below it and only with error
vectors, measured points far from the robot are reported, --registration brings them back,
--joints previews poses, and a mesh that cannot be read gives a warning and stick figures."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import umsgpack
from helpers import pose_data, random_joints, six_axis_urdf
from lxml import etree

from calibkit.cli import main
from calibkit.export.calibrated_urdf import calibrated_urdf
from calibkit.identification.problem import ParameterSpace
from calibkit.io.csv_table import CsvTable
from calibkit.io.measurements_csv import format_measurements
from calibkit.io.parameters_csv import format_parameters, read_parameters
from calibkit.io.registration_json import read_registration, registration_document
from calibkit.measurements import MeasurementKind, measurements_from_table
from calibkit.model.parametric import ParametricModel
from calibkit.registration import Registration
from calibkit.robots import example_robot_data
from calibkit.robots.registry import load_robot
from calibkit.visual.framing import FIELD_OF_VIEW_RAD, MARGIN, MIN_ASPECT, PAD_SHARE, reach_m
from calibkit.visual.robot_models import scene_robots
from calibkit.visual.scene import SceneInputs, record_scene
from calibkit.workflows.prepare import in_robot_frame

BASE = {"base_x": 0.21, "base_y": -0.13, "base_z": 0.05, "base_rx": 0.02, "base_ry": -0.03,
        "base_rz": 0.4}


def deviated(chain, seed=3, base=True):
    """Nominal values with mm/mrad deviations on the links and, if ``base``, a base offset."""
    rng = np.random.default_rng(seed)
    values = chain.table.nominal().copy()
    for i, parameter in enumerate(chain.table):
        if parameter.name.startswith(("base_", "tool_")):
            continue
        values[i] += rng.normal(0.0, 1e-3 if parameter.is_length else 2e-3)
    if base:
        for name, value in BASE.items():
            values[chain.table.index(name)] = value
    return values


def nodes(window, prefix):
    """{path below prefix: unpacked set_object / set_transform commands} of the scene tree."""
    found = {}

    def walk(node, path):
        for name, child in node.items():
            here = (*path, name)
            if here[:len(prefix)] == prefix and len(here) > len(prefix):
                found[here[len(prefix):]] = {
                    "object": None if child.object is None else umsgpack.unpackb(child.object),
                    "transform": None if child.transform is None
                    else np.array(umsgpack.unpackb(child.transform)["matrix"]).reshape(4, 4).T}
            walk(child, here)

    walk(window.tree, ())
    return found


@pytest.fixture(scope="module")
def ur5_data(ur5):
    """Pose measurements of a deviated UR5 with an offset base, in its measurement frame."""
    values = deviated(ur5.chain)
    space = ParameterSpace.build(ur5.chain, ())
    joints = random_joints(ur5.chain, 25, np.random.default_rng(5), fraction=0.7)
    return values, pose_data(space, values, joints, noise=(1e-4, 1e-4),
                             rng=np.random.default_rng(6))


def test_calibrated_robot_stands_where_the_chain_puts_its_tip(ur5):
    """The calibrated URDF's tool frame, placed in the scene, is the MDH chain's tip for the
    calibrated values (base included); the ghost is the nominal chain on the same base."""
    values = deviated(ur5.chain)
    robots = scene_robots(ur5, values, 1.0)
    assert robots.meshes and robots.note is None
    calibrated, ghost = ParametricModel(ur5.chain, values), ParametricModel(
        ur5.chain, np.where([n.startswith("base_") for n in ur5.chain.table.names], values,
                            ur5.chain.table.nominal()))
    for q in random_joints(ur5.chain, 5, np.random.default_rng(1)):
        tool = robots.calibrated.tip_in_scene(q, "calibkit_tool")
        assert np.allclose(tool.homogeneous, calibrated.fk(q).homogeneous, atol=1e-9)
        nominal_tool = robots.nominal.tip_in_scene(q, "tool0")
        assert np.allclose(nominal_tool.homogeneous, ghost.fk(q).homogeneous, atol=1e-9)
    # the deviations are large enough for the check to see a misplaced robot
    q = np.full(6, 0.3)
    assert np.linalg.norm(calibrated.fk(q).translation - ghost.fk(q).translation) > 2e-3


def mesh_texts(urdf_text):
    """The contents of the visual mesh files of a URDF of example-robot-data."""
    root = etree.fromstring(urdf_text.encode())
    base = example_robot_data.robots_directory().parent.parent
    texts = []
    for mesh in root.iterfind("link/visual/geometry/mesh"):
        path = mesh.get("filename").removeprefix("package://")
        texts.append((base / path).read_text())
    return texts


def test_scene_shows_the_calibrated_meshes_where_the_model_puts_them(ur5):
    values = deviated(ur5.chain)
    window, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values))
    assert drawn["meshes"] and not drawn["notes"]
    expected = sorted(mesh_texts(calibrated_urdf(ur5, ur5.chain, values).text))
    assert len(expected) == 7
    robots = scene_robots(ur5, values, drawn["reach_m"])
    q0 = np.zeros(6)
    for name, robot in (("calibrated", robots.calibrated), ("nominal", robots.nominal)):
        found = nodes(window, ("meshcat", name, "visuals"))
        if name == "calibrated":  # the COLLADA files, with their own materials
            meshes = [n["object"]["object"]["object"] for n in found.values()]
            assert all(m["type"] == "_meshfile_object" for m in meshes)
            assert sorted(m["data"] for m in meshes) == expected
            assert all(m["format"] == "dae" for m in meshes)
        else:  # the triangles Pinocchio loaded from them, in the ghost's translucent material
            materials = [n["object"]["object"]["materials"][0] for n in found.values()]
            assert all(m["transparent"] and m["opacity"] < 0.5 for m in materials)
            for geometry in robot.visual.geometryObjects:
                sent = found[(geometry.name,)]["object"]["object"]["geometries"][0]
                assert sent["type"] == "BufferGeometry"
                attributes = sent["data"]["attributes"]
                positions = np.frombuffer(attributes["position"]["array"].data, np.float32)
                normals = np.frombuffer(attributes["normal"]["array"].data, np.float32)
                index = np.frombuffer(sent["data"]["index"]["array"].data, np.uint32)
                loaded = geometry.geometry
                assert len(index) == 3 * loaded.num_tris and index.max() < loaded.num_vertices
                np.testing.assert_allclose(positions.reshape(-1, 3),
                                           loaded.vertices() / geometry.meshScale, atol=1e-6)
                np.testing.assert_allclose(np.linalg.norm(normals.reshape(-1, 3), axis=1), 1.0,
                                           atol=1e-6)
        root_node = nodes(window, ("meshcat",))[(name,)]["transform"]
        data = robot.model.createData()
        pin.forwardKinematics(robot.model, data, robot.configuration(q0))
        geometry_data = pin.GeometryData(robot.visual)
        pin.updateGeometryPlacements(robot.model, data, robot.visual, geometry_data)
        for k, geometry in enumerate(robot.visual.geometryObjects):
            placed = root_node @ found[(geometry.name,)]["transform"]
            expected_placement = robot.scene_T_root * geometry_data.oMg[k]
            assert np.allclose(placed, expected_placement.homogeneous, atol=1e-12)


def look_at_projection(camera, target, points):
    """Picture coordinates (x right, y up, both as tangents of the angle off the view axis)
    of ``points`` for a pinhole camera at ``camera`` looking at ``target``, z up."""
    forward = (target - camera) / np.linalg.norm(target - camera)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    relative = np.asarray(points) - camera
    depth = relative @ forward
    return np.column_stack([relative @ right / depth, relative @ up / depth]), depth


def test_camera_sees_everything_drawn_and_the_label_lies_below_it(ur5, ur5_data):
    values, measured = ur5_data
    _, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                        measurements=measured,
                                        animation_rows=tuple(range(len(measured)))))
    view, label, reach = drawn["framing"], drawn["label"], drawn["reach_m"]
    robots = scene_robots(ur5, values, reach)
    robot_points = np.vstack([robots.calibrated.frame_positions(q) for q in measured.joints])
    points = np.vstack([robot_points, measured.positions.reshape(-1, 3), label.corners()])
    projected, depth = look_at_projection(view.camera, view.center, points)
    half = np.tan(FIELD_OF_VIEW_RAD / 2)
    assert np.all(depth > 0)
    ratio = np.maximum(np.abs(projected[:, 1]) / half, np.abs(projected[:, 0]) / (MIN_ASPECT
                                                                                  * half))
    assert ratio.max() <= MARGIN
    assert ratio.max() > 0.6 * MARGIN  # as close as the field of view allows, with the pads
    # the label's top edge lies below every padded point of the robot in the picture
    top = look_at_projection(view.camera, view.center, label.corners())[0][:, 1].max()
    lowest = look_at_projection(view.camera, view.center, robot_points - [0, 0, PAD_SHARE
                                                                          * reach])[0][:, 1]
    assert top < lowest.min()


def test_label_only_with_error_vectors(ur5, ur5_data):
    values, measured = ur5_data
    bare, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values))
    assert ("label",) not in nodes(bare, ("meshcat",)) and drawn["label"] is None
    joints_only, _ = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                              joints=measured.joints))
    assert ("label",) not in nodes(joints_only, ("meshcat",))
    window, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                             measurements=measured))
    assert ("label",) in nodes(window, ("meshcat",))
    # sized to the scene: 5-7 % of the picture's height at the scene's centre
    share = drawn["label"].height / drawn["framing"].picture_height
    assert 0.05 <= share <= 0.07 + 1e-12


def tracker_files(folder, ur5, ur5_data, robot_T_tracker):
    """parameters.csv (base in the robot frame: nominal base), the data in a tracker frame,
    and its registration JSON; returns the robot-frame data."""
    values, measured = ur5_data
    robot_values = values.copy()
    for name in BASE:
        robot_values[ur5.chain.table.index(name)] = 0.0
    (folder / "parameters.csv").write_text(format_parameters(ur5.chain.table, robot_values))
    space = ParameterSpace.build(ur5.chain, ())
    in_robot = pose_data(space, robot_values, measured.joints, noise=(1e-4, 1e-4),
                         rng=np.random.default_rng(7))
    tracker_T_robot = robot_T_tracker.inverse()
    in_tracker = replace(in_robot,
                         positions=in_robot.positions @ tracker_T_robot.rotation.T
                         + tracker_T_robot.translation,
                         rotations=tracker_T_robot.rotation @ in_robot.rotations)
    (folder / "tracker.csv").write_text(format_measurements(in_tracker, ur5.chain))
    (folder / "frame.json").write_text(json.dumps(registration_document(
        Registration(robot_T_tracker, ("a",), np.zeros((1, 3))), 1.0)))
    return in_robot


@pytest.mark.parametrize("translation, expected", [
    ((3.0, 1.0, 0.4), "25 of 25 measured points lie farther than 1.5 times the robot's reach"),
    ((0.2, 0.1, 0.0), "the measured points lie"),  # all within reach, but turned about z
])
def test_points_off_the_robot_warn_and_registration_brings_them_to_it(
        tmp_path, ur5, ur5_data, capsys, translation, expected):
    frame = pin.SE3(pin.rpy.rpyToMatrix(0.1, -0.2, 2.5), np.array(translation))
    in_robot = tracker_files(tmp_path, ur5, ur5_data, frame)
    common = ["view", "--robot", "ur5", "--parameters", str(tmp_path / "parameters.csv"),
              "--measurements", str(tmp_path / "tracker.csv")]
    assert main([*common, "--html", str(tmp_path / "far.html")]) == 0
    err = capsys.readouterr().err
    assert err.count("warning:") == 1 and expected in err, err
    assert "--registration" in err and "`" not in err
    assert main([*common, "--registration", str(tmp_path / "frame.json"),
                 "--html", str(tmp_path / "near.html")]) == 0
    assert "warning" not in capsys.readouterr().err
    # the measured frames are drawn at the robot-frame data (mm in the file: 1e-6 m rounding)
    tracker = measurements_from_table(CsvTable.read(tmp_path / "tracker.csv"), ur5.chain, "mm")
    window, _ = record_scene(SceneInputs(robot=ur5, calibrated_values=ur5.chain.table.nominal(),
                                         measurements=in_robot_frame(tracker, read_registration(
                                             tmp_path / "frame.json"))))
    drawn = nodes(window, ("meshcat", "measured"))
    for i in range(len(in_robot)):
        assert np.allclose(drawn[(str(i),)]["transform"][:3, 3], in_robot.positions[i, 0],
                           atol=1e-6)


def test_registration_needs_measurements(tmp_path, capsys):
    (tmp_path / "frame.json").write_text("{}")
    assert main(["view", "--robot", "ur5", "--registration", str(tmp_path / "frame.json"),
                 "--html", str(tmp_path / "s.html")]) == 2
    assert "--registration needs --measurements" in capsys.readouterr().err


def test_joints_preview_shows_the_calibrated_tips_and_animates_them(tmp_path, ur5, capsys):
    values = deviated(ur5.chain)
    (tmp_path / "parameters.csv").write_text(format_parameters(ur5.chain.table, values))
    joints = random_joints(ur5.chain, 12, np.random.default_rng(2), fraction=0.8)
    header = ",".join(f"q{k}" for k in range(1, 7))
    (tmp_path / "joints.csv").write_text(
        header + "\n" + "\n".join(",".join(repr(float(v)) for v in row) for row in joints) + "\n")
    (tmp_path / "sel.json").write_text(json.dumps({"rows": [3, 7, 1]}))
    assert main(["view", "--robot", "ur5", "--parameters", str(tmp_path / "parameters.csv"),
                 "--joints", str(tmp_path / "joints.csv"),
                 "--selection", str(tmp_path / "sel.json"),
                 "--html", str(tmp_path / "joints.html")]) == 0
    assert "warning" not in capsys.readouterr().err
    values = read_parameters(tmp_path / "parameters.csv", ur5.chain.table)  # as the file says
    window, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                             joints=joints, animation_rows=(3, 7, 1)))
    assert (tmp_path / "joints.html").read_text() == window.html("calibkit: ur5")
    scene = nodes(window, ("meshcat",))
    assert ("errors",) not in scene and ("label",) not in scene
    tips = scene[("tips",)]["object"]["object"]["geometries"][0]["data"]["attributes"]
    positions = np.frombuffer(tips["position"]["array"].data, dtype=np.float32).reshape(-1, 3)
    expected = np.array([ParametricModel(ur5.chain, values).fk(q).translation for q in joints])
    assert np.allclose(positions, expected, atol=1e-6)
    assert drawn["animation_frames"] == 3
    # the robot is shown at the selection's first row
    calibrated = scene_robots(ur5, values, 1.0).calibrated
    data = calibrated.model.createData()
    pin.forwardKinematics(calibrated.model, data, calibrated.configuration(joints[3]))
    geometry_data = pin.GeometryData(calibrated.visual)
    pin.updateGeometryPlacements(calibrated.model, data, calibrated.visual, geometry_data)
    shown = scene[("calibrated", "visuals", "wrist_3_link_0")]["transform"]
    k = calibrated.visual.getGeometryId("wrist_3_link_0")
    assert np.allclose(shown, geometry_data.oMg[k].homogeneous, atol=1e-12)


def test_measurements_and_joints_are_exclusive(tmp_path, capsys):
    (tmp_path / "a.csv").write_text("q1\n0\n")
    assert main(["view", "--robot", "ur5", "--joints", str(tmp_path / "a.csv"),
                 "--measurements", str(tmp_path / "a.csv"), "--html",
                 str(tmp_path / "s.html")]) == 2
    assert "give one of them" in capsys.readouterr().err


@pytest.mark.parametrize("mesh_bytes, reason", [
    (b"not a mesh at all\n", ("Failed to determine STL storage representation",)),
    # the calibrated robot's URDF names the mesh by its absolute path (which coal's loader
    # fails to open), the input by its relative one (which Pinocchio does not find)
    (None, ("could not be found", "Unable to open file")),
])
def test_a_mesh_that_cannot_be_used_gives_stick_figures_and_one_warning(
        tmp_path, capsys, mesh_bytes, reason):
    (tmp_path / "r.urdf").write_text(six_axis_urdf(mesh="m.stl"))
    if mesh_bytes is not None:
        (tmp_path / "m.stl").write_bytes(mesh_bytes)
    assert main(["view", "--robot", str(tmp_path / "r.urdf"), "--base", "base_link", "--tip",
                 "tool", "--html", str(tmp_path / "s.html")]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning:")
    assert any(text in err[0] for text in reason), err[0]
    assert "r.urdf" in err[0] and "stick figure" in err[0] and "m.stl" in err[0]
    # the stick figures: cylinders, no mesh
    robot = load_robot(str(tmp_path / "r.urdf"), "base_link", "tool")
    window, drawn = record_scene(SceneInputs(robot=robot,
                                             calibrated_values=robot.chain.table.nominal()))
    assert not drawn["meshes"]
    kinds = {n["object"]["object"]["geometries"][0]["type"]
             for n in nodes(window, ("meshcat", "calibrated", "visuals")).values()}
    assert kinds <= {"CylinderGeometry", "BoxGeometry"} and "CylinderGeometry" in kinds


def test_reach_is_the_largest_tip_distance(ur5):
    """The sampled reach is within 3 % of the largest tip distance found by optimisation."""
    from scipy.optimize import minimize

    model = ParametricModel(ur5.chain)
    bounds = list(zip(ur5.chain.lower, ur5.chain.upper))
    best = 0.0
    for q in random_joints(ur5.chain, 8, np.random.default_rng(4)):
        result = minimize(lambda x: -np.linalg.norm(model.fk(x).translation), q, bounds=bounds)
        best = max(best, -result.fun)
    reach = reach_m(ur5.chain)
    assert 0.97 * best <= reach <= best + 1e-9


def test_a_robot_without_urdf_is_a_stick_figure_with_a_note(irb6600):
    robot = replace(irb6600, urdf_path=None)
    values = deviated(robot.chain)
    robots = scene_robots(robot, values, reach_m(robot.chain))
    assert not robots.meshes and "no URDF" in robots.note
    q = np.full(6, 0.2)
    tip = robots.calibrated.tip_in_scene(q, robot.chain.tip_name)
    assert np.allclose(tip.homogeneous, ParametricModel(robot.chain, values).fk(q).homogeneous,
                       atol=1e-9)


def _ur5_marker_data(ur5, count, noise_m):
    """(the true parameter vector, the three markers' offsets (m), their measurements at
    ``count`` poses with ``noise_m`` noise) of a deviated UR5."""
    from calibkit.simulation.measurements import simulate_measurements

    offsets = np.array([[0.06, 0.0, 0.02], [0.0, 0.06, 0.02], [-0.04, -0.04, 0.02]])
    space = ParameterSpace.build(ur5.chain, (1, 2, 3))
    true = space.table.nominal().copy()
    true[: space.n_chain] = deviated(ur5.chain, base=False)
    true[space.marker_start:] = offsets.ravel()
    joints = random_joints(ur5.chain, count, np.random.default_rng(4), fraction=0.7)
    data = simulate_measurements(space, true, joints, MeasurementKind.POSITION, noise_m,
                                 noise_m, np.random.default_rng(5))
    return true, offsets, data


def test_marker_data_without_their_offsets_are_drawn_with_the_guess(ur5):
    """Marker measurements with no parameters file (or one fitted on other markers): the
    scene guesses the offsets from the data as identification starts (a ValueError "0 marker
    offsets for 3 marker ids" before); data without noise (1e-9 m) give back the true
    offsets."""
    from calibkit.visual.scene import _marker_offsets

    true, offsets, data = _ur5_marker_data(ur5, 30, 1e-9)
    space = ParameterSpace.build(ur5.chain, (1, 2, 3))
    inputs = SceneInputs(robot=ur5, calibrated_values=true[: space.n_chain], measurements=data)
    np.testing.assert_allclose(_marker_offsets(inputs, ur5.chain, true[: space.n_chain]),
                               offsets, atol=1e-8)
    for given in (None, offsets[:2]):  # none, or those of a fit on two of the markers
        window, drawn = record_scene(replace(inputs, marker_offsets_m=given))
        assert drawn["poses"] == 30 and not drawn["notes"]


def test_marker_data_with_compliances_are_drawn(tmp_path, capsys):
    """A parameters file with compliances and marker data: the offsets go after the
    compliances (a broadcast ValueError before)."""
    examples = Path(__file__).resolve().parents[1] / "examples" / "ur5"
    assert main(["identify", "--robot", "ur5", "--measurements",
                 str(examples / "measurements.csv"), "--model", "complete", "--compliance",
                 "all", "--no-report", "--out", str(tmp_path / "id")]) == 0
    assert main(["view", "--robot", "ur5", "--parameters", str(tmp_path / "id" /
                                                               "parameters.csv"),
                 "--measurements", str(examples / "measurements.csv"), "--html",
                 str(tmp_path / "s.html")]) == 0
    assert (tmp_path / "s.html").stat().st_size > 10_000
    capsys.readouterr()


@pytest.mark.parametrize("urdf", [True, False], ids=["urdf", "stick-figure"])
def test_a_given_base_leaves_the_ghost_on_the_nominal_base(ur5, urdf):
    """A calibration with the base given (a known base, a registration): base_* place joint 1
    on the base link, so both robots stand on the base link, the calibrated one where its
    chain puts the tip and the ghost where the nominal chain does (the ghost was drawn shifted
    by base_* before: up to 50 mm)."""
    robot = ur5 if urdf else replace(ur5, urdf_path=None)
    values = deviated(ur5.chain, base=False)
    for name, value in BASE.items():  # a small joint-1 place, as a fit with a given base finds
        values[ur5.chain.table.index(name)] += 0.1 * value
    robots = scene_robots(robot, values, 1.0, base_identified=False)
    calibrated = ParametricModel(ur5.chain, values)
    nominal = ParametricModel(ur5.chain, ur5.chain.table.nominal())
    tool = "calibkit_tool" if urdf else ur5.chain.tip_name
    for q in random_joints(ur5.chain, 4, np.random.default_rng(2)):
        assert np.allclose(robots.calibrated.tip_in_scene(q, tool).homogeneous,
                           calibrated.fk(q).homogeneous, atol=1e-9)
        assert np.allclose(robots.nominal.tip_in_scene(q, "tool0" if urdf else tool).homogeneous,
                           nominal.fk(q).homogeneous, atol=1e-9)


def test_view_reads_a_given_base_from_parameters_json(ur5, tmp_path, monkeypatch, capsys):
    """identify with --base-known records base_frame "given" in parameters.json, and view
    draws that calibration's scene with the base given; without --base-known it is
    "identified", and a parameters.csv without its parameters.json keeps the measurement
    frame's reading (the one before 0.2.9)."""
    import calibkit.visual.scene as scene

    values = deviated(ur5.chain, base=False)
    joints = random_joints(ur5.chain, 25, np.random.default_rng(5), fraction=0.7)
    data = pose_data(ParameterSpace.build(ur5.chain, ()), values, joints, noise=(1e-4, 1e-4),
                     rng=np.random.default_rng(6))
    measured = tmp_path / "m.csv"
    measured.write_text(format_measurements(data, ur5.chain))
    seen = []
    original = scene.record_scene
    monkeypatch.setattr(scene, "record_scene",
                        lambda inputs: seen.append(inputs) or original(inputs))
    for flags, recorded in ((["--base-known"], "given"), ([], "identified")):
        out = tmp_path / recorded
        assert main(["identify", "--robot", "ur5", "--measurements", str(measured), *flags,
                     "--model", "complete", "--out", str(out)]) == 0
        assert json.loads((out / "parameters.json").read_text())["base_frame"] == recorded
        capsys.readouterr()
        assert main(["view", "--robot", "ur5", "--parameters", str(out / "parameters.csv"),
                     "--html", str(tmp_path / "scene.html")]) == 0
        assert seen[-1].base_identified is (recorded == "identified")
        assert "no parameters.json beside it" not in capsys.readouterr().err
    (tmp_path / "given" / "parameters.json").unlink()
    assert main(["view", "--robot", "ur5", "--parameters",
                 str(tmp_path / "given" / "parameters.csv"),
                 "--html", str(tmp_path / "scene.html")]) == 0
    assert seen[-1].base_identified is True
    # ... and says it does not know the frame (the fit had the base known: it is wrong)
    err = capsys.readouterr().err
    assert f"{tmp_path / 'given' / 'parameters.csv'}: no parameters.json beside it, so " \
        "calibkit does not know whether its base_* rows" in err
    assert "the scene draws the first; keep parameters.json beside parameters.csv" in err


def test_a_scene_of_very_many_poses_says_it_is_large(ur5, monkeypatch):
    """200,000 measured poses wrote a 780 MB scene in 44 s without a word: past MANY_POSES
    the scene notes its size (checked here with the limit lowered)."""
    import calibkit.visual.scene as scene

    values = deviated(ur5.chain)
    joints = random_joints(ur5.chain, 12, np.random.default_rng(7), fraction=0.7)
    measured = pose_data(ParameterSpace.build(ur5.chain, ()), values, joints,
                         noise=(1e-4, 1e-4), rng=np.random.default_rng(8))
    monkeypatch.setattr(scene, "MANY_POSES", 10)
    _, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                        measurements=measured))
    assert any(note.startswith("12 poses drawn") and "MB of HTML" in note
               for note in drawn["notes"]), drawn["notes"]
    monkeypatch.setattr(scene, "MANY_POSES", 12)
    _, drawn = record_scene(SceneInputs(robot=ur5, calibrated_values=values,
                                        measurements=measured))
    assert not any("poses drawn" in note for note in drawn["notes"])


def test_the_scene_draws_the_points_seen_and_their_errors_only(ur5):
    """view of marker data with markers not seen: the measured points drawn are the seen
    ones (no NaN point, which the browser would not draw, nor a zero one), each with its
    error segment."""
    from calibkit.measurements import MeasurementSet

    true, offsets, data = _ur5_marker_data(ur5, 10, 1e-4)
    seen = np.ones((10, 3), dtype=bool)
    seen[::3, 1] = False
    data = MeasurementSet(**{**vars(data), "seen": seen})
    n_chain = len(ur5.chain.table)
    window, _ = record_scene(SceneInputs(robot=ur5, calibrated_values=true[:n_chain],
                                         measurements=data, marker_offsets_m=offsets))
    found = nodes(window, ("meshcat",))

    def points(name):
        array = found[(name,)]["object"]["object"]["geometries"][0]["data"]["attributes"][
            "position"]["array"]
        return np.frombuffer(array.data, dtype=np.float32).reshape(-1, 3)

    np.testing.assert_allclose(points("measured"), data.positions[seen], rtol=1e-6)
    assert len(points("predicted")) == 26
    errors = points("errors")
    assert len(errors) == 2 * 26 and np.all(np.isfinite(errors))
