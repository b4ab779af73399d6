"""Held-out poses measured with another payload than the identification's (identify's
``--validate-payload``, the API's ``validation_payload_mass_kg``): a second payload session,
the natural check of a compliance calibration, validated under the payload it carried
(review r222 MEDIUM-2: a 25 kg session of a 60 kg calibration validated at 1.64 mm under the
identification's payload, its noise floor 0.025 mm, with a warning that blamed the data or
the model).

The truth is built outside calibkit's torque model: an IRB 6600, every chain parameter
1 mm / 1 mrad off, its joints deflecting under the torques of its own calibrated URDF read by
Pinocchio (tests.helpers.calibrated_urdf_torques) with each session's payload, q_eff = q +
c tau(q_eff) by scipy's root finder; measured in the robot frame with 0.01 mm / 0.01 mrad
noise. Session A (175 kg) is identified on, session B (60 kg, its centre of mass elsewhere)
held out."""

from __future__ import annotations

import dataclasses
import json
import math
import warnings

import numpy as np
import pytest
from scipy.optimize import fsolve

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.cli import main
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.io.measurements_csv import format_measurements
from calibkit.robots import irb6600 as irb6600_spec
from calibkit.robots.registry import load_robot
from tests.helpers import calibrated_urdf_torques

SIGMA_M = 1e-5  # per axis (m); rotations 1e-5 rad
# the sessions' payloads: mass (kg), centre of mass in the tip frame (mm)
# both off joint 6's axis: a payload on it loads joint 6 with nothing, c6 is then not
# identified, and a held-out session off the axis misses by c6's deflection (0.07 mrad)
SESSION_A = (175.0, (60.0, 40.0, 200.0))
SESSION_B = (60.0, (-80.0, 40.0, 120.0))
# a 3-D norm's RMS of the noise alone (mm)
NOISE_NORM_MM = math.sqrt(3.0) * SIGMA_M * 1e3


def _setup(session) -> ComplianceSetup:
    mass, com_mm = session
    return ComplianceSetup(mass, tuple(v * 1e-3 for v in com_mm))


@pytest.fixture(scope="module")
def sessions():
    """(robot, 50 training poses measured at A, 60 held-out poses measured at B)."""
    robot = load_robot("irb6600")
    chain = robot.chain
    rng = np.random.default_rng(31)
    values = chain.table.nominal() + rng.normal(0.0, 1e-3, len(chain.table))
    compliances = 1.0 / np.asarray(irb6600_spec.ASSUMED_STIFFNESS_NM_PER_RAD)

    def measured(joints, session):
        torques = calibrated_urdf_torques(robot, values, _setup(session))
        deflected = np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                                     xtol=1e-12) for q in joints])
        data = ck.simulate_measurements(robot, deflected, values, sigma_position_m=SIGMA_M,
                                        sigma_rotation_rad=SIGMA_M, rng=rng)
        return dataclasses.replace(data, joints=np.array(joints))

    training = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (50, chain.n_joints))
    held_out = rng.uniform(0.8 * chain.lower, 0.8 * chain.upper, (60, chain.n_joints))
    return robot, measured(training, SESSION_A), measured(held_out, SESSION_B)


def _options() -> IdentifyOptions:
    mass, com_mm = SESSION_A
    return IdentifyOptions(model="complete", compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(mass, com_mm)))


def _fit(sessions, **payload):
    robot, training, held_out = sessions
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fit = ck.identify(robot, training, _options(), base_known=True, validation=held_out,
                          **payload)
    return fit, [str(w.message) for w in caught if issubclass(w.category, CalibkitWarning)]


def _session_b_payload():
    mass, com_mm = SESSION_B
    return {"validation_payload_mass_kg": mass,
            "validation_payload_com_tip_m": tuple(v * 1e-3 for v in com_mm)}


def test_held_out_poses_validate_at_the_noise_under_the_payload_they_carried(sessions):
    """Validated under session B's payload, the calibration is at the noise of the held-out
    poses; under the identification's payload it misses by far more, and the warning names
    the other payload among its causes (the API's argument names)."""
    stated, stated_warnings = _fit(sessions, **_session_b_payload())
    rms = stated.validation_rms()["position_mm"]
    assert 0.8 * NOISE_NORM_MM < rms < 1.3 * NOISE_NORM_MM, rms
    assert stated.validation_outliers is not None and not stated.validation_outliers.lines
    assert not [w for w in stated_warnings if "generalise" in w], stated_warnings

    assumed, assumed_warnings = _fit(sessions)
    wrong = assumed.validation_rms()["position_mm"]
    assert wrong > 10 * NOISE_NORM_MM, wrong
    # the fit is the same: only the held-out poses' payload differs
    np.testing.assert_array_equal(stated.values, assumed.values)
    generalise = [w for w in assumed_warnings if "does not generalise" in w]
    assert len(generalise) == 1, assumed_warnings
    assert ("or they carried a payload other than `payload_mass_kg` (175 kg), which the "
            "compliances deflect them under: state theirs (`validation_payload_mass_kg`)"
            ) in generalise[0], generalise[0]


def test_a_wrong_stated_payload_is_named_as_a_cause(sessions):
    """A payload stated for the held-out poses that is not theirs (nor the
    identification's): the warning names the stated one."""
    fit, caught = _fit(sessions, validation_payload_mass_kg=100.0,
                       validation_payload_com_tip_m=(0.0, 0.0, 0.05))
    assert fit.validation_rms()["position_mm"] > 10 * NOISE_NORM_MM
    generalise = [w for w in caught if "does not generalise" in w]
    assert len(generalise) == 1, caught
    assert ("or they carried a payload other than the `validation_payload_mass_kg` stated "
            "for them (100 kg)") in generalise[0], generalise[0]


def _write(tmp_path, sessions):
    robot, training, held_out = sessions
    a, b = tmp_path / "session_a.csv", tmp_path / "session_b.csv"
    a.write_text(format_measurements(training, robot.chain))
    b.write_text(format_measurements(held_out, robot.chain))
    return a, b


def _identify(tmp_path, a, b, extra, out="out"):
    mass, com_mm = SESSION_A
    return main(["identify", "--robot", "irb6600", "--measurements", str(a), "--validate",
                 str(b), "--base-known", "--model", "complete", "--compliance", "all",
                 "--payload", f"{mass:g},{','.join(f'{v:g}' for v in com_mm)}",
                 "--sigma-pos", "0.01", "--sigma-rot", "0.01", *extra,
                 "--out", str(tmp_path / out)])


def test_identify_records_the_validation_payload(sessions, tmp_path, capsys):
    """--validate-payload: summary.json's rms_after, its extrapolation records and its
    validation_payload are those of the held-out poses' payload, and the report says it;
    without it, the identification's payload is recorded as not stated, and the warning
    names --payload and --validate-payload."""
    a, b = _write(tmp_path, sessions)
    mass, com_mm = SESSION_B
    assert _identify(tmp_path, a, b, ["--validate-payload",
                                      f"{mass:g},{','.join(f'{v:g}' for v in com_mm)}"]) == 0
    assert "does not generalise" not in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["validation_payload"] == {"mass_kg": mass, "com_tip_mm": list(com_mm),
                                             "stated": True}
    after = summary["rms_after"]["position_mm"]
    assert 0.8 * NOISE_NORM_MM < after < 1.3 * NOISE_NORM_MM, after
    errors = np.array(summary["extrapolation"]["validation_error_mm"])
    assert math.sqrt(np.mean(errors ** 2)) == pytest.approx(after, rel=1e-9)
    assert summary["extrapolation"]["in_range"]["rms_after"]["position_mm"] == \
        pytest.approx(after, rel=1e-9)
    assert summary["validation_outliers"]["generalises"] is True
    report = (tmp_path / "out" / "report.html").read_text()
    assert (f"Held-out poses evaluated with a payload of {mass:g} kg at "
            f"{', '.join(f'{v:g}' for v in com_mm)} mm in the tip frame (stated for them)"
            ) in report

    assert _identify(tmp_path, a, b, ["--no-report"], out="assumed") == 0
    err = capsys.readouterr().err
    assumed = json.loads((tmp_path / "assumed" / "summary.json").read_text())
    assert assumed["validation_payload"] == {"mass_kg": SESSION_A[0],
                                             "com_tip_mm": list(SESSION_A[1]),
                                             "stated": False}
    assert assumed["rms_after"]["position_mm"] > 10 * NOISE_NORM_MM
    line = next(x for x in err.splitlines() if "does not generalise" in x)
    assert ("or they carried a payload other than --payload (175 kg), which the compliances "
            "deflect them under: state theirs (--validate-payload)") in line, line
    assert any("--validate-payload" in w for w in assumed["warnings"])


@pytest.mark.parametrize("extra, message", [
    (["--compliance", "all", "--payload", "175", "--validate-payload", "60"],
     "error: --validate-payload states the payload the held-out poses (--validate) were "
     "measured with: without them it has no effect"),
    (["--validate", "B", "--validate-payload", "60"],
     "error: --validate-payload states the payload the held-out poses were measured with, "
     "for the compliances' deflection: without --compliance"),
    (["--compliance", "all", "--validate", "B", "--validate-payload", "60,1"],
     "error: --validate-payload must be KG or KG,X,Y,Z (mass >= 0 in kg, centre of mass in "
     "the tip frame in mm), got '60,1'"),
    (["--compliance", "all", "--validate", "B", "--validate-payload", "-3"],
     "error: --validate-payload must be KG or KG,X,Y,Z"),
    (["--compliance", "all", "--validate", "B", "--validate-payload", "20000"],
     "error: --validate-payload must be"),
])
def test_bad_validation_payloads_are_one_error_line(sessions, tmp_path, capsys, extra,
                                                    message):
    """--validate-payload without --validate, without --compliance, or not a payload: exit
    2, one error line, nothing written."""
    a, b = _write(tmp_path, sessions)
    args = ["identify", "--robot", "irb6600", "--measurements", str(a), "--base-known",
            "--no-report",
            *[str(b) if x == "B" else x for x in extra], "--out", str(tmp_path / "out")]
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(message), err
    assert not (tmp_path / "out").exists()


def test_the_api_refuses_a_validation_payload_it_cannot_use(sessions):
    robot, training, held_out = sessions
    with pytest.raises(InputError, match="without them it has no effect"):
        ck.identify(robot, training, _options(), base_known=True,
                    validation_payload_mass_kg=60.0)
    with pytest.raises(InputError, match="without `compliance`"):
        ck.identify(robot, training, IdentifyOptions(model="complete"), base_known=True,
                    validation=held_out, validation_payload_mass_kg=60.0)
    with pytest.raises(InvalidOption, match="validation_payload_com_tip_m"):
        ck.identify(robot, training, _options(), base_known=True, validation=held_out,
                    validation_payload_com_tip_m=(0.0, 0.0, 0.1))
    with pytest.raises(InvalidOption, match="validation_payload_mass_kg"):
        ck.identify(robot, training, _options(), base_known=True, validation=held_out,
                    validation_payload_mass_kg=-1.0)


def test_rms_of_other_data_under_the_payload_they_carried(sessions):
    """Calibration.rms of session B's poses, with their payload stated: at the noise, and
    the same as those poses' validation RMS under it; without it, the identification's
    payload deflects them, far past the noise (it had no way to state theirs)."""
    _, _, held_out = sessions
    stated, _ = _fit(sessions, **_session_b_payload())
    payload = _session_b_payload()
    fit, _ = _fit(sessions)
    rms = fit.rms(held_out, payload_mass_kg=payload["validation_payload_mass_kg"],
                  payload_com_tip_m=payload["validation_payload_com_tip_m"])
    assert 0.8 * NOISE_NORM_MM < rms["position_mm"] < 1.3 * NOISE_NORM_MM, rms
    np.testing.assert_allclose(rms["position_mm"], stated.validation_rms()["position_mm"],
                               rtol=1e-9)
    assert fit.rms(held_out)["position_mm"] > 10 * NOISE_NORM_MM


def test_rms_refuses_a_payload_it_cannot_use(sessions):
    robot, training, held_out = sessions
    fit, _ = _fit(sessions)
    with pytest.raises(InvalidOption, match="payload_com_tip_m"):
        fit.rms(held_out, payload_com_tip_m=(0.0, 0.0, 0.1))
    with pytest.raises(InvalidOption, match="payload_mass_kg"):
        fit.rms(held_out, payload_mass_kg=-1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibkitWarning)
        rigid = ck.identify(robot, training, IdentifyOptions(model="complete"),
                            base_known=True)
    with pytest.raises(InvalidOption, match="geometric calibration"):
        rigid.rms(held_out, payload_mass_kg=60.0)
