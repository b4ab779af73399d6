"""Consecutive coaxial joints (arms review, finding 1): joint 2 about the line of joint 1. The
MDH/Hayati link has alpha, a and beta to tilt and shift axis 2, but with a = 0 the theta of
joint 1 cannot shift it along y: the link gets b2, the shift along y_1, free in the link
models. The truth here is a URDF whose axis 2 is moved, evaluated by Pinocchio directly."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.measurements import MeasurementKind, MeasurementSet
from tests.helpers import coaxial_urdf

NOISE_M, NOISE_RAD = 2e-5, 1e-4
SHIFTS = {"x": "0.001 0 0.2", "y": "0 0.001 0.2"}  # j2's origin in the true robot


def _b_names(robot) -> list[str]:
    return [n for n in robot.chain.table.names if n[:1] == "b" and n[1:].isdigit()]


def _robot(tmp_path, name: str = "coax.urdf", **joint2):
    path = tmp_path / name
    path.write_text(coaxial_urdf(**joint2))
    return ck.load_robot(str(path), "base_link", "tool")


def true_poses(urdf_text: str, joint_names, joints) -> list[pin.SE3]:
    """base_link_T_tool of the URDF read by Pinocchio as written."""
    model = pin.buildModelFromXML(urdf_text)
    data = model.createData()
    ids = [model.joints[model.getJointId(n)].idx_q for n in joint_names]
    base, tool = model.getFrameId("base_link"), model.getFrameId("tool")
    poses = []
    for q in joints:
        full = pin.neutral(model)
        full[ids] = q
        pin.framesForwardKinematics(model, data, full)
        poses.append(data.oMf[base].actInv(data.oMf[tool]))
    return poses


def pose_measurements(poses, joints, rng) -> MeasurementSet:
    n = len(poses)
    positions = np.array([p.translation for p in poses]) + rng.normal(0, NOISE_M, (n, 3))
    rotations = np.array([p.rotation @ pin.exp3(rng.normal(0, NOISE_RAD, 3)) for p in poses])
    return MeasurementSet(
        source="pinocchio truth", joints=joints, kind=MeasurementKind.POSE,
        positions=positions[:, None, :], rotations=rotations,
        sigma_position=np.full((n, 3), NOISE_M), sigma_rotation=np.full((n, 3), NOISE_RAD),
        marker_ids=(1,), line_numbers=tuple(range(2, n + 2)))


def complete_fit(robot, truth: str, rng):
    """(calibration, data): the complete model of ``robot`` fitted, base known, to 80 noisy
    poses of the URDF text ``truth`` (read by Pinocchio) at random joints within 80 % of
    the limits."""
    chain = robot.chain
    joints = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (80, 6))
    data = pose_measurements(true_poses(truth, chain.joint_names, joints), joints, rng)
    calibration = ck.identify(robot, data, ck.IdentifyOptions(model="complete"),
                              base_known=True)
    return calibration, data


@pytest.fixture(scope="module")
def coax(tmp_path_factory):
    return _robot(tmp_path_factory.mktemp("coax"))


@pytest.fixture(scope="module", params=sorted(SHIFTS))
def fitted(request, coax):
    """The complete model fitted to 80 poses of the true robot whose axis 2 is 1 mm off (x or
    y), and 200 held-out configurations with their true poses."""
    truth = coaxial_urdf(origin2=SHIFTS[request.param])
    chain = coax.chain
    rng = np.random.default_rng(0)
    calibration, data = complete_fit(coax, truth, rng)
    held_out = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (200, 6))
    return request.param, calibration, data, held_out, true_poses(truth, chain.joint_names,
                                                                  held_out)


def test_only_a_revolute_joint_coaxial_with_the_one_before_gets_a_shift(coax, irb6600, ur5,
                                                                        tmp_path):
    """b2 (0 nominally) on the coaxial link alone, and on parallel axes closer than 20 mm to
    one line (1 mm apart, crossing at 1 mrad: a CAD URDF's near-coaxial joints); none on arms
    without such joints (the IRB 6600's and UR5's parallel axes are far apart), on axes
    30 mm apart (theta of joint 1 moves axis 2 sideways over that lever), or on a prismatic
    joint 2 (its line has no place to shift)."""
    assert _b_names(coax) == ["b2"]
    assert coax.chain.table[coax.chain.table.index("b2")].nominal == 0.0
    assert coax.mdh.links[1].beta is not None and coax.mdh.links[1].a == 0.0
    for robot in (_robot(tmp_path, "near.urdf", origin2="0.001 0 0.2"),
                  _robot(tmp_path, "tilted.urdf", origin2="0 0 0", rpy2="0.001 0 0")):
        assert _b_names(robot) == ["b2"], robot.name
    for robot in (irb6600, ur5, _robot(tmp_path, "apart.urdf", origin2="0.03 0 0.2"),
                  _robot(tmp_path, "prismatic.urdf", type2="prismatic")):
        assert _b_names(robot) == [], robot.name


@pytest.mark.parametrize("offset", ["0.00001", "0.001", "0.03"])
def test_near_coaxial_axes_fit_a_sideways_error(tmp_path, offset):
    """Axes 10 um and 1 mm apart (a CAD URDF's near-coaxial joints), true axis 2 a further
    1 mm off along y: without b the fit turned joint 1's zero by 1.57 and 0.79 rad to move
    axis 2 over so short a lever, and was refused as data of another robot; with b2 it
    reaches the noise. At 30 mm (no b) theta1 does it, by 0.033 rad."""
    nominal = _robot(tmp_path, "nominal.urdf", origin2=f"{offset} 0 0.2")
    truth = coaxial_urdf(origin2=f"{offset} 0.001 0.2")
    calibration, data = complete_fit(nominal, truth, np.random.default_rng(3))
    floor_mm = np.sqrt(3) * NOISE_M * 1e3
    assert calibration.rms(data)["position_mm"] < 1.15 * floor_mm


def test_the_model_reproduces_the_urdf_and_b_shifts_axis_2_along_y(coax):
    """The nominal chain equals Pinocchio's URDF; b2 = 1 mm is the URDF whose joint 2 sits
    1 mm along y (of link 1, the base's at q1 = 0) at every configuration."""
    chain = coax.chain
    rng = np.random.default_rng(4)
    joints = rng.uniform(chain.lower, chain.upper, (20, 6))
    values = chain.table.nominal().copy()
    for label, shifted in ((None, coaxial_urdf()),
                           ("b2", coaxial_urdf(origin2=SHIFTS["y"]))):
        if label is not None:
            values[chain.table.index(label)] = 1e-3
        model = ck.forward_kinematics(coax, joints, values)
        for pose, truth in zip(model, true_poses(shifted, chain.joint_names, joints)):
            assert np.abs(pin.log6(pose.actInv(truth)).vector).max() < 1e-12


@pytest.mark.parametrize("model, rank", [("complete", 30), ("thesis", 28)])
def test_identifiability_counts_the_sideways_shift(coax, model, rank):
    """Complete: 4 x 6R + 6 = 30 (29 before, without b2); b2 identifiable, theta2 not (its
    column is theta1's: the two joints turn about one line). The thesis model frees b2 too."""
    space, found = ck.identifiability(coax, model=model)
    table = space.table
    assert found.rank == rank
    assert found.status(table.index("b2")) == "I"
    assert found.status(table.index("theta2")) == "N"
    from calibkit.identification.table_layout import format_layout

    layout = format_layout(space, found, "coax").splitlines()
    assert layout[1].split()[-1] == "b"
    assert layout[4].split() == ["2", "I", "-", "I", "N", "I", "I"]


def test_a_sideways_axis_error_fits_to_the_noise_and_predicts_held_out_poses(fitted):
    """Axis 2 1 mm off along x or along y: the fit reaches the noise (sqrt(3) x 0.02 mm =
    0.035 mm; along y it was 0.62 mm, 1.74 mm at held-out poses), b2 (y) or a2 (x) finds the
    1 mm, and every held-out error is within 3 of its predicted standard error (with the
    noise-free truth, the fit's error alone)."""
    label, calibration, data, held_out, truth = fitted
    floor_mm = np.sqrt(3) * NOISE_M * 1e3
    assert 0.85 < calibration.rms(data)["position_mm"] / floor_mm < 1.15
    assert len(calibration.result.free) == 30 and not calibration.warnings
    table = calibration.robot.chain.table
    values, errors = calibration.chain_values, calibration.std_error
    found = values[table.index("b2" if label == "y" else "a2")]
    assert abs(found - 1e-3) < 4 * errors[table.index("b2" if label == "y" else "a2")] + 1e-6
    poses = ck.forward_kinematics(calibration.robot, held_out, values)
    error = np.array([np.linalg.norm(p.translation - t.translation)
                      for p, t in zip(poses, truth)])
    std = calibration.predicted_position_std(held_out)
    assert error.max() < 3 * std.max() and np.all(error < 3 * std + 2e-6), \
        (error.max(), std.max())


def test_the_calibrated_urdf_and_parameter_files_reproduce_the_fit(fitted, tmp_path):
    """calibrated.urdf read by Pinocchio gives the calibrated FK to 1e-9 m; parameters.csv
    reads back to the fitted values, parameters.json has b2 (mm) and its convention the
    Trans(y, b)."""
    label, calibration, _, held_out, _ = fitted
    robot = calibration.robot
    written = calibration.to_urdf()
    model = pin.buildModelFromXML(written.text)
    data = model.createData()
    ids = [model.joints[model.getJointId(n)].idx_q for n in robot.chain.joint_names]
    base = model.getFrameId(written.measurement_frame)
    tool = model.getFrameId(written.tool_frame)
    for q, pose in zip(held_out[:20], ck.forward_kinematics(robot, held_out[:20],
                                                             calibration.chain_values)):
        full = pin.neutral(model)
        full[ids] = q
        pin.framesForwardKinematics(model, data, full)
        urdf_pose = data.oMf[base].actInv(data.oMf[tool])
        assert np.abs(urdf_pose.translation - pose.translation).max() < 1e-9
        assert np.abs(pin.log3(urdf_pose.rotation.T @ pose.rotation)).max() < 1e-9
    calibration.save(tmp_path / "cal", report=False)
    read = ck.read_parameters(tmp_path / "cal" / "parameters.csv", robot)
    np.testing.assert_allclose(read, calibration.chain_values, rtol=0, atol=1e-12)
    document = json.loads((tmp_path / "cal" / "parameters.json").read_text())
    b2 = calibration.chain_values[robot.chain.table.index("b2")]
    assert document["links"]["2"]["b"] == pytest.approx(b2 * 1e3, abs=1e-12)
    assert "Trans(y, b)" in document["convention"]


def test_the_half_turn_of_frame_1_negates_b2(coax):
    """Rz(pi) Tx(a) Ty(b) = Tx(-a) Ty(-b) Rz(pi): the chart nearest a half-turned reference
    is the same robot (b2 not negated put axis 2 2 mm away)."""
    from calibkit.model.equivalent_charts import nearest_chart
    from calibkit.model.parametric import ParametricModel

    chain = coax.chain
    table = chain.table
    values = table.nominal().copy()
    for name, value in (("a2", 1e-3), ("b2", 2e-3), ("alpha2", 1e-3), ("beta2", -1e-3)):
        values[table.index(name)] = value
    reference = values.copy()
    reference[table.index("theta1")] += np.pi
    reference[table.index("theta2")] -= np.pi
    moved = nearest_chart(table, values, reference, list(range(len(table)))).values
    assert moved[table.index("b2")] == pytest.approx(-2e-3)
    joints = np.random.default_rng(1).uniform(chain.lower, chain.upper, (5, 6))
    for q in joints:
        a, b = ParametricModel(chain, values).fk(q), ParametricModel(chain, moved).fk(q)
        assert np.abs(pin.log6(a.actInv(b)).vector).max() < 1e-12
