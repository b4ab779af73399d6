"""Any serial URDF arm: UR10 and Panda with joint-placement errors applied to the URDF model
itself (not to calibkit's MDH form), an unknown base, three markers and noise."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.identification.accuracy import rms_per_marker, rms_report
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import CalibrationProblem
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.urdf_chain import UrdfChain
from calibkit.robots import example_robot_data
from calibkit.robots.registry import load_robot
from calibkit.workflows.calibrate import calibrate

SIGMA_M = 0.1e-3
MARKERS_IN_TIP = np.array([[0.06, 0.0, 0.03], [-0.04, 0.05, 0.02], [0.0, -0.07, 0.05]])


def actual_measurements(name: str, rng, count: int) -> tuple[MeasurementSet, MeasurementSet]:
    """Marker positions of a perturbed copy of the URDF's own Pinocchio model."""
    path, base, tip = example_robot_data.urdf(name)
    chain = UrdfChain(path, base, tip)
    model = pin.Model(chain.model)
    for j in range(1, model.njoints):
        twist = np.concatenate([rng.normal(0, 1e-3, 3), rng.normal(0, 2e-3, 3)])
        model.jointPlacements[j] = model.jointPlacements[j] * pin.exp6(twist)
    data = model.createData()
    world_T_base = pin.SE3(pin.exp3(np.array([0.1, -0.2, 1.2])), np.array([1.5, -0.4, 0.3]))
    lower = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    joints = rng.uniform(lower, upper, (2 * count, chain.n_joints))
    positions = np.empty((len(joints), 3, 3))
    for i, q in enumerate(joints):
        pin.framesForwardKinematics(model, data, q)
        base_T_tip = data.oMf[model.getFrameId(base)].actInv(data.oMf[model.getFrameId(tip)])
        placed = world_T_base * base_T_tip
        positions[i] = (MARKERS_IN_TIP @ placed.rotation.T + placed.translation
                        + rng.normal(0, SIGMA_M, (3, 3)))

    def subset(rows):
        n = len(rows)
        return MeasurementSet(f"{name} simulated", joints[rows], MeasurementKind.POSITION,
                              positions[rows], None, np.full((n, 3), SIGMA_M), None, (1, 2, 3),
                              tuple(range(2, n + 2)), sigmas_from_file=True)

    return subset(np.arange(count)), subset(np.arange(count, 2 * count))


@pytest.mark.parametrize("name", ["ur10", "panda"])
def test_position_calibration_reaches_the_noise_floor(name):
    rng = np.random.default_rng(80)
    train, validation = actual_measurements(name, rng, 120)
    robot = load_robot(name)
    run = calibrate(robot, train, None, IdentifyOptions(model="complete"), None)
    expected = 4 * robot.chain.n_joints + 3 * 3  # 4R + 3 per marker
    assert len(run.result.free) == expected and run.result.converged
    problem = CalibrationProblem(run.result.space, validation)
    floor_mm = np.sqrt(3) * SIGMA_M * 1e3
    rms = rms_report(problem, run.result.estimate)["position_mm"]
    assert 0.9 < rms / floor_mm < 1.1
    before = rms_report(problem, run.result.start)["position_mm"]
    assert before > 5 * rms  # the errors were real
    assert set(rms_per_marker(problem, run.result.estimate)) == {"marker1", "marker2", "marker3"}
