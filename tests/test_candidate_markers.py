"""candidates with markers (review r224 cell M3): the cone, the range and the beam per
reflector, at least --min-markers of them. Independent numbers: the Table 3.2 product of
tests/independent_irb6600.py for the tip frame and the marker points, the angles by plain
numpy, and the beam as the distance from the sensor-marker segment (4000 points, 1-Lipschitz:
under 0.5 mm too far) to the URDF's collision cylinders and boxes in closed form, placed by
plain Pinocchio on the URDF (not calibkit's geometry nor coal)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pinocchio as pin
import pytest

from calibkit.api.poses import candidate_poses
from calibkit.cli import main
from calibkit.selection.candidates import SensorConstraint
from calibkit.selection.workcell import WorkcellConstraint, WorkcellFilter
from tests.independent_irb6600 import TABLE_3_2, TOOL, link

SENSOR_M = np.array([3.5, 0.0, 1.5])
# three reflectors on the tool (the reviewer's), the third's normal tilted 30 deg about x
MARKERS_M = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.02], [0.0, 0.12, 0.02]])
TILTED = np.array([0.0, -np.sin(np.pi / 6), np.cos(np.pi / 6)])
NORMALS = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0], TILTED])
INCLINE_RAD = np.deg2rad(30.0)
BEAM_M, RANGE_M = 0.02, 3.5
SAMPLES = 4000  # points of the beam's segment: spacing under 1 mm for beams up to 4 m
BAND_M = 2e-3  # the sampled distance's uncertainty (0.5 mm) with a margin: left out


def tip_transform(q) -> np.ndarray:
    """base_T_L (m) of the nominal robot, Table 3.2 by plain matrices."""
    transform = np.eye(4)
    for (a, d, alpha, theta, beta), qk in zip(TABLE_3_2, q):
        transform = transform @ link(alpha, a / 1000, theta + qk, d / 1000, beta)
    a, d, alpha, theta = TOOL
    return transform @ link(alpha, a / 1000, theta, d / 1000)


def marker_angles(q, markers=MARKERS_M, normals=NORMALS, sensor=SENSOR_M):
    """(points (k, 3), angles (k,) rad between each normal and the direction to the sensor)."""
    t = tip_transform(q)
    points = markers @ t[:3, :3].T + t[:3, 3]
    to_sensor = sensor - points
    axes = normals @ t[:3, :3].T
    cosine = np.sum(axes * to_sensor, axis=1) / np.linalg.norm(to_sensor, axis=1) \
        / np.linalg.norm(axes, axis=1)
    return points, np.arccos(np.clip(cosine, -1, 1))


class Shapes:
    """The URDF's collision primitives by plain Pinocchio, distances in closed form."""

    def __init__(self, urdf: str) -> None:
        self.model = pin.buildModelFromUrdf(urdf)
        self.data = self.model.createData()
        geometry = pin.buildGeomFromUrdf(self.model, urdf, pin.GeometryType.COLLISION)
        last = self.model.getJointId("q6")
        self.shapes = []
        for o in geometry.geometryObjects:
            if o.parentJoint == last:
                continue  # the tool carrying the markers: no obstacle
            kind = type(o.geometry).__name__
            size = (o.geometry.radius, o.geometry.halfLength) if kind == "Cylinder" \
                else tuple(o.geometry.halfSide)
            assert kind in ("Cylinder", "Box")
            self.shapes.append((kind, size, o.parentJoint, o.placement.copy()))

    def clearance(self, q, start, end) -> float:
        """Smallest distance (m) from the segment start-end to an obstacle (negative inside)."""
        pin.forwardKinematics(self.model, self.data, np.asarray(q, float))
        points = start + np.linspace(0, 1, SAMPLES)[:, None] * (end - start)
        best = np.inf
        for kind, size, joint, placement in self.shapes:
            world = self.data.oMi[joint] * placement
            local = (points - world.translation) @ world.rotation
            if kind == "Cylinder":
                radial = np.linalg.norm(local[:, :2], axis=1) - size[0]
                axial = np.abs(local[:, 2]) - size[1]
                d = np.hypot(np.maximum(radial, 0), np.maximum(axial, 0)) + np.minimum(
                    np.maximum(radial, axial), 0)
            else:
                e = np.abs(local) - np.array(size)
                d = np.linalg.norm(np.maximum(e, 0), axis=1) + np.minimum(e.max(axis=1), 0)
            best = min(best, float(d.min()))
        return best


@pytest.fixture(scope="module")
def shapes(irb6600):
    return Shapes(str(irb6600.urdf_path))


def independent_visible(q, shapes, markers=MARKERS_M, normals=NORMALS, sensor=SENSOR_M):
    """Per marker: (in cone, in range, beam clearance minus the radius), independently."""
    points, angles = marker_angles(q, markers, normals, sensor)
    ranges = np.linalg.norm(points - sensor, axis=1)
    clear = np.array([shapes.clearance(q, sensor, p) - BEAM_M for p in points])
    return angles <= INCLINE_RAD, ranges <= RANGE_M, clear, angles


WORKCELL = WorkcellConstraint(beam_radius_m=BEAM_M, max_range_m=RANGE_M)


@pytest.fixture(scope="module")
def all_markers(irb6600):
    return candidate_poses(irb6600, 40, sensor_m=SENSOR_M, max_incline_rad=INCLINE_RAD,
                           workcell=WORKCELL, seed=3, markers_m=MARKERS_M,
                           marker_normals=NORMALS)


def test_every_candidate_shows_every_marker(all_markers, shapes):
    for q, worst, per_marker in zip(all_markers.joints, all_markers.inclinations_rad,
                                    all_markers.marker_inclinations_rad):
        cone, in_range, clear, angles = independent_visible(q, shapes)
        assert cone.all() and in_range.all()
        assert clear.min() > -1e-3  # the capsule meets nothing (sampling: 0.5 mm)
        np.testing.assert_allclose(per_marker, angles, atol=1e-9)
        assert worst == pytest.approx(angles.max(), abs=1e-9)  # the worst marker's


def test_at_least_k_markers_and_the_kth_smallest_incline(irb6600, shapes):
    poses = candidate_poses(irb6600, 30, sensor_m=SENSOR_M, max_incline_rad=INCLINE_RAD,
                            workcell=WORKCELL, seed=4, markers_m=MARKERS_M,
                            marker_normals=NORMALS, min_markers=2)
    seen = []
    for q, second in zip(poses.joints, poses.inclinations_rad):
        cone, in_range, clear, angles = independent_visible(q, shapes)
        visible = cone & in_range & (clear > -1e-3)
        assert visible.sum() >= 2
        assert second == pytest.approx(np.sort(angles)[1], abs=1e-9)
        seen.append(visible.sum())
    assert min(seen) == 2  # some poses see only two: the option relaxes something


@pytest.mark.parametrize("sensor", [SENSOR_M, np.array([0.9, 0.3, 0.4])])
def test_the_per_marker_predicate_agrees_with_independent_geometry(irb6600, shapes, sensor):
    """On 150 configurations facing the sensor loosely (40 deg, one marker), calibkit's
    accept/refuse of all three markers at 30 deg, 3.5 m, 20 mm equals the independent one
    (configurations within 2 mm of the beam's threshold left out): neither looser nor
    over-conservative. The default sensor: the range refuses some; 0.9, 0.3, 0.4 m (close
    and low): the beam to some marker."""
    loose = candidate_poses(irb6600, 150, sensor_m=sensor, max_incline_rad=np.deg2rad(40),
                            seed=5, markers_m=MARKERS_M, marker_normals=NORMALS,
                            min_markers=1).joints
    sight = SensorConstraint(sensor, INCLINE_RAD, MARKERS_M, NORMALS)
    accepts = WorkcellFilter(irb6600, WORKCELL, sensor, sight).accepts
    counts = {"agree": 0, "accepted": 0, "ambiguous": 0, "beam_only": 0, "range_only": 0}
    for q in loose:
        cone, in_range, clear, _ = independent_visible(q, shapes, sensor=sensor)
        mine = bool(np.all(cone & in_range & (clear > 0)))
        if np.any(np.abs(clear[cone & in_range]) < BAND_M):
            counts["ambiguous"] += 1
            continue
        assert accepts(q) == mine
        counts["agree"] += 1
        counts["accepted"] += mine
        counts["beam_only"] += bool(cone.all() and in_range.all() and not mine)
        counts["range_only"] += bool(cone.all() and (clear > 0).all() and not in_range.all())
    assert counts["agree"] >= 140
    assert 10 <= counts["accepted"] <= counts["agree"] - 10  # both answers occur
    # a marker's beam blocked (or out of range) while every cone holds
    assert counts["beam_only" if sensor[0] < 1 else "range_only"] >= 1, counts


def test_the_path_keeps_every_marker_in_its_cone(irb6600):
    poses = candidate_poses(irb6600, 12, sensor_m=SENSOR_M, max_incline_rad=np.deg2rad(35),
                            seed=6, markers_m=MARKERS_M, marker_normals=NORMALS, path=True,
                            path_steps=5)
    t = np.linspace(0, 1, 7)[1:-1]
    for a, b in zip(poses.joints[:-1], poses.joints[1:]):
        for s in t:
            _, angles = marker_angles(a + s * (b - a))
            assert angles.max() <= np.deg2rad(35) + 1e-12


def run(args, capsys):
    code = main(args)
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_cli_markers_recorded_and_the_incline_column(tmp_path, capsys):
    out = tmp_path / "c.csv"
    code, text = run(["candidates", "--robot", "irb6600", "--count", "12", "--seed", "1",
                      "--marker", "0,0,0", "--marker", "100,0,20",
                      "--marker", "0,120,20:0,-1,1.7320508075688772", "--beam-radius", "20",
                      "--out", str(out)], capsys)
    assert code == 0, text
    settings = json.loads((tmp_path / "c.json").read_text())
    # the third normal TILTED, given at length 2
    assert settings["markers_mm"] == ["0,0,0", "100,0,20", "0,120,20:0,-1,1.7320508075688772"]
    assert settings["min_markers"] == 3
    assert "worst marker" in settings["incline_deg_definition"]
    rows = list(csv.DictReader(out.open()))
    sensor = np.array([float(v) for v in settings["sensor_mm"].split(",")]) / 1000
    for row in rows:
        q = np.array([float(row[f"q{k}"]) for k in range(1, 7)])  # rad
        _, angles = marker_angles(q, sensor=sensor)
        assert float(row["incline_deg"]) == pytest.approx(np.rad2deg(angles.max()), abs=1e-7)
        assert angles.max() <= np.deg2rad(30) + 1e-12


def test_cli_infeasible_markers(tmp_path, capsys):
    base = ["candidates", "--robot", "irb6600", "--count", "5", "--out", str(tmp_path / "c.csv")]
    code, text = run(base + ["--marker", "0,0,0", "--min-markers", "2"], capsys)
    assert code == 2 and "--min-markers 2 is more than the 1 marker" in text
    code, text = run(base + ["--marker", "0,0,0:0,0,0"], capsys)
    assert code == 2 and "normal" in text
    # opposite normals: never both in a 20 deg cone
    code, text = run(base + ["--marker", "100,0,0:1,0,0", "--marker", "-100,0,0:-1,0,0",
                             "--max-incline", "20"], capsys)
    assert code == 3 and "--min-markers" in text and "face the sensor" in text
    assert not (tmp_path / "c.csv").exists() and not (tmp_path / "c.json").exists()
    code, text = run(base + ["--marker", "100,0,0:1,0,0", "--marker", "-100,0,0:-1,0,0",
                             "--max-incline", "20", "--min-markers", "1"], capsys)
    assert code == 0, text
