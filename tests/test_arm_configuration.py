"""ABB confdata of robots without the closed form, read from the joint axes
(``calibkit.kinematics.arm_configuration``; review r224 M3: ``correct --robot irb120 --rapid
... --rapid-motion linear`` exited 2 for want of confdata). The checks: the IRB 6600, whose
closed form numbers its branches independently (cfx = branch XOR 1), and for the IRB 120 ABB's
definition applied with plain Pinocchio to the URDF."""

from __future__ import annotations

import csv
import functools
import math
import re

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.io.parameters_csv import format_parameters
from calibkit.kinematics.abb_confdata import confdata_of
from calibkit.kinematics.arm_configuration import ArmConfiguration, confdata_reader
from calibkit.kinematics.configuration import branch_flags, branch_quantities
from calibkit.kinematics.screw_ik import ScrewIk
from calibkit.model.parametric import ParametricModel

BOUNDARY = 1e-6  # joint vectors this near a boundary (m, sine) are left out of the checks


def test_the_axes_give_the_closed_forms_configuration_on_the_irb6600():
    """On 3000 random IRB 6600 joint vectors the quantities read from the axes equal the
    closed form's (wrist centre x in frame 1, sin(phi3 + psi), sin(phi5)) to 1e-12, so the
    flags and branches agree; and every closed-form solution of 200 random poses, on all 8
    branches, gets cfx = its branch XOR 1 and the quadrants of its own joints."""
    robot = ck.load_robot("irb6600")
    reader = ArmConfiguration.of(robot.chain)
    ik = robot.closed_form_ik
    rng = np.random.default_rng(24)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (3000, 6))
    for q in joints:
        np.testing.assert_allclose(reader.quantities(q), branch_quantities(ik, q), atol=1e-12)
        assert reader.flags(q) == branch_flags(ik, q)
    model = ParametricModel(robot.chain)
    seen = set()
    for q in rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (200, 6)):
        for solution in ik.solve(model.fk(q), near=q):
            if solution.wrist_singular:
                continue
            assert reader.confdata(solution.q) == confdata_of(solution.q, solution.branch)
            assert reader.confdata(solution.q).cfx == solution.branch ^ 1
            seen.add(solution.branch)
    assert seen == set(range(8))


@functools.cache
def _irb120_urdf_model() -> tuple[pin.Model, pin.Data]:
    """Plain Pinocchio's model of the IRB 120's URDF (read once: 9 ms a time)."""
    model = pin.buildModelFromUrdf(str(ck.load_robot("irb120").urdf_path))
    return model, model.createData()


def irb120_confdata(q) -> tuple[int, int, int, int]:
    """ABB's confdata of IRB 120 joints by its definition, on plain Pinocchio of the URDF:
    quarter turns of axes 1, 4, 6; cfx = 4 (wrist centre, the origin of joint_5 where axes 4,
    5, 6 meet, behind axis 1: x < 0 in joint_1's frame) + 2 (on the other side of the lower
    arm's line, joint_2 to joint_3, than at q = 0) + (axis 5 < 0)."""
    model, data = _irb120_urdf_model()

    def frames(qq):
        pin.forwardKinematics(model, data, np.asarray(qq, dtype=float))
        return [data.oMi[model.getJointId(f"joint_{k}")].copy() for k in (1, 2, 3, 5)]

    def side(f):
        first, second, third, wrist = f
        return np.cross(third.translation - second.translation,
                        wrist.translation - third.translation) @ second.rotation[:, 1]

    here = frames(q)
    in_front = here[0].actInv(here[3].translation)[0]
    lower_arm = side(here) * np.sign(side(frames(np.zeros(6))))
    quarters = [math.floor(math.degrees(q[k]) / 90.0) for k in (0, 3, 5)]
    near_boundary = min(abs(in_front), abs(lower_arm) / 0.27 / 0.31, abs(math.sin(q[4])))
    return (*quarters, 4 * int(in_front < 0) + 2 * int(lower_arm < 0) + int(q[4] < 0)), \
        near_boundary


def test_irb120_confdata_is_abbs_definition_on_plain_pinocchio():
    """The IRB 120's confdata from its axes equals ABB's definition computed with plain
    Pinocchio (wrist centre from the URDF's joint origins) on 2000 random joint vectors, all
    8 cfx among them; the axes 4, 5, 6 of the URDF meet at joint_5's origin (the wrist
    centre used)."""
    robot = ck.load_robot("irb120")
    reader = confdata_reader(robot)
    assert reader is not None and confdata_reader(ck.load_robot("irb6600")) is None
    assert confdata_reader(ck.load_robot("ur5")) is None  # not ABB
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    data = model.createData()
    rng = np.random.default_rng(120)
    cfx_seen = set()
    for q in rng.uniform(robot.chain.lower, robot.chain.upper, (2000, 6)):
        expected, margin = irb120_confdata(q)
        if margin < BOUNDARY:
            continue
        got = reader.confdata(q)
        assert (got.cf1, got.cf4, got.cf6, got.cfx) == expected, q
        cfx_seen.add(got.cfx)
        pin.forwardKinematics(model, data, q)
        wrist = data.oMi[model.getJointId("joint_5")].translation
        for k in (4, 6):
            placement = data.oMi[model.getJointId(f"joint_{k}")]
            offset = wrist - placement.translation
            axis = placement.rotation[:, 0]
            assert np.linalg.norm(offset - axis * (axis @ offset)) < 1e-12
    assert cfx_seen == set(range(8))
    # ABB's zero position (upper arm up, forearm forward), axis 5 turned +30 deg: cfx 0
    q = np.radians([100.0, 0.0, 0.0, -30.0, 30.0, 200.0])
    assert reader.confdata(q).rapid() == "[1,-1,2,0]"


def _cell(tmp_path):
    """A calibrated IRB 120 (tool and two joint offsets changed), targets its calibrated
    model reaches at random joints ``joints``, and the parameters file."""
    robot = ck.load_robot("irb120")
    table = robot.chain.table
    values = table.nominal().copy()
    for name, value in (("tool_x", 0.012), ("tool_z", 0.1), ("tool_ry", -0.2)):
        values[table.index(name)] = value
    values[[i for i, n in enumerate(table.names) if n.startswith("theta")][1]] += 2e-3
    parameters = tmp_path / "parameters.csv"
    parameters.write_text(format_parameters(table, values))
    joints = np.random.default_rng(5).uniform(0.7 * robot.chain.lower,
                                              0.7 * robot.chain.upper, (8, 6))
    calibrated = ParametricModel(robot.chain, values)
    return robot, values, parameters, joints, [calibrated.fk(q) for q in joints]


def _write(path, header, rows):
    path.write_text(header + "\n" + "".join(",".join(map(str, r)) + "\n" for r in rows))
    return path


def _pose_cells(pose: pin.SE3) -> list[float]:
    return [*(1e3 * pose.translation), *pin.rpy.matrixToRpy(pose.rotation)]


def _read(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def test_irb120_robtargets_carry_the_corrected_joints_confdata(tmp_path, capsys):
    """correct --robot irb120 --rapid --rapid-motion linear writes MoveL robtargets (it exited
    2): each robtarget's confdata and the CSV's cf1..cfx are ABB's definition (plain
    Pinocchio) of the corrected joints, the robtarget pose the nominal FK at them, and of
    the nominal arm's solutions of that pose the one with that confdata is those joints."""
    robot, values, parameters, joints, targets = _cell(tmp_path)
    targets_path = _write(tmp_path / "t.csv", "x,y,z,gx,gy,gz",
                          [_pose_cells(t) for t in targets])
    seeds = _write(tmp_path / "s.csv", "q1,q2,q3,q4,q5,q6", joints)
    out, mod = tmp_path / "c.csv", tmp_path / "T.mod"
    status = main(["correct", "--robot", "irb120", "--parameters", str(parameters),
                   "--targets", str(targets_path), "--seed-joints", str(seeds), "--rapid",
                   str(mod), "--rapid-motion", "linear", "--out", str(out)])
    assert status == 0, capsys.readouterr().err
    rows = _read(out)
    text = mod.read_text()
    found = re.findall(r"CONST robtarget (\w+):=\[\[([^\]]*)\],\[[^\]]*\],\[([^\]]*)\],", text)
    assert len(found) == len(rows) == len(joints)
    nominal = ParametricModel(robot.chain)
    for row, (name, xyz, conf) in zip(rows, found):
        q = np.array([float(row[f"q{k}"]) for k in range(1, 7)])
        expected, margin = irb120_confdata(q)
        assert margin > BOUNDARY
        assert tuple(int(v) for v in conf.split(",")) == expected
        assert tuple(int(row[c]) for c in ("cf1", "cf4", "cf6", "cfx")) == expected
        assert f"MoveL {name}," in text
        np.testing.assert_allclose([float(v) for v in xyz.split(",")],
                                   1e3 * nominal.fk(q).translation, atol=1e-3)
        assert row["branch"] == "-1"
        # what a nominal controller does with it: of the nominal arm's solutions of the
        # robtarget's pose, the one of its confdata is the corrected joints
        matching = [s for s in robot.screw_ik.solve(nominal.fk(q), near=q)
                    if irb120_confdata(s)[0] == expected]
        assert len(matching) == 1
        np.testing.assert_allclose(matching[0], q, atol=1e-7)


def test_irb120_targets_asking_for_confdata_are_solved_in_it(tmp_path, capsys):
    """Targets with cf1..cfx columns and no seeds (refused before): for each target a
    configuration other than the one it was made in, taken from the nominal arm's analytic
    solutions of the *calibrated* arm (exact: its axes are still a spherical wrist's; ABB's
    definition on plain Pinocchio); the corrected joints are that solution (1e-7 rad), in
    the configuration asked, and reach the target to 1e-9 m. A configuration the pose has no
    solution in is refused as unreachable; --branch and a 'branch' column are refused."""
    robot, values, parameters, joints, targets = _cell(tmp_path)
    exact = ScrewIk.of(robot.chain, values)
    rows, asked = [], []
    for k, (q, target) in enumerate(zip(joints, targets)):
        own = irb120_confdata(q)[0]
        others = [s for s in exact.solve(target)
                  if irb120_confdata(s)[0][3] != own[3] and irb120_confdata(s)[1] > 1e-3]
        assert others, k
        pick = irb120_confdata(others[k % len(others)])[0]
        asked.append((pick, others[k % len(others)]))
        rows.append([*_pose_cells(target), *pick])
    header = "x,y,z,gx,gy,gz,cf1,cf4,cf6,cfx"
    targets_path = _write(tmp_path / "t.csv", header, rows)
    out = tmp_path / "c.csv"
    base = ["correct", "--robot", "irb120", "--parameters", str(parameters), "--out", str(out)]
    status = main([*base, "--targets", str(targets_path)])
    assert status == 0, capsys.readouterr().err
    calibrated = ParametricModel(robot.chain, values)
    for row, (pick, nominal_q), target in zip(_read(out), asked, targets):
        q = np.array([float(row[f"q{k}"]) for k in range(1, 7)])
        assert irb120_confdata(q)[0] == pick
        assert tuple(int(row[c]) for c in ("cf1", "cf4", "cf6", "cfx")) == pick
        assert np.linalg.norm(calibrated.fk(q).translation - target.translation) < 1e-9
        np.testing.assert_allclose(q, nominal_q, atol=1e-7)
    # the pose of row 0 asked in a configuration the arm has no solution in (within the
    # limits widened by 0.2 rad, more than --max-jump's 10 deg)
    missing = [c for c in range(8) if all(
        irb120_confdata(s)[0][3] != c for s in exact.solve(targets[0], limit_margin_rad=0.2))]
    assert missing
    bad = rows[0][:6] + [*asked[0][0][:3], missing[0]]
    status = main([*base, "--targets", str(_write(tmp_path / "b.csv", header, [bad]))])
    err = capsys.readouterr().err
    assert status == 3 and "row 0 (line 2) unreachable" in err and f"cfx {missing[0]}" in err, err
    # ... and with the seed the pose was made at (another configuration): the solutions
    # from it keep its configuration, refused as a configuration change
    own = irb120_confdata(joints[0])[0]
    bad = rows[0][:6] + [*own[:3], missing[0]]
    seed = _write(tmp_path / "s0.csv", "q1,q2,q3,q4,q5,q6", joints[:1])
    status = main([*base, "--targets", str(_write(tmp_path / "b.csv", header, [bad])),
                   "--seed-joints", str(seed)])
    err = capsys.readouterr().err
    assert status == 3 and f"changed (cfx {missing[0]} asked, {own[3]} found)" in err, err
    plain = _write(tmp_path / "p.csv", "x,y,z,gx,gy,gz", [r[:6] for r in rows])
    seeds = _write(tmp_path / "s.csv", "q1,q2,q3,q4,q5,q6", joints)
    status = main([*base, "--targets", str(plain), "--branch", "0", "--seed-joints",
                   str(seeds)])
    err = capsys.readouterr().err
    assert status == 2 and "no branch numbers" in err and "cf1,cf4,cf6,cfx" in err
    with_branch = _write(tmp_path / "tb.csv", header + ",branch", [r + [0] for r in rows])
    status = main([*base, "--targets", str(with_branch)])
    err = capsys.readouterr().err
    assert status == 2 and "drop column 'branch'" in err and "cf1,cf4,cf6,cfx" in err


@pytest.mark.parametrize("spec", ["ur5"])
def test_confdata_columns_stay_refused_for_robots_without_abb_axes(spec, tmp_path, capsys):
    """A non-ABB robot without the closed form still refuses cf1..cfx (no confdata)."""
    robot = ck.load_robot(spec)
    parameters = tmp_path / "parameters.csv"
    parameters.write_text(format_parameters(robot.chain.table, robot.chain.table.nominal()))
    pose = ParametricModel(robot.chain).fk(np.full(6, 0.3))
    targets = _write(tmp_path / "t.csv", "x,y,z,gx,gy,gz,cf1,cf4,cf6,cfx",
                     [[*_pose_cells(pose), 0, 0, 0, 0]])
    status = main(["correct", "--robot", spec, "--parameters", str(parameters), "--targets",
                   str(targets), "--out", str(tmp_path / "c.csv")])
    err = capsys.readouterr().err
    assert status == 2 and "no closed-form IK" in err and "cf1,cf4,cf6,cfx" not in err
