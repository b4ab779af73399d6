"""The built-in IRB 6600's collision envelope reaches the wrist and tool (review r224 H1),
links without collision geometry are warned of, a sensor below the floor or inside the base
is refused (M1, M2), the path message names the poses asked for (L2), --max-range (L4).
Independent numbers: the Table 3.2 product of tests/independent_irb6600.py and the base box
(+-0.36, +-0.36, 0..0.36 m) in closed form."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.errors import CalibkitWarning
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots.registry import load_robot
from calibkit.selection.workcell import RobotGeometry, WorkcellConstraint, WorkcellFilter
from tests.independent_irb6600 import LIMITS_DEG, frame_origins, frame_origins_batch

BOX_CENTRE, BOX_HALF = np.array([0.0, 0.0, 0.18]), np.array([0.36, 0.36, 0.18])
# review r224 H1: the tool tip 94 mm inside the base box, facing the default sensor
TIP_IN_BASE_Q = np.array([2.741, 1.417, 1.07, 2.778, -1.069, -4.102])


def depth_in_box(point) -> float:
    """How far (m) ``point`` lies inside the base box (negative: outside)."""
    return float(np.min(BOX_HALF - np.abs(np.asarray(point) - BOX_CENTRE)))


@pytest.fixture(scope="module")
def geometry(irb6600):
    return RobotGeometry(irb6600)


def test_the_reviewers_tip_inside_the_base_is_self_colliding(geometry, irb6600):
    tip = frame_origins(TIP_IN_BASE_Q)[-1]
    assert depth_in_box(tip) > 0.09  # 94 mm inside, by the independent product
    assert geometry.self_colliding(TIP_IN_BASE_Q)
    cell = WorkcellFilter(irb6600, WorkcellConstraint(self_collision=True), None)
    assert not cell.accepts(TIP_IN_BASE_Q)


def test_a_tip_or_wrist_centre_inside_the_base_always_self_collides(geometry):
    """Monte Carlo over the joint limits: every configuration whose tip L (on the tool's
    shape) or wrist centre (on the axis-5 housing's) lies 1 mm or more inside the base box
    self-collides; 20000 draws hold about 60 such (at least 15 asked for)."""
    rng = np.random.default_rng(11)
    lower, upper = np.deg2rad(LIMITS_DEG[:, 0]), np.deg2rad(LIMITS_DEG[:, 1])
    joints = rng.uniform(lower, upper, (20000, 6))
    origins = frame_origins_batch(joints)
    for k in (0, 1, 2):  # the batch is the one-by-one product
        np.testing.assert_allclose(origins[k], frame_origins(joints[k]), atol=1e-12)
    depth = (BOX_HALF - np.abs(origins[:, [-1, 5]] - BOX_CENTRE)).min(axis=2)  # m, inside
    inside = np.flatnonzero(depth.max(axis=1) >= 0.001)
    for q in joints[inside]:
        assert geometry.self_colliding(q), np.rad2deg(q)
    assert len(inside) >= 15, len(inside)


def test_the_wrist_range_alone_is_free(geometry):
    """q5 over its +-120 deg with the arm stretched: the flange clears the wrist fork (on the
    robot the wrist's own range is free), so the envelope is not absurdly large."""
    for q5 in np.deg2rad(np.linspace(-120, 120, 97)):
        for q4, q6 in ((0.0, 0.0), (1.0, 2.0), (-2.5, -1.0)):
            assert not geometry.self_colliding(np.array([0.0, 0.0, 0.0, q4, q5, q6]))


def write_bare_wrist_urdf(path, irb6600) -> None:
    """The 0.2.23 built-in URDF: automatic shapes only, none on links 4-6."""
    path.write_text(chain_to_urdf(irb6600.chain, link_radius_m=0.12, collision=True))


def test_links_without_collision_geometry_are_warned_of(tmp_path, capsys, irb6600):
    urdf = tmp_path / "bare.urdf"
    write_bare_wrist_urdf(urdf, irb6600)
    with pytest.warns(CalibkitWarning, match="link4, link5, link6 have no <collision>"):
        bare = RobotGeometry(load_robot(str(urdf), "base_link", "L"))
    assert bare.bare_links == ["link4", "link5", "link6"]
    assert not bare.self_colliding(TIP_IN_BASE_Q)  # what the warning is about
    out = tmp_path / "c.csv"
    assert main(["candidates", "--robot", str(urdf), "--base", "base_link", "--tip", "L",
                 "--count", "3", "--self-collision", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("link4, link5, link6 have no <collision> geometry") == 1, err
    noted = json.loads((tmp_path / "c.json").read_text())["warnings"]
    assert len(noted) == 1 and "link4, link5, link6" in noted[0]
    assert main(["candidates", "--count", "3", "--self-collision", "--out", str(out)]) == 0
    assert "no <collision>" not in capsys.readouterr().err
    assert json.loads((tmp_path / "c.json").read_text())["warnings"] == []


def test_a_sensor_below_the_floor_is_refused(tmp_path, capsys):
    out = tmp_path / "c.csv"
    status = main(["candidates", "--count", "5", "--sensor=0,0,-3000", "--floor", "0",
                   "--beam-radius", "10", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert "--sensor" in err and "z = -3000 mm is below the floor (--floor) at z = 0 mm" in err
    assert not out.exists()


def test_a_sensor_inside_the_base_is_refused(tmp_path, capsys):
    """(300, 0, 300) mm is 60 mm inside the base box: refused with that reason whichever
    geometry check asks (not the beam-radius advice); just outside the box it is no error."""
    assert depth_in_box([0.3, 0.0, 0.3]) == pytest.approx(0.06)
    out = tmp_path / "c.csv"
    for check in ("--beam-radius=10", "--self-collision"):
        status = main(["candidates", "--count", "5", "--sensor=300,0,300", check,
                       "--out", str(out)])
        err = capsys.readouterr().err
        assert status == 2 and len(err.strip().splitlines()) == 1, err
        assert "(300, 0, 300) mm lies inside the robot's own collision geometry " \
               "(base_link_0" in err and "beam-radius" not in err, err
        assert not out.exists()
    assert depth_in_box([0.3, 0.0, 0.37]) < 0
    assert main(["candidates", "--count", "2", "--sensor=300,0,370", "--max-incline", "90",
                 "--self-collision", "--out", str(out)]) == 0


def test_the_path_message_names_the_poses_asked_for(tmp_path, capsys):
    status = main(["candidates", "--count", "200", "--path", "--max-incline", "3",
                   "--out", str(tmp_path / "c.csv")])
    err = capsys.readouterr().err
    assert status == 3 and "2000 (the 200 poses asked for, drawn 10 times over" in err, err


def written_joints(path) -> np.ndarray:
    with open(path, newline="") as handle:
        rows = list(csv.DictReader(handle))
    return np.array([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])


def tip_distances(path, sensor) -> np.ndarray:
    return np.array([np.linalg.norm(frame_origins(x)[-1] - sensor)
                     for x in written_joints(path)])


def test_max_range_keeps_every_tip_within_the_trackers_range(tmp_path, capsys):
    """Default sensor (3.5, 0, 1.5) m: free draws reach tips farther than 3.6 m, with
    --max-range 3600 none is (the independent product on the written joints)."""
    sensor = np.array([3.5, 0.0, 1.5])
    free, ranged = tmp_path / "free.csv", tmp_path / "ranged.csv"
    assert main(["candidates", "--count", "150", "--out", str(free)]) == 0
    assert main(["candidates", "--count", "150", "--max-range", "3600",
                 "--out", str(ranged)]) == 0
    assert tip_distances(free, sensor).max() > 3.6
    assert tip_distances(ranged, sensor).max() <= 3.6
    assert json.loads((tmp_path / "ranged.json").read_text())["max_range_mm"] == 3600
    status = main(["candidates", "--count", "5", "--max-range", "500",
                   "--out", str(tmp_path / "far.csv")])
    err = capsys.readouterr().err
    assert status == 3 and "(range)" in err, err


def test_max_z_keeps_every_frame_below_a_ceiling(tmp_path, capsys):
    """Free draws put joint frame origins or the tip above 1.8 m (the independent product
    of Table 3.2 on the written joints); with --max-z 1800 none is, a sensor above the
    limit and a limit at or below --floor are refused (exit 2, one line), and the limit is
    recorded. (For a robot hung from the ceiling, whose base frame's z points down, the
    limit is its floor: review r224 robot L3.)"""
    free, capped = tmp_path / "free.csv", tmp_path / "capped.csv"
    assert main(["candidates", "--count", "100", "--out", str(free)]) == 0
    assert main(["candidates", "--count", "100", "--max-z", "1800", "--out", str(capped)]) == 0
    top = frame_origins_batch(written_joints(free))[:, 1:, 2].max(axis=1)
    assert np.any(top > 1.8)
    assert frame_origins_batch(written_joints(capped))[:, 1:, 2].max() <= 1.8 + 1e-12
    assert json.loads((tmp_path / "capped.json").read_text())["max_z_mm"] == 1800
    for extra, said in ((["--max-z", "1000"], "above the height limit"),
                        (["--max-z", "1000", "--floor", "1200", "--sensor", "3500,0,500"],
                         "above the floor")):
        capsys.readouterr()
        status = main(["candidates", "--count", "5", *extra, "--out", str(tmp_path / "x.csv")])
        err = capsys.readouterr().err
        assert status == 2 and said in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.csv").exists()
