"""Joint gains (since 0.2.26): each joint's scale error k_j, the joint moving (1 + k_j) q_j for
commanded q_j, identified beside the geometry (``IdentifyOptions(joint_gains=...)``,
``--joint-gains``), written as gain1..gainN rows in ppm.

The truths are plain Pinocchio: the robot's URDF with every joint origin moved (1 mm,
1 mrad), evaluated by Pinocchio's own forward kinematics at (1 + k) q, never calibkit's
model; derivatives against central differences.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main as cli_main
from calibkit.dynamics.gravity import GravityTorques
from calibkit.errors import InputError
from calibkit.identification.identify import identify
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.stepwise import forward_selection
from calibkit.io.parameters_csv import read_joint_gains, read_parameters
from tests.helpers import track_arm_urdf

TRUE_GAINS = np.array([400e-6, -300e-6, 250e-6, 600e-6, -500e-6, 800e-6])
NOISE = (2e-5, 1e-4)  # m, rad


def _perturbed(text: str, seed: int) -> str:
    """Every joint origin of the URDF ``text`` moved by 1 mm and 1 mrad (normal)."""
    rng = np.random.default_rng(seed)

    def joint(match):
        def origin(o):
            xyz = np.array([float(v) for v in o.group(1).split()]) + rng.normal(0, 1e-3, 3)
            rpy = np.array([float(v) for v in o.group(2).split()]) + rng.normal(0, 1e-3, 3)
            return (f'<origin xyz="{" ".join(str(float(v)) for v in xyz)}" '
                    f'rpy="{" ".join(str(float(v)) for v in rpy)}"')
        return re.sub(r'<origin xyz="([^"]*)" rpy="([^"]*)"', origin, match.group(0), count=1)
    return re.sub(r"<joint .*?</joint>", joint, text, flags=re.S)


class _Truth:
    """A true robot in plain Pinocchio: frame ``tip`` at the joints (1 + gains) q."""

    def __init__(self, urdf_text: str, tip: str, gains: np.ndarray, seed: int = 0):
        self.model = pin.buildModelFromXML(_perturbed(urdf_text, seed))
        self.data = self.model.createData()
        self.tip = self.model.getFrameId(tip)
        self.gains = np.asarray(gains, dtype=float)

    def poses(self, q: np.ndarray) -> list[pin.SE3]:
        out = []
        for row in np.atleast_2d(q):
            pin.framesForwardKinematics(self.model, self.data, (1.0 + self.gains) * row)
            out.append(pin.SE3(self.data.oMf[self.tip]))
        return out

    def measured(self, q: np.ndarray, rng, noise=NOISE) -> ck.MeasurementSet:
        poses = self.poses(q)
        positions = np.array([p.translation for p in poses]) + rng.normal(0, noise[0],
                                                                           (len(q), 3))
        rotations = np.array([p.rotation @ pin.exp3(rng.normal(0, noise[1], 3))
                              for p in poses])
        return ck.MeasurementSet.from_arrays(q, positions, rotations,
                                             sigma_position_m=noise[0] or None,
                                             sigma_rotation_rad=noise[1] or None)


def _held_out_rms_m(truth: _Truth, calibration, q: np.ndarray) -> float:
    """Position RMS (m) of the calibrated model's fk, gains applied as the fit's space
    applies them, against the truth at joints ``q``."""
    space = calibration.result.space
    data = truth.measured(q, np.random.default_rng(99), noise=(0.0, 0.0))
    problem = CalibrationProblem(space, data)
    computed = problem.predict(calibration.result.estimate).positions[:, 0, :]
    return float(np.sqrt(np.mean(np.sum((computed - data.positions[:, 0, :]) ** 2, axis=1))))


@pytest.fixture(scope="module")
def robot():
    return ck.load_robot("irb6600")


@pytest.fixture(scope="module")
def campaign(robot):
    """60 identification and 40 held-out poses of one plain-Pinocchio IRB 6600 with gains."""
    truth = _Truth(robot.urdf_path.read_text(), "L", TRUE_GAINS)
    rng = np.random.default_rng(3)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (60, 6))
    return truth, truth.measured(q, rng), rng.uniform(lower, upper, (40, 6))


@pytest.fixture(scope="module")
def fits(robot, campaign):
    _, data, _ = campaign
    out = {}
    for gains in ("all", "none"):
        options = ck.IdentifyOptions(model="complete", joint_gains=gains)
        # without gains the model error; with them, that the URDF alone cannot hold them
        with pytest.warns(ck.CalibkitWarning, match=None if gains == "none" else
                          URDF_GAP_WARNING) as caught:
            out[gains] = ck.identify(robot, data, options, base_known=True)
        if gains == "all":  # that one only
            assert len(caught) == 1, [str(w.message) for w in caught]
    return out


URDF_GAP_WARNING = "calibrated.urdf cannot hold the joint gains"


@pytest.mark.parametrize("compliant", [False, True])
def test_gain_columns_are_central_differences(robot, compliant):
    """d residual / d gain_j (and, with compliance, d / d c_j of the deflection of the moved
    joints) against central differences, at gains of +-500 ppm and compliances of
    1-4 urad/Nm under 150 kg: agree to 1e-6 of the column."""
    rng = np.random.default_rng(1)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (7, 6))
    data = ck.MeasurementSet.from_arrays(q, rng.normal(0, 1, (7, 3)),
                                         np.repeat(np.eye(3)[None], 7, axis=0))
    gravity = GravityTorques(robot, ck.ComplianceSetup(payload_mass_kg=150.0)) \
        if compliant else None
    space = ParameterSpace.build(robot.chain, (), gravity, joint_gains=True)
    problem = CalibrationProblem(space, data)
    values = space.table.nominal() + rng.normal(0, 1e-3, len(space.table))
    values[space.gain_indices] = rng.normal(0, 5e-4, 6)
    columns = list(space.gain_indices)
    if compliant:
        values[space.compliance_indices] = rng.uniform(1e-6, 4e-6, 6)
        columns += list(space.compliance_indices[1:5])  # c1, c6: no torque, a zero column
    _, jacobian = problem.residuals(values, True)
    for c in columns:
        h = 1e-7 if c in space.gain_indices else 1e-9
        up, down = values.copy(), values.copy()
        up[c] += h
        down[c] -= h
        central = (problem.residuals(up)[0] - problem.residuals(down)[0]) / (2 * h)
        assert np.abs(central).max() > 1e-3
        np.testing.assert_allclose(jacobian[:, c], central, rtol=0,
                                   atol=1e-6 * np.abs(central).max())


def test_the_gains_of_a_plain_pinocchio_irb6600_are_recovered(robot, campaign, fits):
    """Each gain within 4 of its standard errors of the truth (a false failure 6e-5 per gain
    for an honest standard error), and the standard errors honest on the whole: the
    normalised squared errors sum to a chi-square of 6 below its 99.99 % point (27.9).
    The gains take what the geometric model leaves: held-out positions within 0.05 mm of
    the truth (noise 0.02 mm per axis), the same fit without gains over 0.5 mm."""
    truth, _, q_held = campaign
    result = fits["all"].result
    space = result.space
    assert [space.table[i].name for i in space.gain_indices] == [f"gain{k}" for k in
                                                                  range(1, 7)]
    assert all(i in result.free for i in space.gain_indices)
    z = (space.gain_values(result.estimate) - TRUE_GAINS) / result.std_error[space.gain_indices]
    assert np.all(np.abs(z) < 4.0)
    assert float(np.sum(z ** 2)) < 27.9
    assert _held_out_rms_m(truth, fits["all"], q_held) < 5e-5
    assert _held_out_rms_m(truth, fits["none"], q_held) > 5e-4


def test_the_fit_without_gains_names_them_among_the_missed_errors(fits):
    """The geometric fit of gained data leaves a model error whose warning names
    `joint_gains`; the fit with them states no such error."""
    warned = [w for w in fits["none"].warnings if "times the position RMS" in w]
    assert warned and "a joint's scale error (a gear ratio, a track's pitch): `joint_gains`" \
        in warned[0]
    assert not [w for w in fits["all"].warnings if "times the position RMS" in w]


def test_a_joint_held_at_one_value_names_its_gain_among_those_not_identifiable(
        robot, campaign):
    """Joint 6 at 0.3 rad in every pose: its gain moves the tip as its offset does (the
    column is 0.3 times theta6's), so the rank-deficient design names gain6 beside the
    geometric parameters joint 6 no longer separates, and the joint; the same poses with
    only joints 1-5's gains name no gain."""
    truth, _, _ = campaign
    rng = np.random.default_rng(8)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (40, 6))
    q[:, 5] = 0.3
    data = truth.measured(q, rng)
    for gains, named in (("all", True), ("J1,J2,J3,J4,J5", False)):
        with pytest.raises(ck.RankDeficient, match="joint 6 barely moves") as caught:
            ck.identify(robot, data, ck.IdentifyOptions(model="complete", joint_gains=gains),
                        base_known=True)
        listed = str(caught.value).split(" cannot be identified")[0]
        assert ("gain6" in listed) is named and "theta5" in listed
        assert not re.search(r"gain[1-5]", listed)


def test_chosen_joints_only_are_candidates(robot, campaign):
    """``joint_gains="J1,J6"``: gain1 and gain6 identified, the others not in the model
    (-) and 0."""
    _, data, _ = campaign
    with pytest.warns(ck.CalibkitWarning):  # gains 2-5 left out: a model error
        fit = ck.identify(robot, data, ck.IdentifyOptions(model="complete",
                                                          joint_gains="J1,J6"),
                          base_known=True)
    status = dict(zip(fit.result.space.table.names, fit.result.status()))
    assert [status[f"gain{k}"] for k in range(1, 7)] == ["I", "-", "-", "-", "-", "I"]
    assert fit.result.estimate[fit.result.space.table.index("gain3")] == 0.0
    # the URDF's note (summary.json's calibrated_urdf.joint_gains_left_out) lists those two
    note = fit.joint_gains_in_urdf_note()
    assert note is not None and re.findall(r"gain(\d) [-0-9.e]+ ppm", note) == ["1", "6"]
    # the library's own identify, from the nominal start: the same candidates
    low_level = identify(robot.chain, data, ck.IdentifyOptions(model="complete",
                                                               joint_gains="J1,J6"))
    assert [low_level.status()[low_level.space.table.index(f"gain{k}")]
            for k in range(1, 7)] == ["I", "-", "-", "-", "-", "I"]
    with pytest.raises(ck.InvalidOption, match="joint_gains"):
        ck.IdentifyOptions(joint_gains="J0")
    with pytest.raises(ck.InvalidOption, match="joint numbers 1..6"):
        ck.identify(robot, data, ck.IdentifyOptions(joint_gains="J7"), base_known=True)


def test_a_track_scale_error_is_taken_by_its_gain(tmp_path):
    """Review r225 arms M2: a 6 m track 0.05 % long (3 mm at its end) left 0.85 mm after
    the complete fit. With its gain the track's 500 ppm come back within 4 standard errors
    and the held-out positions within 0.05 mm of the truth; without, over 0.3 mm."""
    path = tmp_path / "track.urdf"
    text = track_arm_urdf(6.0)
    path.write_text(text)
    robot = ck.load_robot(str(path), base="world", tip="tool")
    gains = np.zeros(7)
    gains[0] = 5e-4
    truth = _Truth(text, "tool", gains, seed=4)
    rng = np.random.default_rng(5)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (80, 7))
    q_held = rng.uniform(lower, upper, (40, 7))
    data = truth.measured(q, rng)
    with pytest.warns(ck.CalibkitWarning, match=URDF_GAP_WARNING):  # 3 mm along the track
        with_gain = ck.identify(robot, data, ck.IdentifyOptions(model="complete",
                                                                joint_gains="J1"),
                                base_known=True)
    with pytest.warns(ck.CalibkitWarning):
        without = ck.identify(robot, data, ck.IdentifyOptions(model="complete"),
                              base_known=True)
    result = with_gain.result
    index = result.space.table.index("gain1")
    assert index in result.free
    assert abs(result.estimate[index] - 5e-4) < 4 * result.std_error[index]
    assert result.std_error[index] < 2e-5  # 20 ppm: the fit sees the track's scale
    assert _held_out_rms_m(truth, with_gain, q_held) < 5e-5
    assert _held_out_rms_m(truth, without, q_held) > 3e-4


def test_the_files_carry_the_gains_in_ppm(robot, campaign, fits, tmp_path):
    """parameters.csv: rows gain1..gain6, unit ppm, identified and deviation the estimate
    times 1e6, std_error the standard error times 1e6, status I; parameters.json's
    joint_gains block the same values; summary.json's joint_gains the value, the standard
    error and the largest joint error |k| max|q| (mrad), computed here from the data;
    read_joint_gains reads them back, and read_parameters the same chain values as from a
    file without the rows."""
    _, data, _ = campaign
    calibration = fits["all"]
    calibration.save(tmp_path / "run")
    result = calibration.result
    gains = result.space.gain_values(result.estimate)
    std = result.std_error[result.space.gain_indices]
    rows = {line.split(",")[0]: line.split(",") for line in
            (tmp_path / "run" / "parameters.csv").read_text().splitlines()[1:]}
    for k in range(6):
        name, unit, nominal, identified, deviation, std_error, status = rows[f"gain{k + 1}"]
        assert (unit, float(nominal), status) == ("ppm", 0.0, "I")
        assert float(identified) == pytest.approx(gains[k] * 1e6, rel=1e-12)
        assert float(deviation) == pytest.approx(gains[k] * 1e6, rel=1e-12)
        assert float(std_error) == pytest.approx(std[k] * 1e6, rel=1e-12)
    record = json.loads((tmp_path / "run" / "parameters.json").read_text())
    assert record["joint_gains"]["unit"] == "ppm"
    assert [j["value"] for j in record["joint_gains"]["joints"]] == pytest.approx(gains * 1e6)
    assert "gain1" not in json.dumps(record["links"])
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    entries = summary["joint_gains"]["joints"]
    assert [e["value_ppm"] for e in entries] == pytest.approx(gains * 1e6)
    assert [e["std_error_ppm"] for e in entries] == pytest.approx(std * 1e6)
    largest = np.abs(gains) * np.abs(data.joints).max(axis=0) * 1e3
    assert [e["largest_joint_error"] for e in entries] == pytest.approx(largest)
    # the range the gain's effect grows over, in degrees for these revolute joints
    assert {e["commanded_range_unit"] for e in entries} == {"deg"}
    np.testing.assert_allclose([e["commanded_range"] for e in entries], np.degrees(
        np.stack([data.joints.min(axis=0), data.joints.max(axis=0)], axis=1)), rtol=1e-12)
    assert summary["settings"]["joint_gains"] == "all"
    read = read_joint_gains(tmp_path / "run" / "parameters.csv", robot.chain)
    assert read is not None and read.unidentified == ()
    np.testing.assert_allclose(read.values, gains, rtol=1e-12)
    np.testing.assert_allclose(read.std_errors, std, rtol=1e-12)
    chain_values = read_parameters(tmp_path / "run" / "parameters.csv", robot.chain.table)
    # the file's 17 significant digits: the values to a rounding
    np.testing.assert_allclose(chain_values, calibration.chain_values, rtol=1e-15, atol=0)


def _edited(tmp_path, robot, fits, edit) -> str:
    run = tmp_path / "edited"
    if not run.exists():
        fits["all"].save(run)
    text = (run / "parameters.csv").read_text()
    path = tmp_path / "hand.csv"
    path.write_text(edit(text))
    return str(path)


@pytest.mark.parametrize("edit, message", [
    (lambda t: re.sub(r"^gain3,ppm,.*\n", "", t, flags=re.M), "no row for gain3"),
    (lambda t: re.sub(r"^gain2,ppm,0,[^,]*", "gain2,ppm,0,200000", t, flags=re.M),
     "gain2 = 200000 ppm is no joint's scale error"),
    (lambda t: re.sub(r"^gain2,ppm", "gain2,rad", t, flags=re.M),
     "unit of gain2 should be 'ppm', got 'rad'"),
    (lambda t: t + "gain7,ppm,0,1,1,,I\n", "gain7 names joint 7, but the chain has joints 1..6"),
    (lambda t: t + "gain1,ppm,0,1,1,,I\n", "gain1 appears twice"),
])
def test_edited_gain_rows_are_refused_naming_the_line(robot, fits, tmp_path, edit, message):
    path = _edited(tmp_path, robot, fits, edit)
    with pytest.raises(InputError, match=re.escape(message)) as caught:
        read_parameters(path, robot.chain.table)
        read_joint_gains(path, robot.chain)
    assert caught.value.file == path


def test_the_command_line_identifies_gains_and_refuses_a_joint_past_the_chain(
        robot, campaign, fits, tmp_path, capsys):
    """``identify --joint-gains all --fix gain4 --set gain4=600`` (the true 600 ppm):
    gain4 kept at its start (status -), the other gains identified within 4 standard errors
    of the truth; ``--joint-gains J9`` and ``foo`` exit 2 with one line naming the option
    and no output folder."""
    _, data, _ = campaign
    measurements = tmp_path / "m.csv"
    ck.write_measurements(measurements, data, robot)
    code = cli_main(["identify", "--robot", "irb6600", "--measurements", str(measurements),
                     "--base-known", "--model", "complete", "--joint-gains", "all",
                     "--fix", "gain4", "--set", "gain4=600", "--no-report",
                     "--out", str(tmp_path / "cli")])
    assert code == 0
    rows = {line.split(",")[0]: line.split(",") for line in
            (tmp_path / "cli" / "parameters.csv").read_text().splitlines()[1:]}
    assert rows["gain4"][6] == "-" and float(rows["gain4"][3]) == pytest.approx(600.0)
    for k in (1, 2, 3, 5, 6):
        name, _, _, identified, _, std_error, status = rows[f"gain{k}"]
        assert status == "I"
        assert abs(float(identified) - TRUE_GAINS[k - 1] * 1e6) < 4 * float(std_error)
    capsys.readouterr()
    for given in ("J9", "foo"):
        code = cli_main(["identify", "--robot", "irb6600", "--measurements",
                         str(measurements), "--base-known", "--joint-gains", given,
                         "--out", str(tmp_path / f"bad{given}")])
        err = capsys.readouterr().err.strip().splitlines()
        assert code == 2 and len(err) == 1 and "--joint-gains" in err[0]
        assert "Traceback" not in err[0] and not (tmp_path / f"bad{given}").exists()


def test_press_adds_the_gains_where_they_lower_the_held_out_error(robot, campaign):
    """The PRESS selection grows the offsets model with the complete model's parameters and
    the gains: the gains of the plain-Pinocchio truth (250-800 ppm) lower the
    leave-one-pose-out error, so all six are added (the base model has none) and come out
    within 4 standard errors of the truth."""
    _, data, _ = campaign
    start = ParameterSpace.build(robot.chain, (), joint_gains=True).table.nominal()
    chosen = forward_selection(robot.chain, data, ck.IdentifyOptions(
        model="complete", joint_gains="all"), start, "offsets", "complete")
    assert {f"gain{k}" for k in range(1, 7)} <= set(chosen.added)
    result = chosen.result
    gains = result.space.gain_values(result.estimate)
    assert np.all(np.abs(gains - TRUE_GAINS) < 4 * result.std_error[result.space.gain_indices])


def test_the_identification_poses_largest_standard_error_includes_the_gains(
        robot, campaign, fits):
    """ParameterCovariance.identification_std_max_m (what the extrapolation warnings at use
    compare with) is the largest tool-point standard error over the identification poses
    through the whole covariance, gains included: the largest of predicted_position_std at
    those poses with the calibration's gains, to 1e-12 (without the gains' share it had been
    14 % larger here, so the warnings at use compared unlike with unlike)."""
    _, data, _ = campaign
    calibration = fits["all"]
    covariance = calibration.parameter_covariance
    at_poses = ck.predicted_position_std(robot, data.joints, calibration.chain_values,
                                         covariance, joint_gains=calibration.joint_gains())
    assert covariance.identification_std_max_m == pytest.approx(float(at_poses.max()),
                                                                rel=1e-12)


def test_the_complete_model_check_keeps_the_gains(robot, campaign):
    """A thesis fit with gains of data whose truth moves every joint origin in 6 dof: the
    complete model's check keeps the gains among its candidates, so it finds the complete
    model's 4 more parameters and the RMS they would leave (near the 0.03 mm of the noise,
    against 0.68 mm); without the gains among them its complete model had fewer parameters
    than the fit and the check, and its advice, were silently absent."""
    _, data, _ = campaign
    with pytest.warns(ck.CalibkitWarning):
        fit = ck.identify(robot, data, ck.IdentifyOptions(model="thesis", joint_gains="all"),
                          base_known=True)
    check = fit.complete_model_check
    assert check is not None and check.extra_parameters == 4
    assert check.predicted_position_rms_mm < 0.05 < 0.5 < check.training_position_rms_mm
    assert any("the complete model's 4 more parameters" in w for w in fit.warnings)


def test_the_selection_designs_for_the_gains_it_is_given(robot):
    """select_poses with ``joint_gains="all"``: the design's parameters are the model's and
    gain1..gain6, and its set has a larger O1 of that design (the criterion it maximises;
    singular values of the stacked weighted Jacobian, here by numpy's SVD) than the set
    designed without the gains; the settings record the gains (sel.json, calibrate's
    summary)."""
    rng = np.random.default_rng(11)
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = rng.uniform(lower, upper, (200, 6))
    with_gains = ck.select_poses(robot, joints, ck.SelectionSettings(count=30,
                                                                     joint_gains="all"))
    without = ck.select_poses(robot, joints, ck.SelectionSettings(count=30))
    names = with_gains.design.names
    assert [n for n in names if n.startswith("gain")] == [f"gain{k}" for k in range(1, 7)]
    assert not any(n.startswith("gain") for n in without.design.names)

    def o1(rows):
        s = np.linalg.svd(with_gains.design.stacked(rows), compute_uv=False)
        return float(np.exp(np.mean(np.log(s))) / np.sqrt(len(s)))
    assert o1(with_gains.run.rows) > o1(without.run.rows)
    assert with_gains.indices["O1"] == pytest.approx(o1(with_gains.run.rows), rel=1e-9)
    assert ck.SelectionSettings(count=30, joint_gains="J2,J1").record()["joint_gains"] == [1, 2]


def test_calibrate_selects_for_the_gains_it_identifies(robot, campaign):
    """``calibrate(..., selection)`` with joint gains designs for them: its selection's
    settings carry the gains, and the selected poses identify every gain."""
    truth, data, _ = campaign
    with pytest.warns(ck.CalibkitWarning):  # held-out poses past the selected ones' range
        calibration = ck.calibrate(robot, data, ck.SelectionSettings(count=30),
                                   ck.IdentifyOptions(model="complete", joint_gains="all"),
                                   base_known=True)
    assert calibration.summary()["selection"]["settings"]["joint_gains"] == "all"
    assert {f"gain{k}" for k in range(1, 7)} <= set(calibration.run.selection.design.names)
    status = dict(zip(calibration.result.space.table.names, calibration.result.status()))
    assert all(status[f"gain{k}"] == "I" for k in range(1, 7))


def test_identifiability_lists_the_gains(robot):
    """identifiability(..., joint_gains="J1,J6") (the command's --joint-gains): the two
    gains are candidates and identifiable from random poses, the others not in the model."""
    space, result = ck.identifiability(robot, "thesis", joint_gains="J1,J6")
    status = {space.table[i].name: result.status(i) for i in range(len(space.table))
              if space.table[i].name.startswith("gain")}
    assert status == {"gain1": "I", "gain2": "-", "gain3": "-", "gain4": "-", "gain5": "-",
                      "gain6": "I"}


def test_select_and_identifiability_take_joint_gains_on_the_command_line(tmp_path, capsys):
    """``select --joint-gains J1,J2``: sel.json's design parameters end with gain1, gain2
    and its settings record them; ``identifiability --joint-gains all --out``: a gain row
    per joint."""
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(2)
    lower, upper = robot.chain.joints.sampling_bounds()
    candidates = tmp_path / "cand.csv"
    candidates.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n"
        for row in rng.uniform(lower, upper, (120, 6))))
    assert cli_main(["select", "--robot", "irb6600", "--candidates", str(candidates),
                     "--count", "30", "--joint-gains", "J1,J2",
                     "--out", str(tmp_path / "sel.csv")]) == 0
    record = json.loads((tmp_path / "sel.json").read_text())
    assert record["parameters"][-2:] == ["gain1", "gain2"]
    assert record["settings"]["joint_gains"] == [1, 2]
    assert cli_main(["identifiability", "--robot", "irb6600", "--joint-gains", "all",
                     "--out", str(tmp_path / "ident.csv")]) == 0
    rows = dict(line.split(",") for line in
                (tmp_path / "ident.csv").read_text().splitlines()[1:])
    assert [rows[f"gain{k}"] for k in range(1, 7)] == ["I"] * 6
    assert "gains    gain1:I" in capsys.readouterr().out


def test_orientations_of_another_convention_are_diagnosed_with_gains_too(robot, campaign):
    """Review r226 H1: the check that refits the positions alone (orientation columns of
    another convention, or a fit far from its noise) prepared that fit without the gains, and
    every such fit with --joint-gains died with a ValueError. The same data's rotations
    transposed (the inverse rotation): refused as an input error that says so, with the
    positions-alone fit of the gained model (near its noise)."""
    _, data, _ = campaign
    swapped = ck.MeasurementSet.from_arrays(
        data.joints, data.positions[:, 0, :], np.swapaxes(data.rotations, 1, 2),
        sigma_position_m=NOISE[0], sigma_rotation_rad=NOISE[1])
    with pytest.raises(InputError, match=r"the positions alone fit to 0\.0\d+ mm \(0\.\d+ "
                       r"times the noise\): the orientations disagree") as caught:
        ck.identify(robot, swapped, ck.IdentifyOptions(model="complete", joint_gains="all"),
                    base_known=True)
    assert "not the inverse rotation" in str(caught.value)


def test_gain_rows_deleted_beside_a_record_of_them_are_refused(robot, fits, tmp_path,
                                                               capsys):
    """Review r226 M1: every gain row deleted from a parameters.csv whose parameters.json
    records the gains had been read as a calibration without gains (1.5 mm off, a standard
    error of 0.016 mm said): read_joint_gains and fk refuse it naming the file and the
    recorded gains; without the record (a hand-made file) no gains are read."""
    import shutil
    run = tmp_path / "run"
    fits["all"].save(run)
    text = (run / "parameters.csv").read_text()
    (run / "parameters.csv").write_text(re.sub(r"^gain\d,.*\n", "", text, flags=re.M))
    with pytest.raises(InputError, match="records the gains gain1, gain2, gain3, gain4, "
                       "gain5, gain6 of this calibration") as caught:
        ck.read_joint_gains(run / "parameters.csv", robot)
    assert caught.value.file == str(run / "parameters.csv")
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0.1,0.2,0.3,0.4,0.5,0.6\n")
    capsys.readouterr()
    assert cli_main(["fk", "--robot", "irb6600", "--parameters", str(run / "parameters.csv"),
                     "--joints", str(joints), "--out", str(tmp_path / "fk.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "records the gains gain1" in err[0]
    assert not (tmp_path / "fk.csv").exists()
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(run / "parameters.csv", alone / "parameters.csv")
    assert ck.read_joint_gains(alone / "parameters.csv", robot) is None


def test_simulate_refuses_a_deviations_file_with_gain_rows(robot, fits, tmp_path):
    """Review r226 M2: without `joint_gains` simulate's true robot has no gains, and a
    deviations file's gain rows had been dropped in silence: an InputError naming the file
    and the first gain row's line, saying to add `joint_gains` (with it they are the true
    gains: tests/test_simulate_joint_gains.py)."""
    fits["all"].save(tmp_path / "run")
    path = tmp_path / "run" / "parameters.csv"
    line = 1 + next(k for k, row in enumerate(path.read_text().splitlines())
                    if row.startswith("gain1,"))
    settings = ck.SimulationSettings(deviations="file", deviations_file=str(path),
                                     random_sets=0, candidates=40, select=20)
    with pytest.raises(InputError, match="add `joint_gains`") as caught:
        ck.simulate(settings, robot=robot)
    assert (caught.value.file, caught.value.row) == (str(path), line)


def test_the_model_error_warnings_name_the_gains_after_the_gravity_cause(fits):
    """Review r226b L1, L2: the gains' clause follows the gravity deflection's own (whose
    "hundreds of times a tracker's noise" is the deflection's, not a gear ratio's), and a
    model with compliances but no gains names them too; a model with gains does not."""
    from dataclasses import replace
    indicator = fits["none"].result.model_error
    compliant = replace(indicator, gravity_cause="a payload on the robot that "
                        "`payload_mass_kg` does not state", training_position_rms_mm=100.0)
    gross = compliant.gross_warning
    assert gross is not None and ("does not state, which leaves hundreds of times a "
                                  "tracker's noise on a heavy robot at its payload; a joint's "
                                  "scale error (a gear ratio, a track's pitch): "
                                  "`joint_gains`, or the sigmas are far too small)") in gross
    assert compliant.missed_causes.endswith("does not state; a joint's scale error (a gear "
                                            "ratio, a track's pitch): `joint_gains`")
    assert "joint_gains" not in replace(compliant, gains_modelled=True).gross_warning
    assert fits["all"].result.model_error.gains_modelled


def test_a_compliance_fit_of_gained_data_names_the_gains(robot, campaign):
    """Review r226b L2: the fit with compliances (no gains) of the gained truth leaves a
    model error, and its warning names `joint_gains` beside the gravity cause."""
    _, data, _ = campaign
    options = ck.IdentifyOptions(model="complete", compliance=ck.ComplianceOptions(
        "all", ck.ComplianceSetup()))
    with pytest.warns(ck.CalibkitWarning) as caught:
        fit = ck.identify(robot, data, options, base_known=True)
    assert fit.result.space.has_compliance and not fit.result.space.joint_gains
    named = [str(w.message) for w in caught if "times the position RMS" in str(w.message)]
    assert named and "a joint's scale error (a gear ratio, a track's pitch): `joint_gains`" \
        in named[0]


def test_joint_1_under_a_tilt_keeps_its_compliance_beside_the_gain(robot):
    """Review r226 M3: under 1 mrad of tilt an IRB 6600's joint 1 carries about 1e-3 of
    joint 2's RMS torque (computed here with Pinocchio's generalized gravity of the URDF at
    random joints, 150 kg at 0.2 m on the tip axis), above the 1e-4 below which a
    compliance is taken as N: c1 is identifiable beside gain1 (it had been N under 1e-3, and
    the gain took its 40 um)."""
    tilt = 1e-3
    down = (0.0, np.sin(tilt), -np.cos(tilt))
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    frame = model.frames[model.getFrameId("L")]
    model.appendBodyToJoint(frame.parentJoint, pin.Inertia(150.0, np.array([0.0, 0.0, 0.2]),
                                                           np.zeros((3, 3))), frame.placement)
    model.gravity.linear = 9.80665 * np.array(down)
    data = model.createData()
    lower, upper = robot.chain.joints.sampling_bounds()
    q = np.random.default_rng(0).uniform(lower, upper, (200, 6))
    torques = np.array([pin.computeGeneralizedGravity(model, data, row) for row in q])
    rms = np.sqrt(np.mean(torques ** 2, axis=0))
    assert 1e-4 < rms[0] / rms[1] < 1e-3
    setup = ck.ComplianceSetup(payload_mass_kg=150.0, payload_com_tip_m=(0.0, 0.0, 0.2),
                               gravity_direction_base=down)
    space, result = ck.identifiability(robot, "complete", compliance=ck.ComplianceOptions(
        "all", setup), joint_gains="all")
    status = {space.table[i].name: result.status(i) for i in range(len(space.table))}
    assert status["c1"] == "I" and status["gain1"] == "I"

