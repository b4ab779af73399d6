"""Gravity torques on a robot's chain (calibkit.dynamics.gravity) against an independent
computation: minus the central-difference gradient of the potential energy, summed from the
link masses and centres of mass that yourdfpy reads from the URDF and places by its own
forward kinematics, plus the payload's, at several robots, payloads and gravity directions."""

from __future__ import annotations

import pickle

import numpy as np
import pinocchio as pin
import pytest

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import STANDARD_GRAVITY_M_S2, ComplianceSetup
from calibkit.errors import CalibkitWarning, InputError
from calibkit.model.parametric import ParametricModel
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots import example_robot_data, irb120
from calibkit.robots import irb6600 as irb6600_spec
from calibkit.robots.registry import Robot, load_robot
from tests.gravity_robots import irb120_robot, tiago

WALL = (1.0, 0.0, 0.0)  # a wall mount: gravity along the base's +x
TILTED = (0.3, -0.5, -0.8)  # not normalised on purpose


class PotentialEnergy:
    """V(q) = -sum m g . p of the URDF's links and the payload, in the chain's base frame,
    from yourdfpy (other actuated joints at 0)."""

    def __init__(self, robot, setup: ComplianceSetup) -> None:
        import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

        self.urdf = yourdfpy.URDF.load(str(robot.urdf_path), build_scene_graph=True,
                                       load_meshes=False, build_collision_scene_graph=False)
        self.base, self.tip = robot.chain.base_name, robot.chain.tip_name
        self.joint_names = robot.chain.joint_names
        direction = np.asarray(setup.gravity_direction_base, dtype=float)
        self.gravity = STANDARD_GRAVITY_M_S2 * direction / np.linalg.norm(direction)
        self.payload_mass = setup.payload_mass_kg
        self.payload_com = np.append(setup.payload_com_tip_m, 1.0)
        self.links = [(link.name, link.inertial.mass,
                       np.eye(4) if link.inertial.origin is None else link.inertial.origin)
                      for link in self.urdf.robot.links
                      if link.inertial is not None and link.inertial.mass > 0]

    def __call__(self, q: np.ndarray) -> float:
        cfg = {name: 0.0 for name in self.urdf.actuated_joint_names}
        cfg.update(dict(zip(self.joint_names, q)))
        self.urdf.update_cfg(cfg)
        energy = 0.0
        for name, mass, origin in self.links:
            com = (self.urdf.get_transform(name, self.base) @ origin)[:3, 3]
            energy -= mass * self.gravity @ com
        tip = self.urdf.get_transform(self.tip, self.base) @ self.payload_com
        return energy - self.payload_mass * self.gravity @ tip[:3]

    def torques(self, q: np.ndarray, step: float = 1e-6) -> np.ndarray:
        """-dV/dq by central differences."""
        return np.array([-(self(q + step * e) - self(q - step * e)) / (2 * step)
                         for e in np.eye(len(q))])


ROBOTS = {
    "irb6600": lambda: load_robot("irb6600"),
    "ur5": lambda: load_robot("ur5"),
    "panda": lambda: load_robot("panda"),
    "tiago": tiago,
    "irb120": irb120_robot,
    # every joint named like a link (Pinocchio reads them renamed), the other legs locked
    "anymal-leg": lambda: load_robot(str(
        example_robot_data.robots_directory() / "anymal_c_simple_description" / "urdf"
        / "anymal.urdf"), "base", "LF_FOOT"),
}
CASES = [
    ("irb6600", ComplianceSetup(175.0, (0.05, -0.1, 0.2))),
    ("irb6600", ComplianceSetup(175.0, (0.05, -0.1, 0.2), gravity_direction_base=(0, 0, 1))),
    ("irb6600", ComplianceSetup(175.0, (0.0, 0.0, 0.2), gravity_direction_base=WALL)),
    ("ur5", ComplianceSetup(3.0, (0.01, 0.02, 0.08))),
    ("ur5", ComplianceSetup(3.0, (0.01, 0.02, 0.08), gravity_direction_base=TILTED)),
    ("panda", ComplianceSetup(1.0, (0.0, 0.0, 0.05))),
    ("tiago", ComplianceSetup(0.8, (0.02, 0.0, 0.1))),
    ("tiago", ComplianceSetup(0.0, gravity_direction_base=WALL)),
    ("irb120", ComplianceSetup(0.5, (0.0, 0.01, 0.05))),
    ("irb120", ComplianceSetup(0.5, (0.0, 0.01, 0.05), gravity_direction_base=(0, 0, 1))),
    ("anymal-leg", ComplianceSetup(2.0, (0.0, 0.0, 0.02), gravity_direction_base=TILTED)),
]


def random_joints(robot, count, seed):
    chain = robot.chain
    return np.random.default_rng(seed).uniform(chain.lower, chain.upper, (count, chain.n_joints))


@pytest.mark.parametrize("name, setup", CASES)
def test_torques_are_minus_the_potential_gradient(name, setup):
    robot = ROBOTS[name]()
    gravity = GravityTorques(robot, setup)
    energy = PotentialEnergy(robot, setup)
    q = random_joints(robot, 4, seed=7)
    torques = gravity.torques(q)
    expected = np.array([energy.torques(qi) for qi in q])
    scale = np.abs(expected).max()
    assert scale > 1.0  # Nm: the comparison is not between zeros
    np.testing.assert_allclose(torques, expected, atol=1e-6 * scale, rtol=0)
    np.testing.assert_allclose(gravity.torques(q[0]), torques[0], rtol=0, atol=0)
    # a pickled copy (what --jobs workers receive), made after use, computes the same
    gravity.clear_cache()
    copy = pickle.loads(pickle.dumps(gravity))
    np.testing.assert_array_equal(copy.torques(q), torques)
    np.testing.assert_array_equal(copy.link_torques(q), gravity.link_torques(q))


def mounted_irb120(tmp_path, xyz: str, rpy: str) -> Robot:
    """The IRB 120 under a world link, its base placed at ``xyz`` turned by ``rpy`` (URDF
    origin texts): a mount the URDF states."""
    text = irb120.URDF_PATH.read_text().replace(
        '<robot name="abb_irb120_3_58">',
        '<robot name="abb_irb120_3_58">\n  <link name="world"/>\n  <joint name="mount" '
        'type="fixed"><parent link="world"/><child link="base_link"/>'
        f'<origin xyz="{xyz}" rpy="{rpy}"/></joint>')
    path = tmp_path / "mounted.urdf"
    path.write_text(text)
    return load_robot(str(path), "base_link", "tool0")


def test_base_frame_that_is_not_the_urdf_root(tmp_path):
    """The IRB 120 under a rotated, raised world link: gravity given in the chain's base frame
    gives the same torques as the original URDF (TIAGo's base is below its root too)."""
    mounted = mounted_irb120(tmp_path, "0.4 -0.2 1.5", "2.5 -0.7 1.1")
    setup = ComplianceSetup(0.5, (0.0, 0.01, 0.05), gravity_direction_base=TILTED)
    q = random_joints(mounted, 5, seed=3)
    with pytest.warns(CalibkitWarning, match="turns the chain's base"):  # the next test's
        mounted_torques = GravityTorques(mounted, setup)
    np.testing.assert_allclose(mounted_torques.torques(q),
                               GravityTorques(irb120_robot(), setup).torques(q),
                               rtol=0, atol=1e-12)
    np.testing.assert_allclose(mounted_torques.torques(q),
                               np.array([PotentialEnergy(mounted, setup).torques(qi)
                                         for qi in q]), rtol=0, atol=1e-6)


def test_a_mount_the_urdf_states_is_named_when_the_gravity_is_not_its_own(tmp_path):
    """A URDF that turns the chain's base from its root (a wall mount: 90 deg about y) under
    the default floor gravity (base -z) was fitted silently with wrong compliances (c2 = -13
    for 45 urad/Nm, 0.8 mm at use). Such a gravity is named, with the root's -z in the base
    frame (computed here from the mount's rotation); the root's own gravity is not, nor a
    base level with the root (turned about z only)."""
    import warnings

    for rpy, warned in (("0 1.5707963267948966 0", True), ("0 0 0.7", False)):
        robot = mounted_irb120(tmp_path, "0 0 1", rpy)
        world_R_base = pin.rpy.rpyToMatrix(*(float(v) for v in rpy.split()))
        down = world_R_base.T @ np.array([0.0, 0.0, -1.0])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", CalibkitWarning)
            GravityTorques(robot, ComplianceSetup(3.0, (0.0, 0.0, 0.05)))
            GravityTorques(robot, ComplianceSetup(3.0, (0.0, 0.0, 0.05),
                                                  gravity_direction_base=tuple(down)))
        texts = [str(w.message) for w in caught]
        assert len(texts) == (1 if warned else 0), texts
        if warned:
            assert "turns the chain's base base_link 90 deg from its root frame" in texts[0]
            assert "is 90 deg from the root's -z (1, 0, 0 in the base frame)" in texts[0]


@pytest.mark.parametrize("name", ["irb6600", "ur5", "panda", "irb120"])
def test_floor_mounted_first_joint_carries_no_torque(name):
    robot = ROBOTS[name]()
    gravity = GravityTorques(robot, ComplianceSetup(2.0, (0.03, -0.02, 0.1)))
    torques = gravity.torques(random_joints(robot, 50, seed=11))
    assert np.abs(torques[:, 1:]).max() > 1.0
    assert np.abs(torques[:, 0]).max() < 1e-9 * np.abs(torques).max()


@pytest.mark.parametrize("name, setup", CASES[::2] + CASES[1:2] + CASES[4:5])
def test_derivatives_match_central_differences(name, setup):
    robot = ROBOTS[name]()
    gravity = GravityTorques(robot, setup)
    q = random_joints(robot, 3, seed=5)
    derivative = gravity.torque_derivatives(q)
    assert derivative.shape == (3, robot.chain.n_joints, robot.chain.n_joints)
    step = 1e-6
    for qi, d in zip(q, derivative):
        columns = [(gravity.torques(qi + step * e) - gravity.torques(qi - step * e)) / (2 * step)
                   for e in np.eye(len(qi))]
        expected = np.array(columns).T
        np.testing.assert_allclose(d, expected, rtol=0, atol=1e-6 * np.abs(expected).max())
    np.testing.assert_allclose(gravity.torque_derivatives(q[0]), derivative[0], atol=0)


def test_home_pose_torques_match_the_closed_form():
    """At the home pose the lower arm is vertical and every centre of mass, the tip and the
    payload lie in the x-z plane: joints 2 and 3 (both at x = 0.32 m) carry g sum m (x - 0.32)
    of what lies beyond them, joint 5 (at the wrist centre x = 1.462 m) that of link 6 and the
    payload."""
    payload_kg, payload_reach_m = 175.0, 0.2  # on the tip frame's z, which points along +x
    gravity = GravityTorques(load_robot("irb6600"),
                             ComplianceSetup(payload_kg, (0.0, 0.0, payload_reach_m)))
    torques = gravity.torques(np.zeros(6))
    x_tip = 1.76765 + payload_reach_m
    masses, coms = irb6600_spec.LINK_MASSES_KG, np.array(irb6600_spec.LINK_COMS_HOME_M)
    upper_arm = sum(masses[k] * (coms[k, 0] - 0.32) for k in (3, 4, 5, 6))
    tau_2 = STANDARD_GRAVITY_M_S2 * (upper_arm + payload_kg * (x_tip - 0.32))
    wrist = masses[5] * (coms[5, 0] - 1.462) + masses[6] * (coms[6, 0] - 1.462)
    tau_5 = STANDARD_GRAVITY_M_S2 * (wrist + payload_kg * (x_tip - 1.462))
    np.testing.assert_allclose(torques, [0, tau_2, tau_2, 0, tau_5, 0], rtol=1e-12,
                               atol=1e-9)


def test_urdf_without_inertials_gives_payload_only_torques(tmp_path, irb6600):
    """No link inertials: the torques are the payload's J^T m g alone (here minus the
    gradient of its potential, placed by calibkit's own MDH forward kinematics)."""
    path = tmp_path / "bare.urdf"
    path.write_text(chain_to_urdf(irb6600.chain))
    bare = load_robot(str(path), "base_link", "L")
    setup = ComplianceSetup(120.0, (0.02, 0.0, 0.15))
    gravity = GravityTorques(bare, setup)
    assert not gravity.has_link_inertials and gravity.link_mass_kg == 0.0
    assert GravityTorques(irb6600, setup).has_link_inertials
    fk = ParametricModel(irb6600.chain)
    g = setup.gravity_base_m_s2

    def energy(q):
        return -setup.payload_mass_kg * g @ fk.fk(q).act(np.asarray(setup.payload_com_tip_m))

    q = random_joints(irb6600, 4, seed=2)
    expected = np.array([[-(energy(qi + 1e-6 * e) - energy(qi - 1e-6 * e)) / 2e-6
                          for e in np.eye(6)] for qi in q])
    torques = gravity.torques(q)
    np.testing.assert_allclose(torques, expected, rtol=0, atol=1e-6 * np.abs(expected).max())
    np.testing.assert_allclose(gravity.payload_torques(q), torques, rtol=0, atol=1e-9)
    assert np.abs(gravity.link_torques(q)).max() == 0.0
    assert np.abs(GravityTorques(bare).torques(q)).max() == 0.0
    share = gravity.payload_torque_share(q)
    assert np.isnan(share[0]) and np.all(share[1:] == 1.0)


def test_payload_share_of_the_wrist_torques(irb6600):
    """With 175 kg the wrist joints 4 and 5 carry mostly payload torque, joints 2 and 3 a mix;
    joint 1 (floor mount) and joint 6 (masses on its axis) carry none."""
    share = GravityTorques(irb6600, ComplianceSetup(175.0, (0.0, 0.0, 0.2))).payload_torque_share(
        random_joints(irb6600, 100, seed=8))
    assert np.isnan(share[0]) and np.isnan(share[5])
    assert 0.2 < share[1] < share[2] < 0.9 < share[3]


def test_payload_part_scales_with_its_mass(irb6600):
    q = random_joints(irb6600, 6, seed=4)
    light = GravityTorques(irb6600, ComplianceSetup(50.0, (0.0, 0.1, 0.2)))
    heavy = GravityTorques(irb6600, ComplianceSetup(150.0, (0.0, 0.1, 0.2)))
    np.testing.assert_allclose(heavy.payload_torques(q), 3 * light.payload_torques(q),
                               rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(heavy.link_torques(q), light.link_torques(q), rtol=0, atol=0)


def test_model_held_elsewhere_is_not_changed(irb6600):
    fk = ParametricModel(irb6600.chain)
    masses = [inertia.mass for inertia in fk.model.inertias]
    gravity_before = fk.model.gravity.linear.copy()
    GravityTorques(irb6600, ComplianceSetup(175.0, (0.0, 0.0, 0.2), gravity_direction_base=WALL))
    assert [inertia.mass for inertia in fk.model.inertias] == masses
    np.testing.assert_array_equal(fk.model.gravity.linear, gravity_before)


def test_bad_joint_shapes_and_missing_urdf(irb6600):
    gravity = GravityTorques(irb6600)
    with pytest.raises(InputError, match=r"\(6,\) or \(n, 6\)"):
        gravity.torques(np.zeros(5))
    with pytest.raises(InputError, match="no URDF"):
        GravityTorques(Robot("bare", irb6600.mdh, irb6600.chain, None, None))
    with pytest.raises(InputError, match="irb120.urdf: no joint q1 of the chain"):
        GravityTorques(Robot("mixed", irb6600.mdh, irb6600.chain, irb120.URDF_PATH, None))


# (what replaces link_2's inertial line of the IRB 120's URDF, what the error says)
BAD_INERTIALS = {
    "mass text": (('<mass value="3.909"/>', '<mass value="heavy"/>'), "got 'heavy'"),
    "mass nan": (('<mass value="3.909"/>', '<mass value="nan"/>'), "got 'nan'"),
    "mass missing": (('<mass value="3.909"/>', '<mass/>'), "got no <mass value>"),
    "mass negative": (('<mass value="3.909"/>', '<mass value="-3.909"/>'), "got '-3.909'"),
    # urdfdom refuses a trailing space in a number ("is not a float") and drops the inertial
    "mass trailing space": (('<mass value="3.909"/>', '<mass value="3.909 "/>'),
                            "got '3.909 '"),
    "mass huge": (('<mass value="3.909"/>', '<mass value="1e30"/>'), "got '1e30'"),
}


@pytest.mark.parametrize("case", sorted(BAD_INERTIALS))
def test_a_link_inertial_urdfdom_would_drop_is_refused(case, tmp_path):
    """urdfdom drops an inertial it cannot read, and the link weighed nothing (IRB 120's c2
    came out 20 standard errors off, exit 0); a negative or huge mass gave torques of 1e30
    Nm. Now an error naming the link; the file as it comes passes the check."""
    (old, new), message = BAD_INERTIALS[case]
    text = irb120.URDF_PATH.read_text()
    start = text.index('<link name="link_2">')
    assert old in text[start:start + 600]
    bad = tmp_path / "bad.urdf"
    bad.write_text(text[:start] + text[start:].replace(old, new, 1))
    robot = load_robot(str(bad), irb120.BASE_NAME, irb120.TIP_NAME)
    with pytest.raises(InputError, match=f"link 'link_2' <inertial>: the mass must be a number "
                                         rf"in \[0, 100000\] kg, {message}"):
        GravityTorques(robot, ComplianceSetup.from_mm(0.5, (0, 0, 50), "floor"))
    assert GravityTorques(irb120_robot()).link_mass_kg > 11.0


def test_a_link_centre_of_mass_origin_it_cannot_read_is_refused(tmp_path):
    text = irb120.URDF_PATH.read_text()
    start = text.index('<link name="link_3">')
    inertial = text.index("<origin", text.index("<inertial>", start))
    end = text.index("/>", inertial)
    for xyz, expected in (("0 0 abc", "'0 0 abc'"), ("0 0 inf", "'0 0 inf'"),
                          ("0 0 150", "'0 0 150'")):
        bad = tmp_path / "bad.urdf"
        bad.write_text(text[:inertial] + f'<origin xyz="{xyz}" rpy="0 0 0"' + text[end:])
        robot = load_robot(str(bad), irb120.BASE_NAME, irb120.TIP_NAME)
        with pytest.raises(InputError, match=f"link 'link_3' <inertial>: the centre of mass "
                                             f"origin xyz must be three finite numbers within "
                                             f"100 m, got {expected}"):
            GravityTorques(robot)


def test_a_fit_under_another_gravity_than_the_urdfs_mount_records_it(tmp_path):
    """The mount note was printed, but a script or a batch reading summary.json never saw
    that the compliances were fitted under another gravity than the URDF's: it is one of the
    calibration's warnings (summary.json's `warnings`) too."""
    import calibkit as ck
    from calibkit.identification.compliance import ComplianceOptions
    from calibkit.identification.identify import IdentifyOptions

    robot = mounted_irb120(tmp_path, "0 0 1", "0 1.5707963267948966 0")
    data = ck.simulate_measurements(robot, random_joints(robot, 40, seed=5),
                                    rng=np.random.default_rng(5))
    options = IdentifyOptions(model="thesis", compliance=ComplianceOptions(
        "all", ComplianceSetup.from_mm(3.0, (0.0, 0.0, 50.0))))
    from tests.helpers import emitting

    # emitted once, as one of the fit's warnings (the torque model built for the fit is
    # silent: the note had come twice)
    fit = emitting(ck.identify, robot, data, options, base_known=True)
    assert sum("turns the chain's base base_link 90 deg" in w for w in fit.warnings) == 1
    assert any("turns the chain's base" in w for w in fit.summary()["warnings"])


def test_a_simulation_under_another_gravity_than_the_urdfs_mount_records_it(tmp_path, capsys):
    """simulate printed the mount note but left it out of summary.json's `warnings` and the
    report; it is there now, and printed once."""
    import json

    from calibkit.cli import main

    mounted_irb120(tmp_path, "0 0 1", "0 1.5707963267948966 0")
    out = tmp_path / "sim"
    assert main(["simulate", "--robot", str(tmp_path / "mounted.urdf"), "--base", "base_link",
                 "--tip", "tool0", "--compliance", "all", "--candidates", "40", "--select",
                 "20", "--random-sets", "0", "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert err.count("turns the chain's base") == 1, err
    summary = json.loads((out / "summary.json").read_text())
    assert sum("turns the chain's base" in w for w in summary["warnings"]) == 1
    assert "turns the chain&#x27;s base" in (out / "report.html").read_text()
