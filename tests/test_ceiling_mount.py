"""An upside-down (ceiling) robot (review r224): the base rotation's deviation near pi wraps
to (-pi, pi] (M2), register says a ceiling base is upside down rather than "tilted 3.14e+03
mrad" (L1), and a fit whose compliances are all negative under the default floor gravity
asks whether the robot is ceiling-mounted (L2)."""

from __future__ import annotations

import json
import types

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from calibkit.cli import main
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.adequacy import far_from_nominal
from calibkit.identification.compliance import ComplianceOptions
from calibkit.identification.compliance_report import CEILING_HINT
from calibkit.identification.identify import IdentifyOptions, identify
from calibkit.identification.problem import ParameterSpace
from calibkit.io.parameters_csv import format_parameters, read_parameters
from calibkit.measurements import MeasurementKind
from calibkit.registration import TABLE_6_2_GUIDES_MM
from calibkit.robots.registry import load_robot
from calibkit.simulation.measurements import simulate_measurements
from tests.gravity_robots import irb120_robot

# the reviewer's ceiling KR 150: base_rx's start guess and fit (rad)
START_RX, FIT_RX = -3.140520765440649, 3.1410051433381003


def test_a_base_rotation_across_pi_deviates_by_its_small_change(tmp_path):
    """base_rx from -3.14052 to +3.14101 rad is 3.14101 + 3.14052 - 2 pi = -1.659 mrad
    (the file had 6281.5); a length is not wrapped; the file reads back (its deviation
    cell agrees); a link angle pi - 0.001 from -pi is 1 mrad from it, not far from nominal,
    while 0.1 rad is."""
    space = ParameterSpace.build(load_robot("irb6600").chain)
    nominal = space.table.nominal().copy()
    rx, x = space.table.index("base_rx"), space.table.index("base_x")
    nominal[rx] = START_RX
    table = space.table.with_nominal(nominal)
    identified = nominal.copy()
    identified[rx], identified[x] = FIT_RX, nominal[x] + 0.3
    text = format_parameters(table, identified)
    rows = {line.split(",")[0]: line.split(",") for line in text.splitlines()[1:]}
    assert float(rows["base_rx"][4]) == pytest.approx((FIT_RX - START_RX - 2 * np.pi) * 1e3,
                                                      abs=1e-9)
    assert float(rows["base_rx"][4]) == pytest.approx(-1.6594, abs=1e-4)
    assert float(rows["base_x"][4]) == pytest.approx(0.3e6, rel=1e-12)  # um
    assert table[rx].deviation(FIT_RX) == pytest.approx(FIT_RX - START_RX - 2 * np.pi)
    assert table[rx].deviation(-np.pi) == pytest.approx(-np.pi - START_RX)  # no turn off
    assert table.deviations(identified)[rx] == table[rx].deviation(FIT_RX)
    path = tmp_path / "parameters.csv"
    path.write_text(text)
    np.testing.assert_allclose(read_parameters(path, table), identified, rtol=0, atol=1e-12)
    link = next(i for i in range(space.n_chain) if space.table[i].link == "2"
                and space.table[i].name.startswith("theta"))
    at_pi = nominal.copy()
    at_pi[link] = np.pi
    stand_in = types.SimpleNamespace(table=space.table.with_nominal(at_pi),
                                     n_chain=space.n_chain)
    values = at_pi.copy()
    values[link] = -np.pi + 1e-3
    assert not far_from_nominal(stand_in, values)
    values[link] = np.pi - 0.1
    assert far_from_nominal(stand_in, values)


def test_register_says_an_upside_down_base_is_upside_down(tmp_path, capsys):
    """A base turned pi - 3.5 mrad about x from a levelled tracker (a ceiling mount 3.5 mrad
    off): the printed line says upside down and 3.5 mrad off the vertical; the file's
    base_tilt_from_level_tracker_mrad keeps its meaning, the angle from a floor mount's
    (pi - 3.5 mrad)."""
    off_rad = 3.5e-3
    rotation = Rotation.from_euler("zx", [30.0, np.degrees(np.pi - off_rad)],
                                   degrees=True).as_matrix()
    guides = tmp_path / "guides.csv"
    guides.write_text("point,x,y,z\n" + "".join(
        f"{name}," + ",".join(repr(float(v)) for v in
                              rotation.T @ (np.array(p) - [1000.0, 2000.0, 3000.0])) + "\n"
        for name, p in TABLE_6_2_GUIDES_MM.items()))
    out = tmp_path / "frame.json"
    assert main(["register", "--guides", str(guides), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    document = json.loads(out.read_text())
    assert document["base_tilt_from_level_tracker_mrad"] == pytest.approx(
        1e3 * (np.pi - off_rad), abs=1e-6)
    expected = rotation @ [0.0, 0.0, -1.0]
    down = ",".join(f"{v:.6f}" for v in np.round(expected, 6) + 0.0)
    assert ("the robot's base is upside down (ceiling mount), 3.5 mrad off the vertical: "
            f"calibrate compliances with --gravity {down}") in printed, printed
    assert "tilted" not in printed


SIGMA = 2e-5
REFLECTORS = (0.06, 0.0, 0.025, -0.03, 0.052, 0.025, -0.03, -0.052, 0.025)


def _fit(robot, data, gravity, start):
    options = IdentifyOptions(model="complete", identify_base=True,
                              compliance=ComplianceOptions((2, 3), gravity.setup))
    return identify(robot.chain, data, options, start, gravity)


def test_all_compliances_negative_under_floor_gravity_ask_for_a_ceiling_mount():
    """An IRB 120 on the ceiling fitted with the default floor gravity: c2 and c3 come out
    the ceiling fit's negated (the torques flip, c tau stays) and each negative warning asks
    whether the robot is ceiling-mounted; the ceiling fit has no such warning."""
    robot = irb120_robot()
    ceiling = GravityTorques(robot, ComplianceSetup.from_mm(0.5, (0.0, 0.0, 0.0), "ceiling"))
    floor = GravityTorques(robot, ComplianceSetup.from_mm(0.5, (0.0, 0.0, 0.0)))
    space = ParameterSpace.build(robot.chain, (1, 2, 3), ceiling)
    rng = np.random.default_rng(5)
    true_values = space.table.nominal().copy()
    true_values[space.compliance_indices[1:3]] = (4e-5, 2e-4)
    true_values[space.marker_start:] = REFLECTORS
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = rng.uniform(0.8 * lower, 0.8 * upper, (50, 6))
    data = simulate_measurements(space, true_values, joints, MeasurementKind.POSITION, SIGMA,
                                 1.0, rng)
    start = space.table.nominal().copy()
    start[space.marker_start:] = true_values[space.marker_start:] + 1e-3
    right, wrong = _fit(robot, data, ceiling, start), _fit(robot, data, floor, start)
    c_right = [e for e in right.compliance.estimates if e.status == "I"]
    c_wrong = [e for e in wrong.compliance.estimates if e.status == "I"]
    assert [e.name for e in c_wrong] == ["c2", "c3"]
    for good, bad in zip(c_right, c_wrong):
        assert bad.value == pytest.approx(-good.value, rel=1e-5)
        negative = [w for w in bad.warnings if "is negative beyond" in w]
        assert len(negative) == 1 and negative[0].endswith(CEILING_HINT), bad.warnings
        assert "--gravity ceiling" in CEILING_HINT
        assert not good.warnings
