"""Test helpers: true robots with known deviations and their simulated measurements."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS
from calibkit.simulation.measurements import simulate_measurements

N2 = (0.25e-3, 1.0e-3)  # position m, orientation rad (Table 5.2)


def shared_data_missing(path: Path) -> bool:
    """Whether the shared data ``path`` (../shared/data/...) is missing, for a test to skip;
    under CI (the ``CI`` environment variable set) that is an error instead, as in
    test_tiago_mocap.py: the tests on real data do not go unguarded without notice."""
    if path.exists():
        return False
    if os.environ.get("CI"):
        raise RuntimeError(f"the shared data are missing in CI: {path}")
    return True


def table_5_1_robot(space: ParameterSpace) -> np.ndarray:
    values = space.table.nominal().copy()
    for name, deviation in TABLE_5_1_DEVIATIONS.items():
        values[space.table.index(name)] += deviation
    return values


def random_joints(chain, count, rng, fraction=1.0):
    return rng.uniform(chain.lower * fraction, chain.upper * fraction, (count, chain.n_joints))


def pose_data(space, true_values, joints, noise=N2, rng=None):
    return simulate_measurements(space, true_values, joints, MeasurementKind.POSE, noise[0],
                                 noise[1], rng)


# the 6R arm of ../shared/tools/odd_urdf.py (base_link -> l1..l6 -> tool)
SIX_AXES = ("0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0")


def six_axis_urdf(axes=SIX_AXES, mesh: str | None = None, extra: str = "",
                  name: str = "arm") -> str:
    """The URDF text of that arm with one joint per entry of ``axes`` (the tool on the last),
    ``mesh`` shown by its first link, and ``extra`` elements (e.g. a further joint)."""
    parts = [f'<robot name="{name}"><link name="base_link"/>']
    for k, axis in enumerate(axes, start=1):
        visual = f'<visual><geometry><mesh filename="{mesh}"/></geometry></visual>' \
            if k == 1 and mesh is not None else ""
        parent = "base_link" if k == 1 else f"l{k - 1}"
        parts.append(f'<link name="l{k}">{visual}</link><joint name="j{k}" type="revolute">'
                     f'<parent link="{parent}"/><child link="l{k}"/><origin xyz="0.1 0 0.3"/>'
                     f'<axis xyz="{axis}"/><limit lower="-3" upper="3" effort="1" '
                     'velocity="1"/></joint>')
    parts.append(f'{extra}<link name="tool"/><joint name="jt" type="fixed"><parent '
                 f'link="l{len(axes)}"/><child link="tool"/><origin xyz="0 0 0.1"/></joint>'
                 '</robot>')
    return "\n".join(parts)


def emitting(function, *args, **kwargs):
    """``function(*args, **kwargs)`` (``ck.identify`` or ``ck.calibrate``), checking that it
    emitted exactly its result's ``warnings`` as CalibkitWarnings, in order (the tests turn
    an unexpected one into an error; here they are expected)."""
    import warnings

    from calibkit.errors import CalibkitWarning

    with warnings.catch_warnings(record=True) as emitted:
        warnings.simplefilter("always", CalibkitWarning)
        calibration = function(*args, **kwargs)
    assert [str(w.message) for w in emitted
            if issubclass(w.category, CalibkitWarning)] == list(calibration.warnings)
    return calibration


ORIENTATION_NOT_FIXED = "position data do not fix the orientation of the calibrated tip frame"


class expecting_orientation_warning:  # noqa: N801 (a context manager, used as a phrase)
    """Context: the block emits the position data's tip-orientation warning (every marker
    calibration does: the fitted offsets absorb the last joint's zero), at least once, and
    no other CalibkitWarning."""

    def __enter__(self):
        import warnings

        from calibkit.errors import CalibkitWarning

        self._context = warnings.catch_warnings(record=True)
        self.emitted = self._context.__enter__()
        warnings.simplefilter("always", CalibkitWarning)
        return self

    def __exit__(self, *exc_info):
        from calibkit.errors import CalibkitWarning

        self._context.__exit__(*exc_info)
        if exc_info[0] is None:
            texts = [str(w.message) for w in self.emitted
                     if issubclass(w.category, CalibkitWarning)]
            assert texts and all(t.startswith(ORIENTATION_NOT_FIXED) for t in texts), texts
        return False


# a 6R arm whose joints 1 and 2 are coaxial (both about z, joint 2 0.2 m above joint 1); the
# other consecutive axes are not (the reviewer's arm6_coaxial.urdf): (origin, axis) per joint
COAXIAL_JOINTS = (("0 0 0.3", "0 0 1"), ("0 0 0.2", "0 0 1"), ("0.1 0 0.1", "0 1 0"),
                  ("0 0 0.3", "0 1 0"), ("0 0 0.2", "0 0 1"), ("0 0 0.1", "0 1 0"))


def coaxial_urdf(origin2: str = "0 0 0.2", rpy2: str = "0 0 0",
                 type2: str = "revolute") -> str:
    """The URDF text of that arm, joint 2's origin (m) and rpy (rad) and type as given: the
    default is the nominal arm, "0 0.001 0.2" the true robot whose axis 2 is 1 mm off along
    y."""
    parts = ['<robot name="coax"><link name="base_link"/>']
    for k, (origin, axis) in enumerate(COAXIAL_JOINTS, start=1):
        parent = "base_link" if k == 1 else f"l{k - 1}"
        rpy, kind = (rpy2, type2) if k == 2 else ("0 0 0", "revolute")
        parts.append(f'<link name="l{k}"/><joint name="j{k}" type="{kind}"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="'
                     f'{origin2 if k == 2 else origin}" rpy="{rpy}"/><axis xyz="{axis}"/>'
                     '<limit lower="-2.9" upper="2.9" effort="100" velocity="1"/></joint>')
    parts.append('<link name="tool"/><joint name="fx_tool" type="fixed"><parent link="l6"/>'
                 '<child link="tool"/><origin xyz="0 0 0.1"/></joint></robot>')
    return "\n".join(parts)


def read_rows(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    """A CSV file's header and its rows as dicts."""
    with path.open(newline="") as file:
        reader = csv.DictReader(file)
        return list(reader.fieldnames or []), list(reader)


def columns(rows: list[dict[str, str]], names: list[str]) -> np.ndarray:
    """The float values of columns ``names`` of ``rows`` (n, len(names))."""
    return np.array([[float(row[name]) for name in names] for row in rows])



def calibrated_urdf_torques(robot, chain_values: np.ndarray, setup, mass_scale: float = 1.0):
    """A function of joints (N,) or (n, N) giving the gravity torques tau = -g(q) (n, N) of
    the robot whose geometry is ``chain_values``, computed without calibkit's torque model:
    its calibrated URDF (the joint origins rewritten, data in the robot frame) read by
    Pinocchio, reduced to the chain's joints, the payload of ``setup`` a point mass in the
    URDF's tip frame, under ``setup``'s gravity; ``mass_scale`` multiplies every link's
    inertia (mass and rotational inertia; a truth heavier than its URDF), not the payload's."""
    import pinocchio as pin  # noqa: PLC0415

    from calibkit.export.calibrated_urdf import calibrated_urdf  # noqa: PLC0415
    from calibkit.model.urdf_chain import pinocchio_urdf_text  # noqa: PLC0415

    chain = robot.chain
    text = calibrated_urdf(robot, chain, chain_values, base_identified=False).text
    model = pin.buildModelFromXML(pinocchio_urdf_text(text))
    names = list(chain.joint_names)
    locked = [j for j in range(1, model.njoints) if model.names[j] not in names]
    if locked:
        model = pin.buildReducedModel(model, locked, pin.neutral(model))
    ids = [model.getJointId(n) for n in names]
    for j in range(1, model.njoints):
        inertia = model.inertias[j]
        model.inertias[j] = pin.Inertia(inertia.mass * mass_scale, inertia.lever,
                                        inertia.inertia * mass_scale)
    tip = model.frames[model.getFrameId(chain.tip_name)]
    model.appendBodyToJoint(tip.parentJoint, pin.Inertia(
        setup.payload_mass_kg, np.asarray(setup.payload_com_tip_m), np.zeros((3, 3))),
        tip.placement)
    world_R_base = model.frames[model.getFrameId(chain.base_name)].placement.rotation
    model.gravity = pin.Motion(world_R_base @ setup.gravity_base_m_s2, np.zeros(3))
    data = model.createData()

    def torques(joints: np.ndarray) -> np.ndarray:
        out = []
        for row in np.atleast_2d(joints):
            q = pin.neutral(model)
            for j, value in zip(ids, row):
                q[model.joints[j].idx_q] = value
            g = pin.computeGeneralizedGravity(model, data, q)
            out.append(-g[[model.joints[j].idx_v for j in ids]])
        return np.array(out)

    return torques


def track_arm_urdf(length_m: float = 2.0) -> str:
    """A 6R arm on a prismatic track along x (0..``length_m``) as URDF text: 7 joints, the
    track q1 (review r225 M1; a 6 m one, review r225 M2)."""
    joints = [("track", "prismatic", "0 0 0", "1 0 0", 0.0, float(length_m)),
              ("j1", "revolute", "0 0 0.3", "0 0 1", -3.0, 3.0),
              ("j2", "revolute", "0.1 0 0.2", "0 1 0", -2.0, 2.0),
              ("j3", "revolute", "0 0 0.4", "0 1 0", -2.5, 2.5),
              ("j4", "revolute", "0.35 0 0.05", "1 0 0", -3.0, 3.0),
              ("j5", "revolute", "0 0 0", "0 1 0", -2.0, 2.0),
              ("j6", "revolute", "0 0 0", "1 0 0", -3.0, 3.0)]
    parts = ['<robot name="track_arm"><link name="world"/>']
    for k, (name, kind, xyz, axis, lower, upper) in enumerate(joints):
        parent = "world" if k == 0 else f"l{k - 1}"
        parts.append(f'<link name="l{k}"/><joint name="{name}" type="{kind}"><parent '
                     f'link="{parent}"/><child link="l{k}"/><origin xyz="{xyz}" rpy="0 0 0"/>'
                     f'<axis xyz="{axis}"/><limit lower="{lower}" upper="{upper}" effort="1" '
                     'velocity="1"/></joint>')
    parts.append('<link name="tool"/><joint name="jt" type="fixed"><parent link="l6"/>'
                 '<child link="tool"/><origin xyz="0.08 0.01 0.02" rpy="0 1.5707963 0"/>'
                 '</joint></robot>')
    return "".join(parts)
