"""The calibration's parameter covariance, carried into the calibrated robot's own parameters
(base and tool folds), recorded in parameters.json and used at fk and correct: the tool
position's standard error there against the fit's own chart, and the rows where it
extrapolates."""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.identification.extrapolation import EXTRAPOLATION_FACTOR
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import ParameterSpace
from tests.helpers import table_5_1_robot

SIGMAS = {"sigma_position_m": 2.5e-4, "sigma_rotation_rad": 1e-3}  # N2 (Table 5.2)


@pytest.fixture(scope="module")
def poses(irb6600):
    """30 identification poses in the middle quarter of each joint's range, 10 far ones
    within 90 % of the limits, and the robot with Table 5.1's deviations."""
    rng = np.random.default_rng(3)
    lower, upper = irb6600.chain.lower, irb6600.chain.upper
    middle = (lower + upper) / 2
    return (rng.uniform(middle + 0.25 * (lower - middle), middle + 0.25 * (upper - middle),
                        (30, 6)),
            rng.uniform(0.9 * lower, 0.9 * upper, (10, 6)),
            table_5_1_robot(ParameterSpace.build(irb6600.chain)))


def at_use_std(robot, calibration, joints, compliance=None):
    return ck.predicted_position_std(robot, joints, calibration.chain_values,
                                     calibration.parameter_covariance, compliance)


@pytest.mark.parametrize("case", ["pose, base identified", "pose, base known",
                                  "frame point", "frame point, base known"])
def test_the_robots_parameters_predict_as_the_fits_chart(irb6600, poses, case):
    """The tool position's standard error through the covariance in the robot's own
    parameters (the guessed base folded into base_*, the measured point into the tool)
    equals the one through the fit's covariance in its own chart (the base guess in the
    chain's fixed base, the point in marker 1): a reparametrisation carries the covariance
    exactly. Its square roots of the diagonal are parameters.csv's standard errors."""
    identification, far, true = poses
    rng = np.random.default_rng(4)
    if case.startswith("pose"):
        data = ck.simulate_measurements(irb6600, identification, true, rng=rng, **SIGMAS)
    else:  # the x, y, z columns of a 6-DoF probe's frame: the point is the tool's
        data = dataclasses.replace(ck.simulate_measurements(
            irb6600, identification, true, kind="position", markers_m=[[0.0, 0.0, 0.0]],
            rng=rng, sigma_position_m=2.5e-4), point_is_frame=True)
    known = case.endswith("base known")
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(model="complete"),
                              base_known=known, warn=False)
    assert calibration._base_folded is not known
    assert calibration._point_is_tool is case.startswith("frame")
    expected = calibration.predicted_position_std(far)
    np.testing.assert_allclose(at_use_std(irb6600, calibration, far), expected, rtol=1e-8)
    covariance = calibration.parameter_covariance
    rows = [calibration.space.table.index(name) for name in covariance.names]
    np.testing.assert_allclose(covariance.std_error, calibration.std_error[rows], rtol=1e-8)
    assert set(covariance.names) == {name for name, status in zip(
        calibration.space.table.names, calibration.status()) if status == "I"}
    inside = calibration.predicted_position_std(identification)
    assert covariance.identification_std_max_m == pytest.approx(inside.max(), rel=1e-8)


def test_compliances_predict_under_the_payload_of_use(irb6600):
    """With identified compliances, the prediction at use deflects the joints under the
    payload given: under the calibration's own it equals the fit's, and a heavier payload
    widens it (the compliances' uncertainty times a larger torque)."""
    rng = np.random.default_rng(5)
    setup = ck.ComplianceSetup.from_mm(150.0, (0.0, 0.0, 200.0))
    compliance = 1.0 / np.array([5e6, 3e6, 3e6, 5e5, 5e5, 5e5])
    joints = rng.uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper, (40, 6))
    deflected = ck.JointCompliance.of(irb6600, compliance, setup).effective(joints)
    data = dataclasses.replace(ck.simulate_measurements(
        irb6600, deflected, sigma_position_m=2e-5, sigma_rotation_rad=1e-4, rng=rng),
        joints=joints)
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(
        compliance=ck.ComplianceOptions("all", setup)), warn=False)
    assert {"c2", "c3"} <= set(calibration.parameter_covariance.names)
    q = rng.uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper, (10, 6))
    same = at_use_std(irb6600, calibration, q, calibration.joint_compliance())
    np.testing.assert_allclose(same, calibration.predicted_position_std(q), rtol=1e-8)
    heavier = at_use_std(irb6600, calibration, q, calibration.joint_compliance(
        ck.ComplianceSetup.from_mm(600.0, (0.0, 0.0, 200.0))))
    assert np.all(heavier > same)


@pytest.fixture(scope="module")
def saved(irb6600, poses, tmp_path_factory):
    """The complete model identified on the 30 poses (base identified), saved."""
    identification, _, true = poses
    data = ck.simulate_measurements(irb6600, identification, true,
                                    rng=np.random.default_rng(6), **SIGMAS)
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(model="complete"), warn=False)
    folder = tmp_path_factory.mktemp("covariance") / "cal"
    calibration.save(folder)
    return folder, calibration


def test_parameters_json_records_the_covariance(irb6600, saved):
    """parameters.json's standard errors are parameters.csv's, in its units; read back, the
    covariance is the calibration's."""
    folder, calibration = saved
    block = json.loads((folder / "parameters.json").read_text())["covariance"]
    lines = (folder / "parameters.csv").read_text().splitlines()
    header = lines[0].split(",")
    csv = {row.split(",")[0]: row.split(",") for row in lines[1:]}
    for name, unit, std in zip(block["parameters"], block["std_error_unit"],
                               block["std_error"]):
        assert float(csv[name][header.index("std_error")]) == pytest.approx(std, rel=1e-6)
        assert unit == {"rad": "mrad", "mm": "um"}[csv[name][header.index("unit")]]
    read = ck.read_covariance(folder / "parameters.csv", irb6600)
    covariance = calibration.parameter_covariance
    assert read.names == covariance.names
    np.testing.assert_allclose(read.matrix, covariance.matrix, rtol=1e-12, atol=0)
    assert read.identification_std_max_m == pytest.approx(
        covariance.identification_std_max_m, rel=1e-12)
    lone = folder.parent / "lone" / "parameters.csv"
    lone.parent.mkdir()
    lone.write_bytes((folder / "parameters.csv").read_bytes())
    assert ck.read_covariance(lone, irb6600) is None  # no parameters.json beside it
    with pytest.raises(ck.InputError, match="not found"):
        ck.read_covariance(folder / "missing.csv", irb6600)
    # a file beside the record that is not a parameters.csv (measurements): an error, not
    # None, which would drop the predicted standard errors without a word
    beside = folder.parent / "beside"
    beside.mkdir()
    (beside / "parameters.json").write_bytes((folder / "parameters.json").read_bytes())
    measured = beside / "measured.csv"
    measured.write_text("q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,1,2,3\n")
    for read_beside in (ck.read_covariance, ck.read_joint_range):
        with pytest.raises(ck.InputError, match="measured.csv: missing column 'name'"):
            read_beside(measured, irb6600)


def joints_file(path, rows):
    path.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in rows))
    return path


def predicted_column(path):
    lines = path.read_text().splitlines()
    column = lines[0].split(",").index("predicted_std_mm")
    return np.array([float(line.split(",")[column]) for line in lines[1:]])


def test_fk_ik_and_correct_write_the_predicted_std_and_name_the_uncertain_rows(
        irb6600, poses, saved, tmp_path, capsys):
    """fk, ik and correct write each row's predicted standard error (mm), the calibration's
    own at those joints; a row where it is over EXTRAPOLATION_FACTOR times the largest at the
    identification poses is named on its file line, and only such rows."""
    identification, far, _ = poses
    folder, calibration = saved
    rows = np.vstack([identification[:3], far])
    expected = calibration.predicted_position_std(rows) * 1e3
    largest = calibration.parameter_covariance.identification_std_max_m * 1e3
    uncertain = np.flatnonzero(expected > EXTRAPOLATION_FACTOR * largest)
    assert 0 < len(uncertain) < len(far)  # the check sees both kinds of far row
    assert set(uncertain) <= set(range(3, len(rows)))
    joints = joints_file(tmp_path / "j.csv", rows)
    parameters = str(folder / "parameters.csv")
    assert main(["fk", "--parameters", parameters, "--joints", str(joints),
                 "--out", str(tmp_path / "fk.csv")]) == 0
    err = capsys.readouterr().err
    np.testing.assert_allclose(predicted_column(tmp_path / "fk.csv"), expected, rtol=1e-9)
    named = ", ".join(str(i + 2) for i in uncertain)
    assert f"{joints}: {len(uncertain)} of the {len(rows)} joint rows (on lines {named}) " \
           "have a predicted standard error of " in err
    assert f"mm at the tool point, over 2 times the largest at an identification pose " \
           f"({largest:.3g} mm)" in err
    # correct, seeded with the same joints, reaches the fk poses at the same joints
    poses_csv = (tmp_path / "fk.csv").read_text().splitlines()
    targets = tmp_path / "targets.csv"
    targets.write_text("\n".join(",".join(line.split(",")[6:12]) for line in poses_csv) + "\n")
    # the targets are in the calibration's frame (the base was identified): no other check
    assert main(["correct", "--parameters", parameters, "--targets", str(targets),
                 "--seed-joints", str(joints), "--out", str(tmp_path / "c.csv"), "--rapid",
                 str(tmp_path / "c.mod")]) == 0
    err = capsys.readouterr().err
    np.testing.assert_allclose(predicted_column(tmp_path / "c.csv"), expected, rtol=1e-6)
    comments = [line for line in (tmp_path / "c.mod").read_text().splitlines()
                if "predicted standard error" in line]  # one per jointtarget, in order
    assert [line.split("predicted standard error ")[1].split(" (")[0] for line in comments] \
        == [f"{v:.3g} mm" for v in expected]
    assert f"{targets}: {len(uncertain)} of the {len(rows)} targets (on lines {named})" in err
    # correct's output read by fk: its column kept under the input prefix, the same again
    assert main(["fk", "--parameters", parameters, "--joints", str(tmp_path / "c.csv"),
                 "--out", str(tmp_path / "again.csv")]) == 0
    capsys.readouterr()
    again = (tmp_path / "again.csv").read_text().splitlines()
    header = again[0].split(",")
    assert header.count("predicted_std_mm") == 1 and \
        header[-2:] == ["predicted_std_mm", "new_measurement_std_mm"]
    kept = header.index("input_predicted_std_mm")
    np.testing.assert_allclose([float(line.split(",")[kept]) for line in again[1:]],
                               predicted_column(tmp_path / "again.csv"), rtol=1e-12)
    # ik writes each solution's (seeded: the same joints), and names none (branches differ)
    assert main(["ik", "--parameters", parameters, "--poses", str(targets), "--seed-joints",
                 str(joints), "--out", str(tmp_path / "ik.csv")]) == 0
    assert "standard error" not in capsys.readouterr().err
    np.testing.assert_allclose(predicted_column(tmp_path / "ik.csv"), expected, rtol=1e-6)
    inside = joints_file(tmp_path / "in.csv", identification)
    assert main(["fk", "--parameters", parameters, "--joints", str(inside),
                 "--out", str(tmp_path / "in_fk.csv")]) == 0
    assert "standard error" not in capsys.readouterr().err


def test_a_standard_error_below_the_noise_is_not_named(irb6600, poses, saved):
    """As identify judges held-out poses: a row twice as uncertain as any identification
    pose, but below the noise of a measurement there, is not named (no measurement could
    show it); the noise is the identification data's (their sigmas times the square root of
    the fit's variance factor)."""
    identification, far, true = poses
    _, calibration = saved
    covariance = calibration.parameter_covariance
    noise = np.sqrt(calibration.result.variance_factor * 3) * SIGMAS["sigma_position_m"]
    assert covariance.noise_m == pytest.approx(noise, rel=1e-9)
    # data whose file states no sigmas, read at a fifth of the true ones: the fit finds
    # the noise (variance factor about 25), and so does the record
    data = ck.simulate_measurements(irb6600, identification, true,
                                    rng=np.random.default_rng(6), **SIGMAS)
    unstated = dataclasses.replace(
        data, sigmas_from_file=False, sigma_position=data.sigma_position / 5,
        sigma_rotation=data.sigma_rotation / 5)
    refit = ck.identify(irb6600, unstated, ck.IdentifyOptions(model="complete"), warn=False)
    # the position rows' factor (since 0.2.24 the fit estimates one per kind of row)
    assert refit.result.position_variance_factor == pytest.approx(25, rel=0.4)
    assert refit.parameter_covariance.noise_m == pytest.approx(
        np.sqrt(refit.result.position_variance_factor * 3) * SIGMAS["sigma_position_m"] / 5,
        rel=1e-9)
    std = calibration.predicted_position_std(far)
    uncertain = std > 2 * covariance.identification_std_max_m
    assert np.any(uncertain)
    raised = dataclasses.replace(covariance, noise_m=float(std[uncertain].min()) * 1.001)
    q = far[uncertain]
    targets = ck.forward_kinematics(irb6600, q, calibration.chain_values)
    with pytest.warns(ck.CalibkitWarning, match=rf"^{np.sum(uncertain) - 1} of the ") as got:
        ck.correct(irb6600, calibration.chain_values, targets, seeds=q, covariance=raised)
    # the noise, above twice the largest, is named as the bar it is
    message = str(got[0].message)
    assert f"pose ({covariance.identification_std_max_m * 1e3:.3g} mm) and over the " \
           f"identification noise ({raised.noise_m * 1e3:.3g} mm): there" in message
    with pytest.warns(ck.CalibkitWarning) as below:  # the noise below twice: not named
        ck.correct(irb6600, calibration.chain_values, targets, seeds=q, covariance=covariance)
    assert "noise" not in str(below[0].message) and covariance.noise_m < 2 * \
        covariance.identification_std_max_m


def test_a_few_badly_measured_poses_are_not_the_noise(irb6600, poses):
    """The recorded noise is the typical identification pose's (the median): 5 of 30 poses
    stated 40 times as noisy (the fit weights them down) had made the RMS, and so the
    threshold, 15 times the others', and named no row at use."""
    identification, far, true = poses
    data = ck.simulate_measurements(irb6600, identification, true,
                                    rng=np.random.default_rng(6), **SIGMAS)
    sigma = np.array(data.sigma_position)
    sigma[::6] *= 40
    noisy = dataclasses.replace(data, sigma_position=sigma)
    calibration = ck.identify(irb6600, noisy, ck.IdentifyOptions(model="complete"),
                              warn=False)
    covariance = calibration.parameter_covariance
    good = np.sqrt(calibration.result.variance_factor * 3) * SIGMAS["sigma_position_m"]
    assert covariance.noise_m == pytest.approx(good, rel=1e-9)
    std = calibration.predicted_position_std(far)
    named = (std > 2 * covariance.identification_std_max_m) & (std > good)
    assert np.any(named)
    targets = ck.forward_kinematics(irb6600, far[named], calibration.chain_values)
    with pytest.warns(ck.CalibkitWarning, match=rf"^{np.sum(named)} of the {np.sum(named)} "):
        ck.correct(irb6600, calibration.chain_values, targets, seeds=far[named],
                   covariance=covariance)


def test_correct_in_python_gives_each_targets_predicted_std(irb6600, poses, saved):
    """Each correction carries its predicted standard error; a target past twice the
    identification poses' largest warns, on its 0-based row."""
    identification, far, _ = poses
    _, calibration = saved
    covariance = calibration.parameter_covariance
    uncertain = far[calibration.predicted_position_std(far)
                    > EXTRAPOLATION_FACTOR * covariance.identification_std_max_m]
    q = np.vstack([identification[:2], uncertain[:1]])
    targets = ck.forward_kinematics(irb6600, q, calibration.chain_values)
    with pytest.warns(ck.CalibkitWarning, match=r"^1 of the 3 targets \(row, 0-based, 2\) has "
                      r"a predicted standard error of [\d.]+ mm at the tool point"):
        corrections = ck.correct(irb6600, calibration.chain_values, targets, seeds=q,
                                 covariance=covariance)
    np.testing.assert_allclose([c.predicted_std_m for c in corrections],
                               calibration.predicted_position_std(q), rtol=1e-6)
    assert all(c.predicted_std_m is None for c in ck.correct(
        irb6600, calibration.chain_values, targets[:2], seeds=q[:2]))
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.correct(irb6600, calibration.chain_values, targets, seeds=q, covariance=[1.0])


@pytest.mark.parametrize("edit, message", [
    (lambda b: b.update(parameters=["zz"] + b["parameters"][1:]),
     "'covariance' names the parameter 'zz', which this robot does not have"),
    (lambda b: b["std_error_unit"].__setitem__(b["parameters"].index("a2"), "mm"),
     "'covariance' gives a2's standard error in 'mm', not in 'um'"),
    (lambda b: b["std_error"].__setitem__(0, -1.0),
     "'std_error' should be 30 standard errors >= 0"),
    (lambda b: b["correlation"].pop(), "'correlation' should be a matrix of 30 x 30 numbers"),
    (lambda b: [b["correlation"][0].__setitem__(1, 0.99), b["correlation"][1].__setitem__(
        0, 0.99), b["correlation"][0].__setitem__(2, 0.99), b["correlation"][2].__setitem__(
        0, 0.99), b["correlation"][1].__setitem__(2, -0.99), b["correlation"][2].__setitem__(
        1, -0.99)], "'correlation' should be a correlation matrix"),
    (lambda b: b["correlation"][0].__setitem__(1, 1.5),
     "'correlation' should be a correlation matrix"),
    (lambda b: b.update(parameters="a1"), "'parameters' should be the distinct names"),
    (lambda b: b.update(identification_tool_std_max_mm=-1),
     "'identification_tool_std_max_mm' should be a standard error >= 0 (mm) or null, got -1"),
    (lambda b: b.update(identification_noise_mm=-0.1),
     "'identification_noise_mm' should be a noise >= 0 (mm) or null, got -0.1"),
    (lambda b: b.pop("correlation"), "'correlation' should be a matrix of 30 x 30 numbers, got "
                                     "no such key"),  # it had said "got None"
])
def test_a_malformed_recorded_covariance_is_named(saved, tmp_path, capsys, edit, message):
    folder, _ = saved
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    document = json.loads((copy / "parameters.json").read_text())
    edit(document["covariance"])
    (copy / "parameters.json").write_text(json.dumps(document))
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    targets = tmp_path / "t.csv"
    targets.write_text("x,y,z,gx,gy,gz\n1500,0,1500,0,0,0\n")
    for command in (["fk", "--joints", str(joints)],
                    ["correct", "--targets", str(targets), "--branch", "0"]):
        assert main([*command, "--parameters", str(copy / "parameters.csv"),
                     "--out", str(tmp_path / "out.csv")]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"error: {copy / 'parameters.json'}: ") and err.count("\n") == 1
        assert message in err
        assert not (tmp_path / "out.csv").exists()


def _drop(block, name):
    """The covariance block without the parameter ``name``."""
    k = block["parameters"].index(name)
    for key in ("parameters", "std_error_unit", "std_error", "correlation"):
        block[key].pop(k)
    for row in block["correlation"]:
        row.pop(k)


def _set_csv_std_error(path, name, value):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    for i, line in enumerate(lines):
        cells = line.split(",")
        if cells[0] == name:
            cells[header.index("std_error")] = value
            lines[i] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("edit_record, edit_csv, message", [
    (lambda b: b["std_error"].__setitem__(0, b["std_error"][0] * 100), None,
     r"'covariance' gives base_x's standard error as [\d.]+ um, the parameters file as "
     r"[\d.]+ um: the record of another calibration than parameters.csv beside it, or one "
     r"edited\?"),
    (lambda b: b["parameters"].__setitem__(0, "theta0") if "theta0" not in b["parameters"]
     else pytest.fail("theta0 identified"), None,
     "'covariance' gives theta0 a standard error, the parameters file none"),
    (lambda b: _drop(b, "d4"), None,
     r"'covariance' leaves out d4, which the parameters file flags identified \(I\)"),
    (None, lambda path: _set_csv_std_error(path, "a2", "17"),
     "'covariance' gives a2's standard error as"),
    # the csv edited alike: finite, but its square (1e314 rad^2) is not
    (lambda b: b["std_error"].__setitem__(b["parameters"].index("base_rx"), 1e160),
     lambda path: _set_csv_std_error(path, "base_rx", "1e160"),
     "'covariance' 'std_error' of base_rx is too large for a variance"),
])
def test_a_record_of_another_calibration_than_the_parameters_beside_it_is_named(
        saved, tmp_path, capsys, edit_record, edit_csv, message):
    """The covariance must be that of the parameters.csv beside it: the same identified
    parameters and standard errors (a record of another calibration, or edited, had
    predicted in silence: 0.0062 mm for 0.0128)."""
    folder, _ = saved
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    document = json.loads((copy / "parameters.json").read_text())
    if edit_record is not None:
        edit_record(document["covariance"])
    (copy / "parameters.json").write_text(json.dumps(document))
    if edit_csv is not None:
        edit_csv(copy / "parameters.csv")
    _assert_fk_refuses_the_record(copy, tmp_path, capsys, message)


def _assert_fk_refuses_the_record(copy, tmp_path, capsys, message):
    """fk with the calibration in ``copy`` exits 2 with one line naming its parameters.json
    and matching ``message``, and writes nothing."""
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {copy / 'parameters.json'}: ") and err.count("\n") == 1
    assert re.search(message, err), err
    assert not (tmp_path / "out.csv").exists()


def test_a_record_without_covariance_writes_no_column(saved, tmp_path, capsys):
    """A parameters.json of calibkit 0.2.13 (no covariance) is read as before."""
    folder, _ = saved
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    document = json.loads((copy / "parameters.json").read_text())
    del document["covariance"]
    (copy / "parameters.json").write_text(json.dumps(document))
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "fk.csv")]) == 0
    assert "predicted_std_mm" not in (tmp_path / "fk.csv").read_text()


def test_another_robots_covariance_is_refused(irb6600, saved):
    """A covariance of parameters the robot does not have is refused, not answered for the
    names the two share (an empty intersection had given a standard error of 0)."""
    _, calibration = saved
    q = np.zeros((1, 6))
    with pytest.raises(ck.InvalidOption, match=r"robot irb6600 .* got one naming zz, yy"):
        ck.predicted_position_std(irb6600, q, calibration.chain_values,
                                  ck.ParameterCovariance(("zz", "yy"), np.eye(2)))
    # a 7-joint arm's (Panda's) has a seventh link; two 6R arms' share their names
    with pytest.raises(ck.InvalidOption, match="got one naming alpha7, d7"):
        ck.predicted_position_std(irb6600, q, calibration.chain_values,
                                  ck.ParameterCovariance(("a2", "alpha7", "d7"), np.eye(3)))
    targets = ck.forward_kinematics(irb6600, q, calibration.chain_values)
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.correct(irb6600, calibration.chain_values, targets, seeds=q,
                   covariance=ck.ParameterCovariance(("zz",), np.eye(1)))


def test_a_calibrations_covariance_is_refused_for_another_robot_of_its_names():
    """A UR5 calibration's covariance given for a UR10 (the same parameter names, other
    values: its standard errors had been answered for the UR10 in silence, review r221b)
    is refused naming both robots, from the Calibration and read back from its files; the
    UR5's own is taken, and so is one made by hand, which records no robot."""
    ur5, ur10 = ck.load_robot("ur5"), ck.load_robot("ur10")
    rng = np.random.default_rng(5)
    lower, upper = ur5.chain.joints.sampling_bounds()
    q = rng.uniform(0.8 * lower, 0.8 * upper, (30, 6))
    values = ur5.chain.table.nominal() + rng.normal(0.0, 1e-3, len(ur5.chain.table))
    data = ck.simulate_measurements(ur5, q, values, rng=rng)
    calibration = ck.identify(ur5, data, IdentifyOptions(model="complete"), base_known=True,
                              warn=False)
    covariance = calibration.parameter_covariance
    assert covariance.robot == "ur5"
    assert ck.predicted_position_std(ur5, q[:3], calibration.chain_values, covariance).shape \
        == (3,)
    with pytest.raises(ck.InvalidOption, match=r"the covariance of a calibration of the robot "
                       r"ur10, got one of ur5's"):
        ck.predicted_position_std(ur10, q[:3], ur10.chain.table.nominal(), covariance)
    by_hand = ck.ParameterCovariance(covariance.names, covariance.matrix)
    assert by_hand.robot is None
    ck.predicted_position_std(ur10, q[:3], ur10.chain.table.nominal(), by_hand)


def test_a_covariance_is_required_and_its_compliances_need_a_compliance(irb6600, saved):
    """In Python, predicted_position_std requires a covariance (the message had offered
    None); one of compliances used without a compliance warns that their deflection is left
    out (it had given a standard error of 0 in silence)."""
    _, calibration = saved
    q = np.zeros((1, 6))
    values = calibration.chain_values
    # a standard error past any value of its parameter (a compliance identify finds
    # undetermined: 1.06e6 urad/Nm on the TIAGo) is what identify wrote: it is used
    vague = ck.predicted_position_std(irb6600, q, values, ck.ParameterCovariance(
        ("a2",), np.diag([150.0 ** 2])))
    assert vague[0] == pytest.approx(150.0, rel=0.5)
    with pytest.raises(ck.InvalidOption, match=r"^`covariance` must be a ParameterCovariance"):
        ck.predicted_position_std(irb6600, q, values, {})
    with pytest.raises(ck.InvalidOption, match=r"^`covariance` must be a ParameterCovariance"):
        ck.predicted_position_std(irb6600, q, values, None)
    compliances = ck.ParameterCovariance(("a2", "c2"), np.diag([1e-8, 1e-12]))
    with pytest.warns(ck.CalibkitWarning, match=r"holds the compliances c2, but no "
                                                r"`compliance` is given"):
        ck.predicted_position_std(irb6600, q, values, compliances)


def test_complex_numbers_are_refused_not_cut_to_their_real_parts():
    with pytest.raises(ck.InvalidOption, match="a matrix of complex numbers"):
        ck.ParameterCovariance(("alpha1",), np.array([[1e-6 + 1e-6j]]))
    with pytest.raises(ck.InvalidOption, match="offsets of complex numbers"):
        ck.MarkerPoints((1,), [[0.01j, 0.0, 0.0]], 1e-5)
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.ParameterCovariance.from_std_and_correlation(("a1",), [1e-6j], [[1.0]])


def test_a_refused_argument_of_many_names_is_shown_cut_to_a_line():
    names = tuple(f"parameter_{i}" for i in range(1000))
    with pytest.raises(ck.InvalidOption) as refused:
        ck.ParameterCovariance(names, np.eye(3))
    assert "names ('parameter_0', " in str(refused.value)
    assert len(str(refused.value)) < 600
    with pytest.raises(ck.InvalidOption) as refused:
        ck.MarkerPoints(tuple(range(1, 1001)), np.zeros((3, 3)), 1e-5)
    assert "ids (1, 2, " in str(refused.value) and len(str(refused.value)) < 600


@pytest.mark.parametrize("arguments", [
    ("ab", [1.0, 1.0], np.eye(2)),           # a text is not the names
    (("a", "b"), "xy", np.eye(2)),           # nor the standard errors
    (("a", "b"), [1.0, -1.0], np.eye(2)),
    (("a", "b"), [1.0, 1.0], [[1.0, 2.0], [2.0, 1.0]]),
])
def test_standard_errors_and_a_correlation_that_are_not_ones_are_refused(arguments):
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.ParameterCovariance.from_std_and_correlation(*arguments)


def test_markers_and_noise_that_are_not_ones_are_named():
    """MarkerPoints takes numpy integers; offsets past PLAUSIBLE_LENGTH_M or not finite are
    refused, and a ParameterCovariance names its markers or noise when they are wrong."""
    markers = ck.MarkerPoints(np.array([1, 2]), np.zeros((2, 3)), np.float64(1e-5))
    assert markers.marker_ids == (1, 2) and type(markers.marker_ids[0]) is int
    for offsets in ([[1e3, 0, 0], [0, 0, 0]], [[np.nan, 0, 0], [0, 0, 0]]):
        with pytest.raises(ck.InvalidOption, match="^`markers` must be MarkerPoints"):
            ck.MarkerPoints((1, 2), offsets, 1e-5)
    with pytest.raises(ck.InvalidOption, match="^`markers` must be None or MarkerPoints"):
        ck.ParameterCovariance(("a",), np.eye(1), markers="x")
    with pytest.raises(ck.InvalidOption, match="^`noise_m` must be None or"):
        ck.ParameterCovariance(("a",), np.eye(1), noise_m=-1.0)



def test_huge_variances_are_compared_without_overflow():
    """Entries near the largest float are checked at unit scale (their sum overflowed)."""
    matrix = np.full((2, 2), 1e308)
    assert ck.ParameterCovariance(("a", "b"), matrix).matrix[0, 1] == 1e308
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.ParameterCovariance(("a",), np.eye(1), identification_std_max_m=True)


@pytest.mark.parametrize("names, matrix", [
    (("a", "b"), [[1.0, 0.5], [0.4, 1.0]]),   # not symmetric
    (("a", "b"), [[1.0, 2.0], [2.0, 1.0]]),   # not positive semi-definite
    (("a", "a"), np.eye(2)),                   # a name twice
    (("a",), np.eye(2)),                       # not of the names' size
    (("a", "b"), [[1.0, np.nan], [np.nan, 1.0]]),
])
def test_a_covariance_that_is_not_one_is_refused(names, matrix):
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.ParameterCovariance(names, matrix)


MARKERS_M = [[0.05, 0.0, 0.02], [0.0, 0.06, 0.03], [-0.04, -0.02, 0.05]]


@pytest.fixture(scope="module")
def marker_files(irb6600, tmp_path_factory):
    """Three markers measured at the middle quarter of each joint's range (30 poses) and at
    20 poses within 55 % of it (5 of which extrapolate), written as measurement files; the
    calibration of the first, validated on the second, saved by the command line."""
    rng = np.random.default_rng(11)
    lower, upper = irb6600.chain.lower, irb6600.chain.upper
    middle = (lower + upper) / 2
    inside = rng.uniform(middle + 0.25 * (lower - middle), middle + 0.25 * (upper - middle),
                         (30, 6))
    far = rng.uniform(middle + 0.55 * (lower - middle), middle + 0.55 * (upper - middle),
                      (20, 6))
    true = table_5_1_robot(ParameterSpace.build(irb6600.chain))
    folder = tmp_path_factory.mktemp("markers")
    for name, joints in (("id.csv", inside), ("val.csv", far)):
        data = ck.simulate_measurements(irb6600, joints, true, kind="position",
                                        markers_m=MARKERS_M, rng=rng, sigma_position_m=5e-5)
        ck.write_measurements(folder / name, data, irb6600)
    assert main(["identify", "--measurements", str(folder / "id.csv"), "--validate",
                 str(folder / "val.csv"), "--no-report", "--out", str(folder / "cal")]) == 0
    return folder


def test_marker_data_are_judged_at_the_markers_at_use_as_identify_judges_them(
        irb6600, marker_files, capsys):
    """For marker data the record keeps the markers' offsets and their largest standard
    error at the identification poses, the fit's own (summary.json's extrapolation block);
    fk on the held-out poses then names exactly the lines identify named, with the same
    standard errors."""
    folder = marker_files
    capsys.readouterr()
    summary = json.loads((folder / "cal" / "summary.json").read_text())["extrapolation"]
    assert 0 < len(summary["lines"]) < 20  # the far poses: some extrapolate
    covariance = ck.read_covariance(folder / "cal" / "parameters.csv", irb6600)
    assert covariance.markers.marker_ids == (1, 2, 3)
    assert covariance.markers.identification_std_max_m * 1e3 == pytest.approx(
        summary["identification_predicted_std_max_mm"], rel=1e-9)
    assert {f"marker{k}_{a}" for k in (2, 3) for a in "xyz"} <= set(covariance.names)
    assert main(["fk", "--parameters", str(folder / "cal" / "parameters.csv"), "--joints",
                 str(folder / "val.csv"), "--out", str(folder / "fk.csv")]) == 0
    err = capsys.readouterr().err
    lines = summary["lines"]
    named = ", ".join(str(line) for line in lines)
    low, high = min(summary["predicted_std_mm"]), max(summary["predicted_std_mm"])
    spread = f"{low:.3g}" if f"{low:.3g}" == f"{high:.3g}" else f"{low:.3g}-{high:.3g}"
    assert f"{len(lines)} of the 20 joint rows (on line{'s' if len(lines) > 1 else ''} " \
           f"{named}) " in err
    assert f"standard error of {spread} mm at the markers (RMS over them), over 2 times " \
           f"the largest at an identification pose " \
           f"({summary['identification_predicted_std_max_mm']:.3g} mm)" in err


@pytest.mark.parametrize("edit, message", [
    (lambda m: m.update(ids=[1, 1, 2]), "'markers' 'ids' should be distinct marker numbers"),
    (lambda m: m["offsets_mm"].pop(), "'markers' 'offsets_mm' should be 3 offsets x, y, z"),
    (lambda m: m.update(identification_std_max_mm="big"),
     "'markers' 'identification_std_max_mm' should be a standard error >= 0 (mm), got "
     "'big'"),
    (lambda m: m.pop("identification_std_max_mm"),
     "'markers' 'identification_std_max_mm' should be a standard error >= 0 (mm), got no "
     "such key"),
    (lambda m: m.update(ids=[1, 2]), "'covariance' 'parameters' name the offsets of the "
                                     "markers 1, 2, 3, but its 'markers' block holds the "
                                     "markers 1, 2"),
    (lambda m: m["offsets_mm"][0].__setitem__(0, 1e300), "'markers' 'offsets_mm' should be 3 "
                                                          "offsets x, y, z (mm, within 100000 mm)"),
    (lambda m: m.update(ids="1,2,3"), "'markers' 'ids' should be distinct marker numbers"),
])
def test_a_malformed_markers_record_is_named(marker_files, tmp_path, capsys, edit, message):
    copy = tmp_path / "cal"
    shutil.copytree(marker_files / "cal", copy)
    document = json.loads((copy / "parameters.json").read_text())
    markers = document["covariance"]["markers"]
    edit(markers)
    if len(markers["ids"]) == 2 and len(markers["offsets_mm"]) == 3:
        markers["offsets_mm"].pop()  # consistent offsets: only the names disagree
    (copy / "parameters.json").write_text(json.dumps(document))
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "out.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: {copy / 'parameters.json'}: ") and err.count("\n") == 1
    assert message in err


@pytest.mark.parametrize("edit, message", [
    (lambda m: m["offsets_mm"][0].__setitem__(0, m["offsets_mm"][0][0] + 2000.0),
     r"'markers' put marker 1 at \([-\d.e+]+, [-\d.e+]+, [-\d.e+]+\) mm, the parameters "
     r"file at \("),
    (lambda m: m.update(ids=m["ids"][::-1]), r"'markers' put marker 3 at"),  # reordered
])
def test_marker_offsets_other_than_the_parameters_beside_them_are_named(
        marker_files, tmp_path, capsys, edit, message):
    """The recorded markers' offsets are those of parameters.csv (shifted 2 m, or their
    numbers reordered, they had been used in silence)."""
    copy = tmp_path / "cal"
    shutil.copytree(marker_files / "cal", copy)
    document = json.loads((copy / "parameters.json").read_text())
    edit(document["covariance"]["markers"])
    (copy / "parameters.json").write_text(json.dumps(document))
    _assert_fk_refuses_the_record(copy, tmp_path, capsys, message)


def test_marker_offsets_without_their_markers_block_are_named(marker_files, tmp_path, capsys):
    copy = tmp_path / "cal"
    shutil.copytree(marker_files / "cal", copy)
    document = json.loads((copy / "parameters.json").read_text())
    document["covariance"]["markers"] = None
    (copy / "parameters.json").write_text(json.dumps(document))
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(copy / "parameters.csv"), "--joints", str(joints),
                 "--out", str(tmp_path / "out.csv")]) == 2
    assert "'covariance' 'parameters' name the offsets of the markers 1, 2, 3, but its " \
           "'markers' block holds no markers" in capsys.readouterr().err


def test_forward_kinematics_in_python_names_the_rows_where_the_calibration_extrapolates(
        irb6600, poses, saved):
    """With ``covariance``, forward_kinematics warns of the rows fk names (review r221b: the
    API had no way to give fk's extrapolation warning): those whose predicted standard
    error is over twice the largest at an identification pose; the poses are the same."""
    identification, far, _ = poses
    _, calibration = saved
    covariance = calibration.parameter_covariance
    rows = np.vstack([identification[:3], far])
    uncertain = np.flatnonzero(calibration.predicted_position_std(rows)
                               > EXTRAPOLATION_FACTOR * covariance.identification_std_max_m)
    assert 0 < len(uncertain) < len(far)
    named = ", ".join(str(i) for i in uncertain)
    with pytest.warns(ck.CalibkitWarning, match=rf"^{len(uncertain)} of the {len(rows)} "
                      rf"configurations \(rows, 0-based, {named}\) have a predicted standard "
                      r"error of [\d.]+-[\d.]+ mm at the tool point, over 2 times"):
        warned = ck.forward_kinematics(irb6600, rows, calibration.chain_values,
                                       covariance=covariance)
    plain = ck.forward_kinematics(irb6600, rows, calibration.chain_values)
    assert all(np.array_equal(a.homogeneous, b.homogeneous) for a, b in zip(warned, plain))
    with warnings.catch_warnings():
        warnings.simplefilter("error", ck.CalibkitWarning)
        ck.forward_kinematics(irb6600, identification, calibration.chain_values,
                              covariance=covariance)
    with pytest.raises(ck.InvalidOption, match="covariance"):
        ck.forward_kinematics(irb6600, rows, calibration.chain_values, covariance=[1.0])


def _set_csv_cell(path, name, column, value):
    """parameters.csv at ``path`` with the ``column`` cell of row ``name`` set to ``value``."""
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    for i, line in enumerate(lines):
        cells = line.split(",")
        if cells[0] == name:
            cells[header.index(column)] = value
            lines[i] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def _csv_cell(path, name, column):
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    return next(line.split(",")[header.index(column)] for line in lines[1:]
                if line.split(",")[0] == name)


LINKS_MESSAGE = ("'links' give a2 as {json} mm, the parameters file as {csv} mm: the record "
                 "of another calibration than parameters.csv beside it, or one edited? the "
                 "record of the calibration beside the parameters file (the gravity and "
                 "payload its compliances were identified with, its base frame, its joints' "
                 "ranges, its parameters' values and covariance); restore it, or remove it to "
                 "use the defaults\n")


@pytest.mark.parametrize("edited", ["csv", "json"])
def test_identified_values_that_differ_from_the_record_are_named(saved, tmp_path, capsys,
                                                                  edited):
    """parameters.csv's a2 identified 5 mm more (its deviation cell emptied, as review r222
    did) beside the old parameters.json, or the json's links.2.a edited: fk had used the edit
    with the old calibration's covariance (predicted_std_mm) in silence. Refused as the
    standard errors are, naming both values."""
    folder, _ = saved
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    csv_path, json_path = copy / "parameters.csv", copy / "parameters.json"
    recorded = float(_csv_cell(csv_path, "a2", "identified"))
    document = json.loads(json_path.read_text())
    assert document["links"]["2"]["a"] == recorded  # the record holds the csv's value
    if edited == "csv":
        _set_csv_cell(csv_path, "a2", "identified", repr(recorded + 5.0))
        _set_csv_cell(csv_path, "a2", "deviation", "")
        json_a2, csv_a2 = recorded, recorded + 5.0
    else:
        document["links"]["2"]["a"] = recorded - 0.01
        json_path.write_text(json.dumps(document))
        json_a2, csv_a2 = recorded - 0.01, recorded
    joints = joints_file(tmp_path / "j.csv", [[0, 0, 0, 0, 0, 0]])
    assert main(["fk", "--parameters", str(csv_path), "--joints", str(joints), "--out",
                 str(tmp_path / "out.csv")]) == 2
    assert capsys.readouterr().err == f"error: {json_path}: " + LINKS_MESSAGE.format(
        json=f"{json_a2:.10g}", csv=f"{csv_a2:.10g}")
    assert not (tmp_path / "out.csv").exists()


def test_a_record_s_links_rounded_or_a_whole_turn_apart_are_the_same_values(saved, tmp_path):
    """The links rounded to 9 significant digits (within 1e-6 of the csv's), theta2 a whole
    turn more in parameters.csv (the same angle, as the file is read), and links null are
    read as before; a2 1e-5 relative off (0.003 mm) is not the same value."""
    folder, calibration = saved
    copy = tmp_path / "cal"
    shutil.copytree(folder, copy)
    csv_path, json_path = copy / "parameters.csv", copy / "parameters.json"
    document = json.loads(json_path.read_text())
    document["links"] = {link: {k: float(f"{v:.9g}") for k, v in group.items()}
                         for link, group in document["links"].items()}
    json_path.write_text(json.dumps(document))
    theta2 = float(_csv_cell(csv_path, "theta2", "identified"))
    _set_csv_cell(csv_path, "theta2", "identified", repr(theta2 + 2 * np.pi))
    robot = ck.load_robot("irb6600")
    joints = np.full(6, 0.3)
    expected = ck.forward_kinematics(robot, joints, calibration.values)[0]
    read = ck.read_calibration(csv_path, robot)
    pose = ck.forward_kinematics(robot, joints, read.values)[0]
    assert np.allclose(pose.translation, expected.translation, atol=1e-9)
    assert np.allclose(pose.rotation, expected.rotation, atol=1e-12)
    document["links"]["2"]["a"] *= 1 + 1e-5
    json_path.write_text(json.dumps(document))
    with pytest.raises(ck.InputError, match="'links' give a2 as "):
        ck.read_calibration(csv_path, robot)
    document["links"] = None
    json_path.write_text(json.dumps(document))
    ck.read_calibration(csv_path, robot)


def test_the_base_fold_jacobian_is_smooth_across_the_angles_cut():
    """Review r226e H1: the folded base's Jacobian by central differences, where the folded
    base_rz (or base_rx) lies within the 1e-7 step of pi (a tracker facing the robot, a
    ceiling robot under an upright tracker), took the turn between arctan2's +pi and -pi as
    a change: entries of 3e7, a base_rz standard error of 90 rad and predicted tool errors
    of 140 m. It equals the Jacobian of a frame 2e-6 rad away (20 steps: smooth there) to
    1e-5."""
    from dataclasses import replace

    import pinocchio as pin

    from calibkit.model.base_fold import fold_base_jacobian

    robot = ck.load_robot("irb6600")
    for rpy in ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)):  # about z, about x
        jacobians = []
        for angle in (np.pi - 3e-8, np.pi - 2e-6):
            frame = pin.SE3(pin.rpy.rpyToMatrix(*(angle * np.array(rpy))),
                            np.array([2.5, -1.0, 0.4]))
            chain = replace(robot.mdh, base_fixed=frame).to_chain()
            jacobians.append(fold_base_jacobian(chain, chain.table.nominal(),
                                                pin.SE3.Identity()))
        assert np.abs(jacobians[0]).max() < 10.0
        np.testing.assert_allclose(jacobians[0], jacobians[1], atol=1e-5)
