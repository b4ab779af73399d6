"""Every column of the analytic residual Jacobian equals central finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.identification.models import MODELS, candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.simulation.measurements import simulate_measurements
from tests.helpers import coaxial_urdf, random_joints

STEP = 1e-6


def problem_for(robot, kind, rng):
    markers = (1, 2) if kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(robot.chain, markers)
    true_values = space.table.nominal() + rng.normal(0.0, 2e-3, len(space.table))
    if markers:  # markers off the flange axis
        true_values[space.n_chain:] = rng.normal(0.0, 0.08, 3 * len(markers))
    joints = random_joints(robot.chain, 6, rng)
    measured = simulate_measurements(space, true_values, joints, kind, 1e-4, 1e-3, rng)
    # evaluate away from the truth so that the orientation errors are not ~0
    values = true_values + rng.normal(0.0, 3e-3, len(true_values))
    return CalibrationProblem(space, measured), values


@pytest.fixture(scope="module")
def coaxial(tmp_path_factory):
    """A 6R arm whose joints 1 and 2 are coaxial: link 2 has the y shift b2."""
    import calibkit as ck

    path = tmp_path_factory.mktemp("coaxial") / "coax.urdf"
    path.write_text(coaxial_urdf())
    robot = ck.load_robot(str(path), "base_link", "tool")
    assert "b2" in robot.chain.table.names
    return robot


ROBOTS = ("irb6600", "ur5", "coaxial")
KINDS = (MeasurementKind.POSE, MeasurementKind.POSITION)


@pytest.mark.parametrize("robot_name", ROBOTS)
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("model", MODELS)
def test_residual_jacobian_matches_central_differences(request, robot_name, kind, model):
    robot = request.getfixturevalue(robot_name)
    # a fixed seed per case (not hash(), which Python randomises per process)
    seed = 100 * ROBOTS.index(robot_name) + 10 * KINDS.index(kind) + MODELS.index(model)
    rng = np.random.default_rng(seed)
    problem, values = problem_for(robot, kind, rng)
    _, jacobian = problem.residuals(values, jacobian=True)
    for k in candidate_parameters(problem.space, model, kind):
        plus, minus = values.copy(), values.copy()
        plus[k] += STEP
        minus[k] -= STEP
        numeric = (problem.residuals(plus)[0] - problem.residuals(minus)[0]) / (2 * STEP)
        scale = max(np.abs(numeric).max(), 1e-12)
        assert np.abs(jacobian[:, k] - numeric).max() <= 1e-6 * scale, \
            problem.space.table[k].name


@pytest.mark.parametrize("robot_name", ROBOTS)
def test_tip_jacobian_is_the_pose_derivative(request, robot_name):
    """The identification Jacobian (Eq. 4.19-4.23) against FD of the tip pose."""
    import pinocchio as pin

    chain = request.getfixturevalue(robot_name).chain
    rng = np.random.default_rng(3)
    values = chain.table.nominal() + rng.normal(0, 1e-2, len(chain.table))
    q = random_joints(chain, 4, rng)
    jacobian = KinematicJacobian(chain, values).evaluate(q).jacobian
    for k in range(len(values)):
        plus, minus = values.copy(), values.copy()
        plus[k] += STEP
        minus[k] -= STEP
        p_plus, r_plus = ParametricModel(chain, plus).fk_batch(q)
        p_minus, r_minus = ParametricModel(chain, minus).fk_batch(q)
        d_position = (p_plus - p_minus) / (2 * STEP)
        d_rotation = np.array([pin.log3(a @ b.T) for a, b in zip(r_plus, r_minus)]) / (2 * STEP)
        np.testing.assert_allclose(jacobian[:, :3, k], d_position, atol=1e-8)
        np.testing.assert_allclose(jacobian[:, 3:, k], d_rotation, atol=1e-8)
