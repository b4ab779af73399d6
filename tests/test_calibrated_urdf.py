"""calibrated.urdf is the user's URDF corrected: its FK (read back by Pinocchio and by
yourdfpy, two independent URDF parsers) is the calibrated model's, and an XML diff against the
input shows only the chain's joint origins and the added frames."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from lxml import etree

import calibkit as ck
from calibkit.api import calibration as api_calibration
from calibkit.cli import main
from calibkit.errors import InputError
from calibkit.export.calibrated_urdf import (
    MEASUREMENT_FRAME,
    TOOL_FRAME,
    CalibratedUrdf,
    calibrated_urdf,
)
from calibkit.io.measurements_csv import format_measurements
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.base_fold import base_parameters
from calibkit.model.parametric import ParametricModel
from calibkit.model.segment_change import split_twist
from calibkit.model.urdf_chain import UrdfChain
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots import example_robot_data
from calibkit.robots.registry import Robot, load_robot
from tests.helpers import emitting, shared_data_missing

TIAGO = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap" / \
    "tiago_48_schunk.urdf"
TOOL_NAMES = tuple(f"tool_{s}" for s in ("x", "y", "z", "rx", "ry", "rz"))


def odd_urdf(variant: str) -> str:
    """A variant of ../shared/tools/odd_urdf.py's odd arm."""
    tool = Path(__file__).resolve().parents[2] / "shared" / "tools" / "odd_urdf.py"
    return subprocess.run([sys.executable, str(tool), variant], capture_output=True,
                          text=True, check=True).stdout


def ur5_with_continuous_joints() -> Path:
    """The UR5 of example-robot-data with its first and last joints continuous (no limits),
    as many arms' URDFs declare them; written once per machine (atomically: test workers)."""
    path = Path(tempfile.gettempdir()) / "calibkit-tests" / "ur5_continuous.urdf"
    if not path.is_file():
        root = etree.parse(str(load_robot("ur5").urdf_path)).getroot()
        for name in ("shoulder_pan_joint", "wrist_3_joint"):
            joint = root.find(f"joint[@name='{name}']")
            joint.set("type", "continuous")
            for bound in ("lower", "upper"):
                joint.find("limit").attrib.pop(bound)
        path.parent.mkdir(parents=True, exist_ok=True)
        partial = path.with_suffix(f".{os.getpid()}.tmp")
        partial.write_text(etree.tostring(root, encoding="unicode"))
        os.replace(partial, path)
    return path


def robot_specs():
    yield "irb6600", ("irb6600", None, None)
    for name in ("ur5", "ur10", "panda"):
        yield name, (name, None, None)
    yield "ur5-continuous", (str(ur5_with_continuous_joints()), "base_link", "tool0")
    if not shared_data_missing(TIAGO):
        yield "tiago", (str(TIAGO), "base_link", "wrist_ft_tool_link")
    robots = example_robot_data.robots_directory()
    yield "xarm7", (str(robots / "xarm_description" / "urdf" / "xarm7.urdf"), "link_base",
                    "link_eef")
    # Kinova Jaco 2: continuous joints 1, 4, 6; SO-100: a 5-joint arm whose gripper joint is
    # named like the tip link (Pinocchio cannot reduce such a model as it is)
    yield "kinova", (str(robots / "kinova_description" / "robots" / "kinova.urdf"),
                     "j2s6s200_link_base", "j2s6s200_end_effector")
    yield "so100", (str(robots / "so_arm_description" / "urdf" / "so100.urdf"), "base",
                    "gripper")
    # through the gripper joint to the jaw: a chain joint named like a link; an ANYmal C leg:
    # every joint named like a link, the other legs' too (locked)
    yield "so100-jaw", (str(robots / "so_arm_description" / "urdf" / "so100.urdf"), "base",
                        "jaw")
    yield "anymal-leg", (str(robots / "anymal_c_simple_description" / "urdf" / "anymal.urdf"),
                         "base", "LF_FOOT")


SPECS = dict(robot_specs())


@cache
def robot(name: str) -> Robot:
    return load_robot(*SPECS[name])


def deviated(chain, rng) -> np.ndarray:
    """Nominal values plus random deviations of every parameter, base_* and tool_* too
    (2 mm, 2 mrad)."""
    scale = np.array([2e-3 for _ in chain.table])
    return chain.table.nominal() + rng.normal(0.0, 1.0, len(scale)) * scale


def identified_base_chain(rob: Robot, rng):
    """The chain identify uses without a registration: a measurement frame far from the robot
    (a guess) in front of the nominal base_fixed."""
    guess = pin.SE3(pin.exp3(rng.normal(0.0, 1.0, 3)), rng.uniform(-3.0, 3.0, 3))
    return replace(rob.mdh, base_fixed=guess * rob.mdh.base_fixed).to_chain()


def configurations(chain, count: int, rng) -> np.ndarray:
    lower = np.where(np.isfinite(chain.lower), chain.lower, -np.pi)
    upper = np.where(np.isfinite(chain.upper), chain.upper, np.pi)
    return rng.uniform(lower, upper, (count, chain.n_joints))


def pinocchio_poses(text: str, joint_names, frame_from: str, frame_to: str, qs) -> list:
    """frame_from_T_frame_to of the URDF ``text`` read by Pinocchio as it is (a continuous
    joint is Pinocchio's unbounded revolute joint, configured by cos q and sin q), every other
    joint at its neutral value."""
    model = pin.buildModelFromXML(text)
    data = model.createData()
    joints = [model.joints[model.getJointId(n)] for n in joint_names]
    def link_frame(name):  # the link's frame where a joint has the same name (SO-100)
        if model.existFrame(name, pin.FrameType.BODY):
            return model.getFrameId(name, pin.FrameType.BODY)
        return model.getFrameId(name)

    source, target = link_frame(frame_from), link_frame(frame_to)
    assert model.frames[source].name == frame_from and model.frames[target].name == frame_to
    poses = []
    for q in qs:
        full = pin.neutral(model)
        for joint, value in zip(joints, q):
            if joint.nq == 2:  # JointModelRUB*
                full[joint.idx_q:joint.idx_q + 2] = np.cos(value), np.sin(value)
            else:
                full[joint.idx_q] = value
        pin.framesForwardKinematics(model, data, full)
        poses.append(data.oMf[source].actInv(data.oMf[target]))
    return poses


def yourdfpy_poses(path: Path, joint_names, frame_from: str, frame_to: str, qs) -> list:
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    poses = []
    for q in qs:
        urdf.update_cfg(dict(zip(joint_names, q)))
        matrix = urdf.get_transform(frame_to, frame_from)
        poses.append(pin.SE3(matrix[:3, :3], matrix[:3, 3]))
    return poses


def assert_both_readers_give_the_model(written, chain, values, rng, tmp_path) -> None:
    """Pinocchio and yourdfpy, reading ``written`` (a CalibratedUrdf), place the tool frame
    in the measurement frame as the calibrated model does, to 1e-9, at 50 configurations."""
    path = tmp_path / "calibrated.urdf"
    path.write_text(written.text)
    qs = configurations(chain, 50, rng)
    model = ParametricModel(chain, values)
    expected = [model.fk(q) for q in qs]
    frames = (written.measurement_frame, written.tool_frame)
    for poses in (pinocchio_poses(written.text, chain.joint_names, *frames, qs),
                  yourdfpy_poses(path, chain.joint_names, *frames, qs)):
        assert max(worst_errors(expected, poses)) < 1e-9


def worst_errors(expected, actual) -> tuple[float, float]:
    """Largest position error (m) and rotation angle (rad) over pose pairs."""
    position = max(np.abs(e.translation - a.translation).max() for e, a in zip(expected, actual))
    angle = max(np.linalg.norm(pin.log3(e.rotation.T @ a.rotation))
                for e, a in zip(expected, actual))
    return float(position), float(angle)


# --- structural diff ------------------------------------------------------------------------
def canonical(element, skip_origin_of: frozenset[str] = frozenset()):
    """Nested tuples of tags, attributes (in order), texts and children; the <origin> of the
    joints named in ``skip_origin_of`` left out."""
    if not isinstance(element.tag, str):  # comment or processing instruction
        return ("#", element.text)
    children = [c for c in element if not (
        element.tag == "joint" and element.get("name") in skip_origin_of and c.tag == "origin")]
    return (element.tag, tuple(element.attrib.items()), (element.text or "").strip(),
            tuple(canonical(c, skip_origin_of) for c in children))


def document(text_or_path) -> etree._Element:
    if isinstance(text_or_path, Path):
        return etree.parse(str(text_or_path)).getroot()
    return etree.fromstring(text_or_path.encode())


def siblings(root) -> list:
    before, element = [], root.getprevious()
    while element is not None:
        before.insert(0, element)
        element = element.getprevious()
    return before


def check_only_origins_and_frames_changed(input_path: Path, written: CalibratedUrdf,
                                          chain_joints) -> None:
    before, after = document(input_path), document(written.text)
    added_links = {written.measurement_frame, written.tool_frame, *written.marker_frames}
    added, kept = [], []
    for element in after:
        is_added = (element.tag == "link" and element.get("name") in added_links) or \
            (element.tag == "joint" and element.find("child") is not None
             and element.find("child").get("link") in added_links) or \
            (not isinstance(element.tag, str) and "added by calibkit" in element.text)
        (added if is_added else kept).append(element)
    assert len(added) == 1 + 2 * len(added_links)
    for element in added:
        if element.tag == "joint":
            assert element.get("type") == "fixed"
            assert element.find("child").get("link") in added_links
    skip = frozenset(chain_joints)
    assert [canonical(e) for e in siblings(after)] == [canonical(e) for e in siblings(before)]
    assert (after.tag, tuple(after.attrib.items())) == (before.tag, tuple(before.attrib.items()))
    assert [canonical(e, skip) for e in kept] == [canonical(e, skip) for e in before]


# --- FK of the written file -----------------------------------------------------------------
@pytest.mark.parametrize("base_identified", [False, True], ids=["base known", "base identified"])
@pytest.mark.parametrize("name", list(SPECS))
def test_written_urdf_reproduces_the_calibrated_model(name, base_identified, tmp_path):
    rob = robot(name)
    rng = np.random.default_rng(13)
    chain = identified_base_chain(rob, rng) if base_identified else rob.chain
    values = deviated(chain, rng)
    offsets = np.array([[0.05, 0.0, 0.02], [-0.03, 0.04, 0.01]])
    written = calibrated_urdf(rob, chain, values, offsets, (1, 4))
    path = tmp_path / "calibrated.urdf"
    path.write_text(written.text)
    model = ParametricModel(chain, values)
    qs = configurations(chain, 1000, rng)
    expected = [model.fk(q) for q in qs]
    frames = (written.measurement_frame, written.tool_frame)
    by_pinocchio = pinocchio_poses(written.text, chain.joint_names, *frames, qs)
    position, angle = worst_errors(expected, by_pinocchio)
    print(f"{name} ({'base identified' if base_identified else 'base known'}): "
          f"max FK error {position:.2e} m, {angle:.2e} rad over {len(qs)} configurations")
    assert position < 1e-9 and angle < 1e-9
    by_yourdfpy = yourdfpy_poses(path, chain.joint_names, *frames, qs[:200])
    assert max(worst_errors(expected[:200], by_yourdfpy)) < 1e-9
    # markers: fixed frames at their offsets in the calibrated tool frame
    assert written.marker_frames == ("calibkit_marker1", "calibkit_marker4")
    for marker, offset in zip(written.marker_frames, offsets):
        poses = pinocchio_poses(written.text, chain.joint_names, frames[0], marker, qs[:20])
        for pose, tip in zip(poses, expected[:20]):
            assert np.abs(pose.translation - tip.act(offset)).max() < 1e-9
    check_only_origins_and_frames_changed(rob.urdf_path, written, chain.joint_names)


def test_a_prismatic_axis_that_is_not_a_unit_vector_is_written_as_one(tmp_path):
    """axis="0 0 -2" on a prismatic joint: Pinocchio (and calibkit) normalise it, yourdfpy
    moves the joint by q times its length; the calibrated URDF kept it and was another robot
    in yourdfpy (0.23 m off). It writes a prismatic joint's axis as a unit vector, and both
    readers agree with the calibrated model; the revolute joints' axes of length 2 and 3
    stay as written (review r218 F4: every reader turns about their direction)."""
    from tests.helpers import six_axis_urdf

    axes = ("0 0 1", "0 2 0", "0 0 -2", "1 0 0", "0 3 0", "1 0 0")
    text = six_axis_urdf(axes)
    text = text.replace('<joint name="j3" type="revolute">', '<joint name="j3" type="prismatic">')
    text = text.replace('<limit lower="-3" upper="3"', '<limit lower="-0.3" upper="0.3"', 3)
    source = tmp_path / "arm.urdf"
    source.write_text(text)
    rob = load_robot(str(source), "base_link", "tool")
    rng = np.random.default_rng(17)
    values = deviated(rob.chain, rng)
    written = calibrated_urdf(rob, rob.chain, values)
    written_axes = [e.find("axis").get("xyz") for e in document(written.text).findall("joint")
                    if e.find("axis") is not None]
    assert written_axes[:2] + written_axes[3:] == [*axes[:2], *axes[3:]]
    assert [float(v) for v in written_axes[2].split()] == [0.0, 0.0, -1.0]
    assert_both_readers_give_the_model(written, rob.chain, values, rng, tmp_path)
    assert "; 1 prismatic joint axis/axes written as unit vectors" in written.text


def test_revolute_axes_stay_as_written_and_only_origins_change(tmp_path):
    """Review r218 F4: a Stanford-type arm (R R P R R R) whose joint 1 has axis="0 0 2",
    joint 5 "0 0.6 0.8" and joint 4 no <origin>: calibrated.urdf had rewritten joint 1's axis
    as "0 0 1.0". Now the structural diff against the input shows only the chain's joint
    origins (joint 4's added) and calibkit's frames, and Pinocchio and yourdfpy read the
    calibrated model back."""
    joint = ('<joint name="j{k}" type="{kind}"><parent link="l{parent}"/><child link="l{k}"/>'
             '{origin}<axis xyz="{axis}"/><limit lower="{low}" upper="{high}" effort="100" '
             'velocity="1"/></joint>')
    specs = ((1, "revolute", '<origin xyz="0 0 0.4" rpy="0 0 0"/>', "0 0 2", -2.8, 2.8),
             (2, "revolute", '<origin xyz="0 0.15 0"/>', "0 1 0", -1.5, 1.5),
             (3, "prismatic", '<origin xyz="0 0 0.3"/>', "0 0 1", 0.0, 0.5),
             (4, "revolute", "", "0 0 1", -2.8, 2.8),
             (5, "revolute", '<origin xyz="0 0 0.08"/>', "0 0.6 0.8", -2.0, 2.0),
             (6, "revolute", '<origin xyz="0 0 0.08" />', "0 0 1", -2.8, 2.8))
    text = "\n  ".join(
        ['<?xml version="1.0"?>\n<robot name="stanford">', '<link name="l0"/>',
         *(f'<link name="l{k}"/>' for k in range(1, 7)), '<link name="tool0"/>',
         *(joint.format(k=k, kind=kind, parent=k - 1, origin=origin, axis=axis, low=low,
                        high=high) for k, kind, origin, axis, low, high in specs),
         '<joint name="tool0_joint" type="fixed"><parent link="l6"/><child link="tool0"/>'
         '<origin xyz="0 0 0.05"/></joint>']) + "\n</robot>\n"
    source = tmp_path / "stanford.urdf"
    source.write_text(text)
    rob = load_robot(str(source), "l0", "tool0")
    rng = np.random.default_rng(18)
    values = deviated(rob.chain, rng)
    written = calibrated_urdf(rob, rob.chain, values)
    check_only_origins_and_frames_changed(source, written, rob.chain.joint_names)
    axes = {e.get("name"): e.find("axis").get("xyz")
            for e in document(written.text).findall("joint") if e.find("axis") is not None}
    assert axes == {f"j{k}": axis for k, _, _, axis, _, _ in specs}
    assert document(written.text).find("joint[@name='j4']/origin") is not None
    assert_both_readers_give_the_model(written, rob.chain, values, rng, tmp_path)
    assert "axis/axes written" not in written.text


def test_the_user_names_stay_and_xarm_links_called_link1_to_7_load(tmp_path):
    """The stick figure renamed links (link1..linkN) and so clashed with the xArm's own."""
    rob = robot("xarm7")
    written = calibrated_urdf(rob, rob.chain, deviated(rob.chain, np.random.default_rng(2)))
    model = pin.buildModelFromXML(written.text)
    original = pin.buildModelFromUrdf(str(rob.urdf_path))
    assert list(model.names) == list(original.names)
    assert {f.name for f in model.frames} == {f.name for f in original.frames} | {
        MEASUREMENT_FRAME, f"{MEASUREMENT_FRAME}_joint", TOOL_FRAME, f"{TOOL_FRAME}_joint"}
    assert (written.base_link, written.tip_link) == ("link_base", "link_eef")


# --- what goes where ------------------------------------------------------------------------
def added_origin(written: CalibratedUrdf, link: str) -> pin.SE3:
    root = document(written.text)
    joint = next(j for j in root.findall("joint") if j.find("child").get("link") == link)
    origin = joint.find("origin")
    xyz = [float(v) for v in origin.get("xyz").split()]
    rpy = [float(v) for v in origin.get("rpy").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz))


def joint_origins(root, names) -> list[pin.SE3]:
    joints = {j.get("name"): j for j in root.findall("joint")}
    out = []
    for name in names:
        origin = joints[name].find("origin")
        xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
        rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
        out.append(pin.SE3(pin.rpy.rpyToMatrix(*rpy), np.array(xyz)))
    return out


def se3_distance(a: pin.SE3, b: pin.SE3) -> float:
    return float(np.abs(pin.log6(a.actInv(b)).vector).max())


@pytest.mark.parametrize("name", list(SPECS))
def test_nominal_values_give_back_the_input_origins(name):
    rob = robot(name)
    written = calibrated_urdf(rob, rob.chain, rob.chain.table.nominal())
    after = joint_origins(document(written.text), rob.chain.joint_names)
    before = joint_origins(document(rob.urdf_path), rob.chain.joint_names)
    assert max(se3_distance(a, b) for a, b in zip(after, before)) < 1e-12
    assert se3_distance(added_origin(written, written.tool_frame), pin.SE3.Identity()) < 1e-12
    assert se3_distance(added_origin(written, written.measurement_frame),
                        pin.SE3.Identity()) < 1e-12


def tool_values_for(chain, correction: pin.SE3) -> np.ndarray:
    """Nominal values with tool_* set so that the tip moves by ``correction`` in frame N:
    calibrated N_T_tip = correction * nominal N_T_tip."""
    nominal = chain.table.nominal()
    n = chain.n_joints
    tool_fixed = chain.segments[n][-1]
    link_l = chain.segment_transform(n, nominal) * tool_fixed.inverse()
    values = nominal.copy()
    values[[chain.table.index(t) for t in TOOL_NAMES]] = base_parameters(
        link_l.inverse() * correction * link_l)
    return values


def axial_values_for(chain, turn_rad: float, shift_m: float) -> np.ndarray:
    """Nominal values with the last joint's theta and d (where the model has d) changed by
    ``turn_rad`` and ``shift_m``: its frame turned about and moved along its axis."""
    values = chain.table.nominal().copy()
    n = chain.n_joints
    values[chain.table.index(f"theta{n}")] += turn_rad
    if f"d{n}" in chain.table.names:
        values[chain.table.index(f"d{n}")] += shift_m
    return values


@pytest.mark.parametrize("name", list(SPECS))
def test_a_correction_along_the_last_axis_leaves_the_users_links_where_they_are(name):
    """A turn about and a shift along the last joint's axis, in the tool's parameters or in
    the last joint's theta and d, which the data cannot tell apart: the calibrated tool frame
    carries it, and every joint origin is the URDF's, so the last link's body and the frames
    on it (a flange, tool0) stay where the URDF has them. (It had been folded into the last
    joint's origin: a probe 111 mm out along an IRB 120's last axis and turned 0.3 rad
    about it moved link 6, its flange and tool0 by as much.) The tool frame's FK equals the
    calibrated model's, read by Pinocchio."""
    rob = robot(name)
    twist = pin.SE3(pin.exp3(np.array([0.0, 0.0, 0.013])), np.array([0.0, 0.0, 0.004]))
    for values in (tool_values_for(rob.chain, twist), axial_values_for(rob.chain, 0.3, 0.111)):
        written = calibrated_urdf(rob, rob.chain, values)
        assert se3_distance(added_origin(written, written.tool_frame),
                            pin.SE3.Identity()) > 1e-3
        qs = configurations(rob.chain, 50, np.random.default_rng(4))
        expected = [ParametricModel(rob.chain, values).fk(q) for q in qs]
        tool = pinocchio_poses(written.text, rob.chain.joint_names, written.base_link,
                               written.tool_frame, qs)
        assert max(worst_errors(expected, tool)) < 1e-9
        after = joint_origins(document(written.text), rob.chain.joint_names)
        before = joint_origins(document(rob.urdf_path), rob.chain.joint_names)
        assert max(se3_distance(a, b) for a, b in zip(after, before)) < 1e-12


@pytest.mark.parametrize("name", ["irb6600", "ur5", "panda"])
def test_a_tool_correction_normal_to_the_last_axis_goes_into_the_tool_frame(name):
    rob = robot(name)
    shift = pin.SE3(pin.exp3(np.array([0.004, -0.002, 0.0])), np.array([0.003, 0.001, 0.0]))
    written = calibrated_urdf(rob, rob.chain, tool_values_for(rob.chain, shift))
    after = joint_origins(document(written.text), rob.chain.joint_names)
    before = joint_origins(document(rob.urdf_path), rob.chain.joint_names)
    assert max(se3_distance(a, b) for a, b in zip(after, before)) < 1e-12
    assert se3_distance(added_origin(written, written.tool_frame), pin.SE3.Identity()) > 1e-3


def test_split_twist_recomposes_and_leaves_no_z_motion():
    rng = np.random.default_rng(9)
    for _ in range(100):
        correction = pin.SE3(pin.exp3(rng.normal(0.0, 1.0, 3)), rng.normal(0.0, 1.0, 3))
        twist, remainder = split_twist(correction)
        assert se3_distance(twist * remainder, correction) < 1e-12
        assert np.allclose(twist.rotation[2], [0, 0, 1]) and np.allclose(twist.translation[:2], 0)
        assert abs(remainder.translation[2]) < 1e-12
        assert abs(pin.log3(remainder.rotation)[2]) < 1e-12  # turns about an axis normal to z
        pure = pin.SE3(pin.exp3(np.array([0.0, 0.0, rng.uniform(-3, 3)])),
                       np.array([0.0, 0.0, rng.normal()]))
        assert se3_distance(split_twist(pure)[1], pin.SE3.Identity()) < 1e-12


def test_the_measurement_frame_hangs_below_the_base_link_and_the_root_stays():
    """TIAGo's base_link has a parent (base_footprint): the root is not moved."""
    if shared_data_missing(TIAGO):
        pytest.skip("shared TIAGo data not present")
    rob = robot("tiago")
    rng = np.random.default_rng(3)
    chain = identified_base_chain(rob, rng)
    written = calibrated_urdf(rob, chain, deviated(chain, rng))
    model = pin.buildModelFromXML(written.text)
    original = pin.buildModelFromUrdf(str(rob.urdf_path))
    root_of = lambda m: m.frames[1].name  # noqa: E731  the frame below 'universe'
    assert root_of(model) == root_of(original) != "base_link"
    link = model.frames[model.getFrameId(written.measurement_frame)]
    joint = model.frames[link.parentFrame]
    assert joint.name == f"{MEASUREMENT_FRAME}_joint"
    assert model.frames[joint.parentFrame].name == "base_link"


def test_taken_names_get_a_suffix(tmp_path):
    rob = robot("ur5")
    text = rob.urdf_path.read_text().replace(
        "</robot>",
        f'<link name="{TOOL_FRAME}"/><joint name="j_a" type="fixed"><parent link="base_link"/>'
        f'<child link="{TOOL_FRAME}"/></joint><link name="{MEASUREMENT_FRAME}_joint"/>'
        f'<joint name="j_b" type="fixed"><parent link="base_link"/>'
        f'<child link="{MEASUREMENT_FRAME}_joint"/></joint></robot>')
    path = tmp_path / "ur5_with_names.urdf"
    path.write_text(text)
    user = load_robot(str(path), "base_link", "tool0")
    written = calibrated_urdf(user, user.chain, deviated(user.chain, np.random.default_rng(1)))
    assert written.tool_frame == f"{TOOL_FRAME}_2"
    assert written.measurement_frame == MEASUREMENT_FRAME
    root = document(written.text)
    parents = {j.get("name"): j.find("parent").get("link") for j in root.findall("joint")}
    assert parents[f"{MEASUREMENT_FRAME}_joint_2"] == "base_link"
    assert parents[f"{TOOL_FRAME}_2_joint"] == "tool0"
    pin.buildModelFromXML(written.text)  # names unique: Pinocchio accepts it


def test_a_tip_given_as_a_joint_name_uses_its_child_link():
    path, base, _ = example_robot_data.urdf("ur5")
    rob = load_robot(str(path), base, "wrist_3_link-tool0_fixed_joint")
    values = deviated(rob.chain, np.random.default_rng(6))
    written = calibrated_urdf(rob, rob.chain, values)
    assert written.tip_link == "tool0"
    qs = configurations(rob.chain, 50, np.random.default_rng(6))
    expected = [ParametricModel(rob.chain, values).fk(q) for q in qs]
    poses = pinocchio_poses(written.text, rob.chain.joint_names, written.measurement_frame,
                            written.tool_frame, qs)
    assert max(worst_errors(expected, poses)) < 1e-9


# --- refusals and the fallback --------------------------------------------------------------
def test_a_urdf_that_is_not_the_robots_model_is_refused(tmp_path):
    rob = robot("irb6600")
    text = rob.urdf_path.read_text()
    moved = tmp_path / "moved.urdf"
    moved.write_text(text.replace('<origin xyz="0.2 1.142', '<origin xyz="0.201 1.142'))
    with pytest.raises(InputError, match="joint 'q4' of the URDF is not joint 4"):
        calibrated_urdf(replace(rob, urdf_path=moved), rob.chain, rob.chain.table.nominal())
    # the fixed joint after the last one (to the tip link L) 1 mm longer than the model's tip
    tip = tmp_path / "tip.urdf"
    assert text.count('<origin xyz="0 0 0.10565"') == 1
    tip.write_text(text.replace('<origin xyz="0 0 0.10565"', '<origin xyz="0 0 0.10665"'))
    with pytest.raises(InputError, match=r"the URDF's tip frame is not the robot model's "
                                         r"\(off by 0\.001 m/rad\)") as caught:
        calibrated_urdf(replace(rob, urdf_path=tip), rob.chain, rob.chain.table.nominal())
    assert caught.value.file == str(tip)
    renamed = tmp_path / "renamed.urdf"
    renamed.write_text(text.replace('<joint name="q3"', '<joint name="elbow"'))
    with pytest.raises(InputError, match="are q1, q2, elbow, q4, q5, q6; the model has q1"):
        calibrated_urdf(replace(rob, urdf_path=renamed), rob.chain, rob.chain.table.nominal())


def test_without_a_urdf_the_chain_is_written_as_a_stick_figure():
    rob = replace(robot("irb6600"), urdf_path=None)
    values = deviated(rob.chain, np.random.default_rng(0))
    written = calibrated_urdf(rob, rob.chain, values, comment="c")
    assert written.text == chain_to_urdf(rob.chain, values, comment="c")
    assert (written.measurement_frame, written.tool_frame) == ("base_link", "L")


def test_a_stick_figure_of_continuous_joints_loads_with_one_value_per_joint():
    """The stick figure wrote a continuous joint's limits as -inf/inf, which urdfdom
    refuses (view's fallback for a mesh it cannot use was a traceback); now the joints hold
    the +-1e6 limits calibkit gives Pinocchio, one configuration value each, and the figure's
    FK is the chain's."""
    rob = load_robot(str(ur5_with_continuous_joints()), "base_link", "tool0")
    assert np.isinf(rob.chain.upper[0])
    values = deviated(rob.chain, np.random.default_rng(1))
    text = chain_to_urdf(rob.chain, values)
    assert "inf" not in text
    model = pin.buildModelFromXML(text)
    assert model.nq == rob.chain.n_joints
    q = np.array([0.3, -0.4, 0.5, 0.2, -0.1, 7.0])
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    tip = data.oMf[model.getFrameId("tool0")]
    expected = ParametricModel(rob.chain, values).fk(q)
    assert np.allclose(tip.homogeneous, expected.homogeneous, atol=1e-12)


def test_relative_mesh_paths_are_made_absolute_and_others_kept(tmp_path):
    """A relative mesh filename was copied as it was, so calibrated.urdf, written in another
    folder, lost its meshes (view drew stick figures); package:// and absolute ones stay."""
    folder = tmp_path / "robot"
    (folder / "meshes").mkdir(parents=True)
    text = odd_urdf("mesh").replace('filename="m.stl"', 'filename="meshes/m.stl"', 1)
    text = text.replace("<link name=\"l2\">", '<link name="l2"><visual><geometry><mesh '
                        'filename="package://arm/l2.stl"/></geometry></visual>', 1)
    assert 'filename="meshes/m.stl"' in text and "package://arm/l2.stl" in text
    urdf = folder / "arm.urdf"
    urdf.write_text(text)
    rob = load_robot(str(urdf), "base_link", "tool")
    written = calibrated_urdf(rob, rob.chain, rob.chain.table.nominal()).text
    root = etree.fromstring(written.encode())
    names = [mesh.get("filename") for mesh in root.iter("mesh")]
    assert names[0] == str((folder / "meshes" / "m.stl").resolve())
    assert "package://arm/l2.stl" in names
    assert "1 relative mesh path(s) made absolute" in written


@pytest.mark.parametrize("call", ["identify", "calibrate"])
def test_a_chain_no_calibrated_urdf_can_correct_is_refused_before_the_fit(call, monkeypatch):
    """UR5 from its link 'base' (a fixed child of base_link beside the arm): fk and
    candidates take the chain, but no copy of the URDF can correct it, and identify said so
    only after the fit. Now before it, naming the common parent link that would work."""
    path, _, tip = example_robot_data.urdf("ur5")
    sibling = load_robot(str(path), "base", tip)
    data = ck.simulate_measurements(sibling, ck.candidate_poses(sibling, 40, seed=1).joints)

    def no_fit(*_args, **_kwargs):
        raise AssertionError("the fit ran")

    monkeypatch.setattr(api_calibration, "calibrate_workflow", no_fit)
    with pytest.raises(InputError, match="'tool0' is not below 'base' in the URDF tree.*their "
                                         "common parent link is 'base_link'"):
        if call == "identify":
            ck.identify(sibling, data, base_known=True)
        else:
            ck.calibrate(sibling, data, 20, base_known=True)
    with pytest.raises(AssertionError, match="the fit ran"):  # the arm from base_link fits
        ck.identify(load_robot(str(path), "base_link", tip), data, base_known=True)


# --- end to end: an arm calibrated from its own URDF ------------------------------------------
def actual_robot_data(name: str, kind: MeasurementKind, count: int, rng,
                      in_base_frame: bool = False):
    """Noise-free measurements of the URDF's own Pinocchio model with every joint placement
    perturbed, seen from a tracker frame (or ``in_base_frame``: from the base link); returns
    the data and a function giving the actual tracker_T_tip."""
    path, base, tip = example_robot_data.urdf(name)
    chain = UrdfChain(path, base, tip)
    model = pin.Model(chain.model)
    for j in range(1, model.njoints):
        twist = np.concatenate([rng.normal(0, 1e-3, 3), rng.normal(0, 2e-3, 3)])
        model.jointPlacements[j] = model.jointPlacements[j] * pin.exp6(twist)
    data = model.createData()
    tracker_T_base = pin.SE3.Identity() if in_base_frame else pin.SE3(
        pin.exp3(np.array([0.1, -0.2, 1.2])), np.array([1.5, -0.4, 0.3]))

    def actual(q):
        pin.framesForwardKinematics(model, data, q)
        return tracker_T_base * data.oMf[model.getFrameId(base)].actInv(
            data.oMf[model.getFrameId(tip)])

    joints = configurations(chain, count, rng)
    tips = [actual(q) for q in joints]
    n = len(joints)
    if kind is MeasurementKind.POSE:
        measured = MeasurementSet(
            f"{name} simulated", joints, kind, np.array([[t.translation] for t in tips]),
            np.array([t.rotation for t in tips]), np.full((n, 3), 1e-4), np.full((n, 3), 1e-4),
            (1,), tuple(range(2, n + 2)), sigmas_from_file=True)
    else:
        positions = np.array([[t.act(m) for m in MARKERS_IN_TIP] for t in tips])
        measured = MeasurementSet(f"{name} simulated", joints, kind, positions, None,
                                  np.full((n, 3), 1e-4), None, (1, 2, 3),
                                  tuple(range(2, n + 2)), sigmas_from_file=True)
    return measured, actual, chain


MARKERS_IN_TIP = np.array([[0.06, 0.0, 0.03], [-0.04, 0.05, 0.02], [0.0, -0.07, 0.05]])


@pytest.mark.parametrize("name, kind", [("ur5", MeasurementKind.POSE),
                                        ("panda", MeasurementKind.POSITION)])
def test_identify_writes_the_users_urdf_corrected(name, kind, tmp_path):
    rng = np.random.default_rng(31)
    measured, actual, urdf_chain = actual_robot_data(name, kind, 60, rng)
    rob = robot(name)
    data = tmp_path / "measured.csv"
    data.write_text(format_measurements(measured, rob.chain))
    out = tmp_path / "run"
    assert main(["identify", "--robot", name, "--model", "complete", "--measurements",
                 str(data), "--out", str(out)]) == 0
    written_path = out / "calibrated.urdf"
    frames = json.loads((out / "summary.json").read_text())["calibrated_urdf"]
    written = CalibratedUrdf(written_path.read_text(), frames["base_link"], frames["tip_link"],
                             frames["measurement_frame"], frames["tool_frame"],
                             tuple(frames["marker_frames"]))
    check_only_origins_and_frames_changed(rob.urdf_path, written, rob.chain.joint_names)
    qs = configurations(urdf_chain, 200, rng)
    truth = [actual(q) for q in qs]
    if kind is MeasurementKind.POSE:
        poses = pinocchio_poses(written.text, rob.chain.joint_names, written.measurement_frame,
                                written.tool_frame, qs)
        position, angle = worst_errors(truth, poses)
        print(f"{name}: calibrated.urdf vs the actual robot {position:.2e} m, {angle:.2e} rad")
        assert position < 1e-9 and angle < 1e-9
    else:
        assert written.marker_frames == ("calibkit_marker1", "calibkit_marker2",
                                         "calibkit_marker3")
        for marker, offset in zip(written.marker_frames, MARKERS_IN_TIP):
            poses = pinocchio_poses(written.text, rob.chain.joint_names,
                                    written.measurement_frame, marker, qs)
            worst = max(np.abs(p.translation - t.act(offset)).max() for p, t in zip(poses, truth))
            print(f"{name} {marker}: calibrated.urdf vs the actual marker {worst:.2e} m")
            assert worst < 1e-9


@pytest.mark.parametrize("model", ["complete", "offsets"])
def test_with_the_base_known_the_base_link_carries_the_correction(model, tmp_path):
    """Data in the base link's frame (`--base-known`): the complete and offsets models' base
    parameters are the robot's own geometry (where joint 1 sits on the base link), so they go
    into joint 1's origin and calibkit_measurement is the base link. They had gone into
    calibkit_measurement, which left the chain from the base link as wrong as the nominal
    robot (1.3 mm on a UR5 with d1 + 1 mm)."""
    rng = np.random.default_rng(32)
    measured, actual, urdf_chain = actual_robot_data("ur5", MeasurementKind.POSE, 60, rng,
                                                     in_base_frame=True)
    rob = robot("ur5")
    data = tmp_path / "measured.csv"
    data.write_text(format_measurements(measured, rob.chain))
    out = tmp_path / "run"
    assert main(["identify", "--robot", "ur5", "--model", model, "--base-known",
                 "--measurements", str(data), "--no-report", "--out", str(out)]) == 0
    text = (out / "calibrated.urdf").read_text()
    qs = configurations(urdf_chain, 100, rng)
    from_base = pinocchio_poses(text, rob.chain.joint_names, "base_link", TOOL_FRAME, qs)
    fitted = ParametricModel(rob.chain, ck.read_parameters(out / "parameters.csv", rob))
    assert max(worst_errors([fitted.fk(q) for q in qs], from_base)) < 1e-9
    truth = [actual(q) for q in qs]
    position, angle = worst_errors(truth, from_base)
    nominal = ParametricModel(rob.chain)
    missed, _ = worst_errors(truth, [nominal.fk(q) for q in qs])
    print(f"{model}: base link to calibkit_tool vs the actual robot {position:.2e} m "
          f"(nominal {missed:.2e} m)")
    assert missed > 1e-3
    if model == "complete":  # the offsets model cannot represent every perturbation
        assert position < 1e-6 and angle < 1e-6
    measurement = pinocchio_poses(text, rob.chain.joint_names, "base_link", MEASUREMENT_FRAME,
                                  qs[:1])[0]
    assert measurement.isIdentity(1e-12)


def test_tracker_data_called_base_known_is_refused(tmp_path, capsys):
    """Tracker-frame data with `--base-known`: the complete model's base parameters absorbed
    the tracker's 1.6 m and 1.2 rad and the fit passed (exit 0; a validation on robot-frame
    poses of 1.7 m). Now exit 2, nothing written."""
    rng = np.random.default_rng(33)
    measured, _, _ = actual_robot_data("ur5", MeasurementKind.POSE, 40, rng)
    data = tmp_path / "measured.csv"
    data.write_text(format_measurements(measured, robot("ur5").chain))
    out = tmp_path / "run"
    assert main(["identify", "--robot", "ur5", "--model", "complete", "--base-known",
                 "--measurements", str(data), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the measurements are not in the robot's base frame" in err
    assert "no --base-known" in err and "`" not in err and not out.exists()
    with pytest.raises(InputError, match="moves joint 1's frame 1[0-9]{3} mm"):
        ck.identify(robot("ur5"), measured, ck.IdentifyOptions(model="complete"),
                    registration=pin.SE3.Identity())
    # a joint 1 zero 70 mrad off (base_rz stands in for it in the complete model) is the
    # robot's own, about joint 1's axis: not another frame
    ur5 = robot("ur5")
    values = ur5.chain.table.nominal().copy()
    values[ur5.chain.table.index("theta1")] += 0.07
    joints = configurations(ur5.chain, 40, rng)
    offset = ck.simulate_measurements(ur5, joints, values)
    for model in ("complete", "offsets"):
        fit = ck.identify(ur5, offset, ck.IdentifyOptions(model=model), base_known=True)
        assert fit.rms(offset)["position_mm"] < 1e-6


def test_candidates_accepts_the_written_urdf_with_self_collision(tmp_path):
    """The stick figure had no collision geometry; the corrected URDF keeps the UR5's."""
    rob = robot("ur5")
    path = tmp_path / "calibrated.urdf"
    written = calibrated_urdf(rob, rob.chain, deviated(rob.chain, np.random.default_rng(5)))
    path.write_text(written.text)
    out = tmp_path / "candidates.csv"
    assert main(["candidates", "--robot", str(path), "--base", written.measurement_frame,
                 "--tip", written.tool_frame, "--self-collision", "--count", "10",
                 "--sensor", "1500,0,500", "--out", str(out)]) == 0
    assert len(out.read_text().splitlines()) == 11


def test_a_measured_point_of_the_end_effector_becomes_the_tool(ur5, tmp_path):
    """Position data in x, y, z columns measure the end-effector frame's point. A UR5 whose
    point is 40 mm out and 2 mm aside of tool0 (true positions by plain Pinocchio): the fit
    identified the offset as marker 1's and kept the tool at tool0, so fk, correct and the
    calibrated tool frame missed the measured point by 40 mm (a UR10's 2 mm by 2 mm). The
    offset is the tool's now: parameters.csv's tool_x..z carry it (identified, with their
    standard errors), the calibrated URDF's tool frame and fk predict the point on new
    joints, also with the tool frame turned; the same data as a numbered marker x1, y1, z1
    keep it a marker."""
    import calibkit as ck

    point = np.array([0.002, -0.001, 0.040])  # in tool0's frame, m
    model = pin.buildModelFromUrdf(str(ur5.urdf_path))
    data = model.createData()
    tool0 = model.getFrameId("tool0")
    rng = np.random.default_rng(3)

    def measured_points(joints):
        points = []
        for q in joints:
            pin.framesForwardKinematics(model, data, q)
            points.append(data.oMf[tool0].act(point))
        return np.array(points)

    joints = rng.uniform(-2.5, 2.5, (40, 6))
    points = measured_points(joints) + rng.normal(0.0, 2e-5, (40, 3))
    for columns, turned in (("x,y,z", 0.0), ("x,y,z", 0.5), ("x1,y1,z1", 0.0)):
        path = tmp_path / f"{columns[:2]}.csv"
        path.write_text("q1,q2,q3,q4,q5,q6," + columns + "\n" + "\n".join(
            ",".join(repr(float(v)) for v in (*q, *(p * 1e3))) for q, p in
            zip(joints, points)) + "\n")
        read = ck.read_measurements(path, ur5, sigma_position_m=2e-5)
        assert read.point_is_frame == (columns == "x,y,z")
        # a tool frame turned about x (set by hand): the offset, in the turned frame, is
        # carried by the translation before the turn
        # (one point leaves the tool's orientation loose: warned of, tests/test_tip_orientation)
        calibration = emitting(ck.identify, ur5, read, ck.IdentifyOptions(
            model="complete", start=(("tool_rx", turned),)), base_known=True)
        out = tmp_path / f"run_{columns[:2]}_{turned}"
        calibration.save(out, report=False)
        rows = {r[0]: r for r in (line.split(",") for line in
                                  (out / "parameters.csv").read_text().splitlines()[1:])}
        new = rng.uniform(-2.5, 2.5, (10, 6))
        predicted = np.array([p.translation for p in ck.forward_kinematics(
            ur5, new, ck.read_parameters(out / "parameters.csv", ur5))])
        miss = np.linalg.norm(predicted - measured_points(new), axis=1).max()
        if columns == "x,y,z":
            np.testing.assert_allclose([float(rows[f"tool_{a}"][3]) for a in "xyz"],
                                       point * 1e3, atol=0.05)
            assert all(rows[f"tool_{a}"][6] == "I" and float(rows[f"tool_{a}"][5]) > 0
                       for a in "xyz")
            assert all(float(rows[f"marker1_{a}"][3]) == 0 for a in "xyz")
            assert miss < 1e-4  # the point, to the noise
            urdf = pin.buildModelFromUrdf(str(out / "calibrated.urdf"))
            urdf_data = urdf.createData()
            pin.framesForwardKinematics(urdf, urdf_data, new[0])
            np.testing.assert_allclose(
                urdf_data.oMf[urdf.getFrameId("calibkit_tool")].translation,
                measured_points(new[:1])[0], atol=1e-4)
        else:  # a marker stays a marker: fk gives the tool frame, 40 mm from it
            assert np.linalg.norm([float(rows[f"marker1_{a}"][3]) for a in "xyz"]) > 39.0
            assert 0.039 < miss < 0.041


def test_a_fixed_part_of_the_measured_point_keeps_its_tool_row_unidentified(ur5):
    """The end-effector's point with marker1_z fixed: tool_x and tool_y carry identified
    offsets (I, with their standard errors), tool_z does not (it was I with 1e-17, a
    certainty no fit has); all three fixed: none is I."""
    import dataclasses

    import calibkit as ck

    rng = np.random.default_rng(1)
    joints = rng.uniform(-np.pi, np.pi, (60, 6))
    true = ur5.chain.table.nominal() + rng.normal(0.0, 5e-4, len(ur5.chain.table))
    data = ck.simulate_measurements(ur5, joints, true, kind=ck.MeasurementKind.POSITION,
                                    markers_m=[[0, 0, 0.01]], sigma_position_m=2e-5, rng=rng)
    data = dataclasses.replace(data, point_is_frame=True)
    for fixed, identified in ((("marker1_z",), ["I", "I", "-"]),
                              (("marker1_x", "marker1_y", "marker1_z"), ["-", "-", "-"])):
        calibration = ck.identify(ur5, data, ck.IdentifyOptions(model="complete",
                                                                fixed=fixed), warn=False)
        rows = [calibration.space.table.index(f"tool_{a}") for a in "xyz"]
        status, std = calibration.status(), calibration.std_error
        assert [status[k] for k in rows] == identified
        for k, flag in zip(rows, identified):
            assert (np.isfinite(std[k]) and std[k] > 1e-7) if flag == "I" else np.isnan(std[k])


def test_base_t_reference_maps_the_models_poses_into_the_robots_base_frame():
    """A calibration that identified its base works in the measurement frame (review r221b:
    the API said "robot frame"): Calibration.base_identified says so, and base_T_reference
    times forward_kinematics' pose is the base link -> calibkit_tool placement of the
    calibrated URDF read by Pinocchio; with a registration the model is the robot's (the
    identity)."""
    import warnings

    from calibkit.registration import TABLE_6_2_GUIDES_MM

    robot = ck.load_robot("irb6600")
    data = ck.read_measurements("examples/irb6600/measurements.csv", robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        found = ck.identify(robot, data)
        registered = ck.identify(robot, data, registration=ck.register(
            ck.read_points("examples/irb6600/guides.csv"),
            {name: np.array(p) / 1000.0 for name, p in TABLE_6_2_GUIDES_MM.items()}))
    assert found.base_identified and not registered.base_identified
    assert np.array_equal(registered.base_T_reference.homogeneous, np.eye(4))
    reference = found.base_T_reference
    assert np.linalg.norm(reference.translation) > 1.0  # the tracker stands metres away
    written = found.to_urdf()
    qs = data.joints[:20]
    poses = ck.forward_kinematics(robot, qs, found.values, check_joint_limits=False)
    by_pinocchio = pinocchio_poses(written.text, robot.chain.joint_names, written.base_link,
                                   written.tool_frame, qs)
    position, angle = worst_errors([reference * pose for pose in poses], by_pinocchio)
    assert position < 1e-9 and angle < 1e-9
    measurement = pinocchio_poses(written.text, robot.chain.joint_names, written.base_link,
                                  written.measurement_frame, qs[:1])[0]
    assert max(worst_errors([reference], [measurement])) < 1e-12


def test_read_calibration_gives_back_what_the_saved_calibration_used(tmp_path):
    """ck.read_calibration of a saved calibration (review r221b: no loader, five readers):
    its values predict the saved calibration's poses (to the files' rounding), its
    base_T_reference is the calibration's, its covariance predicts the same standard
    errors, its joint range and markers are the recorded ones; without parameters.json it
    cannot say the frame (None); a compliance calibration asks for the payload."""
    import shutil
    import warnings

    robot = ck.load_robot("irb6600")
    data = ck.read_measurements("examples/irb6600/measurements.csv", robot)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        calibration = ck.identify(robot, data)
    calibration.save(tmp_path / "run")
    saved = ck.read_calibration(tmp_path / "run" / "parameters.csv", robot)
    assert saved.base_identified and saved.compliance is None and saved.marker_offsets_m == {}
    assert not saved.values.flags.writeable
    qs = data.joints[:10]
    position, angle = worst_errors(
        ck.forward_kinematics(robot, qs, calibration.values),
        ck.forward_kinematics(robot, qs, saved.values))
    assert position < 1e-9 and angle < 1e-9
    assert max(worst_errors([calibration.base_T_reference], [saved.base_T_reference])) < 1e-9
    np.testing.assert_allclose(
        ck.predicted_position_std(robot, qs, saved.values, saved.covariance),
        calibration.predicted_position_std(qs), rtol=1e-6)
    np.testing.assert_allclose(saved.joint_range.lower, calibration.joint_range.lower)
    alone = tmp_path / "alone"
    alone.mkdir()
    shutil.copy(tmp_path / "run" / "parameters.csv", alone / "parameters.csv")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        bare = ck.read_calibration(alone / "parameters.csv", robot)
    assert bare.base_identified is None and bare.base_T_reference is None
    assert bare.covariance is None and bare.joint_range is None
    with pytest.raises(ck.InputError, match="`payload_mass_kg` goes with a calibration that "
                                            "has joint compliances"):
        ck.read_calibration(tmp_path / "run" / "parameters.csv", robot, payload_mass_kg=5.0)
