"""The two robots of a scene as Pinocchio models with visual geometry, each placed in the
scene's frame (the frame of the measurements): the calibrated robot is the calibrated copy of
the user's URDF (:func:`calibkit.export.calibrated_urdf.calibrated_urdf`) with its own meshes,
the ghost the nominal URDF standing on the same base. Without a URDF, or when a mesh cannot
be found or read, both are the chain's stick figure
(:func:`calibkit.model.urdf_writer.chain_to_urdf`) and a note says why."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from calibkit.export.calibrated_urdf import calibrated_urdf
from calibkit.io.native_stderr import captured_native_stderr
from calibkit.model.base_fold import BASE_NAMES
from calibkit.model.chain import KinematicChain
from calibkit.model.frames import frame_index, joint_id
from calibkit.model.urdf_chain import read_urdf_text
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots.registry import Robot
from calibkit.robots.urdf_geometry import mesh_error_text, urdf_text_geometry_models

STICK_RADIUS_SHARE = 0.035  # stick figure link radius, share of the robot's reach


@dataclass(frozen=True, eq=False)
class SceneRobot:
    """A Pinocchio model with its visual geometry on the chain's joints, and where its root
    stands in the scene (``scene_T_root``, m)."""

    model: pin.Model
    visual: pin.GeometryModel
    scene_T_root: pin.SE3
    q_index: tuple[int, ...]  # configuration index of each chain joint, in chain order

    def configuration(self, q_chain: np.ndarray) -> np.ndarray:
        """The model's configuration for chain joint values ``q_chain`` (rad, m)."""
        q = pin.neutral(self.model)
        q[list(self.q_index)] = q_chain
        return q

    def frame_positions(self, q_chain: np.ndarray) -> np.ndarray:
        """Positions (m, scene frame) of all the model's frames (links, joints, tool) for
        chain joint values ``q_chain``."""
        data = self.model.createData()
        pin.framesForwardKinematics(self.model, data, self.configuration(q_chain))
        return np.array([(self.scene_T_root * placement).translation for placement in data.oMf])

    def tip_in_scene(self, q_chain: np.ndarray, frame: str) -> pin.SE3:
        """Placement of ``frame`` in the scene's frame for chain joint values ``q_chain``."""
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, self.configuration(q_chain))
        return self.scene_T_root * pin.updateFramePlacement(
            self.model, data, frame_index(self.model, frame))


@dataclass(frozen=True, eq=False)
class SceneRobots:
    """The calibrated robot and the nominal ghost, both placed in the scene's frame; ``meshes`` is
    False when both are stick figures, and ``note`` then says why."""

    calibrated: SceneRobot
    nominal: SceneRobot
    meshes: bool  # False: both are stick figures
    note: str | None  # why the stick figures, if they are drawn


def scene_robots(robot: Robot, values: np.ndarray, reach_m: float,
                 marker_offsets_m: np.ndarray | None = None,
                 marker_ids: Sequence[int] = (), base_identified: bool = True) -> SceneRobots:
    """The calibrated robot (parameter ``values`` of ``robot.chain``, m and rad) and the
    nominal ghost on its base, placed so that the scene's frame is the measurement frame.
    ``base_identified``: base_* place the measurement frame (the ghost stands there too);
    False: the base was given, base_* place joint 1 on the base link and the ghost's are
    nominal (:func:`calibkit.export.calibrated_urdf.calibrated_urdf`)."""
    chain = robot.chain
    if robot.urdf_path is None:
        return _stick_figures(chain, values, reach_m, base_identified,
                              f"robot {robot.name} has no URDF; both robots are drawn as stick "
                              "figures")
    urdf = calibrated_urdf(robot, chain, values, marker_offsets_m, marker_ids,
                           base_identified=base_identified)
    try:
        calibrated = _urdf_robot(urdf.text, robot.urdf_path, chain.joint_names)
        nominal = _urdf_robot(read_urdf_text(robot.urdf_path), robot.urdf_path, chain.joint_names)
    except ValueError as exc:  # Pinocchio/coal: a mesh it cannot find or read
        return _stick_figures(chain, values, reach_m, base_identified,
                              _mesh_problem(robot.urdf_path, exc))
    # the measurement frame hangs below the base link, which the calibration did not move
    data = calibrated.model.createData()
    pin.framesForwardKinematics(calibrated.model, data, pin.neutral(calibrated.model))
    root_T_measurement = data.oMf[frame_index(calibrated.model, urdf.measurement_frame)]
    scene_T_root = root_T_measurement.inverse()
    return SceneRobots(_placed(calibrated, scene_T_root), _placed(nominal, scene_T_root), True,
                       None)


def _placed(robot: SceneRobot, scene_T_root: pin.SE3) -> SceneRobot:
    return SceneRobot(robot.model, robot.visual, pin.SE3(scene_T_root), robot.q_index)


def _urdf_robot(text: str, urdf_path: Path, joint_names: Sequence[str]) -> SceneRobot:
    model, visual = urdf_text_geometry_models(text, urdf_path, joint_names,
                                              pin.GeometryType.VISUAL)
    return SceneRobot(model, visual, pin.SE3.Identity(), _q_index(model, joint_names))


def _q_index(model: pin.Model, joint_names: Sequence[str]) -> tuple[int, ...]:
    index = []
    for name in joint_names:
        joint = joint_id(model, name)
        if model.nqs[joint] != 1:
            raise ValueError(f"joint {name} has {model.nqs[joint]} configuration values; the "
                             "scene draws revolute and prismatic joints")
        index.append(model.idx_qs[joint])
    return tuple(index)


def _stick_figures(chain: KinematicChain, values: np.ndarray, reach_m: float,
                   base_identified: bool, reason: str | None) -> SceneRobots:
    """The chain as cylinders, calibrated and nominal; with ``base_identified`` the nominal
    stands on the calibrated base (its base_* are the calibrated ones, the measurement frame)
    so that the links can be compared, else its base_* are nominal (they are joint 1's
    place, calibrated geometry)."""
    radius = STICK_RADIUS_SHARE * reach_m
    values = np.asarray(values, dtype=float)
    ghost_values = chain.table.nominal().copy()
    if base_identified:
        base = [chain.table.index(n) for n in BASE_NAMES if n in chain.table.names]
        ghost_values[base] = values[base]
    robots = []
    for chain_values in (values, ghost_values):
        text = chain_to_urdf(chain, chain_values, link_radius_m=radius)
        with captured_native_stderr():
            model = pin.buildModelFromXML(text)
            visual = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL)
        robots.append(SceneRobot(model, visual, pin.SE3.Identity(),
                                 _q_index(model, chain.joint_names)))
    return SceneRobots(robots[0], robots[1], False, reason)


def _mesh_problem(urdf_path: Path, error: ValueError) -> str:
    """A one-line note from Pinocchio's or coal's message."""
    return (f"{urdf_path}: a mesh cannot be used ({mesh_error_text(error)}); both robots "
            "are drawn as stick figures")
