"""``calibkit correct``: compensated joint targets that keep each target's arm configuration,
the safety checks (limits, configuration, jump), and the RAPID module."""

from __future__ import annotations

import csv
import math
import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import minimize, minimize_scalar
from scipy.spatial.transform import Rotation

from calibkit.cli import main
from calibkit.errors import InputError, InvalidOption, NumericalError
from calibkit.export.rapid import RapidSettings, rapid_module_text
from calibkit.geometry import rotation_from_euler_zyx
from calibkit.identification.problem import ParameterSpace
from calibkit.io.parameters_csv import format_parameters
from calibkit.kinematics.abb_confdata import confdata_of
from calibkit.kinematics.configuration import branch_of
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot
from tests.helpers import random_joints, table_5_1_robot

LIMITS_DEG = [(-180, 180), (-65, 85), (-180, 70), (-300, 300), (-120, 120), (-360, 360)]


def pose_line(pose: pin.SE3) -> str:
    gx, gy, gz = pin.rpy.matrixToRpy(pose.rotation)
    return ",".join(repr(float(v)) for v in [*(pose.translation * 1e3), gx, gy, gz])


def write_targets(path, poses, extra_header="", extra=None):
    lines = ["x,y,z,gx,gy,gz" + extra_header]
    for i, pose in enumerate(poses):
        lines.append(pose_line(pose) + ("" if extra is None else extra[i]))
    path.write_text("\n".join(lines) + "\n")
    return path


def write_joints(path, joints):
    lines = ["q1,q2,q3,q4,q5,q6"] + [",".join(repr(float(v)) for v in q) for q in joints]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def setup(irb6600, tmp_path_factory):
    """Desired poses that the actual (Table 5.1) robot reaches at known joints ``joints``,
    two of them with joint 6 past +-180 deg (ranges wider than one turn)."""
    folder = tmp_path_factory.mktemp("correct")
    space = ParameterSpace.build(irb6600.chain)
    actual_values = table_5_1_robot(space)
    (folder / "parameters.csv").write_text(format_parameters(space.table, actual_values))
    actual = ParametricModel(irb6600.chain, actual_values)
    joints = random_joints(irb6600.chain, 12, np.random.default_rng(70), fraction=0.6)
    joints[0, 5], joints[1, 5] = 4.4, -4.0
    targets = [actual.fk(q) for q in joints]
    write_targets(folder / "targets.csv", targets)
    ik = irb6600.closed_form_ik
    branches = [branch_of(ik, q) for q in joints]
    write_targets(folder / "branch.csv", targets, ",branch", [f",{b}" for b in branches])
    confdata = [confdata_of(q, b) for q, b in zip(joints, branches)]
    write_targets(folder / "confdata.csv", targets, ",cf1,cf4,cf6,cfx",
                  [f",{c.cf1},{c.cf4},{c.cf6},{c.cfx}" for c in confdata])
    return folder, actual, targets, joints, branches, confdata


def read(path):
    with open(path) as stream:
        return list(csv.DictReader(stream))


def joints_of(rows):
    return np.array([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])


def run(capsys, *args):
    status = main([str(a) for a in args])
    return status, capsys.readouterr().err


def correct(folder, targets, out, *extra):
    return ["correct", "--parameters", folder / "parameters.csv", "--targets", targets,
            "--out", out, *extra]


def wrapped(a: np.ndarray) -> np.ndarray:
    return np.angle(np.exp(1j * a))


def test_targets_without_a_configuration_are_refused(setup, tmp_path, capsys):
    folder = setup[0]
    out = tmp_path / "c.csv"
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out))
    assert status == 2 and not out.exists()
    assert "--seed-joints" in err and "--branch" in err and "'branch'" in err and "cfx" in err


def test_branch_column_keeps_each_targets_configuration(setup, irb6600, tmp_path, capsys):
    folder, actual, targets, joints, branches, _ = setup
    assert len(set(branches)) >= 4  # not all on branch 0
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, folder / "branch.csv", out))
    assert status == 0, err
    rows = read(out)
    assert [int(r["pose"]) for r in rows] == list(range(12))
    assert [int(r["branch"]) for r in rows] == branches
    q = joints_of(rows)
    # the actual robot reaches each target on its branch at the known joints only (a branch
    # gives no turn: q4 and q6 modulo 2 pi)
    np.testing.assert_allclose(wrapped(q - joints), 0, atol=1e-7)
    nominal = ParametricModel(irb6600.chain)
    corrected, uncorrected = [], []
    for row, qi, target in zip(rows, q, targets):
        reached = actual.fk(qi)
        assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 1e-9
        corrected.append(np.linalg.norm(reached.translation - target.translation))
        try:  # the nominal-model controller would go to the branch's nominal IK solution
            q_nominal = irb6600.closed_form_ik.solve(target, near=qi)
        except NumericalError:  # out of the nominal arm's reach: it cannot even try
            q_nominal = []
        if q_nominal:
            q_nominal = min(q_nominal, key=lambda s: np.linalg.norm(s.q - qi)).q
            uncorrected.append(np.linalg.norm(actual.fk(q_nominal).translation
                                              - target.translation))
        # the "fake" Cartesian target is the nominal FK of the corrected joints
        fake = [float(row[c]) for c in ("x_nominal", "y_nominal", "z_nominal")]
        np.testing.assert_allclose(fake, nominal.fk(qi).translation * 1e3, atol=1e-9)
    assert len(uncorrected) >= 8
    assert min(uncorrected) > 1e-3 and max(corrected) < 1e-9  # mm of miss vs none


def test_confdata_columns_choose_the_branch_and_the_turns(setup, tmp_path, capsys):
    folder, _, _, joints, branches, confdata = setup
    assert abs(joints[0, 5]) > np.pi and abs(joints[1, 5]) > np.pi
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, folder / "confdata.csv", out))
    assert status == 0, err
    rows = read(out)
    np.testing.assert_allclose(joints_of(rows), joints, atol=1e-7)  # turns included
    assert [int(r["branch"]) for r in rows] == branches
    assert [tuple(int(r[c]) for c in ("cf1", "cf4", "cf6", "cfx")) for r in rows] == \
        [(c.cf1, c.cf4, c.cf6, c.cfx) for c in confdata]


def test_seeds_keep_the_seeds_configuration_within_the_jump(setup, tmp_path, capsys):
    folder, _, _, joints, branches, _ = setup
    seeds = write_joints(tmp_path / "seeds.csv", joints + 0.01)
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out,
                                       "--seed-joints", seeds))
    assert status == 0, err
    rows = read(out)
    np.testing.assert_allclose(joints_of(rows), joints, atol=1e-7)
    assert [int(r["branch"]) for r in rows] == branches
    # a seed 17 deg away on joint 1 (same configuration) is a jump
    far = joints.copy()
    far[5, 0] += 0.3
    write_joints(seeds, far)
    out = tmp_path / "far.csv"
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out,
                                       "--seed-joints", seeds))
    assert status == 3 and not out.exists()
    assert "1 of 12 target(s)" in err and "row 5 (line 7) jump: q1 moved -17.2 deg" in err
    assert "--max-jump" in err and "singularity" not in err
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out,
                                       "--seed-joints", seeds, "--max-jump", 20))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), joints, atol=1e-7)


def test_every_jump_is_listed_in_one_shortened_line(setup, tmp_path, capsys):
    folder, _, _, joints, _, _ = setup
    seeds = write_joints(tmp_path / "seeds.csv", joints + 1e-3)
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out,
                                       "--seed-joints", seeds, "--max-jump", 0.01))
    assert status == 3 and not out.exists()
    assert err.count("\n") == 1 and "12 of 12 target(s)" in err
    assert "row 7 (line 9) jump" in err and "row 8 " not in err and "; and 4 more" in err


@pytest.fixture(scope="module")
def actual(setup):
    return setup[1]


def actual_wrist_singularity(actual, q):
    """q5 where the actual arm's axes 4 and 6 align (its Jacobian's smallest singular value
    vanishes): its deviations (theta5, alpha5, ...) move it off q5 = 0."""
    def smallest_singular_value(q5):
        qq = q.copy()
        qq[4] = q5
        jacobian = pin.computeFrameJacobian(actual.model, actual.data, qq, actual.tip_id,
                                            pin.LOCAL)
        return np.linalg.svd(jacobian, compute_uv=False)[-1]
    found = minimize_scalar(smallest_singular_value, bounds=(-0.02, 0.02), method="bounded",
                            options={"xatol": 1e-12})
    assert found.fun < 1e-9
    return found.x


def test_wrist_singularity_keeps_the_seeds_q4(setup, actual, irb6600, tmp_path, capsys):
    """At the actual arm's wrist singularity only q4 + q6 is defined: the compensated joints
    keep the seed's q4 (the actual robot reaches the target there exactly, while the nominal
    closed form starts 2.5 rad away in q4); near it (q5 = 1 deg) the seed's wrist side and q4
    are kept too."""
    folder = setup[0]
    q = np.array([[0.3, 0.2, -0.5, 1.0, 0.0, -0.4], [-0.4, 0.1, -0.3, -2.0, 0.017, 0.6]])
    q[0, 4] = actual_wrist_singularity(actual, q[0])
    targets = write_targets(tmp_path / "t.csv", [actual.fk(qi) for qi in q])
    seeds = write_joints(tmp_path / "seeds.csv", q)
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, targets, out, "--seed-joints", seeds))
    assert status == 0, err
    found = joints_of(read(out))
    np.testing.assert_allclose(found, q, atol=1e-7)
    # the other wrist branch, asked explicitly: q5 changes sign and q4 turns over
    other = branch_of(irb6600.closed_form_ik, q[1]) ^ 1
    targets = write_targets(tmp_path / "t1.csv", [actual.fk(q[1])], ",branch", [f",{other}"])
    status, err = run(capsys, *correct(folder, targets, out))
    assert status == 0, err
    flipped = joints_of(read(out))[0]
    assert flipped[4] < 0 and abs(wrapped(flipped[3] - q[1, 3])) > np.pi / 2
    reached = actual.fk(flipped)
    assert np.linalg.norm(reached.translation - actual.fk(q[1]).translation) < 1e-9


@pytest.mark.parametrize("q5_deg", [0.0, 0.06, 0.6])
def test_a_jump_at_the_wrist_singularity_is_named_as_one(setup, actual, irb6600, q5_deg,
                                                         tmp_path, capsys):
    """Near q5 = 0 the nominal closed form and the calibrated arm split q4 + q6 differently:
    the refusal names the singularity (axes 4 and 6 of the nominal solution as many degrees
    apart as its q5, the closed form's) beside the jumps; a larger --max-jump, as it
    advises, takes the calibrated arm's turns (which reach the target), and seeds that hold
    the target's own joints give those."""
    q = np.array([[0.3, 0.2, -0.5, 1.0, math.radians(q5_deg), -0.4]])
    ik = irb6600.closed_form_ik
    targets = write_targets(tmp_path / "t.csv", [actual.fk(q[0])], ",branch",
                            [f",{branch_of(ik, q[0])}"])
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(setup[0], targets, out))
    assert status == 3 and not out.exists()
    assert "jump: q4 moved" in err and "jump: q6 moved" in err
    reference = re.search(r"q4 moved \S+ deg from the nominal solution of the branch "
                          r"\((\S+) deg", err)
    q4_reference = math.radians(float(reference.group(1)))
    solutions = [s.q for s in ik.solve(actual.fk(q[0]))
                 if abs(wrapped(s.q[3] - q4_reference)) < 1e-5]
    assert len(solutions) == 1, err
    stated = re.search(r"singularity: q4 and q6 turn about lines (\S+) deg apart", err)
    assert stated is not None, err
    assert float(stated.group(1)) == pytest.approx(abs(math.degrees(solutions[0][4])), rel=0.05)
    assert "move the target off it, or raise --max-jump where those turns are safe" in err
    status, err = run(capsys, *correct(setup[0], targets, out, "--max-jump", 180))
    assert status == 0, err
    reached = actual.fk(joints_of(read(out))[0])
    assert np.linalg.norm(pin.log6(reached.actInv(actual.fk(q[0]))).vector) < 1e-6
    seeds = write_joints(tmp_path / "seeds.csv", q)
    status, err = run(capsys, *correct(setup[0], targets, out, "--seed-joints", seeds))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), q, atol=1e-7)


def test_aligned_axes_are_those_of_a_wrist_at_its_singularity(irb6600):
    """Axes 4 and 6 of the nominal IRB 6600 meet at the wrist centre, as many degrees apart
    as q5: aligned up to the 5 deg limit, not beyond; a jump of other joints is no
    singularity."""
    from calibkit.workflows.correct import aligned_axes

    nominal = ParametricModel(irb6600.chain)
    for q5_deg, expected in ((0.0, True), (2.0, True), (4.9, True), (5.1, False), (30, False)):
        frames = nominal.joint_frames(np.array([0.3, 0.2, -0.5, 1.0, math.radians(q5_deg),
                                                -0.4]))
        found = aligned_axes(frames, [3, 5])
        assert (found is not None) == expected, q5_deg
        if found is not None:
            assert found[:2] == (3, 5)
            assert math.degrees(found[2]) == pytest.approx(q5_deg, abs=1e-9)
        # the same line with its axis pointing the other way (a URDF's -z joint)
        flipped = list(frames)
        flipped[5] = frames[5] * pin.SE3(pin.exp3(np.array([math.pi, 0.0, 0.0])), np.zeros(3))
        if found is None:
            assert aligned_axes(flipped, [3, 5]) is None
        else:
            assert aligned_axes(flipped, [3, 5]) == pytest.approx(found)
        assert aligned_axes(frames, [0, 1, 2]) is None  # parallel 2 and 3, 1.2 m apart
    # two parallel axes 425 mm apart, one tilted by 1 urad in their plane (the lines meet,
    # far out); and joints 1 and 4 of an IRB 120 3.7 deg apart, 319 mm from one line
    apart = [pin.SE3.Identity(), pin.SE3(pin.exp3(np.array([0.0, 1e-6, 0.0])),
                                         np.array([0.425, 0.0, 0.0]))]
    assert aligned_axes(apart, [0, 1]) is None
    # axes 2 deg apart passing 10 mm from each other where the joints are: no singularity;
    # crossing there: one
    for gap, expected in ((0.01, None), (0.0, (0, 1, math.radians(2.0)))):
        skew = [pin.SE3.Identity(), pin.SE3(pin.exp3(np.array([math.radians(2.0), 0.0, 0.0])),
                                            np.array([gap, 0.0, 0.2]))]
        assert aligned_axes(skew, [0, 1]) == (None if expected is None
                                              else pytest.approx(expected)), gap
    irb120 = ParametricModel(load_robot("irb120").chain)
    frames = irb120.joint_frames(np.array([1.882, 1.48, 0.155, -1.421, 1.125, -1.73]))
    assert np.linalg.norm(np.cross(frames[3].translation - frames[0].translation,
                                   frames[0].rotation[:, 2])) > 0.3
    assert aligned_axes(frames, [0, 3]) is None


def test_joints_past_their_limits_are_listed(setup, actual, irb6600, tmp_path, capsys):
    """Targets whose compensated q5 ends just past its limit (the actual robot reaches them
    only there) are errors naming each; one just inside passes."""
    folder = setup[0]
    q = np.array([[0.3, 0.2, -0.5, 1.0, math.radians(119.9), -0.4],
                  [0.3, 0.2, -0.5, 1.0, math.radians(120.15), -0.4],
                  [-0.2, 0.3, -0.2, -1.0, math.radians(-120.05), 0.4],
                  [0.1, 0.1, 0.1, 0.1, 0.5, 0.1],
                  [0.3, -0.2, 0.2, 1.0, math.radians(120.5), -0.4]])
    ik = irb6600.closed_form_ik
    targets = write_targets(tmp_path / "t.csv", [actual.fk(qi) for qi in q], ",branch",
                            [f",{branch_of(ik, qi)}" for qi in q])
    out, mod = tmp_path / "corrected.csv", tmp_path / "t.mod"
    status, err = run(capsys, *correct(folder, targets, out, "--rapid", mod))
    assert status == 3 and not out.exists() and not mod.exists()
    assert "3 of 5 target(s)" in err
    assert "row 1 (line 3) limit: q5 = 120.1500 deg, 0.15 deg above its upper limit" in err
    assert "row 2 (line 4) limit: q5 = -120.0500 deg, 0.05 deg below its lower limit" in err
    assert "row 4 (line 6) limit: q5 = 120.5000 deg, 0.5 deg above its upper limit" in err
    assert "row 0 " not in err and "row 3 " not in err
    write_targets(targets, [actual.fk(qi) for qi in q[[0, 3]]], ",branch",
                  [f",{branch_of(ik, qi)}" for qi in q[[0, 3]]])
    status, err = run(capsys, *correct(folder, targets, out))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), q[[0, 3]], atol=1e-7)


def test_stretched_arm_keeps_the_asked_elbow(setup, actual, irb6600, tmp_path, capsys,
                                             monkeypatch):
    """Targets 1.7 deg either side of the stretched arm, beyond the nominal arm's reach (its
    closed form clamps them onto the stretched line): each comes out on its asked elbow.
    Without the start nudged toward the asked elbow the numerical IK slides onto the other
    one, and the configuration check refuses that instead of writing it."""
    folder = setup[0]
    ik = irb6600.closed_form_ik
    psi = np.arctan2(ik.d4, ik.a4)
    q = np.array([[0.2, 0.4, -psi + d, 0.3, 0.6, 0.2] for d in (0.03, -0.03)])
    with pytest.raises(NumericalError, match="out of reach"):
        ik.solve(actual.fk(q[1]))
    branches = [branch_of(ik, qi) for qi in q]
    assert branches[0] ^ branches[1] == 2  # the two elbows
    targets = write_targets(tmp_path / "t.csv", [actual.fk(qi) for qi in q], ",branch",
                            [f",{b}" for b in branches])
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, targets, out))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), q, atol=1e-7)
    out.unlink()
    monkeypatch.setattr("calibkit.kinematics.configuration.ELBOW_NUDGES_RAD", ())
    status, err = run(capsys, *correct(folder, targets, out))
    assert status == 3 and not out.exists()
    assert (f"1 of 2 target(s) have no safe compensated solution: row 1 (line 3) "
            f"configuration: elbow changed (branch {branches[1]} asked, {branches[1] ^ 2} "
            "found)") in err


def test_targets_none_of_which_is_reachable_are_asked_about_their_frame(setup, tmp_path,
                                                                         capsys):
    """Robot-frame targets moved 3 m (as a tracker frame's are): every one is out of reach,
    and the refusal asks whether they are in the calibration's frame (review r219 F6: it
    named the reach or a singularity only). One unreachable target among reachable ones is
    not asked about."""
    folder, _, targets = setup[:3]
    moved = [pin.SE3(t.rotation, t.translation + np.array([3.0, -1.0, 0.5])) for t in targets]
    path = write_targets(tmp_path / "far.csv", moved, ",branch", [",0"] * len(moved))
    status, err = run(capsys, *correct(folder, path, tmp_path / "c.csv"))
    assert status == 3 and not (tmp_path / "c.csv").exists()
    assert f"{len(moved)} of {len(moved)} target(s) have no safe" in err
    assert "none of the targets is reachable: are they in the frame" in err
    one_far = write_targets(tmp_path / "one.csv", [moved[0], *targets[1:3]], ",branch",
                            [",0"] * 3)
    status, err = run(capsys, *correct(folder, one_far, tmp_path / "c.csv"))
    assert status == 3 and "of 3 target(s)" in err and "none of the targets" not in err


def test_confdata_quadrant_that_the_branch_cannot_take_is_refused(setup, tmp_path, capsys):
    folder, _, targets, joints, _, confdata = setup
    cells = [f",{c.cf1},{c.cf4},{c.cf6},{c.cfx}" for c in confdata]
    wrong = confdata[3]
    cells[3] = f",{wrong.cf1},{wrong.cf4 + 2},{wrong.cf6},{wrong.cfx}"  # q4 half a turn off
    path = write_targets(tmp_path / "t.csv", targets, ",cf1,cf4,cf6,cfx", cells)
    status, err = run(capsys, *correct(folder, path, tmp_path / "c.csv"))
    assert status == 3
    assert (f"1 of 12 target(s) have no safe compensated solution: row 3 (line 5) "
            f"configuration: q4 = {np.degrees(joints[3, 3]):.4f} deg outside quadrant cf4 = "
            f"{wrong.cf4 + 2}") in err


def test_robot_without_closed_form_needs_seeds(ur5, tmp_path, capsys):
    model = ParametricModel(ur5.chain)
    q = random_joints(ur5.chain, 4, np.random.default_rng(3), fraction=0.5)
    values = ur5.chain.table.nominal().copy()
    values[3] += 1e-3  # a slightly different arm
    parameters = tmp_path / "parameters.csv"
    parameters.write_text(format_parameters(ur5.chain.table, values))
    targets = write_targets(tmp_path / "t.csv", [model.fk(qi) for qi in q])
    out = tmp_path / "c.csv"
    base = ["correct", "--robot", "ur5", "--parameters", parameters, "--targets", targets,
            "--out", out]
    status, err = run(capsys, *base)
    assert status == 2 and "no closed-form IK" in err and "--seed-joints" in err
    seeds = write_joints(tmp_path / "s.csv", q)
    status, err = run(capsys, *base, "--branch", 0, "--seed-joints", seeds)
    assert status == 2 and "no branch numbers" in err
    status, err = run(capsys, *base, "--seed-joints", seeds, "--rapid", tmp_path / "x.mod")
    assert status == 2 and "ABB" in err and not out.exists()
    status, err = run(capsys, *base, "--seed-joints", seeds)
    assert status == 0, err
    rows = read(out)
    assert [r["branch"] for r in rows] == ["-1"] * 4 and "cfx" not in rows[0]
    reached = ParametricModel(ur5.chain, values)
    for row, target in zip(joints_of(rows), [model.fk(qi) for qi in q]):
        assert np.linalg.norm(reached.fk(row).translation - target.translation) < 1e-9


def test_bad_configuration_columns(setup, tmp_path, capsys):
    folder, _, targets, _, _, _ = setup
    out = tmp_path / "c.csv"
    cases = [
        (",branch", [",8"] + [",0"] * 11, "line 2, column 'branch': expected an integer in 0..7"),
        (",branch", [",x"] * 12, "column 'branch'"),
        (",cf1,cf4,cf6", [",0,0,0"] * 12, "missing cfx"),
        (",cf1,cf4,cf6,cfx", [",0,0,0,0"] * 11 + [",0,0.5,0,0"],
         "line 13, column 'cf4': expected an integer"),
        (",branch,cfx", [",0,1"] * 12, "confdata needs the four columns cf1, cf4, cf6, cfx; "
         "missing cf1, cf4, cf6"),
    ]
    for header, cells, message in cases:
        path = write_targets(tmp_path / "t.csv", targets, header, cells)
        status, err = run(capsys, *correct(folder, path, out))
        assert status == 2 and message in err, (header, err)
    status, err = run(capsys, *correct(folder, folder / "branch.csv", out, "--branch", 1))
    assert status == 2 and "--branch" in err
    assert not out.exists()


def test_corrects_own_output_read_back_through_fk_is_a_targets_file(setup, tmp_path, capsys):
    """correct writes branch and confdata; fk keeps them beside the poses it adds. Read as
    targets, that file gives the same joints again (both columns agree); a row whose branch
    is not its confdata's is refused, on its line."""
    folder, _, _, joints, branches, _ = setup
    first, reached = tmp_path / "c.csv", tmp_path / "reached.csv"
    assert run(capsys, *correct(folder, folder / "confdata.csv", first))[0] == 0
    status, err = run(capsys, "fk", "--parameters", folder / "parameters.csv", "--joints",
                      first, "--out", reached)
    assert status == 0, err
    again = tmp_path / "again.csv"
    status, err = run(capsys, *correct(folder, reached, again))
    assert status == 0, err
    rows = read(again)
    np.testing.assert_allclose(joints_of(rows), joints, atol=1e-7)
    assert [int(r["branch"]) for r in rows] == branches
    lines = reached.read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[3].split(",")
    other = (int(cells[header.index("branch")]) + 1) % 8
    cells[header.index("branch")] = str(other)
    lines[3] = ",".join(cells)
    edited = tmp_path / "edited.csv"
    edited.write_text("\n".join(lines) + "\n")
    status, err = run(capsys, *correct(folder, edited, tmp_path / "x.csv"))
    assert status == 2 and f"line 4, column 'branch': branch {other} is not the branch of " \
        "the row's confdata" in err
    assert not (tmp_path / "x.csv").exists()


def test_implausible_target_positions_name_the_length_unit(setup, tmp_path, capsys):
    folder, _, targets, _, _, _ = setup
    out = tmp_path / "c.csv"
    # metres written where millimetres are read, and millimetres read as metres
    metres = tmp_path / "m.csv"
    lines = (folder / "branch.csv").read_text().splitlines()
    for i in range(1, len(lines)):
        cells = lines[i].split(",")
        lines[i] = ",".join([repr(float(v) / 1000) for v in cells[:3]] + cells[3:])
    metres.write_text("\n".join(lines) + "\n")
    status, err = run(capsys, *correct(folder, metres, out))
    assert status == 2 and "--length-unit (mm)" in err and "inside the robot" in err
    status, err = run(capsys, *correct(folder, folder / "branch.csv", out,
                                       "--length-unit", "m"))
    assert status == 2 and "--length-unit (m)" in err and "line 2" in err
    assert not out.exists()
    status, err = run(capsys, "ik", "--poses", metres, "--out", out)
    assert status == 2 and "--length-unit (mm)" in err and not out.exists()
    status, err = run(capsys, *correct(folder, metres, out, "--length-unit", "m"))
    assert status == 0, err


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


def test_rapid_module(setup, tmp_path, capsys):
    folder = setup[0]
    paths = []
    for k in range(2):
        mod = tmp_path / f"targets{k}.mod"
        status, err = run(capsys, *correct(folder, folder / "confdata.csv",
                                           tmp_path / f"c{k}.csv", "--rapid", mod))
        assert status == 0, err
        paths.append(mod)
    text = paths[0].read_text()
    values = check_rapid(text)
    assert len(values) == 12
    rows = read(tmp_path / "c0.csv")
    np.testing.assert_allclose(np.radians(values), joints_of(rows), atol=1e-6)
    assert paths[0].read_bytes() == paths[1].read_bytes()
    # each jointtarget carries its configuration as a comment
    for i, row in enumerate(rows, start=1):
        conf = ",".join(row[c] for c in ("cf1", "cf4", "cf6", "cfx"))
        assert (f"  ! JointTarget_{i}: target row {i - 1}, branch {row['branch']}, confdata "
                f"[{conf}]\n  CONST jointtarget JointTarget_{i}:=") in text


def test_rapid_tooldata_quaternion_is_w_x_y_z():
    """A rotated tool: RAPID's orient is [w, x, y, z]; scipy gives [x, y, z, w]."""
    rotation = Rotation.from_rotvec([0.3, -0.5, 0.8])
    flange_T_tool = pin.SE3(rotation.as_matrix(), np.array([0.01, -0.02, 0.3]))
    text = rapid_module_text(np.zeros((1, 6)), flange_T_tool, np.full(6, -1.0), np.full(6, 1.0))
    tool = re.search(r"PERS tooldata \w+:=\[TRUE,\[\[([^\]]*)\],\[([^\]]*)\]\],", text)
    x, y, z, w = rotation.as_quat()
    expected = np.array([w, x, y, z]) * np.sign(w)
    np.testing.assert_allclose([float(v) for v in tool.group(2).split(",")], expected,
                               atol=1e-8)
    np.testing.assert_allclose([float(v) for v in tool.group(1).split(",")], [10, -20, 300])


def test_bad_targets(setup, tmp_path, capsys):
    folder = setup[0]
    bad = tmp_path / "nan.csv"
    bad.write_text("x,y,z,gx,gy,gz,branch\n1800,0,2000,nan,0,0,0\n")
    mod = tmp_path / "x.mod"
    status, err = run(capsys, *correct(folder, bad, tmp_path / "x.csv", "--rapid", mod))
    assert status == 2 and "line 2, column 'gx'" in err and not mod.exists()
    far = tmp_path / "far.csv"
    far.write_text((folder / "branch.csv").read_text() + "9000,0,0,0,0,0,0\n")
    status, err = run(capsys, *correct(folder, far, tmp_path / "x.csv", "--rapid", mod))
    assert status == 3
    assert "1 of 13 target(s)" in err and "row 12 (line 14) unreachable" in err
    assert not mod.exists() and not (tmp_path / "x.csv").exists()


def test_rapid_rejects_joints_outside_the_controller_limits(irb6600):
    q = np.zeros((1, 6))
    q[0, 1] = np.radians(100)  # joint 2 beyond +85 deg
    with pytest.raises(InputError, match="joint 2 = 100.000 deg is outside"):
        rapid_module_text(q, pin.SE3.Identity(), irb6600.chain.lower, irb6600.chain.upper)


def test_rapid_refuses_joints_that_are_not_numbers_and_names_too_long(irb6600):
    q = np.zeros((1, 6))
    q[0, 3] = np.nan  # inside no limit, and no comparison with one says so
    with pytest.raises(InputError, match="target 0: joint 4 is nan, not a finite angle"):
        rapid_module_text(q, pin.SE3.Identity(), irb6600.chain.lower, irb6600.chain.upper)
    # 31 characters and '1' is a name; with 10 targets the last is 33 characters long
    settings = RapidSettings(target_prefix="T" * 31)
    rapid_module_text(np.zeros((9, 6)), pin.SE3.Identity(), irb6600.chain.lower,
                      irb6600.chain.upper, settings)
    with pytest.raises(InvalidOption, match="at most 30 characters for 10 targets"):
        rapid_module_text(np.zeros((10, 6)), pin.SE3.Identity(), irb6600.chain.lower,
                          irb6600.chain.upper, settings)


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


def _five_joint_ur5(ur5):
    """A 5-joint chain (a UR5 up to wrist 2), its calibrated values (joint 3 tilted by 3
    mrad: its tool poses moved off the nominal arm's) and two joint rows."""
    import calibkit as ck

    robot = ck.load_robot(str(ur5.urdf_path), base="base_link", tip="wrist_2_link")
    assert robot.chain.n_joints == 5
    values = robot.chain.table.nominal().copy()
    values[robot.chain.table.index("alpha3")] += 3e-3
    joints = np.array([[0.3, -1.0, 1.2, -0.5, 0.7], [-0.6, -1.4, 0.9, 0.4, -0.3]])
    return robot, values, joints


def _pose_and_unreachable_turn(robot, q):
    """The nominal tool pose at ``q`` and the axis (tool frame) about which no joint motion
    keeping the tool point turns the tool there: the left null space of the orientation
    Jacobian in the null space of the position Jacobian."""
    nominal = ParametricModel(robot.chain)
    pose = nominal.fk(q)
    local = nominal.local_jacobian(q)
    null_space = np.linalg.svd(pose.rotation @ local[:3])[2][3:].T  # keeping the tool point
    return pose, np.linalg.svd(local[3:] @ null_space)[0][:, 2]


def test_a_five_joint_arm_gets_best_fits_of_nominal_poses(ur5):
    """A 5-joint arm reaches a 5-dimensional set of tool poses, which the calibration moves:
    a nominal pose is off the calibrated arm's (full-pose IK had refused it). Its correction
    is the best fit: the calibrated tool point on the target's position, the orientation the
    nearest the target's among the joints that keep it there, as scipy's SLSQP (constrained
    minimisation, another method) finds it; a warning names the rows. The calibrated arm's
    own poses are reached exactly, without a warning."""
    import calibkit as ck

    robot, values, joints = _five_joint_ur5(ur5)
    nominal_poses = ck.forward_kinematics(robot, joints)
    with pytest.warns(ck.CalibkitWarning, match=r"2 of the 2 targets \(rows, 0-based, 0, 1\) "
                      r"are best fits: the 5-joint calibrated arm reaches their tool point"):
        fits = ck.correct(robot, values, nominal_poses, seeds=joints)
    calibrated = ParametricModel(robot.chain, values)
    for fit, target, seed in zip(fits, nominal_poses, joints):
        reached = calibrated.fk(fit.q)
        assert np.linalg.norm(reached.translation - target.translation) < 1e-9
        miss = np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation))
        assert fit.rotation_error_rad == pytest.approx(miss, rel=1e-9)
        assert 1e-4 < miss < 5e-3  # the 3 mrad tilt shows, as a miss of milliradians

        def squared_miss_mrad2(q, target=target):
            miss_mrad = pin.log3(calibrated.fk(q).rotation.T @ target.rotation) * 1e3
            return float(np.sum(miss_mrad ** 2))

        def position_error_mm(q, target=target):
            return (calibrated.fk(q).translation - target.translation) * 1e3

        best = minimize(squared_miss_mrad2, seed, method="SLSQP", options={"ftol": 1e-12},
                        constraints=[{"type": "eq", "fun": position_error_mm}])
        assert best.success and np.max(np.abs(position_error_mm(best.x))) < 1e-6
        assert fit.rotation_error_rad * 1e3 == pytest.approx(math.sqrt(best.fun), rel=1e-6)
        np.testing.assert_allclose(fit.q, best.x, atol=1e-6)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ck.CalibkitWarning)
        reached = ck.correct(robot, values, ck.forward_kinematics(robot, joints, values),
                             seeds=joints)
    np.testing.assert_allclose([c.q for c in reached], joints, atol=1e-8)
    assert max(c.rotation_error_rad for c in reached) < 1e-9


def test_a_five_joint_arms_target_of_an_orientation_it_does_not_reach_is_refused(ur5):
    """A nominal pose turned by 50 mrad about the one axis the 5-joint arm cannot turn its
    tool about there (the left null space of the orientation Jacobian in the null space of
    the position Jacobian): the best fit misses it by about as much and is refused, naming
    the miss; turned by 2 mrad, it is a best fit missing by about 2 mrad more or less."""
    import calibkit as ck

    robot, values, joints = _five_joint_ur5(ur5)
    pose, axis = _pose_and_unreachable_turn(robot, joints[0])
    turned = pose * pin.SE3(pin.exp3(0.05 * axis), np.zeros(3))
    with pytest.raises(ck.UnsafeTargets, match=r"its orientation misses the target's by "
                       r"(4[5-9]|5[0-5])\.?\d* mrad at best, and the nominal arm's by over "
                       "10 mrad too"):
        ck.correct(robot, values, [turned], seeds=joints[:1])
    beyond = pin.SE3(pose.rotation, pose.translation * 3.0)  # the tool point out of reach
    with pytest.raises(ck.UnsafeTargets, match="the tool point-first solve on the calibrated "
                       "model did not converge"):
        ck.correct(robot, values, [beyond], seeds=joints[:1])
    slightly = pose * pin.SE3(pin.exp3(2e-3 * axis), np.zeros(3))
    with pytest.warns(ck.CalibkitWarning, match="best fits"):
        fit, = ck.correct(robot, values, [slightly], seeds=joints[:1])
    assert 1e-4 < fit.rotation_error_rad < 5e-3


# a 5R arm (axes z, y, y, y, x) with a tool offset and turn: its best fits of targets turned
# 50 mrad off what it reaches lie where the orientation barely changes along one motion that
# keeps the tool point
ARM5_URDF = """<robot name="arm5"><link name="base_link"/>
<link name="l1"/><joint name="a1" type="revolute"><parent link="base_link"/><child link="l1"/>
<origin xyz="0 0 0.45"/><axis xyz="0 0 1"/>
<limit lower="-3.05" upper="3.05" effort="1" velocity="1"/></joint>
<link name="l2"/><joint name="a2" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0.25 0 0.3"/><axis xyz="0 1 0"/>
<limit lower="-1.2" upper="1.5" effort="1" velocity="1"/></joint>
<link name="l3"/><joint name="a3" type="revolute"><parent link="l2"/><child link="l3"/>
<origin xyz="0 0 1.1"/><axis xyz="0 1 0"/>
<limit lower="-2.4" upper="1.1" effort="1" velocity="1"/></joint>
<link name="l4"/><joint name="a4" type="revolute"><parent link="l3"/><child link="l4"/>
<origin xyz="1.2 0 0.12"/><axis xyz="0 1 0"/>
<limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
<link name="l5"/><joint name="a5" type="revolute"><parent link="l4"/><child link="l5"/>
<origin xyz="0.18 0 0"/><axis xyz="1 0 0"/>
<limit lower="-3.14" upper="3.14" effort="1" velocity="1"/></joint>
<link name="tool"/><joint name="tool_joint" type="fixed"><parent link="l5"/><child link="tool"/>
<origin xyz="0.17 0.03 -0.06" rpy="0.1 -0.2 0.05"/></joint></robot>"""


def test_a_five_joint_arms_target_turned_off_its_reach_is_a_best_fit_not_out_of_reach(
        tmp_path):
    """A 5R arm's calibrated pose turned 50 mrad about the tool's x axis: the tool point is
    reached from the seed (the pose's own joints), the orientation best missing by 8.3 mrad.
    The position-first solve's full steps had swung the tool point over millimetres without
    settling (``correct`` said "did not converge ... 14 mm from the target"); now it is the
    best fit that scipy's SLSQP (constrained minimisation of the orientation miss with the
    tool point held, joints within 0.5 rad of the seed) finds, warned of as one."""
    import calibkit as ck

    path = tmp_path / "arm5.urdf"
    path.write_text(ARM5_URDF)
    robot = ck.load_robot(str(path), base="base_link", tip="tool")
    values = robot.chain.table.nominal().copy()
    for name, deviation in (("alpha3", -2e-3), ("alpha4", -2e-3), ("beta3", -1.3e-3),
                            ("a5", 1.2e-3)):
        values[robot.chain.table.index(name)] += deviation
    calibrated = ParametricModel(robot.chain, values)
    seed = np.array([2.8535, 1.3486, -1.5437, 0.5631, -0.8786])
    target = calibrated.fk(seed) * pin.SE3(pin.exp3(np.array([0.05, 0.0, 0.0])), np.zeros(3))
    with pytest.warns(ck.CalibkitWarning, match=r"1 of the 1 targets \(row, 0-based, 0\) are "
                      "best fits"):
        fit, = ck.correct(robot, values, [target], seeds=[seed])
    reached = calibrated.fk(fit.q)
    assert np.linalg.norm(reached.translation - target.translation) < 1e-9
    assert fit.rotation_error_rad == pytest.approx(
        np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)), rel=1e-9)

    def squared_miss_mrad2(q):
        return float(np.sum((pin.log3(calibrated.fk(q).rotation.T @ target.rotation)
                             * 1e3) ** 2))

    def position_error_mm(q):
        return (calibrated.fk(q).translation - target.translation) * 1e3

    best = minimize(squared_miss_mrad2, seed, method="SLSQP",
                    bounds=[(v - 0.5, v + 0.5) for v in seed],
                    options={"ftol": 1e-14, "maxiter": 500},
                    constraints=[{"type": "eq", "fun": position_error_mm}])
    assert best.success and np.max(np.abs(position_error_mm(best.x))) < 1e-6
    assert 5.0 < math.sqrt(best.fun) < 10.0  # a best fit under the 10 mrad limit
    assert fit.rotation_error_rad * 1e3 == pytest.approx(math.sqrt(best.fun), rel=1e-6)
    np.testing.assert_allclose(fit.q, best.x, atol=1e-5)
    # from a seed 0.1 mrad off on every joint (the tool point 0.1 mm away): the controlled
    # pass, not a polish at the seed, brings it to the best fit (from 1 mrad off the full
    # steps never come within 1 mm and the solve fails, as it did before 0.2.21)
    from calibkit.kinematics.numerical import solve_position_first_ik

    off = solve_position_first_ik(calibrated, target, seed + 1e-4)
    assert off.converged and off.position_error_m < 1e-9
    assert off.rotation_error_rad * 1e3 == pytest.approx(math.sqrt(best.fun), rel=1e-6)


def test_a_three_joint_arms_nominal_pose_is_a_best_fit_past_10_mrad(ur5):
    """A 3-joint arm (a UR5 up to its forearm) cannot choose its tool orientation: keeping
    the tool point, the calibration (joint 2 tilted by 3 mrad) turns the tool by 17.6 mrad at
    one nominal pose. That miss is the calibration's, not the target's (the nominal arm
    reaches the pose): a best fit, warned of, not refused."""
    import calibkit as ck

    robot = ck.load_robot(str(ur5.urdf_path), base="base_link", tip="forearm_link")
    values = robot.chain.table.nominal().copy()
    values[robot.chain.table.index("alpha2")] += 3e-3
    joints = np.array([[0.3, -1.0, 1.2], [-0.6, -1.4, 0.9]])
    poses = ck.forward_kinematics(robot, joints)
    with pytest.warns(ck.CalibkitWarning, match="the 3-joint calibrated arm reaches their "
                      "tool point, not their orientation, missed by up to 17.6 mrad"):
        fits = ck.correct(robot, values, poses, seeds=joints)
    calibrated = ParametricModel(robot.chain, values)
    for fit, target in zip(fits, poses):
        reached = calibrated.fk(fit.q)
        assert np.linalg.norm(reached.translation - target.translation) < 1e-9
        assert fit.rotation_error_rad == pytest.approx(
            np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)), rel=1e-9)
    assert fits[1].rotation_error_rad > 0.01


def test_ik_of_a_five_joint_arm_finds_a_best_fit_per_nominal_configuration(ur5):
    """Without seeds, ik of the calibrated 5-joint arm finds, at poses away from singularities
    (the position Jacobian's smallest singular value over 0.01 m), one best fit near each of
    the nominal arm's solutions and no other: the position-first solve from some of the 24
    starts ends in local optima missing the orientation by 35-490 mrad, where the nominal
    arm's own fit misses by as much (they had been kept as further solutions, the nominal
    arm's fit from the start being another configuration's)."""
    import calibkit as ck
    from calibkit.kinematics.numerical import orientation_miss_rad

    robot, values, _ = _five_joint_ur5(ur5)
    nominal = ParametricModel(robot.chain)
    calibrated = ParametricModel(robot.chain, values)
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = np.random.default_rng(1).uniform(lower, upper, (10, 5))
    checked = 0
    for q, pose in zip(joints, ck.forward_kinematics(robot, joints)):
        position_jacobian = nominal.fk(q).rotation @ nominal.local_jacobian(q)[:3]
        if np.linalg.svd(position_jacobian)[1][-1] < 0.01:
            continue
        checked += 1
        exact = [s for _, s in ck.inverse_kinematics(robot, pose)]
        with pytest.warns(ck.CalibkitWarning, match="best fits"):
            fits = [s for _, s in ck.inverse_kinematics(robot, pose, values)]
        assert len(fits) == len(exact) >= 2
        for fit in fits:
            nearest = min(np.max(np.abs(np.angle(np.exp(1j * (fit - e))))) for e in exact)
            assert nearest < 0.05
            assert orientation_miss_rad(calibrated, pose, fit) < 0.01
    assert checked >= 8


def test_ik_of_a_five_joint_arm_gives_the_best_fits_correct_gives(ur5, tmp_path, capsys):
    """ik of a 5-joint arm, in Python and on the command line, finds the best fits of nominal
    poses (it had found no solution): the joints correct finds, and a warning naming them;
    a pose of an orientation the arm does not reach (50 mrad about the axis it cannot turn
    about) has no solution, and the message says what is reached."""
    import calibkit as ck

    robot, values, joints = _five_joint_ur5(ur5)
    poses = ck.forward_kinematics(robot, joints)
    with pytest.warns(ck.CalibkitWarning):
        corrected = [c.q for c in ck.correct(robot, values, poses, seeds=joints)]
    with pytest.warns(ck.CalibkitWarning, match=r"1 of the 1 solutions \(solution 0\) are "
                      "best fits: the 5-joint calibrated arm reaches their tool point"):
        (branch, q), = ck.inverse_kinematics(robot, poses[0], values, seed=joints[0])
    assert branch == -1
    np.testing.assert_allclose(q, corrected[0], atol=1e-9)
    pose, axis = _pose_and_unreachable_turn(robot, joints[0])
    with pytest.raises(ck.NumericalError, match="the tool point to 1e-9 m, the orientation "
                       "within 10 mrad, or as near as the nominal arm gets: a 5-joint arm "
                       "reaches a 5-dimensional set"):
        ck.inverse_kinematics(robot, pose * pin.SE3(pin.exp3(0.05 * axis), np.zeros(3)),
                              values, seed=joints[0])
    parameters = tmp_path / "parameters.csv"
    parameters.write_text(format_parameters(robot.chain.table, values))
    arm = ["--robot", ur5.urdf_path, "--base", "base_link", "--tip", "wrist_2_link"]
    seeds = tmp_path / "seeds.csv"
    seeds.write_text("q1,q2,q3,q4,q5\n" + "".join(",".join(repr(float(v)) for v in q) + "\n"
                                                  for q in joints))
    status, err = run(capsys, "ik", *arm, "--parameters", parameters, "--poses",
                      write_targets(tmp_path / "poses.csv", poses), "--seed-joints", seeds,
                      "--out", tmp_path / "ik.csv")
    assert status == 0, err
    assert "2 of the 2 solutions (on lines 2, 3) are best fits" in err
    written = read(tmp_path / "ik.csv")
    solved = np.array([[float(r[f"q{k}"]) for k in range(1, 6)] for r in written])
    np.testing.assert_allclose(solved, corrected, atol=1e-9)
    # each row says how far it is from its pose on the calibrated arm (the last columns)
    assert list(written[0])[-3:] == ["position_error_mm", "rotation_error_mrad",
                                     "configuration"]
    calibrated = ParametricModel(robot.chain, values)
    for row, q, pose in zip(written, solved, poses):
        reached = calibrated.fk(q)
        assert float(row["position_error_mm"]) == pytest.approx(
            np.linalg.norm(reached.translation - pose.translation) * 1e3, abs=1e-9)
        assert float(row["rotation_error_mrad"]) == pytest.approx(
            np.linalg.norm(pin.log3(reached.rotation.T @ pose.rotation)) * 1e3, rel=1e-9)
        assert 0.1 < float(row["rotation_error_mrad"]) < 5  # best fits: milliradians
    with pytest.warns(ck.CalibkitWarning):
        solution, = ck.inverse_kinematics(robot, poses[1], values, seed=joints[1])
    branch, q = solution  # still the (branch, q) pair, with its errors
    assert solution.rotation_error_rad * 1e3 == pytest.approx(
        float(written[1]["rotation_error_mrad"]), rel=1e-9)
    assert solution.position_error_m < 1e-9 and solution.q is q and solution.branch == -1


def test_rapid_of_the_irb120_is_in_abbs_tool0():
    """The built-in IRB 120 (ROS-Industrial: joints = ABB axis angles, tool0 = ABB's tool0)
    writes RAPID (it was refused as not ABB): the jointtargets are the corrected joints in
    degrees, and the tooldata is the calibrated tool frame in tool0, checked against plain
    Pinocchio on the URDF (FK(q)^-1 * calibrated FK(q) at every target). A UR5 is refused."""
    import calibkit as ck

    irb120 = ck.load_robot("irb120")
    table = irb120.chain.table
    values = table.nominal().copy()
    for name, value in (("tool_x", 0.012), ("tool_y", -0.02), ("tool_z", 0.15),
                        ("tool_rx", 0.3), ("tool_ry", -0.2), ("tool_rz", 1.1)):
        values[table.index(name)] = value
    seeds = np.random.default_rng(4).uniform(0.5 * irb120.chain.lower,
                                             0.5 * irb120.chain.upper, (3, 6))
    targets = ck.forward_kinematics(irb120, seeds, values=values)
    corrections = ck.correct(irb120, values, targets, seeds=seeds)
    with pytest.warns(ck.CalibkitWarning, match="the tooldata's load is the placeholder 1 kg"):
        text = ck.rapid_module(irb120, values, corrections)  # review r222 F6
    joints_deg = check_rapid(text)
    np.testing.assert_allclose(np.radians(joints_deg), [c.q for c in corrections], atol=1e-6)
    model = pin.buildModelFromUrdf(str(irb120.urdf_path))
    data = model.createData()
    tool = re.search(r"PERS tooldata \w+:=\[TRUE,\[\[([^\]]*)\],\[([^\]]*)\]\],", text)
    translation_mm = np.array([float(v) for v in tool.group(1).split(",")])
    w, x, y, z = (float(v) for v in tool.group(2).split(","))
    for q, target in zip(seeds, targets):
        pin.framesForwardKinematics(model, data, q)
        tool0_T_tool = data.oMf[model.getFrameId("tool0")].inverse() * target
        np.testing.assert_allclose(translation_mm, 1e3 * tool0_T_tool.translation, atol=1e-3)
        np.testing.assert_allclose(Rotation.from_quat([x, y, z, w]).as_matrix(),
                                   tool0_T_tool.rotation, atol=1e-5)
    ur5 = ck.load_robot("ur5")
    ur5_values = ur5.chain.table.nominal()
    ur5_q = np.full((1, 6), 0.3)
    ur5_corrections = ck.correct(ur5, ur5_values, ck.forward_kinematics(ur5, ur5_q),
                                 seeds=ur5_q)
    with pytest.raises(InputError, match="only for the built-in irb6600 and irb120, not for "
                                         "robot 'ur5'"):
        ck.rapid_module(ur5, ur5_values, ur5_corrections)


def test_the_nominal_targets_are_written_in_the_length_unit(setup, tmp_path, capsys):
    """correct --length-unit m read targets in metres and wrote x_nominal..z_nominal in mm;
    they follow the files' unit now (the joints are revolute; position_error_mm says mm)."""
    folder, _, targets, _, _, _ = setup
    lines = ["x,y,z,gx,gy,gz,branch"]
    for pose, branch in zip(targets, setup[4]):
        cells = [*pose.translation, *pin.rpy.matrixToRpy(pose.rotation)]
        lines.append(",".join(repr(float(v)) for v in cells) + f",{branch}")
    (tmp_path / "targets_m.csv").write_text("\n".join(lines) + "\n")
    for unit, path in (("m", tmp_path / "targets_m.csv"), ("mm", folder / "branch.csv")):
        assert run(capsys, *correct(folder, path, tmp_path / f"c_{unit}.csv",
                                    "--length-unit", unit))[0] == 0
    in_m, in_mm = read(tmp_path / "c_m.csv"), read(tmp_path / "c_mm.csv")
    for row_m, row_mm in zip(in_m, in_mm):
        for axis in "xyz":
            assert float(row_m[f"{axis}_nominal"]) == pytest.approx(
                float(row_mm[f"{axis}_nominal"]) / 1000.0, rel=1e-9)
        assert float(row_m["position_error_mm"]) == pytest.approx(
            float(row_mm["position_error_mm"]), abs=1e-9)


def test_correct_says_when_the_targets_are_in_the_trackers_frame(tmp_path, capsys):
    """Without --registration (chapter 6 allows leaving it out) the calibration is in the
    tracker's frame and so are the targets correct reads: robot-frame targets came out 1.5 to
    2.7 m off with exit 0. correct warns when parameters.json says the base was identified,
    and not after a registration."""
    examples = Path(__file__).resolve().parents[1] / "examples" / "irb6600"
    assert main(["register", "--guides", str(examples / "guides.csv"), "--out",
                 str(tmp_path / "frame.json")]) == 0
    for frame, warned in (([], True), (["--registration", str(tmp_path / "frame.json")], False)):
        out = tmp_path / ("identified" if warned else "registered")
        assert main(["identify", "--measurements", str(examples / "measurements.csv"), *frame,
                     "--no-report", "--out", str(out)]) == 0
        capsys.readouterr()
        main(["correct", "--parameters", str(out / "parameters.csv"), "--targets",
              str(examples / "targets.csv"), "--out", str(tmp_path / "c.csv")])
        err = capsys.readouterr().err
        assert ("the calibration identified its base (parameters.json: base_frame "
                "identified), so the targets are read in its measurement frame" in err) \
            == warned, err
        # fk writes poses in that frame, ik reads its targets in it
        (tmp_path / "q.csv").write_text("q1,q2,q3,q4,q5,q6\n0.1,0.3,0.2,0.4,-0.5,0.2\n")
        assert main(["fk", "--parameters", str(out / "parameters.csv"), "--joints",
                     str(tmp_path / "q.csv"), "--out", str(tmp_path / "p.csv")]) == 0
        assert main(["ik", "--parameters", str(out / "parameters.csv"), "--poses",
                     str(tmp_path / "p.csv"), "--out", str(tmp_path / "ik.csv")]) == 0
        err = capsys.readouterr().err
        for poses in ("the poses are written", "the targets are read"):
            assert (f"identified), so {poses} in its measurement frame" in err) == warned, err
        # a parameters.csv alone (no parameters.json): its identified base_* rows do not
        # tell a base identified in the tracker's frame from one corrected in the robot's
        # (review pipe216: a registered complete calibration was called the tracker's), so
        # it says it does not know, and what it leaves out (the path as it is: a backtick
        # in it is no option name)
        alone = tmp_path / f"alone`{out.name}`"
        alone.mkdir()
        shutil.copy(out / "parameters.csv", alone / "parameters.csv")
        assert main(["fk", "--parameters", str(alone / "parameters.csv"), "--joints",
                     str(tmp_path / "q.csv"), "--out", str(tmp_path / "p.csv")]) == 0
        err = capsys.readouterr().err
        assert (f"warning: {alone / 'parameters.csv'}: no parameters.json beside it, so "
                "calibkit does not know whether its base_* rows (identified, I) place the "
                "base in the tracker's frame" in err) == warned
        assert ("no predicted_std_mm" in err) == warned
        assert "the calibration identified its base" not in err
        assert "predicted_std_mm" not in (tmp_path / "p.csv").read_text()
        # bad input: the one error line, no warning about poses never written
        (tmp_path / "twice.csv").write_text("q1,q2,q3,q4,q5,q6,x,input_x\n"
                                            "0.1,0.3,0.2,0.4,-0.5,0.2,0,0\n")
        for joints, extra in (("q.csv", ["--payload", "x"]), ("twice.csv", [])):
            assert main(["fk", "--parameters", str(out / "parameters.csv"), "--joints",
                         str(tmp_path / joints), *extra, "--out",
                         str(tmp_path / "p2.csv")]) == 2
            err = capsys.readouterr().err
            assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    # a hand-made file whose base rows are marked I at their nominal values: no base moved
    examples_true = examples / "true_parameters.csv"
    lines = examples_true.read_text().splitlines()
    (tmp_path / "hand.csv").write_text("\n".join([lines[0]] + [line + "I" for line in lines[1:]])
                                       + "\n")
    assert main(["fk", "--parameters", str(tmp_path / "hand.csv"), "--joints",
                 str(tmp_path / "q.csv"), "--out", str(tmp_path / "p3.csv")]) == 0
    assert "identified its base" not in capsys.readouterr().err
    # the complete model with the base known (registered): its base_* rows are I, and the
    # frame is the robot's; alone, the parameters file is not called the tracker's
    registered = tmp_path / "registered_complete"
    assert main(["identify", "--measurements", str(examples / "measurements.csv"),
                 "--registration", str(tmp_path / "frame.json"), "--model", "complete",
                 "--no-report", "--out", str(registered)]) == 0
    alone = tmp_path / "alone_complete"
    alone.mkdir()
    shutil.copy(registered / "parameters.csv", alone / "parameters.csv")
    assert "\nbase_x,mm," in (alone / "parameters.csv").read_text()
    assert (alone / "parameters.csv").read_text().split("\nbase_x,")[1].split("\n")[0] \
        .endswith(",I")
    capsys.readouterr()
    assert main(["fk", "--parameters", str(alone / "parameters.csv"), "--joints",
                 str(tmp_path / "q.csv"), "--out", str(tmp_path / "p4.csv")]) == 0
    err = capsys.readouterr().err
    assert "the calibration identified its base" not in err and "does not know whether" in err


def test_correct_says_that_marker_calibrations_leave_the_tip_frame_nominal(tmp_path, capsys):
    """With marker positions the tip frame's own placement rests on its nominal place
    relative to the markers; a simulated UR5 then missed tip targets with exit 0 and no word.
    correct warns for a parameters file with identified marker rows; not for pose data, nor
    for one x, y, z point (its offset is in the tool: marker rows marked '-'), whose tip
    position is exact. The targets are the calibrated robot's own poses (its frame), so
    every run is corrected."""
    examples = Path(__file__).resolve().parents[1] / "examples"
    joints = {"ur5": "0.1,-1.2,1.1,-1.4,-1.5,0.2", "irb6600": "0.1,0.3,0.2,0.4,-0.5,0.2"}
    for robot, q in joints.items():
        (tmp_path / f"q_{robot}.csv").write_text(f"q1,q2,q3,q4,q5,q6\n{q}\n")
    irb = examples / "irb6600" / "measurements.csv"
    point = tmp_path / "point.csv"  # the IRB 6600's poses as one x, y, z point
    rows = [line.split(",")[:9] for line in irb.read_text().splitlines()]
    point.write_text("\n".join(",".join(r) for r in rows) + "\n")
    for name, robot, data, warned in (("ur5", "ur5", examples / "ur5" / "measurements.csv", True),
                                      ("pose", "irb6600", irb, False),
                                      ("point", "irb6600", point, False)):
        out = tmp_path / name
        assert main(["identify", "--robot", robot, "--measurements", str(data), "--no-report",
                     "--out", str(out)]) == 0
        capsys.readouterr()
        assert main(["fk", "--robot", robot, "--parameters", str(out / "parameters.csv"),
                     "--joints", str(tmp_path / f"q_{robot}.csv"), "--out",
                     str(tmp_path / f"{name}_t.csv")]) == 0
        assert capsys.readouterr().err.count("the poses of the tip frame carry up to that "
                                             "whole error") == warned  # once
        status = main(["correct", "--robot", robot, "--parameters", str(out / "parameters.csv"),
                       "--targets", str(tmp_path / f"{name}_t.csv"), "--seed-joints",
                       str(tmp_path / f"q_{robot}.csv"), "--out",
                       str(tmp_path / f"{name}_c.csv")])
        err = capsys.readouterr().err
        assert status == 0, err
        # once, by the parameters file's name (correct itself says it too, of the covariance)
        assert err.count("calibrated from marker positions, which leave the tip frame's own "
                         "placement") == warned, err
        assert (f"warning: {out / 'parameters.csv'}: calibrated from marker positions"
                in err) == warned, err


def test_a_target_just_past_the_calibrated_reach_says_how_near_it_came(irb6600):
    """The nominal arm reaches the target at its stretched elbow (q3 = -1.3975 rad, where
    joints 2 to 5 are farthest apart); the calibrated forearm is 2 mm shorter. The refusal
    said only that numerical IK did not converge; it now gives the closest miss, under the
    2 mm the arm lacks (the orientation gives a little)."""
    import calibkit as ck  # noqa: PLC0415

    q = np.array([0.3, 0.2, -1.3974633, 0.4, 0.6, 0.1])
    target = ck.forward_kinematics(irb6600, q)[0]
    values = irb6600.chain.table.nominal().copy()
    values[irb6600.chain.table.index("d4")] -= 0.002
    with pytest.raises(ck.UnsafeTargets) as caught:
        ck.correct(irb6600, values, [target], seeds=[q])
    found = re.search(r"\(the closest it came: ([0-9.]+) mm and ([0-9.]+) mrad from the "
                      r"target: past the calibrated arm's reach, or at a singularity\?\)",
                      str(caught.value))
    assert found is not None, str(caught.value)
    assert 1.0 < float(found.group(1)) <= 2.0


@pytest.mark.parametrize("short_m, accepted", [(5e-7, True), (2e-6, False)])
def test_a_target_within_a_micrometre_of_the_reach_is_reached(irb6600, short_m, accepted):
    """The same stretched elbow with the calibrated forearm 0.5 um short: the solve stalls
    0.47 um from the target, under a thousandth of the robot's repeatability, and was
    refused as unreachable; it is a correction now, its miss the calibrated arm's own at the
    joints found (computed here from the FK). 2 um short is still refused."""
    import calibkit as ck  # noqa: PLC0415

    q = np.array([0.3, 0.2, -1.3974633, 0.4, 0.6, 0.1])
    target = ck.forward_kinematics(irb6600, q)[0]
    values = irb6600.chain.table.nominal().copy()
    values[irb6600.chain.table.index("d4")] -= short_m
    if not accepted:
        with pytest.raises(ck.UnsafeTargets, match="the closest it came: 0.00189 mm"):
            ck.correct(irb6600, values, [target], seeds=[q])
        return
    found = ck.correct(irb6600, values, [target], seeds=[q])[0]
    reached = ParametricModel(irb6600.chain, values).fk(found.q)
    miss = pin.log6(reached.actInv(target)).vector
    assert np.linalg.norm(miss[:3]) == pytest.approx(found.position_error_m, rel=1e-6)
    assert found.position_error_m < 1e-6 and found.rotation_error_rad < 1e-6


def test_fks_output_as_targets_is_told_to_be_its_own_seeds(setup, tmp_path, capsys):
    """fk's output holds the joints it computed each pose from: as correct's targets it was
    refused (exit 2) asking for a configuration, those joints unread; the refusal now says
    to give the file as --seed-joints too, and that corrects every target to the joints the
    actual robot reaches them at."""
    folder, _, _, joints, _, _ = setup
    q = write_joints(tmp_path / "q.csv", joints)
    poses = tmp_path / "poses.csv"
    assert main(["fk", "--parameters", str(folder / "parameters.csv"), "--joints", str(q),
                 "--out", str(poses)]) == 0
    capsys.readouterr()
    out = tmp_path / "corrected.csv"
    status, err = run(capsys, *correct(folder, poses, out))
    assert status == 2 and not out.exists() and err.count("\n") == 1
    assert f"{poses}: each target needs its arm configuration, and the targets file has " \
        "joint columns (q1, q2, ...: fk's output?): give it as --seed-joints too" in err
    status, err = run(capsys, *correct(folder, poses, out, "--seed-joints", poses))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), joints, atol=1e-7)
    # a targets file without joint columns: the library's message, naming the file (review
    # r222 hostile 8: it named none)
    unwritten = tmp_path / "unwritten.csv"
    status, err = run(capsys, *correct(folder, folder / "targets.csv", unwritten))
    assert status == 2 and not unwritten.exists()
    assert err == (f"error: {folder / 'targets.csv'}: each target needs its arm "
                   "configuration: give --seed-joints (joint values near each target), a "
                   "'branch' (0..7) or ABB 'cf1,cf4,cf6,cfx' columns in the targets file, or "
                   "one --branch for all targets; calibkit does not choose one\n")


def test_seeds_and_one_branch_together_are_refused(setup, tmp_path, capsys):
    """--seed-joints with --branch: two configuration sources; a seed on another branch had
    failed its target as a configuration change (exit 3, review r222 hostile 8): now exit 2,
    one line, nothing written; the seeds alone correct every target to the joints the actual
    robot reaches them at."""
    folder, _, _, joints, branches, _ = setup
    seeds = write_joints(tmp_path / "seeds.csv", joints)
    out = tmp_path / "corrected.csv"
    other = next(b for b in range(8) if b not in branches)
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out, "--seed-joints",
                                       seeds, "--branch", other))
    assert status == 2 and not out.exists()
    assert err == ("error: give --seed-joints or --branch, not both: each target keeps its "
                   "seed's arm configuration, which one branch for all targets would "
                   "contradict wherever a seed lies on another branch\n")
    status, err = run(capsys, *correct(folder, folder / "targets.csv", out, "--seed-joints",
                                       seeds))
    assert status == 0, err
    np.testing.assert_allclose(joints_of(read(out)), joints, atol=1e-7)


@pytest.mark.parametrize("case", ["", "near_row233_", "near_row390_"])
def test_a_best_fit_that_stalls_is_taken_on_to_the_optimum(case):
    """Targets of a 5-joint arm where the controlled pass of the point-first solve stopped
    short (tests/cases/arm5_stall, reviews r221c and r221d): 2.77 nm off the tool point at
    8.93 mrad (correct had called the target out of reach; SLSQP finds 8.764 mrad), or on
    it at 7.03 and 9.15 mrad where SLSQP finds 4.89 and 4.87. The solve now ends on the tool
    point (1e-9 m) at SLSQP's constrained optimum, computed here independently from the
    seed, to 1e-6 rad; correct reports that miss."""
    import calibkit as ck
    from calibkit.kinematics.compliant import calibrated_model
    from calibkit.kinematics.numerical import solve_position_first_ik

    folder = Path(__file__).resolve().parent / "cases" / "arm5_stall"
    robot = ck.load_robot(str(folder / "arm5.urdf"), "base_link", "tool")
    values = ck.read_parameters(folder / "parameters.csv", robot)
    target = ck.read_targets(folder / f"{case}target.csv", robot).poses[0]
    seed = np.array([float(v) for v in (folder / f"{case}seed.csv").read_text().splitlines()[1]
                     .split(",")])
    model = calibrated_model(robot.chain, values, None)

    def miss(q):
        return float(np.linalg.norm(pin.log3(model.fk(q).rotation.T @ target.rotation)))

    optimum = minimize(
        lambda q: miss(q) ** 2, seed, method="SLSQP", options={"ftol": 1e-16, "maxiter": 400},
        constraints=[{"type": "eq",
                      "fun": lambda q: (model.fk(q).translation - target.translation) * 1e3}])
    best = np.sqrt(optimum.fun)
    assert np.linalg.norm(model.fk(optimum.x).translation - target.translation) < 1e-9
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)  # the best fit's own warning
        [corrected] = ck.correct(robot, values, [target], seeds=seed[None, :])
    for q in (corrected.q, solve_position_first_ik(model, target, seed).q):
        assert np.linalg.norm(model.fk(q).translation - target.translation) < 1e-9
        assert miss(q) == pytest.approx(best, abs=1e-6) and miss(q) < 1e-2
    assert corrected.rotation_error_rad == pytest.approx(miss(corrected.q), rel=1e-9)


@pytest.mark.parametrize("case", ["row6_", "row214_"])
def test_a_best_fits_refusal_asks_the_nominal_arm_in_the_targets_frame(case):
    """r221c's row 6 and r221d's row 214 (tests/cases/arm5_stall): the calibration identified
    its base, so the targets are in the tracker's frame. Past 10 mrad a best fit is refused
    only where the nominal arm misses by as much; that check ran the nominal arm on the
    URDF's base, metres away, never reached the targets, and refused every such fit (row
    214: in the frame, its solve from the fit ended 1.7 mm off the point). With the nominal
    links
    under the identified base (the calibration's base_* and tool_*, computed here) the arm
    misses by under 10 mrad, so the calibrated best fit (over 10 mrad) is accepted."""
    import calibkit as ck
    from calibkit.kinematics.compliant import calibrated_model

    folder = Path(__file__).resolve().parent / "cases" / "arm5_stall"
    robot = ck.load_robot(str(folder / "arm5.urdf"), "base_link", "tool")
    values = ck.read_parameters(folder / "parameters.csv", robot)
    target = ck.read_targets(folder / f"{case}target.csv", robot).poses[0]
    seed = np.array([float(v) for v in (folder / f"{case}seed.csv").read_text()
                     .splitlines()[1].split(",")])
    in_frame = robot.chain.table.nominal().copy()
    for k, name in enumerate(robot.chain.table.names):
        if name.startswith(("base_", "tool_")):
            in_frame[k] = values[k]

    def best_miss(arm_values):
        model = calibrated_model(robot.chain, arm_values, None)

        def miss(q):
            return float(np.linalg.norm(pin.log3(model.fk(q).rotation.T @ target.rotation)))
        result = minimize(lambda q: miss(q) ** 2, seed, method="SLSQP",
                          options={"ftol": 1e-16, "maxiter": 300}, constraints=[{
                              "type": "eq", "fun": lambda q: (model.fk(q).translation
                                                             - target.translation) * 1e3}])
        assert np.linalg.norm(model.fk(result.x).translation - target.translation) < 1e-8
        return np.sqrt(result.fun)

    assert best_miss(in_frame) < 1e-2 < best_miss(values)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)  # the best fit's own warning
        [corrected] = ck.correct(robot, values, [target], seeds=seed[None, :])
    assert corrected.rotation_error_rad > 1e-2
    assert corrected.rotation_error_rad == pytest.approx(best_miss(values), abs=3e-4)


def test_a_marker_calibrations_tip_targets_miss_by_the_unobserved_placement_and_say_so(ur5):
    """Review r223 M2: markers leave the tip frame's own placement relative to them
    unobserved; a tip frame 0.5 mm off its nominal place there sends every corrected target
    0.5 mm off (here exactly: the markers were measured at delta * m from the nominal tip
    frame, so the fit takes delta into the offsets), while predicted_std_m said 0.006 mm,
    and correct warned of nothing. correct and forward_kinematics given the covariance of a
    marker calibration say it, as the RAPID header does; identify's tip-orientation warning
    says it of the position too; a pose calibration's covariance says nothing of it."""
    import calibkit as ck  # noqa: PLC0415
    from calibkit.errors import CalibkitWarning  # noqa: PLC0415
    from calibkit.model.parameter_covariance import ParameterCovariance  # noqa: PLC0415

    joints = ck.candidate_poses(ur5, 30, seed=4).joints
    delta = pin.SE3(np.eye(3), np.array([3e-4, -4e-4, 0.0]))  # the tip frame 0.5 mm off
    markers = np.array([[0.06, 0.0, 0.03], [-0.03, 0.05, 0.03], [-0.03, -0.05, 0.03]])
    data = ck.simulate_measurements(ur5, joints, kind=ck.MeasurementKind.POSITION,
                                    markers_m=[delta.act(m) for m in markers],
                                    sigma_position_m=1e-5, rng=np.random.default_rng(2))
    with pytest.warns(CalibkitWarning) as caught:
        calibration = ck.identify(ur5, data)
    (tip,) = [str(w.message) for w in caught if "do not fix the orientation" in str(w.message)]
    assert "the markers leave its position too at its nominal place" in tip, tip
    q = joints[:5]
    true_tip = [ck.forward_kinematics(ur5, row)[0] * delta for row in q]
    targets = [calibration.base_T_reference.inverse() * pose for pose in true_tip]
    covariance = calibration.parameter_covariance
    assert covariance.markers is not None
    with pytest.warns(CalibkitWarning) as caught:
        corrections = ck.correct(ur5, calibration.chain_values, targets, seeds=q,
                                 covariance=covariance)
    placement = [str(w.message) for w in caught if "tip frame's own placement" in str(w.message)]
    assert placement == [
        "calibrated from marker positions, which leave the tip frame's own placement (along "
        "and about the last joint's axis, and the tool) at its nominal place relative to the "
        "markers: the targets of the tip frame carry up to that whole error (1 mm and 1 mrad "
        "for a last link 1 mm and 1 mrad off), which predicted_std_m leaves out (the "
        "identified parameters' share alone; the markers' own predictions carry no such "
        "error); calibrate from full poses for tip targets"]
    miss = np.array([np.linalg.norm((ck.forward_kinematics(ur5, c.q)[0] * delta).translation
                                    - pose.translation) for c, pose in zip(corrections, true_tip)])
    std = np.array([c.predicted_std_m for c in corrections])
    assert np.all(std < 1e-5) and np.all(np.abs(miss - 5e-4) < 5 * std), (miss, std)
    with pytest.warns(CalibkitWarning, match="the poses of the tip frame carry up to that whole "
                                             "error .* which predicted_position_std leaves out"):
        ck.forward_kinematics(ur5, q, calibration.chain_values, covariance=covariance)
    pose_covariance = ParameterCovariance(("d1",), np.array([[1e-12]]), 1e-5)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        ck.correct(ur5, calibration.chain_values, targets, seeds=q, covariance=pose_covariance)
        ck.forward_kinematics(ur5, q, calibration.chain_values, covariance=pose_covariance)
