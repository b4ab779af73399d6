"""The kinematically equivalent parameter vectors of model.equivalent_charts: every half turn
and whole turn leaves the tip pose as it is (by Pinocchio's forward kinematics of both
vectors), and the vector nearest the reference is found back."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.model.equivalent_charts import nearest_equivalent
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import load_robot
from tests.test_urdf_arms import coaxial_wrist_urdf


def half_turned(table, values, k):
    """The half turn of frame k written out by hand: theta_k + pi; the next link's alpha,
    a, b (a y-shift of nearly coaxial axes) and beta negated and its theta - pi
    (Rz(pi) Ty(b) = Ty(-b) Rz(pi), as for Tx(a))."""
    names = table.names
    following = f"{k + 1}" if f"theta{k + 1}" in names else "L"
    turned = values.copy()
    turned[table.index(f"theta{k}")] += np.pi
    turned[table.index(f"theta{following}")] -= np.pi
    for prefix in ("alpha", "a", "b", "beta"):
        if f"{prefix}{following}" in names:
            turned[table.index(f"{prefix}{following}")] *= -1
    return turned


@pytest.fixture(params=["irb6600", "wrist"])
def chain(request, tmp_path):
    if request.param == "irb6600":  # beta3 on the parallel joints 2-3
        return load_robot("irb6600").chain
    path = tmp_path / "wrist.urdf"  # beta6 and b6 on the nearly coaxial joints 5-6
    path.write_text(coaxial_wrist_urdf("1.5708963"))
    return load_robot(str(path), "base_link", "tool").chain


def test_half_and_whole_turns_keep_the_tip_pose_and_are_undone(chain):
    rng = np.random.default_rng(3)
    table = chain.table
    values = table.nominal() + rng.normal(0, 1e-3, len(table))
    n = chain.n_joints
    joints = rng.uniform(chain.lower, chain.upper, (20, n))
    poses = ParametricModel(chain, values).fk_batch(joints)
    free = list(range(len(table)))
    for frames in ([0], [n], [2, 5], list(range(n + 1))):
        aliased = values.copy()
        for k in frames:
            aliased = half_turned(table, aliased, k)
        aliased[table.index("theta4")] += 6 * np.pi  # and three whole turns
        moved = ParametricModel(chain, aliased).fk_batch(joints)
        np.testing.assert_allclose(moved[0], poses[0], atol=1e-12)  # positions, m
        np.testing.assert_allclose(moved[1], poses[1], atol=1e-12)  # rotations
        found = nearest_equivalent(table, aliased, values, free)
        np.testing.assert_allclose(found, values, atol=1e-12, err_msg=str(frames))


def test_a_turn_that_would_move_a_held_parameter_is_not_used(chain):
    """With theta6 held (not free) the half turn of frame 5 is not available: the vector
    stays in its own chart (but for its free thetas' whole turns); the same vector, its
    values unchanged when nothing is turned."""
    table = chain.table
    values = table.nominal().copy()
    aliased = half_turned(table, values, 5)
    free = [i for i in range(len(table)) if table.names[i] != "theta6"]
    np.testing.assert_array_equal(nearest_equivalent(table, aliased, values, free), aliased)
    all_free = list(range(len(table)))
    np.testing.assert_array_equal(nearest_equivalent(table, values, values, all_free), values)


def test_an_identification_that_ends_in_another_chart_is_reported_in_the_start_chart(
        monkeypatch):
    """A solver that ends a half turn of frame 4 and a whole turn of theta2 away (the same
    robot) is reported as the plain fit: the same estimate, and the same covariance, which
    the half turn's negations of alpha5 and a5 would flip in sign against the others."""
    from calibkit.identification import identify as identify_module
    from calibkit.identification.identify import IdentifyOptions, identify
    from calibkit.identification.problem import ParameterSpace
    from calibkit.identification.solvers import SolverOutcome, evaluate, solve
    from calibkit.measurements import MeasurementKind
    from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS
    from calibkit.simulation.measurements import simulate_measurements

    chain = load_robot("irb6600").chain
    space = ParameterSpace.build(chain)
    truth = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        truth[space.table.index(name)] += deviation
    rng = np.random.default_rng(5)
    joints = rng.uniform(chain.lower, chain.upper, (30, chain.n_joints))
    data = simulate_measurements(space, truth, joints, MeasurementKind.POSE, 0.25e-3, 1e-3,
                                 rng)
    options = IdentifyOptions(model="complete")
    plain = identify(chain, data, options)

    def wandering_solve(problem, start, free, settings, at_start=None):
        outcome = solve(problem, start, free, settings, at_start)
        table = problem.space.table
        values = half_turned(table, outcome.values, 4)
        values[table.index("theta2")] += 2 * np.pi
        return SolverOutcome(values, outcome.converged, outcome.iterations,
                             evaluate(problem, values, free, False), outcome.ssq_history,
                             outcome.message)

    monkeypatch.setattr(identify_module, "solve", wandering_solve)
    wandered = identify(chain, data, options)
    negated = [space.table.index(name) for name in ("alpha5", "a5")]
    assert set(negated) <= set(wandered.free) and plain.free == wandered.free
    np.testing.assert_allclose(wandered.estimate, plain.estimate, rtol=0, atol=1e-12)
    np.testing.assert_allclose(wandered.covariance, plain.covariance, rtol=1e-7,
                               atol=1e-9 * np.abs(plain.covariance).max())
