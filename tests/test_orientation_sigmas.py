"""Orientation sigmas that disagree with the position sigmas are warned of (review r222: a
file's sgx, sgy, sgz of 0.17, the tracker's 0.17 mrad written in a rad column, weighed the
orientations a million times too little; held-out orientations came out 18-20 times worse,
with exit 0 and nothing said, and ``--sigma-rot 0.001`` doubled the training position RMS in
silence too). A variance factor scales both kinds of rows alike and cannot mend it.

The truth is a UR5 with every chain parameter 1 mm / 1 mrad off its nominal, measured with
0.02 mm and 0.1 mrad of noise at 60 poses; its held-out orientations are the true values'
poses at 100 other configurations."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.identification.identify import IdentifyOptions

SIGMA_POSITION_M, SIGMA_ROTATION_RAD = 2e-5, 1e-4


@pytest.fixture(scope="module")
def ur5_data():
    robot = ck.load_robot("ur5")
    chain = robot.chain
    rng = np.random.default_rng(222)
    values = chain.table.nominal() + rng.normal(0.0, 1e-3, len(chain.table))
    lower, upper = chain.joints.sampling_bounds()
    training = rng.uniform(0.8 * lower, 0.8 * upper, (60, chain.n_joints))
    held_out = rng.uniform(0.8 * lower, 0.8 * upper, (100, chain.n_joints))
    data = ck.simulate_measurements(robot, training, values, sigma_position_m=SIGMA_POSITION_M,
                                    sigma_rotation_rad=SIGMA_ROTATION_RAD, rng=rng)
    truth = ck.forward_kinematics(robot, held_out, values)
    return robot, data, held_out, truth


def stated(data, factor: float):
    """The data with their orientation sigmas stated ``factor`` times the true ones."""
    return dataclasses.replace(data, sigma_rotation=data.sigma_rotation * factor)


def fit(robot, data):
    """(the fit, its orientation-sigma warnings)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        calibration = ck.identify(robot, data, IdentifyOptions(model="complete"),
                                  base_known=True)
    return calibration, [str(w.message) for w in caught
                         if "orientation sigmas" in str(w.message)]


def held_out_rotation_rms_rad(calibration, held_out, truth) -> float:
    predicted = ck.forward_kinematics(calibration.robot, held_out, calibration.chain_values)
    return float(np.sqrt(np.mean([np.sum(pin.log3(p.rotation.T @ t.rotation) ** 2)
                                  for p, t in zip(predicted, truth)])))


def test_orientation_sigmas_a_thousand_times_too_large_are_warned_of(ur5_data):
    """Stated 1000 times too large: a warning saying at least about 100 times (ignored, the
    orientations miss by more than the noise, so the factor it reads is a lower bound),
    and the held-out orientation error it warns of is over 5 times the right sigmas'."""
    robot, data, held_out, truth = ur5_data
    right, none = fit(robot, data)
    assert none == []
    indicator = right.result.model_error
    assert 0.8 < indicator.orientation_ratio < 1.25  # the noise as stated
    assert indicator.noise_orientation_rms_mrad == pytest.approx(
        np.sqrt(3) * SIGMA_ROTATION_RAD * 1e3, rel=0.05)
    wrong, warned = fit(robot, stated(data, 1000.0))
    assert len(warned) == 1 and "are at least" in warned[0] and \
        "times too large for the position ones" in warned[0], warned
    factor = float(warned[0].split("are at least ")[1].split(" times")[0])
    assert 10 < factor <= 1000  # 35 here
    assert held_out_rotation_rms_rad(wrong, held_out, truth) > \
        5 * held_out_rotation_rms_rad(right, held_out, truth)


def test_orientation_sigmas_too_small_and_noise_free_data(ur5_data):
    """Stated 100 times too small: warned of as too small (or an orientation error the
    model misses), with the factor within a factor 3 of the truth; 2 times either way is
    no warning, nor are both kinds of sigmas 10 times too large, nor noise-free data."""
    robot, data, _, _ = ur5_data
    _, warned = fit(robot, stated(data, 0.01))
    assert len(warned) == 1 and "times too small for the position ones" in warned[0], warned
    factor = float(warned[0].split("are about ")[1].split(" times")[0])
    assert 100 / 3 < factor < 100 * 3
    for factor in (0.5, 2.0):
        assert fit(robot, stated(data, factor))[1] == []
    # both kinds of sigmas 10 times the noise: overstated alike, weighed right against each
    # other (the position sigmas' own warning speaks)
    both = dataclasses.replace(stated(data, 10.0), sigma_position=data.sigma_position * 10)
    assert fit(robot, both)[1] == []
    exact = ck.simulate_measurements(robot, data.joints, fit(robot, data)[0].chain_values,
                                     sigma_position_m=SIGMA_POSITION_M,
                                     sigma_rotation_rad=SIGMA_ROTATION_RAD)
    assert fit(robot, stated(exact, 1000.0))[1] == []


@pytest.fixture(scope="module")
def tool_rotated_data():
    """Review r222b's case on the built-in IRB 6600: a rigid truth, the nominal robot with
    only its tool rotated 1 mrad about the tool's x (the thesis model cannot represent it),
    measured with 0.03 mm and 0.1 mrad of noise at 60 poses; the rotation composed here,
    not through calibkit's tool parameters (no tool offset: the positions stay)."""
    robot = ck.load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(2222)
    lower, upper = chain.joints.sampling_bounds()
    joints = rng.uniform(0.7 * lower, 0.7 * upper, (60, chain.n_joints))
    nominal = ck.simulate_measurements(robot, joints, sigma_position_m=3e-5,
                                       sigma_rotation_rad=SIGMA_ROTATION_RAD, rng=rng)
    turned = nominal.rotations @ pin.exp3(np.array([1e-3, 0.0, 0.0]))
    return robot, dataclasses.replace(nominal, rotations=turned)


def warnings_of(robot, data, model):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        calibration = ck.identify(robot, data, IdentifyOptions(model=model))
    return calibration, [str(w.message) for w in caught]


def test_a_tool_rotation_the_thesis_model_misses_is_not_blamed_on_right_sigmas(
        tool_rotated_data):
    """Right sigmas, thesis model: the complete-model check names the error and predicts
    the orientation RMS down to the noise (sqrt(3) 0.1 mrad), and no orientation-sigma
    warning says they are too small (review r222b: 'about 5.93 times too small'); the same
    data with the sigmas 100 times too small, complete model: that warning still comes."""
    robot, data = tool_rotated_data
    calibration, said = warnings_of(robot, data, "thesis")
    check = calibration.complete_model_check
    assert check.warning is not None and check.warning in said
    noise = np.sqrt(3) * SIGMA_ROTATION_RAD * 1e3
    assert check.training_orientation_rms_mrad > 4 * noise  # about 1 mrad left
    assert check.predicted_orientation_rms_mrad == pytest.approx(noise, rel=0.2)
    assert check.explains_orientation
    assert [w for w in said if "orientation sigmas" in w] == []
    _, small = warnings_of(robot, stated(data, 0.01), "complete")
    small = [w for w in small if "orientation sigmas" in w]
    assert len(small) == 1 and "times too small for the position ones" in small[0], small
    # thesis with the sigmas 100 times too small: the step leaves 100 times what they
    # predict, which no model error explains, so the warning stays beside the check's
    _, both = warnings_of(robot, stated(data, 0.01), "thesis")
    assert len([w for w in both if "times too small for the position ones" in w]) == 1


@pytest.mark.parametrize("factor", [1000.0, 30.0])
def test_position_sigmas_stated_far_too_large_are_named(ur5_data, factor):
    """Position sigmas stated ``factor`` times the true noise in memory (review r223 api M1:
    20 mm for a 0.02 mm tracker, a predicted error 320 times the true one, no word): the
    warning names them with a factor that is a lower bound of the truth's and above a
    third of it; the true sigmas are not warned of."""
    robot, data, held_out, truth = ur5_data
    overstated = dataclasses.replace(data, sigma_position=data.sigma_position * factor)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        ck.identify(robot, overstated, IdentifyOptions(model="complete"), base_known=True)
    named = [str(w.message) for w in caught if "too large for the orientation ones"
             in str(w.message)]
    assert len(named) == 1, [str(w.message) for w in caught]
    said = float(named[0].split(" are at least ")[1].split(" times")[0])
    assert factor / 3 < said <= factor * 1.05, said
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        ck.identify(robot, data, IdentifyOptions(model="complete"), base_known=True)
    assert not [w for w in caught if "too large for the orientation" in str(w.message)]


def test_overstated_sigmas_taken_a_priori_in_memory_are_named(ur5_data):
    """Both kinds of sigmas stated 10 times the noise in memory and taken a-priori: the
    standard errors are then 10 times too large, which only a file's sigmas had been told
    of (review r223 api M1)."""
    robot, data, _, _ = ur5_data
    overstated = dataclasses.replace(data, sigma_position=data.sigma_position * 10,
                                     sigma_rotation=data.sigma_rotation * 10,
                                     sigmas_from_file=False)  # a script's arrays
    assert overstated.sigmas_stated
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        fit = ck.identify(robot, overstated, IdentifyOptions(
            model="complete", variance_factor="a-priori"), base_known=True)
    assert fit.result.variance_factor == 1.0
    named = [str(w.message) for w in caught if "they are overstated" in str(w.message)]
    assert len(named) == 1, [str(w.message) for w in caught]
