"""MeasurementSet.from_arrays: a script's arrays give the set the same data read from a file
give (review r223 api L4: nine positional fields had been needed; M1: a set built in memory
had standard errors 8 % apart from the file's, its stated sigmas taken a-posteriori)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.errors import InvalidOption
from calibkit.identification.identify import IdentifyOptions

MARKERS_M = ((0.1, 0.0, 0.05), (-0.05, 0.09, 0.05), (-0.05, -0.09, 0.08))


def _fit(robot, data):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        return ck.identify(robot, data, IdentifyOptions(model="complete"), base_known=True)


@pytest.mark.parametrize("kind", [ck.MeasurementKind.POSE, ck.MeasurementKind.POSITION])
def test_arrays_fit_as_the_file_of_the_same_numbers(tmp_path, kind):
    robot = ck.load_robot("ur5")
    chain = robot.chain
    rng = np.random.default_rng(7)
    lower, upper = chain.joints.sampling_bounds()
    joints = rng.uniform(0.8 * lower, 0.8 * upper, (40, chain.n_joints))
    values = chain.table.nominal() + rng.normal(0.0, 5e-4, len(chain.table))
    markers = {"markers_m": MARKERS_M} if kind is ck.MeasurementKind.POSITION else {}
    simulated = ck.simulate_measurements(robot, joints, values, kind=kind,
                                         sigma_position_m=2e-5, sigma_rotation_rad=1e-4,
                                         rng=rng, **markers)
    path = tmp_path / "meas.csv"
    ck.write_measurements(path, simulated, robot)
    from_file = ck.read_measurements(path, robot)
    pose = kind is ck.MeasurementKind.POSE
    arrays = ck.MeasurementSet.from_arrays(
        from_file.joints, from_file.positions[:, 0] if pose else from_file.positions,
        from_file.rotations if pose else None, sigma_position_m=2e-5,
        sigma_rotation_rad=1e-4 if pose else None)
    assert arrays.kind is kind and arrays.sigmas_stated
    by_file, by_arrays = _fit(robot, from_file), _fit(robot, arrays)
    np.testing.assert_allclose(by_arrays.values, by_file.values, rtol=0, atol=1e-12)
    np.testing.assert_allclose(by_arrays.result.variance_factor,
                               by_file.result.variance_factor, rtol=1e-12)
    finite = np.isfinite(by_file.std_error)
    np.testing.assert_allclose(by_arrays.std_error[finite], by_file.std_error[finite],
                               rtol=1e-9)


def test_arrays_of_the_wrong_shape_are_refused():
    joints = np.zeros((5, 6))
    with pytest.raises(InvalidOption, match="positions"):
        ck.MeasurementSet.from_arrays(joints, np.zeros((4, 3)))
    with pytest.raises(InvalidOption, match="positions"):
        ck.MeasurementSet.from_arrays(joints, np.zeros((5, 2, 3)), np.tile(np.eye(3), (5, 1, 1)))
    with pytest.raises(InvalidOption, match="sigma_position_m"):
        ck.MeasurementSet.from_arrays(joints, np.zeros((5, 3)), sigma_position_m=np.ones(2))
    with pytest.raises(InvalidOption, match="joints"):
        ck.MeasurementSet.from_arrays(np.zeros(6), np.zeros((5, 3)))
