"""Orientations of another convention whose thesis fit ends at link values no calibration
gives are an input error naming the convention (review r223b N5: a quaternion stored x, y,
z, w under qw, qx, qy, qz, and gx and gz swapped, exited 3 blaming "its frame, units or
columns" under the thesis model with stated sigmas, where the complete model's fit had the
hint). The truth is Table 5.1's IRB 6600; the quaternions come from Pinocchio."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.identification.problem import ParameterSpace
from tests.helpers import table_5_1_robot

SIGMA_M, SIGMA_RAD = 5e-5, 1e-4


def _write(path, order):
    robot = ck.load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(12)
    values = table_5_1_robot(ParameterSpace.build(chain))
    joints = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (40, chain.n_joints))
    lines = ["q1,q2,q3,q4,q5,q6,x,y,z,qw,qx,qy,qz"]
    for q, pose in zip(joints, ck.forward_kinematics(robot, joints, values)):
        rotation = pin.exp3(rng.normal(0, SIGMA_RAD, 3)) @ pose.rotation
        x, y, z, w = pin.Quaternion(rotation).coeffs()  # Pinocchio's order: x, y, z, w
        quaternion = {"wxyz": (w, x, y, z), "xyzw": (x, y, z, w)}[order]
        position = (pose.translation + rng.normal(0, SIGMA_M, 3)) * 1e3
        lines.append(",".join(f"{v:.12g}" for v in (*q, *position, *quaternion)))
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("order, status", [("wxyz", 0), ("xyzw", 2)])
def test_a_quaternion_of_another_order_is_named(tmp_path, capsys, order, status):
    path = tmp_path / f"{order}.csv"
    _write(path, order)
    code = main(["identify", "--robot", "irb6600", "--base-known", "--sigma-pos", "0.05",
                 "--sigma-rot", "0.1", "--measurements", str(path), "--no-report",
                 "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == status, err
    assert ("the orientations disagree with them" in err) == (status == 2), err
    if status == 2:
        assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("sigmas", [True, False])
def test_inverse_rotations_are_an_input_error(tmp_path, capsys, sigmas):
    """Rotations given as their inverse (R^T, robot in tool) beside the right positions
    (review r224 F3: 48 mm, 1,580 times the noise, exit 0 and a calibration written; the
    positions alone fit to 1.1 times). With the sigmas stated, and without them (the
    orientations' estimated factor held at VCE_SIGMA_LIMIT): exit 2 naming the inverse,
    nothing written; the same poses with R fit (exit 0)."""
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(0)
    q = rng.uniform(0.7 * robot.chain.lower, 0.7 * robot.chain.upper, (30, 6))
    sim = ck.simulate_measurements(robot, q, robot.chain.table.nominal(),
                                   sigma_position_m=2e-5, sigma_rotation_rad=1e-4, rng=rng)
    stated = {"sigma_position_m": 2e-5, "sigma_rotation_rad": 1e-4} if sigmas else {}
    for name, rotations, status in (("inverse", np.transpose(sim.rotations, (0, 2, 1)), 2),
                                    ("right", sim.rotations, 0)):
        data = ck.MeasurementSet.from_arrays(q, sim.positions[:, 0, :], rotations, **stated)
        path = tmp_path / f"{name}.csv"
        ck.write_measurements(str(path), data, robot)
        if not sigmas:
            lines = path.read_text().splitlines()
            header = lines[0].split(",")
            keep = [i for i, c in enumerate(header) if not c.startswith("s")]
            path.write_text("\n".join(",".join(line.split(",")[i] for i in keep)
                                      for line in lines) + "\n")
        capsys.readouterr()
        code = main(["identify", "--robot", "irb6600", "--measurements", str(path),
                     "--no-report", "--out", str(tmp_path / name)])
        err = capsys.readouterr().err
        assert code == status, err
        named = "the inverse rotation (tool in robot vs robot in tool" in err
        assert named == (status == 2), err
        assert (tmp_path / name).exists() == (status == 0)
