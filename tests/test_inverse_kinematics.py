"""Closed-form IK of the IRB 6600 (Sec. 3.2.4) and numerical IK on a perturbed model."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.errors import NumericalError
from calibkit.kinematics.closed_form import SphericalWristIk
from calibkit.kinematics.inverse import inverse_kinematics
from calibkit.kinematics.numerical import solve_numerical_ik
from calibkit.model.parametric import ParametricModel
from tests.helpers import track_arm_urdf


def pose_error(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    e = pin.log6(a.actInv(b)).vector
    return float(np.linalg.norm(a.translation - b.translation)), float(np.linalg.norm(e[3:]))


@pytest.fixture(scope="module")
def nominal_model(irb6600):
    return ParametricModel(irb6600.chain)


def test_every_branch_reaches_the_pose(irb6600, nominal_model):
    rng = np.random.default_rng(7)
    chain = irb6600.chain
    worst_m = worst_rad = 0.0
    for q in rng.uniform(chain.lower, chain.upper, (1000, 6)):
        target = nominal_model.fk(q)
        solutions = irb6600.closed_form_ik.solve(target, near=q)
        assert any(np.allclose(s.q, q, atol=1e-7) for s in solutions)
        for s in solutions:
            assert chain.within_limits(s.q)[0]
            dm, drad = pose_error(nominal_model.fk(s.q), target)
            worst_m, worst_rad = max(worst_m, dm), max(worst_rad, drad)
    assert worst_m < 1e-9 and worst_rad < 1e-9


def distinct_modulo_two_pi(solutions: list[np.ndarray], tol: float = 1e-5) -> list[np.ndarray]:
    kept: list[np.ndarray] = []
    for q in solutions:
        if not any(np.all(np.abs(np.angle(np.exp(1j * (q - k)))) < tol) for k in kept):
            kept.append(q)
    return kept


@pytest.mark.parametrize("seed", [11, 12, 13])
def test_branch_count_matches_brute_force_search(irb6600, nominal_model, seed):
    rng = np.random.default_rng(seed)
    chain = irb6600.chain
    # a pose with a small q1 range use, so that both shoulder branches can exist
    q_true = rng.uniform(chain.lower / 3, chain.upper / 3)
    target = nominal_model.fk(q_true)
    closed = irb6600.closed_form_ik.solve(target)
    found = []
    for start in rng.uniform(chain.lower, chain.upper, (400, 6)):
        result = solve_numerical_ik(nominal_model, target, start, max_iterations=60)
        if result.converged and result.within_limits:
            found.append(result.q)
    brute = distinct_modulo_two_pi(found)
    assert len(distinct_modulo_two_pi([s.q for s in closed])) == len(closed)
    assert len(brute) == len(closed)
    for q in brute:
        assert any(np.all(np.abs(np.angle(np.exp(1j * (q - s.q)))) < 1e-5) for s in closed)


def test_eight_branches_where_they_exist(irb6600, nominal_model):
    """Arm bent back over the base: the back-shoulder branches are inside the q2 range too;
    a brute-force search from 400 random seeds finds the same eight."""
    target = nominal_model.fk(np.array([0.593, -0.25, -1.433, 4.087, -1.143, 1.548]))
    closed = irb6600.closed_form_ik.solve(target)
    assert sorted(s.branch for s in closed) == list(range(8))
    rng = np.random.default_rng(1)
    found = []
    for start in rng.uniform(irb6600.chain.lower, irb6600.chain.upper, (400, 6)):
        result = solve_numerical_ik(nominal_model, target, start, max_iterations=60)
        if result.converged and result.within_limits:
            found.append(result.q)
    assert len(distinct_modulo_two_pi(found)) == 8


def test_unreachable_pose_is_a_clear_error(irb6600):
    far = pin.SE3(np.eye(3), np.array([5.0, 0.0, 1.0]))
    with pytest.raises(NumericalError, match="out of reach"):
        irb6600.closed_form_ik.solve(far)


def test_wrist_singularity(irb6600, nominal_model):
    q = np.array([0.3, 0.2, -0.5, 0.7, 0.0, -0.4])
    target = nominal_model.fk(q)
    solutions = irb6600.closed_form_ik.solve(target, near=q)
    assert solutions and any(s.wrist_singular for s in solutions)
    for s in solutions:
        dm, drad = pose_error(nominal_model.fk(s.q), target)
        assert dm < 1e-9 and drad < 1e-9
    # near the seed: the seed's theta4 is kept and theta4 + theta6 is the seed's
    nearest = [s for s in solutions if s.wrist_singular and np.allclose(s.q[:3], q[:3])][0]
    np.testing.assert_allclose(nearest.q, q, atol=1e-9)


def test_other_structures_are_refused(ur5):
    with pytest.raises(NumericalError, match="numerical IK"):
        SphericalWristIk(ur5.mdh)


def test_numerical_ik_on_a_perturbed_model(irb6600, nominal_model):
    rng = np.random.default_rng(5)
    chain = irb6600.chain
    values = chain.table.nominal() + rng.normal(0.0, 2e-3, len(chain.table))
    calibrated = ParametricModel(chain, values)
    for q in rng.uniform(chain.lower * 0.8, chain.upper * 0.8, (50, 6)):
        target = calibrated.fk(q)  # a pose the calibrated robot reaches
        solutions = inverse_kinematics(irb6600, calibrated, target, seed=q)
        assert len(solutions) == 1
        dm, drad = pose_error(calibrated.fk(solutions[0][1]), target)
        assert dm < 1e-9 and drad < 1e-9


def example_robot_values(irb6600, root):
    """The chain values of the true robot behind examples/irb6600 (a calibrated IRB 6600)."""
    from calibkit.api.kinematics import read_parameters

    return read_parameters(root / "examples" / "irb6600" / "true_parameters.csv", irb6600)


def test_calibrated_ik_next_to_the_wrist_singularity(irb6600, root):
    """Within a few mrad of q5 = 0 a calibration moves the wrist boundary: the nominal
    closed form's q5 = -0.005 refines to +0.002 on the calibrated arm. Such solutions were
    dropped as another branch, and 8 of these 25 reachable poses of the examples' true robot
    had none at all (even with the exact seed); past q5 = 0.004 the other wrist branch was
    missing where a refinement crossed over. Every pose now has one, each reaching the pose
    on its own branch, and with the exact seed ik returns that seed."""
    from calibkit.kinematics.configuration import branch_of

    calibrated = ParametricModel(irb6600.chain, example_robot_values(irb6600, root))
    for q5 in np.linspace(-0.006, 0.006, 25):
        q = np.array([1.3792, 1.1408, -0.3785, -1.5065, q5, -0.8461])
        target = calibrated.fk(q)
        solutions = inverse_kinematics(irb6600, calibrated, target)
        assert solutions
        if q5 > 0.004:  # both wrist branches exist here; the asked one of a refinement that
            # crossed over comes back from its mirror (q4 + pi, -q5, q6 + pi)
            # (each with its other turns of q4 and q6 inside their +-300 and +-360 deg)
            assert sorted({branch for branch, _ in solutions}) == [0, 1]
        for branch, solution in solutions:
            assert branch == branch_of(irb6600.closed_form_ik, solution, (0, 0, branch & 1))
            dm, drad = pose_error(calibrated.fk(solution), target)
            assert dm < 1e-9 and drad < 1e-9
        [(_, nearest)] = inverse_kinematics(irb6600, calibrated, target, seed=q)
        assert np.max(np.abs(nearest - q)) < 1e-6


def test_a_seed_gets_the_nearest_solution_on_a_calibrated_model(irb6600):
    """With a seed, ik returns the solution nearest to it among every branch's and the
    seed's own refinement: never one farther from the seed than a solution the unseeded call
    finds (returning the seed's refinement whenever it converged gave a farther one in 49
    of 200 cases)."""
    chain = irb6600.chain
    rng = np.random.default_rng(17)
    calibrated = ParametricModel(chain, chain.table.nominal()
                                 + rng.normal(0.0, 1e-3, len(chain.table)))
    for _ in range(60):
        target = calibrated.fk(rng.uniform(chain.lower * 0.9, chain.upper * 0.9))
        seed = rng.uniform(chain.lower * 0.9, chain.upper * 0.9)
        try:
            every = inverse_kinematics(irb6600, calibrated, target)
        except NumericalError:
            continue
        [(_, nearest)] = inverse_kinematics(irb6600, calibrated, target, seed=seed)
        assert np.linalg.norm(nearest - seed) <= min(
            np.linalg.norm(q - seed) for _, q in every) + 1e-9


def test_a_refinement_landing_on_another_branch_is_kept(irb6600, root, monkeypatch):
    """Where the mirrored start does not bring the asked branch back (here: no mirror at
    all), a refinement that landed on another branch is still a solution of that branch:
    next to the singularity every pose keeps one."""
    import calibkit.kinematics.inverse as inverse

    monkeypatch.setattr(inverse, "mirrored_starts", lambda *arguments: [])
    calibrated = ParametricModel(irb6600.chain, example_robot_values(irb6600, root))
    for q5 in np.linspace(-0.006, 0.006, 25):
        target = calibrated.fk(np.array([1.3792, 1.1408, -0.3785, -1.5065, q5, -0.8461]))
        solutions = inverse.inverse_kinematics(irb6600, calibrated, target)
        assert solutions
        for _, solution in solutions:
            dm, drad = pose_error(calibrated.fk(solution), target)
            assert dm < 1e-9 and drad < 1e-9


def test_numerical_ik_finishes_next_to_a_singularity(ur5):
    """A UR5 at q5 = -1.5e-5 rad, started on the singular family (q4 and q6 0.2 rad off,
    their sum nearly right): the damped steps creep (400 to converge) and stopped at 1.4e-7 m
    after 100; MINPACK's Levenberg-Marquardt finishes from there."""
    model = ParametricModel(ur5.chain)
    q = np.array([-0.1316, -2.1046, 1.4621, -2.6312, -1.5e-5, 0.2875])
    target = model.fk(q)
    start = q + np.array([0.0, -0.03, 0.01, 0.2, 1.5e-5, -0.18])
    result = solve_numerical_ik(model, target, start)
    assert result.converged
    dm, drad = pose_error(model.fk(result.q), target)
    assert dm < 1e-9 and drad < 1e-9


def test_numerical_ik_reports_failure(irb6600, nominal_model):
    far = pin.SE3(np.eye(3), np.array([5.0, 0.0, 1.0]))
    result = solve_numerical_ik(nominal_model, far, np.zeros(6))
    assert not result.converged and result.position_error_m > 1.0


@pytest.mark.parametrize("name", ["irb120", "ur5", "panda"])
def test_without_a_closed_form_or_seed_every_reachable_pose_is_solved(name):
    """Robots without calibkit's closed form and no seed: numerical IK from the middle of the
    joint ranges alone missed 5-9 of 30 reachable poses ("out of the workspace"); from
    NUMERICAL_STARTS starts every pose is solved, each solution reaches it (Pinocchio's own
    FK of the URDF) within the limits, and no two are the same configuration."""
    from calibkit.kinematics.inverse import DISTINCT_RAD
    from calibkit.model.urdf_chain import UrdfChain
    from calibkit.robots.registry import load_robot

    robot = load_robot(name)
    model = ParametricModel(robot.chain)
    urdf = UrdfChain(robot.urdf_path, robot.chain.base_name, robot.chain.tip_name)
    lower, upper = robot.chain.joints.sampling_bounds()
    for q in np.random.default_rng(3).uniform(lower, upper, (20, robot.chain.n_joints)):
        target = urdf.fk(q)
        solutions = inverse_kinematics(robot, model, target)
        assert solutions
        for branch, solution in solutions:
            assert branch == -1 and robot.chain.joints.within_limits(solution, 1e-9)[0]
            reached = urdf.fk(solution)
            assert np.linalg.norm(reached.translation - target.translation) < 1e-8
            assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 1e-8
        for a in range(len(solutions)):
            for b in range(a):
                assert np.max(np.abs(solutions[a][1] - solutions[b][1])) >= DISTINCT_RAD


@pytest.mark.parametrize("frame_change", [
    # a tracker 3.4 m away, turned: the base of an identification without registration
    (("base_x", -3.2), ("base_y", 1.1), ("base_z", 0.4), ("base_rx", 0.05), ("base_ry", -0.1),
     ("base_rz", 2.6)),
    # a probe 390 mm from the nominal tool frame, tilted 0.6 rad
    (("tool_x", 0.25), ("tool_z", 0.3), ("tool_ry", 0.6)),
], ids=["tracker base", "probe tool"])
def test_another_base_or_tool_frame_keeps_ik_and_correct(irb6600, frame_change):
    """Parameters of an identification without registration: the base is the tracker's frame,
    metres from the robot, and poses are in that frame. The nominal closed form saw those
    poses as out of reach (ik failed even seeded with the answer; correct refused every
    target given a branch): its seeds now carry the target over the calibrated base, and
    over a tool frame far from the nominal one (seeds off by the probe failed, or jumped).
    Each answer is the configuration the pose came from (FK of the calibrated model)."""
    import calibkit as ck
    from calibkit.kinematics.configuration import TargetConfiguration, branch_of
    from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS

    table = irb6600.chain.table
    values = table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        values[table.index(name)] += deviation
    for name, value in frame_change:
        values[table.index(name)] += value
    model = ParametricModel(irb6600.chain, values)
    rng = np.random.default_rng(11)
    configurations = rng.uniform(0.7 * irb6600.chain.lower, 0.7 * irb6600.chain.upper, (6, 6))
    configurations[:, 4] = np.where(np.abs(configurations[:, 4]) < 0.2, 0.5,
                                    configurations[:, 4])  # away from the wrist singularity
    targets = [model.fk(q) for q in configurations]
    for q, target in zip(configurations, targets):
        (_, seeded), = ck.inverse_kinematics(irb6600, target, values, seed=q)
        np.testing.assert_allclose(seeded, q, atol=1e-6)
        branches = ck.inverse_kinematics(irb6600, target, values)  # one turn of q4, q6 each
        assert any(np.max(np.abs(np.angle(np.exp(1j * (found - q))))) < 1e-6
                   for _, found in branches)  # the pose to 1e-9 m and rad
        for _, found in branches:
            assert max(pose_error(model.fk(found), target)) < 1e-9
    by_branch = ck.correct(irb6600, values, targets,
                           configurations=[TargetConfiguration(branch_of(
                               irb6600.closed_form_ik, q)) for q in configurations])
    for correction, q, target in zip(by_branch, configurations, targets):
        assert max(pose_error(model.fk(correction.q), target)) < 1e-9
        np.testing.assert_allclose(np.angle(np.exp(1j * (correction.q - q))), 0.0, atol=1e-6)


def test_a_stretched_arm_has_one_configuration_not_twenty(tmp_path):
    """A planar arm stretched out (every link in line): the solutions that reach the pose to
    1e-9 m spread over 1e-4 rad around q = 0 (the error is quadratic there), and a SCARA's
    one pose came back as 19 rows of 'distinct configurations'. It is one."""
    from calibkit.robots.registry import load_robot
    from tests.helpers import six_axis_urdf

    path = tmp_path / "planar.urdf"
    path.write_text(six_axis_urdf(("0 0 1", "0 0 1", "0 0 1")))
    robot = load_robot(str(path), "base_link", "tool")
    model = ParametricModel(robot.chain)
    solutions = inverse_kinematics(robot, model, model.fk(np.zeros(3)))
    assert len(solutions) == 1 and np.max(np.abs(solutions[0][1])) < 1e-3
    bent = np.array([0.4, -0.8, 0.5])  # off the singularity: the two elbows, as before
    assert len(inverse_kinematics(robot, model, model.fk(bent))) == 2


def test_a_redundant_arm_reaches_poses_its_joints_reached():
    """A Unitree G1's 7-joint arm (example-robot-data), calibrated values 0.3 mm / mrad off
    nominal: the 24 starts of numerical IK without a seed missed a pose its own joints had
    reached (pose 2 of 8 here: "no joint solution"); more starts are tried until one
    does, and every solution reaches the pose."""
    import calibkit as ck
    from calibkit.robots.example_robot_data import robots_directory

    urdf = robots_directory() / "g1_description/urdf/g1_29dof_rev_1_0.urdf"
    robot = ck.load_robot(str(urdf), base="torso_link", tip="left_wrist_yaw_link")
    assert robot.chain.n_joints == 7
    rng = np.random.default_rng(2)
    values = robot.chain.table.nominal() + rng.normal(0, 3e-4, len(robot.chain.table))
    lower, upper = robot.chain.lower, robot.chain.upper
    middle, half = (lower + upper) / 2, (upper - lower) / 2 * 0.9
    for q in rng.uniform(middle - half, middle + half, (8, 7)):
        target = ck.forward_kinematics(robot, q, values)[0]
        solutions = ck.inverse_kinematics(robot, target, values)
        assert solutions
        for _, found in solutions:
            reached = ck.forward_kinematics(robot, found, values)[0]
            assert np.linalg.norm(pin.log6(reached.actInv(target)).vector) < 1e-8


def scara_urdf(q4_limit: float) -> str:
    """A SCARA (R z, R z, quill P -z over 0..0.2 m, R -z within +-``q4_limit`` rad, a tool
    off the last axis) as URDF text."""
    joints = [("j1", "revolute", "0 0 0.4", "0 0 1", -2.9, 2.9),
              ("j2", "revolute", "0.35 0 0", "0 0 1", -2.6, 2.6),
              ("j3", "prismatic", "0.3 0 0", "0 0 -1", 0.0, 0.2),
              ("j4", "revolute", "0 0 -0.05", "0 0 -1", -q4_limit, q4_limit)]
    parts = ['<robot name="scara"><link name="base_link"/>']
    for k, (name, kind, xyz, axis, lower, upper) in enumerate(joints, start=1):
        parent = "base_link" if k == 1 else f"l{k - 1}"
        parts.append(f'<link name="l{k}"/><joint name="{name}" type="{kind}"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="{xyz}"/><axis '
                     f'xyz="{axis}"/><limit lower="{lower}" upper="{upper}" effort="1" '
                     'velocity="1"/></joint>')
    parts.append('<link name="tool"/><joint name="jt" type="fixed"><parent link="l4"/>'
                 '<child link="tool"/><origin xyz="0.04 0.02 -0.1"/></joint></robot>')
    return "".join(parts)


def urdf_tool_pose(path, q: np.ndarray) -> pin.SE3:
    """Pinocchio's own FK of the URDF's tool frame at ``q`` (rad, m): not calibkit's chain."""
    model = pin.buildModelFromUrdf(str(path))
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    return data.oMf[model.getFrameId("tool")]


def test_a_joint_wider_than_a_turn_gets_every_turn_inside_its_limits(tmp_path):
    """A SCARA's q4 within +-6.28 rad: a pose reached at q4 = 4.724 is reached at 4.724 - 2 pi
    too, two commands (cables wind differently). ik had listed only -1.559. Every row
    reaches the pose in Pinocchio's FK of the URDF, each configuration comes once per turn
    of q4 inside the limits, the measured joints among them, no row twice; with a seed the
    nearest turn. The same arm within +-3.1 rad lists each configuration once."""
    import calibkit as ck

    measured = np.array([-1.2995, 2.2702, 0.1142, 4.7237])
    rows = {}
    for limit in (6.28, 3.1):
        path = tmp_path / f"scara_{limit}.urdf"
        path.write_text(scara_urdf(limit))
        robot = ck.load_robot(str(path), base="base_link", tip="tool")
        q = measured if limit > 4 else np.append(measured[:3], measured[3] - 2 * np.pi)
        target = urdf_tool_pose(path, q)
        solutions = ck.inverse_kinematics(robot, target)
        for _, s in solutions:
            assert np.all(s >= robot.chain.lower - 1e-12) and np.all(s <= robot.chain.upper + 1e-12)
            dm, drad = pose_error(urdf_tool_pose(path, s), target)
            assert dm < 1e-9 and drad < 1e-9
        assert all(np.max(np.abs(a - b)) > 1e-3 for i, (_, a) in enumerate(solutions)
                   for _, b in solutions[i + 1:])
        rows[limit] = np.array([s for _, s in solutions])
        # each row's configuration: the rows whose joints agree but for whole turns of q4
        elbows = [float(np.sign(s[1])) for _, s in solutions]
        first_of = {e: elbows.index(e) for e in elbows}
        assert [s.configuration for s in solutions] == [
            sorted(first_of.values()).index(first_of[e]) for e in elbows]
        [(_, nearest)] = ck.inverse_kinematics(robot, target, seed=q)
        np.testing.assert_allclose(nearest, q, atol=1e-6)
    wide, narrow = rows[6.28], rows[3.1]
    assert len(narrow) == 2  # the two elbows
    assert len(wide) == 2 * len(narrow)
    for configuration in narrow:  # each at q4 and q4 + 2 pi k inside +-6.28, nothing else
        turns = [configuration[3] + 2 * np.pi * k for k in (-1, 0, 1)
                 if abs(configuration[3] + 2 * np.pi * k) <= 6.28]
        same = [r for r in wide if np.max(np.abs(r[:3] - configuration[:3])) < 1e-9]
        np.testing.assert_allclose(sorted(r[3] for r in same), turns, atol=1e-9)
    assert np.min(np.max(np.abs(wide - measured), axis=1)) < 1e-6


def test_a_best_fit_warning_names_each_line_once():
    """ik's rows of one file line (a solution and its whole turns) are named by that line
    once (review r221c: "on lines 2, 2, 3, 3, 3, 3, ..."), while the count is of rows."""
    import warnings

    from calibkit.kinematics.best_fit import warn_of_best_fits

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        message = warn_of_best_fits([2e-3, 3e-3, 1e-3, 4e-3], ["2", "2", "3", "3"], 4,
                                    "poses.csv", "solutions", ("on line", "on lines"))
    assert message is not None and "4 of the 4 solutions (on lines 2, 3) are best fits" \
        in message and "up to 4 mrad" in message


# the track arm's reach from its j1 origin (track x, 0, 0.3): its links' lengths summed
TRACK_ARM_REACH_M = float(np.hypot(0.1, 0.2) + 0.4 + np.hypot(0.35, 0.05)
                          + np.linalg.norm([0.08, 0.01, 0.02]))


def test_a_track_at_its_stop_is_held_there_while_the_arm_reaches_the_target(tmp_path):
    """Review r225 M1: a target the 7-joint track arm reaches with the track at its lower
    limit (0) from a seed 10-30 mrad off in the arm joints: the seed's plain solve ends with
    the track millimetres below 0 (refused as unreachable by ik, as a limit by correct). Held
    at 0, the six arm joints reach it: ik and correct return q1 = 0 exactly and the arm
    joints of the measured configuration (the 6R arm's solution is locally unique), which
    reach the target in Pinocchio's own FK of the URDF to 1e-9."""
    import calibkit as ck
    from calibkit.kinematics.numerical import _damped_solve

    path = tmp_path / "track.urdf"
    path.write_text(track_arm_urdf())
    robot = ck.load_robot(str(path), base="world", tip="tool")
    measured = np.array([0.0, 0.3, -0.4, 0.9, 0.5, 0.7, -0.6])
    target = urdf_tool_pose(path, measured)
    seed = measured - np.array([0.0, 0.02, -0.01, 0.015, -0.02, 0.01, 0.03])
    model = ParametricModel(robot.chain)
    free, _, _ = _damped_solve(model, target, seed, np.ones(7, dtype=bool), 1e-9, 1e-9, 100)
    assert free[0] < -1e-4  # the unconstrained solve needs the track below its stop
    [(_, q)] = ck.inverse_kinematics(robot, target, seed=seed)
    [correction] = ck.correct(robot, robot.chain.table.nominal(), [target], seeds=seed[None])
    for solved in (q, correction.q):
        assert solved[0] == 0.0
        assert np.all(solved >= robot.chain.lower) and np.all(solved <= robot.chain.upper)
        assert max(pose_error(urdf_tool_pose(path, solved), target)) < 1e-9
        np.testing.assert_allclose(solved, measured, atol=1e-8)


def test_a_target_past_the_track_stop_is_refused_naming_the_track(tmp_path):
    """A target 1.5 m before the track's lower limit, farther from the arm at the stop than
    the arm's links reach (so no solution inside the limits exists): ik names q1 and how far
    below 0 the solution found needs it, not "check that it is in the workspace", and that
    the arm with q1 held at 0 did not reach it; correct names q1 as a limit (and the jump
    from the seed). The q1 named
    puts the target within the arm's reach."""
    import re

    import calibkit as ck
    from calibkit.errors import UnsafeTargets

    path = tmp_path / "track.urdf"
    path.write_text(track_arm_urdf())
    robot = ck.load_robot(str(path), base="world", tip="tool")
    far = np.array([-1.5, 0.3, -0.4, 0.9, 0.5, 0.7, -0.6])
    target = urdf_tool_pose(path, far)
    point = target.translation
    assert np.linalg.norm(point - [0.0, 0.0, 0.3]) > TRACK_ARM_REACH_M
    seed = np.append(0.0, far[1:])
    with pytest.raises(NumericalError) as raised:
        ck.inverse_kinematics(robot, target, seed=seed)
    message = str(raised.value)
    assert "workspace" not in message
    found = re.search(r"the nearest with q1 = (-[\d.]+) mm, ([\d.e+]+) mm below its lower "
                      r"limit 0\.0000 mm; solved again from there with q1 held at its limit, "
                      r"the other 6 joints did not reach it", message)
    assert found is not None, message
    track_m = float(found.group(1)) / 1e3
    assert float(found.group(2)) == pytest.approx(-float(found.group(1)), rel=1e-2)
    assert np.linalg.norm(point - [track_m, 0.0, 0.3]) <= TRACK_ARM_REACH_M
    with pytest.raises(UnsafeTargets) as unsafe:
        ck.correct(robot, robot.chain.table.nominal(), [target], seeds=seed[None])
    [(row, detail)] = [(r, d) for r, check, d in unsafe.value.problems if check == "limit"]
    assert row == 0 and re.fullmatch(
        r"q1 = -[\d.]+ mm, [\d.e+]+ mm below its lower limit 0\.0000 mm", detail), detail


def test_limit_violations_name_the_nearest_turn_and_limit(tmp_path):
    """Revolute joints: within [-2, 2] rad, 2.2 is 0.2 above (its other turn 2.2 - 2 pi
    would be 2.08 below), -2.3 is 0.3 below; within [-3, 3], 3.2 is named by its turn
    3.2 - 2 pi = -3.0832, 0.0832 below (nearer than 0.2 above) and -3.2 by 3.0832, 0.0832
    above; 2.9 + 2 pi k is inside. A prismatic track within [0, 2] m at -0.001 is 1 mm below,
    at 2.5 0.5 m above; the message is in mm and deg."""
    import calibkit as ck
    from calibkit.kinematics.joint_limits import described_violation, limit_violations

    path = tmp_path / "track.urdf"
    path.write_text(track_arm_urdf())
    chain = ck.load_robot(str(path), base="world", tip="tool").chain

    def one(k: int, value: float):
        q = np.array([1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
        q[k] = value
        found = limit_violations(q, chain)
        return None if not found else (found[0].joint, found[0].value, found[0].limit,
                                       found[0].excess)

    assert one(2, 2.2) == pytest.approx((2, 2.2, 2.0, 0.2))
    assert one(2, -2.3) == pytest.approx((2, -2.3, -2.0, 0.3))
    assert one(1, 3.2) == pytest.approx((1, 3.2 - 2 * np.pi, -3.0, 2 * np.pi - 6.2))
    assert one(1, -3.2) == pytest.approx((1, 2 * np.pi - 3.2, 3.0, 2 * np.pi - 6.2))
    assert one(1, 2.9 + 2 * np.pi) is None and one(1, 2.9 - 4 * np.pi) is None
    assert one(0, -0.001) == pytest.approx((0, -0.001, 0.0, 0.001))
    assert one(0, 2.5) == pytest.approx((0, 2.5, 2.0, 0.5))
    [below] = limit_violations(np.array([-0.001, 0, 0, 0, 0, 0, 0.0]), chain)
    assert described_violation(below, chain) == \
        "q1 = -1.0000 mm, 1 mm below its lower limit 0.0000 mm"
    [above] = limit_violations(np.array([1.0, 0, 2.2, 0, 0, 0, 0.0]), chain)
    assert described_violation(above, chain) == \
        "q3 = 126.0507 deg, 11.5 deg above its upper limit 114.5916 deg"


def test_without_a_seed_a_track_arm_reached_only_at_its_stop_lists_each_configuration(
        tmp_path):
    """The track arm with its track within [0, 1 um]: every start of ik without a seed ends
    with the track millimetres outside, and no solution lies inside the limits unless the
    track is held at a stop. Held, the rows are those of the 6R arm alone (the track a
    fixed joint at 0: the 6-joint path, unchanged), each configuration once, every row
    inside the limits and reaching the target in Pinocchio's FK of the URDF to 1e-9."""
    import calibkit as ck

    text = track_arm_urdf().replace('lower="0.0" upper="2.0"', 'lower="0.0" upper="1e-06"')
    path, six_path = tmp_path / "narrow.urdf", tmp_path / "six.urdf"
    path.write_text(text)
    six_path.write_text(text.replace('type="prismatic"', 'type="fixed"'))
    robot = ck.load_robot(str(path), base="world", tip="tool")
    six = ck.load_robot(str(six_path), base="world", tip="tool")
    assert robot.chain.n_joints == 7 and six.chain.n_joints == 6
    target = urdf_tool_pose(path, np.array([0.0, 0.3, -0.4, 0.9, 0.5, 0.7, -0.6]))
    rows = [q for _, q in ck.inverse_kinematics(robot, target)]
    arm_alone = [q for _, q in ck.inverse_kinematics(six, target)]
    assert len(arm_alone) >= 2 and len(rows) == len(arm_alone)
    for q in rows:
        assert np.all(q >= robot.chain.lower) and np.all(q <= robot.chain.upper)
        assert max(pose_error(urdf_tool_pose(path, q), target)) < 1e-9
    for q in arm_alone:  # the track within 1 um: the arm joints within 1e-4 rad
        assert min(np.max(np.abs(row[1:] - q)) for row in rows) < 1e-4
