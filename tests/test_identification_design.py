"""Identifiability decisions: the QR tolerance, rank-deficient designs and the joints they
name, the structural analysis's cache, and the blocked QR (TSQR) behind them."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

from calibkit.errors import NumericalError, RankDeficient
from calibkit.identification import identifiability
from calibkit.identification.identifiability import (
    classify_columns,
    random_design,
    structural_identifiability,
)
from calibkit.identification.identify import (
    BARELY_MOVING_FRACTION,
    IdentifyOptions,
    barely_moving_joints,
    identify,
)
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import gauss_newton_step
from calibkit.identification.tall_qr import reduced_least_squares, triangular_factor
from calibkit.measurements import MeasurementKind
from calibkit.model.chain import JointType
from tests.helpers import pose_data, random_joints, table_5_1_robot

EPS = np.finfo(float).eps


@pytest.mark.parametrize("rows", [100, 10_000])  # one QR, and the blocked (TSQR) path
def test_qr_tolerance_is_the_square_root_of_epsilon_of_the_largest_column(rows):
    """Column 3 = 0.5 column 1 + delta b (b a unit vector orthogonal to columns 1 and 2), so
    its R(3,3) is delta: identifiable at 10x the tolerance, dependent (N) at 0.1x."""
    rng = np.random.default_rng(50)
    basis, _ = np.linalg.qr(rng.normal(size=(rows, 3)))
    first = 7.0 * basis[:, 0]
    second = 2.0 * basis[:, 0] + 3.0 * basis[:, 1]
    scale = max(np.linalg.norm(first), np.linalg.norm(second))
    tolerance = np.sqrt(EPS) * scale
    for multiple, expected in ((10.0, "I"), (0.1, "N")):
        third = 0.5 * first + multiple * tolerance * basis[:, 2]
        jacobian = np.column_stack([first, second, third])
        r_33 = abs(np.linalg.qr(jacobian, mode="r")[2, 2])
        assert r_33 == pytest.approx(multiple * tolerance, rel=1e-2)  # where we meant it
        result = classify_columns(jacobian, [0, 1, 2])
        assert result.status(0) == result.status(1) == "I"
        assert result.status(2) == expected, multiple
        assert result.rank == (3 if expected == "I" else 2)
        # given its R factor instead, with the row count of the Jacobian: the same decisions
        factor = triangular_factor(jacobian)
        assert classify_columns(factor, [0, 1, 2], rows=rows) == result


def test_a_column_below_the_tolerance_has_no_effect():
    rng = np.random.default_rng(51)
    jacobian = rng.normal(size=(60, 3))
    jacobian[:, 1] *= np.sqrt(EPS) * np.linalg.norm(jacobian, axis=0).max() * 0.5 / np.linalg.norm(
        jacobian[:, 1])
    result = classify_columns(jacobian, [0, 1, 2])
    assert result.no_effect == (1,) and result.identifiable == (0, 2)


def test_a_joint_that_never_moves_is_named(irb6600):
    """Joint 3 constant: the parameters that lose their excitation come after it in the column
    order (link 4), but the message and the error name joint 3 (1-based)."""
    space = ParameterSpace.build(irb6600.chain)
    rng = np.random.default_rng(52)
    joints = random_joints(irb6600.chain, 30, rng)
    joints[:, 2] = 0.3
    data = pose_data(space, table_5_1_robot(space), joints, rng=rng)
    with pytest.raises(RankDeficient) as caught:
        identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
    error = caught.value
    assert isinstance(error, NumericalError)
    assert error.joints == (3,)
    assert error.parameters == ("a4", "d4", "alpha4", "theta4")
    message = str(error)
    assert message.startswith("rank-deficient design: a4, d4, alpha4, theta4 ")
    assert "joint 3 barely moves" in message and "joint 4" not in message
    assert "`fixed`" in message and "--" not in message


def test_a_rank_deficiency_without_a_still_joint_names_no_joint(irb6600):
    space = ParameterSpace.build(irb6600.chain)
    rng = np.random.default_rng(15)
    joints = random_joints(irb6600.chain, 30, rng)
    joints[:, 2] = -joints[:, 1]  # joints 2 and 3 move, but always together
    data = pose_data(space, table_5_1_robot(space), joints, rng=rng)
    with pytest.raises(RankDeficient) as caught:
        identify(irb6600.chain, data, IdentifyOptions(model="thesis"))
    assert caught.value.joints == ()
    assert caught.value.parameters == ("a4", "d4")
    assert "barely" not in str(caught.value)


def test_barely_moving_means_less_than_one_percent_of_the_joint_range(irb6600):
    chain = irb6600.chain
    span = chain.upper - chain.lower
    rng = np.random.default_rng(53)
    joints = random_joints(chain, 20, rng)
    joints[:, 0] = 0.1 + np.linspace(0.0, 0.99 * BARELY_MOVING_FRACTION * span[0], 20)
    joints[:, 4] = -0.2 + np.linspace(0.0, 1.01 * BARELY_MOVING_FRACTION * span[4], 20)
    assert BARELY_MOVING_FRACTION == 0.01
    assert barely_moving_joints(chain, joints) == [1]


@pytest.fixture(scope="module")
def prismatic_arm(irb6600):
    """The IRB 6600 with a sliding third joint (its limit numbers kept, read as metres): same
    parameter table, values and limits, another structure (a4 and d4 become dependent)."""
    types = list(irb6600.mdh.joints.types)
    types[2] = JointType.PRISMATIC
    return replace(irb6600.mdh, joints=replace(irb6600.mdh.joints, types=tuple(types))).to_chain()


def uncached(space, kind, values, candidates):
    """The structural analysis done again, on the chain as given, without any cache."""
    design = random_design(space, kind, 60, 0)
    _, jacobian = CalibrationProblem(space, design).residuals(values, jacobian=True)
    return classify_columns(jacobian, candidates)


def test_structural_cache_is_shared_by_base_guesses_and_never_crosses_robots(irb6600,
                                                                            prismatic_arm):
    kind = MeasurementKind.POSE
    identifiability._STRUCTURAL_CACHE.clear()
    space = ParameterSpace.build(irb6600.chain)
    values = space.table.nominal()
    candidates = candidate_parameters(space, "thesis", kind)
    first = structural_identifiability(space, kind, values, candidates)
    assert first == uncached(space, kind, values, candidates)
    # prepare() puts a guessed base transform in front of a new chain for every data set
    guessed = pin.SE3(pin.exp3(np.array([0.3, -0.2, 2.0])), np.array([2.5, -0.8, -0.3]))
    moved = ParameterSpace.build(replace(irb6600.mdh, base_fixed=guessed).to_chain())
    assert moved.chain is not space.chain
    again = structural_identifiability(moved, kind, values, candidates)
    assert again is first  # the same entry ...
    assert again == uncached(moved, kind, values, candidates)  # ... and the right answer
    # same parameter names, kinds and values, different structure: its own entry
    other = ParameterSpace.build(prismatic_arm)
    assert other.table.names == space.table.names
    result = structural_identifiability(other, kind, values, candidates)
    assert result == uncached(other, kind, values, candidates)
    assert result != first and "a4" in [other.table[i].name for i in result.not_identifiable]
    # a constant that is not in front of everything, or other limits: other entries too
    tool = ParameterSpace.build(replace(irb6600.mdh, tool_fixed=guessed).to_chain())
    assert structural_identifiability(tool, kind, values, candidates) is not first
    upper = irb6600.mdh.joints.upper.copy()
    upper[1] *= 0.5
    limits = ParameterSpace.build(
        replace(irb6600.mdh, joints=replace(irb6600.mdh.joints, upper=upper)).to_chain())
    assert structural_identifiability(limits, kind, values, candidates) is not first
    # and other values, candidates or measurement kinds
    shifted = values.copy()
    shifted[space.table.index("a2")] += 1e-3
    assert structural_identifiability(space, kind, shifted, candidates) is not first
    assert structural_identifiability(space, kind, values, candidates[1:]) is not first
    with_marker = ParameterSpace.build(irb6600.chain, (1,))
    marker_values = with_marker.table.nominal()
    as_pose = structural_identifiability(with_marker, kind, marker_values, candidates)
    as_position = structural_identifiability(with_marker, MeasurementKind.POSITION,
                                             marker_values, candidates)
    assert as_position is not as_pose


def test_tsqr_factor_is_the_householder_factor():
    rng = np.random.default_rng(54)
    matrix = rng.normal(size=(9_000, 7)) * np.array([1, 10, 1e-3, 5, 1, 1e2, 1])
    extra = rng.normal(size=9_000)
    blocked = triangular_factor(matrix, extra, block_rows=1000)
    direct = np.linalg.qr(np.column_stack([matrix, extra]), mode="r")
    assert blocked.shape == (8, 8)
    np.testing.assert_allclose(np.abs(blocked), np.abs(direct), rtol=1e-9,
                               atol=1e-12 * np.abs(direct).max())
    assert np.allclose(np.tril(blocked, -1), 0.0)
    gram = np.column_stack([matrix, extra]).T @ np.column_stack([matrix, extra])
    np.testing.assert_allclose(blocked.T @ blocked, gram, rtol=1e-10, atol=1e-8)


def test_reduced_least_squares_has_the_same_solution_and_residual_norm():
    rng = np.random.default_rng(55)
    jacobian = rng.normal(size=(5_000, 6))
    residual = jacobian @ rng.normal(size=6) + rng.normal(size=5_000)
    matrix, vector = reduced_least_squares(jacobian, residual)
    assert matrix.shape == (7, 6) and vector.shape == (7,)
    full = np.linalg.lstsq(jacobian, residual, rcond=None)[0]
    small = np.linalg.lstsq(matrix, vector, rcond=None)[0]
    np.testing.assert_allclose(small, full, rtol=1e-10)
    for step in (np.zeros(6), rng.normal(size=6)):  # |J d + r| for any step d
        assert np.linalg.norm(matrix @ step + vector) == pytest.approx(
            np.linalg.norm(jacobian @ step + residual), rel=1e-12)


def test_gauss_newton_step_is_the_least_squares_step():
    """The QR step -R^-1 z equals the normal equations' -(J^T J)^-1 J^T r on a full-rank
    system (tall, and in reduced form [R; 0], [z; rho]), and a singular system gets the
    minimum-norm step (numpy's SVD least squares) instead of a division by zero."""
    rng = np.random.default_rng(61)
    jacobian, residual = rng.normal(size=(180, 26)), rng.normal(size=180)
    normal = -np.linalg.solve(jacobian.T @ jacobian, jacobian.T @ residual)
    np.testing.assert_allclose(gauss_newton_step(jacobian, residual), normal, rtol=1e-10)
    matrix, vector = reduced_least_squares(jacobian, residual)
    np.testing.assert_allclose(gauss_newton_step(matrix, vector), normal, rtol=1e-10)
    singular = jacobian.copy()
    singular[:, 5] = 2.0 * singular[:, 4]
    step = gauss_newton_step(singular, residual)
    np.testing.assert_allclose(step, -np.linalg.pinv(singular) @ residual, rtol=1e-8)
    assert np.isclose(step[5], 2.0 * step[4])  # minimum norm along the dependent pair
