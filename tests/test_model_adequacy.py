"""The complete-model check of a fit (identification.adequacy): one Gauss-Newton step of the
complete model's columns from the fit predicts what the complete model itself reaches, and
its F test tells an error the fitted model cannot represent from noise."""

from __future__ import annotations

import numpy as np

import calibkit as ck
from calibkit.identification.problem import ParameterSpace
from tests.helpers import table_5_1_robot


def fits(tool_error: bool, seed: int):
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(seed)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (60, 6))
    true_values = table_5_1_robot(ParameterSpace.build(robot.chain))
    if tool_error:  # a tilt about y6 and a shift along y6: no thesis parameter has them
        table = robot.chain.table
        true_values[table.index("tool_ry")] += 2e-3
        true_values[table.index("tool_y")] += 1e-3
    data = ck.simulate_measurements(robot, joints, true_values, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    thesis = ck.identify(robot, data, ck.IdentifyOptions(model="thesis"), base_known=True)
    complete = ck.identify(robot, data, ck.IdentifyOptions(model="complete"), base_known=True)
    return thesis, complete


def test_an_error_outside_the_thesis_model_is_found_and_its_size_predicted():
    """A 2 mrad / 1 mm tool error the thesis model cannot represent: the check predicts the
    complete model's own training RMS (fitted separately) to 2 %, with a p-value of ~0,
    and warns; the complete model's own check is None."""
    thesis, complete = fits(tool_error=True, seed=3)
    check = thesis.complete_model_check
    reached = complete.result.model_error.training_position_rms_mm
    assert check.training_position_rms_mm > 3 * reached  # the thesis fit is far off (5x)
    assert abs(check.predicted_position_rms_mm - reached) < 0.02 * reached
    assert check.extra_parameters == len(complete.result.free) - len(thesis.result.free)
    assert check.p_value < 1e-12 and check.material
    assert "identify with --model complete" in check.warning
    summary = thesis.summary()["model_error"]["complete_model"]
    assert summary["warning"] == check.warning
    assert complete.complete_model_check is None


def test_no_error_outside_the_thesis_model_is_no_warning():
    """Table 5.1's deviations (all in the thesis model): the extra parameters remove only
    noise; the F statistic follows F(extra, dof), so p < 1e-4 has a probability of 1e-4 per
    seed (three seeds here), and the prediction still equals the complete model's RMS."""
    for seed in (4, 5, 6):
        thesis, complete = fits(tool_error=False, seed=seed)
        check = thesis.complete_model_check
        assert check.p_value > 1e-4 and check.warning is None
        reached = complete.result.model_error.training_position_rms_mm
        assert abs(check.predicted_position_rms_mm - reached) < 0.01 * reached
