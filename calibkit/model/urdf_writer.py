"""Write a kinematic chain (for given parameter values) as a URDF: one joint per segment,
joint origins equal to the segment transforms, joint axes along z, the tip as a fixed frame,
and simple cylinders along the links so that a viewer shows an arm (and, if asked, collision
geometry of about the same shapes), and link inertials where given."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pinocchio as pin

from calibkit.geometry import rotation_between
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.urdf_chain import CONTINUOUS_LIMIT_RAD


def _finite_limit(value: float) -> float:
    """A joint limit as a URDF can hold it: an unbounded one (a continuous joint's) as
    +-CONTINUOUS_LIMIT_RAD, as calibkit hands continuous joints to Pinocchio (urdfdom refuses
    inf, and a continuous joint would take two configuration values)."""
    return float(np.clip(value, -CONTINUOUS_LIMIT_RAD, CONTINUOUS_LIMIT_RAD))


def _number(value: float) -> str:
    value = float(value)
    return "0" if value == 0.0 else repr(value)


def _origin(placement: pin.SE3) -> str:
    xyz = " ".join(_number(v) for v in placement.translation)
    rpy = " ".join(_number(v) for v in pin.rpy.matrixToRpy(placement.rotation))
    return f'<origin xyz="{xyz}" rpy="{rpy}"/>'


def _shape(origin: str, geometry: str, material: str, collision: bool = False) -> str:
    """A visual element and, if ``collision``, the same shape as a collision element."""
    out = (f"    <visual>{origin}<geometry>{geometry}</geometry>"
           f'<material name="{material}"/></visual>\n')
    if collision:
        out += f"    <collision>{origin}<geometry>{geometry}</geometry></collision>\n"
    return out


def _cylinder_along(vector: np.ndarray, radius: float, collision: bool) -> str:
    """A visual cylinder from the frame origin to ``vector`` (m); with ``collision``, a
    collision cylinder of the same radius shortened by the radius at both ends, so that
    neighbouring links do not touch at their joint."""
    length = float(np.linalg.norm(vector))
    rotation = rotation_between(np.array([0.0, 0.0, 1.0]), vector)  # URDF cylinders lie on z
    origin = _origin(pin.SE3(rotation, vector / 2))
    out = _shape(origin, f'<cylinder radius="{_number(radius)}" length="{_number(length)}"/>',
                 "grey")
    if collision and length > 2 * radius:
        out += (f'    <collision>{origin}<geometry><cylinder radius="{_number(radius)}" '
                f'length="{_number(length - 2 * radius)}"/></geometry></collision>\n')
    return out


def collision_cylinder(start_m: np.ndarray, end_m: np.ndarray, radius_m: float) -> str:
    """A <collision> cylinder of ``radius_m`` from ``start_m`` to ``end_m`` (link frame, m)."""
    start, end = np.asarray(start_m, dtype=float), np.asarray(end_m, dtype=float)
    axis = end - start
    rotation = rotation_between(np.array([0.0, 0.0, 1.0]), axis)
    origin = _origin(pin.SE3(rotation, (start + end) / 2))
    return (f'    <collision>{origin}<geometry><cylinder radius="{_number(radius_m)}" '
            f'length="{_number(float(np.linalg.norm(axis)))}"/></geometry></collision>\n')


def _without_collision(text: str) -> str:
    """``text`` (a link's elements) without its <collision> lines."""
    return "".join(line for line in text.splitlines(keepends=True)
                   if not line.lstrip().startswith("<collision>"))


def _joint_drum(radius: float) -> str:
    return _shape('<origin xyz="0 0 0" rpy="0 0 0"/>',
                  f'<cylinder radius="{_number(radius)}" length="{_number(2.2 * radius)}"/>',
                  "orange")


def _inertial(inertia: pin.Inertia) -> str:
    """An <inertial> element: mass (kg), centre of mass (m) and the rotational inertia about
    it (kg m^2), all in the link frame."""
    xyz = " ".join(_number(v) for v in inertia.lever)
    i = inertia.inertia
    return (f'    <inertial><origin xyz="{xyz}" rpy="0 0 0"/><mass value="'
            f'{_number(inertia.mass)}"/><inertia ixx="{_number(i[0, 0])}" ixy="'
            f'{_number(i[0, 1])}" ixz="{_number(i[0, 2])}" iyy="{_number(i[1, 1])}" iyz="'
            f'{_number(i[1, 2])}" izz="{_number(i[2, 2])}"/></inertial>\n')


def chain_to_urdf(chain: KinematicChain, values: np.ndarray | None = None,
                  link_radius_m: float = 0.08, comment: str = "",
                  collision: bool = False,
                  inertials: Mapping[str, pin.Inertia] | None = None,
                  collision_shapes: Mapping[str, Sequence[str]] | None = None) -> str:
    """URDF text of ``chain`` with ``values`` (m, rad; nominal when None); ``collision``
    also writes collision geometry: the base box and the link cylinders (shortened), or for
    the links named in ``collision_shapes`` their <collision> elements given there instead
    (:func:`collision_cylinder`); ``inertials`` maps link names (the base, link1..linkN) to
    their inertia in the link frame."""
    inertials = {} if inertials is None else dict(inertials)
    shapes = {} if collision_shapes is None else dict(collision_shapes)
    placements = chain.placements(values)
    names = [chain.base_name] + [f"link{k}" for k in range(1, chain.n_joints + 1)]
    out = ['<?xml version="1.0"?>\n']
    if comment:
        out.append(f"<!-- {comment} -->\n")
    out.append(f'<robot name="{chain.name}">\n')
    out.append('  <material name="grey"><color rgba="0.6 0.6 0.6 1"/></material>\n')
    out.append('  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>\n')
    for k, name in enumerate(names):
        out.append(f'  <link name="{name}">\n')
        if name in inertials:
            out.append(_inertial(inertials.pop(name)))
        if k == 0:
            size = 3 * link_radius_m
            out.append(_shape(f'<origin xyz="0 0 {_number(size / 2)}" rpy="0 0 0"/>',
                              f'<box size="{_number(2 * size)} {_number(2 * size)} '
                              f'{_number(size)}"/>', "grey", collision))
        else:
            out.append(_joint_drum(link_radius_m * 1.1))
        to_next = placements[k].translation
        if np.linalg.norm(to_next) > 1e-6:
            out.append(_cylinder_along(to_next, link_radius_m, collision))
        if collision and name in shapes:
            start = max(i for i, text in enumerate(out) if text.startswith("  <link "))
            out[start + 1:] = [_without_collision(text) for text in out[start + 1:]]
            out.extend(shapes.pop(name))
        out.append("  </link>\n")
    for k in range(chain.n_joints):
        kind = "revolute" if chain.joint_types[k] is JointType.REVOLUTE else "prismatic"
        out.append(
            f'  <joint name="{chain.joint_names[k]}" type="{kind}">\n'
            f'    <parent link="{names[k]}"/><child link="{names[k + 1]}"/>\n'
            f'    {_origin(placements[k])}<axis xyz="0 0 1"/>\n'
            f'    <limit lower="{_number(_finite_limit(chain.lower[k]))}" '
            f'upper="{_number(_finite_limit(chain.upper[k]))}" '
            'effort="1000" velocity="10"/>\n'
            "  </joint>\n")
    if collision and shapes:
        raise ValueError(f"collision shapes for links the chain does not have: {sorted(shapes)}")
    if inertials:
        raise ValueError(f"inertials for links the chain does not have: {sorted(inertials)}")
    out.append(f'  <link name="{chain.tip_name}"/>\n')
    out.append(
        f'  <joint name="{chain.tip_name}_joint" type="fixed">\n'
        f'    <parent link="{names[-1]}"/><child link="{chain.tip_name}"/>\n'
        f"    {_origin(placements[-1])}\n"
        "  </joint>\n")
    out.append("</robot>\n")
    return "".join(out)
