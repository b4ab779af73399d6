"""Bad URDF chains are refused with a one-line InputError naming the file."""

from __future__ import annotations

import re

import numpy as np
import pytest

from calibkit.errors import InputError
from calibkit.model.urdf_chain import UrdfChain
from calibkit.robots import example_robot_data
from calibkit.robots.registry import load_robot

PANDA, PANDA_BASE, PANDA_TIP = example_robot_data.urdf("panda")


def test_unknown_frame_lists_the_valid_ones_or_the_closest():
    irb6600 = load_robot("irb6600").urdf_path  # few frames: all of them
    with pytest.raises(InputError, match="unknown frame 'nope'; the URDF has .*base_link"):
        UrdfChain(irb6600, "base_link", "nope")
    # the Panda has more than LISTED_FRAMES frames: the closest names
    with pytest.raises(InputError, match=r"unknown frame 'panda_link9' among the URDF's \d+ "
                                         r"frames \(closest: panda_link\d") as info:
        UrdfChain(PANDA, PANDA_BASE, "panda_link9")
    assert "\n" not in str(info.value) and str(PANDA) in str(info.value)


def test_a_urdf_without_base_or_tip_names_its_root_and_chain_ends(tmp_path):
    """The Panda's root is panda_link0 and its chains end at the TCP and the two fingers;
    a URDF with more ends than SHOWN_LEAVES shows the first of them and the count."""
    from calibkit.robots.registry import SHOWN_LEAVES
    from tests.helpers import six_axis_urdf

    with pytest.raises(InputError, match=r"needs its `base` link and `tip` frame \(the "
                       r"URDF's root link is 'panda_link0'; its chains end at 'panda_hand_tcp'"
                       r", 'panda_leftfinger', 'panda_rightfinger';"):
        load_robot(str(PANDA), base=PANDA_BASE)
    extra = "".join(f'<link name="s{k}"/><joint name="js{k}" type="fixed"><parent '
                    f'link="base_link"/><child link="s{k}"/></joint>' for k in range(10))
    arm = tmp_path / "arm.urdf"
    arm.write_text(six_axis_urdf(extra=extra))
    with pytest.raises(InputError, match=r"root link is 'base_link'; its chains end at 's0', "
                       r".*'s7', \.\.\. \(11 in all\)") as info:
        load_robot(str(arm))
    assert len(re.findall(r"'s\d'", str(info.value))) == SHOWN_LEAVES


def test_not_serial_between_links():
    # the two fingers hang on different branches below the hand
    with pytest.raises(InputError, match="no serial chain"):
        UrdfChain(PANDA, "panda_leftfinger", "panda_rightfinger")


def test_tip_above_base():
    with pytest.raises(InputError, match="no serial chain"):
        UrdfChain(PANDA, "panda_hand", PANDA_BASE)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        UrdfChain(tmp_path / "missing.urdf", "a", "b")


def test_not_a_urdf(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(InputError, match="broken.urdf"):
        UrdfChain(path, "a", "b")


SO100 = example_robot_data.robots_directory() / "so_arm_description" / "urdf" / "so100.urdf"


def test_a_joint_named_like_a_link_off_the_chain_is_read():
    """The SO-100's jaw joint is called 'gripper' like the link the chain ends in: Pinocchio
    cannot reduce that model as it is; off the chain the joint is renamed for Pinocchio and
    locked, and the chain's FK is the URDF's (yourdfpy's, an independent parser)."""
    original = SO100.read_bytes()
    chain = UrdfChain(SO100, "base", "gripper")
    assert chain.joint_names == ("shoulder_pan", "shoulder_lift", "elbow_flex", "wrist_flex",
                                 "wrist_roll")
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    urdf = yourdfpy.URDF.load(str(SO100), build_scene_graph=True, load_meshes=False)
    rng = np.random.default_rng(5)
    for q in rng.uniform(chain.lower, chain.upper, (20, 5)):
        urdf.update_cfg(dict(zip(chain.joint_names, q)))
        np.testing.assert_allclose(chain.fk(q).homogeneous,
                                   urdf.get_transform("gripper", "base"), atol=1e-12)
    assert SO100.read_bytes() == original


def test_a_chain_joint_named_like_a_link_keeps_its_name():
    """The SO-100 to its jaw moves the joint 'gripper' of the link 'gripper' (refused before:
    Pinocchio reads it renamed): the chain calls it by its URDF name, and its FK is the
    URDF's (yourdfpy's)."""
    chain = UrdfChain(SO100, "base", "jaw")
    assert chain.joint_names[-1] == "gripper" and chain.n_joints == 6
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    urdf = yourdfpy.URDF.load(str(SO100), build_scene_graph=True, load_meshes=False)
    for q in np.random.default_rng(8).uniform(chain.lower, chain.upper, (20, 6)):
        urdf.update_cfg(dict(zip(chain.joint_names, q)))
        np.testing.assert_allclose(chain.fk(q).homogeneous, urdf.get_transform("jaw", "base"),
                                   atol=1e-12)


def test_a_fixed_joint_named_like_the_tip_link_is_read():
    """The Z1's tip link 'gripperStator' hangs on a fixed joint of the same name: two frames
    of one name in Pinocchio, where calibkit takes the link's (model/frames.py); the chain's
    FK is the URDF's (yourdfpy's)."""
    z1 = example_robot_data.robots_directory() / "z1_description" / "urdf" / "z1.urdf"
    chain = UrdfChain(z1, "link00", "gripperStator")
    assert chain.n_joints == 6
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    urdf = yourdfpy.URDF.load(str(z1), build_scene_graph=True, load_meshes=False)
    for q in np.random.default_rng(6).uniform(chain.lower, chain.upper, (20, 6)):
        urdf.update_cfg(dict(zip(chain.joint_names, q)))
        np.testing.assert_allclose(chain.fk(q).homogeneous,
                                   urdf.get_transform("gripperStator", "link00"), atol=1e-12)


def named_like_links_urdf() -> str:
    """A 3R arm whose fixed joints 'l1' and 'base' and moving joint 'l3' have the names of
    links: l1 -(fixed l1)- l1b -(l3)- l2 -(j3)- l3 -(fixed base)- tool, base -(j1)- l1."""
    def link(name):
        return f'<link name="{name}"/>'

    def joint(name, kind, parent, child, xyz, axis="0 0 1"):
        moving = kind != "fixed"
        return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child '
                f'link="{child}"/><origin xyz="{xyz}" rpy="0.1 0.2 0.3"/>'
                + (f'<axis xyz="{axis}"/><limit lower="-2" upper="2" effort="1" '
                   'velocity="1"/>' if moving else "") + "</joint>")

    return ('<robot name="names">' + "".join(link(n) for n in
                                              ("base", "l1", "l1b", "l2", "l3", "tool"))
            + joint("j1", "revolute", "base", "l1", "0 0 0.3")
            + joint("l1", "fixed", "l1", "l1b", "0 0 0.05")
            + joint("l3", "revolute", "l1b", "l2", "0.05 0 0.1", "0 1 0")
            + joint("j3", "revolute", "l2", "l3", "0 0 0.4", "0 1 0")
            + joint("base", "fixed", "l3", "tool", "0.1 0 0") + "</robot>")


def test_fixed_and_moving_joints_named_like_links_in_a_reduced_chain(tmp_path):
    """From l1 (joint j1 locked: Pinocchio reduces the model) through the fixed joint 'l1' and
    the moving joint 'l3' to the tip behind the fixed joint 'base' (a traceback before, for
    the fixed joints: "Several frames match the filter"): the chain's joints carry the URDF's
    names and its FK is the URDF's (yourdfpy's); the frames are the links'."""
    path = tmp_path / "names.urdf"
    path.write_text(named_like_links_urdf())
    chain = UrdfChain(path, "l1", "tool")
    assert chain.joint_names == ("l3", "j3") and chain.other_joint_names == ("j1",)
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    urdf = yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False)
    for q in np.random.default_rng(9).uniform(chain.lower, chain.upper, (10, 2)):
        urdf.update_cfg({"j1": 0.0, **dict(zip(chain.joint_names, q))})
        np.testing.assert_allclose(chain.fk(q).homogeneous, urdf.get_transform("tool", "l1"),
                                   atol=1e-12)
    whole = UrdfChain(path, "base", "l3")  # the links 'base' and 'l3', not the joints
    assert whole.joint_names == ("j1", "l3", "j3")
    q = np.array([0.3, -0.4, 0.5])
    urdf.update_cfg(dict(zip(whole.joint_names, q)))
    np.testing.assert_allclose(whole.fk(q).homogeneous, urdf.get_transform("l3", "base"),
                               atol=1e-12)


def test_unknown_frames_are_named_by_the_urdf_names_only(tmp_path):
    """The frame list of an unknown frame has the URDF's names (a joint named like a link
    once), and the name Pinocchio reads a renamed joint by is no frame of the URDF."""
    path = tmp_path / "names.urdf"
    path.write_text(named_like_links_urdf())
    with pytest.raises(InputError) as info:
        UrdfChain(path, "base", "toool")
    assert str(info.value).endswith("unknown frame 'toool'; the URDF has base, j1, j3, l1, "
                                    "l1b, l2, l3, tool"), str(info.value)
    with pytest.raises(InputError, match="unknown frame 'l3__calibkit_joint'"):
        UrdfChain(path, "base", "l3__calibkit_joint")


def test_a_urdf_that_defines_xml_entities_is_refused(tmp_path):
    """A DTD entity (<!ENTITY tool "<link name='tool0'/>">, used as &tool;): urdfdom does not
    expand it, lxml did on one path, and calibrated.urdf kept the reference without its
    definition (not XML, exit 0). Refused when loaded, naming the file and what to do."""
    from tests.helpers import six_axis_urdf

    text = six_axis_urdf().replace('<link name="tool"/>', "&tool;")
    path = tmp_path / "entity.urdf"
    path.write_text('<?xml version="1.0"?>\n<!DOCTYPE robot [\n  <!ENTITY tool '
                    '"<link name=\'tool\'/>">\n]>\n' + text)
    with pytest.raises(InputError, match=r"entity\.urdf: the URDF defines XML entities .*"
                                         r"xmllint --noent"):
        load_robot(str(path), "base_link", "tool")
    plain = tmp_path / "plain.urdf"
    plain.write_text(six_axis_urdf())
    assert load_robot(str(plain), "base_link", "tool").chain.n_joints == 6


def test_off_chain_joints_are_side_branches_unless_above_the_base_or_past_the_tip(tmp_path):
    """Of the joints off a chain l1 -> l3, those on side branches (a head on the base link,
    a camera on a middle link, a wheel below the root) move neither the chain nor past its
    tip; j1 (above the base) moves the chain, j4 (past the tip) what lies beyond it."""
    def joint(name, parent, child):
        return (f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child '
                f'link="{child}"/><origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit '
                'lower="-2" upper="2" effort="1" velocity="1"/></joint>')

    links = ("root", "l1", "l2", "l3", "l4", "head", "camera", "wheel")
    path = tmp_path / "tree.urdf"
    path.write_text('<robot name="tree">' + "".join(f'<link name="{n}"/>' for n in links)
                    + joint("j1", "root", "l1") + joint("j2", "l1", "l2")
                    + joint("j3", "l2", "l3") + joint("j4", "l3", "l4")
                    + joint("h1", "l1", "head") + joint("cam", "l2", "camera")
                    + joint("w", "root", "wheel") + "</robot>")
    chain = UrdfChain(path, "l1", "l3")
    assert chain.joint_names == ("j2", "j3")
    assert set(chain.other_joint_names) == {"j1", "j4", "h1", "cam", "w"}
    assert set(chain.side_joint_names) == {"h1", "cam", "w"}
