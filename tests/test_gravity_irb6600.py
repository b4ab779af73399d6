"""The approximate inertials of the IRB 6600 URDF (calibkit.robots.irb6600,
scripts/generate_irb6600_urdf.py) read back by yourdfpy."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import load_robot


def read(path):
    import yourdfpy  # noqa: PLC0415 - with trimesh 0.6 s: imported where a test uses it

    return yourdfpy.URDF.load(str(path), build_scene_graph=True, load_meshes=False,
                              build_collision_scene_graph=False)


def test_masses_add_up_to_the_robot_and_follow_the_irb120_shares():
    masses = {link.name: link.inertial.mass for link in read(irb6600.URDF_PATH).robot.links
              if link.inertial is not None}
    assert list(masses) == list(irb6600.LINK_NAMES)
    assert sum(masses.values()) == pytest.approx(1700.0, rel=1e-12)
    small = [link.inertial.mass for link in read(irb120.URDF_PATH).robot.links
             if link.inertial is not None]
    np.testing.assert_allclose(np.array(list(masses.values())) / 1700.0,
                               np.array(small) / sum(small), rtol=1e-12)


def test_centres_of_mass_at_the_home_pose():
    urdf = read(irb6600.URDF_PATH)
    urdf.update_cfg(np.zeros(6))
    for link, expected in zip(irb6600.LINK_NAMES, irb6600.LINK_COMS_HOME_M, strict=True):
        inertial = urdf.link_map[link].inertial
        com = (urdf.get_transform(link, "base_link") @ inertial.origin)[:3, 3]
        np.testing.assert_allclose(com, expected, rtol=0, atol=1e-12)


def test_inertia_tensors_are_physical():
    model = pin.buildModelFromUrdf(str(irb6600.URDF_PATH))
    for inertia in model.inertias[1:]:
        principal = np.linalg.eigvalsh(inertia.inertia)
        assert principal.min() > 0
        assert 2 * principal.max() <= principal.sum() * (1 + 1e-12)  # triangle inequality



def test_writer_rejects_inertials_of_unknown_links():
    with pytest.raises(ValueError, match="link9"):
        chain_to_urdf(load_robot("irb6600").chain, inertials={"link9": pin.Inertia.Random()})


def test_inertias_are_the_stated_cylinders_in_the_base_frame():
    """Each link's rotational inertia, turned back into the base frame at the home pose, is
    that of its cylinder: m r^2 / 2 about the axis, m (3 r^2 + l^2) / 12 across it."""
    urdf = read(irb6600.URDF_PATH)
    urdf.update_cfg(np.zeros(6))
    for link, mass, (radius, length, axis) in zip(irb6600.LINK_NAMES, irb6600.LINK_MASSES_KG,
                                                  irb6600.LINK_CYLINDERS, strict=True):
        inertial = urdf.link_map[link].inertial
        rotation = (urdf.get_transform(link, "base_link") @ inertial.origin)[:3, :3]
        in_base = rotation @ inertial.inertia @ rotation.T
        axis = np.asarray(axis)
        across = np.cross(axis, [0.3, 0.5, 0.7])
        across /= np.linalg.norm(across)
        assert axis @ in_base @ axis == pytest.approx(mass * radius**2 / 2, rel=1e-12)
        assert across @ in_base @ across == pytest.approx(
            mass * (3 * radius**2 + length**2) / 12, rel=1e-12)


def test_assumed_stiffnesses_follow_the_stated_scaling():
    """Joints 2 and 3: the IRB 120 stiffness times the ratio of the home-pose torques with
    each robot's rated payload at its tip (same deflection at rated load), rounded to 10 %."""
    big = GravityTorques(load_robot("irb6600"), ComplianceSetup(irb6600.RATED_PAYLOAD_KG))
    small = GravityTorques(load_robot(str(irb120.URDF_PATH), "base_link", "tool0"),
                           ComplianceSetup(irb120.RATED_PAYLOAD_KG))
    ratio = big.torques(np.zeros(6))[1:3] / small.torques(np.zeros(6))[1:3]
    scaled = np.asarray(irb120.STIFFNESS_NM_PER_RAD[1:3]) * ratio
    np.testing.assert_allclose(irb6600.ASSUMED_STIFFNESS_NM_PER_RAD[1:3], scaled, rtol=0.1)
