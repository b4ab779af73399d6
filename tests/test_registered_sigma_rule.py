"""Right sigmas on data in a registration's frame are not called understated (review r223b
R1): the registration's frame error (four Table 6.2 guides measured by the tracker at its
0.01 mm) moves every pose alike, which the fit's known base cannot absorb and the chi-square
of the sigmas leaves out; 0.2.23's chi-square rule had warned 16 of 60 such fits, their
predicted errors (which carry the registration) 1.15 times off. Past 3 times the warning
names the registration among its causes."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

import calibkit as ck
from calibkit import CalibkitWarning

SIGMA_M = 1e-5  # the tracker's, per axis, stated in the data


def _fit(seed: int):
    robot = ck.load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(seed)
    values = chain.table.nominal().copy()
    moved = [i for i, p in enumerate(chain.table) if not p.name.startswith(("base", "tool"))
             and p.link not in ("0", "1")]
    values[moved] += rng.normal(0.0, 5e-4, len(moved))
    robot_T_tracker = pin.SE3(pin.rpy.rpyToMatrix(0.0026, -0.0017, np.radians(176)),
                              np.array([3.5124, -0.0387, 1.1879]))
    joints = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (40, chain.n_joints))
    poses = [robot_T_tracker.actInv(pose)
             for pose in ck.forward_kinematics(robot, joints, values)]
    positions = np.array([p.translation for p in poses]) + rng.normal(0, SIGMA_M, (40, 3))
    rotations = np.array([pin.exp3(rng.normal(0, 1e-4, 3)) @ p.rotation for p in poses])
    data = ck.MeasurementSet.from_arrays(joints, positions, rotations,
                                         sigma_position_m=SIGMA_M, sigma_rotation_rad=1e-4)
    nominal = {k: np.array(v) * 1e-3 for k, v in ck.registration.TABLE_6_2_GUIDES_MM.items()}
    measured = {k: robot_T_tracker.actInv(v) + rng.normal(0, SIGMA_M, 3)
                for k, v in nominal.items()}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        return ck.identify(robot, data, registration=ck.register(measured, nominal))


def test_right_sigmas_in_a_registrations_frame_are_not_called_understated():
    fits = [_fit(seed) for seed in range(12)]
    rejected = [f for f in fits if f.result.model_error.sigmas_rejected
                and f.result.model_error.ratio <= 3]
    assert len(rejected) >= 2  # the chi-square rule alone would have spoken
    for fit in rejected:
        assert not [w for w in fit.warnings if "stated sigmas predict" in w], fit.warnings
