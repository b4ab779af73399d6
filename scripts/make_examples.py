"""Make the example data of ``examples/`` with the simulator (seeded: re-running it writes the
same files).

examples/irb6600/ (a laser tracker on an IRB 6600, thesis chapter 6):
  measurements.csv  300 full poses of the probe frame, in the tracker frame, with per-row
                    sigmas (the noise they were drawn with)
  guides.csv        the four Table 6.2 reference guides Pr1..Pr4, measured in the same frame
  targets.csv       12 desired poses in the robot frame, with the arm configuration `branch`
  true_parameters.csv  the robot the measurements were drawn from (a parameters.csv)
  truth.json        the tracker frame, the noise, the seed: what the examples should recover
examples/ur5/ (three reflectors on a UR5 tool plate, seen by a tracker or camera system):
  measurements.csv  200 poses: positions x1..z3 of the three markers (tracker frame), sigmas
  true_parameters.csv, truth.json  as above (with the true marker offsets)

Usage: python scripts/make_examples.py [--out examples]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.identification.problem import ParameterSpace
from calibkit.io.columns import pose_cells
from calibkit.io.csv_table import format_csv, format_number
from calibkit.io.measurements_csv import format_measurements
from calibkit.io.parameters_csv import format_parameters
from calibkit.kinematics.configuration import branch_of, branch_quantities
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.parametric import ParametricModel
from calibkit.registration import TABLE_6_2_GUIDES_MM
from calibkit.robots.registry import Robot, load_robot
from calibkit.selection.candidates import SensorConstraint, joint_bounds, sample_candidates
from calibkit.selection.workcell import WorkcellConstraint, workcell_predicate
from calibkit.simulation.deviations import TABLE_5_1_RMS_MM_MRAD, random_deviations
from calibkit.simulation.measurements import simulate_measurements
from calibkit.simulation.monte_carlo import seeded_stream
from calibkit.units import MRAD_PER_RAD, mm_to_m
from calibkit.workflows.prepare import transformed

SEED = 2010
IRB_NOISE = (mm_to_m(0.015), 0.17 / MRAD_PER_RAD)  # Leica T-Mac, the thesis's set-up (m, rad)
GUIDE_NOISE_M = mm_to_m(0.005)
UR5_NOISE_M = mm_to_m(0.05)
UR5_MARKERS_MM = ((60.0, 0.0, 30.0), (-30.0, 52.0, 30.0), (-30.0, -52.0, 30.0))
JOINT_DECIMALS = 8  # joint values as a controller reports them (rad)

# Streams of SEED: (robot, step) -> what each random step draws.
ROBOTS = ("irb6600", "ur5")
DEVIATIONS, CANDIDATES, NOISE, GUIDES, TARGETS = range(5)


def frame(rotation_rpy_deg: tuple[float, float, float], translation_mm) -> pin.SE3:
    return pin.SE3(pin.rpy.rpyToMatrix(*np.deg2rad(rotation_rpy_deg)),
                   np.array(translation_mm) / 1000.0)


# Where the measuring system stands (robot_T_tracker), unknown to the user of the examples.
IRB_ROBOT_T_TRACKER = frame((0.15, -0.1, 176.0), (3512.4, -38.7, 1187.9))
UR5_ROBOT_T_TRACKER = frame((0.4, 0.3, -152.0), (1480.0, 820.0, 410.0))


def true_robot(robot: Robot, stream: int, space: ParameterSpace) -> np.ndarray:
    rng = seeded_stream(SEED, ROBOTS.index(robot.name), stream)
    return space.table.nominal() + random_deviations(space, TABLE_5_1_RMS_MM_MRAD, rng)


def candidates(robot: Robot, count: int, sensor_mm, incline_deg: float, floor_mm: float,
               joint1_deg=None) -> np.ndarray:
    sensor = SensorConstraint(np.array(sensor_mm) / 1000.0, np.deg2rad(incline_deg))
    lower, upper = joint_bounds(robot.chain, joint1_range_rad=None if joint1_deg is None
                                else np.deg2rad(joint1_deg))
    accept = workcell_predicate(robot, WorkcellConstraint.from_mm(floor_mm, False, None),
                                sensor.location_m)
    seed = int(seeded_stream(SEED, ROBOTS.index(robot.name), CANDIDATES).integers(2**31))
    joints = sample_candidates(ParametricModel(robot.chain), count, sensor, lower, upper, seed,
                               accept=accept)
    return np.round(joints, JOINT_DECIMALS)


def in_tracker_frame(data: MeasurementSet, robot_T_tracker: pin.SE3) -> MeasurementSet:
    return transformed(data, robot_T_tracker.inverse())  # into the tracker's frame


def frame_document(robot_T_tracker: pin.SE3) -> dict:
    return {"rotation": robot_T_tracker.rotation.tolist(),
            "translation_mm": (robot_T_tracker.translation * 1000.0).tolist(),
            "rpy_deg": np.rad2deg(pin.rpy.matrixToRpy(robot_T_tracker.rotation)).tolist()}


def write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    print(f"wrote {path} ({len(text.encode()) / 1000:.1f} kB)")


def irb6600(out: Path) -> None:
    robot = load_robot("irb6600")
    space = ParameterSpace.build(robot.chain)
    true = true_robot(robot, DEVIATIONS, space)
    sensor_mm = (3500.0, 0.0, 1200.0)
    joints = candidates(robot, 300, sensor_mm, 45.0, 300.0, (-60.0, 60.0))
    noise = seeded_stream(SEED, ROBOTS.index(robot.name), NOISE)
    measured = simulate_measurements(space, true, joints, MeasurementKind.POSE, *IRB_NOISE,
                                     noise, source="examples/irb6600/measurements.csv")
    tracker = in_tracker_frame(measured, IRB_ROBOT_T_TRACKER)
    write(out / "measurements.csv", format_measurements(tracker, robot.chain))

    tracker_T_robot = IRB_ROBOT_T_TRACKER.inverse()
    guide_noise = seeded_stream(SEED, ROBOTS.index(robot.name), GUIDES)
    rows = []
    for name, nominal_mm in TABLE_6_2_GUIDES_MM.items():
        point = tracker_T_robot.act(np.array(nominal_mm) / 1000.0)
        point = point + guide_noise.normal(0.0, GUIDE_NOISE_M, 3)
        rows.append([name, *(format_number(v) for v in point * 1000.0)])
    write(out / "guides.csv", format_csv(["point", "x", "y", "z"], rows))

    target_rng = seeded_stream(SEED, ROBOTS.index(robot.name), TARGETS)
    lower, upper = joint_bounds(robot.chain)
    model = ParametricModel(robot.chain)
    target_rows = []
    while len(target_rows) < 12:
        q = target_rng.uniform(0.6 * lower, 0.6 * upper)
        position, rotation = (a[0] for a in model.fk_batch(q[None]))
        shoulder_m, elbow_sine, wrist_sine = branch_quantities(robot.closed_form_ik, q)
        if position[2] < 0.5 or abs(shoulder_m) < 0.3 or abs(elbow_sine) < 0.2 \
                or abs(wrist_sine) < 0.2:  # above the base plate, away from singularities
            continue
        cells = pose_cells(pin.SE3(rotation, position))
        target_rows.append([format_number(v) for v in cells]
                           + [str(branch_of(robot.closed_form_ik, q))])
    write(out / "targets.csv", format_csv(["x", "y", "z", "gx", "gy", "gz", "branch"],
                                          target_rows))
    write(out / "true_parameters.csv", format_parameters(robot.chain.table, true))
    write(out / "truth.json", json.dumps({
        "seed": SEED, "robot": "irb6600", "poses": len(joints),
        "sensor_mm": sensor_mm, "max_incline_deg": 45.0, "joint1_range_deg": [-60, 60],
        "floor_mm": 300.0,
        "noise": {"sigma_position_mm": IRB_NOISE[0] * 1e3,
                  "sigma_orientation_mrad": IRB_NOISE[1] * 1e3,
                  "guides_sigma_mm": GUIDE_NOISE_M * 1e3},
        "deviations": "random, normal, RMS 1.49 mm / 2.38 mrad (Table 5.1's) on the thesis "
                      "model's 26 parameters: true_parameters.csv",
        "robot_T_tracker": frame_document(IRB_ROBOT_T_TRACKER),
    }, indent=2) + "\n")


def ur5(out: Path) -> None:
    robot = load_robot("ur5")
    space = ParameterSpace.build(robot.chain, (1, 2, 3))
    true = true_robot(robot, DEVIATIONS, ParameterSpace.build(robot.chain))
    values = np.concatenate([true, np.ravel(UR5_MARKERS_MM) / 1000.0])
    sensor_mm = (1200.0, 0.0, 500.0)
    joints = candidates(robot, 200, sensor_mm, 50.0, 50.0)
    noise = seeded_stream(SEED, ROBOTS.index(robot.name), NOISE)
    measured = simulate_measurements(space, values, joints, MeasurementKind.POSITION,
                                     UR5_NOISE_M, 1.0, noise,
                                     source="examples/ur5/measurements.csv")
    tracker = in_tracker_frame(measured, UR5_ROBOT_T_TRACKER)
    write(out / "measurements.csv", format_measurements(tracker, robot.chain))
    write(out / "true_parameters.csv", format_parameters(space.table, values))
    write(out / "truth.json", json.dumps({
        "seed": SEED, "robot": "ur5", "poses": len(joints), "sensor_mm": sensor_mm,
        "max_incline_deg": 50.0, "floor_mm": 50.0,
        "noise": {"sigma_position_mm": UR5_NOISE_M * 1e3},
        "markers_mm": UR5_MARKERS_MM,
        "deviations": "random, normal, RMS 1.49 mm / 2.38 mrad on the thesis model's 26 "
                      "parameters: true_parameters.csv",
        "robot_T_tracker": frame_document(UR5_ROBOT_T_TRACKER),
    }, indent=2) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default="examples")
    args = parser.parse_args()
    irb6600(Path(args.out) / "irb6600")
    ur5(Path(args.out) / "ur5")


if __name__ == "__main__":
    main()
