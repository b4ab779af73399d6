"""Compliance in files: parameters.csv rows c1..cN (urad/Nm in every value column) written
and read back, their errors; parameters.json/.yaml, the calibrated URDF's companion and the
RAPID module carry the values and the payload; the command-line option parsers."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest
import yaml

from calibkit.cli.compliance_options import (
    compliance_options_of,
    compliance_setup_of,
    parse_gravity,
    parse_payload,
)
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.export.compliance_companion import compliance_companion
from calibkit.export.rapid import RapidSettings, rapid_module_of
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.summary import identification_summary
from calibkit.io.csv_table import CsvTable
from calibkit.io.parameter_export import parameter_document, parameters_json, parameters_yaml
from calibkit.io.parameters_csv import (
    format_parameters,
    read_compliances,
    read_parameters,
    read_values_by_name,
)
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.report.html import identification_report
from calibkit.robots import irb6600
from calibkit.simulation.measurements import simulate_measurements
from calibkit.workflows.correct import correct_targets

SETUP = ComplianceSetup.from_mm(175.0, (50.0, 0.0, 200.0))
STIFFNESS = np.asarray(irb6600.ASSUMED_STIFFNESS_NM_PER_RAD)


def compliant_data(irb6600, setup, seed):
    """(gravity torques, true values, joints, 40 noisy poses) of the IRB 6600 deflecting
    with STIFFNESS under ``setup``."""
    gravity = GravityTorques(irb6600, setup)
    space = ParameterSpace.build(irb6600.chain, (), gravity)
    rng = np.random.default_rng(seed)
    true_values = space.table.nominal().copy()
    true_values[space.compliance_indices] = 1.0 / STIFFNESS
    joints = rng.uniform(0.8 * irb6600.chain.lower, 0.8 * irb6600.chain.upper, (40, 6))
    data = simulate_measurements(space, true_values, joints, MeasurementKind.POSE, 5e-5, 2e-4,
                                 rng)
    return gravity, true_values, joints, data


@pytest.fixture(scope="module")
def fitted_run(irb6600):
    """(identification, true values, its data)."""
    gravity, true_values, _, data = compliant_data(irb6600, SETUP, 0)
    options = IdentifyOptions(model="thesis", compliance=ComplianceOptions("all", SETUP))
    return identify(irb6600.chain, data, options, gravity=gravity), true_values, data


@pytest.fixture(scope="module")
def fitted(fitted_run):
    return fitted_run[:2]


def test_the_report_shows_each_compliance_and_what_it_means(fitted_run, irb6600):
    """report.html: per compliance its value, the stiffness 1/c where it means something and
    c x mass where the payload carries the torque (share >= 0.8 of the RMS torque over the
    data, from the payload's and the links' torques computed apart), the deflection range; the
    note naming those joints, and the model error beside the noise."""
    result, _, data = fitted_run
    options = IdentifyOptions(model="thesis", compliance=ComplianceOptions("all", SETUP))
    summary = identification_summary("irb6600", result, data, None, options)
    text = identification_report(summary, "name\n")
    assert "Joint compliance under gravity" in text and "175 kg at 50, 0, 200 mm" in text
    c = result.estimate[result.space.compliance_indices]
    share = GravityTorques(irb6600, SETUP).payload_torque_share(data.joints)
    product_only = [k for k in range(1, 6) if share[k] >= 0.8]
    assert product_only == [3, 4, 5]  # the wrist joints under 175 kg (c2, c3 below 0.6)
    for k in range(1, 6):
        if k in product_only:  # c x mass in urad/Nm kg, no stiffness
            assert f"c x mass {c[k] * 1e6 * 175.0:.4g} urad/Nm kg" in text
            assert f"{1e-3 / c[k]:.4g} +- " not in text
        else:  # the stiffness in kNm/rad
            assert f"{1e-3 / c[k]:.4g} +- " in text
        assert f"{result.compliance.estimates[k].deflection_max * 1e3:.3g} mrad" in text
    names = ", ".join(f"c{k + 1}" for k in product_only)
    assert f"{names}: the payload carries most of the torque" in text
    assert text.count("not identified") == 1  # c1: no torque on a floor mount
    assert f"(ratio {summary['model_error']['ratio']:.3g}:" in text


def test_parameters_csv_rows_and_units(fitted, tmp_path, irb6600):
    result, true_values = fitted
    space = result.space
    text = format_parameters(space.table, result.estimate, result.std_error, result.status())
    path = tmp_path / "parameters.csv"
    path.write_text(text)
    rows = {r[0]: r for r in CsvTable.read(str(path)).rows}
    c2 = rows["c2"]
    assert c2[1] == "urad/Nm" and c2[6] == "I" and rows["c1"][6] == "N"
    assert float(c2[2]) == 0.0  # nominal compliance 0
    value = result.estimate[space.n_chain + 1]
    assert float(c2[3]) == pytest.approx(value * 1e6)  # identified, urad/Nm
    assert float(c2[4]) == pytest.approx(value * 1e6)  # deviation from 0, urad/Nm
    assert float(c2[5]) == pytest.approx(result.std_error[space.n_chain + 1] * 1e6)
    assert [r for r in rows if r.startswith("c")] == [f"c{k}" for k in range(1, 7)]
    read = read_compliances(path, irb6600.chain)
    np.testing.assert_allclose(read, space.compliance_values(result.estimate), rtol=1e-9)
    # geometric readers skip the compliance rows; a geometric file has none
    np.testing.assert_allclose(read_parameters(path, irb6600.chain.table),
                               result.estimate[: space.n_chain], atol=1e-12)
    assert read_values_by_name(path, ["c2", "c3"]) == pytest.approx(list(read[1:3]), rel=1e-9)
    geometric = tmp_path / "geometric.csv"
    geometric.write_text(format_parameters(irb6600.chain.table, irb6600.chain.table.nominal()))
    assert read_compliances(geometric, irb6600.chain) is None


@pytest.mark.parametrize("edit, message", [
    (("c2,urad/Nm", "c2,rad/Nm"), "unit of c2 should be 'urad/Nm', got 'rad/Nm'"),
    (("c2,urad/Nm", "c9,urad/Nm"), "compliance c9 names joint 9, but the chain has joints"),
])
def test_bad_compliance_rows_name_the_line(fitted, tmp_path, irb6600, edit, message):
    result, _ = fitted
    text = format_parameters(result.space.table, result.estimate)
    path = tmp_path / "bad.csv"
    path.write_text(text.replace(*edit))
    line = 1 + [r.split(",")[0] for r in text.splitlines()[1:]].index("c2") + 1
    with pytest.raises(InputError, match=message) as caught:
        read_compliances(path, irb6600.chain)
    assert caught.value.row == line


def test_a_lost_compliance_row_is_refused(fitted, tmp_path, irb6600):
    """A parameters file with c1, c3..c6 made joint 2 rigid (fk 0.9 mm off, exit 0); calibkit
    writes every joint's row, so one missing is an error, as a geometric row is."""
    result, _ = fitted
    lines = format_parameters(result.space.table, result.estimate).splitlines(keepends=True)
    path = tmp_path / "no_c2.csv"
    path.write_text("".join(line for line in lines if not line.startswith("c2,")))
    with pytest.raises(InputError, match=r"no row for c2: a parameters file with compliances "
                                         r"lists every joint's \(c1..c6"):
        read_compliances(path, irb6600.chain)


def test_an_implausible_compliance_is_refused(fitted, tmp_path, irb6600):
    result, _ = fitted
    values = result.estimate.copy()
    values[result.space.n_chain + 1] = 2.0  # 2 rad/Nm, written as 2e6 urad/Nm
    path = tmp_path / "bad.csv"
    path.write_text(format_parameters(result.space.table, values))
    with pytest.raises(InputError, match="cannot be a joint compliance"):
        read_compliances(path, irb6600.chain)


def test_json_yaml_and_the_companion_carry_values_and_payload(fitted, irb6600):
    result, _ = fitted
    space = result.space
    document = parameter_document("irb6600", irb6600.chain, space.table, result.estimate,
                                  "thesis", SETUP, result.status())
    for text, load in ((parameters_json(document), yaml.safe_load),
                       (parameters_yaml(document), yaml.safe_load)):
        block = load(text)["compliance"]
        assert [j["name"] for j in block["joints"]] == [f"c{k}" for k in range(1, 7)]
        assert block["joints"][2]["value"] == pytest.approx(
            result.estimate[space.n_chain + 2] * 1e6)
        assert block["joints"][2]["unit"] == "urad/Nm" and block["joints"][0]["status"] == "N"
        assert block["identified_with"]["payload_mass_kg"] == 175.0
        assert block["identified_with"]["payload_com_tip_mm"] == pytest.approx([50, 0, 200])
        assert block["identified_with"]["gravity_direction_base"] == [0.0, 0.0, -1.0]
        assert "c1" not in str(load(text)["links"])  # not mixed into the geometry
    assert parameter_document("irb6600", irb6600.chain, irb6600.chain.table,
                              irb6600.chain.table.nominal(), "thesis")["compliance"] is None
    companion = yaml.safe_load(compliance_companion(result))
    assert companion["urdf"] == "calibrated.urdf"
    assert companion["identified_with"]["payload_mass_kg"] == 175.0
    joints = {j["parameter"]: j for j in companion["joints"]}
    assert joints["c3"]["joint"] == "q3" and joints["c3"]["compliance"] == pytest.approx(
        result.estimate[space.n_chain + 2] * 1e6)
    assert joints["c3"]["stiffness"] == pytest.approx(
        1e-3 / result.estimate[space.n_chain + 2])
    geometric = identify(irb6600.chain, simulate_measurements(
        ParameterSpace.build(irb6600.chain), irb6600.chain.table.nominal(),
        np.random.default_rng(1).uniform(-1, 1, (30, 6)), MeasurementKind.POSE, 5e-5, 2e-4,
        np.random.default_rng(2)))
    assert compliance_companion(geometric) is None


def test_rapid_states_the_compliances_and_payload(fitted, irb6600):
    result, _ = fitted
    c = result.space.compliance_values(result.estimate)
    compliance = JointCompliance(result.space.gravity, c)
    values = result.estimate[: result.space.n_chain]
    target = ParametricModel(irb6600.chain, values).fk(np.array([0.1, 0.2, 0.1, 0.3, 0.5, 0.2]))
    corrections = correct_targets(irb6600, values, [target], branch=0, compliance=compliance)
    text = rapid_module_of(irb6600, values, corrections, compliance=compliance)
    assert f"c2 {c[1] * 1e6:.4f}".rstrip("0") in text
    assert "payload of 175 kg at [50,0,200] mm in L" in text
    assert "gravity along [0,0,-1] in base_link" in text
    assert "compliance" not in rapid_module_of(irb6600, values, corrections,
                                               RapidSettings(tool_mass_kg=5.0))


def tooldata_of(module: str) -> tuple[pin.SE3, float, np.ndarray]:
    """The tool frame in tool0 (m), the load's mass (kg) and centre of gravity (mm) of a
    module's PERS tooldata, read back from its text."""
    found = re.search(r"PERS tooldata \w+:=\[TRUE,\[\[([^\]]*)\],\[([^\]]*)\]\],\[([^,]*),"
                      r"\[([^\]]*)\]", module)
    assert found, module
    xyz, wxyz, mass, cog = (np.array([float(v) for v in group.split(",")])
                            for group in found.groups())
    rotation = pin.Quaternion(wxyz[0], wxyz[1], wxyz[2], wxyz[3]).toRotationMatrix()
    return pin.SE3(rotation, xyz / 1e3), float(mass[0]), cog


def test_rapid_tool_load_is_the_compensated_payload_in_tool0(fitted, irb6600):
    """The tooldata's load was 1 kg at tool0's origin while the targets compensated a 175 kg
    payload: it is now that payload, its centre of mass (given in the tip frame L) carried
    into tool0 through the nominal L, where the gravity model puts it (through the
    calibrated tool frame it had moved by the identified tool's offset: an IRB 120's probe,
    111 mm); given values win; without a payload the 1 kg default says so."""
    result, _ = fitted
    compliance = JointCompliance(result.space.gravity,
                                 result.space.compliance_values(result.estimate))
    values = result.estimate[: result.space.n_chain]
    target = ParametricModel(irb6600.chain, values).fk(np.array([0.1, 0.2, 0.1, 0.3, 0.5, 0.2]))
    corrections = correct_targets(irb6600, values, [target], branch=0, compliance=compliance)
    module = rapid_module_of(irb6600, values, corrections, compliance=compliance)
    flange_T_tool, mass, cog = tooldata_of(module)
    assert mass == 175.0
    # by hand: the nominal L is tool0 turned +90 deg about z and 105.65 mm along its z, so
    # (50, 0, 200) mm in L is (0, 50, 305.65) mm in tool0 (the written value has 3 decimals)
    np.testing.assert_allclose(cog, [0.0, 50.0, 305.65], atol=2e-3)
    assert "tool load: mass 175 kg the payload's, centre of gravity the payload's" in module
    given = rapid_module_of(irb6600, values, corrections,
                            RapidSettings(tool_mass_kg=20.0, tool_cog_mm=(1.0, 2.0, 3.0)),
                            compliance=compliance)
    assert tooldata_of(given)[1:2] == (20.0,)
    np.testing.assert_array_equal(tooldata_of(given)[2], [1.0, 2.0, 3.0])
    with pytest.warns(CalibkitWarning, match="the tooldata's load is the placeholder 1 kg") \
            as caught:
        rigid = rapid_module_of(irb6600, values, corrections)  # review r222 F6
    assert "payload_mass_kg" not in str(caught[0].message)  # a rigid one's deflects nothing
    unloaded = JointCompliance.of(irb6600, np.full(6, 1e-6), ComplianceSetup())
    with pytest.warns(CalibkitWarning, match=r"centre of gravity \(`tool_mass_kg`, "
                      r"`tool_cog_mm`\) or its payload \(`payload_mass_kg`\)"):
        rapid_module_of(irb6600, values, corrections, compliance=unloaded)
    assert tooldata_of(rigid)[1] == 1.0 and not tooldata_of(rigid)[2].any()
    assert "tool load: 1 kg at tool0's origin, the defaults (no payload given): set it to " \
        "the tool's" in rigid
    # a payload at use without compliances: nothing is compensated, the load is still it
    geometric = rapid_module_of(irb6600, values, corrections,
                                payload=ComplianceSetup.from_mm(60.0, (0.0, 0.0, 100.0)))
    assert tooldata_of(geometric)[1] == 60.0
    np.testing.assert_allclose(tooldata_of(geometric)[2], [0.0, 0.0, 205.65], atol=2e-3)
    # a tool identified 111 mm farther out along L's z (a probe): the tooldata's frame moves,
    # the payload's centre of gravity stays where the gravity model has it
    probe = values.copy()
    probe[irb6600.chain.table.index("dL")] += 0.111
    probed = rapid_module_of(irb6600, probe, corrections,
                             payload=ComplianceSetup.from_mm(60.0, (0.0, 0.0, 100.0)))
    probe_frame, _, probe_cog = tooldata_of(probed)
    assert probe_frame.translation[2] == pytest.approx(flange_T_tool.translation[2] + 0.111,
                                                       abs=1e-5)
    np.testing.assert_allclose(probe_cog, [0.0, 0.0, 205.65], atol=2e-3)
    only_mass = rapid_module_of(irb6600, values, corrections, RapidSettings(tool_mass_kg=20.0))
    assert "mass 20 kg as given, centre of gravity tool0's origin" in only_mass


def test_command_line_option_values():
    assert parse_payload(None) == (0.0, (0.0, 0.0, 0.0))
    assert parse_payload("0.5") == (0.5, (0.0, 0.0, 0.0))
    assert parse_payload("2,10,-5,60") == (2.0, (10.0, -5.0, 60.0))
    assert parse_gravity("Floor") == "floor" and parse_gravity("1,0,0") == (1.0, 0.0, 0.0)
    setup = compliance_setup_of("0.5,0,0,50", "ceiling")
    assert setup.payload_mass_kg == 0.5 and setup.payload_com_tip_m == pytest.approx(
        (0, 0, 0.05)) and setup.gravity_direction_base == (0.0, 0.0, 1.0)
    options = compliance_options_of("J2,J3", "0.5", "0,0,-2")
    assert options.joints == (2, 3) and options.setup.gravity_direction_base == (0, 0, -1)
    assert not compliance_options_of(None, None, None).enabled
    for bad in ("-1", "1,2", "a", "1,2,3,x", "nan"):
        with pytest.raises(InvalidOption, match="`payload`"):
            parse_payload(bad)
    for bad in ("wall", "0,0,0", "1,2", "1,a,3"):
        with pytest.raises(InvalidOption, match="`gravity`"):
            parse_gravity(bad)


def test_read_compliance_gives_the_calibrations_compliances_under_the_payload_at_use(
        irb6600, tmp_path):
    """ck.read_compliance: a saved calibration's c rows under the payload at use deflect the
    arm as the Calibration object's own joint_compliance does (two routes: the file and
    memory), with gravity along the direction they were identified with (a ceiling mount)
    unless told otherwise; a geometric file has none; the payload must be given."""
    import calibkit as ck

    ceiling = ComplianceSetup.from_mm(175.0, (50.0, 0.0, 200.0), "ceiling")
    _, _, joints, data = compliant_data(irb6600, ceiling, 7)
    calibration = ck.identify(irb6600, data, IdentifyOptions(
        model="thesis", compliance=ComplianceOptions("all", ceiling)), base_known=True)
    calibration.save(tmp_path / "cal", report=False)
    path = tmp_path / "cal" / "parameters.csv"
    at_use = ComplianceSetup.from_mm(50.0, (0.0, 0.0, 100.0), "ceiling")
    values = ck.read_parameters(path, irb6600)
    q = joints[:10]
    # both routes know the calibration's payload, and warn of the change (review r224 M1)
    transfer = r"the payload at use, 50 kg at \(0, 0, 100\) mm, is not the one the " \
        r"compliances were identified with, 175 kg at \(50, 0, 200\) mm"
    with pytest.warns(ck.CalibkitWarning, match=transfer):
        expected = ck.forward_kinematics(irb6600, q, values,
                                         calibration.joint_compliance(at_use))
    read = ck.read_compliance(path, irb6600, payload_mass_kg=50.0,
                              payload_com_tip_m=(0.0, 0.0, 0.1))
    assert read.setup.gravity_direction_base == (0.0, 0.0, 1.0)
    with pytest.warns(ck.CalibkitWarning, match=transfer):
        got = ck.forward_kinematics(irb6600, q, values, read)
    assert max(np.linalg.norm(pin.log6(a.actInv(b)).vector) for a, b in zip(expected, got)) \
        < 1e-12
    with pytest.warns(ck.CalibkitWarning, match="`gravity` floor is 180 deg from"):
        floor = ck.read_compliance(path, irb6600, payload_mass_kg=50.0,
                                   payload_com_tip_m=(0.0, 0.0, 0.1), gravity="floor")
    assert floor.setup.gravity_direction_base == (0.0, 0.0, -1.0)
    with pytest.warns(ck.CalibkitWarning, match="identified joint compliances"):
        rigid = ck.forward_kinematics(irb6600, q, values)  # the file's values, rigid
    assert max(np.linalg.norm(a.translation - b.translation) for a, b in zip(got, rigid)) > 1e-3
    with pytest.raises(TypeError):
        ck.read_compliance(path, irb6600)  # the payload at use is asked for
    geometric = tmp_path / "geometric.csv"
    geometric.write_text("\n".join(line for line in path.read_text().splitlines()
                                   if not re.match(r"c\d,", line)) + "\n")
    assert ck.read_compliance(geometric, irb6600, payload_mass_kg=0.0) is None


def test_read_compliance_names_its_own_arguments(irb6600, tmp_path):
    """Its errors named ComplianceSetup.from_mm's arguments (`gravity_direction`,
    `payload_com_tip_mm` in mm for a centre of mass given in m)."""
    import calibkit as ck

    path = tmp_path / "parameters.csv"
    rows = [f"c{k},urad/Nm,0,1.0,1000,,I" for k in range(1, 7)]
    lines = format_parameters(irb6600.chain.table, irb6600.chain.table.nominal()).splitlines()
    path.write_text("\n".join([*lines, *rows]) + "\n")
    for arguments, named in ((dict(gravity="wall"), "`gravity` must be"),
                             (dict(gravity=(0, 0, 0)), "`gravity` must be"),
                             (dict(gravity=(1e308, 1e308, 0)), "`gravity` must be"),
                             (dict(payload_com_tip_m=(0, 0, 50)), "`payload_com_tip_m` must be "
                                                                  "within 10 m")):
        with pytest.raises(InvalidOption, match=re.escape(named)):
            ck.read_compliance(path, irb6600, payload_mass_kg=1.0, **arguments)
    geometric = tmp_path / "geometric.csv"  # checked there too, though nothing is read
    geometric.write_text("\n".join(lines) + "\n")
    with pytest.raises(InvalidOption, match="payload_mass_kg"):
        ck.read_compliance(geometric, irb6600, payload_mass_kg=-1.0)
