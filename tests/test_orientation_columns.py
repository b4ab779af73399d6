"""Orientation columns of measurement and target files: qw, qx, qy, qz read as the same
rotations as gx, gy, gz (against scipy's conversion, quaternions of either sign, columns in
any order); other conventions (rx, ry, rz; a, b, c) refused instead of the file silently
becoming position data."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import calibkit as ck
from calibkit.cli import main
from calibkit.io.columns import read_poses
from calibkit.io.csv_table import CsvTable

JOINTS = [f"q{i}" for i in range(1, 7)]


def run_cli(args, capsys):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def _table_text(header: list[str], rows: np.ndarray) -> str:
    return ",".join(header) + "\n" + "\n".join(",".join(f"{v:.12g}" for v in row)
                                               for row in rows) + "\n"


@pytest.fixture(scope="module")
def poses():
    """Joints, positions (mm) and Z-Y-X angles (rad) of eight poses, and their quaternions
    by scipy (x, y, z, w order), every other one negated."""
    rng = np.random.default_rng(11)
    joints = rng.uniform(-0.5, 0.5, (8, 6))
    positions = rng.uniform(-2000, 2000, (8, 3))
    angles = np.column_stack([rng.uniform(-3, 3, 8), rng.uniform(-1.5, 1.5, 8),
                              rng.uniform(-3, 3, 8)])
    rotations = Rotation.from_euler("ZYX", angles[:, ::-1]).as_matrix()  # Rz(gz)Ry(gy)Rx(gx)
    quaternions = Rotation.from_matrix(rotations).as_quat()
    quaternions[::2] *= -1.0
    return joints, positions, angles, rotations, quaternions


def test_quaternions_are_read_as_the_rotations_they_are(poses, tmp_path):
    joints, positions, angles, rotations, quaternions = poses
    irb6600 = ck.load_robot("irb6600")
    euler = tmp_path / "euler.csv"
    euler.write_text(_table_text([*JOINTS, "x", "y", "z", "gx", "gy", "gz"],
                                 np.column_stack([joints, positions, angles])))
    quaternion = tmp_path / "quaternion.csv"  # columns shuffled: qz, qx, qw, qy
    quaternion.write_text(_table_text(
        ["qz", *JOINTS, "x", "qx", "y", "z", "qw", "qy"],
        np.column_stack([quaternions[:, 2], joints, positions[:, 0], quaternions[:, 0],
                         positions[:, 1:], quaternions[:, 3], quaternions[:, 1]])))
    by_angles = ck.read_measurements(euler, irb6600)
    by_quaternions = ck.read_measurements(quaternion, irb6600)
    assert by_quaternions.kind is ck.MeasurementKind.POSE
    np.testing.assert_allclose(by_angles.rotations, rotations, atol=1e-12)
    np.testing.assert_allclose(by_quaternions.rotations, rotations, atol=1e-12)
    np.testing.assert_array_equal(by_quaternions.positions, by_angles.positions)
    targets = read_poses(CsvTable.read(str(quaternion)))
    np.testing.assert_allclose([t.rotation for t in targets], rotations, atol=1e-12)


@pytest.mark.parametrize("columns, change, message", [
    (["rx", "ry", "rz"], None, "columns rx, ry, rz look like an orientation"),
    (["A", "B", "C"], None, "columns A, B, C look like an orientation"),
    (["rot_x", "Rot_Y", "rot z"], None, "columns rot_x, Rot_Y, rot z look like an orientation"),
    (["W", "P", "R"], None, "columns W, P, R look like an orientation"),
    (["quat_w", "quat_x", "quat_y", "quat_z"], None, "columns quat_w, quat_x, quat_y, quat_z "
                                                     "look like an orientation"),
    (["qw", "qx", "qy"], None, "orientation needs qw, qx, qy, qz; missing qz"),
    (["gx", "gy", "gz", "qw", "qx", "qy", "qz"], None, "two orientations"),
    (["qw", "qx", "qy", "qz"], 1.01, "line 3, column 'qw': qw, qx, qy, qz must be a unit "
                                     "quaternion (norm 1 within 0.001), got norm 1.01"),
    (["Q_W", "qx", "qy", "qz"], None, "column 'Q_W' would be ignored; did you mean 'qw'?"),
])
def test_an_orientation_calibkit_does_not_read_is_refused(columns, change, message, poses,
                                                          tmp_path, capsys):
    joints, positions, angles, _, quaternions = poses
    values = {"rx": angles[:, 0], "ry": angles[:, 1], "rz": angles[:, 2], "A": angles[:, 0],
              "B": angles[:, 1], "C": angles[:, 2], "gx": angles[:, 0], "gy": angles[:, 1],
              "gz": angles[:, 2], "qw": quaternions[:, 3], "Q_W": quaternions[:, 3],
              "qx": quaternions[:, 0], "qy": quaternions[:, 1], "qz": quaternions[:, 2]}
    cells = np.column_stack([joints, positions, *[values.get(c, angles[:, k % 3])
                                                  for k, c in enumerate(columns)]])
    if change is not None:
        cells[1, 9:] *= change / np.linalg.norm(cells[1, 9:])
    path = tmp_path / "m.csv"
    path.write_text(_table_text([*JOINTS, "x", "y", "z", *columns], cells))
    status, err = run_cli(["identify", "--measurements", path, "--out", tmp_path / "out"],
                          capsys)
    assert status == 2 and message in err and err.count("\n") == 1, err
    assert not (tmp_path / "out").exists()


def test_a_joint_named_like_an_orientation_column_is_a_joint(tmp_path):
    """A URDF joint named qx (its column the joint's) is not a partial quaternion."""
    from calibkit.io.orientation_columns import orientation_columns

    path = tmp_path / "m.csv"
    path.write_text("qx,q2,x,y,z\n0.1,0.2,1,2,3\n")
    table = CsvTable.read(str(path))
    assert orientation_columns(table, ("qx", "q2")) is None
    with pytest.raises(ck.InputError, match="orientation needs qw, qx, qy, qz; missing qw"):
        orientation_columns(table)
