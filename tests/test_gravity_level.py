"""Gravity stated in the measurement frame (a levelled tracker's: ComplianceSetup's
``gravity_direction_measurement``, ``--gravity level``), turned into the robot's base frame by
the registration or, with the base identified, where the fit places the measurement frame.

The truth is built outside calibkit's torque model: an IRB 6600 at 175 kg, every chain
parameter 1 mm / 1 mrad off (joint 1 tilted on its base link too), its base tilted 11.7 mrad
under a levelled tracker (z vertical) 3 m away; its joints deflect under the torques of its own
calibrated URDF read by Pinocchio (tests.helpers.calibrated_urdf_torques) under that gravity,
q_eff = q + c tau(q_eff) by scipy's root finder; noise-free poses in the tracker frame."""

from __future__ import annotations

import dataclasses
import json
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from scipy.optimize import fsolve

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.cli import main
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.solvers import SolverSettings
from calibkit.robots import irb6600 as irb6600_spec
from calibkit.robots.registry import load_robot
from calibkit.workflows.prepare import transformed
from tests.helpers import calibrated_urdf_torques, columns, read_rows

TRACKER_T_ROBOT = pin.SE3(pin.rpy.rpyToMatrix(0.01, -0.006, 0.8), np.array([2.5, -1.0, 0.4]))
DOWN_BASE = TRACKER_T_ROBOT.rotation.T @ np.array([0.0, 0.0, -1.0])  # the truth's gravity
PAYLOAD = dict(payload_mass_kg=175.0, payload_com_tip_mm=(0.0, 0.0, 200.0))


def truth_of(robot, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """The truth's chain values (every parameter 1 mm / 1 mrad off) and compliances."""
    values = robot.chain.table.nominal() + rng.normal(0.0, 1e-3, len(robot.chain.table))
    return values, 1.0 / np.asarray(irb6600_spec.ASSUMED_STIFFNESS_NM_PER_RAD)


@pytest.fixture(scope="module")
def tilted_robot():
    """(robot, the truth's torque function, 60 training and 100 held-out poses, and the
    truth's poses at joints: a function of commanded joints giving MeasurementSets)."""
    robot = load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(11)
    values, compliances = truth_of(robot, rng)
    truth = ComplianceSetup(175.0, (0.0, 0.0, 0.2), gravity_direction_base=tuple(DOWN_BASE))
    torques = calibrated_urdf_torques(robot, values, truth)

    def poses(joints):
        deflected = np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                                     xtol=1e-12) for q in joints])
        rigid = ck.simulate_measurements(robot, deflected, values, sigma_position_m=1e-5,
                                         sigma_rotation_rad=1e-5)
        return transformed(dataclasses.replace(rigid, joints=np.array(joints)),
                           TRACKER_T_ROBOT)

    training = rng.uniform(0.9 * chain.lower, 0.9 * chain.upper, (60, chain.n_joints))
    held_out = rng.uniform(0.9 * chain.lower, 0.9 * chain.upper, (100, chain.n_joints))
    return robot, torques, poses(training), poses(held_out), poses


def options(gravity: str) -> IdentifyOptions:
    return IdentifyOptions(model="complete", compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(gravity=gravity, **PAYLOAD)))


def held_out_rms_m(fit, held_out, tracker_T_data: pin.SE3 | None = None) -> float:
    """RMS distance (m) of the calibrated robot's held-out positions, moved by
    ``tracker_T_data`` (None: they are in the tracker frame), from the measured ones."""
    tracker_T_data = pin.SE3.Identity() if tracker_T_data is None else tracker_T_data
    predicted = ck.forward_kinematics(fit.robot, held_out.joints, fit.chain_values,
                                      fit.joint_compliance())
    error = np.linalg.norm([tracker_T_data.act(p.translation) for p in predicted]
                           - held_out.positions[:, 0], axis=1)
    return float(np.sqrt(np.mean(error ** 2)))


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_a_levelled_trackers_gravity_follows_the_identified_base(tilted_robot):
    """Base identified: the fit's torques are the truth's to 1e-5 of their size (3e-6) and its
    held-out positions within 0.5 um of the truth (0.010 um); the same fit under the floor
    mount's gravity (0, 0, -1) in the base frame, as before, is 1 % off in torque and
    leaves 44 um."""
    robot, torques, training, held_out, _ = tilted_robot
    q = held_out.joints[:20]
    scale = np.abs(torques(q)).max()
    level = ck.identify(robot, training, options("level"), warn=False)
    assert level.compliance_setup.gravity_direction_measurement == (0.0, 0.0, -1.0)
    assert np.abs(level.result.space.gravity.torques(q) - torques(q)).max() < 1e-5 * scale
    assert held_out_rms_m(level, held_out) < 0.5e-6
    floor = ck.identify(robot, training, options("floor"), warn=False)
    assert np.abs(floor.result.space.gravity.torques(q) - torques(q)).max() > 1e-3 * scale
    assert held_out_rms_m(floor, held_out) > 20e-6


def test_another_payload_at_use_keeps_the_resolved_gravity(tilted_robot):
    """The levelled tracker's fit used with another payload (60 kg at 100 mm): with
    ``payload_mass_kg`` the compliances keep the gravity the fit resolved (the base's 11.7
    mrad tilt), and the truth's poses under that payload are met within 0.5 um; a
    ``ComplianceSetup.from_mm`` of that payload, as api.md had shown it, takes a floor mount
    instead, misses by more than 20 um, and now warns (review r222: 1.6 mrad had passed in
    silence under the 1 deg threshold)."""
    robot, _, training, held_out, _ = tilted_robot
    values, compliances = truth_of(robot, np.random.default_rng(11))  # the fixture's
    other = ComplianceSetup(60.0, (0.0, 0.0, 0.1), gravity_direction_base=tuple(DOWN_BASE))
    torques = calibrated_urdf_torques(robot, values, other)
    deflected = np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                                 xtol=1e-12) for q in held_out.joints])
    truth = np.array([TRACKER_T_ROBOT.act(p.translation)
                      for p in ck.forward_kinematics(robot, deflected, values)])
    with pytest.warns(CalibkitWarning):
        level = ck.identify(robot, training, options("level"))

    def rms_m(compliance) -> float:
        # at 60 kg, not the calibration's payload: warned of (review r224 M1)
        with pytest.warns(CalibkitWarning, match="the payload at use, 60 kg at"):
            predicted = ck.forward_kinematics(robot, held_out.joints, level.chain_values,
                                              compliance)
        error = np.linalg.norm([p.translation for p in predicted] - truth, axis=1)
        return float(np.sqrt(np.mean(error ** 2)))

    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        kept = level.joint_compliance(payload_mass_kg=60.0, payload_com_tip_m=(0, 0, 0.1))
    np.testing.assert_allclose(kept.setup.gravity_direction_base,
                               level.compliance_setup.gravity_direction_base, rtol=0, atol=0)
    assert rms_m(kept) < 0.5e-6
    with pytest.warns(CalibkitWarning, match=r"is 0.6\d+ deg from the direction"):
        floor = level.joint_compliance(ComplianceSetup.from_mm(60.0, (0.0, 0.0, 100.0)))
    assert rms_m(floor) > 20e-6
    with pytest.raises(ck.InputError, match="`setup` must be None with `payload_mass_kg`"):
        level.joint_compliance(ComplianceSetup.from_mm(60.0), payload_mass_kg=60.0)


def test_another_payload_on_an_unplaced_set_up_is_refused(tilted_robot):
    """``with_payload`` on the levelled tracker's set-up as stated (gravity in the
    measurement frame, not yet placed) is an InvalidOption: at use it had taken the
    tracker's (0, 0, -1) as the base frame's, 0.67 deg off the truth's, in silence (review
    r222b: 0.216 mm lost); on the calibration's set-up it keeps the placed direction. Data in
    the robot's frame (base known) leave it unplaced, their frame the base's: the
    calibration's ``joint_compliance(payload_mass_kg=)`` takes it there."""
    robot, _, training, _, _ = tilted_robot
    stated = options("level").compliance.setup
    with pytest.raises(ck.InvalidOption) as refused:
        stated.with_payload(60.0, (0.0, 0.0, 0.1))
    assert str(refused.value) == (
        "`gravity_direction_measurement` must be placed in the base frame before "
        "with_payload (at use gravity is the base frame's, and this direction would be "
        "taken as it): take the calibration's set-up, which placed it, "
        "`Calibration.joint_compliance(payload_mass_kg=...)` or "
        "`Calibration.compliance_setup.with_payload(...)`, got a set-up whose gravity is "
        "stated in the measurement frame (0.0, 0.0, -1.0), not yet placed in the base frame")
    fit = ck.identify(robot, training, options("level"), warn=False)
    placed = fit.compliance_setup.with_payload(60.0, (0.0, 0.0, 0.1))
    assert placed.payload_mass_kg == 60.0 and placed.gravity_direction_measurement is None
    # the fit's direction, exactly: the base's 11.7 mrad tilt (with joint 1's, which the
    # identified base takes, within 1 mrad of the base's), not the tracker's (0, 0, -1)
    assert placed.gravity_direction_base == fit.compliance_setup.gravity_direction_base
    assert np.linalg.norm(np.asarray(placed.gravity_direction_base) - DOWN_BASE) < 1e-3
    assert np.linalg.norm(np.asarray(placed.gravity_direction_base) - (0, 0, -1)) > 1e-2
    in_robot_frame = transformed(training, TRACKER_T_ROBOT.inverse())
    known = ck.identify(robot, in_robot_frame, options("level"), base_known=True, warn=False)
    at_use = known.joint_compliance(payload_mass_kg=60.0, payload_com_tip_m=(0, 0, 0.1))
    assert at_use.setup.gravity_direction_base == (0.0, 0.0, -1.0)
    assert at_use.setup.payload_mass_kg == 60.0


def test_the_tilt_check_predicts_what_floor_gravity_leaves(tilted_robot):
    """The floor fit of noise-free data whose truth stands 11.7 mrad tilted under the
    tracker's gravity (joint 1 tilted on its base link too): the tilt projection, at the
    truth's direction in the fitted base frame (the level fit's resolved one) and with the
    truth's c1, predicts the training position RMS the floor fit leaves, 39.05 um, to 2 %
    (39.11; with c1 left at 0, 41.0). Linear in the tilt. The check warns, naming the level
    tracker's option, with c1 at the largest compliance identified on the arm's joints; the
    level fit's gravity, placed by the identified base, is not checked, and says so.
    (Review r222: 0.009 mm on held-out poses, 1.6 times the standard error, unflagged.)"""
    from calibkit.identification.gravity_tilt import TiltProjection  # noqa: PLC0415
    from calibkit.identification.problem import CalibrationProblem  # noqa: PLC0415

    robot, _, training, _, _ = tilted_robot
    with pytest.warns(CalibkitWarning):
        level = ck.identify(robot, training, options("level"))
    assert "placed by the identified base" in level.gravity_tilt_check.not_checked
    assert level.gravity_tilt_check.warning is None
    with pytest.warns(CalibkitWarning) as caught:
        floor = ck.identify(robot, training, options("floor"))
    check = floor.gravity_tilt_check
    assert check.not_checked == "" and check.base_identified and check.assumed == ("c1",)
    estimates = {e.name: e for e in floor.result.compliance.estimates}
    most_loaded = max(estimates.values(), key=lambda e: e.torque_rms)
    assert most_loaded.name == "c2" and check.assumed_from == "c2" and \
        check.assumed_rad_per_nm == estimates["c2"].value
    warned = [str(w.message) for w in caught if "blind to the robot's tilt" in str(w.message)]
    assert len(warned) == 1 and "identify with `gravity` level" in warned[0] and \
        "joint 1's, which the identified base takes" in warned[0]
    truth_c1 = 1.0 / irb6600_spec.ASSUMED_STIFFNESS_NM_PER_RAD[0]
    projection = TiltProjection(CalibrationProblem(floor.result.space, floor.identification_data),
                                floor.result, truth_c1)
    resolved = np.asarray(level.compliance_setup.gravity_direction_base)
    predicted = projection.bias_position_rms_m([resolved])
    left = floor.rms(floor.identification_data)["position_mm"] * 1e-3
    assert left > 20e-6 and abs(predicted / left - 1) < 0.02, (predicted, left)
    # at a fifth of the tilt, a fifth of the bias: the projection is linear in it
    fifth = np.array([0, 0, -1.0]) + (resolved - np.array([0, 0, -1.0])) / 5
    assert projection.bias_position_rms_m([fifth / np.linalg.norm(fifth)]) == \
        pytest.approx(predicted / 5, rel=0.02)


def test_the_tilt_projection_by_blocks_is_the_whole_jacobians(tilted_robot):
    """By blocks of 7 poses the projection's leverages and biases are those of one QR of
    the whole weighted Jacobian, (I - Q Q^T) c (a fit of any size is checked: the check had
    been skipped past 20,000 rows, where it matters most, review r222b); the worst tilt
    direction's bias is at least each axis's, at most sqrt(2) times the larger, and the
    largest of 90 tilt directions' own."""
    from calibkit.identification.gravity_tilt import ASSUMED_TILT_RAD, TiltProjection  # noqa: PLC0415
    from calibkit.identification.identify import position_rms_m  # noqa: PLC0415
    from calibkit.identification.problem import CalibrationProblem  # noqa: PLC0415
    from calibkit.identification.solvers import unit_scale  # noqa: PLC0415

    robot, _, training, _, _ = tilted_robot
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        floor = ck.identify(robot, training, options("floor"))
    problem = CalibrationProblem(floor.result.space, floor.identification_data)
    blocks = TiltProjection(problem, floor.result, 2e-7, block_poses=7)
    whole = TiltProjection(problem, floor.result, 2e-7)
    free = list(floor.result.free)
    jacobian = problem.weighted(floor.result.estimate, jacobian=True,
                                columns=np.asarray(free))[1] * unit_scale(problem, free)
    q = np.linalg.qr(jacobian)[0]
    std = position_rms_m(problem.measurements, np.sqrt(
        floor.result.variance_factor * np.sum(q ** 2, axis=1)))
    assert blocks.std_position_rms_m == pytest.approx(std, rel=1e-9)
    down = np.array([0.0, 0.0, -1.0])
    axes = [pin.exp3(ASSUMED_TILT_RAD * np.array(a)) @ down for a in ((1, 0, 0), (0, 1, 0))]
    for direction in axes:
        change = blocks._change(direction)
        expected = position_rms_m(problem.measurements, change - q @ (q.T @ change))
        assert blocks.bias_position_rms_m([direction]) == pytest.approx(expected, rel=1e-8)
        assert whole.bias_position_rms_m([direction]) == pytest.approx(expected, rel=1e-8)
    single = [blocks.bias_position_rms_m([d]) for d in axes]
    worst = blocks.bias_position_rms_m(axes)
    assert max(single) <= worst * (1 + 1e-12) and worst <= np.sqrt(2) * max(single)
    # the worst of 90 tilt directions about the circle, each a tilt of its own
    sampled = max(blocks.bias_position_rms_m([pin.exp3(ASSUMED_TILT_RAD * np.array(
        [np.cos(a), np.sin(a), 0.0])) @ down]) for a in np.linspace(0, np.pi, 90, False))
    assert worst == pytest.approx(sampled, rel=2e-3)


def test_the_tilt_check_is_not_made_for_a_measured_gravity(tilted_robot):
    """Gravity stated as a direction off the base frame's axes (a measured one, which holds
    the tilt: review r222b had it told to use `gravity` level) is not checked, and says
    why; nor is a robust fit's (summary.json says so rather than null)."""
    robot, _, training, _, _ = tilted_robot
    measured = IdentifyOptions(model="complete", compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(gravity=tuple(DOWN_BASE), **PAYLOAD)))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        fit = ck.identify(robot, training, measured)
        robust = ck.identify(robot, training, dataclasses.replace(
            options("floor"), solver=SolverSettings(loss="soft_l1")))
    assert "off the base frame's axes" in fit.gravity_tilt_check.not_checked
    assert fit.summary()["compliance"]["gravity_tilt_check"] == {
        "not_checked": fit.gravity_tilt_check.not_checked}
    assert "a robust loss" in robust.gravity_tilt_check.not_checked


def test_the_tilt_check_warns_from_half_the_standard_error():
    """The warning's threshold, TILT_BIAS_SHARE of the standard error (the error bars 12 %
    short: a quarter, 3 %, had warned on nearly every heavy arm's fit, review r222b): 0.49
    is silent, 0.51 warns and says 12 %; no standard error at all (a perfect fit) warns of
    any bias; a check not made never warns."""
    from calibkit.identification.gravity_tilt import GravityTiltCheck  # noqa: PLC0415

    def check(bias_m, std_m, **extra):
        return GravityTiltCheck(1e-3, bias_m, std_m, False, (0.0, 0.0, -1.0), **extra)

    assert check(0.49e-6, 1e-6).warning is None
    assert "0.51 times the calibrated positions' standard error" in \
        check(0.51e-6, 1e-6).warning and "(the error bars 12% short)" in \
        check(0.51e-6, 1e-6).warning
    assert check(1e-9, 0.0).warning is not None and check(0.0, 0.0).warning is None
    assert check(1e-6, 0.0, not_checked="a robust loss").warning is None


def test_the_unloaded_compliance_stands_in_from_the_most_loaded_physical_one():
    """Joint 1's compliance (not loaded by a floor's gravity) is taken at the physical
    compliance of the most loaded joint (joint 2's: an IRB 6600's are alike), not at the
    largest among the loaded ones (a wrist's under a heavy payload, six times joint 1's, had
    warned of a level robot, review r222c); one warned of as not physical (TIAGo's PRESS c7
    of 41,268 urad/Nm, review r222b) or within its standard errors of 0 gives way to the next
    most loaded, down to a tenth of the largest torque; none such: None (not checked)."""
    from calibkit.identification.compliance_report import ComplianceEstimate  # noqa: PLC0415
    from calibkit.identification.gravity_tilt import _assumed_compliance  # noqa: PLC0415

    def estimate(name, status, value, torque, warned=(), std=None):
        return ComplianceEstimate(name, name, True, status, value,
                                  0.1 * abs(value) if std is None else std, 0.0, 0.0, torque,
                                  0.0, 0.0, False, tuple(warned))

    class Fit:
        estimates = (estimate("c1", "N", 0.0, 0.0), estimate("c2", "I", 1.6e-6, 1500.0),
                     estimate("c3", "I", 2.4e-6, 700.0), estimate("c5", "I", 9e-6, 300.0))

    assert _assumed_compliance(Fit) == ("c2", 1.6e-6)
    Fit.estimates = (estimate("c2", "I", 0.04, 1500.0, ("not physical",)),
                     estimate("c3", "I", 1e-7, 900.0, std=1e-6),  # within its errors of 0
                     estimate("c4", "I", 3e-6, 600.0), estimate("c6", "I", 5e-6, 100.0))
    assert _assumed_compliance(Fit) == ("c4", 3e-6)
    Fit.estimates = (estimate("c1", "N", 0.0, 0.0), estimate("c7", "I", 0.041, 900.0,
                                                             ("not physical",)),
                     estimate("c8", "I", 1e-6, 50.0))
    assert _assumed_compliance(Fit) is None


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_a_registration_turns_it_into_the_base_frame(tilted_robot):
    """With the tracker registered, gravity in the base frame is robot_R_tracker (0, 0, -1):
    the truth's, to rounding; the calibrated robot's held-out positions, in the tracker frame,
    within 0.5 um of the truth."""
    robot, _, training, held_out, _ = tilted_robot
    fit = ck.identify(robot, training, options("level"), registration=TRACKER_T_ROBOT.inverse(),
                      warn=False)
    np.testing.assert_allclose(fit.compliance_setup.gravity_direction_base, DOWN_BASE,
                               rtol=0, atol=1e-12)
    assert fit.compliance_setup.gravity_placed_by == "registration"
    assert held_out_rms_m(fit, held_out, TRACKER_T_ROBOT) < 0.5e-6


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_data_in_the_robots_frame_state_a_level_base(tilted_robot):
    """With the base known, the data's frame is the base frame: ``level`` is gravity along
    its -z, placed by nothing, and the standard errors do not claim to cover the mount's tilt
    (review r220b)."""
    robot, _, training, _, _ = tilted_robot
    in_robot_frame = transformed(training, TRACKER_T_ROBOT.inverse())
    fit = ck.identify(robot, in_robot_frame, options("level"), base_known=True, warn=False)
    assert fit.compliance_setup.gravity_direction_base == (0.0, 0.0, -1.0)
    assert fit.compliance_setup.gravity_placed_by is None
    assert "Not covered either: the mount's tilt against the gravity stated" in \
        fit.result.compliance.summary()["std_error_covers"]


def write_joints(path: Path, joints: np.ndarray) -> Path:
    path.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(f"{v:.17g}" for v in row) + "\n" for row in joints))
    return path


def test_the_command_line_records_it_and_uses_it_in_the_base_frame(tilted_robot, tmp_path):
    """``identify --gravity level``: parameters.json records the direction as stated and the
    base frame's the fit placed (the API's, to rounding), summary.json both; ``fk`` from the
    files, its gravity the recorded one, puts the held-out poses within 0.5 um of the truth.
    The commands that use compliances, and simulate, take no measurement-frame gravity."""
    robot, _, training, held_out, _ = tilted_robot
    data = tmp_path / "training.csv"
    ck.write_measurements(data, training, robot)
    out = tmp_path / "fit"
    assert main(["identify", "--robot", "irb6600", "--measurements", str(data), "--model",
                 "complete", "--compliance", "all", "--payload", "175,0,0,200", "--gravity",
                 "level", "--no-report", "--out", str(out)]) == 0
    identified_with = json.loads((out / "parameters.json").read_text())["compliance"][
        "identified_with"]
    api = ck.identify(robot, training, options("level"), warn=False)
    assert identified_with["gravity_direction_measurement"] == [0.0, 0.0, -1.0]
    np.testing.assert_allclose(identified_with["gravity_direction_base"],
                               api.compliance_setup.gravity_direction_base, rtol=0,
                               atol=1e-12)
    summary = json.loads((out / "summary.json").read_text())
    settings = summary["settings"]["compliance"]
    assert settings["gravity_direction_measurement"] == [0.0, 0.0, -1.0]
    assert settings["gravity_direction_base"] == identified_with["gravity_direction_base"]
    # what the standard errors leave out: the tilts are under the gravity stated
    assert identified_with["gravity_placed_by"] == settings["gravity_placed_by"] \
        == "identified base"
    assert summary["compliance"]["std_error_covers"].endswith(
        "gravity was stated in the measurement frame and turned into the base frame by the "
        "identified base: the mount's tilt, and with the base identified joint 1's, are under "
        "it)")
    joints = write_joints(tmp_path / "joints.csv", held_out.joints)
    assert main(["fk", "--parameters", str(out / "parameters.csv"), "--joints", str(joints),
                 "--payload", "175,0,0,200", "--out", str(tmp_path / "fk.csv")]) == 0
    _, rows = read_rows(tmp_path / "fk.csv")
    error_mm = np.linalg.norm(columns(rows, ["x", "y", "z"]) - 1e3 * held_out.positions[:, 0],
                              axis=1)
    assert np.sqrt(np.mean(error_mm ** 2)) < 0.5e-3
    for command in (["fk", "--parameters", str(out / "parameters.csv"), "--joints",
                     str(joints)], ["simulate", "--compliance", "all"],
                    ["identifiability", "--compliance", "all"],
                    ["select", "--candidates", str(joints), "--count", "30", "--compliance",
                     "all"]):
        for gravity in ("level", "measurement:0,-1,0"):
            target = tmp_path / "refused"
            assert main([*command, "--gravity", gravity, "--out", str(target)]) == 2
            assert not target.exists()


def test_a_measurement_frames_gravity_is_parsed_and_checked(capsys):
    """``measurement:X,Y,Z`` is a direction in the measurement frame, any length; a zero one,
    or a mount name there, is refused in one line."""
    from calibkit.cli.compliance_options import compliance_setup_of  # noqa: PLC0415

    setup = compliance_setup_of("5", "measurement:0,-2,0", measurement_frame=True)
    assert setup.gravity_direction_measurement == (0.0, -1.0, 0.0)
    assert setup.gravity_direction_base == (0.0, -1.0, 0.0)  # until a calibration places it
    assert compliance_setup_of("5", "floor", measurement_frame=True)\
        .gravity_direction_measurement is None
    for text in ("measurement:0,0,0", "measurement:floor", "measurement:1,2"):
        with pytest.raises(ck.InvalidOption, match="`gravity` must be"):
            compliance_setup_of("5", text, measurement_frame=True)


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_the_api_takes_it_only_where_a_frame_is_placed(tilted_robot):
    """At use (a calibration's joint_compliance, JointCompliance.of), in a simulation and for
    candidate poses a measurement-frame gravity is an InvalidOption (it had been taken as the
    base frame's, 90 deg off for a y-up frame: review r220); the calibration's own set-up at
    use is its base-frame gravity."""
    robot, _, training, _, _ = tilted_robot
    fit = ck.identify(robot, training, options("level"), warn=False)
    level = ComplianceSetup.from_mm(gravity="level", **PAYLOAD)
    assert fit.joint_compliance().setup == fit.compliance_setup.at_use()
    assert fit.joint_compliance().setup.gravity_direction_measurement is None
    for call in (lambda: fit.joint_compliance(level),
                 lambda: ck.JointCompliance.of(robot, np.zeros(6), level),
                 lambda: ck.SimulationSettings(compliance="all", gravity="level"),
                 lambda: ck.select_poses(robot, training.joints, 10,
                                         compliance=options("level").compliance)):
        with pytest.raises(ck.InvalidOption, match="(gravity|has gravity) in the robot's "
                                                   "base frame .*: a gravity in the "
                                                   "measurement frame, level, is for "
                                                   "identifying compliances from measured "
                                                   "data"):
            call()


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_a_frame_whose_y_is_up_takes_its_own_direction(tilted_robot):
    """The same poses in a frame whose y is up (the tracker's frame turned -90 deg about x):
    ``measurement:0,-1,0`` resolves to the same base-frame gravity as ``level`` in the
    tracker's frame (to 1e-9) and fits as well; stated ``level``, gravity comes out
    horizontal in the base frame and the fit's model-error warning says to check it."""
    robot, _, training, held_out, _ = tilted_robot
    y_up = pin.SE3(pin.rpy.rpyToMatrix(-np.pi / 2, 0.0, 0.0), np.zeros(3))
    turned = transformed(training, y_up)
    level = ck.identify(robot, training, options("level"), warn=False)
    own = ck.identify(robot, turned, IdentifyOptions(model="complete", compliance=(
        ComplianceOptions("all", ComplianceSetup.from_mm(
            gravity=(0, -1, 0), gravity_frame="measurement", **PAYLOAD)))), warn=False)
    np.testing.assert_allclose(own.compliance_setup.gravity_direction_base,
                               level.compliance_setup.gravity_direction_base, atol=1e-9)
    assert not any("the gravity stated in the measurement frame" in hint
                   for hint in own.result.model_error.hints)
    wrong = ck.identify(robot, turned, options("level"), warn=False)
    assert abs(wrong.compliance_setup.gravity_direction_base[2]) < 0.1  # horizontal
    assert any("the gravity stated in the measurement frame (0, 0, -1) is" in w and
               "deg from the base frame's -z where the fit placed that frame" in w
               for w in wrong.warnings)


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_correct_puts_the_true_robot_on_its_targets(tilted_robot):
    """The level calibration's compensated joints (ck.correct with its compliances, targets
    in the tracker frame) bring the truth, deflecting under its own torques, within 0.5 um
    of 20 held-out targets; the floor's calibration misses them by more than 20 um."""
    robot, _, training, held_out, truth_at = tilted_robot
    count = 20
    targets = [pin.SE3(rotation, position) for rotation, position in
               zip(held_out.rotations[:count], held_out.positions[:count, 0])]
    for gravity, within in (("level", True), ("floor", False)):
        fit = ck.identify(robot, training, options(gravity), warn=False)
        corrections = ck.correct(robot, fit.chain_values, targets,
                                 seeds=held_out.joints[:count],
                                 compliance=fit.joint_compliance())
        reached = truth_at(np.array([c.q for c in corrections]))
        miss = np.linalg.norm(reached.positions[:, 0] - held_out.positions[:count, 0], axis=1)
        assert (miss.max() < 0.5e-6) if within else (np.sqrt(np.mean(miss ** 2)) > 20e-6), \
            (gravity, miss.max())


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_identify_places_a_gravity_given_unplaced(tilted_robot):
    """The identification itself turns a measurement-frame gravity that no ``prepare``
    placed into the base frame at its start: given the unplaced torques, it ends where it
    ends with the prepared ones."""
    from calibkit.identification.compliance import gravity_model  # noqa: PLC0415
    from calibkit.identification.identify import identify  # noqa: PLC0415
    from calibkit.workflows.prepare import prepare  # noqa: PLC0415

    robot, _, training, _, _ = tilted_robot
    level = dataclasses.replace(options("level"), identify_base=True)
    unplaced = gravity_model(robot, level.compliance, warn=False)
    prepared = prepare(robot, training, None, (), unplaced)
    assert unplaced.setup.gravity_placed_by is None
    assert prepared.gravity.setup.gravity_placed_by == "identified base"
    fits = [identify(prepared.chain, prepared.measurements, level, initial=prepared.start,
                     gravity=gravity) for gravity in (unplaced, prepared.gravity)]
    assert fits[0].free == fits[1].free
    np.testing.assert_allclose(fits[0].estimate, fits[1].estimate, rtol=0, atol=1e-12)
    assert fits[0].space.gravity.setup == fits[1].space.gravity.setup


def test_the_tilt_check_weighs_rows_as_the_fit_with_variance_components(tilted_robot):
    """Pose data without sigmas (0.03 mm / 0.1 mrad noise, neither the defaults' ratio): the
    fit estimates a variance factor per kind of row (Helmert), and the tilt check's
    projection and standard errors are those of the same data stating the sigmas the fit
    took (a second formulation, a-priori: the same weights, variance factor 1), to 1 %
    (the components' tolerance; on the data's own sigmas the check's standard error had
    been 1.42 times this one)."""
    robot, _, training, _, _ = tilted_robot
    rng = np.random.default_rng(24)
    n = len(training.joints)
    noisy = dataclasses.replace(
        training, positions=training.positions + rng.normal(0.0, 3e-5, (n, 1, 3)),
        rotations=np.array([r @ pin.exp3(rng.normal(0.0, 1e-4, 3)) for r in training.rotations]),
        sigmas_from_file=False, sigmas_stated=False, position_sigmas_from_file=False,
        rotation_sigmas_from_file=False,
        sigma_position=np.full_like(training.sigma_position, 5e-5),
        sigma_rotation=np.full_like(training.sigma_rotation, 2.5e-4))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        estimated = ck.identify(robot, noisy, options("floor"))
        components = estimated.result.variance_components
        assert components is not None and components.estimated == ("position", "orientation")
        stated = dataclasses.replace(estimated.result.fitted_data(estimated.identification_data),
                                     sigmas_from_file=True, sigmas_stated=True,
                                     position_sigmas_from_file=True,
                                     rotation_sigmas_from_file=True)
        a_priori = ck.identify(robot, stated, options("floor"))
    assert a_priori.result.variance_components is None
    first, second = estimated.gravity_tilt_check, a_priori.gravity_tilt_check
    assert first.not_checked == "" and second.not_checked == ""
    assert first.std_position_rms_m == pytest.approx(second.std_position_rms_m, rel=1e-2)
    assert first.bias_position_rms_m == pytest.approx(second.bias_position_rms_m, rel=1e-2)



def test_the_torque_refit_ends_at_the_minimum_under_a_tilted_gravity():
    """The example's IRB 6600 (examples/irb6600: every sigma stated, the tracker frame
    registered on its guides) with its compliances under a levelled tracker's gravity: joint
    1's torque is all the base's 3 mrad tilt, which the fitted link 1 moves by a large share,
    so the fit's Jacobian column of c1 is stale once the torques are recomputed at the fitted
    geometry. The fit returned is the minimum of its own torques all the same: a fresh
    Levenberg-Marquardt solve from it (a second minimisation) moves no parameter by 1 % of
    its standard error (one step of the stale columns had stopped 0.6-0.95 standard errors
    short, c1's standard error 1.4 times too large: review r224c)."""
    from calibkit.identification.problem import CalibrationProblem  # noqa: PLC0415
    from calibkit.identification.solvers import solve  # noqa: PLC0415

    robot = load_robot("irb6600")
    example = Path(__file__).resolve().parents[1] / "examples" / "irb6600"
    registration = ck.register(ck.read_points(example / "guides.csv"), {
        name: np.asarray(p) * 1e-3 for name, p in ck.registration.TABLE_6_2_GUIDES_MM.items()})
    data = ck.read_measurements(example / "measurements.csv", robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        fit = ck.identify(robot, data, options("level"), registration=registration)
    result = fit.result
    assert "c1" in [e.name for e in result.compliance.estimates if e.status == "I"]
    problem = CalibrationProblem(result.space, fit.identification_data)
    free = list(result.free)
    again = solve(problem, result.estimate, free, IdentifyOptions().solver)
    moved = np.abs(again.values[free] - result.estimate[free]) / fit.std_error[free]
    assert moved.max() < 1e-2, moved.max()


@pytest.mark.filterwarnings("ignore::calibkit.CalibkitWarning")
def test_a_level_robots_joint_1_under_a_levelled_tracker_stays_n():
    """Review r226c M1: a robot level under a levelled tracker (the tracker turned about its
    vertical only), measured with noise: the model's structure judges c1 under the start's
    base, a guess some 0.1-2 mrad off level, which loads joint 1; at the fitted base (level
    within the noise) its torque is under 1e-4 of joint 2's (checked here on the truth's
    torques: exactly 0), so c1 is N and 0 and the fit is made without it (it had come out
    at -212,601 +- 91,602 urad/Nm on an IRB 120); c2..c5 within 4 standard errors of the
    truth."""
    robot = load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(21)
    values, compliances = truth_of(robot, rng)
    level_axis = [chain.table.index(n) for n in ("base_rx", "base_ry", "alpha1")]
    values[level_axis] = chain.table.nominal()[level_axis]  # joint 1's axis vertical
    tracker_T_robot = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, 0.8), np.array([2.5, -1.0, 0.4]))
    truth = ComplianceSetup(175.0, (0.0, 0.0, 0.2))
    torques = calibrated_urdf_torques(robot, values, truth)
    joints = rng.uniform(0.9 * chain.lower, 0.9 * chain.upper, (60, chain.n_joints))
    assert np.abs(torques(joints)[:, 0]).max() < 1e-9  # joint 1 carries nothing
    deflected = np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                                 xtol=1e-12) for q in joints])
    rigid = ck.simulate_measurements(robot, deflected, values, sigma_position_m=2e-5,
                                     sigma_rotation_rad=1e-4, rng=np.random.default_rng(3))
    data = transformed(dataclasses.replace(rigid, joints=joints), tracker_T_robot)
    fit = ck.identify(robot, data, options("level"), warn=False)
    result = fit.result
    status = dict(zip(result.space.table.names, result.status()))
    assert status["c1"] == "N" and fit.compliances[0] == 0.0
    std = result.std_error[result.space.compliance_indices]
    assert np.all(np.abs(fit.compliances[1:5] - compliances[1:5]) < 4 * std[1:5])
