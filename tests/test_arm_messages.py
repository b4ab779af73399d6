"""Unusual arms (review "arms"): a measured point at the wrist centre, a SCARA's marker z and
base z, a fixed joint named as a column, and a tool axis whose direction never changes."""

from __future__ import annotations

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from tests.helpers import expecting_orientation_warning

# a 6R arm with a spherical wrist: axes 4 (x), 5 (y) and 6 (x) cross at the origin of l6
WRIST_JOINTS = (("0 0 0.4", "0 0 1"), ("0.1 0 0.1", "0 1 0"), ("0 0 0.5", "0 1 0"),
                ("0.3 0 0.1", "1 0 0"), ("0.2 0 0", "0 1 0"), ("0 0 0", "1 0 0"))


def wrist_centre_urdf(tool_xyz: str = "0 0 0") -> str:
    """The URDF of that arm, its tip frame `tool` at ``tool_xyz`` of l6 (the wrist centre by
    default)."""
    parts = ['<robot name="wc"><link name="base_link"/>']
    for k, (origin, axis) in enumerate(WRIST_JOINTS, start=1):
        parent = "base_link" if k == 1 else f"l{k - 1}"
        parts.append(f'<link name="l{k}"/><joint name="j{k}" type="revolute"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="{origin}"/><axis '
                     f'xyz="{axis}"/><limit lower="-2.9" upper="2.9" effort="1" '
                     'velocity="1"/></joint>')
    parts.append('<link name="tool"/><joint name="jt" type="fixed"><parent link="l6"/>'
                 f'<child link="tool"/><origin xyz="{tool_xyz}"/></joint></robot>')
    return "\n".join(parts)


def run(args, capsys):
    status = main([str(a) for a in args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


@pytest.fixture(scope="module")
def wrist_centre(tmp_path_factory):
    """(robot, nominal robot's points at the wrist centre + 0.02 mm noise, urdf path)."""
    folder = tmp_path_factory.mktemp("wrist")
    path = folder / "wrist_center.urdf"
    path.write_text(wrist_centre_urdf())
    robot = ck.load_robot(str(path), base="base_link", tip="tool")
    rng = np.random.default_rng(5)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (80, 6))
    data = ck.simulate_measurements(robot, joints, robot.chain.table.nominal(),
                                    kind=ck.MeasurementKind.POSITION, markers_m=[[0, 0, 0]],
                                    sigma_position_m=2e-5, rng=rng)
    return robot, data, path


@pytest.mark.parametrize("model", ["offsets", "thesis", "complete"])
def test_a_point_at_the_wrist_centre_is_fitted_without_the_wrist_offsets(wrist_centre, model):
    """Every model had failed (exit 3: "the fit ends at theta4 = 0.88 rad ... the
    measurements are not of wrist_center", or no convergence): the marker's start guess,
    microns off the wrist centre, made theta4 and theta5 "identifiable", and the retry from
    joint 6's axis alone was still microns off axes 4 and 5. From the point where the
    three axes cross, theta4..6 have no effect, and the fit reaches the noise."""
    robot, data, _ = wrist_centre
    with expecting_orientation_warning():  # there the wrist's turns leave no trace
        calibration = ck.identify(robot, data, ck.IdentifyOptions(model=model),
                                  base_known=True)
    assert {"theta4", "theta5", "theta6"} <= set(calibration.tip_orientation_turns)
    result = calibration.result
    assert result.converged
    names = [result.space.table.names[i] for i in result.free]
    assert not {"theta4", "theta5", "theta6"} & set(names)
    noise_mm = 0.02 * np.sqrt(3)
    assert result.model_error.training_position_rms_mm < 1.2 * noise_mm


def test_a_point_on_the_wrist_axes_that_cannot_be_fitted_says_so(wrist_centre, monkeypatch):
    """When the fit from the wrist centre does not settle either, the error says that the
    point lies on the axes of joints 4, 5 and 6 and what to do, not that the data are of
    another robot or need more iterations."""
    import calibkit.workflows.calibrate as workflow

    robot, data, _ = wrist_centre
    monkeypatch.setattr(workflow, "on_trailing_axes",
                        lambda chain, values, offsets: (offsets, (4, 5, 6)))  # no move
    with pytest.raises(ck.NumericalError) as error:
        ck.identify(robot, data, ck.IdentifyOptions(model="offsets"), base_known=True)
    message = str(error.value)
    assert "on the axes of joints 4, 5 and 6 (where they cross: the wrist centre)" in message
    assert "measure a point off those axes" in message
    assert "not of" not in message and "\n" not in message


def test_the_identifiability_warning_names_every_axis_through_the_point(wrist_centre,
                                                                         capsys, tmp_path):
    """The default marker at the wrist centre is on the axes of joints 4, 5 and 6 (the
    warning had named joint 6's alone); 50 mm along axis 6 it is on that one only."""
    _, _, path = wrist_centre
    status, out, err = run(["identifiability", "--robot", path, "--base", "base_link", "--tip",
                            "tool", "--measure", "position", "--model", "offsets"], capsys)
    assert status == 0
    assert "on the axes of joints 4, 5 and 6 (where they cross: the wrist centre)" in err
    rows = {line.split()[0]: line.split()[1:] for line in out.splitlines() if line.split()}
    assert [rows[link][3] for link in "456"] == ["-", "-", "-"]  # theta
    along = tmp_path / "axis6.urdf"
    along.write_text(wrist_centre_urdf("0.05 0 0"))
    status, _, err = run(["identifiability", "--robot", along, "--base", "base_link", "--tip",
                          "tool", "--measure", "position"], capsys)
    assert status == 0 and "on joint 6's axis" in err and "joints 4" not in err


SCARA_URDF = """<robot name="scara"><link name="base_link"/>
<link name="l1"/><joint name="j1" type="revolute"><parent link="base_link"/><child link="l1"/>
<origin xyz="0 0 0.4"/><axis xyz="0 0 1"/>
<limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
<link name="l2"/><joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
<origin xyz="0.35 0 0"/><axis xyz="0 0 1"/>
<limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
<link name="l3"/><joint name="j3" type="revolute"><parent link="l2"/><child link="l3"/>
<origin xyz="0.3 0 0"/><axis xyz="0 0 1"/>
<limit lower="-2.9" upper="2.9" effort="1" velocity="1"/></joint>
<link name="l4"/><joint name="j4" type="prismatic"><parent link="l3"/><child link="l4"/>
<origin xyz="0 0 -0.05"/><axis xyz="0 0 -1"/>
<limit lower="-0.2" upper="0.0" effort="1" velocity="1"/></joint>
<link name="tool"/><joint name="jt" type="fixed"><parent link="l4"/><child link="tool"/>
<origin xyz="0 0 0.1"/></joint></robot>"""


@pytest.fixture(scope="module")
def scara(tmp_path_factory):
    """(robot, its path, marker data at the tip origin of a robot whose link lengths are
    off nominal by a few tenths of a millimetre, its base exactly nominal)."""
    path = tmp_path_factory.mktemp("scara") / "scara4.urdf"
    path.write_text(SCARA_URDF)
    robot = ck.load_robot(str(path), base="base_link", tip="tool")
    true = robot.chain.table.nominal().copy()
    for name, deviation in (("a2", 4e-4), ("a3", 2e-4), ("theta2", 2e-4)):
        true[robot.chain.table.index(name)] += deviation
    rng = np.random.default_rng(3)
    joints = rng.uniform(robot.chain.lower, robot.chain.upper, (100, 4))
    data = ck.simulate_measurements(robot, joints, true, kind=ck.MeasurementKind.POSITION,
                                    sigma_position_m=2e-5, rng=rng)
    return robot, path, data


def test_a_scara_marker_height_held_at_its_guess_is_named_with_what_absorbs_it(scara):
    """Marker data of a SCARA with the base known: marker1_z and base_z are one quantity;
    marker1_z was held at its data-derived start (0.32 mm here too), shown as "nominal",
    and base_z reported 21 standard errors from its true 0 without a word. The warning and
    summary.json's `held_markers` say where marker1_z is held, why, and that base_z
    absorbs it; with its true value given (`start`) base_z is the robot's."""
    robot, _, data = scara
    with pytest.warns(ck.CalibkitWarning) as caught:
        fit = ck.identify(robot, data, ck.IdentifyOptions(model="complete"), base_known=True)
    warning = next(str(w.message) for w in caught if "marker1_z" in str(w.message))
    (held,) = fit.held_markers
    assert held.name == "marker1_z" and held.source == "data" and held.absorbed_by == ("base_z",)
    assert f"held at {held.value_m * 1e3:.4g} mm (its start value guessed from the data, " \
           "not a nominal value), and base_z absorbs it" in warning
    entry = fit.summary()["held_markers"]
    assert entry == [held.summary()] and entry[0]["absorbed_by"] == ["base_z"]
    index = fit.space.table.index("base_z")
    given = ck.identify(robot, data, ck.IdentifyOptions(model="complete",
                                                        start={"marker1_z": 0.0}),
                        base_known=True, warn=False)
    assert abs(given.values[index] / given.std_error[index]) < 4
    assert given.held_markers[0].source == "start"
    assert any("marker1_z = 0 mm as given" in w for w in given.warnings)
    moved = abs(fit.values[index] - given.values[index])  # the guess, in base_z
    assert abs(moved - abs(held.value_m)) < 1e-9


def test_a_column_named_as_a_fixed_joint_of_the_chain_is_said_to_be_one(tmp_path):
    """j2 is fixed: a file with columns j1, j2, j3 (the q-numbering skips fixed joints)
    was told only "missing joint column j4; expected q1..q3 or the joint names j1, j3, j4"."""
    kinds = ("revolute", "fixed", "revolute", "revolute")
    parts = ['<robot name="odd"><link name="base_link"/>']
    for k, kind in enumerate(kinds, start=1):
        parent = "base_link" if k == 1 else f"l{k - 1}"
        limit = "" if kind == "fixed" else \
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/>'
        parts.append(f'<link name="l{k}"/><joint name="j{k}" type="{kind}"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="0.1 0 0.3"/>'
                     f'{limit}</joint>')
    parts.append('<link name="tool"/><joint name="jt" type="fixed"><parent link="l4"/>'
                 '<child link="tool"/><origin xyz="0 0 0.1"/></joint></robot>')
    urdf = tmp_path / "odd.urdf"
    urdf.write_text("\n".join(parts))
    robot = ck.load_robot(str(urdf), base="base_link", tip="tool")
    assert robot.chain.joint_names == ("j1", "j3", "j4")
    measurements = tmp_path / "names_fixed.csv"
    measurements.write_text("j1,j2,j3,x,y,z\n0.1,0.2,0.3,100,200,300\n")
    with pytest.raises(ck.InputError) as error:
        ck.read_measurements(measurements, robot)
    message = str(error.value)
    assert "missing joint column j4; expected q1..q3 or the joint names j1, j3, j4" in message
    assert "(j2 is a fixed joint of the chain, not read as a joint value: q1..q3 number the " \
           "moving joints only)" in message and "\n" not in message


def test_a_scara_whose_tool_axis_never_turns_is_told_to_move_the_sensor(scara, capsys,
                                                                        tmp_path):
    """The default sensor (beside the robot) never sees a SCARA's vertical tool axis: the
    error had said "move the sensor or raise --max-incline", and no --max-incline helps."""
    _, path, _ = scara
    args = ["candidates", "--robot", path, "--base", "base_link", "--tip", "tool",
            "--count", "50", "--max-incline", "80", "--out", tmp_path / "c.csv"]
    status, _, err = run(args, capsys)
    assert status == 3 and "raise --max-incline" not in err
    assert "the tool z-axis points the same way in every configuration, (0, 0, 1) in the " \
           "reference frame (the joints do not turn it), so no --max-incline helps: move the " \
           "sensor to where that axis points (above the robot)" in err
    status, _, _ = run(args[:-2] + ["--sensor", "0,0,3000", "--out", tmp_path / "c.csv"],
                       capsys)
    assert status == 0
