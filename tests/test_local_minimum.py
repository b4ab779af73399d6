"""A robot far from its nominal model: the thesis model's fit from the nominal can stop in a
local minimum (review r223 numerics 1: IRB 6600 truths of the thesis model 50 mm / 50 mrad
from the nominal, 7 of 15 fits stopped at 0.66-27 mm, and 6 more were refused as orientations
of another Euler convention). The minima are the thesis model's own: the same 26 parameters
fitted from the truth reach the noise, Gauss-Newton stops where LM does, and the complete
model (its base and tool six-dof transforms) reaches the noise from the nominal. calibkit
says so instead of blaming the orientations."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.errors import InputError
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.measurements import MeasurementKind

SIGMA_POSITION_M, SIGMA_ROTATION_RAD = 5e-5, 2.5e-4
NOISE_NORM_MM = math.sqrt(3.0) * SIGMA_POSITION_M * 1e3
THESIS_FREE = ("a1", "d1", "alpha1", "theta1", "a2", "d2", "alpha2", "theta2", "a3", "alpha3",
               "theta3", "beta3", "a4", "d4", "alpha4", "theta4", "a5", "d5", "alpha5",
               "theta5", "a6", "d6", "alpha6", "theta6", "aL", "alphaL")


def _case(seed: int):
    """(robot, true values, 30 poses) of a truth whose thesis parameters are up to 50 mm /
    50 mrad (uniform) from the nominal."""
    robot = ck.load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(seed)
    values = chain.table.nominal().copy()
    moved = [i for i, p in enumerate(chain.table) if p.name in THESIS_FREE]
    values[moved] += rng.uniform(-0.05, 0.05, len(moved))
    joints = rng.uniform(chain.lower, chain.upper, (30, chain.n_joints))
    return robot, values, ck.simulate_measurements(
        robot, joints, values, sigma_position_m=SIGMA_POSITION_M,
        sigma_rotation_rad=SIGMA_ROTATION_RAD, rng=rng)


def test_a_local_minimum_is_said_to_be_one_and_is_the_models():
    robot, values, data = _case(3)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = ck.identify(robot, data, IdentifyOptions(model="thesis"), base_known=True)
    stopped = fit.summary()["rms_after"]["position_mm"]
    assert stopped > 50 * NOISE_NORM_MM, stopped
    check = [str(w.message) for w in caught if issubclass(w.category, CalibkitWarning)
             and "complete model's" in str(w.message)]
    assert len(check) == 1 and "or its fit stopped in a local minimum" in check[0], check
    # the same parameters fitted from the truth reach the noise: a minimum of the model's
    from_truth = identify(robot.chain, data, IdentifyOptions(model="thesis"), initial=values,
                          candidates=fit.result.free)
    assert from_truth.model_error.training_position_rms_mm < 1.2 * NOISE_NORM_MM
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        complete = ck.identify(robot, data, IdentifyOptions(model="complete"), base_known=True)
    assert complete.summary()["rms_after"]["position_mm"] < 1.2 * NOISE_NORM_MM


def test_orientations_the_complete_model_fits_are_not_blamed():
    """The positions alone fit at the noise where the poses stop far (the hint that blamed
    another Euler convention fired there); the complete model fits the poses too, so the
    orientations are not blamed: what is left is the known base's check (the truth moved
    joint 1's frame 54 mm)."""
    robot, _, data = _case(4)
    alone = dataclasses.replace(data, kind=MeasurementKind.POSITION, rotations=None,
                                sigma_rotation=None, point_is_frame=True)
    positions = identify(robot.chain, alone, IdentifyOptions(model="thesis"))
    assert positions.model_error.ratio < 3
    with pytest.raises(InputError) as raised:
        ck.identify(robot, data, IdentifyOptions(model="thesis"), base_known=True)
    assert "moves joint 1's frame" in str(raised.value)
    assert "Euler" not in str(raised.value)


def test_a_start_off_the_nominal_identifies_the_models_parameters():
    """A start a previous calibration gives (alphaL 2 mrad, alpha6 3 mrad): the same 26
    parameters as from the nominal, and the same minimum. The identifiable set had been
    found at the start values, where thetaL's coaxial redundancy with theta6 is a near one:
    it freed thetaL, theta6 ran to 1.2 rad and the fit was refused (review r223)."""
    robot = ck.load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(0)
    joints = rng.uniform(chain.lower, chain.upper, (40, chain.n_joints))
    data = ck.simulate_measurements(robot, joints, chain.table.nominal(),
                                    sigma_position_m=SIGMA_POSITION_M,
                                    sigma_rotation_rad=SIGMA_ROTATION_RAD, rng=rng)
    nominal = dict(zip((p.name for p in chain.table), chain.table.nominal()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        reference = ck.identify(robot, data, IdentifyOptions(model="thesis"), base_known=True)
        moved = ck.identify(robot, data, IdentifyOptions(model="thesis", start=(
            ("alphaL", 2e-3), ("alpha6", nominal["alpha6"] + 3e-3))), base_known=True)
    assert moved.result.free == reference.result.free and len(moved.result.free) == 26
    np.testing.assert_allclose(moved.values, reference.values, rtol=0, atol=1e-9)
