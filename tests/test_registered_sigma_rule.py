"""Right sigmas on data in a registration's frame are not called understated (review r223b
R1): the registration's frame error (four Table 6.2 guides measured by the tracker at its
0.01 mm) moves every pose alike, which the fit's known base cannot absorb and the chi-square
of the sigmas leaves out; 0.2.23's chi-square rule had warned 16 of 60 such fits, their
predicted errors (which carry the registration) 1.15 times off. The fit with the frame
freed tells them apart: where it leaves the residuals the sigmas reject, the warning says
it is not the registration's; a model error (a twice-per-turn error of joint 2) in a
registration's frame is still warned of (review r223c: an unfitted gravity deflection at
1.8-2.4 times had been silent)."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin

import calibkit as ck
from calibkit import CalibkitWarning

SIGMA_M = 1e-5  # the tracker's, per axis, stated in the data


def _fit(seed: int, cyclic_m: float = 0.0):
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
    # an error no geometric model has and no frame moves alike: twice per turn of joint 2
    poses = [robot_T_tracker.actInv(pin.SE3(pose.rotation, pose.translation + np.array(
        [0.0, 0.0, cyclic_m * np.sin(2 * q[1])])))
             for q, pose in zip(joints, ck.forward_kinematics(robot, joints, values))]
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


def test_a_model_error_in_a_registrations_frame_is_warned_of():
    """A 0.2 mm twice-per-turn error of joint 2: every fit warned, one of them below the
    3 times rule the registered data had kept (review r223c)."""
    fits = [_fit(seed, cyclic_m=2e-4) for seed in range(4)]
    assert min(f.result.model_error.ratio for f in fits) < 3
    for fit in fits:
        assert fit.result.model_error.sigmas_rejected
        named = [w for w in fit.warnings if "stated sigmas predict" in w]
        assert len(named) == 1 and "not the registration's frame error" in named[0], \
            fit.warnings
