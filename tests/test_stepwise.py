"""Forward selection by PRESS (calibkit.identification.stepwise) from one model towards
another whose candidates do not contain the first's: the trials keep the base model free."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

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


UR5_EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "ur5" / "measurements.csv"
TIAGO = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"


def _press_and_full(robot, train, validation, options):
    """(PRESS's calibration, the full model's, the PRESS warning or None, validation RMS
    of each in mm)."""
    import calibkit as ck

    selected = ck.identify(robot, train, options, validation=validation,
                           parameter_selection="press", warn=False)
    full = ck.identify(robot, train, options, validation=validation, warn=False)
    check = selected.complete_model_check
    return (None if check is None else check.press_warning,
            selected.rms(validation)["position_mm"], full.rms(validation)["position_mm"])


def test_press_that_left_out_the_robots_errors_says_so(tmp_path):
    """6 poses of the UR5 example (3 markers, file sigmas): PRESS keeps 21 of 33 parameters
    and leaves 15 times the noise, which the complete model's step brings to the noise. The
    warning names them, and the held-out poses agree: the complete model validates over ten
    times better (0.41 against 5.26 mm)."""
    import calibkit as ck

    lines = UR5_EXAMPLE.read_text().splitlines()
    (tmp_path / "u6.csv").write_text("\n".join(lines[:7]) + "\n")
    (tmp_path / "uval.csv").write_text("\n".join([lines[0], *lines[7:]]) + "\n")
    ur5 = ck.load_robot("ur5")
    warning, selected, full = _press_and_full(
        ur5, ck.read_measurements(tmp_path / "u6.csv", ur5),
        ck.read_measurements(tmp_path / "uval.csv", ur5), ck.IdentifyOptions(model="complete"))
    assert full < 0.1 * selected
    assert warning is not None and warning.startswith("PRESS left out 12 parameters")
    assert "from 1.05 mm to about 0.0598 mm" in warning and "one pose out of 6" in warning


@pytest.mark.skipif(not TIAGO.is_dir(), reason="shared TIAGo data not present")
@pytest.mark.parametrize("markers", [[1], [1, 2, 3, 4]])
def test_press_on_real_data_that_generalises_is_not_told_it_left_the_errors_out(markers):
    """The real TIAGo sessions: PRESS validates better than the complete model on the
    other day (3.19 against 4.17 mm with one marker), and the complete model's step leaves
    3-4 times the noise (1.6 mm of 0.47): no warning."""
    import calibkit as ck

    robot = ck.load_robot(str(TIAGO / "tiago_48_schunk.urdf"), base="base_link",
                          tip="wrist_ft_tool_link")
    read = [ck.read_measurements(TIAGO / f"qualisys_2021-11-{day}_static_postures.csv", robot,
                                 length_unit="m", sigma_position_m=3e-4, markers=markers)
            for day in (30, 26)]
    warning, selected, full = _press_and_full(robot, *read,
                                              ck.IdentifyOptions(model="complete"))
    assert selected < full
    assert warning is None
