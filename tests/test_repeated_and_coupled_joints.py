"""Messages that name the joints (review r223 items 5 and 9): a blunder whose joints another
line repeats names the pair and their difference; a rank-deficient design whose joints move
only together names them and their relation."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibkit.errors import RankDeficient
from calibkit.identification.identify import (
    IdentifyOptions,
    coupled_joints,
    identify,
    repeated_joints,
)
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.solvers import SolverSettings
from tests.helpers import pose_data, random_joints, table_5_1_robot


@pytest.fixture(scope="module")
def space(irb6600):
    return ParameterSpace.build(irb6600.chain)


def twice_measured(irb6600, space, offset_m):
    """30 poses and a 31st with the first's joints, its position ``offset_m`` off."""
    rng = np.random.default_rng(21)
    joints = random_joints(irb6600.chain, 30, rng)
    data = pose_data(space, table_5_1_robot(space), np.vstack([joints, joints[:1]]),
                     noise=(5e-5, 2.5e-4), rng=rng)
    positions = data.positions.copy()
    positions[30, 0] = positions[0, 0] + offset_m
    return replace(data, positions=positions, sigmas_from_file=True)


@pytest.mark.parametrize("loss", ["linear", "huber"])
def test_a_blunder_measured_twice_names_the_other_line_and_the_difference(irb6600, space,
                                                                          loss):
    """The 31st line repeats the first's joints with x + 1 mm, y - 0.5 mm (1.118 mm off; the
    noise is 0.05 mm): the blunder's warning names both lines, their 1.12 mm, and says to
    remove the wrong one."""
    data = twice_measured(irb6600, space, np.array([1e-3, -0.5e-3, 0.0]))
    fit = identify(irb6600.chain, data, IdentifyOptions(
        model="thesis", solver=SolverSettings(loss=loss)))
    line, first = int(data.line_numbers[30]), int(data.line_numbers[0])
    assert [o.line for o in fit.blunders] == [line]
    assert fit.repeated_blunders[0][:2] == (line, first)
    # the distance of the two measured positions, noise included (the file's, not the fit's)
    assert fit.repeated_blunders[0][2] == pytest.approx(
        np.linalg.norm(data.positions[30, 0] - data.positions[0, 0]) * 1e3, rel=1e-12)
    assert fit.repeated_blunders[0][2] == pytest.approx(np.hypot(1.0, 0.5), abs=0.01)
    assert f"lines {line} and {first} have the same joints and differ by 1.12 mm: a pose " \
           "measured twice, one of the two wrong" in fit.gross_outliers_warning
    assert fit.gross_outliers_warning.endswith("remove the wrong line and fit again")


def test_repeated_joints_pairs_only_poses_with_the_same_joints():
    """Rows 0 and 3 share joints (to 1e-7 rad), row 1 differs by 1e-5 rad in one joint: a
    blunder on row 3 pairs with row 0 only; a blunder with no twin pairs with nothing."""
    class Data:
        joints = np.array([[0.1, 0.2], [0.1, 0.20001], [0.5, 0.6], [0.1 + 1e-7, 0.2]])
        positions = np.array([[[0.0, 0.0, 0.0]], [[1.0, 0, 0]], [[2.0, 0, 0]],
                              [[0.0, 3e-3, 4e-3]]])
        line_numbers = np.array([2, 3, 4, 5])
    assert repeated_joints(Data(), [3]) == ((5, 2, pytest.approx(5.0)),)
    assert repeated_joints(Data(), [2]) == ()


def test_coupled_joints_are_the_columns_one_affine_function_of_another():
    """q3 = -1 - q2 exactly, q5 = 2 q1 + 0.3 up to 1e-6 rad: both pairs with their slope and
    intercept (least squares of the values, to 1e-9); q4 = q2 + noise of 0.05 rad is no
    pair."""
    rng = np.random.default_rng(5)
    q = rng.uniform(-2, 2, (30, 6))
    q[:, 2] = -1.0 - q[:, 1]
    q[:, 4] = 2.0 * q[:, 0] + 0.3 + rng.normal(0, 1e-6, 30)
    q[:, 3] = q[:, 1] + rng.normal(0, 0.05, 30)
    found = coupled_joints(q)
    assert [(i, j) for i, j, *_ in found] == [(1, 5), (2, 3)]
    (_, _, a15, b15, c15), (_, _, a23, b23, c23) = found
    assert (a23, b23, c23) == (pytest.approx(-1.0), pytest.approx(-1.0), pytest.approx(-1.0))
    assert a15 == pytest.approx(2.0, abs=1e-6) and b15 == pytest.approx(0.3, abs=1e-6)
    assert c15 == pytest.approx(1.0, abs=1e-9)
    assert coupled_joints(q, moving=[1, 2, 3, 4, 6]) == [found[1]]


def test_a_design_whose_joints_move_only_together_names_them(irb6600, space):
    """q3 = -1 - q2 in all 30 poses (the review's case): refused, naming joints 2 and 3 and
    their relation, not 'spread the joint values'."""
    joints = random_joints(irb6600.chain, 30, np.random.default_rng(8))
    joints[:, 2] = -1.0 - joints[:, 1]
    data = pose_data(space, table_5_1_robot(space), joints, rng=np.random.default_rng(9))
    with pytest.raises(RankDeficient) as refused:
        identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
    message = str(refused.value)
    assert "joints 2 and 3 move only together in them (q3 = -1 q2 - 1, correlation -1): add " \
           "poses that move one without the other" in message
    assert "spread the joint values" not in message
