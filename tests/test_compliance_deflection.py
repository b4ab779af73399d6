"""Deflected joint values q_eff = q + C tau(q_eff) (calibkit.dynamics.deflection): the fixed
point against its own equation, the one-step form against its definition and the consistent
one to second order, the derivatives against central differences, and the physical sign."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.dynamics.deflection import deflect, deflection_jacobians
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup, DeflectionForm
from calibkit.errors import InputError, NoConvergence
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import load_robot
from tests.gravity_robots import irb120_robot, tiago

IRB6600_C = 1.0 / np.asarray(irb6600.ASSUMED_STIFFNESS_NM_PER_RAD)
IRB120_C = 1.0 / np.asarray(irb120.STIFFNESS_NM_PER_RAD)
# TIAGo: torso (prismatic) 2 um/N, arm joints 1e-4 rad/Nm (assumed, for the test)
TIAGO_C = np.array([2e-6, *[1e-4] * 7])


CASES = {
    "irb6600": (lambda: load_robot("irb6600"), ComplianceSetup(175.0, (0.0, 0.0, 0.2)),
                IRB6600_C),
    "irb6600-ceiling": (lambda: load_robot("irb6600"),
                        ComplianceSetup(175.0, (0.0, 0.0, 0.2), gravity_direction_base=(0, 0, 1)),
                        IRB6600_C),
    "irb120": (irb120_robot, ComplianceSetup(0.5, (0.0, 0.0, 0.05)), IRB120_C),
    "tiago": (tiago, ComplianceSetup(0.8, (0.02, 0.0, 0.1)), TIAGO_C),
}


def case(name):
    make_robot, setup, compliance = CASES[name]
    robot = make_robot()
    return robot, GravityTorques(robot, setup), compliance


def random_joints(robot, count, seed):
    chain = robot.chain
    return np.random.default_rng(seed).uniform(chain.lower, chain.upper, (count, chain.n_joints))


@pytest.mark.parametrize("name", list(CASES))
def test_fixed_point_satisfies_its_equation(name):
    robot, gravity, c = case(name)
    q = random_joints(robot, 20, seed=1)
    result = deflect(gravity, q, c)
    assert result.form is DeflectionForm.CONSISTENT
    assert 2 <= result.iterations <= 8 and result.last_step <= 1e-13
    residual = result.q_effective - q - c * gravity.torques(result.q_effective)
    assert np.abs(residual).max() < 1e-12
    assert np.abs(result.deflection).max() > 1e-4  # rad or m: a real deflection
    np.testing.assert_allclose(result.torques, gravity.torques(result.q_effective),
                               rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", list(CASES))
def test_one_step_form_and_its_difference_from_the_consistent_one(name):
    """q + C tau(q); the consistent form differs by C T C tau to second order."""
    robot, gravity, c = case(name)
    q = random_joints(robot, 20, seed=2)
    one_step = deflect(gravity, q, c, "one-step")
    torques = gravity.torques(q)
    np.testing.assert_array_equal(one_step.q_effective, q + c * torques)
    assert one_step.iterations == 1
    consistent = deflect(gravity, q, c)
    second_order = np.einsum("i,nij,nj->ni", c, gravity.torque_derivatives(q), c * torques)
    difference = consistent.q_effective - one_step.q_effective
    assert np.abs(second_order).max() > 1e-7
    np.testing.assert_allclose(difference, second_order, rtol=0,
                               atol=0.02 * np.abs(second_order).max())


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("form", list(DeflectionForm))
def test_derivatives_match_central_differences(name, form):
    robot, gravity, c = case(name)
    q = random_joints(robot, 3, seed=3)
    result = deflect(gravity, q, c, form)
    d_dc, d_dq = deflection_jacobians(gravity, result, c)
    n = robot.chain.n_joints
    assert d_dc.shape == d_dq.shape == (3, n, n)
    fd_c = np.empty_like(d_dc)
    fd_q = np.empty_like(d_dq)
    for k in range(n):
        dc = np.zeros(n)
        dc[k] = 1e-3 * c[k]
        plus, minus = deflect(gravity, q, c + dc, form), deflect(gravity, q, c - dc, form)
        fd_c[:, :, k] = (plus.q_effective - minus.q_effective) / (2 * dc[k])
        dq = np.zeros(n)
        dq[k] = 1e-6
        plus, minus = deflect(gravity, q + dq, c, form), deflect(gravity, q - dq, c, form)
        fd_q[:, :, k] = (plus.q_effective - minus.q_effective) / 2e-6
    np.testing.assert_allclose(d_dc, fd_c, rtol=0, atol=1e-6 * np.abs(fd_c).max())
    np.testing.assert_allclose(d_dq, fd_q, rtol=0, atol=1e-7)
    assert np.abs(d_dq - np.eye(n)).max() > 1e-5  # the coupling is there to be checked


@pytest.mark.parametrize("name, robot_name, q_home", [
    ("irb6600", "irb6600", np.zeros(6)),
    ("irb6600-ceiling", "irb6600", np.zeros(6)),
    ("irb120", "irb120", np.zeros(6)),
])
def test_positive_compliance_lets_a_stretched_arm_sag(name, robot_name, q_home):
    """At the home pose the upper arm is horizontal: the tip moves along gravity (down on a
    floor mount, towards the ceiling when hung from it), by about a millimetre or more."""
    robot, gravity, c = case(name)
    result = deflect(gravity, q_home, c)
    fk = ParametricModel(robot.chain)
    moved = fk.fk(result.q_effective[0]).translation - fk.fk(q_home).translation
    direction = np.asarray(gravity.setup.gravity_direction_base)
    assert moved @ direction > 0.5e-3 if robot_name == "irb6600" else moved @ direction > 0.3e-3
    assert moved @ direction > 0.8 * np.linalg.norm(moved)


@pytest.mark.parametrize("name", list(CASES))
def test_deflection_lowers_the_potential_energy(name):
    """To first order the potential changes by g . C tau = -tau . C tau < 0."""
    robot, gravity, c = case(name)
    q = random_joints(robot, 30, seed=4)
    result = deflect(gravity, q, c, "one-step")
    torques = gravity.torques(q)
    # dV = g(q) . dq = -tau . C tau: negative for every pose with a non-zero torque
    assert np.all(np.einsum("ni,ni->n", -torques, result.deflection) < 0)


def test_too_large_a_compliance_does_not_converge(irb6600):
    gravity = GravityTorques(irb6600, ComplianceSetup(175.0, max_iterations=10))
    with pytest.raises(NoConvergence, match="in 10 fixed-point steps") as error:
        deflect(gravity, np.zeros(6), np.full(6, 1e-2))
    assert error.value.iterations == 10


def test_compliance_must_match_the_chain(irb6600):
    gravity = GravityTorques(irb6600)
    with pytest.raises(InputError, match="`compliance` must be 6 finite numbers"):
        deflect(gravity, np.zeros(6), np.zeros(5))
    with pytest.raises(InputError, match="`compliance`"):
        deflect(gravity, np.zeros(6), np.array([0, 0, np.nan, 0, 0, 0]))


def test_zero_compliance_leaves_the_joints(irb6600):
    gravity = GravityTorques(irb6600, ComplianceSetup(175.0))
    q = random_joints(irb6600, 5, seed=6)
    result = deflect(gravity, q, np.zeros(6))
    np.testing.assert_array_equal(result.q_effective, q)
    d_dc, d_dq = deflection_jacobians(gravity, result, np.zeros(6))
    np.testing.assert_allclose(d_dq, np.broadcast_to(np.eye(6), d_dq.shape), atol=0)
    np.testing.assert_allclose(d_dc, np.eye(6) * gravity.torques(q)[:, None, :], atol=1e-9)
