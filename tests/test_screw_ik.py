"""Analytic IK from the joint axes (calibkit/kinematics/screw_ik.py) of the UR and the
spherical-wrist families, checked against the thesis's closed form of the IRB 6600, against
a brute-force numerical search, and on a UR arm written in odd URDF frame conventions; and
the numerical IK of such arms, which now finds every configuration."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.kinematics.inverse import inverse_kinematics
from calibkit.kinematics.numerical import solve_numerical_ik
from calibkit.kinematics.screw_ik import ScrewFamily, ScrewIk
from calibkit.model.parametric import ParametricModel
from tests.helpers import six_axis_urdf


def wrapped(delta):
    return (np.asarray(delta) + math.pi) % (2 * math.pi) - math.pi


def same_sets(first, second):
    """Whether two lists of joint vectors are the same configurations (modulo 2 pi)."""
    return len(first) == len(second) and all(
        any(np.max(np.abs(wrapped(a - b))) < 1e-7 for b in second) for a in first)


def one_per_turn(solutions):
    """The first of each group of joint vectors that are one configuration modulo 2 pi
    (ik lists each whole turn inside the limits as a row of its own)."""
    kept = []
    for q in solutions:
        if not any(np.max(np.abs(wrapped(q - k))) < 1e-7 for k in kept):
            kept.append(q)
    return kept


def reaches(model, q, target, tol=1e-9):
    return np.linalg.norm(pin.log6(model.fk(q).actInv(target)).vector) < tol


def brute_force(model, target, lower, upper, rng, starts=150):
    """Distinct configurations numerical IK reaches from many random starts."""
    found = []
    for start in rng.uniform(lower, upper, (starts, 6)):
        result = solve_numerical_ik(model, target, start)
        if result.converged and result.within_limits and not any(
                np.max(np.abs(wrapped(result.q - q))) < 1e-6 for q in found):
            found.append(result.q)
    return found


def test_the_irb6600_has_the_same_solutions_as_the_thesis_closed_form():
    """A second formulation: the thesis's Eq. 3.24-3.44 (SphericalWristIk) and the joint
    axes' subproblems give the same solutions, pose by pose."""
    robot = ck.load_robot("irb6600")
    screw = ScrewIk.of(robot.chain)
    assert screw is not None and screw.family is ScrewFamily.SPHERICAL_WRIST
    model = ParametricModel(robot.chain)
    rng = np.random.default_rng(3)
    lower, upper = robot.chain.joints.sampling_bounds()
    counts = set()
    for q in rng.uniform(lower, upper, (60, 6)):
        target = model.fk(q)
        thesis = [s.q for s in robot.closed_form_ik.solve(target)]
        ours = screw.solve(target)
        assert same_sets(ours, thesis)
        assert any(np.max(np.abs(wrapped(s - q))) < 1e-7 for s in ours)
        counts.add(len(ours))
    assert max(counts) == 8


@pytest.mark.parametrize("name, family", [("ur5", ScrewFamily.UR), ("ur10", ScrewFamily.UR),
                                          ("irb120", ScrewFamily.SPHERICAL_WRIST)])
def test_every_solution_reaches_the_pose_and_the_posed_joints_are_among_them(name, family):
    robot = ck.load_robot(name)
    screw = ScrewIk.of(robot.chain)
    assert screw is not None and screw.family is family
    model = ParametricModel(robot.chain)
    rng = np.random.default_rng(5)
    lower, upper = robot.chain.joints.sampling_bounds()
    counts = []
    for q in rng.uniform(lower, upper, (80, 6)):
        target = model.fk(q)
        solutions = screw.solve(target, near=q)
        assert all(reaches(model, s, target) for s in solutions)
        assert any(np.max(np.abs(s - q)) < 1e-7 for s in solutions)  # near q: q itself
        counts.append(len(solutions))
    assert max(counts) == 8


@pytest.mark.parametrize("name", ["ur5", "irb120"])
def test_as_many_configurations_as_a_brute_force_search(name):
    robot = ck.load_robot(name)
    model = ParametricModel(robot.chain)
    rng = np.random.default_rng(8)
    lower, upper = robot.chain.joints.sampling_bounds()
    for q in rng.uniform(lower, upper, (3, 6)):
        target = model.fk(q)
        assert same_sets(robot.screw_ik.solve(target),
                         brute_force(model, target, lower, upper, rng))


def ur_urdf_in_odd_frames(rng) -> str:
    """A UR5-sized arm (standard DH d1, a2, a3, d4, d5, d6) whose every link frame is turned
    by a random rotation (axes along anything but z, origins with rpy) and whose joints 3, 4
    and 6 turn the other way (axes 3 and 4 anti-parallel to axis 2)."""
    dh = [(0.089159, 0.0, math.pi / 2), (0.0, -0.425, 0.0), (0.0, -0.39225, 0.0),
          (0.10915, 0.0, math.pi / 2), (0.09465, 0.0, -math.pi / 2), (0.0823, 0.0, 0.0)]
    turns = [pin.SE3.Identity()] + [pin.SE3(pin.exp3(rng.normal(0, 2, 3)), np.zeros(3))
                                    for _ in range(6)]
    parts = ['<robot name="odd_ur"><link name="base"/>']
    for k in range(7):
        if k == 0:
            origin = pin.SE3.Identity()
        else:
            d, a, alpha = dh[k - 1]
            origin = pin.SE3(np.eye(3), np.array([0.0, 0.0, d])) * pin.SE3(
                np.eye(3), np.array([a, 0.0, 0.0])) * pin.SE3(pin.exp3(np.array([alpha, 0, 0])),
                                                              np.zeros(3))
        placement = turns[k].inverse() * origin * turns[k + 1] if k < 6 else \
            turns[k].inverse() * origin
        xyz = " ".join(f"{v:.17g}" for v in placement.translation)
        rpy = " ".join(f"{v:.17g}" for v in pin.rpy.matrixToRpy(placement.rotation))
        parent = "base" if k == 0 else f"l{k}"
        if k < 6:
            sign = -1.0 if k in (2, 3, 5) else 1.0  # joints 3, 4, 6 turn the other way
            axis = " ".join(f"{v:.17g}" for v in
                            turns[k + 1].rotation.T @ np.array([0, 0, sign]))
            parts.append(f'<link name="l{k + 1}"/><joint name="j{k + 1}" type="revolute">'
                         f'<parent link="{parent}"/><child link="l{k + 1}"/>'
                         f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>'
                         '<limit lower="-6.28" upper="6.28" effort="1" velocity="1"/></joint>')
        else:
            parts.append(f'<link name="tool"/><joint name="jt" type="fixed"><parent '
                         f'link="{parent}"/><child link="tool"/>'
                         f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>')
    return "".join(parts) + "</robot>"


def test_a_ur_arm_in_odd_urdf_frames_is_solved(tmp_path):
    rng = np.random.default_rng(13)
    path = tmp_path / "odd_ur.urdf"
    path.write_text(ur_urdf_in_odd_frames(rng))
    robot = ck.load_robot(str(path), base="base", tip="tool")
    assert robot.closed_form_ik is None and robot.screw_ik.family is ScrewFamily.UR
    pinocchio_model = pin.buildModelFromUrdf(str(path))  # FK independent of calibkit
    data = pinocchio_model.createData()
    tool = pinocchio_model.getFrameId("tool")
    counts = []
    for q in rng.uniform(-math.pi, math.pi, (40, 6)):
        pin.framesForwardKinematics(pinocchio_model, data, q)
        target = pin.SE3(data.oMf[tool])
        solutions = robot.screw_ik.solve(target, near=q)
        for s in solutions:
            pin.framesForwardKinematics(pinocchio_model, data, s)
            assert np.linalg.norm(pin.log6(data.oMf[tool].actInv(target)).vector) < 1e-9
        assert any(np.max(np.abs(s - q)) < 1e-7 for s in solutions)
        counts.append(len(solutions))
    assert max(counts) == 8


def test_other_structures_have_none(tmp_path):
    assert ScrewIk.of(ck.load_robot("panda").chain) is None  # seven joints
    path = tmp_path / "arm.urdf"  # joints 2 and 3 parallel; 4, 5, 6 not meeting
    path.write_text(six_axis_urdf())
    assert ck.load_robot(str(path), base="base_link", tip="tool").screw_ik is None


def test_numerical_ik_of_a_calibrated_ur5_finds_every_configuration():
    """From the analytic solutions of the nominal arm: the 24 random starts alone missed one
    of the 8 configurations of this calibrated UR5's first pose; a brute-force search of 150
    starts agrees with every count. Configurations 2 pi apart are one here (ik lists each
    turn inside the limits: tests/test_inverse_kinematics.py)."""
    robot = ck.load_robot("ur5")
    rng = np.random.default_rng(11)
    lower, upper = robot.chain.joints.sampling_bounds()
    values = robot.chain.table.nominal() + rng.normal(0.0, 1e-3, len(robot.chain.table))
    model = ParametricModel(robot.chain, values)
    without = replace(robot, screw_ik=None)
    missed = 0
    for q in rng.uniform(lower, upper, (5, 6)):
        target = model.fk(q)
        found = [s for _, s in inverse_kinematics(robot, model, target)]
        assert all(reaches(model, s, target, tol=1.5e-9) for s in found)  # 1e-9 m and rad
        configurations = one_per_turn(found)
        assert same_sets(configurations, brute_force(model, target, lower, upper, rng))
        missed += len(configurations) - len(one_per_turn(
            [s for _, s in inverse_kinematics(without, model, target)]))
    assert missed >= 1
