"""Any serial URDF arm: UR10 and Panda with joint-placement errors applied to the URDF model
itself (not to calibkit's MDH form), an unknown base, three markers and noise."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.identification.accuracy import rms_per_marker, rms_report
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import CalibrationProblem
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.urdf_chain import UrdfChain
from calibkit.robots import example_robot_data
from calibkit.robots.registry import load_robot
from calibkit.workflows.calibrate import calibrate

SIGMA_M = 0.1e-3
MARKERS_IN_TIP = np.array([[0.06, 0.0, 0.03], [-0.04, 0.05, 0.02], [0.0, -0.07, 0.05]])


def actual_measurements(name: str, rng, count: int) -> tuple[MeasurementSet, MeasurementSet]:
    """Marker positions of a perturbed copy of the URDF's own Pinocchio model."""
    path, base, tip = example_robot_data.urdf(name)
    chain = UrdfChain(path, base, tip)
    model = pin.Model(chain.model)
    for j in range(1, model.njoints):
        twist = np.concatenate([rng.normal(0, 1e-3, 3), rng.normal(0, 2e-3, 3)])
        model.jointPlacements[j] = model.jointPlacements[j] * pin.exp6(twist)
    data = model.createData()
    world_T_base = pin.SE3(pin.exp3(np.array([0.1, -0.2, 1.2])), np.array([1.5, -0.4, 0.3]))
    lower = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    joints = rng.uniform(lower, upper, (2 * count, chain.n_joints))
    positions = np.empty((len(joints), 3, 3))
    for i, q in enumerate(joints):
        pin.framesForwardKinematics(model, data, q)
        base_T_tip = data.oMf[model.getFrameId(base)].actInv(data.oMf[model.getFrameId(tip)])
        placed = world_T_base * base_T_tip
        positions[i] = (MARKERS_IN_TIP @ placed.rotation.T + placed.translation
                        + rng.normal(0, SIGMA_M, (3, 3)))

    def subset(rows):
        n = len(rows)
        return MeasurementSet(f"{name} simulated", joints[rows], MeasurementKind.POSITION,
                              positions[rows], None, np.full((n, 3), SIGMA_M), None, (1, 2, 3),
                              tuple(range(2, n + 2)), sigmas_from_file=True)

    return subset(np.arange(count)), subset(np.arange(count, 2 * count))


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_position_calibration_reaches_the_noise_floor(name):
    rng = np.random.default_rng(80)
    train, validation = actual_measurements(name, rng, 120)
    robot = load_robot(name)
    run = calibrate(robot, train, None, IdentifyOptions(model="complete"), None)
    expected = 4 * robot.chain.n_joints + 3 * 3  # 4R + 3 per marker
    assert len(run.result.free) == expected and run.result.converged
    problem = CalibrationProblem(run.result.space, validation)
    floor_mm = np.sqrt(3) * SIGMA_M * 1e3
    rms = rms_report(problem, run.result.estimate)["position_mm"]
    assert 0.9 < rms / floor_mm < 1.1
    before = rms_report(problem, run.result.start)["position_mm"]
    assert before > 5 * rms  # the errors were real
    assert set(rms_per_marker(problem, run.result.estimate)) == {"marker1", "marker2", "marker3"}


def coaxial_wrist_urdf(turn_rad: str) -> str:
    """A 6R arm whose joint 6 turns about the line of joint 5's axis (y of link 5): its origin
    sits on that axis, 5 cm along it, turned by ``turn_rad`` (URDF text) about z, so that its
    own x axis lies along y when the turn is pi/2."""
    origins = ["0 0 0.3", "0.1 0 0.2", "0 0 0.5", "0.3 0 0.1", "0.2 0 0"]
    axes = ["0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0"]
    parts = ['<robot name="wrist"><link name="base_link"/>']
    for k, (origin, axis) in enumerate(zip(origins, axes), start=1):
        parent = "base_link" if k == 1 else f"l{k - 1}"
        parts.append(f'<link name="l{k}"/><joint name="j{k}" type="revolute"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="{origin}"/><axis '
                     f'xyz="{axis}"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/>'
                     '</joint>')
    parts.append(f'<link name="l6"/><joint name="j6" type="revolute"><parent link="l5"/><child '
                 f'link="l6"/><origin xyz="0 0.05 0" rpy="0 0 {turn_rad}"/><axis xyz="1 0 0"/>'
                 '<limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint><link '
                 'name="tool"/><joint name="jt" type="fixed"><parent link="l6"/><child '
                 'link="tool"/><origin xyz="0.01 0.02 0.1" rpy="0.3 -0.2 0.1"/></joint></robot>')
    return "".join(parts)


@pytest.mark.parametrize("turn, theta6", [
    (repr(np.pi / 2), "N"),  # coaxial: joints 5 and 6 turn about one line
    ("1.5707963", "N"),  # the same, but for a URDF's rounding of pi/2 (3e-8 rad)
    ("1.58", "N"),  # 9e-3 rad apart, through one point: parallel (Hayati), b6 takes theta6's
    #                 place as on one line (the tilts carry the rest)
    ("1.6", "I"),  # 29 mrad apart: two axes, theta6 identified
])
def test_a_wrist_coaxial_but_for_rounding_leaves_its_offset_to_the_joint_before(
        tmp_path, turn, theta6):
    """theta6 of a joint coaxial with joint 5 only adds to theta5: not identifiable, also when
    the URDF's rpy rounds pi/2 (its column then differs from theta5's by 1e-9 of the largest,
    round-off for any identification), and with axes 9e-3 rad apart through one point, where
    b6 (their sideways shift) takes its place; 29 mrad between the axes identifies it. The
    rounded arm simulates at the Cramer-Rao bound (before: theta5 and theta6 ran off by
    hundreds of pi in opposite directions, 6e5 times their bound)."""
    import calibkit as ck

    path = tmp_path / "wrist.urdf"
    path.write_text(coaxial_wrist_urdf(turn))
    robot = ck.load_robot(str(path), "base_link", "tool")
    space, found = ck.identifiability(robot)
    assert found.status(space.table.index("theta6")) == theta6
    assert found.status(space.table.index("theta5")) == "I"
    # parallel and through one point: link 6 has the y shift b6, which axes 29 mrad apart
    # (not parallel: a common normal) do not need
    assert ("b6" in space.table.names) == (theta6 == "N")
    if turn == "1.5707963":
        # without b6, theta6's column is 1e-9 of the largest beside theta5's: round-off
        from dataclasses import replace

        links = list(robot.mdh.links)
        links[5] = replace(links[5], b=None)
        mdh = replace(robot.mdh, links=tuple(links))
        bare, without = ck.identifiability(replace(robot, mdh=mdh, chain=mdh.to_chain()))
        assert without.status(bare.table.index("theta6")) == "N"
        result = ck.simulate(ck.SimulationSettings(robot=str(path), base="base_link",
                                                   tip="tool", random_sets=5))
        efficiency = result.summary()["efficiency"]
        assert efficiency["max"] < 3.0, efficiency


def test_baxter_marker_positions_leave_the_round_off_columns_out():
    """Baxter's left arm with one marker: the Jacobian column of alpha7 is round-off beside
    the others (1e-12 of the largest), and the analysis calls it not identifiable, so that the
    information matrix of what it calls identifiable has a Cholesky factor and a condition
    number far from 1 / eps (rows x eps called alpha7 identifiable; the simulation then
    failed as rank-deficient)."""
    import calibkit as ck
    from calibkit.identification.identifiability import random_design
    from calibkit.identification.solvers import unit_scale

    robot = ck.load_robot(str(example_robot_data.robots_directory() / "baxter_description"
                              / "urdf" / "baxter.urdf"), "torso", "left_gripper")
    space, found = ck.identifiability(robot, kind=ck.MeasurementKind.POSITION,
                                      markers_m=[(0.0, 0.0, 0.0)])
    assert found.status(space.table.index("alpha7")) != "I"
    problem = CalibrationProblem(space, random_design(space, MeasurementKind.POSITION, 60, 0))
    columns = list(found.identifiable)
    _, jacobian = problem.residuals(space.table.nominal(), jacobian=True,
                                    columns=np.asarray(columns))
    jacobian = jacobian * unit_scale(problem, columns)
    information = jacobian.T @ jacobian
    np.linalg.cholesky(information)
    assert np.linalg.cond(information) < 1e12


def test_a_nearly_coaxial_wrist_simulates_at_the_bound_in_the_nearest_chart(tmp_path):
    """Joints 5 and 6 1e-4 rad from coaxial: b6, their sideways shift, takes the place of
    theta6 (identifiable before, but weakly: its lever to move axis 6 sideways was 1e-4 of
    the link), and Gauss-Newton may end at the half-turned chart (theta5 and theta6 pi
    away, alpha6, a6, b6 and beta6 negated: the same robot). Its errors are taken in the
    chart nearest the truth: the largest efficiency over 5 random sets is that of sampling
    noise (2.1), not the 6e2 of the chart it ended in."""
    import calibkit as ck

    path = tmp_path / "wrist.urdf"
    path.write_text(coaxial_wrist_urdf("1.5708963"))
    robot = ck.load_robot(str(path), "base_link", "tool")
    space, found = ck.identifiability(robot)
    assert found.status(space.table.index("b6")) == "I"
    assert found.status(space.table.index("theta6")) == "N"
    result = ck.simulate(ck.SimulationSettings(robot=str(path), base="base_link", tip="tool",
                                               random_sets=5))
    assert result.summary()["efficiency"]["max"] < 5.0
