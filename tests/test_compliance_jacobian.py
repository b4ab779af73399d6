"""The identification Jacobian with joint compliance: every column (geometric at q_eff,
compliance J_joints(q_eff) d q_eff / d c, markers) equals central finite differences of the
residuals, for pose and marker data, the IRB 6600 with 175 kg and the IRB 120 with 0.5 kg,
consistent and one-step deflection; the joint Jacobian equals Pinocchio's frame Jacobian
(revolute arms, and an arm with a prismatic joint written in the test)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import load_robot
from calibkit.simulation.measurements import simulate_measurements
from tests.gravity_robots import irb120_robot
from tests.helpers import random_joints

ROBOTS = {
    "irb6600": (lambda: None, ComplianceSetup.from_mm(175.0, (60.0, -30.0, 200.0)),
                irb6600.ASSUMED_STIFFNESS_NM_PER_RAD),
    "irb120": (irb120_robot, ComplianceSetup.from_mm(0.5, (20.0, 10.0, 50.0)),
               irb120.STIFFNESS_NM_PER_RAD),
}
KINDS = (MeasurementKind.POSE, MeasurementKind.POSITION)
FORMS = ("consistent", "one-step")


def compliant_problem(robot, setup, stiffness, kind, form, rng):
    from dataclasses import replace

    gravity = GravityTorques(robot, replace(setup, form=form))
    markers = (1, 2, 3) if kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(robot.chain, markers, gravity)
    true_values = space.table.nominal().copy()
    true_values[: space.n_chain] += rng.normal(0.0, 2e-3, space.n_chain)
    true_values[space.compliance_indices] = 1.0 / np.asarray(stiffness)
    if markers:
        true_values[space.marker_start:] = rng.normal(0.0, 0.08, 3 * len(markers))
    joints = random_joints(robot.chain, 6, rng, 0.9)
    measured = simulate_measurements(space, true_values, joints, kind, 1e-4, 1e-3, rng)
    values = true_values.copy()
    values[: space.n_chain] += rng.normal(0.0, 3e-3, space.n_chain)
    values[space.compliance_indices] *= rng.uniform(0.5, 1.5, robot.chain.n_joints)
    return CalibrationProblem(space, measured), values


@pytest.mark.parametrize("robot_name", list(ROBOTS))
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("form", FORMS)
def test_compliance_jacobian_matches_central_differences(request, robot_name, kind, form):
    make, setup, stiffness = ROBOTS[robot_name]
    robot = make() or request.getfixturevalue("irb6600")
    seed = 100 * list(ROBOTS).index(robot_name) + 10 * KINDS.index(kind) + FORMS.index(form)
    rng = np.random.default_rng(seed)
    problem, values = compliant_problem(robot, setup, stiffness, kind, form, rng)
    space = problem.space
    every = candidate_parameters(space, "complete", kind, True, range(robot.chain.n_joints))
    _, jacobian = problem.residuals(values, jacobian=True)
    _, chosen = problem.residuals(values, jacobian=True, columns=np.asarray(every[::-1]))
    np.testing.assert_array_equal(chosen, jacobian[:, every[::-1]])  # any column order
    steps = unit_scale(problem, every) * 1e-3  # 1 um / 1 urad / 1 urad of deflection
    # in solver units every effect is of the size of mm: joint 1 of the floor mount carries
    # no torque (rounding, 1e-16 Nm), so c1 moves nothing
    largest = np.abs(jacobian[:, every] * steps).max()
    for k, step in zip(every, steps):
        plus, minus = values.copy(), values.copy()
        plus[k] += step
        minus[k] -= step
        numeric = (problem.residuals(plus)[0] - problem.residuals(minus)[0]) / (2 * step)
        scale = np.abs(numeric).max()
        if space.table[k].name == "c1":
            assert scale * step < 1e-12 * largest
            assert np.abs(jacobian[:, k]).max() * step < 1e-12 * largest
            continue
        assert scale * step > 1e-6 * largest, space.table[k].name  # a real column
        assert np.abs(jacobian[:, k] - numeric).max() <= 1e-6 * scale, space.table[k].name


@pytest.mark.parametrize("robot_name", list(ROBOTS))
def test_joint_jacobian_is_pinocchios_frame_jacobian(request, robot_name):
    robot = ROBOTS[robot_name][0]() or request.getfixturevalue("irb6600")
    rng = np.random.default_rng(7)
    chain = robot.chain
    values = chain.table.nominal() + rng.normal(0.0, 1e-2, len(chain.table))
    q = random_joints(chain, 5, rng)
    tip = KinematicJacobian(chain, values).evaluate(q, jacobian=False, joints=True)
    model = ParametricModel(chain, values)
    for i, qi in enumerate(q):
        expected = pin.computeFrameJacobian(model.model, model.data, qi, model.tip_id,
                                            pin.LOCAL_WORLD_ALIGNED)
        np.testing.assert_allclose(tip.joint_jacobian[i], expected, atol=1e-12)


# a Stanford-like arm: its third joint prismatic, origins turned so that no axis is parallel to
# a base axis; (joint, type, origin xyz, origin rpy, axis, lower, upper)
PRISMATIC_ARM = ((1, "revolute", "0 0 0.4", "0 0 0", "0 0 1", -2.8, 2.8),
                 (2, "revolute", "0 0.15 0", "0.1 0 0", "0 1 0", -1.5, 1.5),
                 (3, "prismatic", "0 0 0.3", "0 0.2 0", "0 0 1", 0.0, 0.5),
                 (4, "revolute", "0 0 0.02", "0 0 0", "0 0 1", -2.8, 2.8),
                 (5, "revolute", "0 0 0.08", "0 0 0", "0 1 0", -2.0, 2.0),
                 (6, "revolute", "0 0 0.08", "0 0 0", "0 0 1", -2.8, 2.8))


def test_joint_jacobian_of_a_prismatic_joint_is_pinocchios(tmp_path):
    """A prismatic joint moves the tip along its axis and turns nothing: its column of the
    joint Jacobian is (axis, 0). Pinocchio's frame Jacobian (LOCAL_WORLD_ALIGNED) of the URDF
    itself at the nominal values, and of calibkit's model at deviated values, within 1e-12
    (the orientation rows of the prismatic joint set to its axis were 1.0 off)."""
    joint = ('<joint name="j{k}" type="{kind}"><parent link="l{parent}"/><child link="l{k}"/>'
             '<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/><limit lower="{low}" '
             'upper="{high}" effort="100" velocity="1"/></joint>')
    text = "\n".join([
        '<robot name="stanford"><link name="l0"/>', *(f'<link name="l{k}"/>' for k in range(1, 7)),
        '<link name="tool0"/>',
        *(joint.format(k=k, kind=kind, parent=k - 1, xyz=xyz, rpy=rpy, axis=axis, low=low,
                       high=high) for k, kind, xyz, rpy, axis, low, high in PRISMATIC_ARM),
        '<joint name="tool0_joint" type="fixed"><parent link="l6"/><child link="tool0"/>'
        '<origin xyz="0.01 0 0.05"/></joint></robot>'])
    path = tmp_path / "stanford.urdf"
    path.write_text(text)
    chain = load_robot(str(path), "l0", "tool0").chain
    assert [t.name for t in chain.joint_types].count("PRISMATIC") == 1
    rng = np.random.default_rng(17)
    q = random_joints(chain, 5, rng)
    urdf_model = pin.buildModelFromUrdf(str(path))
    urdf_data, tool = urdf_model.createData(), urdf_model.getFrameId("tool0")
    deviated = chain.table.nominal() + rng.normal(0.0, 1e-2, len(chain.table))
    model = ParametricModel(chain, deviated)
    for values, (pin_model, pin_data, frame) in (
            (chain.table.nominal(), (urdf_model, urdf_data, tool)),
            (deviated, (model.model, model.data, model.tip_id))):
        tip = KinematicJacobian(chain, values).evaluate(q, jacobian=False, joints=True)
        for i, qi in enumerate(q):
            expected = pin.computeFrameJacobian(pin_model, pin_data, qi, frame,
                                                pin.LOCAL_WORLD_ALIGNED)
            assert np.abs(expected[3:, 2]).max() == 0.0  # the prismatic joint turns nothing
            np.testing.assert_allclose(tip.joint_jacobian[i], expected, atol=1e-12)


def test_geometric_columns_are_those_at_the_deflected_joints(irb6600):
    """A second formulation: the residuals with compliance equal the rigid model's at q_eff
    from `deflect`, and so do the geometric columns."""
    from calibkit.dynamics.deflection import deflect

    rng = np.random.default_rng(11)
    setup, stiffness = ROBOTS["irb6600"][1:]
    problem, values = compliant_problem(irb6600, setup, stiffness, MeasurementKind.POSITION,
                                        "consistent", rng)
    space = problem.space
    q_eff = deflect(space.gravity, problem.measurements.joints,
                    space.compliance_values(values)).q_effective
    assert np.abs(q_eff - problem.measurements.joints).max() > 1e-4  # it does deflect
    rigid_space = ParameterSpace.build(irb6600.chain, space.marker_ids)
    rigid_values = np.concatenate([values[: space.n_chain], values[space.marker_start:]])
    from dataclasses import replace

    rigid = CalibrationProblem(rigid_space, replace(problem.measurements, joints=q_eff))
    r, jacobian = problem.residuals(values, jacobian=True)
    r_rigid, j_rigid = rigid.residuals(rigid_values, jacobian=True)
    np.testing.assert_allclose(r, r_rigid, atol=1e-12)
    np.testing.assert_allclose(jacobian[:, : space.n_chain], j_rigid[:, : space.n_chain],
                               atol=1e-12)
    np.testing.assert_allclose(jacobian[:, space.marker_start:], j_rigid[:, space.n_chain:],
                               atol=1e-12)
