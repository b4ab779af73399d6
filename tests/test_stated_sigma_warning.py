"""A fit leaving several times the position RMS that a stated sigma predicts (``--sigma-pos``
typed, ``sigma_position_m`` given, the file's sx, sy, sz) is warned of: a robot that deflects
under gravity identified without its compliances left 10 to 30 times the noise and nothing
was said, as the a-posteriori variance factor took it into the standard errors. Never for the
default sigma, which nobody stated."""

from __future__ import annotations

import json
import math
import warnings
from dataclasses import replace

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.io.measurements_csv import format_measurements
from calibkit.measurements import MeasurementKind
from calibkit.robots import irb120
from calibkit.simulation.measurements import simulate_measurements

SIGMA = 2e-5  # m: the tracker's 0.02 mm, stated
PAYLOAD = (0.5, (0.0, 0.0, 50.0))  # kg, mm in the tip frame
MARKERS = (0.06, 0.0, 0.025, -0.03, 0.052, 0.025, -0.03, -0.052, 0.025)  # m, tip frame
POSES = 50
STATED = "times the position RMS that `sigma_position_m` predicts"


@pytest.fixture(scope="module")
def robot():
    return ck.load_robot("irb120")


@pytest.fixture(scope="module")
def files(tmp_path_factory, robot):
    """Three markers on an IRB 120 whose joints deflect under a 0.5 kg payload (its
    stiffnesses), measured with 0.02 mm noise; written without and with the sigma columns."""
    setup = ComplianceSetup.from_mm(*PAYLOAD)
    space = ParameterSpace.build(robot.chain, (1, 2, 3), GravityTorques(robot, setup))
    values = space.table.nominal().copy()
    values[space.compliance_indices] = 1.0 / np.asarray(irb120.STIFFNESS_NM_PER_RAD)
    values[space.marker_start:] = MARKERS
    rng = np.random.default_rng(11)
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = rng.uniform(0.8 * lower, 0.8 * upper, (POSES, 6))
    data = simulate_measurements(space, values, joints, MeasurementKind.POSITION, SIGMA, 1.0,
                                 rng)
    folder = tmp_path_factory.mktemp("stated_sigma")
    (folder / "plain.csv").write_text(format_measurements(data, robot.chain, False))
    (folder / "sigmas.csv").write_text(format_measurements(data, robot.chain, True))
    return folder


def fit(robot, data, compliance=False, **options):
    """The calibration of ``data`` (base known: the data are in the robot frame) and its
    warnings, which it emits too."""
    setup = ComplianceSetup.from_mm(*PAYLOAD)
    options = IdentifyOptions(model="thesis", compliance=ComplianceOptions(
        "all" if compliance else "none", setup if compliance else ComplianceSetup()),
        **options)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        calibration = ck.identify(robot, data, options, base_known=True)
    emitted = [str(w.message) for w in caught if issubclass(w.category, ck.CalibkitWarning)]
    assert emitted == list(calibration.warnings)
    return calibration


def stated_warnings(calibration):
    return [w for w in calibration.warnings if "times the position RMS that" in w]


def test_a_stated_sigma_warns_of_the_compliance_the_fit_lacks(robot, files):
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA)
    assert data.sigmas_stated and not data.sigmas_from_file
    calibration = fit(robot, data)
    result = calibration.result
    # independently: the training RMS of the calibrated markers, and what equal sigmas
    # leave after fitting p parameters, sigma sqrt(3 (rows - p) / rows)
    training_mm = calibration.rms(data)["position_mm"]
    rows, p = 9 * POSES, len(result.free)
    predicted_mm = SIGMA * np.sqrt(3.0 * (rows - p) / rows) * 1e3
    ratio = training_mm / predicted_mm
    assert 10.0 < ratio < 30.0  # the gravity deflection the geometric model cannot take
    assert result.model_error.ratio == pytest.approx(ratio, rel=1e-6)
    found = stated_warnings(calibration)
    assert found == [result.stated_sigma_warning]
    assert found[0].startswith(f"the fit leaves {ratio:.3g} {STATED} ({training_mm:.4g} "
                               f"against {predicted_mm:.3g} mm): the model misses an error "
                               "(joint compliance under gravity or a payload, which the "
                               "model leaves out: `compliance`, `payload_mass_kg`; a joint's "
                               "scale error (a gear ratio, a track's pitch): `joint_gains`; "
                               "backlash; "
                               "an outlier) or the "
                               "stated sigma is understated; the standard errors are scaled "
                               "by the fit")
    # no other warning of the same residual
    assert result.large_residual_warning is None and result.understated_sigmas_warning is None
    block = calibration.summary()["model_error"]
    assert block["sigmas_stated"] is True and block["sigmas_from_file"] is False


def test_the_same_data_with_their_compliances_are_not_warned_of(robot, files):
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA)
    calibration = fit(robot, data, compliance=True)
    assert calibration.result.model_error.ratio < 1.5  # the deflection is modelled
    assert stated_warnings(calibration) == []


def test_the_default_sigma_is_not_warned_of(robot, files):
    data = ck.read_measurements(files / "plain.csv", robot)  # 0.05 mm that nobody stated
    assert not data.sigmas_stated
    calibration = fit(robot, data)
    assert calibration.result.model_error.ratio > 3.0  # would warn, were it stated
    assert stated_warnings(calibration) == []
    assert calibration.summary()["model_error"]["sigmas_stated"] is False


def test_the_file_sigmas_a_priori_keep_their_own_warning(robot, files):
    data = ck.read_measurements(files / "sigmas.csv", robot)
    assert data.sigmas_stated and data.sigmas_from_file
    calibration = fit(robot, data)
    result = calibration.result
    assert result.understated_sigmas_warning in calibration.warnings
    assert result.stated_sigma_warning is None and stated_warnings(calibration) == []
    # a-posteriori the standard errors are scaled by the fit: the file's sigmas are named
    posterior = fit(robot, data, variance_factor="a-posteriori")
    found = stated_warnings(posterior)
    assert len(found) == 1 and "position RMS that the file's sigmas (sx, sy, sz) predict" \
        in found[0] and found[0].endswith("the standard errors are scaled by the fit")
    assert posterior.result.understated_sigmas_warning is None


def test_a_stated_sigma_taken_a_priori_says_the_standard_errors_are_too_small(robot, files):
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA)
    calibration = fit(robot, data, variance_factor="a-priori")
    found = stated_warnings(calibration)
    # what the fit leaves per point beyond the noise: sqrt(training^2 - noise^2), from the
    # summary's RMS (review r223b: a model error's share, which no standard error carries)
    block = calibration.summary()["model_error"]
    beyond = math.sqrt(block["training_position_rms_mm"] ** 2
                       - block["noise_predicted_position_rms_mm"] ** 2)
    assert len(found) == 1 and found[0].endswith(
        "an understated sigma leaves the standard errors, which take the sigmas as they are, "
        "too small by about that factor: state the instrument's sigmas, or let the fit "
        "estimate them (`variance_factor` a-posteriori); a model error leaves about "
        f"{beyond:.3g} mm per point beyond the noise, which no standard error carries (fk's "
        "and correct's new_measurement_std_mm does)"), found


def test_the_poses_a_robust_loss_resisted_are_not_warned_of(robot, files):
    """A 3 mm blunder in the compliant fit: least squares leaves it in the RMS (and warns),
    huber resists it, and the RMS without it is the noise."""
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA)
    positions = np.array(data.positions)
    positions[7, 0, 0] += 3e-3
    blundered = replace(data, positions=positions)
    plain = fit(robot, blundered, compliance=True)
    assert len(stated_warnings(plain)) == 1
    robust = fit(robot, blundered, compliance=True, solver=SolverSettings(loss="huber"))
    assert robust.result.model_error.left_out_lines == (data.line_numbers[7],)
    assert robust.result.model_error.ratio < 1.5 and stated_warnings(robust) == []


def cli_identify(files, tmp_path, capsys, *extra):
    status = main(["identify", "--robot", "irb120", "--base-known", "--no-report",
                   "--measurements", str(files / "plain.csv"), "--out", str(tmp_path / "run"),
                   *extra])
    err = capsys.readouterr().err
    assert status == 0, err
    return err, json.loads((tmp_path / "run" / "summary.json").read_text())


def test_typing_sigma_pos_gives_the_warning_on_stderr(files, tmp_path, capsys):
    err, summary = cli_identify(files, tmp_path, capsys, "--sigma-pos", "0.02")
    lines = [line for line in err.splitlines() if "times the position RMS that" in line]
    block = summary["model_error"]
    assert len(lines) == 1 and lines[0].startswith(
        f"warning: the fit leaves {block['ratio']:.3g} times the position RMS that "
        f"--sigma-pos predicts ({block['training_position_rms_mm']:.4g} against "
        f"{block['noise_predicted_position_rms_mm']:.3g} mm): the model misses an error "
        "(joint compliance under gravity or a payload, which the model leaves out: "
        "--compliance, --payload; a joint's scale error (a gear ratio, a track's pitch): "
        "--joint-gains; backlash; an outlier)")
    assert block["sigmas_stated"] is True
    # summary.json and report.html say it as the terminal does: the options' flags, not
    # the API's argument names (review r216 finding 4)
    written = [w for w in summary["warnings"] if "times the position RMS that" in w]
    assert written == [lines[0].removeprefix("warning: ")]
    assert main(["identify", "--robot", "irb120", "--base-known", "--measurements",
                 str(files / "plain.csv"), "--sigma-pos", "0.02", "--out",
                 str(tmp_path / "reported")]) == 0
    report = (tmp_path / "reported" / "report.html").read_text()
    assert "--sigma-pos predicts" in report and "sigma_position_m" not in report
    assert not any("`" in w for w in summary["warnings"])


def test_not_typing_sigma_pos_gives_none(files, tmp_path, capsys):
    err, summary = cli_identify(files, tmp_path, capsys)
    assert "times the position RMS that" not in err
    assert summary["model_error"]["sigmas_stated"] is False
    assert summary["model_error"]["ratio"] > 3.0


def test_calibrate_passes_the_typed_sigma_on(files, tmp_path, capsys):
    status = main(["calibrate", "--robot", "irb120", "--base-known", "--no-report",
                   "--measurements", str(files / "plain.csv"), "--select", "40",
                   "--sigma-pos", "0.02", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert status == 0, err
    assert sum("--sigma-pos predicts" in line for line in err.splitlines()) == 1


def test_every_model_error_warning_names_the_gravity_deflection_it_may_miss(robot, files):
    """The deflection the fit may get wrong goes into whichever warning speaks (compliance
    review): without compliances, the deflection itself, also past 30 and 100 times the
    noise (an IRB 6600 at its payload left 300 times, and the warnings named blunders, units
    and frames only); with compliances but no payload stated, that payload; with one, its
    mass and the link masses."""
    from calibkit.identification.identify import gravity_cause

    missing = "joint compliance under gravity or a payload, which the model leaves out"
    unstated = "a payload on the robot that `payload_mass_kg` does not state"
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA / 2.5)
    large = fit(robot, data).result
    assert 30.0 < large.model_error.ratio <= 100.0 and missing in large.large_residual_warning
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA / 10)
    gross = fit(robot, data).result
    assert gross.model_error.ratio > 100.0 and missing in gross.model_error.gross_warning
    sigmas = fit(robot, ck.read_measurements(files / "sigmas.csv", robot)).result
    assert missing in sigmas.understated_sigmas_warning
    # compliances identified with the links' weight alone, the payload on the robot unstated
    data = ck.read_measurements(files / "plain.csv", robot, sigma_position_m=SIGMA / 4)
    unpaid = ck.identify(robot, data, IdentifyOptions(model="thesis", compliance=(
        ComplianceOptions("all", ComplianceSetup()))), base_known=True, warn=False).result
    assert unpaid.model_error.ratio > 3.0 and unstated in unpaid.stated_sigma_warning
    assert missing not in unpaid.stated_sigma_warning
    stated = ParameterSpace.build(robot.chain, (), GravityTorques(
        robot, ComplianceSetup.from_mm(*PAYLOAD)))
    assert gravity_cause(stated).startswith("a payload mass or centre of mass other than")
    assert gravity_cause(ParameterSpace.build(robot.chain)) .startswith(missing)
