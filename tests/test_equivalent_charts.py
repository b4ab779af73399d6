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
    a, beta negated and its theta - pi."""
    names = table.names
    following = f"{k + 1}" if f"theta{k + 1}" in names else "L"
    turned = values.copy()
    turned[table.index(f"theta{k}")] += np.pi
    turned[table.index(f"theta{following}")] -= np.pi
    for prefix in ("alpha", "a", "beta"):
        if f"{prefix}{following}" in names:
            turned[table.index(f"{prefix}{following}")] *= -1
    return turned


@pytest.fixture(params=["irb6600", "wrist"])
def chain(request, tmp_path):
    if request.param == "irb6600":  # beta3 on the parallel joints 2-3
        return load_robot("irb6600").chain
    path = tmp_path / "wrist.urdf"  # beta6 on the coaxial joints 5-6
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
