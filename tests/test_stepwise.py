"""Forward selection by PRESS (calibkit.identification.stepwise) from one model towards
another whose candidates do not contain the first's: the trials keep the base model free."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.stepwise import forward_selection, press
from tests.helpers import pose_data, random_joints, shared_data_missing, table_5_1_robot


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
    warned = [w for w in selected.warnings if w.startswith("PRESS left out")]
    assert len(warned) <= 1
    return (warned[0] if warned else None,
            selected.rms(validation)["position_mm"], full.rms(validation)["position_mm"])


def _six_poses_and_held_out(robot, seed, deviation, **measured):
    """6 identification poses and 200 held-out ones (0.8 of the joint ranges) of ``robot``
    with a normal ``deviation`` (m and rad) on every arm link parameter, 0.05 mm noise."""
    import calibkit as ck

    rng = np.random.default_rng(seed)
    table = robot.chain.table
    true = table.nominal().copy()
    for i, parameter in enumerate(table):
        if parameter.link.isdigit() and parameter.link != "0":
            true[i] += rng.normal(0.0, deviation)
    lower, upper = robot.chain.lower, robot.chain.upper
    sets = []
    for count in (6, 200):
        joints = rng.uniform(0.8 * lower, 0.8 * upper, (count, len(lower)))
        sets.append(ck.simulate_measurements(robot, joints, true, sigma_position_m=5e-5,
                                             rng=rng, **measured))
    return sets


def test_press_that_left_out_the_robots_errors_says_so(tmp_path):
    """6 poses of the UR5 example (3 markers, file sigmas): PRESS keeps 21 of 33 parameters
    and leaves 15 times the noise, which the complete model's step brings to the noise. The
    warning names them; the held-out poses decide the advice, and agree with it: the step
    validates at 0.37 mm against PRESS's 5.26, the complete model's own fit at 0.41. Without
    held-out poses the warning says only they can tell."""
    import calibkit as ck

    lines = UR5_EXAMPLE.read_text().splitlines()
    (tmp_path / "u6.csv").write_text("\n".join(lines[:7]) + "\n")
    (tmp_path / "uval.csv").write_text("\n".join([lines[0], *lines[7:]]) + "\n")
    ur5 = ck.load_robot("ur5")
    train = ck.read_measurements(tmp_path / "u6.csv", ur5)
    validation = ck.read_measurements(tmp_path / "uval.csv", ur5)
    options = ck.IdentifyOptions(model="complete")
    warning, selected, full = _press_and_full(ur5, train, validation, options)
    assert full < 0.1 * selected
    assert warning is not None and warning.startswith("PRESS left out 12 parameters")
    assert "from 1.05 mm to about 0.0598 mm, within 2 times the 0.0677 mm the stated " \
        "sigmas leave" in warning
    stepped = float(warning.split("the step validates at ")[1].split(" mm")[0])
    assert stepped == pytest.approx(full, rel=0.2) and f"this fit's {selected:.4g} mm" in warning
    assert warning.endswith("identify the complete model (no `parameter_selection`), or on "
                            "more poses")
    # summary.json's complete_model entry holds the warning and its held-out evidence
    press = ck.identify(ur5, train, options, validation=validation,
                        parameter_selection="press", warn=False)
    entry = press.summary()["model_error"]["complete_model"]
    assert entry["parameter_selection"] == "press" and entry["warning"] == warning
    assert entry["held_out_position_rms_mm"]["step"] == pytest.approx(stepped, abs=5e-5)
    assert entry["held_out_position_rms_mm"]["fit"] == pytest.approx(selected, rel=1e-12)
    alone = ck.identify(ur5, train, options, parameter_selection="press", warn=False)
    told = [w for w in alone.warnings if w.startswith("PRESS left out")]
    assert len(told) == 1 and "whether 6 poses (54 equations) estimate the complete " \
        "model's 33 parameters well, only held-out poses tell" in told[0]
    # the residual is PRESS's doing: not blamed on the sigmas or compliance besides
    assert not [w for w in alone.warnings if "the sigmas are understated" in w]


def test_press_on_too_few_poses_for_either_model_says_so():
    """A Panda with 0.5 mm / 0.5 mrad errors on 6 marker poses: PRESS leaves 14 times the
    noise and the complete model's step fits to it, but 6 poses do not estimate the complete
    model (its step validates at 27.7 mm, its own fit at 27.8, PRESS at 2.9): the warning
    says neither is estimated well, and does not send the user to the complete model."""
    import calibkit as ck

    panda = ck.load_robot("panda")
    train, validation = _six_poses_and_held_out(
        panda, 108, 5e-4, kind=ck.MeasurementKind.POSITION,
        markers_m=[[0.06, 0, 0.03], [-0.03, 0.052, 0.03], [-0.03, -0.052, 0.03]])
    warning, selected, full = _press_and_full(panda, train, validation,
                                              ck.IdentifyOptions(model="complete"))
    assert full > 5 * selected
    assert warning is not None and "but the step validates at" in warning
    assert warning.endswith(f"no better than this fit's {selected:.4g} mm: 6 poses estimate "
                            "neither well; identify on more poses")


@pytest.mark.skipif(shared_data_missing(TIAGO), reason="shared TIAGo data not present")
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


def test_press_on_six_full_poses_is_told_what_it_left_out():
    """A UR5 with 1 mm / 1 mrad errors, 6 full poses: the complete model's 30 parameters
    leave 6 redundant equations, whose F test cannot reach 1e-6 (p = 3.9e-6); the RMS
    ratios (6.7 times the noise, down to 1.0) and p < 1e-3 do, and the held-out poses agree
    (the complete model validates at 0.19 mm against PRESS's 3.07)."""
    import calibkit as ck

    ur5 = ck.load_robot("ur5")
    train, validation = _six_poses_and_held_out(ur5, 100, 1e-3, sigma_rotation_rad=1e-4)
    warning, selected, full = _press_and_full(ur5, train, validation,
                                              ck.IdentifyOptions(model="complete"))
    assert full < 0.1 * selected
    assert warning is not None and "F test p = 3.9e-06" in warning
    assert warning.endswith("identify the complete model (no `parameter_selection`), or on "
                            "more poses")
