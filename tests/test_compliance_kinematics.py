"""Forward and inverse kinematics and ``correct`` with joint compliance: FK(q_eff(q)); IK and
correct find the commanded joints whose deflected pose is the target, under the payload at
use; checked against `deflect` and the rigid model (a second formulation)."""

from __future__ import annotations

import warnings

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.dynamics.deflection import deflect
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import ParameterSpace
from calibkit.kinematics.compliant import CompliantModel, calibrated_model
from calibkit.kinematics.configuration import TargetConfiguration, branch_flags, branch_number
from calibkit.kinematics.inverse import inverse_kinematics
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb6600
from calibkit.simulation.measurements import simulate_measurements
from calibkit.workflows.correct import correct_targets
from tests.gravity_robots import irb120_robot

COMPLIANCE = 1.0 / np.asarray(irb6600.ASSUMED_STIFFNESS_NM_PER_RAD)
LOADED = ComplianceSetup.from_mm(175.0, (50.0, 0.0, 200.0))

# the warning of a payload at use other than the calibration's (tests/test_payload_transfer)
TRANSFER = "the payload at use, "


def calibrated_values(chain, seed=0):
    rng = np.random.default_rng(seed)
    return chain.table.nominal() + rng.normal(0.0, 5e-4, len(chain.table))


def test_fk_is_the_rigid_model_at_the_deflected_joints(irb6600):
    gravity = GravityTorques(irb6600, LOADED)
    values = calibrated_values(irb6600.chain)
    model = CompliantModel(irb6600.chain, values, JointCompliance(gravity, COMPLIANCE))
    rigid = ParametricModel(irb6600.chain, values)
    q = np.random.default_rng(1).uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper,
                                         (20, 6))
    q_eff = deflect(gravity, q, COMPLIANCE).q_effective
    positions, rotations = model.fk_batch(q)
    expected = rigid.fk_batch(q_eff)
    np.testing.assert_allclose(positions, expected[0], atol=1e-12)
    np.testing.assert_allclose(rotations, expected[1], atol=1e-12)
    assert np.abs(positions - rigid.fk_batch(q)[0]).max() > 1e-3  # millimetres of sag
    assert np.allclose(model.fk(q[3]).homogeneous, rigid.fk(q_eff[3]).homogeneous, atol=1e-12)
    assert isinstance(calibrated_model(irb6600.chain, values, None), ParametricModel)


def test_the_local_jacobian_is_the_derivative_of_the_deflected_pose(irb6600):
    model = CompliantModel(irb6600.chain, calibrated_values(irb6600.chain),
                           JointCompliance.of(irb6600, COMPLIANCE, LOADED))
    q = np.array([0.3, 0.4, -0.2, 0.5, 0.7, -0.3])
    jacobian = model.local_jacobian(q)
    step = 1e-6
    for j in range(6):
        plus, minus = q.copy(), q.copy()
        plus[j] += step
        minus[j] -= step
        # local motion: log6(T(q)^-1 T(q +- h)) / 2h
        numeric = (pin.log6(model.fk(q).actInv(model.fk(plus))).vector
                   - pin.log6(model.fk(q).actInv(model.fk(minus))).vector) / (2 * step)
        np.testing.assert_allclose(jacobian[:, j], numeric, atol=1e-7)
    rigid = ParametricModel(irb6600.chain, model.values).local_jacobian(q)
    assert np.abs(jacobian - rigid).max() > 1e-4  # the deflection changes it


@pytest.mark.parametrize("seeded", [False, True])
def test_correct_reaches_the_targets_with_the_deflection(irb6600, seeded):
    values = calibrated_values(irb6600.chain, 2)
    compliance = JointCompliance.of(irb6600, COMPLIANCE, LOADED)
    rng = np.random.default_rng(3)
    q_true = rng.uniform(0.5 * irb6600.chain.lower, 0.5 * irb6600.chain.upper, (5, 6))
    q_true[:, 4] = np.abs(q_true[:, 4]) + 0.3  # away from the wrist singularity
    rigid = ParametricModel(irb6600.chain, values)
    targets = [rigid.fk(q) for q in q_true]
    # each target's arm configuration: its seed, or its branch number
    branches = [TargetConfiguration(branch_number(branch_flags(irb6600.closed_form_ik, q)))
                for q in q_true]
    common = dict(seeds=q_true) if seeded else dict(configurations=branches)
    corrections = correct_targets(irb6600, values, targets, compliance=compliance, **common)
    plain = correct_targets(irb6600, values, targets, **common)
    for target, compensated, without in zip(targets, corrections, plain):
        reached = rigid.fk(deflect(compliance.gravity, compensated.q,
                                   compliance.values).q_effective[0])
        error = pin.log6(reached.actInv(target)).vector
        assert np.linalg.norm(error[:3]) < 1e-8 and np.linalg.norm(error[3:]) < 1e-8
        assert np.abs(compensated.q - without.q).max() > 1e-4  # the deflection is compensated
        # the controller's target is the nominal rigid FK at the commanded joints
        np.testing.assert_allclose(compensated.nominal_target.homogeneous,
                                   ParametricModel(irb6600.chain).fk(compensated.q).homogeneous,
                                   atol=1e-12)


def test_a_change_of_payload_is_an_input_to_correct(irb6600):
    values = calibrated_values(irb6600.chain, 4)
    target = ParametricModel(irb6600.chain, values).fk(np.array([0.2, 0.3, 0.2, 0.1, 0.8, 0.1]))
    light = JointCompliance.of(irb6600, COMPLIANCE, ComplianceSetup.from_mm(20.0))
    heavy = JointCompliance.of(irb6600, COMPLIANCE, LOADED)
    q_light = correct_targets(irb6600, values, [target], branch=0, compliance=light)[0].q
    q_heavy = correct_targets(irb6600, values, [target], branch=0, compliance=heavy)[0].q
    assert np.abs(q_light - q_heavy).max() > 5e-4  # 155 kg more: another compensation
    for q, model in ((q_light, light), (q_heavy, heavy)):
        reached = ParametricModel(irb6600.chain, values).fk(model.effective(q))
        assert np.linalg.norm(pin.log6(reached.actInv(target)).vector) < 1e-8


def test_ik_of_a_compliant_model(irb6600):
    values = calibrated_values(irb6600.chain, 5)
    model = CompliantModel(irb6600.chain, values, JointCompliance.of(irb6600, COMPLIANCE,
                                                                     LOADED))
    target = model.fk(np.array([0.4, 0.2, 0.1, -0.3, 0.6, 0.2]))
    solutions = inverse_kinematics(irb6600, model, target)
    assert len(solutions) >= 2
    for _, q in solutions:
        assert np.linalg.norm(pin.log6(model.fk(q).actInv(target)).vector) < 1e-8
    # a compliant model with nominal geometry is still refined (not the rigid closed form)
    nominal = CompliantModel(irb6600.chain, None, model.compliance)
    for _, q in inverse_kinematics(irb6600, nominal, target):
        assert np.linalg.norm(pin.log6(nominal.fk(q).actInv(target)).vector) < 1e-8


def test_a_urdf_robot_without_closed_form_uses_seeds():
    robot = irb120_robot()
    compliance = JointCompliance.of(robot, 1.0 / np.array([22e3, 22e3, 4e3, 2e3, 2e3, 2e3]),
                                    ComplianceSetup.from_mm(0.5))
    values = robot.chain.table.nominal()
    seed = np.array([0.1, 0.3, -0.2, 0.2, 0.6, 0.1])
    target = ParametricModel(robot.chain, values).fk(seed)
    [correction] = correct_targets(robot, values, [target], seeds=seed[None],
                                   compliance=compliance)
    reached = ParametricModel(robot.chain, values).fk(compliance.effective(correction.q))
    assert np.linalg.norm(pin.log6(reached.actInv(target)).vector) < 1e-8
    assert 2e-4 < np.abs(correction.q - seed).max() < 5e-3  # the sag, compensated


@pytest.fixture(scope="module")
def unloaded_calibration(irb6600, tmp_path_factory):
    """(calibration, its parameters.csv) of a floor IRB 6600 with compliances, identified
    from 40 poses without a payload."""
    unloaded = ComplianceSetup()
    space = ParameterSpace.build(irb6600.chain, (), GravityTorques(irb6600, unloaded))
    rng = np.random.default_rng(0)
    true = space.table.nominal().copy()
    true[space.compliance_indices] = COMPLIANCE
    joints = rng.uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper, (40, 6))
    data = simulate_measurements(space, true, joints, MeasurementKind.POSE, 5e-5, 2e-4, rng)
    calibration = ck.identify(irb6600, data, IdentifyOptions(
        model="thesis", compliance=ComplianceOptions("all", unloaded)), base_known=True)
    out = tmp_path_factory.mktemp("unloaded") / "run"
    calibration.save(out)
    return calibration, out / "parameters.csv"


def test_a_compliance_not_identified_warns_when_the_payload_at_use_loads_it(
        irb6600, unloaded_calibration, tmp_path, capsys):
    """Calibrated without a payload, a floor IRB 6600 cannot identify c1 (a vertical axis)
    nor c6 (link 6's mass is on its axis): both are N and used as 0. A payload at use whose
    centre of mass is off joint 6's axis loads it, and fk, ik and correct then warn, naming
    c6 with its peak torque (checked against (R c) x m g along the axis), and not c1, which a
    floor mount never loads; with the payload on the axis nothing warns."""
    calibration, parameters = unloaded_calibration
    space = calibration.result.space
    assert calibration.result.status()[space.compliance_indices[0]] == "N"
    assert calibration.result.status()[space.compliance_indices[5]] == "N"
    com_mm = (50.0, 30.0, 200.0)
    q = np.array([[0.3, 0.2, 0.1, 0.4, 0.9, -0.2], [-0.5, 0.3, -0.2, -1.0, 0.5, 1.0]])
    # joint 6's torque from the payload alone: the flange lies on its axis, z along it
    mass, g = 175.0, 9.81
    expected = 0.0
    model = ParametricModel(irb6600.chain, calibration.chain_values)
    for qi in q:
        flange = model.fk(qi)
        lever = flange.rotation @ (np.array(com_mm) * 1e-3)
        expected = max(expected, abs(flange.rotation[:, 2] @ np.cross(lever, [0, 0, -mass * g])))
    assert expected > 50.0
    alone = tmp_path / "alone" / "parameters.csv"  # without the parameters.json beside it
    alone.parent.mkdir()
    alone.write_text(parameters.read_text())
    for source in ("library", "file", "csv alone"):
        if source == "library":
            compliance = calibration.joint_compliance(ComplianceSetup.from_mm(mass, com_mm))
        elif source == "csv alone":  # its identifiable column N is all that says so
            with pytest.warns(CalibkitWarning, match="no parameters.json"):
                compliance = ck.read_compliance(alone, irb6600, payload_mass_kg=mass,
                                                payload_com_tip_m=np.array(com_mm) * 1e-3)
        else:
            compliance = ck.read_compliance(parameters, irb6600, payload_mass_kg=mass,
                                            payload_com_tip_m=np.array(com_mm) * 1e-3)
        assert compliance.unidentified == (0, 5)
        with warnings.catch_warnings():  # another payload than the calibration's: said too
            warnings.filterwarnings("ignore", TRANSFER, CalibkitWarning)
            with pytest.warns(CalibkitWarning, match=r"^c6 was not identified") as caught:
                ck.forward_kinematics(irb6600, q, calibration.chain_values, compliance)
        text = str(caught[0].message)
        assert "c1" not in text
        peak = float(text.split("joint 6 ")[1].split(" Nm")[0])
        assert peak == pytest.approx(expected, rel=2e-3)  # the links add nothing on axis 6
        with pytest.warns(CalibkitWarning, match="identified joint compliances"):
            targets = ck.forward_kinematics(irb6600, q[:1], calibration.chain_values)  # rigid
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", TRANSFER, CalibkitWarning)
            with pytest.warns(CalibkitWarning, match="c6"):
                ck.correct(irb6600, calibration.chain_values, targets, seeds=q[:1],
                           compliance=compliance)
    on_axis = calibration.joint_compliance(ComplianceSetup.from_mm(mass, (0.0, 0.0, 200.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        warnings.filterwarnings("ignore", TRANSFER, CalibkitWarning)
        ck.forward_kinematics(irb6600, q, calibration.chain_values, on_axis)
    # the command line prints it as one warning line
    joints_csv = tmp_path / "q.csv"
    joints_csv.write_text("q1,q2,q3,q4,q5,q6\n" + "\n".join(
        ",".join(repr(float(v)) for v in row) for row in q) + "\n")
    for payload, warned in (("175,50,30,200", True), ("175,0,0,200", False)):
        capsys.readouterr()
        assert main(["fk", "--parameters", str(parameters), "--joints", str(joints_csv),
                     "--payload", payload, "--out", str(tmp_path / "fk.csv")]) == 0
        # (the other warning: c2..c5's uncertainty under 175 kg, unloaded at calibration)
        lines = capsys.readouterr().err.splitlines()
        assert sum(line.startswith("warning: c6 was not identified") for line in lines) == \
            (1 if warned else 0)


def test_read_compliance_warns_of_a_gravity_away_from_the_identified_one(
        irb6600, unloaded_calibration):
    """The library's counterpart of the command line's --gravity warning: a `gravity` more
    than 0.01 deg from the direction parameters.json records warns (0.573 deg too, which the
    1 deg of before 0.2.22 let pass); the recorded one, a direction within 0.01 deg of it
    (0.0057 deg), or none given does not."""
    _, parameters = unloaded_calibration
    with pytest.warns(CalibkitWarning, match=r"`gravity` ceiling is 180 deg from"):
        ck.read_compliance(parameters, irb6600, payload_mass_kg=0.0, gravity="ceiling")
    tilted = (np.sin(np.radians(2.0)), 0.0, -np.cos(np.radians(2.0)))
    with pytest.warns(CalibkitWarning, match=r"is 2 deg from"):
        ck.read_compliance(parameters, irb6600, payload_mass_kg=0.0, gravity=tilted)
    with pytest.warns(CalibkitWarning, match=r"is 0.573 deg from"):
        ck.read_compliance(parameters, irb6600, payload_mass_kg=0.0, gravity=(0.01, 0.0, -1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        for gravity in (None, "floor", (1e-4, 0.0, -1.0)):
            ck.read_compliance(parameters, irb6600, payload_mass_kg=0.0, gravity=gravity)


def test_absorbed_loads_stay_with_their_joints_and_a_floor_joints_is_none(irb6600):
    """JointCompliance sorted the unidentified joints but not their absorbed loads (joint 1
    got joint 6's); a floor mount's joint 1, N for lack of any load, recorded its rounding
    (2.3e-13 Nm) as an absorbed load, which the warning then printed."""
    from tests.test_compliance_outputs import SETUP, compliant_data

    compliance = JointCompliance.of(irb6600, np.zeros(6), None, (5, 0), (-7.0, (90.0, 100.0)))
    assert compliance.unidentified == (0, 5)
    assert compliance.calibration_loads == ((90.0, 100.0), (-7.0, -7.0))
    with pytest.raises(ValueError, match="each once"):
        JointCompliance.of(irb6600, np.zeros(6), None, (0, 0), (1.0, 2.0))
    # calibkit 0.2.10's keyword, one constant load per joint
    assert JointCompliance.of(irb6600, np.zeros(6), None, (5,), absorbed=(-7.0,)) \
        .calibration_loads == ((-7.0, -7.0),)
    assert JointCompliance.of(irb6600, np.zeros(6), None, (5,),
                              absorbed=np.array([-7.0])).calibration_loads == ((-7.0, -7.0),)
    from calibkit.errors import InvalidOption

    for wrong in (dict(absorbed=5.0),
                  dict(absorbed=(1.0,), calibration_loads=np.array([1.0, 2.0]))):
        with pytest.raises(InvalidOption, match="`absorbed`"):
            JointCompliance.of(irb6600, np.zeros(6), None, (5,), **wrong)
    _, _, _, data = compliant_data(irb6600, SETUP, 0)
    options = IdentifyOptions(model="thesis", compliance=ComplianceOptions("all", SETUP))
    # the base identified: the measurement frame turns nothing, and joint 1 stands vertical
    at_use = ck.identify(irb6600, data, options, warn=False).joint_compliance()
    assert 0 in at_use.unidentified
    assert at_use.calibration_loads[at_use.unidentified.index(0)] == (0.0, 0.0)
    # in the robot's frame the calibrated alpha1 tilts joint 1 (by 2 urad here), and the
    # weight of the arm then loads it: a load, not rounding
    fit = ck.identify(irb6600, data, options, base_known=True, warn=False)
    at_use = fit.joint_compliance()
    load = GravityTorques(irb6600, SETUP).placed_at(fit.chain_values, False).torques(
        data.joints)[:, 0]
    assert 1e-3 < np.abs(load).max() < 1.0
    assert at_use.calibration_loads[at_use.unidentified.index(0)] == pytest.approx(
        (load.min(), load.max()), rel=1e-9)


def test_a_compliance_left_out_of_the_fit_warns_of_a_load_beyond_the_calibrations(
        irb6600, tmp_path):
    """A compliance asked for but not identified (fixed at 0 here; PRESS's dropped ones alike)
    is used as 0: fk under a heavier payload than the calibration's deflects that joint
    unseen. Only N compliances were warned of; now any that is 0 unidentified is, by how far
    the load at use leaves the range of the calibration poses (computed here from the
    gravity torques), from the library and from the files. Within that range, or for a
    compliance the model did not ask for, nothing is said."""
    from tests.test_compliance_outputs import compliant_data

    light = ComplianceSetup.from_mm(20.0, (0.0, 0.0, 100.0))
    heavy = ComplianceSetup.from_mm(175.0, (0.0, 0.0, 200.0))
    _, _, joints, data = compliant_data(irb6600, light, 1)
    fit = ck.identify(irb6600, data, IdentifyOptions(
        model="thesis", fixed=("c5",), compliance=ComplianceOptions("all", light)),
        base_known=True, warn=False)
    assert fit.status()[fit.space.table.index("c5")] == "-"
    # the calibrated robot's links' torques (the fit's; the URDF's differ by 1e-5)
    calibration_load = GravityTorques(irb6600, light).placed_at(
        fit.chain_values, False).torques(joints)[:, 4]
    low, high = calibration_load.min(), calibration_load.max()
    assert high - low > 100.0  # a load that varied: not one an offset takes in
    at_use = GravityTorques(irb6600, heavy).torques(joints)[:, 4]
    excess = max(at_use.max() - high, low - at_use.min())
    assert excess > 100.0
    fit.save(tmp_path / "fit")
    parameters = tmp_path / "fit" / "parameters.csv"
    import json

    record = json.loads((tmp_path / "fit" / "parameters.json").read_text())
    entry = record["compliance"]["joints"][4]
    assert entry["calibration_load_range"] == pytest.approx([low, high], rel=1e-12)
    assert "absorbed_load" not in entry  # a load that varied: none for calibkit 0.2.10
    for source in ("library", "file"):
        def compliance(setup, source=source):
            if source == "library":
                return fit.joint_compliance(setup)
            return ck.read_compliance(parameters, irb6600,
                                      payload_mass_kg=setup.payload_mass_kg,
                                      payload_com_tip_m=setup.payload_com_tip_m)
        with warnings.catch_warnings():
            warnings.simplefilter("error", CalibkitWarning)
            ck.forward_kinematics(irb6600, joints, fit.chain_values, compliance(light))
        with warnings.catch_warnings():  # another payload than the calibration's: said too
            warnings.filterwarnings("ignore", TRANSFER, CalibkitWarning)
            with pytest.warns(CalibkitWarning, match=r"^c5 was not identified") as caught:
                ck.forward_kinematics(irb6600, joints, fit.chain_values, compliance(heavy))
        text = str(caught[0].message)
        assert f"beyond the calibration's {low:.3g}..{high:.3g} Nm" in text, text
        assert float(text.split("joint 5 ")[1].split(" Nm")[0]) == pytest.approx(excess,
                                                                                rel=2e-3)
    asked = ck.identify(irb6600, data, IdentifyOptions(
        model="thesis", compliance=ComplianceOptions((2, 3), light)), base_known=True,
        warn=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        warnings.filterwarnings("ignore", TRANSFER, CalibkitWarning)
        ck.forward_kinematics(irb6600, joints, asked.chain_values,
                              asked.joint_compliance(heavy))


@pytest.mark.parametrize("entry, expected", [
    ({"calibration_load_range": [-30.0, 80.5]}, (-30.0, 80.5)),
    ({"absorbed_load": -185.0}, (-185.0, -185.0)),  # calibkit 0.2.10's constant load
    ({"calibration_load_range": [80.0, -30.0]}, "should be a range"),
    ({"calibration_load_range": [1.0]}, "should be a range"),
    ({"calibration_load_range": [0.0, "9"]}, "should be a range"),
    ({"absorbed_load": True}, "should be a load"),
    (None, "should be a list of joint objects"),  # the joints' list itself malformed
])
def test_a_recorded_calibration_load_is_a_range_or_an_error(tmp_path, entry, expected):
    """parameters.json's load range of a compliance not identified is read back (0.2.10's
    one `absorbed_load` as a constant range); a malformed one names the file, as the other
    records do (it would otherwise silence or invent the unmodelled-load warning)."""
    import json

    from calibkit.errors import InputError
    from calibkit.io.parameters_record import read_record

    parameters = tmp_path / "parameters.csv"
    parameters.write_text("name,identified\n")
    joints = [{"name": "c1"}, {"name": "c2", **entry}] if entry is not None else [{}, 3]
    (tmp_path / "parameters.json").write_text(json.dumps({"compliance": {
        "identified_with": {"payload_mass_kg": 0.0, "gravity_direction_base": [0, 0, -1]},
        "joints": joints}}))
    if isinstance(expected, str):
        with pytest.raises(InputError, match=expected if entry is None
                           else f"'{next(iter(entry))}' of joint 2 {expected}"):
            read_record(parameters)
        return
    record = read_record(parameters)
    assert record.unidentified(()) == (1,) and record.loads((0, 1)) == ((0.0, 0.0), expected)


def test_another_robots_compliances_are_refused(irb6600):
    """A UR10's JointCompliance (the same joint names) on a UR5 deflected it with the
    UR10's masses and lengths, 4.2 mm, without a word; an IRB 120's on the IRB 6600 failed
    with a ValueError deep in the kinematics. Both name `compliance` now; the robot's own
    (another Robot object of the same arm included) is taken."""
    from calibkit.errors import InvalidOption

    ur5, ur10 = ck.load_robot("ur5"), ck.load_robot("ur10")
    q = np.zeros(6)
    with pytest.raises(InvalidOption, match=r"`compliance`.*ur5.*those of ur10 \(another "
                                            r"geometry\)"):
        ck.forward_kinematics(ur5, q, compliance=JointCompliance.of(ur10, np.full(6, 1e-5)))
    foreign = JointCompliance.of(irb120_robot(), np.full(6, 1e-6))
    for call in (lambda: ck.forward_kinematics(irb6600, q, compliance=foreign),
                 lambda: ck.inverse_kinematics(irb6600, ck.forward_kinematics(irb6600, q)[0],
                                               compliance=foreign),
                 lambda: ck.correct(irb6600, irb6600.chain.table.nominal(),
                                    ck.forward_kinematics(irb6600, q), compliance=foreign)):
        with pytest.raises(InvalidOption, match=r"those of .*\(joints joint_1"):
            call()
    own = JointCompliance.of(ck.load_robot("ur5"), np.full(6, 1e-5))
    ck.forward_kinematics(ur5, q, compliance=own)


def test_a_setup_at_use_with_another_gravity_than_the_calibrations_warns(irb6600):
    """`Calibration.joint_compliance(ComplianceSetup.from_mm(kg, com))`, as api.md shows it,
    takes the setup's default floor mount: a ceiling calibration was then deflected the
    wrong way (7.7 mm) without a word. A gravity more than 1 deg from the identified one
    warns, as read_compliance does; the same mount does not."""
    from tests.test_compliance_outputs import compliant_data

    ceiling = ComplianceSetup.from_mm(100.0, (0.0, 0.0, 200.0), gravity="ceiling")
    _, _, _, data = compliant_data(irb6600, ceiling, 2)
    fit = ck.identify(irb6600, data, IdentifyOptions(
        model="thesis", compliance=ComplianceOptions("all", ceiling)), base_known=True,
        warn=False)
    with pytest.warns(CalibkitWarning, match=r"`setup`'s gravity \(0.0, 0.0, -1.0\) is 180 deg"):
        fit.joint_compliance(ComplianceSetup.from_mm(50.0, (0.0, 0.0, 100.0)))
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        fit.joint_compliance(ComplianceSetup.from_mm(50.0, (0.0, 0.0, 100.0),
                                                     gravity="ceiling"))
        fit.joint_compliance()


def test_a_load_negligible_beside_the_other_joints_is_not_warned_of(irb6600,
                                                                    unloaded_calibration):
    """c1 (not identified: a floor mount does not load joint 1) under a gravity tilted by
    0.2 mrad is loaded by a few Nm, a few ten-thousandths of the largest: no warning (review
    r221b: 2.7 Nm had warned on the documented workflow); tilted by 0.1 rad, joint 1 carries
    more than a thousandth of joint 2's load and it warns, with the torques of that tilt."""
    calibration, _ = unloaded_calibration
    q = np.random.default_rng(4).uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper,
                                         (30, 6))
    for tilt, warned in ((2e-4, False), (0.1, True)):
        gravity = (np.sin(tilt), 0.0, -np.cos(tilt))
        with warnings.catch_warnings():  # a mount tilted from the calibration's: warned
            warnings.simplefilter("ignore", CalibkitWarning)
            compliance = calibration.joint_compliance(ComplianceSetup.from_mm(
                175.0, (0.0, 0.0, 200.0), gravity=gravity))
        torques = compliance.gravity.torques(q)
        joint1 = float(np.max(np.abs(torques[:, 0])))
        share = joint1 / float(np.max(np.abs(torques)))
        assert joint1 > 1.0 and (share > 1e-3) == warned, (tilt, joint1, share)
        note = compliance.unmodelled_load(q)
        assert (note is not None and note.startswith("c1")) == warned, note


def test_read_calibration_asks_a_compliance_calibration_for_its_payload(irb6600,
                                                                         unloaded_calibration):
    """A saved calibration with compliances, read back by ck.read_calibration: the payload
    at use is asked for, as read_compliance asks (forgotten, it would deflect nothing), and
    given, its compliance deflects the joints as the calibration's own under that payload."""
    calibration, parameters = unloaded_calibration
    with pytest.raises(ck.InputError, match="give `payload_mass_kg` \\(0 for no payload\\)"):
        ck.read_calibration(parameters, irb6600)
    setup = ComplianceSetup.from_mm(100.0, (0.0, 0.0, 150.0))
    saved = ck.read_calibration(parameters, irb6600, payload_mass_kg=100.0,
                                payload_com_tip_m=(0.0, 0.0, 0.15))
    q = np.array([[0.3, 0.2, 0.1, 0.4, 0.9, -0.2]])
    np.testing.assert_allclose(saved.compliance.effective(q),
                               calibration.joint_compliance(setup).effective(q), atol=1e-12)
    assert saved.base_identified is False  # identified with the base known
