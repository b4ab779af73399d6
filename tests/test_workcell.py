"""Work-cell constraints on candidates: floor, self-collision, beam blocked by the robot.

The IRB 6600's collision shapes are known (calibkit's URDF writer: the base box, and link
cylinders of radius 0.12 m between consecutive modified-DH frame origins, shortened by the
radius at both ends). The tests rebuild those shapes from an independent Table 3.2 product
(tests/independent_irb6600.py) and decide with segment-to-segment distances (scipy) the
configurations whose answer is certain either way; calibkit (Pinocchio/coal) must agree."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
import scipy.optimize

from calibkit.cli import main
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.selection.workcell import RobotGeometry
from tests.independent_irb6600 import frame_origins

RADIUS = 0.12  # m, link cylinders of the built-in IRB 6600 URDF
BOX_CENTRE, BOX_SPHERE = np.array([0.0, 0.0, 0.18]), np.sqrt(0.36**2 + 0.36**2 + 0.18**2)
MARGIN = 0.01


def axes(origins) -> list[tuple[np.ndarray, np.ndarray]]:
    """The collision cylinders' axis segments: frames k -> k+1, shortened by the radius."""
    out = []
    for start, end in zip(origins[:-1], origins[1:]):
        length = np.linalg.norm(end - start)
        if length > 2 * RADIUS:
            unit = (end - start) / length
            out.append((start + RADIUS * unit, end - RADIUS * unit))
        else:
            out.append(None)
    return out


def closest(p0, p1, q0, q1) -> tuple[float, float, float]:
    """(distance, s, t) between the segments p(s), q(t), s and t in [0, 1]: scipy on the
    squared distance, a convex quadratic in (s, t), so one start finds the minimum."""
    u, v, w = p1 - p0, q1 - q0, p0 - q0

    def squared(x):
        r = w + x[0] * u - x[1] * v
        return float(r @ r), np.array([2 * r @ u, -2 * r @ v])
    best = scipy.optimize.minimize(squared, [0.5, 0.5], jac=True, bounds=[(0, 1), (0, 1)],
                                   method="L-BFGS-B", options={"ftol": 1e-15, "gtol": 1e-12})
    return float(np.sqrt(max(best.fun, 0.0))), float(best.x[0]), float(best.x[1])


def interior(x, segment_length) -> bool:
    return MARGIN / segment_length < x < 1 - MARGIN / segment_length


def point_segment_distance(point, a, b) -> float:
    t = np.clip(np.dot(point - a, b - a) / np.dot(b - a, b - a), 0.0, 1.0)
    return float(np.linalg.norm(a + t * (b - a) - point))


@pytest.fixture(scope="module")
def irb_geometry(irb6600):
    return RobotGeometry(irb6600)


def test_checked_pairs_are_the_non_neighbouring_shapes(irb_geometry):
    """Base box and column against upper arm and forearm, shoulder piece against forearm."""
    assert sorted(irb_geometry.checked_pairs) == [
        ("base_link_0", "link2_0"), ("base_link_0", "link3_0"), ("base_link_1", "link2_0"),
        ("base_link_1", "link3_0"), ("link1_0", "link3_0")]


def test_beam_blocked_agrees_with_independent_geometry(irb_geometry):
    rng = np.random.default_rng(50)
    beam = 0.01
    lower, upper = irb_geometry.chain.lower, irb_geometry.chain.upper
    decided = {True: 0, False: 0}
    sensors = (np.array([3.5, 0.0, 1.5]), np.array([1.5, 0.0, 0.3]), np.array([-3.5, 0.5, 1.2]))
    for sensor in sensors:
        for _ in range(150):
            q = rng.uniform(lower, upper)
            origins = frame_origins(q)
            tip = origins[-1]
            blocked, free = False, True
            for segment in axes(origins):
                if segment is None:
                    continue
                d, s, t = closest(sensor, tip, *segment)
                length = np.linalg.norm(segment[1] - segment[0])
                if d < RADIUS + beam - MARGIN and interior(t, length) and 0 < s < 1:
                    blocked = True
                if d < RADIUS + beam + MARGIN:
                    free = False
            if point_segment_distance(BOX_CENTRE, sensor, tip) < BOX_SPHERE + beam + MARGIN:
                free = False
            if blocked or free:
                assert irb_geometry.beam_blocked(q, sensor, beam) == blocked, q
                decided[blocked] += 1
    assert decided[True] >= 20 and decided[False] >= 100, decided


def test_self_collision_agrees_with_independent_geometry(irb_geometry):
    """A grid over q2, q3 on the whole circle (the joint limits keep the real arm out of
    the base; the geometry check itself takes any configuration), q5 straight and bent."""
    checked = [(0, 2), (0, 3), (1, 3)]  # cylinder pairs by link index (see the first test)
    decided = {True: 0, False: 0}
    for q2 in np.deg2rad(np.linspace(-180, 165, 24)):
        for q3 in np.deg2rad(np.linspace(-180, 165, 24)):
            for q5 in (0.0, np.deg2rad(100)):
                q = np.array([0.3, q2, q3, 0.4, q5, 0.0])
                segments = axes(frame_origins(q))
                colliding, free = False, True
                for i, j in checked:
                    if segments[i] is None or segments[j] is None:
                        continue
                    d, s, t = closest(*segments[i], *segments[j])
                    li = np.linalg.norm(segments[i][1] - segments[i][0])
                    lj = np.linalg.norm(segments[j][1] - segments[j][0])
                    if d < 2 * RADIUS - MARGIN and interior(s, li) and interior(t, lj):
                        colliding = True
                    if d < 2 * RADIUS + MARGIN:
                        free = False
                for j in (2, 3):
                    if point_segment_distance(BOX_CENTRE, *segments[j]) < \
                            BOX_SPHERE + RADIUS + MARGIN:
                        free = False
                if colliding or free:
                    assert irb_geometry.self_colliding(q) == colliding, np.rad2deg(q)
                    decided[colliding] += 1
    assert decided[True] >= 100 and decided[False] >= 300, decided


def read_rows(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def joints_of(rows, n=6):
    return np.array([[float(r[f"q{k}"]) for k in range(1, n + 1)] for r in rows])


def test_candidates_keep_above_the_floor(tmp_path, capsys):
    free, floored = tmp_path / "free.csv", tmp_path / "floor.csv"
    assert main(["candidates", "--count", "300", "--out", str(free)]) == 0
    assert main(["candidates", "--count", "300", "--floor", "300", "--out", str(floored)]) == 0
    lowest = [frame_origins(q)[1:, 2].min() for q in joints_of(read_rows(floored))]
    assert min(lowest) >= 0.3
    assert min(frame_origins(q)[1:, 2].min() for q in joints_of(read_rows(free))) < 0.3
    assert json.loads((tmp_path / "floor.json").read_text())["floor_mm"] == 300


def test_candidates_without_collisions_or_blocked_beams(tmp_path, capsys, irb6600):
    """UR5 (its own collision meshes) and the IRB 6600: no accepted pose collides or blocks
    the beam, while the same draws without the checks contain such poses."""
    for robot, sensor in (("ur5", "1500,0,500"), ("irb6600", "1500,0,300")):
        plain, checked = tmp_path / f"{robot}_plain.csv", tmp_path / f"{robot}.csv"
        common = ["candidates", "--robot", robot, "--count", "80", "--sensor", sensor,
                  "--max-incline", "60"]
        assert main([*common, "--out", str(plain)]) == 0
        assert main([*common, "--self-collision", "--beam-radius", "10",
                     "--out", str(checked)]) == 0
        from calibkit.robots.registry import load_robot
        geometry = RobotGeometry(load_robot(robot))
        location = np.array([float(v) for v in sensor.split(",")]) / 1000

        def bad(q, geometry=geometry, location=location):
            return geometry.self_colliding(q) or geometry.beam_blocked(q, location, 0.01)
        n = geometry.chain.n_joints
        assert not any(bad(q) for q in joints_of(read_rows(checked), n))
        assert any(bad(q) for q in joints_of(read_rows(plain), n))


def test_urdf_without_collision_geometry_is_a_clear_error(tmp_path, capsys, irb6600):
    urdf = tmp_path / "no_collision.urdf"
    urdf.write_text(chain_to_urdf(irb6600.chain))
    out = tmp_path / "c.csv"
    status = main(["candidates", "--robot", str(urdf), "--base", "base_link", "--tip", "L",
                   "--count", "10", "--self-collision", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "no <collision> geometry" in err and err.count("\n") == 1
    assert not out.exists()
    missing_mesh = tmp_path / "missing_mesh.urdf"
    missing_mesh.write_text(chain_to_urdf(irb6600.chain).replace(
        '<link name="link3">', '<link name="link3"><collision><geometry><mesh '
        'filename="package://nowhere/forearm.stl"/></geometry></collision>'))
    status = main(["candidates", "--robot", str(missing_mesh), "--base", "base_link", "--tip",
                   "L", "--count", "10", "--beam-radius", "10", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "forearm.stl could not be found" in err and err.count("\n") == 1
    corrupt_mesh = tmp_path / "corrupt_mesh.urdf"  # coal's message, without its source lines
    corrupt_mesh.write_text(chain_to_urdf(irb6600.chain).replace(
        '<link name="link3">', '<link name="link3"><collision><geometry><mesh '
        'filename="corrupt.stl"/></geometry></collision>'))
    (tmp_path / "corrupt.stl").write_bytes(b"not a mesh at all\n")
    status = main(["candidates", "--robot", str(corrupt_mesh), "--base", "base_link", "--tip",
                   "L", "--count", "10", "--self-collision", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1 and "corrupt.stl" in err
    assert "Failed to determine STL storage representation" in err and "From file" not in err
    status = main(["candidates", "--count", "10", "--beam-radius", "-1", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and "'--beam-radius': expected a finite number > 0" in err
    assert err.count("\n") == 1 and not out.exists()
    for command in (["candidates", "--count", "10", "--out", str(out)],
                    ["simulate", "--random-sets", "0", "--out", str(tmp_path / "sim")]):
        status = main([*command, "--floor", "nan"])
        err = capsys.readouterr().err
        assert status == 2 and "'--floor': expected a finite number" in err
    assert not out.exists() and not (tmp_path / "sim").exists()


def test_infeasible_work_cell_is_reported(tmp_path, capsys):
    """A sensor inside the robot's base: every beam is blocked; the search gives up after a
    bounded number of checks, says why, and writes nothing."""
    out = tmp_path / "c.csv"
    status = main(["candidates", "--count", "1", "--sensor", "0,0,500", "--max-incline", "90",
                   "--beam-radius", "10", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 3 and "pass the work-cell checks (beam) out of 10100" in err, err
    assert "the beam's capsule reaches the tip frame's origin" in err and "--beam-radius" in err
    assert not out.exists()
    status = main(["candidates", "--count", "1", "--sensor", "0,0,500", "--max-incline", "90",
                   "--floor", "5000", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 3 and "pass the work-cell checks (floor) out of" in err, err
    assert "capsule" not in err and not out.exists()


def test_view_draws_blocked_beams(tmp_path, capsys, irb6600):
    """view --beam-radius counts the blocked beams as the geometry check does, pose by pose."""
    candidates, poses = tmp_path / "c.csv", tmp_path / "poses.csv"
    assert main(["candidates", "--count", "60", "--sensor", "1500,0,300", "--max-incline", "60",
                 "--out", str(candidates)]) == 0
    assert main(["fk", "--joints", str(candidates), "--out", str(poses)]) == 0
    capsys.readouterr()
    assert main(["view", "--measurements", str(poses), "--sensor", "1500,0,300",
                 "--beam-radius", "10", "--html", str(tmp_path / "scene.html")]) == 0
    printed = capsys.readouterr().out
    geometry = RobotGeometry(irb6600)
    expected = sum(geometry.beam_blocked(q, np.array([1.5, 0.0, 0.3]), 0.01)
                   for q in joints_of(read_rows(candidates)))
    assert 0 < expected < 60 and f"beams: {expected} of 60 blocked" in printed
    status = main(["view", "--measurements", str(poses), "--beam-radius", "10",
                   "--html", str(tmp_path / "other.html")])
    assert status == 2 and "--beam-radius needs --sensor" in capsys.readouterr().err


def test_self_collision_of_a_chain_through_a_joint_named_like_a_link():
    """The SO-100 to its jaw (its joint 'gripper' has the name of a link, and Pinocchio reads
    it renamed; an IndexError before): the checked pairs collide where Pinocchio's own
    collision check of the URDF as it is says they do, at 300 random configurations."""
    import pinocchio as pin

    from calibkit.robots import example_robot_data
    from calibkit.robots.registry import load_robot

    path = example_robot_data.robots_directory() / "so_arm_description" / "urdf" / "so100.urdf"
    robot = load_robot(str(path), "base", "jaw")
    geometry = RobotGeometry(robot)
    model = pin.buildModelFromUrdf(str(path))
    shapes = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.COLLISION,
                                   package_dirs=[str(path.parent)]
                                   + example_robot_data.package_directories())
    names = [shape.name for shape in shapes.geometryObjects]
    for first, second in geometry.checked_pairs:
        shapes.addCollisionPair(pin.CollisionPair(names.index(first), names.index(second)))
    data, shape_data = model.createData(), pin.GeometryData(shapes)
    joints = [model.getJointId(name) for name in robot.chain.joint_names]
    rng = np.random.default_rng(1)
    decided = {True: 0, False: 0}
    for q in rng.uniform(robot.chain.lower, robot.chain.upper, (300, robot.chain.n_joints)):
        full = pin.neutral(model)
        full[[model.idx_qs[j] for j in joints]] = q
        colliding = pin.computeCollisions(model, data, shapes, shape_data, full, False)
        assert geometry.self_colliding(q) == colliding, q
        decided[colliding] += 1
    assert decided[True] >= 10 and decided[False] >= 100, decided


def test_no_checked_pair_is_of_one_body_or_neighbouring_bodies():
    """The pairs left out of the self-collision check are those of one body or of a parent
    and its child (and those touching in nearly every configuration): on an ANYmal C leg
    (315 pairs) every such pair is out, as Pinocchio's own model says, and random leg poses
    pass the check (removing pairs from Pinocchio's live list of them shifted the list, and
    parent-child pairs stayed: no pose passed)."""
    from calibkit.robots import example_robot_data
    from calibkit.robots.registry import load_robot

    path = example_robot_data.robots_directory() / "anymal_c_simple_description" / "urdf" / \
        "anymal.urdf"
    robot = load_robot(str(path), "base", "LF_FOOT")
    geometry = RobotGeometry(robot)
    body_of = {shape.name: shape.parentJoint for shape in geometry.geometry.geometryObjects}
    parents = geometry.model.parents
    assert len(geometry.checked_pairs) > 100
    for first, second in geometry.checked_pairs:
        a, b = body_of[first], body_of[second]
        assert a != b and parents[a] != b and parents[b] != a, (first, second)
    rng = np.random.default_rng(4)
    poses = rng.uniform(robot.chain.lower, robot.chain.upper, (50, robot.chain.n_joints))
    assert sum(not geometry.self_colliding(q) for q in poses) >= 10


def test_a_path_that_cannot_be_chained_is_a_numerical_outcome(tmp_path, capsys):
    """Too few poses chained with line of sight is what the search found, as too few pass
    the checks (exit 3 both; the chaining said exit 2, a user mistake)."""
    out = tmp_path / "c.csv"
    status = main(["candidates", "--robot", "ur5", "--count", "60", "--beam-radius", "20",
                   "--path", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 3 and "poses could be chained with line of sight and the work-cell " \
        "checks (asked 60)" in err and err.count("\n") == 1, err
    assert not out.exists()
