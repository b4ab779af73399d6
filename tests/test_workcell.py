"""Work-cell constraints on candidates: floor, self-collision, beam blocked by the robot.

The IRB 6600's collision shapes are known (calibkit's URDF writer: the base box, and link
cylinders of radius 0.12 m between consecutive modified-DH frame origins, shortened by the
radius at both ends). The tests rebuild those shapes from an independent Table 3.2 product
(tests/independent_irb6600.py) and decide with segment-to-segment distances (closed forms, and
convex minimisations on a grid) the configurations whose answer is certain either way;
calibkit (Pinocchio/coal) must agree."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.errors import CalibkitWarning
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.selection.workcell import RobotGeometry
from tests.independent_irb6600 import frame_origins, frames

RADIUS = 0.12  # m, link cylinders of the built-in IRB 6600 URDF
HOUSING_RADIUS, HOUSING_HALF = 0.132, 0.1452  # joint housings (drums) on the joint axes
FOREARM_GAP, FLANGE_RADIUS = 0.30, 0.10  # the forearm ends 0.3 m before the wrist centre
BOX_CENTRE, BOX_HALF = np.array([0.0, 0.0, 0.18]), np.array([0.36, 0.36, 0.18])
MARGIN = 0.01


def envelope(q) -> dict[str, tuple[int, np.ndarray, np.ndarray, float]]:
    """The collision cylinders of the built-in URDF as {calibkit's shape name: (link index,
    axis start, axis end, radius)} in the base frame, from the stated dimensions
    (scripts/generate_irb6600_urdf.py's comment) and the independent Table 3.2 frames:
    base column; per link 1-3 its housing and its cylinder shortened at the joints (the
    forearm 0.3 m before the wrist centre); link4 the wrist fork on axis 4; link5 the axis-5
    housing and the tilt housing to the flange; link6 the flange and tool to L."""
    f = frames(q)
    o = [m[:3, 3] for m in f]
    z = [m[:3, 2] for m in f]

    def housing(k):
        return (k, o[k] - HOUSING_HALF * z[k], o[k] + HOUSING_HALF * z[k], HOUSING_RADIUS)

    def link(k, near, far):
        unit = (o[k + 1] - o[k]) / np.linalg.norm(o[k + 1] - o[k])
        return (k, o[k] + near * unit, o[k + 1] - far * unit, RADIUS)
    return {
        "base_link_1": (0, np.array([0, 0, 0.12]), np.array([0, 0, 0.66]), RADIUS),
        "link1_0": housing(1), "link1_1": link(1, RADIUS, RADIUS),
        "link2_0": housing(2), "link2_1": link(2, RADIUS, RADIUS),
        "link3_0": housing(3), "link3_1": link(3, RADIUS, FOREARM_GAP),
        "link4_0": (4, o[4] - FOREARM_GAP * z[4], o[4], RADIUS),
        "link5_0": housing(5), "link5_1": (5, o[5], o[6], RADIUS),
        "link6_0": (6, o[6], o[7], FLANGE_RADIUS),
    }


def closest(p0, p1, q0, q1) -> tuple[float, float, float]:
    """(distance, s, t) between the segments p(s), q(t), s and t in [0, 1]: the squared
    distance is a convex quadratic in (s, t), so its minimum over the square is its
    stationary point if that lies inside, else the least of the four edges' minima, each the
    clamped minimum of a quadratic in one variable (exact; scipy's L-BFGS-B here had stopped
    on an edge up to 0.3 m short of it in one case of 300 random pairs)."""
    u, v, w = p1 - p0, q1 - q0, p0 - q0
    uu, vv, uv, wu, wv = u @ u, v @ v, u @ v, w @ u, w @ v
    candidates = []
    det = uu * vv - uv * uv
    if det > 1e-12 * uu * vv:  # not parallel: the stationary point
        s, t = (uv * wv - vv * wu) / det, (uu * wv - uv * wu) / det
        if 0.0 <= s <= 1.0 and 0.0 <= t <= 1.0:
            candidates.append((s, t))
    candidates += [(s, min(max((wv + s * uv) / vv, 0.0), 1.0)) for s in (0.0, 1.0)]
    candidates += [(min(max((t * uv - wu) / uu, 0.0), 1.0), t) for t in (0.0, 1.0)]
    distance, s, t = min((float(np.linalg.norm(w + s * u - t * v)), s, t)
                         for s, t in candidates)
    return distance, float(s), float(t)


def segments_apart(p0, p1, q0, q1) -> float:
    """A lower bound (m) of the distance between two segments: their midpoints' distance
    less their half lengths (each segment lies in the ball about its midpoint), which
    spares the exact minimisations of the pairs far apart."""
    return float(np.linalg.norm((p0 + p1 - q0 - q1) / 2) - np.linalg.norm(p1 - p0) / 2
                 - np.linalg.norm(q1 - q0) / 2)


def box_apart(a, b) -> float:
    """A lower bound (m) of the segment a-b's distance to the base box: its midpoint's
    (closed form) less its half length."""
    middle = (a + b) / 2
    return float(np.linalg.norm(np.maximum(np.abs(middle - BOX_CENTRE) - BOX_HALF, 0.0))
                 - np.linalg.norm(b - a) / 2)


def interior(x, segment_length) -> bool:
    return MARGIN / segment_length < x < 1 - MARGIN / segment_length


def convex_minimum(f) -> float:
    """The minimum over [0, 1] of a convex ``f`` of an array of t: 65 values, then the
    interval about the least of them (which holds a minimiser, by convexity), to 1e-10 (as
    scipy's bounded Brent search had it, one Python call per value)."""
    low, high, best = 0.0, 1.0, np.inf
    while high - low > 1e-10:
        t = np.linspace(low, high, 65)
        values = f(t)
        k = int(np.argmin(values))
        best = min(best, float(values[k]))
        low, high = max(t[k] - (high - low) / 64, 0.0), min(t[k] + (high - low) / 64, 1.0)
    return best


def box_distance(a, b) -> float:
    """Distance (m) from the segment a-b to the base box (0 where it enters it): the
    point-to-box distance is convex along the segment."""
    return convex_minimum(lambda t: np.linalg.norm(np.maximum(
        np.abs(a + t[:, None] * (b - a) - BOX_CENTRE) - BOX_HALF, 0.0), axis=1))


def cylinder_distance(a, b, c0, c1, radius) -> float:
    """Distance (m) from the segment a-b to the solid flat-ended cylinder of ``radius`` on
    c0-c1: the point-to-cylinder distance (closed form) is convex along the segment."""
    axis = c1 - c0
    length = float(np.linalg.norm(axis))
    unit = axis / length

    def at(t):
        w = a + t[:, None] * (b - a) - c0
        x = w @ unit
        rho = np.linalg.norm(w - x[:, None] * unit, axis=1)
        return np.hypot(np.maximum(rho - radius, 0.0), np.maximum(np.maximum(-x, x - length),
                                                                  0.0))
    return convex_minimum(at)


def enters_box(a, b, shrink) -> bool:
    """Whether the segment a-b passes through the base box shrunk by ``shrink`` (slabs)."""
    low, high = BOX_CENTRE - BOX_HALF + shrink, BOX_CENTRE + BOX_HALF - shrink
    t0, t1, d = 0.0, 1.0, b - a
    for k in range(3):
        if abs(d[k]) < 1e-15:
            if not low[k] <= a[k] <= high[k]:
                return False
            continue
        lo, hi = sorted(((low[k] - a[k]) / d[k], (high[k] - a[k]) / d[k]))
        t0, t1 = max(t0, lo), min(t1, hi)
    return t0 <= t1


@pytest.fixture(scope="module")
def irb_geometry(irb6600):
    return RobotGeometry(irb6600)


def checked_by_link_index(names) -> list[tuple[str, str]]:
    """The pairs of shapes on links two or more joints apart (not neighbours), the box too."""
    index = {name: link for name, (link, *_rest) in envelope(np.zeros(6)).items()}
    index["base_link_0"] = 0
    return sorted((a, b) for a in index for b in index if a < b
                  and abs(index[a] - index[b]) >= 2)


def test_checked_pairs_are_the_non_neighbouring_shapes(irb_geometry):
    """Every shape against every shape two or more links away: 43 pairs, the wrist (links
    4-6) in 21 of them (none before 0.2.24: its links had no collision geometry)."""
    expected = checked_by_link_index(None)
    assert len(expected) == 43
    assert sorted(irb_geometry.checked_pairs) == expected
    assert irb_geometry.bare_links == []


def test_beam_blocked_agrees_with_independent_geometry(irb_geometry):
    rng = np.random.default_rng(50)
    beam = 0.01
    lower, upper = irb_geometry.chain.lower, irb_geometry.chain.upper
    decided = {True: 0, False: 0}
    sensors = (np.array([3.5, 0.0, 1.5]), np.array([1.5, 0.0, 0.3]), np.array([-3.5, 0.5, 1.2]))
    for sensor in sensors:
        for _ in range(150):
            q = rng.uniform(lower, upper)
            tip = frame_origins(q)[-1]
            blocked, free = enters_box(sensor, tip, MARGIN), True
            for link, a, b, radius in envelope(q).values():
                if link == 6:  # carried by the last joint, with the target
                    continue
                d, s, t = closest(sensor, tip, a, b)
                if d < radius + beam - MARGIN and interior(t, np.linalg.norm(b - a)) \
                        and 0 < s < 1:
                    blocked = True
                if cylinder_distance(sensor, tip, a, b, radius) < beam + MARGIN:
                    free = False
            if box_distance(sensor, tip) < beam + MARGIN:
                free = False
            if blocked or free:
                assert irb_geometry.beam_blocked(q, sensor, beam) == blocked, q
                decided[blocked] += 1
    assert decided[True] >= 20 and decided[False] >= 100, decided


def test_self_collision_agrees_with_independent_geometry(irb_geometry):
    """A grid over q2, q3 on the whole circle (the joint limits keep the real arm out of
    the base; the geometry check itself takes any configuration), q5 straight and bent,
    q4 and q6 at random; the wrist's shapes (links 4-6) decide some collisions."""
    rng = np.random.default_rng(3)
    pairs = [p for p in checked_by_link_index(None) if p[0] != "base_link_0"]
    decided = {True: 0, False: 0}
    wrist = 0
    for q2 in np.deg2rad(np.linspace(-180, 165, 24)):
        for q3 in np.deg2rad(np.linspace(-180, 165, 24)):
            for q5 in (0.0, np.deg2rad(100)):
                q = np.array([0.3, q2, q3, rng.uniform(-3, 3), q5, rng.uniform(-3, 3)])
                shapes = envelope(q)
                colliding, free, by_wrist = False, True, False
                for first, second in pairs:
                    (i, a0, a1, ra), (j, b0, b1, rb) = shapes[first], shapes[second]
                    if segments_apart(a0, a1, b0, b1) >= ra + rb + MARGIN:
                        continue  # neither in contact nor near it (both tests below)
                    d, s, t = closest(a0, a1, b0, b1)
                    if d < ra + rb - MARGIN and interior(s, np.linalg.norm(a1 - a0)) \
                            and interior(t, np.linalg.norm(b1 - b0)):
                        colliding, by_wrist = True, by_wrist or max(i, j) >= 4
                    if cylinder_distance(a0, a1, b0, b1, rb) < ra + MARGIN:  # a bound
                        free = False
                for i, a, b, radius in shapes.values():
                    if i >= 2 and box_apart(a, b) < radius + MARGIN:
                        if enters_box(a, b, MARGIN):
                            colliding, by_wrist = True, by_wrist or i >= 4
                        if box_distance(a, b) < radius + MARGIN:
                            free = False
                if colliding or free:
                    assert irb_geometry.self_colliding(q) == colliding, np.rad2deg(q)
                    decided[colliding] += 1
                    wrist += by_wrist
    assert decided[True] >= 100 and decided[False] >= 100 and wrist >= 20, (decided, wrist)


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
    """A beam as wide as the arm's reach (3 m): every beam meets the base; the search gives
    up after a bounded number of checks, says why, and writes nothing."""
    out = tmp_path / "c.csv"
    status = main(["candidates", "--count", "1", "--max-incline", "90",
                   "--beam-radius", "3000", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 3 and "pass the work-cell checks (beam) out of 10100" in err, err
    assert "the beam's capsule reaches the tip frame's origin" in err and "--beam-radius" in err
    assert not out.exists()
    status = main(["candidates", "--count", "1", "--sensor", "0,0,6000", "--max-incline", "90",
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
    with pytest.warns(CalibkitWarning, match=r"so100\.urdf: gripper, jaw have no <collision>"):
        geometry = RobotGeometry(robot)  # its gripper and jaw links have none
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
