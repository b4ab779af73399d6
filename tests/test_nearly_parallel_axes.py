"""The complete model of an arm whose last two axes are nearly parallel (0.5 deg, 100 mm
apart: review r223 arms H1). Its ordered QR kept d5, whose column differs from the tool's
translation by sin(beta6) times a6's, and marked a6 N: a 0.7 mm error of the distance between
the axes came out as d5 = 74 mm, warned as another robot's, and on a 7-dof arm as 708 mm,
refused as data of another robot.

The truth is the URDF with joint 6's origin moved 0.7 mm towards joint 5's axis and every
other joint origin moved too, evaluated by plain Pinocchio."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pinocchio as pin

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.identification.identify import IdentifyOptions

ARM = """<?xml version="1.0"?>
<robot name="par56">
  <link name="base"/><link name="l1"/><link name="l2"/><link name="l3"/><link name="l4"/>
  <link name="l5"/><link name="l6"/><link name="tool0"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0.3 0" rpy="0 1.5708 0"/><axis xyz="0 -1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="2"/></joint>
  <joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0 -0.2 1.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="2"/></joint>
  <joint name="j4" type="revolute"><parent link="l3"/><child link="l4"/>
    <origin xyz="0 0 1.3" rpy="0 1.5708 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="2"/></joint>
  <joint name="j5" type="revolute"><parent link="l4"/><child link="l5"/>
    <origin xyz="0 0.15 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="2"/></joint>
  <joint name="j6" type="revolute"><parent link="l5"/><child link="l6"/>
    <origin xyz="{j6x} 0 0.15" rpy="0 0 0"/><axis xyz="0.0087265 0 0.9999619"/>
    <limit lower="-3.1" upper="3.1" effort="50" velocity="2"/></joint>
  <joint name="tool_fixed" type="fixed"><parent link="l6"/><child link="tool0"/>
    <origin xyz="0.05 0.02 0.12" rpy="0.3 0.2 0.1"/></joint>
</robot>
"""
SIGMA_POSITION_M, SIGMA_ROTATION_RAD = 2e-5, 1e-4
NOISE_NORM_MM = math.sqrt(3.0) * SIGMA_POSITION_M * 1e3


def _truth(tmp_path, rng):
    """A Pinocchio model of the true arm: joint 6 0.7 mm nearer joint 5's axis, every joint
    origin moved by N(0, 0.3 mm) and N(0, 0.3 mrad) besides."""
    path = tmp_path / "truth.urdf"
    path.write_text(ARM.format(j6x=0.1 - 7e-4))
    model = pin.buildModelFromUrdf(str(path))
    for joint in range(1, model.njoints):
        model.jointPlacements[joint] = model.jointPlacements[joint] * pin.exp6(
            np.concatenate([rng.normal(0, 3e-4, 3), rng.normal(0, 3e-4, 3)]))
    return model


def _tool_poses(model, joints):
    data = model.createData()
    tool = model.getFrameId("tool0")
    poses = []
    for q in joints:
        pin.framesForwardKinematics(model, data, q)
        poses.append(data.oMf[tool].copy())
    return poses


def _measurements_csv(path, joints, poses, rng):
    lines = ["j1,j2,j3,j4,j5,j6,x,y,z,gx,gy,gz"]
    for q, pose in zip(joints, poses):
        rotation = pin.exp3(rng.normal(0, SIGMA_ROTATION_RAD, 3)) @ pose.rotation
        position = pose.translation + rng.normal(0, SIGMA_POSITION_M, 3)
        angles = pin.rpy.matrixToRpy(rotation)
        lines.append(",".join(f"{v:.12g}" for v in (*q, *(position * 1e3), *angles)))
    path.write_text("\n".join(lines) + "\n")


def test_the_complete_model_frees_the_distance_between_nearly_parallel_axes(tmp_path):
    rng = np.random.default_rng(5)
    nominal_path = tmp_path / "par56.urdf"
    nominal_path.write_text(ARM.format(j6x=0.1))
    robot = ck.load_robot(str(nominal_path), base="base", tip="tool0")
    truth = _truth(tmp_path, rng)
    lower, upper = 0.9 * robot.chain.lower, 0.9 * robot.chain.upper
    joints = rng.uniform(lower, upper, (40, 6))
    _measurements_csv(tmp_path / "meas.csv", joints, _tool_poses(truth, joints), rng)
    data = ck.read_measurements(tmp_path / "meas.csv", robot)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = ck.identify(robot, data, IdentifyOptions(model="complete"), base_known=True)
    identified = {robot.chain.table[i].name for i in fit.result.free}
    assert "a6" in identified and "d5" not in identified
    messages = [str(w.message) for w in caught if issubclass(w.category, CalibkitWarning)]
    assert not [m for m in messages if "from the URDF's" in m], messages
    assert fit.summary()["rms_after"]["position_mm"] < 1.3 * NOISE_NORM_MM
    # the calibrated tool against the true one at fresh joints
    fresh = rng.uniform(lower, upper, (50, 6))
    errors = [np.linalg.norm(true.translation - calibrated.translation)
              for true, calibrated in zip(_tool_poses(truth, fresh),
                                          ck.forward_kinematics(robot, fresh,
                                                                fit.chain_values))]
    assert float(np.sqrt(np.mean(np.square(errors)))) * 1e3 < 2 * NOISE_NORM_MM
