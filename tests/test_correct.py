"""``calibkit correct``: compensated joint targets and the RAPID module."""

from __future__ import annotations

import csv
import re

import numpy as np
import pinocchio as pin
import pytest

from calibkit.cli import main
from calibkit.errors import NumericalError
from calibkit.geometry import rotation_from_euler_zyx
from calibkit.identification.problem import ParameterSpace
from calibkit.io.parameters_csv import format_parameters
from calibkit.model.parametric import ParametricModel
from tests.helpers import random_joints, table_5_1_robot

LIMITS_DEG = [(-180, 180), (-65, 85), (-180, 70), (-300, 300), (-120, 120), (-360, 360)]


@pytest.fixture(scope="module")
def setup(irb6600, tmp_path_factory):
    folder = tmp_path_factory.mktemp("correct")
    space = ParameterSpace.build(irb6600.chain)
    actual_values = table_5_1_robot(space)
    (folder / "parameters.csv").write_text(format_parameters(space.table, actual_values))
    actual = ParametricModel(irb6600.chain, actual_values)
    joints = random_joints(irb6600.chain, 12, np.random.default_rng(70), fraction=0.6)
    lines = ["x,y,z,gx,gy,gz"]
    targets = []
    for q in joints:  # desired poses: poses the actual robot can reach
        pose = actual.fk(q)
        targets.append(pose)
        gx, gy, gz = pin.rpy.matrixToRpy(pose.rotation)
        lines.append(",".join(repr(float(v)) for v in [*(pose.translation * 1e3), gx, gy, gz]))
    (folder / "targets.csv").write_text("\n".join(lines) + "\n")
    return folder, actual, targets, joints


def read(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def joints_of(rows):
    return np.array([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])


def test_corrected_joints_reach_the_targets(setup, irb6600, tmp_path):
    folder, actual, targets, _ = setup
    out = tmp_path / "corrected.csv"
    assert main(["correct", "--parameters", str(folder / "parameters.csv"), "--targets",
                 str(folder / "targets.csv"), "--out", str(out)]) == 0
    rows = read(out)
    assert [int(r["pose"]) for r in rows] == list(range(12))
    nominal = ParametricModel(irb6600.chain)
    corrected, uncorrected = [], []
    for row, q, target in zip(rows, joints_of(rows), targets):
        reached = actual.fk(q)
        assert np.linalg.norm(reached.translation - target.translation) * 1e3 < 1e-6
        assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 1e-9
        # the nominal-model controller would go to the branch's nominal IK solution
        try:
            q_nominal = irb6600.closed_form_ik.solve(target, near=q)
        except NumericalError:  # out of the nominal arm's reach: it cannot even try
            q_nominal = []
        if q_nominal:
            q_nominal = min(q_nominal, key=lambda s: np.linalg.norm(s.q - q)).q
            uncorrected.append(np.linalg.norm(actual.fk(q_nominal).translation
                                              - target.translation))
        corrected.append(np.linalg.norm(reached.translation - target.translation))
        # the "fake" Cartesian target is the nominal FK of the corrected joints
        fake = [float(row[c]) for c in ("x_nominal", "y_nominal", "z_nominal")]
        np.testing.assert_allclose(fake, nominal.fk(q).translation * 1e3, atol=1e-9)
    assert len(uncorrected) >= 10
    assert min(uncorrected) > 1e-3 and max(corrected) < 1e-9  # mm of miss vs none


def check_rapid(text: str) -> list[list[float]]:
    """A small RAPID checker: structure, brackets, joint values, quaternion."""
    assert text.startswith("MODULE ") and text.rstrip().endswith("ENDMODULE")
    assert text.count("[") == text.count("]") and text.count("(") == text.count(")")
    tool = re.search(r"PERS tooldata (\w+):=\[TRUE,\[\[([^\]]*)\],\[([^\]]*)\]\],", text)
    assert tool, "tooldata"
    quaternion = np.array([float(v) for v in tool.group(3).split(",")])
    assert abs(np.linalg.norm(quaternion) - 1) < 1e-7
    targets = re.findall(r"CONST jointtarget (\w+):=\[\[([^\]]*)\],\[([^\]]*)\]\];", text)
    values = []
    for name, joints, external in targets:
        numbers = [float(v) for v in joints.split(",")]
        assert len(numbers) == 6 and external == ",".join(["9E9"] * 6)
        for v, (low, high) in zip(numbers, LIMITS_DEG):
            assert low <= v <= high
        assert f"MoveAbsJ {name},v80,fine,{tool.group(1)};" in text
        values.append(numbers)
    assert "PROC " in text and "ENDPROC" in text
    return values


def test_rapid_module(setup, tmp_path):
    folder = setup[0]
    paths = []
    for k in range(2):
        mod = tmp_path / f"targets{k}.mod"
        assert main(["correct", "--parameters", str(folder / "parameters.csv"), "--targets",
                     str(folder / "targets.csv"), "--rapid", str(mod),
                     "--out", str(tmp_path / f"c{k}.csv")]) == 0
        paths.append(mod)
    text = paths[0].read_text()
    values = check_rapid(text)
    assert len(values) == 12
    np.testing.assert_allclose(np.radians(values), joints_of(read(tmp_path / "c0.csv")),
                               atol=1e-6)
    assert paths[0].read_bytes() == paths[1].read_bytes()


def test_bad_targets(setup, tmp_path, capsys):
    folder = setup[0]
    bad = tmp_path / "nan.csv"
    bad.write_text("x,y,z,gx,gy,gz\n1800,0,2000,nan,0,0\n")
    mod = tmp_path / "x.mod"
    assert main(["correct", "--parameters", str(folder / "parameters.csv"), "--targets",
                 str(bad), "--rapid", str(mod), "--out", str(tmp_path / "x.csv")]) == 2
    assert "line 2, column 'gx'" in capsys.readouterr().err and not mod.exists()
    far = tmp_path / "far.csv"
    far.write_text((folder / "targets.csv").read_text() + "9000,0,0,0,0,0\n")
    assert main(["correct", "--parameters", str(folder / "parameters.csv"), "--targets",
                 str(far), "--rapid", str(mod), "--out", str(tmp_path / "x.csv")]) == 3
    err = capsys.readouterr().err
    assert "unreachable" in err and "rows 12" in err
    assert not mod.exists() and not (tmp_path / "x.csv").exists()


def test_rapid_rejects_joints_outside_the_controller_limits(irb6600):
    from calibkit.errors import InputError
    from calibkit.export.rapid import rapid_module_text

    q = np.zeros((1, 6))
    q[0, 1] = np.radians(100)  # joint 2 beyond +85 deg
    with pytest.raises(InputError, match="joint 2 = 100.000 deg is outside"):
        rapid_module_text(q, pin.SE3.Identity(), irb6600.chain.lower, irb6600.chain.upper)


def test_euler_convention_of_the_targets():
    r = rotation_from_euler_zyx(0.1, 0.2, 0.3)
    np.testing.assert_allclose(pin.rpy.matrixToRpy(r), [0.1, 0.2, 0.3])


def test_tool0_convention_of_the_irb6600(irb6600):
    """ABB tool0 at all-zero joints: at (1662, 0, 2055) mm, orientation [0.70711, 0, 0.70711,
    0] (x down, z forward); the RAPID tooldata is expressed in it."""
    model = ParametricModel(irb6600.chain)
    frame6 = model.joint_frames(np.zeros(6))[-1]
    tool0 = frame6 * irb6600.flange_T_last_frame.inverse()
    np.testing.assert_allclose(tool0.translation * 1e3, [1662, 0, 2055], atol=1e-9)
    # quaternion [0.70711, 0, 0.70711, 0] is Rot(y, 90 deg): x -> -z (down), z -> +x
    np.testing.assert_allclose(tool0.rotation, [[0, 0, 1], [0, 1, 0], [-1, 0, 0]], atol=1e-12)
    # frame L (T-Mac mount) in tool0 at the nominal geometry: 105.65 mm along z
    flange_T_tool = irb6600.flange_T_last_frame * irb6600.chain.segment_transform(
        6, irb6600.chain.table.nominal())
    np.testing.assert_allclose(flange_T_tool.translation * 1e3, [0, 0, 105.65], atol=1e-9)
