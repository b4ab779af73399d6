"""URDF -> MDH/Hayati -> URDF: the forward kinematics survive the round trip."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from calibkit.model.adapter import mdh_from_urdf
from calibkit.model.chain import JointType
from calibkit.model.urdf_chain import UrdfChain
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots import example_robot_data, irb6600
from tests.helpers import shared_data_missing

TIAGO = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap" / \
    "tiago_48_schunk.urdf"


def chains():
    yield "irb6600", irb6600.URDF_PATH, "base_link", "L"
    for name in ("ur5", "ur10", "panda"):
        yield (name, *example_robot_data.urdf(name))
    if not shared_data_missing(TIAGO):
        yield "tiago", TIAGO, "base_link", "wrist_ft_tool_link"


def random_configurations(chain: UrdfChain, count: int, seed: int) -> np.ndarray:
    lower, upper = chain.joints.sampling_bounds()
    return np.random.default_rng(seed).uniform(lower, upper, (count, chain.n_joints))


def max_pose_difference(a: pin.SE3, b: pin.SE3) -> tuple[float, float]:
    error = pin.log6(a.actInv(b)).vector
    return float(np.abs(a.translation - b.translation).max()), float(np.abs(error[3:]).max())


@pytest.mark.parametrize("name, path, base, tip", list(chains()), ids=lambda v: str(v)[:12])
def test_round_trip_reproduces_fk(name, path, base, tip, tmp_path):
    original = UrdfChain(path, base, tip)
    robot = mdh_from_urdf(original)
    written = tmp_path / f"{name}_mdh.urdf"
    written.write_text(chain_to_urdf(robot.to_chain()))
    back = UrdfChain(written, robot.base_name, robot.tip_name)
    assert back.joint_names == original.joint_names
    worst_m = worst_rad = 0.0
    for q in random_configurations(original, 200, seed=3):
        dm, drad = max_pose_difference(original.fk(q), back.fk(q))
        worst_m, worst_rad = max(worst_m, dm), max(worst_rad, drad)
    assert worst_m < 1e-9 and worst_rad < 1e-9
    # parallel consecutive axes carry a beta, and no offset is far outside the arm
    for link in robot.links:
        assert abs(link.d) < 2.0 and abs(link.a) < 2.0


def test_irb6600_urdf_gives_back_table_3_2():
    robot = mdh_from_urdf(UrdfChain(irb6600.URDF_PATH, "base_link", "L"))
    nominal = irb6600.nominal()
    for got, expected in zip(robot.links, nominal.links):
        for attribute in ("alpha", "a", "theta", "d"):
            assert getattr(got, attribute) == pytest.approx(getattr(expected, attribute),
                                                            abs=1e-12)
        assert (got.beta is None) == (expected.beta is None)
    assert robot.tool.d == pytest.approx(0.10565, abs=1e-12)
    assert robot.tool.theta == pytest.approx(-np.pi / 2, abs=1e-12)


def test_ur5_parallel_axes_get_beta():
    robot = mdh_from_urdf(UrdfChain(*example_robot_data.urdf("ur5")))
    assert [link.beta is not None for link in robot.links] == [False, False, True, True, False,
                                                               False]


def test_nearly_parallel_axes_get_beta_not_huge_d(tmp_path):
    """Tilt joint 3 of the IRB 6600 by 2 mrad about y2 and 1 mrad about x2: the adapter must
    find beta3 = 2 mrad back, where plain DH would put the common normal ~500 m away."""
    chain = irb6600.nominal().to_chain()
    values = chain.table.nominal().copy()
    values[chain.table.index("beta3")] = 2e-3
    values[chain.table.index("alpha3")] = 1e-3
    path = tmp_path / "tilted.urdf"
    path.write_text(chain_to_urdf(chain, values))
    urdf = UrdfChain(path, "base_link", "L")
    robot = mdh_from_urdf(urdf)
    link3 = robot.links[2]
    assert link3.beta == pytest.approx(2e-3, abs=1e-12)
    assert link3.alpha == pytest.approx(1e-3, abs=1e-12)
    assert link3.a == pytest.approx(1.075, abs=1e-9)
    assert abs(link3.d) < 1e-9
    model_back = robot.to_chain()
    from calibkit.model.parametric import ParametricModel

    mdh = ParametricModel(model_back)
    for q in random_configurations(urdf, 50, seed=5):
        dm, drad = max_pose_difference(mdh.fk(q), urdf.fk(q))
        assert dm < 1e-9 and drad < 1e-9


@pytest.mark.parametrize("pitch", ["1.5707963", "1.570796", "1.57079632679"])
def test_axes_that_nearly_meet_get_an_exact_common_normal(pitch, tmp_path):
    """A fixed joint's rpy rounded to 1.5707963 leaves two perpendicular axes 1.5e-9 m apart:
    the common normal's direction, taken from that nanometre gap, was off by 1e-8 rad, the
    model missed the URDF by 1.85e-8 and the arm was refused (exit 3, "nearly parallel
    axes"). Its direction is z x w: the model is the URDF to 1e-12."""
    path = tmp_path / "near.urdf"
    limit = '<limit lower="-3" upper="3" effort="1" velocity="1"/>'
    path.write_text(
        '<robot name="near"><link name="base"/><link name="l1"/><link name="l2"/>'
        '<link name="flange"/><link name="hand"/><link name="finger"/>'
        '<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>'
        f'<origin xyz="0 0 0.4"/><axis xyz="0 1 0"/>{limit}</joint>'
        '<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>'
        f'<origin xyz="0.3 0 0.2"/><axis xyz="1 0 0"/>{limit}</joint>'
        '<joint name="fj" type="fixed"><parent link="l2"/><child link="flange"/>'
        f'<origin xyz="0.05 0 0" rpy="0 {pitch} 0"/></joint>'
        '<joint name="hj" type="fixed"><parent link="flange"/><child link="hand"/>'
        '<origin xyz="0 0 0.02" rpy="0 0 -0.785"/></joint>'
        '<joint name="j3" type="revolute"><parent link="hand"/><child link="finger"/>'
        f'<origin xyz="0 0 0.06"/><axis xyz="0 1 0"/>{limit}</joint></robot>')
    urdf = UrdfChain(path, "base", "finger")
    from calibkit.model.parametric import ParametricModel

    mdh = ParametricModel(mdh_from_urdf(urdf).to_chain())
    for q in random_configurations(urdf, 50, seed=6):
        dm, drad = max_pose_difference(mdh.fk(q), urdf.fk(q))
        assert dm < 1e-12 and drad < 1e-12


def test_prismatic_joint_is_kept(tmp_path):
    if shared_data_missing(TIAGO):
        pytest.skip("shared TIAGo data not present")
    robot = mdh_from_urdf(UrdfChain(TIAGO, "base_link", "wrist_ft_tool_link"))
    assert robot.joints.types[0] is JointType.PRISMATIC
    assert robot.joints.names[0] == "torso_lift_joint" and len(robot.joints) == 8
