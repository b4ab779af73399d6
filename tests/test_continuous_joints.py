"""URDF continuous joints (revolute without limits): read as revolute joints of infinite
limits, sampled over one turn, never refused as out of limits, and kept continuous in the
calibrated URDF (tests/test_calibrated_urdf.py checks its FK with Pinocchio's own unbounded
joints)."""

from __future__ import annotations

import numpy as np
import pytest
from lxml import etree

from calibkit.cli import main
from calibkit.io.parameters_csv import format_parameters
from calibkit.model.parametric import ParametricModel
from calibkit.model.urdf_chain import UrdfChain, continuous_joint_names, pinocchio_urdf_text
from calibkit.robots.registry import load_robot
from calibkit.selection.candidates import joint_bounds
from tests.test_calibrated_urdf import ur5_with_continuous_joints

CONTINUOUS = ("shoulder_pan_joint", "wrist_3_joint")


@pytest.fixture(scope="module")
def continuous():
    return load_robot(str(ur5_with_continuous_joints()), "base_link", "tool0")


def test_limits_are_infinite_and_the_kinematics_those_of_the_revolute_arm(continuous):
    original = load_robot("ur5")
    assert continuous_joint_names(ur5_with_continuous_joints().read_text()) == set(CONTINUOUS)
    chain = UrdfChain(ur5_with_continuous_joints(), "base_link", "tool0")
    assert np.all(np.isinf(chain.lower[[0, 5]])) and np.all(np.isinf(chain.upper[[0, 5]]))
    np.testing.assert_array_equal(chain.lower[1:5], original.chain.lower[1:5])
    q = np.random.default_rng(3).uniform(-9.0, 9.0, (50, 6))  # past one turn
    q[:, 1:5] = np.clip(q[:, 1:5], original.chain.lower[1:5], original.chain.upper[1:5])
    for row in q:  # the URDF's own FK (Pinocchio), and calibkit's MDH model of it
        assert np.allclose(chain.fk(row).homogeneous,
                           UrdfChain(original.urdf_path, "base_link", "tool0").fk(row)
                           .homogeneous, atol=1e-12)
        assert np.allclose(ParametricModel(continuous.chain).fk(row).homogeneous,
                           chain.fk(row).homogeneous, atol=1e-9)


def test_pinocchio_text_changes_only_the_continuous_joints():
    text = ur5_with_continuous_joints().read_text()
    rewritten = pinocchio_urdf_text(text)
    assert 'type="continuous"' in text and 'type="continuous"' not in rewritten
    assert pinocchio_urdf_text(load_robot("ur5").urdf_path.read_text()) == \
        load_robot("ur5").urdf_path.read_text()  # nothing to change: the same text


def test_sampling_covers_one_turn(continuous):
    lower, upper = joint_bounds(continuous.chain)
    np.testing.assert_allclose([lower[0], upper[0], lower[5], upper[5]],
                               [-np.pi, np.pi, -np.pi, np.pi])


def test_joint_values_past_a_turn_are_accepted_only_on_continuous_joints(tmp_path, capsys):
    robot = ["--robot", str(ur5_with_continuous_joints()), "--base", "base_link",
             "--tip", "tool0"]
    (tmp_path / "turns.csv").write_text("q1,q2,q3,q4,q5,q6\n40.0,-1,1,0.5,0.5,-40.0\n")
    assert main(["fk", *robot, "--joints", str(tmp_path / "turns.csv"),
                 "--out", str(tmp_path / "fk.csv")]) == 0
    (tmp_path / "past.csv").write_text("q1,q2,q3,q4,q5,q6\n0,-1,1,40.0,0.5,0\n")
    assert main(["fk", *robot, "--joints", str(tmp_path / "past.csv"),
                 "--out", str(tmp_path / "fk2.csv")]) == 2
    assert "q4" in capsys.readouterr().err and not (tmp_path / "fk2.csv").exists()


def test_simulate_and_the_calibrated_urdf_keep_the_joints_continuous(tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", "--robot", str(ur5_with_continuous_joints()), "--base",
                 "base_link", "--tip", "tool0", "--noise", "N1", "--candidates", "60",
                 "--select", "20", "--random-sets", "2", "--no-report", "--out", str(out)]) == 0
    joints = np.loadtxt(out / "candidates.csv", delimiter=",", skiprows=1, usecols=range(6))
    assert np.all(np.abs(joints[:, [0, 5]]) <= np.pi)
    assert main(["identify", "--robot", str(ur5_with_continuous_joints()), "--base",
                 "base_link", "--tip", "tool0", "--measurements", str(out / "candidates.csv"),
                 "--no-report", "--out", str(tmp_path / "id")]) == 0
    written = (tmp_path / "id" / "calibrated.urdf").read_text()
    assert continuous_joint_names(written) == set(CONTINUOUS)


def test_ik_and_correct_keep_a_continuous_joint_near_its_seed(continuous, tmp_path, capsys):
    """ik and correct on the arm with continuous joints 1 and 6 (an infinite limit made both
    fail with a traceback): seeded with joint values past one turn, each solution is the
    seed's own joints, turns included."""
    q = np.random.default_rng(5).uniform(-1.0, 1.0, (4, 6))
    q[:, 0] += 4 * np.pi  # two turns of joint 1
    q[:, 5] -= 2 * np.pi
    (tmp_path / "j.csv").write_text("q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in q))
    robot = ["--robot", str(ur5_with_continuous_joints()), "--base", "base_link", "--tip",
             "tool0"]
    assert main(["fk", *robot, "--joints", str(tmp_path / "j.csv"), "--out",
                 str(tmp_path / "poses.csv")]) == 0
    assert main(["ik", *robot, "--poses", str(tmp_path / "poses.csv"), "--seed-joints",
                 str(tmp_path / "j.csv"), "--out", str(tmp_path / "seeded.csv")]) == 0
    seeded = np.loadtxt(tmp_path / "seeded.csv", delimiter=",", skiprows=1)[:, 2:8]
    np.testing.assert_allclose(seeded, q, atol=1e-8)
    parameters = tmp_path / "nominal.csv"
    parameters.write_text(format_parameters(continuous.chain.table,
                                            continuous.chain.table.nominal()))
    assert main(["correct", *robot, "--parameters", str(parameters), "--targets",
                 str(tmp_path / "poses.csv"), "--seed-joints", str(tmp_path / "j.csv"),
                 "--out", str(tmp_path / "corrected.csv")]) == 0
    corrected = np.loadtxt(tmp_path / "corrected.csv", delimiter=",", skiprows=1)[:, 2:8]
    np.testing.assert_allclose(corrected, q, atol=1e-8)
    capsys.readouterr()


def test_a_revolute_joint_without_a_range_is_unbounded_and_a_prismatic_one_refused(tmp_path):
    """A revolute <limit> without lower and upper reads as 0, 0 (urdfdom): sampled there,
    joint 1 stayed at 0, so the complete model lost 4 identifiable parameters and a fit with
    --ignore-joint-limits stopped at 2.4 mm with exit 0. It is unbounded now, with a warning,
    and the analysis matches the arm with limits; a prismatic joint without travel is
    refused, naming it."""
    import calibkit as ck
    from calibkit.errors import CalibkitWarning, InputError

    root = etree.parse(str(load_robot("ur5").urdf_path)).getroot()
    limit = root.find("joint[@name='shoulder_pan_joint']").find("limit")
    for bound in ("lower", "upper"):
        limit.attrib.pop(bound)
    path = tmp_path / "rangeless.urdf"
    path.write_text(etree.tostring(root, encoding="unicode"))
    with pytest.warns(CalibkitWarning, match="revolute joint shoulder_pan_joint no range"):
        rangeless = load_robot(str(path), "base_link", "tool0")
    assert np.isinf(rangeless.chain.lower[0]) and np.isinf(rangeless.chain.upper[0])
    lower, upper = joint_bounds(rangeless.chain)
    assert (lower[0], upper[0]) == (-np.pi, np.pi)
    counts = [len(ck.identifiability(robot, "complete")[1].identifiable)
              for robot in (rangeless, load_robot("ur5"))]
    assert counts[0] == counts[1] == 30
    slider = etree.fromstring(
        '<robot name="slider"><link name="a"/><link name="b"/>'
        '<joint name="slide" type="prismatic"><parent link="a"/><child link="b"/>'
        '<axis xyz="0 0 1"/><limit effort="1" velocity="1"/></joint></robot>')
    (tmp_path / "slider.urdf").write_text(etree.tostring(slider, encoding="unicode"))
    with pytest.raises(InputError, match="prismatic joint 'slide' has no travel"):
        load_robot(str(tmp_path / "slider.urdf"), "a", "b")
