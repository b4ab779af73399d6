"""Forward selection by PRESS (calibkit.identification.stepwise) from one model towards
another whose candidates do not contain the first's: the trials keep the base model free."""

from __future__ import annotations

import numpy as np

from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.stepwise import forward_selection, press
from tests.helpers import pose_data, random_joints, table_5_1_robot


def test_offsets_grow_towards_the_thesis_model_with_a_known_base(irb6600):
    """offsets (base, tool, joint zeros) towards thesis with the base known: the thesis
    model's candidates have no base_* or tool_*, and the trials fitted the candidate model
    alone, so every trial lost the tool and none was accepted (16 parameters, 6 mm, where
    the thesis model fits to 0.03 mm). Now each chosen set keeps the base model's parameters,
    and the selection ends near the full thesis model's PRESS."""
    space = ParameterSpace.build(irb6600.chain)
    true = table_5_1_robot(space)
    joints = random_joints(irb6600.chain, 60, np.random.default_rng(21), fraction=0.8)
    data = pose_data(space, true, joints, noise=(5e-5, 2.5e-4), rng=np.random.default_rng(22))
    options = IdentifyOptions(model="thesis")
    start = space.table.nominal()
    found = forward_selection(irb6600.chain, data, options, start, "offsets", "thesis")
    base = identify(irb6600.chain, data, IdentifyOptions(model="offsets"), initial=start)
    full = identify(irb6600.chain, data, options, initial=start)
    assert set(base.free) <= set(found.result.free)
    assert len(found.added) >= 10
    assert found.press_history == sorted(found.press_history, reverse=True)
    assert press(found.result, data) < 2.0 * press(full, data) < 0.01 * press(base, data)
