"""Gravity torques of a calibrated (or true) geometry (GravityTorques.placed_at) against two
independent computations: the potential-energy gradient of the robot's calibrated URDF read by
yourdfpy, and that URDF's Pinocchio gravity; and an identification of a robot whose links
weigh where its own geometry puts them (review r219 F1: with the URDF's torques the fit kept a
bias of a third of the noise and standard errors 1.2-1.5 times too small)."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import fsolve

import calibkit as ck
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InputError
from calibkit.export.calibrated_urdf import calibrated_urdf
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions
from calibkit.measurements import MeasurementSet
from calibkit.model.base_fold import BASE_NAMES
from calibkit.robots import irb6600 as irb6600_spec
from calibkit.robots.registry import load_robot
from tests.gravity_robots import irb120_robot, tiago
from tests.helpers import calibrated_urdf_torques
from tests.test_gravity_torques import TILTED, PotentialEnergy, random_joints

ROBOTS = {"irb6600": lambda: load_robot("irb6600"), "ur5": lambda: load_robot("ur5"),
          "irb120": irb120_robot, "tiago": tiago}
CASES = [("irb6600", ComplianceSetup(175.0, (0.05, -0.1, 0.2))),
         ("ur5", ComplianceSetup(3.0, (0.01, 0.02, 0.08), gravity_direction_base=TILTED)),
         ("irb120", ComplianceSetup(0.5, (0.0, 0.01, 0.05))),
         ("tiago", ComplianceSetup(0.8, (0.02, 0.0, 0.1)))]  # a prismatic torso


def perturbed(robot, seed: int, scale: float = 2e-3) -> np.ndarray:
    """Every chain parameter of ``robot`` moved by N(0, scale) (m, rad)."""
    rng = np.random.default_rng(seed)
    return robot.chain.table.nominal() + rng.normal(0.0, scale, len(robot.chain.table))


@pytest.mark.parametrize("name, setup", CASES)
def test_placed_at_the_nominal_values_is_the_urdfs(name, setup):
    robot = ROBOTS[name]()
    gravity = GravityTorques(robot, setup)
    q = random_joints(robot, 6, seed=2)
    placed = gravity.placed_at(robot.chain.table.nominal(), False)
    assert placed.placed and not gravity.placed
    scale = np.abs(gravity.torques(q)).max()
    np.testing.assert_allclose(placed.torques(q), gravity.torques(q), rtol=0,
                               atol=1e-12 * scale)


@pytest.mark.parametrize("name, setup", CASES)
def test_placed_at_a_geometry_is_its_calibrated_urdfs(name, setup, tmp_path):
    """The calibrated URDF (every chain parameter 2 mm / 2 mrad off) written to a file: minus
    the gradient of its links' and payload's potential energy (yourdfpy, central
    differences) and its Pinocchio gravity are the placed torques, which differ from the
    URDF's by far more than the comparison's error."""
    robot = ROBOTS[name]()
    values = perturbed(robot, seed=5)
    path = Path(tmp_path) / "calibrated.urdf"
    path.write_text(calibrated_urdf(robot, robot.chain, values, base_identified=False).text)
    energy = PotentialEnergy(SimpleNamespace(urdf_path=path, chain=robot.chain), setup)
    q = random_joints(robot, 4, seed=7)
    gravity = GravityTorques(robot, setup)
    placed = gravity.placed_at(values, False).torques(q)
    expected = np.array([energy.torques(row) for row in q])
    scale = np.abs(expected).max()
    np.testing.assert_allclose(placed, expected, rtol=0, atol=1e-6 * scale)
    np.testing.assert_allclose(placed, calibrated_urdf_torques(robot, values, setup)(q),
                               rtol=0, atol=1e-11 * scale)
    assert np.abs(gravity.torques(q) - expected).max() > 100 * 1e-6 * scale


def test_the_measurement_frame_turns_nothing():
    """base_identified: base_x..base_rz place the measurement frame, metres and radians
    away, which leaves the torques those of the rest of the geometry; in the robot frame
    (False) they tilt joint 1 and count."""
    robot = load_robot("ur5")
    setup = ComplianceSetup(3.0, (0.01, 0.02, 0.08))
    gravity = GravityTorques(robot, setup)
    values = perturbed(robot, seed=3)
    far = values.copy()
    base = [robot.chain.table.index(n) for n in BASE_NAMES]
    far[base] = (2.0, -1.5, 0.7, 0.4, -0.3, 2.0)
    rest = values.copy()
    rest[base] = robot.chain.table.nominal()[base]
    q = random_joints(robot, 5, seed=4)
    np.testing.assert_array_equal(gravity.placed_at(far, True).torques(q),
                                  gravity.placed_at(rest, False).torques(q))
    assert np.abs(gravity.placed_at(far, False).torques(q)
                  - gravity.placed_at(rest, False).torques(q)).max() > 1.0


SETUP_175 = ComplianceSetup.from_mm(175.0, (0.0, 0.0, 200.0))


def deflected_true_poses(robot, values, compliances, joints) -> MeasurementSet:
    """Noise-free full poses (the robot frame) of the true robot ``values`` whose joints
    deflect under the torques of its own links (its calibrated URDF's,
    :func:`calibrated_urdf_torques`): q_eff = q + c tau(q_eff) by scipy's root finder, the
    rigid robot's poses at q_eff recorded against the commanded q."""
    torques = calibrated_urdf_torques(robot, values, SETUP_175)
    deflected = np.array([fsolve(lambda x, q=q: x - q - compliances * torques(x)[0], q,
                                 xtol=1e-12) for q in joints])
    rigid = ck.simulate_measurements(robot, deflected, values, sigma_position_m=1e-5,
                                     sigma_rotation_rad=1e-5)
    return dataclasses.replace(rigid, joints=np.array(joints))


@pytest.fixture(scope="module")
def heavy_irb6600():
    """The IRB 6600 at 175 kg, its geometry 1 mm / 1 mrad off, its assumed stiffnesses:
    60 noise-free training poses and 100 held out."""
    robot = load_robot("irb6600")
    values = perturbed(robot, seed=11, scale=1e-3)
    compliances = 1.0 / np.asarray(irb6600_spec.ASSUMED_STIFFNESS_NM_PER_RAD)
    rng = np.random.default_rng(12)
    chain = robot.chain
    training = rng.uniform(0.9 * chain.lower, 0.9 * chain.upper, (60, chain.n_joints))
    held_out = rng.uniform(0.9 * chain.lower, 0.9 * chain.upper, (100, chain.n_joints))
    return (robot, values, deflected_true_poses(robot, values, compliances, training),
            deflected_true_poses(robot, values, compliances, held_out))


def test_a_robot_whose_links_weigh_where_its_geometry_puts_them_is_calibrated(heavy_irb6600):
    """Noise-free data of that robot, identified with every compliance: the calibrated
    robot's held-out positions (ck.forward_kinematics with the calibration's compliances)
    are within 2 um of the truth (0.7 um), where the URDF's torques left 7.7 um (r219 F1):
    the fit's geometry is the truth's only up to what the poses cannot tell apart, and the
    torques of the rest."""
    robot, _, training, held_out = heavy_irb6600
    options = IdentifyOptions(model="complete",
                              compliance=ComplianceOptions("all", SETUP_175))
    fit = ck.identify(robot, training, options, base_known=True, warn=False)
    assert fit.result.space.gravity.placed
    compliance = fit.joint_compliance()
    predicted = ck.forward_kinematics(robot, held_out.joints, fit.chain_values, compliance)
    error = np.linalg.norm([pose.translation for pose in predicted]
                           - held_out.positions[:, 0], axis=1)
    assert np.sqrt(np.mean(error ** 2)) < 2e-6
    q = held_out.joints
    np.testing.assert_allclose(compliance.gravity.torques(q),
                               fit.result.space.gravity.torques(q), rtol=1e-9, atol=1e-9)


def test_the_saved_calibration_deflects_with_its_own_geometrys_torques(heavy_irb6600,
                                                                       tmp_path):
    """From the files: ck.read_compliance of the saved parameters.csv, and the fk command,
    deflect the joints under the calibrated geometry's torques as the calibration does."""
    from calibkit.cli import main  # noqa: PLC0415

    robot, _, training, held_out = heavy_irb6600
    options = IdentifyOptions(model="complete", compliance=ComplianceOptions("all", SETUP_175))
    fit = ck.identify(robot, training, options, base_known=True, warn=False)
    fit.save(tmp_path / "fit")
    parameters = tmp_path / "fit" / "parameters.csv"
    q = held_out.joints[:20]
    read = ck.read_compliance(parameters, robot, payload_mass_kg=175.0,
                              payload_com_tip_m=(0.0, 0.0, 0.2))
    np.testing.assert_allclose(read.gravity.torques(q), fit.result.space.gravity.torques(q),
                               rtol=1e-7, atol=1e-6)
    expected = ck.forward_kinematics(robot, q, fit.chain_values, fit.joint_compliance())
    joints = tmp_path / "joints.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(f"{v:.17g}" for v in row) + "\n" for row in q))
    assert main(["fk", "--parameters", str(parameters), "--joints", str(joints), "--payload",
                 "175,0,0,200", "--out", str(tmp_path / "fk.csv")]) == 0
    from tests.helpers import columns, read_rows  # noqa: PLC0415

    _, rows = read_rows(tmp_path / "fk.csv")
    written_mm = columns(rows, ["x", "y", "z"])
    np.testing.assert_allclose(written_mm, [1e3 * pose.translation for pose in expected],
                               rtol=0, atol=2e-4)


def test_a_compliance_calibrations_values_used_rigid_warn(heavy_irb6600, tmp_path):
    """r219 F2: ck.correct with a compliance calibration's chain_values and no `compliance`
    returned the rigid robot's joints without a word (13 mm off on a 210 kg arm). Now fk, ik
    and correct warn, for the calibration's values and for read_parameters of its file; with
    the compliances, or with a geometric calibration's values, nothing is said."""
    import warnings  # noqa: PLC0415

    from calibkit.errors import CalibkitWarning  # noqa: PLC0415

    robot, _, training, held_out = heavy_irb6600
    options = IdentifyOptions(model="complete", compliance=ComplianceOptions("all", SETUP_175))
    fit = ck.identify(robot, training, options, base_known=True, warn=False)
    fit.save(tmp_path / "fit")
    q = held_out.joints[:3]
    target = ck.forward_kinematics(robot, q[0], fit.chain_values, fit.joint_compliance())[0]
    rigid = "identified joint compliances, but no `compliance` is given"
    parameters = tmp_path / "fit" / "parameters.csv"
    from_file = ck.read_parameters(parameters, robot)  # the file's, named as such
    with pytest.warns(CalibkitWarning, match=f"are those of {parameters}, which {rigid}"):
        ck.forward_kinematics(robot, q, from_file)
    for values in (fit.chain_values, from_file, np.array(fit.chain_values)):
        with pytest.warns(CalibkitWarning, match=rigid):
            ck.forward_kinematics(robot, q, values)
        with pytest.warns(CalibkitWarning, match=rigid):
            ck.inverse_kinematics(robot, target, values, seed=q[0])
        with pytest.warns(CalibkitWarning, match=rigid):
            ck.correct(robot, values, [target], seeds=q[:1])
    geometric = ck.identify(robot, training, IdentifyOptions(model="complete"),
                            base_known=True, warn=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        ck.forward_kinematics(robot, q, fit.chain_values, fit.joint_compliance())
        ck.correct(robot, fit.chain_values, [target], seeds=q[:1],
                   compliance=fit.joint_compliance())
        ck.forward_kinematics(robot, q, geometric.chain_values)


def test_a_urdf_that_is_not_the_chains_model_is_refused(tmp_path):
    """The IRB 6600 with its URDF's joint 4 moved 1 mm off its MDH axis: the bodies cannot
    be placed by the chain's parameters (the calibrated URDF refuses it too)."""
    from dataclasses import replace  # noqa: PLC0415

    robot = load_robot("irb6600")
    moved = tmp_path / "moved.urdf"
    moved.write_text(robot.urdf_path.read_text().replace('<origin xyz="0.2 1.142',
                                                         '<origin xyz="0.201 1.142'))
    gravity = GravityTorques(replace(robot, urdf_path=moved), ComplianceSetup(100.0))
    with pytest.raises(InputError, match="joint q4 of the URDF is not joint 4 of the chain"):
        gravity.placed_at(robot.chain.table.nominal(), False)


def test_a_calibration_before_0_2_19_is_used_with_the_torques_it_was_fitted_under(
        heavy_irb6600, tmp_path):
    """parameters.json records the torques' geometry (compliance.identified_with.torques_at);
    a file without it (calibkit 0.2.18 and before, fitted under the URDF's torques) is used
    under the URDF's torques, as it was fitted (r219b F2: silently the new ones); a value
    that is neither is refused."""
    import json  # noqa: PLC0415

    robot, _, training, held_out = heavy_irb6600
    options = IdentifyOptions(model="complete", compliance=ComplianceOptions("all", SETUP_175))
    fit = ck.identify(robot, training, options, base_known=True, warn=False)
    fit.save(tmp_path / "fit", report=False)
    parameters, record = tmp_path / "fit" / "parameters.csv", tmp_path / "fit" / "parameters.json"
    document = json.loads(record.read_text())
    assert document["compliance"]["identified_with"]["torques_at"] == "calibrated geometry"
    q = held_out.joints[:10]

    def read():
        return ck.read_compliance(parameters, robot, payload_mass_kg=175.0,
                                  payload_com_tip_m=(0.0, 0.0, 0.2))

    assert read().gravity.placed
    del document["compliance"]["identified_with"]["torques_at"]
    record.write_text(json.dumps(document))
    old = read()
    assert not old.gravity.placed
    np.testing.assert_array_equal(old.gravity.torques(q),
                                  GravityTorques(robot, SETUP_175).torques(q))
    document["compliance"]["identified_with"]["torques_at"] = "the moon"
    record.write_text(json.dumps(document))
    with pytest.raises(InputError, match="'torques_at' should be \"calibrated geometry\""):
        read()
