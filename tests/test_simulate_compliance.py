"""``simulate --compliance`` (issue #12 part 3): a simulated robot whose joints deflect under
gravity, identified with its compliances, against independent numbers: the deflected poses
solved by scipy, the Cramer-Rao bound from finite differences, the Monte Carlo spread over
the random sets, and the geometric-only fit of the same data."""

from __future__ import annotations

import csv
import dataclasses
import io
import json

import numpy as np
import pytest
from scipy.optimize import fsolve

from calibkit.cli import main
from calibkit.dynamics.gravity import GravityTorques
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.problem import CalibrationProblem
from calibkit.model.parametric import ParametricModel
from calibkit.report.html import simulation_report
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import load_robot
from calibkit.simulation.compliance import RULE_DEFLECTION_RMS, rule_stiffness
from calibkit.workflows.simulate import SimulationSettings, run_simulation
from calibkit.workflows.simulation_tables import estimation_errors_csv, simulation_summary
from tests.golden_run import EXPECTED, normalised
from tests.helpers import calibrated_urdf_torques
from tests.numeric_text import first_difference

# Monte Carlo sizes for the Cramer-Rao check. The measured candidates are drawn once for all
# random sets (the thesis's design), so the efficiency over the sets is itself a random
# number: its standard deviation, from the sets' linear estimators (the quadratic form of
# the one noise draw, 1 / sqrt(2 dof) with dof = tr(M)^2 / tr(M^2)), is about
# sqrt((1/sets + 1/candidates) / 2): 0.10 at the chapter's 300 candidates and 100 sets,
# 0.047-0.054 per compliance here on both robots, so [0.85, 1.15] is a 3-sigma window.
# Sizes chosen by that rule before the run; seed 0.
MONTE_CARLO = dict(candidates=400, select=12, random_sets=400, seed=0)
EFFICIENCY_WINDOW = (0.85, 1.15)
ROBOTS = {
    # name: payload (kg), centre of mass in the tip frame (mm), compliances with torque
    "irb6600": (175.0, (0.0, 0.0, 200.0), ["c2", "c3", "c4", "c5"]),
    "ur5": (5.0, (0.0, 0.0, 50.0), ["c2", "c3", "c4", "c5"]),
}


def compliant_settings(robot: str, **sizes) -> SimulationSettings:
    mass, com, _ = ROBOTS[robot]
    return SimulationSettings(robot=robot, compliance="all", payload_mass_kg=mass,
                              payload_com_tip_mm=com, **sizes)


class _LazyRuns(dict):
    """The Monte Carlo run of a robot, made when a test first asks for it (so that test
    workers that run only one robot's tests simulate only that robot)."""

    def __missing__(self, robot):
        self[robot] = run_simulation(compliant_settings(robot, **MONTE_CARLO))
        return self[robot]


@pytest.fixture(scope="module")
def monte_carlo():
    return _LazyRuns()


# Under pytest-xdist (--dist loadgroup) the tests of one robot's Monte Carlo run share a
# worker, so that no run is made twice.
@pytest.mark.parametrize("robot", [pytest.param(r, marks=pytest.mark.xdist_group(f"mc-{r}"))
                                   for r in ROBOTS])
def test_compliances_are_recovered_at_the_cramer_rao_bound(monte_carlo, robot):
    """Per compliance: RMS error over the 400 random sets / RMS of their Cramer-Rao standard
    deviations in [0.85, 1.15] (issue #12); the joints without gravity torque (1: floor
    mount; 6: payload and wrist on its axis) are not identifiable."""
    result = monte_carlo[robot]
    summary = simulation_summary(result)
    identified = [n for n in summary["identified"] if n.startswith("c")]
    assert identified == ROBOTS[robot][2]
    efficiency = {k: v for k, v in summary["efficiency_compliance"].items()
                  if k != "definition"}
    assert sorted(efficiency) == identified
    low, high = EFFICIENCY_WINDOW
    for name, ratio in efficiency.items():
        assert low <= ratio <= high, (name, ratio)
    # the efficiency is the estimation_errors.csv column of the compliance rows
    rows = {r["parameter"]: r for r in csv.DictReader(io.StringIO(
        estimation_errors_csv(result)))}
    for name in identified:
        assert rows[name]["unit"] == "urad/Nm"
        assert float(rows[name]["random_rms_over_crb_rms"]) == pytest.approx(efficiency[name],
                                                                            rel=1e-12)


@pytest.mark.xdist_group("mc-irb6600")
def test_cramer_rao_column_equals_finite_differences(monte_carlo):
    """crb_selected of the IRB 6600's selected set (urad/Nm for c2..c5, um, mrad) is
    sqrt(diag((J^T W J)^-1)) with J the central differences of the weighted residuals of
    the selected measurements at the reference parameters, under the torques of the
    reference's geometry (the links placed where it puts them, as every fit's are: review
    r226e M1)."""
    result = monte_carlo["irb6600"]
    free = list(result.selected.result.free)
    placed = dataclasses.replace(result.space, gravity=result.space.gravity.placed_at(
        result.space.chain_values(result.reference_values), False))
    problem = CalibrationProblem(placed, result.measured.subset(result.selected.rows))
    columns = []
    for index in free:
        parameter = result.space.table[index]
        step = 1e-9 if parameter.is_compliance else 1e-7  # rad/Nm; m or rad
        plus, minus = result.reference_values.copy(), result.reference_values.copy()
        plus[index] += step
        minus[index] -= step
        columns.append((problem.weighted(plus)[0] - problem.weighted(minus)[0]) / (2 * step))
    jacobian = np.array(columns).T
    bound = np.sqrt(np.diag(np.linalg.inv(jacobian.T @ jacobian)))
    rows = list(csv.DictReader(io.StringIO(estimation_errors_csv(result))))
    scales = {"urad/Nm": 1e6, "um": 1e6, "mrad": 1e3}
    for k, row in enumerate(rows):
        assert row["parameter"] == result.space.table[free[k]].name
        assert float(row["crb_selected"]) == pytest.approx(bound[k] * scales[row["unit"]],
                                                           rel=1e-4), row["parameter"]


@pytest.mark.xdist_group("mc-irb6600")
def test_geometric_only_fit_shows_the_error_compliance_leaves(monte_carlo):
    """The same selected poses identified without compliance: on the IRB 6600 with 175 kg
    (the deflection moves the tip by millimetres) its validation RMS is far above the
    compliant fit's, and its training RMS far above what its noise predicts; the compliant
    fit's training RMS is what the noise predicts and its validation RMS a plausible draw of
    its Cramer-Rao prediction."""
    summary = simulation_summary(monte_carlo["irb6600"])
    geometric = summary["geometric_only"]
    assert summary["true_compliance"]["point_motion_rms_mm"] > 3.0
    assert geometric["rms_after"]["position_mm"] > 20 * summary["rms_after"]["position_mm"]
    assert geometric["model_error"]["ratio"] > 10.0
    assert summary["model_error"]["ratio"] < 1.5
    for key in ("px_mm", "py_mm", "pz_mm", "ox_mrad", "oy_mrad", "oz_mrad"):
        # realised <= 3.29 x predicted with probability >= 99.9 % (tests/test_simulate.py)
        assert summary["rms_after"][key] <= 3.29 * summary["rms_after_cramer_rao"][key]
    assert geometric["n_parameters"] == 26 and summary["n_parameters"] == 30


@pytest.mark.xdist_group("mc-irb6600")
def test_the_report_shows_the_true_compliance_and_the_geometric_only_fit(monte_carlo):
    """report.html of simulate --compliance: the true stiffnesses (kNm/rad), the identified
    compliances, their efficiencies and the geometric-only validation RMS, as the summary
    gives them."""
    summary = simulation_summary(monte_carlo["irb6600"])
    text = simulation_report(summary, "name\n", "component\n")
    assert "The simulated robot's joint compliance" in text
    assert "Joint compliance under gravity" in text  # the selected set's fit
    for stiffness in irb6600.ASSUMED_STIFFNESS_NM_PER_RAD:
        assert f"<td>{stiffness * 1e-3:.4g}</td>" in text
    for name, ratio in summary["efficiency_compliance"].items():
        if name != "definition":
            assert f"{name} {ratio:.3f}" in text
    geometric = summary["geometric_only"]["rms_after"]["position_mm"]
    assert f"validate at {geometric:.4g} mm position RMS" in text


def _deflected_joints(gravity: GravityTorques, q: np.ndarray, c: np.ndarray) -> np.ndarray:
    """q_eff = q + c tau(q_eff) by scipy's root finder (not calibkit's fixed point)."""
    return fsolve(lambda x: x - q - c * gravity.torques(x), q, xtol=1e-12)


def test_simulated_poses_are_those_of_the_deflected_robot():
    """Every true pose is the rigid true geometry at the joints that solve
    q_eff = q + c tau(q_eff) (scipy's root finder), c = 1 / the IRB 6600's assumed
    stiffnesses, tau the gravity torques of the true robot's own URDF (its geometry's, since
    0.2.19); and they differ from the rigid robot's by millimetres."""
    settings = compliant_settings("irb6600", candidates=20, select=6, random_sets=0)
    result = run_simulation(settings)
    truth = result.true_values
    space = result.space
    np.testing.assert_array_equal(truth[space.compliance_indices],
                                  1.0 / np.array(irb6600.ASSUMED_STIFFNESS_NM_PER_RAD))
    # the true robot's own links' torques: its URDF (the true geometry's) read by Pinocchio
    torques = calibrated_urdf_torques(load_robot("irb6600"), truth[: space.n_chain],
                                      settings.compliance_setup)
    model = ParametricModel(space.chain, truth[: space.n_chain])
    moved = []
    for i, q in enumerate(result.joints):
        q_eff = fsolve(lambda x, q=q: x - q - truth[space.compliance_indices] * torques(x)[0],
                       q, xtol=1e-12)
        pose = model.fk(q_eff)
        np.testing.assert_allclose(result.exact.positions[i, 0], pose.translation, atol=1e-9)
        np.testing.assert_allclose(result.exact.rotations[i], pose.rotation, atol=1e-9)
        moved.append(np.linalg.norm(pose.translation - model.fk(q).translation))
    assert 1e-3 < np.sqrt(np.mean(np.square(moved))) < 20e-3
    # the measured poses are the true ones plus the stated noise
    noise = result.measured.positions - result.exact.positions
    assert 0.5 < np.std(noise) / 0.05e-3 < 1.5


def test_true_stiffness_defaults():
    """The IRB 120 takes its stated stiffnesses; a robot without stated values the rule:
    on the UR5 with 5 kg each joint with torque deflects 0.5 mrad RMS over 20,000 fresh
    random configurations (within their sampling error), joints 1 and 6 are rigid; given
    values win."""
    robot = load_robot("ur5")
    settings = compliant_settings("ur5")
    gravity = GravityTorques(robot, settings.compliance_setup)
    stiffness = np.array(rule_stiffness(robot, gravity))
    assert np.isinf(stiffness[[0, 5]]).all()
    rng = np.random.default_rng(12345)
    q = rng.uniform(robot.chain.lower, robot.chain.upper, (20_000, 6))
    rms = np.sqrt(np.mean((gravity.torques(q)[:, 1:5] / stiffness[1:5]) ** 2, axis=0))
    np.testing.assert_allclose(rms, RULE_DEFLECTION_RMS, rtol=0.03)
    small = dict(candidates=20, select=6, random_sets=0)
    ur5 = run_simulation(replace_settings(settings, **small))
    assert ur5.true_compliance.source == "rule"
    np.testing.assert_allclose(ur5.true_compliance.compliance[1:5], 1.0 / stiffness[1:5],
                               rtol=1e-12)
    assert simulation_summary(ur5)["settings"]["stiffness_nm_per_rad"][0] is None  # rigid
    irb = run_simulation(SimulationSettings(robot="irb120", compliance="J2,J3",
                                            payload_mass_kg=0.5, **small))
    assert irb.true_compliance.stiffness == irb120.STIFFNESS_NM_PER_RAD
    given = (1e5, 2e5, 3e5, 4e5, 5e5, float("inf"))
    run = run_simulation(replace_settings(settings, stiffness_nm_per_rad=given, **small))
    np.testing.assert_allclose(run.true_values[run.space.compliance_indices],
                               [1e-5, 5e-6, 1 / 3e5, 2.5e-6, 2e-6, 0.0])


def replace_settings(settings: SimulationSettings, **changes) -> SimulationSettings:
    return SimulationSettings(**{**settings.__dict__, **changes})


def test_identified_subset_leaves_the_other_compliances_as_model_error():
    """Identifying only c2, c3 while the true robot also deflects in joints 4 and 5: c4, c5
    are not in the model and the fit's training RMS exceeds what the noise predicts."""
    settings = replace_settings(compliant_settings("irb6600", candidates=60, select=20,
                                                   random_sets=0), compliance="J2,J3")
    summary = simulation_summary(run_simulation(settings))
    assert [n for n in summary["identified"] if n.startswith("c")] == ["c2", "c3"]
    status = {p["name"]: p["status"] for p in summary["compliance"]["parameters"]}
    assert status["c4"] == status["c5"] == "-"
    assert summary["model_error"]["ratio"] > 1.5
    assert summary["settings"]["compliance"] == ["J2", "J3"]


def _outputs(folder):
    files = {name: (folder / name).read_bytes() for name in
             ("estimation_errors.csv", "rms.csv", "candidates.csv")}
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("seconds")
    return files, summary


def test_jobs_give_the_same_bytes_with_compliance(tmp_path):
    arguments = ["simulate", "--compliance", "all", "--payload", "175,0,0,200",
                 "--candidates", "60", "--select", "10", "--random-sets", "6", "--no-report"]
    assert main([*arguments, "--jobs", "1", "--out", str(tmp_path / "one")]) == 0
    assert main([*arguments, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    one, two = _outputs(tmp_path / "one"), _outputs(tmp_path / "two")
    assert one == two
    assert b"c2,urad/Nm" in one[0]["estimation_errors.csv"]
    assert one[1]["settings"]["payload_mass_kg"] == 175.0


def test_compliance_none_is_the_simulation_of_before(tmp_path):
    """Explicit --compliance none (and the default --gravity floor) gives the pinned outputs
    of the golden simulate run (up to the rounding of the library build, as there)."""
    arguments = ["simulate", "--noise", "N1", "--candidates", "60", "--select", "10",
                 "--random-sets", "2", "--compliance", "none", "--gravity", "floor",
                 "--no-report", "--out", str(tmp_path / "sim")]
    assert main(arguments) == 0
    for name in ("summary.json", "estimation_errors.csv", "rms.csv", "candidates.csv"):
        difference = first_difference((EXPECTED / "sim" / name).read_text(),
                                      normalised(tmp_path / "sim" / name, tmp_path))
        assert difference is None, f"{name}: {difference}"


@pytest.mark.parametrize("changes, error", [
    (dict(payload_mass_kg=10.0), InputError),
    (dict(gravity="ceiling"), InputError),
    (dict(stiffness_nm_per_rad=(1e5,) * 6), InputError),
    (dict(compliance="J9"), InvalidOption),
    (dict(compliance="all", stiffness_nm_per_rad=(1e5, -1.0)), InvalidOption),
    (dict(compliance="all", stiffness_nm_per_rad=(0.5,) * 6), InvalidOption),
])
def test_bad_compliance_settings(changes, error):
    with pytest.raises(error):
        settings = SimulationSettings(**changes)
        run_simulation(replace_settings(settings, candidates=20, select=6, random_sets=0))


@pytest.mark.parametrize("arguments, message", [
    (["--payload", "5"], "--payload"),
    (["--compliance", "all", "--stiffness", "1e5,2e5"], "6 values"),
    (["--compliance", "all", "--stiffness", "1e5,x"], "--stiffness takes"),
    # a compliance beyond 1 rad/Nm is no robot's: an input error, not a failed deflection
    (["--compliance", "all", "--stiffness", "1e-300,1e5,1e5,1e5,1e5,1e5"], "each >= 1"),
])
def test_cli_errors(tmp_path, capsys, arguments, message):
    assert main(["simulate", *arguments, "--out", str(tmp_path / "x")]) == 2
    assert message in capsys.readouterr().err


def test_marker_positions_with_compliance():
    """Marker positions: the offsets stay after c1..cN in the table and start at the given
    offsets; the compliances are identified with them."""
    settings = SimulationSettings(robot="irb6600", compliance="all", payload_mass_kg=175.0,
                                  measure="position",
                                  markers_mm=((0.0, 0.0, 100.0), (100.0, 0.0, 0.0),
                                              (0.0, 100.0, 0.0)),
                                  candidates=60, select=20, random_sets=0)
    result = run_simulation(settings)
    space = result.space
    assert space.marker_start == space.n_chain + 6
    np.testing.assert_allclose(result.true_values[space.marker_start:],
                               [0, 0, 0.1, 0.1, 0, 0, 0, 0.1, 0])
    names = simulation_summary(result)["identified"]
    assert {"c2", "c3", "c4", "c5"} <= set(names)


def test_the_rule_compares_a_torque_with_torques():
    """TIAGo's torso (prismatic) carries ~185 N: against it, as the largest "torque" of all
    joints, the wrist's ~0.1 Nm was negligible and the simulated wrist rigid, while the
    identification calls its compliance identifiable. Both now compare within a joint's
    kind: the wrist gets a stiffness, arm_1 (vertical axis, no torque) stays rigid."""
    from tests.gravity_robots import tiago  # noqa: PLC0415

    robot = tiago()
    stiffness = rule_stiffness(robot, GravityTorques(robot))
    assert np.isinf(stiffness[1]) and np.isfinite(stiffness[0])
    assert np.isfinite(stiffness[7]) and stiffness[7] < stiffness[6]


def test_the_rule_keeps_a_joint_of_a_thousandth_of_the_torque_rigid():
    """The rule's rigid joints stay those below 1e-3 of the largest torque of their kind
    (RULE_RIGID_TORQUE_FRACTION), whatever the identification's N rule (1e-4 since 0.2.26):
    an IRB 6600 0.3 mrad off level loads joint 1 with 1e-4..1e-3 of joint 2's RMS torque
    (measured here with the gravity model at 2,000 uniform joints), and the rule keeps it
    rigid rather than soft enough to turn 0.5 mrad under that torque."""
    from calibkit.dynamics.setup import ComplianceSetup

    robot = load_robot("irb6600")
    tilt = 3e-4
    gravity = GravityTorques(robot, ComplianceSetup(
        gravity_direction_base=(0.0, np.sin(tilt), -np.cos(tilt))))
    lower, upper = robot.chain.joints.sampling_bounds()
    q = np.random.default_rng(5).uniform(lower, upper, (2000, 6))
    rms = np.sqrt(np.mean(gravity.torques(q) ** 2, axis=0))
    assert 1e-4 < rms[0] / rms.max() < 1e-3
    stiffness = rule_stiffness(robot, gravity)
    assert stiffness[0] == float("inf") and np.all(np.isfinite(stiffness[1:5]))


def test_the_cramer_rao_bound_takes_the_reference_fits_torques(tmp_path):
    """Review r226e M1: the Cramer-Rao Jacobians took the compliances' torques of the URDF's
    geometry, while every fit takes those of its own (and of the gravity it places): under
    gravity 0.5 mrad off the base's -z, joint 1's torque is all of that tilt, and c1's bound
    came out 3.5 times the fit's own standard error. The selected set's c1 bound against the
    standard error of an identification of the selected rows of candidates.csv (read back
    here, the stated sigmas a-priori): within 15 %."""
    import csv

    import pinocchio as pin

    import calibkit as ck

    settings = SimulationSettings(noise="N1", candidates=150, select=30, random_sets=0,
                                  compliance="all", payload_mass_kg=175.0,
                                  payload_com_tip_mm=(0.0, 0.0, 200.0),
                                  gravity=(0.0005, 0.0, -1.0))
    ck.simulate(settings).save(tmp_path / "sim", report=False)
    bound = {row["parameter"]: float(row["crb_selected"]) for row in
             csv.DictReader(open(tmp_path / "sim" / "estimation_errors.csv"))}["c1"]
    selected = [row for row in csv.DictReader(open(tmp_path / "sim" / "candidates.csv"))
                if row["selected"] == "1"]
    q = np.array([[float(row[f"q{k}"]) for k in range(1, 7)] for row in selected])
    positions = np.array([[float(row[c]) for c in "xyz"] for row in selected]) / 1e3
    rotations = np.array([pin.rpy.rpyToMatrix(*(float(row[c]) for c in ("gx", "gy", "gz")))
                          for row in selected])
    data = ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_position_m=5e-5,
                                         sigma_rotation_rad=2.5e-4)
    setup = ck.ComplianceSetup(175.0, (0.0, 0.0, 0.2), gravity_direction_base=(
        0.0005, 0.0, -1.0))
    fit = ck.identify(load_robot("irb6600"), data, ck.IdentifyOptions(
        model="thesis", variance_factor="a-priori",
        compliance=ck.ComplianceOptions("all", setup)), base_known=True, warn=False)
    std = fit.std_error[fit.result.space.table.index("c1")] * 1e6  # urad/Nm
    assert bound == pytest.approx(std, rel=0.15)
