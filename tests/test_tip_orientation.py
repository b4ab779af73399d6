"""The calibrated tip frame's orientation from position data: the standard error that
calibkit.identification.tip_orientation propagates from the parameters' covariance against
the spread of the calibrated orientation over repeated noise draws (a Monte Carlo, an
independent number), and the warning it gives where that is loose (an IRB 6600 calibrated on
x, y, z data was 45 mrad off in orientation, from 7 mrad before, with no word)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.identification.tip_orientation import WARN_RAD, tip_orientation_std_rad
from tests.helpers import emitting

SIGMA_M = 2e-5
DRAWS = 40


@pytest.fixture(scope="module")
def ur5_point_fits():
    """A UR5 measured at one point 40 mm out of tool0 (x, y, z data): the true robot
    (random deviations), 40 poses, DRAWS noise draws, the complete model fitted to each."""
    ur5 = ck.load_robot("ur5")
    table = ur5.chain.table
    rng = np.random.default_rng(21)
    truth = table.nominal() + rng.normal(0.0, 1e-3, len(table))
    joints = rng.uniform(-2.5, 2.5, (40, 6))
    fits = []
    for _ in range(DRAWS):
        data = ck.simulate_measurements(ur5, joints, truth, kind=ck.MeasurementKind.POSITION,
                                        markers_m=[(0.002, -0.001, 0.040)],
                                        sigma_position_m=SIGMA_M, rng=rng)
        fits.append(ck.identify(ur5, data, ck.IdentifyOptions(model="complete"),
                                base_known=True, warn=False))
    return ur5, truth, joints, fits


def test_the_propagated_standard_error_is_the_spread_over_noise_draws(ur5_point_fits):
    """Per pose, the RMS over the draws of the calibrated orientation's deviation from the
    draws' mean is the propagated standard error (within 20 %: 40 draws of a 3-axis error
    estimate it to about 6 %)."""
    ur5, _, joints, fits = ur5_point_fits
    check = joints[::8]
    rotations = np.array([[pose.rotation for pose in ck.forward_kinematics(
        ur5, check, fit.chain_values)] for fit in fits])  # (draws, poses, 3, 3)
    spread = []
    for k in range(len(check)):
        mean = pin.exp3(np.mean([pin.log3(rotations[0, k].T @ r) for r in rotations[:, k]],
                                axis=0))
        deviations = [pin.log3((rotations[0, k] @ mean).T @ r) for r in rotations[:, k]]
        spread.append(np.sqrt(np.mean(np.sum(np.square(deviations), axis=1))))
    fit = fits[0]
    predicted = tip_orientation_std_rad(
        fit.run.prepared.chain, fit.result.space.chain_values(fit.result.estimate),
        np.asarray(fit.result.free), fit.result.covariance, check)
    assert predicted.min() > WARN_RAD  # a case the warning is for
    np.testing.assert_allclose(predicted, spread, rtol=0.2)


THREE_MARKERS_M = [(0.1, 0.0, 0.05), (-0.05, 0.087, 0.05), (-0.05, -0.087, 0.05)]


def test_position_data_that_leave_the_orientation_loose_are_warned_of(ur5_point_fits):
    ur5, _, joints, fits = ur5_point_fits
    calibration = emitting(ck.identify, ur5, fits[0].measurements,
                           ck.IdentifyOptions(model="complete"), base_known=True)
    assert any(w.startswith("position data do not fix the orientation of the calibrated tip "
                            "frame 'tool0'") and "the identified parameters leave it" in w
               for w in calibration.warnings)
    # three markers spread 0.1 m on the tool fix the wrist's axes, and not the last joint's
    # zero, which their fitted offsets absorb, nor the tool's rotation: named, the identified
    # parameters' share is not (below 1 mrad)
    spread = ck.simulate_measurements(ur5, joints, ur5_point_fits[1],
                                      kind=ck.MeasurementKind.POSITION,
                                      markers_m=THREE_MARKERS_M, sigma_position_m=SIGMA_M,
                                      rng=np.random.default_rng(5))
    fixed = emitting(ck.identify, ur5, spread, ck.IdentifyOptions(model="complete"),
                     base_known=True)
    warned = [w for w in fixed.warnings if "orientation" in w]
    assert len(warned) == 1 and ": theta6 (1), the tool frame's own rotation (alphaL, thetaL, " \
        "tool_rx, tool_ry, tool_rz: 1);" in warned[0]
    assert "the identified parameters leave it" not in warned[0]


@pytest.mark.parametrize(("markers", "name", "deviation", "turns", "model", "fixed"), [
    (THREE_MARKERS_M, "theta6", 2e-3, True, "complete", ()),  # absorbed by the offsets
    (THREE_MARKERS_M, "tool_rz", 2e-3, True, "complete", ()),  # not seen at all
    (THREE_MARKERS_M, "d6", 1e-3, False, "complete", ()),  # absorbed, turning nothing
    ([(0.0, 0.0, 0.04)], "a6", 1e-3, True, "complete", ()),  # a point on the last axis
    # seen, but fixed or not in the model: the residuals keep part of it (review r218b: a
    # Z1 with alpha5 fixed, 0.87 mrad off in orientation and no model-error warning)
    (THREE_MARKERS_M, "alpha5", 1e-3, True, "complete", ("alpha5",)),
    (THREE_MARKERS_M, "d5", 1e-4, True, "offsets", ()),
])
def test_a_parameter_not_identified_turns_the_tip_as_stated(markers, name, deviation, turns,
                                                            model, fixed):
    """A robot that differs from the URDF in one parameter the calibration does not
    identify, measured without noise: the calibrated tip frame's orientation error (its
    nonlinear fit, against the true robot's forward kinematics) is the stated turn times
    the deviation, and a parameter whose effect the fit absorbs without turning the tip
    frame is not named."""
    ur5 = ck.load_robot("ur5")
    rng = np.random.default_rng(3)
    joints = rng.uniform(-2.5, 2.5, (40, 6))
    truth = ur5.chain.table.nominal().copy()
    truth[ur5.chain.table.index(name)] += deviation
    data = ck.simulate_measurements(ur5, joints, truth, kind=ck.MeasurementKind.POSITION,
                                    markers_m=markers, sigma_position_m=1e-9, rng=rng)
    fit = ck.identify(ur5, data, ck.IdentifyOptions(model=model, fixed=fixed),
                      base_known=True, warn=False)
    pairs = zip(ck.forward_kinematics(ur5, joints, fit.chain_values),
                ck.forward_kinematics(ur5, joints, truth))
    error = np.sqrt(np.mean([np.sum(np.square(pin.log3(a.rotation.T @ b.rotation)))
                             for a, b in pairs]))
    assert fit.tip_orientation_turns is not None
    assert (name in fit.tip_orientation_turns) == turns
    if turns:
        assert fit.tip_orientation_turns[name] * deviation == pytest.approx(error, rel=1e-3)
    else:
        assert error < 1e-6


def test_the_record_carries_it_to_fk_and_correct(ur5_point_fits, tmp_path, capsys):
    """parameters.json records the RMS standard error, and the commands that compute
    orientations with those parameters (fk here, ik below; correct reads the same record)
    warn of it; a calibration on pose data records null and nothing is said."""
    import json

    from calibkit.cli import main
    from calibkit.identification.tip_orientation import tip_orientation_rms

    ur5, truth, joints, fits = ur5_point_fits
    fits[0].save(tmp_path / "point", report=False)
    record = json.loads((tmp_path / "point" / "parameters.json").read_text())
    assert record["tip_orientation_std_mrad"] == pytest.approx(
        1e3 * tip_orientation_rms(fits[0].tip_orientation_std_rad), rel=1e-12)
    assert record["tip_orientation_not_fixed_by"] == pytest.approx(
        fits[0].tip_orientation_turns, rel=1e-12)
    assert "theta6" in record["tip_orientation_not_fixed_by"]
    poses = ck.simulate_measurements(ur5, joints, truth, rng=np.random.default_rng(8))
    ck.identify(ur5, poses, base_known=True, warn=False).save(tmp_path / "pose",
                                                              report=False)
    pose_record = json.loads((tmp_path / "pose" / "parameters.json").read_text())
    assert pose_record["tip_orientation_std_mrad"] is None
    assert pose_record["tip_orientation_not_fixed_by"] is None
    joints_csv = tmp_path / "q.csv"
    joints_csv.write_text("q1,q2,q3,q4,q5,q6\n0.1,-1.0,1.2,0.3,0.5,0.2\n")
    for run, warned in (("point", True), ("pose", False)):
        status = main(["fk", "--robot", "ur5", "--parameters",
                       str(tmp_path / run / "parameters.csv"), "--joints", str(joints_csv),
                       "--out", str(tmp_path / f"{run}_fk.csv")])
        err = capsys.readouterr().err
        assert status == 0
        assert ("calibrated on position data that do not fix the tip frame's orientation: "
                "parameters the calibration did not identify turn it by mrad per mrad (per "
                "mm) of their own error (theta6 (1)" in err) == warned, err
        assert ("the identified ones leave it" in err) == warned


def test_ik_warns_of_it_view_does_not_and_a_broken_record_is_refused(ur5_point_fits, tmp_path,
                                                                      capsys):
    import json

    from calibkit.cli import main

    ur5, _, joints, fits = ur5_point_fits
    fits[0].save(tmp_path / "point", report=False)
    parameters = str(tmp_path / "point" / "parameters.csv")
    poses = tmp_path / "poses.csv"
    pose = ck.forward_kinematics(ur5, joints[:1])[0]
    poses.write_text("x,y,z,qw,qx,qy,qz\n" + ",".join(
        f"{v:.9f}" for v in (*1e3 * pose.translation,
                             *pin.Quaternion(pose.rotation).coeffs()[[3, 0, 1, 2]])) + "\n")
    assert main(["ik", "--robot", "ur5", "--parameters", parameters, "--poses", str(poses),
                 "--out", str(tmp_path / "q.csv")]) == 0
    assert "do not fix the tip frame's orientation" in capsys.readouterr().err
    assert main(["view", "--robot", "ur5", "--parameters", parameters, "--joints",
                 str(tmp_path / "q.csv"), "--html", str(tmp_path / "scene.html")]) == 0
    assert "orientation" not in capsys.readouterr().err
    record = tmp_path / "point" / "parameters.json"
    document = json.loads(record.read_text())
    document["tip_orientation_std_mrad"] = "loose"
    record.write_text(json.dumps(document))
    assert main(["ik", "--robot", "ur5", "--parameters", parameters, "--poses", str(poses),
                 "--out", str(tmp_path / "q2.csv")]) == 2
    assert "'tip_orientation_std_mrad' should be a standard error >= 0 (mrad) or null, got " \
           "'loose'" in capsys.readouterr().err
    document["tip_orientation_std_mrad"] = 1.0
    document["tip_orientation_not_fixed_by"] = {"theta6": -1.0}
    record.write_text(json.dumps(document))
    assert main(["ik", "--robot", "ur5", "--parameters", parameters, "--poses", str(poses),
                 "--out", str(tmp_path / "q3.csv")]) == 2
    assert "'tip_orientation_not_fixed_by' should be an object of parameter names and turns " \
           ">= 0 (mrad per mrad or mm) or null, got {'theta6': -1.0}" in capsys.readouterr().err
    document["tip_orientation_not_fixed_by"] = {" ": 1.0}
    record.write_text(json.dumps(document))
    assert main(["ik", "--robot", "ur5", "--parameters", parameters, "--poses", str(poses),
                 "--out", str(tmp_path / "q4.csv")]) == 2
    assert "got {' ': 1.0}" in capsys.readouterr().err
