"""Compliances used at another payload than the calibration's (review r224 M1): the
prediction rests on the URDF's link masses, which a calibration at one payload cannot
check; fk, ik and correct warn with D, the tip's displacement between the deflections under
the two payloads, and the error a 10 % mass error would give (0.1 D).

The truth is built outside calibkit's torque model: an IRB 6600, every chain parameter 1 mm /
1 mrad off, its links 10 % heavier than its URDF says (tests.helpers.calibrated_urdf_torques
with mass_scale 1.1: Pinocchio on the calibrated URDF), joints 2 and 3 compliant, q_eff = q +
c tau(q_eff) solved by scipy; measured at 0 kg with 0.01 mm / 0.01 mrad noise."""

from __future__ import annotations

import dataclasses
import re
import warnings

import numpy as np
import pytest
from scipy.optimize import fsolve

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.cli import main
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.io.columns import pose_cells
from calibkit.kinematics.payload_transfer import payload_transfer
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb6600 as irb6600_spec
from calibkit.robots.registry import load_robot
from tests.helpers import calibrated_urdf_torques

SIGMA_M = 1e-5
MASS_SCALE = 1.1  # the truth's links against the URDF's
AT_USE = ComplianceSetup(150.0, (0.06, 0.04, 0.2))
NONE = ComplianceSetup()
TRANSFER = "is not the one the compliances were identified with"


def _compliances() -> np.ndarray:
    c = 1.0 / np.asarray(irb6600_spec.ASSUMED_STIFFNESS_NM_PER_RAD)
    c[[0, 3, 4, 5]] = 0.0
    return c


def _deflected(robot, values, compliances, joints, setup, mass_scale=1.0) -> np.ndarray:
    """Tip positions (n, 3) of commanded ``joints`` deflected by ``compliances`` under the
    Pinocchio torques of the robot at ``values`` (links' inertia times ``mass_scale``)."""
    deflected = _deflected_joints(robot, values, compliances, joints, setup, mass_scale)
    return ParametricModel(robot.chain, values).fk_batch(deflected)[0]


def _deflected_joints(robot, values, compliances, joints, setup, mass_scale=1.0
                      ) -> np.ndarray:
    """The consistent deflection x = q + c tau(x) of each commanded row of ``joints``, by
    scipy's fsolve on the Pinocchio torques of :func:`_deflected`."""
    torques = calibrated_urdf_torques(robot, values, setup, mass_scale)
    return np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                            xtol=1e-12) for q in joints])


@pytest.fixture(scope="module")
def calibrated():
    """(robot, the true chain values, the 0 kg calibration, 40 held-out joint rows)."""
    robot = load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(53)
    values = chain.table.nominal() + rng.normal(0.0, 1e-3, len(chain.table))
    training = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (50, chain.n_joints))
    deflected = _deflected_joints(robot, values, _compliances(), training, NONE, MASS_SCALE)
    data = ck.simulate_measurements(robot, deflected, values, sigma_position_m=SIGMA_M,
                                    sigma_rotation_rad=SIGMA_M, rng=rng)
    data = dataclasses.replace(data, joints=training)
    options = IdentifyOptions(model="complete", compliance=ComplianceOptions((2, 3), NONE))
    fit = ck.identify(robot, data, options, base_known=True)
    held_out = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (40, chain.n_joints))
    return robot, values, fit, held_out


def _transfer_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught
            if issubclass(w.category, CalibkitWarning) and TRANSFER in str(w.message)]


def test_the_warning_gives_d_and_a_mass_errors_share_of_it(calibrated):
    """At 150 kg, D from the warning (3 digits) and from payload_transfer equal the
    displacement computed with Pinocchio's torques and scipy's deflection (both with the
    calibrated compliances); the truth, 10 % heavier links, misses the predicted poses by
    e D / (1 + e) (e = 0.1: 0.091 D) to within 5 % (1.011 times), the warning's 0.1 D its bound."""
    robot, true_values, fit, held_out = calibrated
    c = fit.compliances
    assert c[1] / _compliances()[1] == pytest.approx(MASS_SCALE, rel=0.01)  # the absorbed e
    compliance = fit.joint_compliance(payload_mass_kg=AT_USE.payload_mass_kg,
                                      payload_com_tip_m=AT_USE.payload_com_tip_m)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        poses = ck.forward_kinematics(robot, held_out, fit.chain_values, compliance,
                                      covariance=fit.parameter_covariance)
    found = _transfer_warnings(caught)
    assert len(found) == 1, found
    independent = np.linalg.norm(
        _deflected(robot, fit.chain_values, c, held_out, AT_USE)
        - _deflected(robot, fit.chain_values, c, held_out, NONE), axis=1)
    rms, largest = np.sqrt(np.mean(independent ** 2)), independent.max()
    assert rms > 1e-3  # millimetres: the payload's deflection
    transfer = payload_transfer(robot.chain, fit.chain_values, compliance, held_out)
    assert transfer.rms_m == pytest.approx(rms, rel=1e-6)
    assert transfer.max_m == pytest.approx(largest, rel=1e-6)
    shown = re.search(r"D = (\S+) mm RMS \((\S+) max\)", found[0])
    assert float(shown.group(1)) == pytest.approx(rms * 1e3, rel=5e-3)
    assert float(shown.group(2)) == pytest.approx(largest * 1e3, rel=5e-3)
    assert "150 kg at (60, 40, 200) mm" in found[0] and "0 kg at (0, 0, 0) mm" in found[0]
    about = re.search(r"err the poses by about (\S+) mm beyond predicted_std_mm \((\S+) mm "
                      r"RMS\)", found[0])
    assert float(about.group(1)) == pytest.approx(0.1 * rms * 1e3, rel=5e-3)
    std = ck.predicted_position_std(robot, held_out, fit.chain_values,
                                    fit.parameter_covariance, compliance)
    assert float(about.group(2)) == pytest.approx(np.sqrt(np.mean(std ** 2)) * 1e3, rel=5e-3)
    assert "--validate-payload" in found[0]
    truth = _deflected(robot, true_values, _compliances(), held_out, AT_USE, MASS_SCALE)
    missed = np.linalg.norm(np.array([p.translation for p in poses]) - truth, axis=1)
    error = np.sqrt(np.mean(missed ** 2))
    expected = 0.1 / 1.1 * rms
    assert 0.95 * expected < error < 1.05 * expected, (error, expected)  # 1.011
    assert error < 0.1 * rms


def test_no_warning_at_the_calibrations_own_payload(calibrated):
    """The calibration's own set-up, and 0 kg stated: no payload-transfer warning from fk,
    ik or correct; D is None."""
    robot, _, fit, held_out = calibrated
    for compliance in (fit.joint_compliance(), fit.joint_compliance(payload_mass_kg=0.0)):
        assert payload_transfer(robot.chain, fit.chain_values, compliance, held_out) is None
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            poses = ck.forward_kinematics(robot, held_out[:5], fit.chain_values, compliance,
                                          covariance=fit.parameter_covariance)
            ck.inverse_kinematics(robot, poses[0], fit.chain_values, held_out[0], compliance)
            ck.correct(robot, fit.chain_values, poses, seeds=held_out[:5],
                       compliance=compliance, covariance=fit.parameter_covariance)
        assert not _transfer_warnings(caught)


def test_ik_and_correct_warn_without_a_covariance_against_0_02_mm(calibrated):
    """Without a covariance the predicted standard error compared with is 0.02 mm."""
    robot, _, fit, held_out = calibrated
    compliance = fit.joint_compliance(payload_mass_kg=AT_USE.payload_mass_kg,
                                      payload_com_tip_m=AT_USE.payload_com_tip_m)
    poses = ck.forward_kinematics(robot, held_out[:5], fit.chain_values, fit.joint_compliance())
    with pytest.warns(CalibkitWarning, match="0.02 mm \\(no covariance recorded\\)"):
        ck.inverse_kinematics(robot, poses[0], fit.chain_values, held_out[0], compliance)
    with pytest.warns(CalibkitWarning, match="err the targets by about"):
        ck.correct(robot, fit.chain_values, poses, seeds=held_out[:5], compliance=compliance)


def test_the_cli_warns_from_the_recorded_payload(calibrated, tmp_path, capsys):
    """fk and correct read the calibration's payload from parameters.json: --payload
    150,60,40,200 warns (the D of the library), --payload 0 does not."""
    robot, _, fit, held_out = calibrated
    fit.save(tmp_path / "cal")
    parameters = str(tmp_path / "cal" / "parameters.csv")
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in q) + "\n" for q in held_out))
    transfer = payload_transfer(robot.chain, fit.chain_values, fit.joint_compliance(
        payload_mass_kg=AT_USE.payload_mass_kg, payload_com_tip_m=AT_USE.payload_com_tip_m),
        held_out)
    for payload, warned in (("150,60,40,200", True), ("0", False)):
        capsys.readouterr()
        assert main(["fk", "--robot", "irb6600", "--parameters", parameters, "--joints",
                     str(joints), "--payload", payload, "--out",
                     str(tmp_path / "fk.csv")]) == 0
        err = capsys.readouterr().err
        assert (TRANSFER in err) is warned, err
        if warned:
            assert f"D = {transfer.rms_m * 1e3:.3g} mm RMS" in err
    poses = ck.forward_kinematics(robot, held_out[:4], fit.chain_values, fit.joint_compliance())
    targets = tmp_path / "targets.csv"
    targets.write_text("x,y,z,gx,gy,gz\n" + "".join(
        ",".join(repr(float(v)) for v in pose_cells(p)) + "\n" for p in poses))
    seeds = tmp_path / "seeds.csv"
    seeds.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in q) + "\n" for q in held_out[:4]))
    capsys.readouterr()
    assert main(["correct", "--robot", "irb6600", "--parameters", parameters, "--targets",
                 str(targets), "--seed-joints", str(seeds), "--payload", "150,60,40,200",
                 "--out", str(tmp_path / "corr.csv")]) == 0
    assert "err the targets by about" in capsys.readouterr().err

