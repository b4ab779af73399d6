"""Poses measured with two or more payloads (each row's payload_kg and centre of mass):
the compliances fitted with the links' gravity parameters (each chain body's mass and first
moment), so that a URDF whose link masses or centres of mass are off does not bias them and
the deflection at another payload is predicted (since 0.2.25).

The truth is plain Pinocchio on a perturbed IRB 6600 URDF whose links are 10 % heavier than
calibkit's URDF says, each then off by another factor in 0.85..1.15 and its centre of mass by
20 mm, deflected consistently (q_eff = q + C tau(q_eff), tau of the TRUE inertials and the
row's payload, by fixed-point iteration), never calibkit's own model.
"""

from __future__ import annotations

import json
import re
import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main as cli_main
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.payload_rows import RowGravity
from calibkit.dynamics.row_payloads import RowPayloads
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind, geometry_only

TRUE_C = np.array([0.0, 1.0e-6, 1.5e-6, 3e-6, 4e-6, 5e-6])  # rad/Nm
MASS_FACTOR = 1.1  # the true links are this much heavier than the URDF's
SESSIONS = ((0.0, (0.0, 0.0, 0.0)), (150.0, (0.1, 0.0, 0.25)))  # kg, m in the tip frame
AT_USE = (80.0, (-0.05, 0.03, 0.15))


def _perturbed_urdf(text: str, seed: int) -> str:
    """Every joint origin moved (1 mm, 1 mrad); every link 10 % heavier, then by a factor
    in 0.85..1.15 of its own, its centre of mass 20 mm off."""
    rng = np.random.default_rng(seed)

    def joint(match):
        def origin(o):
            xyz = np.array([float(v) for v in o.group(1).split()]) + rng.normal(0, 1e-3, 3)
            rpy = np.array([float(v) for v in o.group(2).split()]) + rng.normal(0, 1e-3, 3)
            return (f'<origin xyz="{" ".join(str(float(v)) for v in xyz)}" '
                    f'rpy="{" ".join(str(float(v)) for v in rpy)}"')
        return re.sub(r'<origin xyz="([^"]*)" rpy="([^"]*)"', origin, match.group(0), count=1)

    text = re.sub(r"<joint .*?</joint>", joint, text, flags=re.S)
    text = re.sub(r'<mass value="([^"]*)"', lambda m: '<mass value="'
                  f'{float(m.group(1)) * MASS_FACTOR * rng.uniform(0.85, 1.15)}"', text)

    def centre(match):
        xyz = np.array([float(v) for v in match.group(1).split()]) + rng.normal(0, 0.02, 3)
        return f'<inertial>\n      <origin xyz="{" ".join(str(float(v)) for v in xyz)}"'
    return re.sub(r'<inertial>\s*<origin xyz="([^"]*)"', centre, text)


class _Truth:
    """The true robot in plain Pinocchio: its frame L at the deflected joints."""

    def __init__(self, robot, seed: int = 0, down=(0.0, 0.0, -1.0), compliance=TRUE_C):
        self.model = pin.buildModelFromXML(_perturbed_urdf(robot.urdf_path.read_text(), seed))
        self.model.gravity.linear = 9.80665 * np.asarray(down) / np.linalg.norm(down)
        self.compliance = np.asarray(compliance, dtype=float)
        self.tip = self.model.getFrameId("L")

    def poses(self, q, mass, com):
        loaded = pin.Model(self.model)
        if mass > 0:
            frame = loaded.frames[self.tip]
            loaded.appendBodyToJoint(frame.parentJoint, pin.Inertia(
                mass, np.asarray(com, dtype=float), np.zeros((3, 3))), frame.placement)
        gravity_data, data = loaded.createData(), self.model.createData()
        out = []
        for row in np.atleast_2d(q):
            q_eff = row.copy()
            for _ in range(60):
                q_eff = row - self.compliance * pin.computeGeneralizedGravity(
                    loaded, gravity_data, q_eff)
            pin.framesForwardKinematics(self.model, data, q_eff)
            out.append(pin.SE3(data.oMf[self.tip]))
        return out


def _measured(truth, robot, q, payloads, rng, noise=(2e-5, 1e-4)):
    poses = [truth.poses(q[i:i + 1], payloads.mass_kg[i], payloads.com_tip_m[i])[0]
             for i in range(len(q))]
    positions = np.array([p.translation for p in poses]) + rng.normal(0, noise[0], (len(q), 3))
    rotations = np.array([p.rotation @ pin.exp3(rng.normal(0, noise[1], 3)) for p in poses])
    return ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_position_m=noise[0],
                                         sigma_rotation_rad=noise[1],
                                         payload_mass_kg=payloads.mass_kg,
                                         payload_com_tip_m=payloads.com_tip_m)


def _sessions(count: int, sessions=SESSIONS) -> RowPayloads:
    return RowPayloads(np.array([sessions[i % len(sessions)][0] for i in range(count)]),
                       np.array([sessions[i % len(sessions)][1] for i in range(count)],
                                dtype=float))


@pytest.fixture(scope="module")
def robot():
    return ck.load_robot("irb6600")


@pytest.fixture(scope="module")
def campaign(robot):
    """60 poses half at 0 kg, half at 150 kg; a one-payload campaign (150 kg) of 60; and
    40 poses at a third payload at use, all of the same true robot."""
    truth = _Truth(robot)
    rng = np.random.default_rng(5)
    lower, upper = robot.chain.joints.sampling_bounds()
    two = _measured(truth, robot, rng.uniform(lower, upper, (60, 6)), _sessions(60), rng)
    one = _measured(truth, robot, rng.uniform(lower, upper, (60, 6)),
                    _sessions(60, SESSIONS[1:]), rng)
    q_use = rng.uniform(lower, upper, (40, 6))
    true_use = np.array([p.translation for p in truth.poses(q_use, *AT_USE)])
    return two, one, q_use, true_use


def _fit(robot, data):
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", ck.ComplianceSetup()))
    with pytest.warns(ck.CalibkitWarning):  # the tilt the floor gravity is blind to
        return ck.identify(robot, data, options, base_known=True)


def _tip_error_at_use(calibration, q_use, true_use):
    compliance = calibration.joint_compliance(payload_mass_kg=AT_USE[0],
                                              payload_com_tip_m=AT_USE[1])
    one_payload = not calibration.result.space.n_link_inertial
    with pytest.warns(ck.CalibkitWarning, match="rests on the URDF's link masses") \
            if one_payload else warnings.catch_warnings():
        positions = np.array([m.translation for m in ck.forward_kinematics(
            calibration.robot, q_use, calibration.chain_values, compliance)])
    std = ck.predicted_position_std(calibration.robot, q_use, calibration.chain_values,
                                    calibration.parameter_covariance, compliance)
    return np.linalg.norm(positions - true_use, axis=1), std


def test_rows_take_the_torques_of_their_own_payload_and_the_link_inertials(robot):
    """RowGravity against plain Pinocchio: each row's tau under its own payload (a point
    mass appended at the tip frame) with each body's mass and first moment replaced by
    given ones (Pinocchio's own inertias edited), and the regressor d tau / d p against
    central differences of those torques."""
    gravity = GravityTorques(robot)
    rng = np.random.default_rng(2)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (7, 6))
    payloads = RowPayloads(np.array([0.0, 150, 150, 20, 0, 20, 150]),
                           np.array([[0, 0, 0], [0.1, 0, 0.25], [0.1, 0, 0.25], [0, 0.2, 0],
                                     [0, 0, 0], [0, 0.2, 0], [0.1, 0, 0.25]]))
    model = pin.buildModelFromUrdf(str(robot.urdf_path))
    model.gravity.linear = np.array([0.0, 0.0, -9.80665])  # standard gravity (pin: 9.81)
    urdf = np.array([model.inertias[j].toDynamicParameters()[:4] for j in range(1, 7)])
    inertials = urdf * rng.uniform(0.8, 1.2, urdf.shape) + rng.normal(0, 2.0, urdf.shape)
    edited = pin.Model(model)
    for j in range(1, 7):
        dynamic = edited.inertias[j].toDynamicParameters()
        dynamic[:4] = inertials[j - 1]
        edited.inertias[j] = pin.Inertia.FromDynamicParameters(dynamic)
    tip = model.getFrameId("L")
    expected = []
    for row, mass, com in zip(q, payloads.mass_kg, payloads.com_tip_m):
        loaded = pin.Model(edited)
        if mass:
            frame = loaded.frames[tip]
            loaded.appendBodyToJoint(frame.parentJoint, pin.Inertia(mass, com, np.zeros((3, 3))),
                                     frame.placement)
        expected.append(-pin.computeGeneralizedGravity(loaded, loaded.createData(), row))
    rows = RowGravity(gravity, payloads).with_link_inertials(inertials)
    assert np.allclose(rows.torques(q), expected, rtol=1e-12, atol=1e-9)
    assert np.allclose(rows.rows(slice(2, 6)).torques(q[2:6]), np.array(expected)[2:6],
                       rtol=1e-12, atol=1e-9)
    assert payloads.n_payloads == 3
    assert payloads.sessions()[1].tolist() == [0, 1, 1, 2, 0, 2, 1]  # first appearance
    assert np.allclose(gravity.gravity_parameters(), urdf)
    regressor = gravity.gravity_regressor(q[:2])
    for k in range(24):
        step = np.zeros(24)
        step[k] = 1e-3
        plus = gravity.with_link_inertials(inertials.ravel() + step).torques(q[:2])
        minus = gravity.with_link_inertials(inertials.ravel() - step).torques(q[:2])
        assert np.allclose(regressor[:, :, k], (plus - minus) / 2e-3, rtol=1e-7, atol=1e-7)


def test_compliance_and_link_inertial_columns_match_finite_differences(robot):
    """The Jacobian columns of c1..c6 and of the bodies' masses and first moments
    (d q_eff / d p = (I - C T)^-1 C Y) against central differences of the residuals."""
    rng = np.random.default_rng(1)
    lower, upper = robot.chain.joints.sampling_bounds()
    data = replace(geometry_only(rng.uniform(lower, upper, (12, 6)), MeasurementKind.POSE),
                   payloads=_sessions(12))
    space = ParameterSpace.build(robot.chain, (), GravityTorques(robot), data.payloads)
    assert space.n_link_inertial == 24
    values = space.table.nominal().copy()
    values[space.compliance_indices] = TRUE_C + 0.5e-6
    values[space.link_inertial_indices] *= 1.1
    _, jacobian = CalibrationProblem(space, data).residuals(values, jacobian=True)
    checked = 0
    for index in [*space.compliance_indices, *space.link_inertial_indices]:
        step = 1e-9 if space.table[index].is_compliance else 1e-2
        plus, minus = values.copy(), values.copy()
        plus[index] += step
        minus[index] -= step
        difference = (CalibrationProblem(space, data).residuals(plus)[0]
                      - CalibrationProblem(space, data).residuals(minus)[0]) / (2 * step)
        size = np.abs(difference).max()
        if size < 1e-9:  # joint 1 of a floor mount; a body's weight along an axis
            assert np.abs(jacobian[:, index]).max() < 1e-9
            continue
        assert np.abs(jacobian[:, index] - difference).max() < 1e-5 * size, \
            space.table[index].name
        checked += 1
    assert checked >= 5 + 15  # c2..c6 and most of the bodies' parameters


def test_two_payloads_separate_the_compliances_from_the_link_masses(robot, campaign):
    """Half the poses at 0 kg, half at 150 kg: c2..c5 come out at the truth, each within 4
    standard errors (a false failure below 1e-4 per value), and the robot at a third payload
    (80 kg) is predicted within its standard error: the RMS error over 40 poses within
    0.55..1.6 of the predicted (the poses' errors share the parameters' one draw: a weighted
    chi-square of 22 effective degrees of freedom, whose 0.1 % and 99.9 % points are 0.60 and
    1.52; 1.12 when written, 0.87-1.16 over six truths). One payload (150 kg) cannot tell the
    compliances from the link masses: at 80 kg it errs over 5 times its prediction (0.23 mm
    against 0.014)."""
    two, one, q_use, true_use = campaign
    calibration = _fit(robot, two)
    names = calibration.result.space.table.names
    estimate, std = calibration.values, calibration.std_error
    for k in range(1, 5):
        index = names.index(f"c{k + 1}")
        assert abs(estimate[index] - TRUE_C[k]) < 4 * std[index], (k, estimate[index],
                                                                   std[index])
    error, predicted = _tip_error_at_use(calibration, q_use, true_use)
    ratio = np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(predicted ** 2))
    assert 0.55 < ratio < 1.6, ratio
    single = _fit(robot, one)
    assert "mass2" not in single.result.space.table.names  # one payload: the URDF's
    error, predicted = _tip_error_at_use(single, q_use, true_use)
    assert np.sqrt(np.mean(error ** 2)) > 5 * np.sqrt(np.mean(predicted ** 2))


def test_a_payload_column_of_one_value_is_the_runs_payload(robot, campaign):
    """Every row at 150 kg: the run's payload, recorded as the one the compliances were
    identified with (a payload at use other than it is warned of)."""
    _, one, _, _ = campaign
    single = _fit(robot, one)
    assert single.compliance_setup.payload_mass_kg == 150.0
    assert np.allclose(single.compliance_setup.payload_com_tip_m, (0.1, 0.0, 0.25))
    with pytest.warns(ck.CalibkitWarning, match="150 kg at \\(100, 0, 250\\) mm"):
        compliance = single.joint_compliance(payload_mass_kg=AT_USE[0],
                                             payload_com_tip_m=AT_USE[1])
        ck.forward_kinematics(single.robot, np.zeros((1, 6)), single.chain_values, compliance)


def _write(path, data, robot):
    ck.write_measurements(path, data, robot)
    return path


def test_payload_columns_round_trip_and_bad_cells_are_refused(robot, campaign, tmp_path,
                                                               capsys):
    """write_measurements writes payload_kg and payload_com_*_mm, read back to the same
    payloads; a negative mass, a centre of mass without all three columns, a centre of mass
    without a mass column and --payload beside the columns are one-line errors (exit 2,
    nothing written); a column such as `mass` is named as not read."""
    two, _, _, _ = campaign
    path = _write(tmp_path / "two.csv", two.subset(range(12)), robot)
    read = ck.read_measurements(path, robot)
    assert np.allclose(read.payloads.mass_kg, two.payloads.mass_kg[:12])
    assert np.allclose(read.payloads.com_tip_m, two.payloads.com_tip_m[:12], atol=1e-12)
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    mass_column = header.index("payload_kg")

    def edited(name, change):
        out = tmp_path / name
        out.write_text("\n".join(change(lines)) + "\n")
        return out

    def negative(rows):
        cells = rows[3].split(",")
        cells[mass_column] = "-5"
        return [*rows[:3], ",".join(cells), *rows[4:]]

    def without(column):
        k = header.index(column)
        return lambda rows: [",".join(c for j, c in enumerate(r.split(",")) if j != k)
                             for r in rows]

    cases = [
        (edited("negative.csv", negative), [], "line 4, column 'payload_kg': expected a "
         "payload mass >= 0 (kg), got -5"),
        (edited("two_com.csv", without("payload_com_z_mm")), [],
         "payload_com_x_mm, payload_com_y_mm without payload_com_z_mm"),
        (edited("no_mass.csv", without("payload_kg")), [],
         "payload_com_x_mm without payload_kg"),
        (path, ["--payload", "20"], "the data state each pose's payload (payload_kg); a "
         "payload for the run as well (--payload) is ambiguous"),
    ]
    for file, extra, message in cases:
        out = tmp_path / f"out_{file.stem}_{len(extra)}"
        status = cli_main(["identify", "--robot", "irb6600", "--measurements", str(file),
                           "--base-known", "--compliance", "all", *extra, "--no-report",
                           "--out", str(out)])
        err = capsys.readouterr().err
        assert status == 2, err
        assert message in err and "Traceback" not in err, err
        assert not out.exists()
    renamed = edited("mass.csv", lambda rows: [rows[0] + ",mass", *(r + ",3" for r in rows[1:])])
    with pytest.warns(ck.CalibkitWarning, match="column mass is not read: each pose's payload"):
        ck.read_measurements(renamed, robot)


def test_two_payloads_without_compliance_are_warned_of(robot, campaign):
    """A geometric fit does not use the payloads: their deflections stay in its residual."""
    two, _, _, _ = campaign
    with pytest.warns(ck.CalibkitWarning, match="measured with 2 payloads .* which a "
                      "geometric fit does not use"):
        ck.identify(robot, two, ck.IdentifyOptions(model="complete"), base_known=True,
                    warn=False)


def test_link_inertial_rows_of_a_parameters_file_are_used_at_use(robot, campaign, tmp_path):
    """The calibration's files: parameters.csv has mass1, mcx1, .. (kg, kg mm), read back
    into the compliance at use (fk through the files equals the Calibration's to a
    nanometre); a row no link can have is refused naming its line."""
    two, _, q_use, _ = campaign
    calibration = _fit(robot, two)
    calibration.save(tmp_path / "run")
    parameters = tmp_path / "run" / "parameters.csv"
    # the report names each payload session and the gravity parameters as summary.json has
    # them (html-escaped: "+-" and the units as written)
    report = (tmp_path / "run" / "report.html").read_text()
    block = json.loads((tmp_path / "run" / "summary.json").read_text())["compliance"]
    assert "payloads per pose 0 kg at 0, 0, 0 mm (30 poses), 150 kg at 100, 0, 250 mm (30 " \
        "poses)" in report
    mcx2 = next(e for e in block["link_inertials"] if e["name"] == "mcx2")
    assert mcx2["status"] == "I" and f"{mcx2['value']:.4g} +- {mcx2['std_error']:.2g} kg mm" \
        in report
    rows = {line.split(",")[0]: line.split(",") for line in parameters.read_text().splitlines()}
    assert rows["mass2"][1] == "kg" and rows["mcx2"][1] == "kg mm"
    assert rows["mcx2"][-1] == "I"  # the bodies' first moments the deflections see
    # the nominal column in the file's units against the URDF's body in plain Pinocchio
    # (its dynamic parameters: kg, then m c in kg m)
    body = pin.buildModelFromUrdf(str(robot.urdf_path)).inertias[2].toDynamicParameters()
    assert float(rows["mass2"][2]) == pytest.approx(body[0], rel=1e-12)
    assert float(rows["mcx2"][2]) == pytest.approx(1e3 * body[1], rel=1e-12)
    compliance = ck.read_compliance(parameters, robot, payload_mass_kg=AT_USE[0],
                                    payload_com_tip_m=AT_USE[1])
    from_files = np.array([m.translation for m in ck.forward_kinematics(
        robot, q_use, ck.read_parameters(parameters, robot), compliance)])
    direct = np.array([m.translation for m in ck.forward_kinematics(
        robot, q_use, calibration.chain_values, calibration.joint_compliance(
            payload_mass_kg=AT_USE[0], payload_com_tip_m=AT_USE[1]))])
    assert np.abs(from_files - direct).max() < 1e-9
    text = parameters.read_text()
    line = next(k for k, row in enumerate(text.splitlines(), start=1)
                if row.startswith("mcx2,"))
    bad = tmp_path / "run" / "bad.csv"
    bad.write_text(text.replace(",".join(rows["mcx2"]), ",".join(
        [*rows["mcx2"][:3], "1e12", *rows["mcx2"][4:]])))
    with pytest.raises(ck.InputError, match=f"line {line}, column 'identified': mcx2 = 1e\\+12 "
                       "kg mm is no link's first moment"):
        ck.read_compliance(bad, robot, payload_mass_kg=AT_USE[0])


def test_a_selection_from_two_payload_data_keeps_the_link_inertials(robot, campaign):
    """calibrate's selection sees the columns of the links' gravity parameters (they act
    through the compliances, which its start has at 0: a design at c = 0 had refused them
    as not identifiable by any set), and the 30 poses it selects still identify mcx2 and
    find c2 at the truth (4 standard errors)."""
    two, _, _, _ = campaign
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", ck.ComplianceSetup()))
    with pytest.warns(ck.CalibkitWarning):  # the floor gravity's tilt
        calibration = ck.calibrate(robot, two, 30, options, base_known=True)
    names = calibration.result.space.table.names
    assert calibration.result.status()[names.index("mcx2")] == "I"
    index = names.index("c2")
    assert abs(calibration.values[index] - TRUE_C[1]) < 4 * calibration.std_error[index]


def test_a_validation_payload_beside_payload_columns_is_refused(robot, campaign):
    """Held-out poses that state their payloads and a validation payload as well: which one
    holds? An InputError, before any fit."""
    two, one, _, _ = campaign
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", ck.ComplianceSetup()))
    with pytest.raises(ck.InputError, match="the held-out poses state each pose's payload"):
        ck.identify(robot, two, options, base_known=True, validation=one,
                    validation_payload_mass_kg=150.0)


def test_a_body_only_a_stiff_joint_carries_keeps_the_urdf_inertials(robot):
    """Gravity tilted 5 mrad off the base's -z (a floor robot under a levelled tracker) and
    joint 1 stiff (c1 = 0): body 1's mass and first moment load the deflections only through
    c1 times the tilt's torque, which nothing identifies (review r225b H1: the fit had run
    mcx1 to 5e9 kg mm at a condition number of 2.5e18 unwarned, or refused the design, and
    fk refused calibkit's own parameters.csv). They are N at the URDF's values; the fit's
    condition number stays below 1e8, and the robot at 80 kg is predicted within its
    standard error (the band of the test above)."""
    status, condition, ratio = _fit_under_gravity(robot, (0.003, -0.004, -1.0), 3, 9)
    assert all(status[f"{name}1"] != "I" for name in ("mass", "mcx", "mcy", "mcz")), status
    assert status["mcx2"] == "I"
    assert condition < 1e8
    assert 0.55 < ratio < 1.6, ratio


def _fit_under_gravity(robot, down, truth_seed: int, seed: int):
    """(status by name, condition number, RMS error at 80 kg over its predicted) of a fit
    of 60 poses at 0 and 150 kg of a truth under gravity ``down`` (the base frame)."""
    truth = _Truth(robot, truth_seed, down)
    rng = np.random.default_rng(seed)
    lower, upper = robot.chain.joints.sampling_bounds()
    data = _measured(truth, robot, rng.uniform(lower, upper, (60, 6)), _sessions(60), rng)
    q_use = rng.uniform(lower, upper, (40, 6))
    true_use = np.array([p.translation for p in truth.poses(q_use, *AT_USE)])
    setup = ck.ComplianceSetup(gravity_direction_base=down)
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", setup))
    calibration = ck.identify(robot, data, options, base_known=True, warn=False)
    status = dict(zip(calibration.result.space.table.names, calibration.result.status()))
    error, predicted = _tip_error_at_use(calibration, q_use, true_use)
    return (status, calibration.result.condition_number,
            np.sqrt(np.mean(error ** 2)) / np.sqrt(np.mean(predicted ** 2)))


def test_a_wall_robots_stiff_joint_one_leaves_body_one_to_the_urdf(robot):
    """A wall mount (gravity along the base's x) loads joint 1 fully, so the structure of
    the model sees body 1's gravity parameters through c1; but joint 1 is stiff (c1 = 0),
    the fit finds c1 about 0, and they act by as little: at the start (the compliances fitted
    first) their columns are a small share of the other bodies', and they are N at the
    URDF's values instead of a fit along c1 m c1 (condition number below 1e8, the robot at
    80 kg within its standard error)."""
    status, condition, ratio = _fit_under_gravity(robot, (-1.0, 0.0, 0.0), 4, 12)
    assert status["c1"] == "I"
    assert all(status[f"{name}1"] != "I" for name in ("mass", "mcx", "mcy", "mcz")), status
    assert condition < 1e8
    assert 0.55 < ratio < 1.6, ratio


def test_the_records_of_a_calibration_from_several_payloads(robot, campaign, tmp_path,
                                                            capsys):
    """No one payload is recorded for poses that stated theirs (review r225b M1, M2: the
    records had said 0 kg, "no payload given", and fk without --payload then took 0 kg
    without a word): summary.json's compliance payload is per pose, parameters.json lists
    the sessions and fk without --payload warns naming them; held-out poses with their own
    payload columns are recorded as validated under them; a parameters file with one of the
    gravity rows lost, or a negative mass not identified, is refused (M3)."""
    two, one, q_use, _ = campaign
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", ck.ComplianceSetup()))
    with pytest.warns(ck.CalibkitWarning):
        calibration = ck.identify(robot, two, options, base_known=True,
                                  validation=one.subset(range(20)))
    calibration.save(tmp_path / "run")
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    payload = summary["compliance"]["payload"]
    assert payload["per_pose"] is True and payload["mass_kg"] is None
    assert summary["compliance"]["torque_source"].startswith("the links' gravity parameters")
    assert summary["validation_payload"]["per_pose"] == [
        {"mass_kg": 150.0, "com_tip_mm": [100.0, 0.0, 250.0], "poses": 20}]
    record = json.loads((tmp_path / "run" / "parameters.json").read_text())
    sessions = record["compliance"]["identified_with"]["payload_sessions"]
    assert [s["payload_mass_kg"] for s in sessions] == [0.0, 150.0]
    assert [s["poses"] for s in sessions] == [30, 30]
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n" + "\n".join(
        ",".join(repr(float(v)) for v in row) for row in q_use[:3]) + "\n")
    parameters = tmp_path / "run" / "parameters.csv"
    status = cli_main(["fk", "--robot", "irb6600", "--parameters", str(parameters),
                       "--joints", str(joints), "--out", str(tmp_path / "fk.csv")])
    err = capsys.readouterr().err
    assert status == 0, err
    assert "identified from poses with payloads of 0, 150 kg" in err, err
    lines = parameters.read_text().splitlines()
    lost = tmp_path / "run" / "lost.csv"
    lost.write_text("\n".join(line for line in lines if not line.startswith("mcy4,")) + "\n")
    with pytest.raises(ck.InputError, match="no row for mcy4: a parameters file with the "
                       "links' gravity parameters lists every body's"):
        ck.read_compliance(lost, robot, payload_mass_kg=AT_USE[0])
    row = next(line for line in lines if line.startswith("mass4,")).split(",")
    assert row[-1] == "N"
    negative = tmp_path / "run" / "negative.csv"
    negative.write_text("\n".join(line if not line.startswith("mass4,") else ",".join(
        [*row[:3], "-5", *row[4:]]) for line in lines) + "\n")
    with pytest.raises(ck.InputError, match="mass4 = -5 kg is negative"):
        ck.read_compliance(negative, robot, payload_mass_kg=AT_USE[0])


def test_the_structure_leaves_out_a_body_gravity_barely_loads(robot):
    """The model's structure (what identifiability and a selection's design see), under
    gravity 5 mrad off the base's -z: body 1's gravity parameters act through c1 times the
    tilt's torque only, 5e-3 of the other bodies' columns at compliances alike, and are N;
    under a wall mount gravity loads body 1 fully and its first moments across joint 1's
    axis are identifiable."""
    from calibkit.identification.identifiability import structural_identifiability
    from calibkit.identification.models import candidate_parameters

    payloads = _sessions(60)
    for down, body_one in (((0.003, -0.004, -1.0), False), ((-1.0, 0.0, 0.0), True)):
        gravity = GravityTorques(robot, ck.ComplianceSetup(gravity_direction_base=down))
        space = ParameterSpace.build(robot.chain, (), gravity, payloads)
        candidates = candidate_parameters(space, "complete", MeasurementKind.POSE, False,
                                          tuple(range(6)))
        found = structural_identifiability(space, MeasurementKind.POSE,
                                           space.structure_values(space.table.nominal()),
                                           candidates)
        names = [space.table[i].name for i in found.identifiable]
        assert ("mcx1" in names or "mcy1" in names) == body_one, (down, names)
        assert "mcx2" in names and "mcx3" in names


def test_a_stiff_robot_keeps_the_urdf_inertials(robot):
    """Two payloads on a robot whose joints do not deflect (c = 0): no compliance is
    significant (3 standard errors) at the compliances-first fit, so no link's weight shows
    in the data and every gravity parameter keeps the URDF's value (review r225c M1: they
    had been fitted to 6e6 +- 3e7 kg mm at a condition number of 1.2e10, and calibrate
    missed its iteration budget); the compliances' parameters.csv nominal stays 0, not the
    compliances-first fit's value (M2)."""
    truth = _Truth(robot, 5, compliance=np.zeros(6))
    rng = np.random.default_rng(21)
    lower, upper = robot.chain.joints.sampling_bounds()
    data = _measured(truth, robot, rng.uniform(lower, upper, (60, 6)), _sessions(60), rng)
    options = ck.IdentifyOptions(model="complete",
                                 compliance=ck.ComplianceOptions("all", ck.ComplianceSetup()))
    calibration = ck.identify(robot, data, options, base_known=True, warn=False)
    names, status = calibration.result.space.table.names, calibration.result.status()
    inertial = [s for n, s in zip(names, status) if n[:3] in ("mas", "mcx", "mcy", "mcz")]
    assert len(inertial) == 24 and "I" not in inertial, inertial
    assert calibration.result.condition_number < 1e4
    compliance = calibration.result.space.compliance_indices
    assert np.all(calibration.result.start[compliance] == 0.0)
