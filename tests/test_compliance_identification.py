"""Identification with joint compliance: identifiability (no torque: N; mounts), torques from
the payload alone without inertials, recovery of simulated compliances at the Cramer-Rao
bound, the compliance report against an independent computation, the model-error indicator,
PRESS choosing compliance terms."""

from __future__ import annotations

import json
import re
from dataclasses import replace

import numpy as np
import pytest

import calibkit as ck
from calibkit.dynamics.deflection import deflect
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.compliance import ComplianceOptions, compliance_joints
from calibkit.identification.identifiability import (
    _STRUCTURAL_CACHE,
    structural_identifiability,
)
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.stepwise import forward_selection
from calibkit.identification.summary import identification_summary
from calibkit.measurements import MeasurementKind
from calibkit.model.joints import JointType
from calibkit.robots import irb120
from calibkit.robots.registry import load_robot
from calibkit.simulation.measurements import simulate_measurements
from tests.gravity_robots import irb120_robot, tiago

SIGMA = 2e-5  # 0.02 mm, a laser tracker
REFLECTORS = (0.06, 0.0, 0.025, -0.03, 0.052, 0.025, -0.03, -0.052, 0.025)
ALL = range(6)


@pytest.fixture(scope="module")
def robot():
    return irb120_robot()


def statuses(robot, setup, kind=MeasurementKind.POSITION):
    gravity = GravityTorques(robot, setup)
    markers = (1,) if kind is MeasurementKind.POSITION else ()
    space = ParameterSpace.build(robot.chain, markers, gravity)
    values = space.table.nominal().copy()
    if markers:
        values[space.marker_start:] = REFLECTORS[:3]
    found = structural_identifiability(space, kind, values,
                                       candidate_parameters(space, "complete", kind, True, ALL))
    return {space.table[int(i)].name: found.status(int(i)) for i in space.compliance_indices}


def test_joint_one_of_floor_and_ceiling_mounts_is_n_a_wall_mount_identifies_it(robot):
    floor = statuses(robot, ComplianceSetup.from_mm(0.5, (30.0, 0.0, 50.0)))
    ceiling = statuses(robot, ComplianceSetup.from_mm(0.5, (30.0, 0.0, 50.0), "ceiling"))
    wall = statuses(robot, ComplianceSetup.from_mm(0.5, (30.0, 0.0, 50.0), (1.0, 0.0, 0.0)))
    assert floor == ceiling == {"c1": "N", "c2": "I", "c3": "I", "c4": "I", "c5": "I",
                                "c6": "I"}
    assert wall["c1"] == "I"
    pose = statuses(robot, ComplianceSetup.from_mm(0.5, (30.0, 0.0, 50.0)),
                    MeasurementKind.POSE)
    assert pose == floor


def test_asking_only_for_what_cannot_be_identified_is_warned_of(robot):
    """--compliance J1 on a floor mount: c1 is N and the fit geometric, and nothing said so;
    the notes called compliances that were not asked for "only c x mass". Now one warning
    names them, and a compliance not in the fit is identifiable as nothing."""
    setup = ComplianceSetup.from_mm(3.0, (30.0, 0.0, 50.0))
    gravity = GravityTorques(robot, setup)
    space = ParameterSpace.build(robot.chain, (), gravity)
    rng = np.random.default_rng(3)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (30, 6))
    data = simulate_measurements(space, space.table.nominal(), joints, MeasurementKind.POSE,
                                 SIGMA, 1e-4, rng)
    fits = {}
    for joints_asked in ("J1", "J1,J3"):
        options = IdentifyOptions(model="complete", identify_base=False,
                                  compliance=ComplianceOptions(joints_asked, setup))
        fits[joints_asked] = identify(robot.chain, data, options, gravity=gravity).compliance
    only_c1 = fits["J1"]
    assert [e.status for e in only_c1.estimates][:2] == ["N", "-"]
    assert len(only_c1.warnings) == 1 and only_c1.warnings[0].startswith(
        "none of the compliances asked for (c1) can be identified")
    carried = [e for e in only_c1.estimates if e.status == "-" and e.payload_share >= 0.8]
    assert carried and not any(e.product_only for e in carried)  # wrist joints under 3 kg
    assert not any(w.startswith("none of the compliances") for w in fits["J1,J3"].warnings)


def test_a_joint_with_negligible_torque_is_n(robot):
    """The payload on joint 6's axis: its torque is the flange's 1e-4 Nm against 16 Nm on
    joint 2 (below NEGLIGIBLE_TORQUE_FRACTION): N; an off-axis payload makes it I."""
    on_axis = statuses(robot, ComplianceSetup.from_mm(0.5, (0.0, 0.0, 50.0)))
    assert on_axis["c6"] == "N" and on_axis["c5"] == "I"


def urdf_without_inertials(tmp_path):
    text = irb120.URDF_PATH.read_text()
    stripped = re.sub(r"<inertial>.*?</inertial>", "", text, flags=re.S)
    assert "<inertial>" not in stripped and stripped != text
    path = tmp_path / "irb120_no_inertials.urdf"
    path.write_text(stripped)
    return load_robot(str(path), irb120.BASE_NAME, irb120.TIP_NAME)


def test_without_inertials_the_payload_alone_gives_torques(tmp_path):
    bare = urdf_without_inertials(tmp_path)
    none = statuses(bare, ComplianceSetup())
    assert set(none.values()) == {"N"}  # no inertials, no payload: nothing carries a torque
    loaded = statuses(bare, ComplianceSetup.from_mm(2.0, (30.0, 0.0, 50.0)))
    assert loaded == {"c1": "N", "c2": "I", "c3": "I", "c4": "I", "c5": "I", "c6": "I"}
    # and the fit says so: every torque is the payload's, only c x mass is identified
    gravity = GravityTorques(bare, ComplianceSetup.from_mm(2.0, (30.0, 0.0, 50.0)))
    result, _, _ = simulated_fit(bare, gravity, 40, seed=5)
    summary = result.compliance.summary()
    assert summary["torque_source"] == "payload only (the URDF has no inertials)"
    identified = [p for p in summary["parameters"] if p["status"] == "I"]
    assert identified and all(p["identifiable_as"] == "c*m" and p["stiffness"] is None
                              for p in identified)
    assert any("no link inertials" in note for note in summary["notes"])


def test_links_the_urdf_gives_no_mass_are_named(tmp_path):
    """An IRB 120 whose link_4 has no inertial: its torques leave that link out, and the
    compliance block now says which joint's links weigh nothing (before: no word)."""
    text = irb120.URDF_PATH.read_text()
    start = text.index('<link name="link_4">')
    end = text.index("</inertial>", start) + len("</inertial>")
    inertial = text.index("<inertial>", start)
    path = tmp_path / "irb120_light.urdf"
    path.write_text(text[:inertial] + text[end:])
    light = load_robot(str(path), irb120.BASE_NAME, irb120.TIP_NAME)
    gravity = GravityTorques(light, ComplianceSetup.from_mm(0.5, (30.0, 0.0, 50.0)))
    assert gravity.massless_joints == ("joint_4",)
    assert GravityTorques(irb120_robot()).massless_joints == ()
    result, _, _ = simulated_fit(light, gravity, 40, seed=3)
    notes = result.compliance.summary()["notes"]
    assert any("no mass to the links that joint(s) joint_4 carry" in note for note in notes)


def test_the_structural_cache_knows_the_torques(tmp_path):
    """Two set-ups of one chain differ only in their torques: no stale cache entry."""
    bare = urdf_without_inertials(tmp_path)
    _STRUCTURAL_CACHE.clear()
    first = statuses(bare, ComplianceSetup.from_mm(2.0, (30.0, 0.0, 50.0)))
    second = statuses(bare, ComplianceSetup())
    assert first["c2"] == "I" and second["c2"] == "N"


def truth(space, rng, stiffness=irb120.STIFFNESS_NM_PER_RAD):
    values = space.table.nominal().copy()
    geometric = [i for i, p in enumerate(space.table) if p.link not in ("base", "0", "tool")
                 and not p.is_compliance and not p.link.startswith("marker")]
    values[geometric] += rng.normal(0.0, 3e-4, len(geometric))
    values[space.compliance_indices] = 1.0 / np.asarray(stiffness)
    values[space.marker_start:] = REFLECTORS
    return values


def simulated_fit(robot, gravity, count, seed, options=None, true_values=None, noise=SIGMA):
    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    rng = np.random.default_rng(seed)
    true_values = truth(space, rng) if true_values is None else true_values
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = rng.uniform(0.8 * lower, 0.8 * upper, (count, 6))
    data = simulate_measurements(space, true_values, joints, MeasurementKind.POSITION, noise,
                                 1.0, rng)
    start = space.table.nominal().copy()
    start[space.marker_start:] = true_values[space.marker_start:] + 1e-3
    options = options or IdentifyOptions(model="complete", identify_base=True,
                                         compliance=ComplianceOptions("all", gravity.setup))
    return identify(robot.chain, data, options, start, gravity), true_values, data


@pytest.fixture(scope="module")
def gravity(robot):
    return GravityTorques(robot, ComplianceSetup.from_mm(0.5, (0.0, 0.0, 0.0)))


def test_compliances_are_recovered_within_their_standard_errors(robot, gravity):
    result, true_values, _ = simulated_fit(robot, gravity, 60, seed=1)
    space = result.space
    assert result.converged
    assert result.status()[space.n_chain:space.marker_start] == ["N", "I", "I", "I", "I", "N"]
    free = list(result.free)
    error = (result.estimate - true_values)[free] / result.std_error[free]
    compliance = [free.index(int(i)) for i in space.compliance_indices if int(i) in free]
    assert len(compliance) == 4 and np.all(np.abs(error[compliance]) < 4.0)
    stiffness = [e.stiffness for e in result.compliance.estimates]
    np.testing.assert_allclose(stiffness[1:3], irb120.STIFFNESS_NM_PER_RAD[1:3], rtol=0.03)


def test_compliances_reach_the_cramer_rao_bound(robot, gravity):
    """Monte Carlo over noise draws on fixed poses: the scatter of each compliance against
    the reported standard error (the bound at the solution). 150 runs: the variance ratio is
    chi2(149)/149, inside [0.7, 1.35] with probability 0.998 for each compliance."""
    _, true_values, data = simulated_fit(robot, gravity, 40, seed=2)
    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions("all", gravity.setup))
    exact = simulate_measurements(space, true_values, data.joints, data.kind, SIGMA, 1.0, None)
    rng = np.random.default_rng(3)
    estimates, bound = [], None
    for _ in range(150):
        noisy = replace(exact, positions=exact.positions
                        + rng.normal(0.0, SIGMA, exact.positions.shape))
        result = identify(robot.chain, noisy, options, true_values, gravity)
        estimates.append(result.estimate[space.compliance_indices[1:5]])
        bound = result.std_error[space.compliance_indices[1:5]] if bound is None else bound
    scatter = np.std(estimates, axis=0, ddof=1)
    efficiency = scatter ** 2 / bound ** 2
    assert np.all((efficiency > 0.7) & (efficiency < 1.35)), efficiency
    assert np.all(np.abs(np.mean(estimates, axis=0) - true_values[
        space.compliance_indices[1:5]]) < 4 * bound / np.sqrt(150))


def test_the_report_matches_an_independent_computation(robot, gravity):
    result, true_values, data = simulated_fit(robot, gravity, 50, seed=4)
    fit = result.compliance
    space = result.space
    c = space.compliance_values(result.estimate)
    # the torques of the fitted robot's links (the fit's model), not the URDF's; the base
    # identified places the measurement frame, which turns nothing
    assert space.gravity.placed
    fitted = gravity.placed_at(space.chain_values(result.estimate), True)
    q_eff = deflect(fitted, data.joints, c).q_effective
    moved = c * fitted.torques(q_eff)  # c tau at the deflected joints
    share = fitted.payload_torque_share(data.joints)
    rms = np.sqrt(np.mean(fitted.torques(data.joints) ** 2, axis=0))
    for j, estimate in enumerate(fit.estimates):
        # the torques reported are those of the fitted robot too (r219c: the URDF's)
        assert estimate.torque_rms == pytest.approx(rms[j], rel=1e-12, abs=1e-12)
        assert estimate.deflection_min == pytest.approx(moved[:, j].min(), abs=1e-12)
        assert estimate.deflection_max == pytest.approx(moved[:, j].max(), abs=1e-12)
        if estimate.status == "I":
            assert estimate.std_error == pytest.approx(result.std_error[space.n_chain + j])
    c2, c3, c4, c5 = fit.estimates[1:5]
    assert c2.stiffness == pytest.approx(1.0 / c[1]) and c3.stiffness == pytest.approx(1 / c[2])
    assert c2.stiffness_std_error == pytest.approx(c2.std_error / c[1] ** 2)
    # wrist joints: the payload carries most of their torque (share >= 0.8), unknown mass
    assert share[3] >= 0.8 and share[4] >= 0.8 and share[1] < 0.8 and share[2] < 0.8
    assert c4.product_only and c5.product_only and not c2.product_only
    assert c4.stiffness is None and c4.summary()["c_times_payload_mass"] == pytest.approx(
        c[3] * 1e6 * 0.5)
    assert fit.estimates[0].status == "N" and fit.estimates[0].stiffness is None
    summary = identification_summary("irb120", result, data, None, IdentifyOptions(
        model="complete", compliance=ComplianceOptions("all", gravity.setup)))
    text = json.dumps(summary, allow_nan=False)  # strict JSON
    block = json.loads(text)["compliance"]
    assert block["torque_source"] == "URDF inertials + payload"
    assert [p["name"] for p in block["parameters"]] == [f"c{k}" for k in range(1, 7)]
    assert block["parameters"][1]["unit"] == "urad/Nm"
    assert block["parameters"][1]["value"] == pytest.approx(c[1] * 1e6)
    assert block["parameters"][1]["deflection_unit"] == "mrad"
    assert block["warnings"] == []
    known = replace(result, compliance=None)
    assert identification_summary("irb120", known, data, None, IdentifyOptions())[
        "compliance"] is None


@pytest.mark.parametrize("sigmas, given", [(0.3, False), (1.0, False), (1.99, False),
                                            (2.01, True), (10.0, True)])
def test_a_stiffness_is_given_only_beyond_two_standard_errors(sigmas, given):
    """A compliance sigmas standard errors above 0: 1/c means something only beyond
    NEGATIVE_SIGMAS = 2 (at 1 standard error 0 is as likely, and 1/c a meaningless large
    number); then 1/c with std(c)/c^2, in kNm/rad in the summary; else None there too."""
    from calibkit.identification.compliance_report import NEGATIVE_SIGMAS, ComplianceEstimate

    assert NEGATIVE_SIGMAS == 2.0
    std = 1e-6  # rad/Nm (1 urad/Nm)
    estimate = ComplianceEstimate("c2", "joint_2", True, "I", sigmas * std, std, 0.0, 1e-3,
                                  1000.0, 0.1, 0.0, False, ())
    entry = json.loads(json.dumps(estimate.summary(), allow_nan=False))
    assert entry["value"] == pytest.approx(sigmas) and entry["std_error"] == pytest.approx(1.0)
    if given:
        assert estimate.significant
        assert estimate.stiffness == pytest.approx(1.0 / (sigmas * std), rel=1e-12)
        assert estimate.stiffness_std_error == pytest.approx(1.0 / (sigmas ** 2 * std))
        assert entry["stiffness"] == pytest.approx(1e-3 / (sigmas * std))  # kNm/rad
        assert entry["stiffness_std_error"] == pytest.approx(1e-3 / (sigmas ** 2 * std))
    else:
        assert not estimate.significant
        assert estimate.stiffness is None and estimate.stiffness_std_error is None
        assert entry["stiffness"] is None and entry["stiffness_std_error"] is None


def test_non_physical_compliances_are_warned_about(robot, gravity):
    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    true_values = truth(space, np.random.default_rng(6))
    true_values[space.compliance_indices[1]] = 2e-3  # 500 Nm/rad: ~30 mrad on joint 2
    true_values[space.compliance_indices[2]] = -2.5e-4  # negative
    result, _, _ = simulated_fit(robot, gravity, 50, seed=6, true_values=true_values)
    c2, c3 = result.compliance.estimates[1:3]
    assert any("more than 20 mrad" in w for w in c2.warnings)
    assert any("negative beyond 2 standard errors" in w for w in c3.warnings)
    # c2 positive: not every compliance is negative, no ceiling-mount question (r224 L2)
    assert not any("ceiling-mounted" in w for w in c3.warnings)
    assert c3.stiffness is None  # a negative compliance has no stiffness
    assert not result.compliance.estimates[3].warnings


def test_the_model_error_indicator(robot, gravity):
    compliant, _, data = simulated_fit(robot, gravity, 50, seed=7)
    assert 0.85 < compliant.model_error.ratio < 1.15  # noise only: the fit leaves the noise
    # equal sigmas: sum (1 - h_ii) = rows - parameters, so the prediction is closed-form
    rows, p = 9 * len(data), len(compliant.free)
    assert compliant.model_error.noise_position_rms_mm == pytest.approx(
        np.sqrt(3 * SIGMA ** 2 * (rows - p) / rows) * 1e3, rel=1e-9)
    geometric = identify(robot.chain, data, IdentifyOptions(model="complete",
                                                            identify_base=True),
                         np.delete(compliant.start, compliant.space.compliance_indices))
    assert geometric.model_error.ratio > 5.0  # the compliance it lacks is model error
    assert geometric.compliance is None


def test_press_adds_compliances_that_lower_the_held_out_error(robot, gravity):
    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    _, true_values, data = simulated_fit(robot, gravity, 40, seed=8)
    start = space.table.nominal().copy()
    start[space.marker_start:] = true_values[space.marker_start:] + 1e-3
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions((2, 3), gravity.setup))
    found = forward_selection(robot.chain, data, options, start, "offsets", "complete",
                              gravity=gravity)
    assert {"c2", "c3"} <= set(found.added)
    status = found.result.status()
    assert [status[int(i)] for i in space.compliance_indices] == ["-", "I", "I", "-", "-", "-"]


def test_options_and_their_errors(robot):
    assert compliance_joints("J2,j3") == (2, 3) == compliance_joints([3, 2])
    assert compliance_joints(" ALL ") == "all" and compliance_joints("none") == "none"
    for bad in ("J0", "2,2", "x", "", [1.5], [True]):
        with pytest.raises(InvalidOption, match="`compliance`"):
            compliance_joints(bad)
    with pytest.raises(InvalidOption, match="joint numbers 1..6"):
        ComplianceOptions((2, 7)).joint_indices(6)
    assert ComplianceOptions("all").joint_indices(6) == tuple(range(6))
    assert not ComplianceOptions().enabled
    data = simulate_measurements(ParameterSpace.build(robot.chain, (1,)),
                                 np.r_[robot.chain.table.nominal(), 0, 0, 0.05],
                                 np.zeros((10, 6)), MeasurementKind.POSITION, SIGMA, 1.0, None)
    with pytest.raises(InputError, match="`gravity`"):
        identify(robot.chain, data, IdentifyOptions(compliance=ComplianceOptions("all")))


def test_the_identifiability_table_lists_the_compliances(robot):
    from calibkit.identification.table_layout import format_layout, identifiability_rows

    gravity = GravityTorques(robot, ComplianceSetup.from_mm(0.5, (0.0, 0.0, 50.0)))
    space = ParameterSpace.build(robot.chain, (), gravity)
    found = structural_identifiability(space, MeasurementKind.POSE, space.table.nominal(),
                                       candidate_parameters(space, "complete",
                                                            MeasurementKind.POSE, True, ALL))
    rows = identifiability_rows(space, found)
    assert rows[-1] == ["compliance", "c1:N", "c2:I", "c3:I", "c4:I", "c5:I", "c6:N"]
    text = format_layout(space, found, "irb120")
    assert "compliance c1:N c2:I" in text and text.endswith(", c1, c6")
    geometric = structural_identifiability(space, MeasurementKind.POSE, space.table.nominal(),
                                           candidate_parameters(space, "complete",
                                                                MeasurementKind.POSE, True))
    assert identifiability_rows(space, geometric)[-1][0] == "tool"  # no compliance row


def test_the_gravity_model_must_be_the_options_set_up(robot, gravity):
    _, _, data = simulated_fit(robot, gravity, 20, seed=9)
    other = IdentifyOptions(model="complete", compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(3.0)))
    with pytest.raises(InputError, match="another payload"):
        identify(robot.chain, data, other, gravity=gravity)


def test_marker_offsets_of_a_rigid_robot_stay_identifiable():
    """The compliance rule marks parameters at n_chain + j (the compliances' place) when
    their torques are negligible; without compliances those places hold marker offsets,
    which must never be moved to N (a torque floor once did so for UR5's marker 1 and 2)."""
    ur5 = load_robot("ur5")
    space, found = ck.identifiability(ur5, model="complete", kind="position",
                                      markers_m=[(0.05, 0.0, 0.02), (0.0, 0.06, 0.03),
                                                 (-0.04, -0.02, 0.05)])
    markers = range(space.n_chain, len(space.table))
    assert [space.table[i].name for i in markers][:2] == ["marker1_x", "marker1_y"]
    assert {found.status(i) for i in markers} == {"I"}


def test_a_small_torque_is_compared_with_its_own_kind_of_joint():
    """TIAGo's torso (prismatic) carries 185 N; its wrist joint 0.055 Nm. Against the largest
    of all joints (185, a force) the wrist was N; a torque compares with torques: 0.055 of 20
    Nm is 2.8e-3, above NEGLIGIBLE_TORQUE_FRACTION, so I; 0.001 Nm (5e-5 of 20) is N."""
    from calibkit.identification.identifiability import (  # noqa: PLC0415
        Identifiability,
        _compliance_without_torque_is_n,
    )

    robot = tiago()
    assert robot.chain.joint_types[0] is JointType.PRISMATIC
    gravity = GravityTorques(robot, ComplianceSetup())
    space = ParameterSpace.build(robot.chain, (1,), gravity)
    compliances = tuple(int(i) for i in space.compliance_indices)
    found = Identifiability(compliances, compliances, (), (), len(compliances))
    torque_rms = np.array([185.0, 20.0, 12.0, 6.0, 3.0, 1.0, 0.001, 0.055])
    moved = _compliance_without_torque_is_n(found, space, torque_rms)
    statuses = [moved.status(i) for i in compliances]
    assert statuses == ["I", "I", "I", "I", "I", "I", "N", "I"]
    assert moved.rank == len(compliances) - 1


def test_press_keeps_a_compliance_without_torque_n(robot, gravity):
    """PRESS selection reported c1 (a floor mount's joint 1) and c6 (the payload on its axis)
    as '-', "not a candidate", where an identification without the selection says N: they
    are in the model and the data cannot determine them."""
    from calibkit.identification.stepwise import forward_selection  # noqa: PLC0415

    plain, true_values, data = simulated_fit(robot, gravity, 40, seed=7)
    status = plain.status()
    names = [plain.space.table[int(i)].name for i in plain.space.compliance_indices]
    assert {n for n, i in zip(names, plain.space.compliance_indices)
            if status[int(i)] == "N"} == {"c1", "c6"}
    start = plain.space.table.nominal().copy()
    start[plain.space.marker_start:] = true_values[plain.space.marker_start:] + 1e-3
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions("all", gravity.setup))
    chosen = forward_selection(robot.chain, data, options, start, "offsets", "complete",
                               gravity=gravity).result
    by_name = dict(zip(names, (chosen.status()[int(i)] for i in chosen.space.compliance_indices)))
    assert by_name["c1"] == "N" and by_name["c6"] == "N"
    report = {e.name: e.status for e in chosen.compliance.estimates}
    assert report["c1"] == "N" and report["c6"] == "N"
    assert all(by_name[n] in ("I", "-") for n in ("c2", "c3", "c4", "c5"))


def test_a_trial_step_whose_deflection_does_not_settle_is_a_rejected_step():
    """A UR5's x, y, z data with compliance and a 2 kg payload 10 mm off joint 6's axis:
    Levenberg-Marquardt tried c6 = -1.4 rad/Nm on the way, where the deflection does not
    settle, and the fit stopped with exit 3 ("the compliances are far too large"). Such a
    trial is a failed step now; the fit converges."""
    import dataclasses

    robot = load_robot("ur5")
    rng = np.random.default_rng(1)
    joints = ck.candidate_poses(robot, 80, seed=3).joints
    true = robot.chain.table.nominal() + rng.normal(0, 3e-4, len(robot.chain.table))
    ck.simulate_measurements(robot, joints, true, rng=rng)  # the probe's draw order
    data = dataclasses.replace(ck.simulate_measurements(
        robot, joints, true, kind=MeasurementKind.POSITION, sigma_position_m=2e-5, rng=rng),
        point_is_frame=True)
    options = IdentifyOptions(compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(2.0, (10.0, 0.0, 50.0))))
    fit = ck.identify(robot, data, options, base_known=True, warn=False)
    assert fit.result.converged and np.all(np.isfinite(fit.compliances))
    geometric = ck.identify(robot, data, base_known=True, warn=False)
    # the data have no compliance: the fit with it reaches the geometric fit's training RMS
    assert fit.rms(data)["position_mm"] <= 1.001 * geometric.rms(data)["position_mm"]


def test_press_that_leaves_every_compliance_out_says_so(robot, gravity):
    """A rigid robot (true compliances 0) with --compliance all and PRESS: c1 and c6 carry
    no torque (N), and the selection leaves the identifiable c2..c5 out. The warning had said
    that none of the compliances asked for (naming c1 and c6 only) could be identified."""
    from calibkit.identification.stepwise import forward_selection  # noqa: PLC0415

    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    rigid = truth(space, np.random.default_rng(9))
    rigid[space.compliance_indices] = 0.0
    plain, _, data = simulated_fit(robot, gravity, 40, seed=9, true_values=rigid)
    assert [plain.status()[int(i)] for i in space.compliance_indices] == \
        ["N", "I", "I", "I", "I", "N"]
    start = space.table.nominal().copy()
    start[space.marker_start:] = rigid[space.marker_start:] + 1e-3
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions("all", gravity.setup))
    found = forward_selection(robot.chain, data, options, start, "offsets", "complete",
                              gravity=gravity)
    assert not any(name.startswith("c") for name in found.added)
    assert found.result.compliance.warnings[0] == (
        "c1, c6 cannot be identified: their joints carry no gravity torque, or too little, "
        "over these poses (joint 1 of a floor or ceiling mount; a joint whose payload sits "
        "on its axis); the parameter selection (PRESS) left out c2, c3, c4, c5, which did "
        "not lower the predicted error; the fit is geometric")


def test_a_torque_error_goes_into_c_as_it_is(tmp_path, robot):
    """What ``std_error_covers`` says: the torques are the URDF's, so a robot whose links are
    all 10 % heavier than its URDF says (no payload) is identified with every c 10 % high,
    the product c tau (its deflection) right; the standard errors do not cover that."""
    text = irb120.URDF_PATH.read_text()
    heavier = re.sub(r'<mass value="([^"]+)"',
                     lambda m: f'<mass value="{1.1 * float(m.group(1))!r}"', text)
    assert heavier != text
    path = tmp_path / "irb120_heavier.urdf"
    path.write_text(heavier)
    heavy = load_robot(str(path), irb120.BASE_NAME, irb120.TIP_NAME)
    setup = ComplianceSetup.from_mm(0.0, (0.0, 0.0, 0.0))
    truth_space = ParameterSpace.build(heavy.chain, (1, 2, 3), GravityTorques(heavy, setup))
    rng = np.random.default_rng(12)
    true_values = truth(truth_space, rng)
    lower, upper = heavy.chain.joints.sampling_bounds()
    joints = rng.uniform(0.8 * lower, 0.8 * upper, (60, 6))
    data = simulate_measurements(truth_space, true_values, joints, MeasurementKind.POSITION,
                                 SIGMA, 1.0, rng)
    start = truth_space.table.nominal().copy()
    start[truth_space.marker_start:] = true_values[truth_space.marker_start:] + 1e-3
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions("all", setup))
    result = identify(robot.chain, data, options, start, GravityTorques(robot, setup))
    fit = result.compliance.summary()
    assert fit["std_error_covers"].startswith("the measurement noise only")
    from calibkit.report.html import compliance_section  # noqa: PLC0415

    assert "The standard errors cover the measurement noise only" in compliance_section(fit)
    # the compliances these poses determine to within 1.5 % (c2, c3 of the IRB 120; the
    # wrist's carry little torque)
    determined = [int(i) for i in truth_space.compliance_indices
                  if result.status()[int(i)] == "I"
                  and result.std_error[int(i)] < 0.015 * true_values[int(i)]]
    assert len(determined) >= 2
    ratio = result.estimate[determined] / true_values[determined]
    bound = 3 * result.std_error[determined] / true_values[determined]
    assert np.all(np.abs(ratio - 1.1) < bound + 1e-3), (ratio, bound)
    assert np.all(np.abs(ratio - 1.0) > bound)  # beyond what the standard errors cover
