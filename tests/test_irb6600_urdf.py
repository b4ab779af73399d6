"""urdf/irb6600.urdf against the thesis's Eq. 3.9/3.10 and Table 3.2, coded independently."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pinocchio as pin
import pytest

from calibkit.robots import irb6600
from tests.numeric_text import first_difference

# Table 3.2 typed in again: a (mm), d (mm), alpha (rad), theta offset (rad), beta (rad)
TABLE_3_2 = [
    (0.0, 780.0, 0.0, 0.0, None),
    (320.0, 0.0, -np.pi / 2, -np.pi / 2, None),
    (1075.0, 0.0, 0.0, 0.0, 0.0),
    (200.0, 1142.0, -np.pi / 2, 0.0, None),
    (0.0, 0.0, np.pi / 2, 0.0, None),
    (0.0, 200.0, -np.pi / 2, 0.0, None),
]
TOOL_L = (0.0, 105.65, 0.0, -np.pi / 2)


def rot_x(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x=0.0, z=0.0):
    m = np.eye(4)
    m[0, 3], m[2, 3] = x, z
    return m


def eq_3_9(alpha, a, theta, d, beta=None):
    """i-1_T_i (Eq. 3.9), with Rot(y, beta) in front for Hayati (Eq. 3.10); lengths in mm."""
    m = rot_x(alpha) @ trans(x=a) @ rot_z(theta) @ trans(z=d)
    return m if beta is None else rot_y(beta) @ m


def thesis_fk_mm(q):
    m = np.eye(4)
    for (a, d, alpha, offset, beta), qi in zip(TABLE_3_2, q):
        m = m @ eq_3_9(alpha, a, offset + qi, d, beta)
    a, d, alpha, theta = TOOL_L
    return m @ eq_3_9(alpha, a, theta, d)


@pytest.fixture(scope="module")
def urdf_model():
    model = pin.buildModelFromUrdf(str(irb6600.URDF_PATH))
    return model, model.createData(), model.getFrameId("L")


def test_urdf_fk_equals_eq_3_9_product(urdf_model):
    model, data, tip = urdf_model
    rng = np.random.default_rng(42)
    lower, upper = np.deg2rad(irb6600.LOWER_DEG), np.deg2rad(irb6600.UPPER_DEG)
    worst_m = worst_rot = 0.0
    for q in rng.uniform(lower, upper, (1000, 6)):
        pin.framesForwardKinematics(model, data, q)
        expected = thesis_fk_mm(q)
        worst_m = max(worst_m, np.abs(data.oMf[tip].translation - expected[:3, 3] / 1000).max())
        worst_rot = max(worst_rot, np.abs(data.oMf[tip].rotation - expected[:3, :3]).max())
    assert worst_m < 1e-12
    assert worst_rot < 1e-12


def test_home_pose(urdf_model):
    model, data, tip = urdf_model
    pin.framesForwardKinematics(model, data, np.zeros(6))
    np.testing.assert_allclose(data.oMf[tip].translation * 1000, [1767.65, 0, 2055], atol=1e-9)
    np.testing.assert_allclose(data.oMf[tip].rotation[:, 2], [1, 0, 0], atol=1e-12)


def test_joint_limits_and_axes(urdf_model):
    model, _, _ = urdf_model
    np.testing.assert_allclose(np.rad2deg(model.lowerPositionLimit), irb6600.LOWER_DEG)
    np.testing.assert_allclose(np.rad2deg(model.upperPositionLimit), irb6600.UPPER_DEG)
    assert all(model.joints[j].shortname() == "JointModelRZ" for j in range(1, 7))


def test_loads_in_yourdfpy_with_visuals():
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    robot = yourdfpy.URDF.load(str(irb6600.URDF_PATH), build_scene_graph=True,
                               load_meshes=False)
    assert len(robot.actuated_joints) == 6
    assert sum(len(link.visuals) for link in robot.robot.links) >= 10
    robot.update_cfg(np.zeros(6))
    pose = robot.get_transform("L", "base_link")
    np.testing.assert_allclose(pose[:3, 3] * 1000, [1767.65, 0, 2055], atol=1e-9)


def test_committed_urdf_is_what_the_script_generates(root, tmp_path):
    committed = irb6600.URDF_PATH.read_text()
    script = root / "scripts" / "generate_irb6600_urdf.py"
    code = (f"import runpy, calibkit.robots.irb6600 as r, pathlib; "
            f"r.URDF_PATH = pathlib.Path(r'{tmp_path / 'irb.urdf'}'); "
            f"runpy.run_path(r'{script}', run_name='__main__')")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True)
    # the numbers up to the rounding of the library build (tests/numeric_text.py)
    assert first_difference(committed, (tmp_path / "irb.urdf").read_text()) is None
    assert (root / "urdf" / "irb6600.urdf").read_text() == committed
