"""Parameter vectors become joint placements of a copy; single and batch FK agree."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.errors import InputError, InvalidOption
from calibkit.model.chain import apply_parameters
from calibkit.model.parametric import ParametricModel


def test_parameter_names_follow_the_thesis(irb6600):
    names = set(irb6600.chain.table.names)
    expected = {*(f"alpha{i}" for i in range(1, 7)), "alphaL", *(f"a{i}" for i in range(1, 7)),
                "aL", "d1", "d2", "d3", "d4", "d5", "d6", "dL", "beta3",
                *(f"theta{i}" for i in range(1, 7)), "thetaL", "theta0", "d0"}
    assert expected <= names
    assert "beta2" not in names and "beta4" not in names
    with pytest.raises(InputError, match="unknown parameter 'joint1'"):
        irb6600.chain.table.index("joint1")


def test_apply_parameters_copies(irb6600):
    chain = irb6600.chain
    model = chain.build_model()
    before = [pin.SE3(p) for p in model.jointPlacements]
    values = chain.table.nominal().copy()
    values[chain.table.index("a2")] += 0.01
    values[chain.table.index("dL")] += 0.02
    copy = apply_parameters(model, chain, values)
    assert all(a.isApprox(b, 0.0) for a, b in zip(before, model.jointPlacements))
    assert not copy.jointPlacements[2].isApprox(model.jointPlacements[2], 1e-9)
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    data = copy.createData()
    pin.framesForwardKinematics(copy, data, q)
    expected = ParametricModel(chain, values).fk(q)
    assert data.oMf[copy.getFrameId("L")].isApprox(expected, 1e-14)


def test_parameter_changes_move_the_tip_as_the_mdh_says(irb6600):
    """a2 + 1 mm moves the tip 1 mm along x1 (= base x at q = 0); dL + 1 mm along z_L."""
    chain = irb6600.chain
    q = np.zeros(6)
    nominal = ParametricModel(chain).fk(q)
    for name, direction in (("a2", np.array([1.0, 0.0, 0.0])),
                            ("dL", nominal.rotation[:, 2])):
        values = chain.table.nominal().copy()
        values[chain.table.index(name)] += 1e-3
        moved = ParametricModel(chain, values).fk(q).translation - nominal.translation
        np.testing.assert_allclose(moved, 1e-3 * np.asarray(direction), atol=1e-12)


def test_batch_equals_single(irb6600):
    chain = irb6600.chain
    rng = np.random.default_rng(2)
    values = chain.table.nominal() + rng.normal(0, 1e-3, len(chain.table))
    model = ParametricModel(chain, values)
    q = rng.uniform(chain.lower, chain.upper, (100, 6))
    positions, rotations = model.fk_batch(q)
    for i in range(len(q)):
        single = model.fk(q[i])
        np.testing.assert_array_equal(positions[i], single.translation)
        np.testing.assert_array_equal(rotations[i], single.rotation)


def test_values_are_read_only(irb6600):
    model = ParametricModel(irb6600.chain)
    with pytest.raises(ValueError):
        model.values[0] = 1.0
    with pytest.raises(InvalidOption, match="`values` must be 43 chain parameter values"):
        ParametricModel(irb6600.chain, np.zeros(3))
    with pytest.raises(InvalidOption, match="`joints` must be joint values"):
        model.fk(np.zeros(5))


def test_tool_transform_is_the_last_segments_tool_part(ur5):
    """model.base_fold.tool_transform and tool_fixed_of are the tool parameters' part of the
    chain's last segment: with the tool parameters changed, the segment changes by exactly
    them (Trans then Rot x, y, z in that order, then tool_fixed)."""
    from calibkit.model.base_fold import TOOL_NAMES, tool_fixed_of, tool_transform

    chain = ur5.chain
    rng = np.random.default_rng(9)
    first = chain.table.nominal() + rng.normal(0.0, 1e-3, len(chain.table))
    second = first.copy()
    for name, value in zip(TOOL_NAMES, (0.03, -0.02, 0.05, 0.4, -0.7, 1.1)):
        second[chain.table.index(name)] = value
    last = chain.n_joints
    fixed = tool_fixed_of(chain)
    link_part = [chain.segment_transform(last, v) * (tool_transform(chain, v) * fixed).inverse()
                 for v in (first, second)]
    np.testing.assert_allclose(link_part[0].homogeneous, link_part[1].homogeneous, atol=1e-12)
