"""The torque gravity exerts on the joints of a robot's calibration chain, from the URDF's
link inertials plus a stated payload, through Pinocchio's generalized gravity.

Pinocchio's ``computeGeneralizedGravity`` gives g(q) = dV/dq (V the potential energy), the
torque the motors must supply to hold the arm; the torque gravity exerts is tau = -g(q). So
a joint of positive compliance c yields towards lower potential: q + c tau(q) sags.
"""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pinocchio as pin

from calibkit.dynamics.setup import ComplianceSetup
from calibkit.dynamics.urdf_inertials import check_link_inertials
from calibkit.errors import CalibkitWarning, InputError
from calibkit.model.base_fold import BASE_NAMES
from calibkit.model.frames import frame_index, joint_id, urdf_joint_name
from calibkit.model.segment_change import (
    ATTACHMENT_TOL,
    attachment_miss,
    last_joint_axial_change,
)
from calibkit.robots.registry import Robot
from calibkit.robots.urdf_geometry import chain_model

# a URDF whose chain base is tilted from its root frame by more than this, and a gravity
# this far from the root's -z, places the robot otherwise than the gravity says
MOUNT_TILT_DEG = 1.0


def mount_note(world_R_base: np.ndarray, gravity_direction_base, base_name: str) -> str | None:
    """A note when the URDF turns the chain's base from its root (world) frame, a mount it
    states (a wall: the base turned 90 deg about y), and the gravity used is not the root's
    -z: the compliances are identified or applied under another gravity than the URDF's
    (a wall-mounted IRB 120 under the default floor gravity fitted c2 = -13 urad/Nm for 45,
    0.8 mm off at use, without a word). None for a base level with the root (every robot's
    own URDF: the default floor is its -z) or a gravity along the root's -z."""
    base_z_world = np.asarray(world_R_base)[:, 2]
    tilt = float(np.degrees(np.arccos(np.clip(base_z_world[2], -1.0, 1.0))))
    if tilt <= MOUNT_TILT_DEG:
        return None
    down_base = np.asarray(world_R_base).T @ np.array([0.0, 0.0, -1.0])
    down_base = np.where(np.abs(down_base) < 1e-12, 0.0, down_base)  # no -2.2e-16
    used = np.asarray(gravity_direction_base, dtype=float)
    used = used / np.linalg.norm(used)
    angle = float(np.degrees(np.arccos(np.clip(used @ down_base, -1.0, 1.0))))
    if angle <= MOUNT_TILT_DEG:
        return None
    return (f"the URDF turns the chain's base {base_name} {tilt:.3g} deg from its root frame "
            f"(a mount), and the gravity used ({', '.join(f'{v:.3g}' for v in used)} in the "
            f"base frame) is {angle:.3g} deg from the root's -z "
            f"({', '.join(f'{v:.3g}' for v in down_base)} in the base frame): if the "
            "URDF's root is level, give that gravity (`gravity`)")


class GravityTorques:
    """Gravity torques on ``robot``'s chain joints (chain order; Nm for revolute, N for
    prismatic joints) for the payload and gravity direction of ``setup``.

    The URDF is read anew and reduced to the chain's joints (every other joint locked at its
    neutral value, its links merged into the neighbouring bodies), so no model held elsewhere
    is touched. The payload is a point mass at ``setup.payload_com_tip_m`` in the tip frame,
    appended to the body that carries the tip frame.
    """

    def __init__(self, robot: Robot, setup: ComplianceSetup | None = None, *,
                 warn: bool = True) -> None:
        """``warn``: warn of a URDF mount under another gravity (:func:`mount_note`) here;
        False where the caller lists :attr:`mount_note` with its own warnings (a fit's)."""
        self.setup = setup if setup is not None else ComplianceSetup()
        if robot.urdf_path is None:
            raise InputError(f"robot {robot.name} has no URDF, so no link inertials or tip "
                             "frame for gravity torques")
        chain = robot.chain
        # whose torques these are (a compliance used on another robot is refused)
        self.robot_name, self.chain = robot.name, chain
        path = str(robot.urdf_path)
        check_link_inertials(path)
        links = chain_model(robot)
        self.joints = chain.joints
        joint_ids = [joint_id(links, n) for n in chain.joint_names]
        self._q_index = np.array([links.idx_qs[j] for j in joint_ids])
        self._v_index = np.array([links.idx_vs[j] for j in joint_ids])
        base = links.frames[frame_index(links, chain.base_name)]
        if base.parentJoint != 0:
            raise InputError(f"the chain's base frame {chain.base_name} moves with joint "
                             f"{urdf_joint_name(links.names[base.parentJoint])}", file=path)
        # The base frame is fixed: its placement in the model's world is the frame placement.
        world_R_base = base.placement.rotation
        self.gravity_world_m_s2 = world_R_base @ self.setup.gravity_base_m_s2
        note = mount_note(world_R_base, self.setup.gravity_direction_base, chain.base_name)
        # kept for the run's warnings (summary.json), and warned of here for every use
        self.mount_note = None if note is None else f"{path}: {note}"
        if self.mount_note is not None and warn:
            warnings.warn(self.mount_note, CalibkitWarning, stacklevel=2)
        self.link_mass_kg = float(sum(links.inertias[j].mass for j in range(1, links.njoints)))
        # the chain joints whose links (up to the next joint, with what is fixed to them)
        # weigh nothing: the URDF gives them no inertial
        self.massless_joints = tuple(name for name, j in zip(chain.joint_names, joint_ids)
                                     if links.inertias[j].mass == 0.0)

        self._joint_ids = joint_ids
        self._world_T_base = base.placement
        self._tip = frame_index(links, chain.tip_name)
        self._urdf_links = links  # the URDF's placements: placed_at starts from them
        self._urdf_path = path
        self._attachment_list: list[pin.SE3] | None = None
        self._neutral = pin.neutral(links)
        self.placed = False
        # per chain joint's body, its gravity parameters (mass kg, first moment m c in kg m in
        # the joint's frame) where a calibration identified them (None: the URDF's):
        # :meth:`with_link_inertials`
        self.link_inertials: np.ndarray | None = None
        self._use(pin.Model(links), links.frames[self._tip].placement)

    def _use(self, links: pin.Model, tip_placement: pin.SE3) -> None:
        """Compute with ``links`` (the chain's links: its own model, changed by nobody else),
        the payload at ``tip_placement`` in the tip frame's joint."""
        # the links before the identified gravity parameters (their URDF inertials, placed)
        self._links_before_inertials, self._tip_placement = links, tip_placement
        if self.link_inertials is not None:  # the identified gravity parameters, per body
            links = pin.Model(links)
            for j, parameters in zip(self._joint_ids, self.link_inertials):
                dynamic = links.inertias[j].toDynamicParameters()
                dynamic[:4] = parameters
                links.inertias[j] = pin.Inertia.FromDynamicParameters(dynamic)
        total = pin.Model(links)  # a copy: the payload goes on this one only
        if self.setup.has_payload:
            payload = pin.Inertia(self.setup.payload_mass_kg,
                                  np.asarray(self.setup.payload_com_tip_m), np.zeros((3, 3)))
            total.appendBodyToJoint(links.frames[self._tip].parentJoint, payload, tip_placement)
        for model in (links, total):
            model.gravity = pin.Motion(self.gravity_world_m_s2, np.zeros(3))
        self._links, self._links_data = links, links.createData()
        self._total, self._total_data = total, total.createData()
        self._cache: dict[tuple, np.ndarray] = {}
        self._pools: dict[int, pin.ModelPool] = {}  # made on first use: they do not pickle

    def under(self, setup: ComplianceSetup) -> GravityTorques:
        """These torques (of the same links, placed or not) under the payload and gravity of
        ``setup``: a measurement-frame gravity :meth:`ComplianceSetup.resolved` into the base
        frame, say."""
        other = self._copy_under(setup)
        other._use(pin.Model(self._links_before_inertials),
                   self._urdf_links.frames[self._tip].placement)
        return other

    def _copy_under(self, setup: ComplianceSetup) -> GravityTorques:
        """A shallow copy whose payload and gravity are ``setup``'s (its models still to be
        made: ``_use``)."""
        other = copy.copy(self)
        other.setup = setup
        other.gravity_world_m_s2 = self._world_T_base.rotation @ setup.gravity_base_m_s2
        return other

    def placed_at(self, values: np.ndarray, base_identified: bool,
                  setup: ComplianceSetup | None = None) -> GravityTorques:
        """These torques of the robot whose links stand where the chain parameter ``values``
        (m, rad; ``chain``'s table) put them: the calibrated robot's, or a true one's, rather
        than the URDF's (a link 1 mrad off turns its weight's lever by as much: on an arm
        deflecting 9 mrad at its payload the torques of the URDF's geometry left 0.015 mm,
        half a tracker's noise, and standard errors 1.2-1.5 times too small).

        ``base_identified``: base_x..base_rz place the measurement frame, which does not
        turn the robot under gravity, and are left at the chain's nominal; False: they place
        joint 1 on the base link (data in the robot's frame) and count. Each link keeps its
        inertial on its body, where the calibrated URDF
        (:func:`calibkit.export.calibrated_urdf.calibrated_urdf`) has it: the body of joint k
        is attached to its modified-DH frame by X_k = M_k(0)^-1 U_k(0) (MDH frame to URDF
        joint frame at q = 0, in the base frame), so it stands at M_k^cal(0) X_k; the last
        joint's change of theta and d turns the tool, not its body
        (:func:`~calibkit.model.segment_change.last_joint_axial_change`). The payload stays
        at its place in the URDF's tip frame on the last link's body (the identified tool
        frame is where the data were measured: a probe, a marker's point). ``setup``: that
        payload and gravity instead of these torques' (as :meth:`under`)."""
        geometry = self.chain.check_values(values).copy()
        nominal = self.chain.table.nominal()
        if base_identified:
            base = [self.chain.table.index(n) for n in BASE_NAMES]
            geometry[base] = nominal[base]
        placed = self._copy_under(self.setup if setup is None else setup)
        links = pin.Model(self._urdf_links)
        segments = self.chain.placements(geometry)
        # the last joint's change of theta and d turns the tool, not the last link's body
        axial = last_joint_axial_change(self.chain, geometry, nominal)
        segments[-2] = segments[-2] * axial.inverse()
        world_T_joint = pin.SE3.Identity()  # the calibrated parent joint's frame (0: world)
        calibrated = pin.SE3.Identity()
        for k, (j, attachment) in enumerate(zip(self._joint_ids, self._attachments())):
            calibrated = calibrated * segments[k]
            world_T_calibrated = self._world_T_base * calibrated * attachment
            links.jointPlacements[j] = world_T_joint.actInv(world_T_calibrated)
            world_T_joint = world_T_calibrated
        # the payload's frame stays on the last link's body, as the URDF's tip link does in
        # the calibrated URDF (the identified tool frame is a measured point's, not where
        # the payload was stated)
        placed._use(links, self._urdf_links.frames[self._tip].placement)
        placed.placed = True
        return placed

    def _attachments(self) -> list[pin.SE3]:
        """X_k = M_k(0)^-1 U_k(0) of each chain joint (the nominal MDH frame to the URDF's
        joint frame, at q = 0), made on first use. A ValueError where the reduced model's
        joints are not a chain; an InputError where X_k does not commute with the joint's
        motion (its axis onto z, its origin on it: the URDF is not the chain's model, which
        the calibrated URDF refuses too)."""
        if self._attachment_list is None:
            links = self._urdf_links
            data = links.createData()
            pin.forwardKinematics(links, data, self._neutral)
            mdh = pin.SE3.Identity()
            attachments = []
            for k, (j, segment) in enumerate(zip(self._joint_ids, self.chain.placements(None))):
                name = self.joints.names[k]
                if links.parents[j] != (self._joint_ids[k - 1] if k else 0):
                    raise ValueError(f"joint {name}'s parent in the reduced model is not the "
                                     "chain's previous joint")
                mdh = mdh * segment
                attachment = mdh.actInv(self._world_T_base.actInv(data.oMi[j]))
                motion = np.asarray(data.joints[j].S).reshape(6)  # linear, angular
                miss = attachment_miss(attachment,
                                       motion[3:] if self.joints.revolute[k] else motion[:3])
                if miss > ATTACHMENT_TOL:
                    raise InputError(f"joint {name} of the URDF is not joint {k + 1} of the "
                                     f"chain's model (off by {miss:.3g} m/rad): its links "
                                     "cannot be placed by the chain's parameters",
                                     file=self._urdf_path)
                attachments.append(attachment)
            self._attachment_list = attachments
        return self._attachment_list

    def __getstate__(self) -> dict:
        # SE3 lists are made again where unpickled
        return {**self.__dict__, "_pools": {}, "_attachment_list": None}

    @property
    def n_joints(self) -> int:
        """The number of chain joints the torques are given for."""
        return len(self.joints)

    @property
    def has_link_inertials(self) -> bool:
        """Whether the URDF gives mass to any link the chain's joints move; without, the
        torques come from the payload alone."""
        return self.link_mass_kg > 0.0

    @property
    def prismatic(self) -> np.ndarray:
        """Boolean mask of the prismatic chain joints."""
        return ~self.joints.revolute

    def gravity_parameters(self) -> np.ndarray:
        """Per chain joint's body (the links it moves up to the next joint, with what is fixed
        to them), its gravity parameters (N, 4): mass (kg) and first moment m c (kg m, in
        the joint's frame), the URDF's or those :meth:`with_link_inertials` set."""
        if self.link_inertials is not None:
            return np.array(self.link_inertials)
        return np.array([self._urdf_links.inertias[j].toDynamicParameters()[:4]
                         for j in self._joint_ids])

    def with_link_inertials(self, parameters: np.ndarray | None) -> GravityTorques:
        """These torques with each chain body's mass and first moment ``parameters`` (N, 4:
        kg, kg m in its joint's frame; its rotational inertia does not matter statically),
        the payload as it is: the links' gravity parameters a calibration with two or more
        payloads identifies (a URDF's link masses are seldom right to 10 %, and one payload
        cannot tell them from the compliances; since 0.2.25). None: the URDF's."""
        other = self._copy_under(self.setup)
        if parameters is None:
            other.link_inertials = None
        else:
            flat = np.array(parameters, dtype=float).reshape(-1)
            if flat.shape != (4 * self.n_joints,) or not np.all(np.isfinite(flat)):
                raise ValueError(f"link inertials must be {4 * self.n_joints} finite numbers, "
                                 f"got {flat.shape}")
            values = flat.reshape(self.n_joints, 4)
            values.setflags(write=False)
            other.link_inertials = values
        other._use(pin.Model(self._links_before_inertials), self._tip_placement)
        return other

    def gravity_regressor(self, q: np.ndarray) -> np.ndarray:
        """d tau / d (gravity parameters) (n, N, 4N) at ``q`` (N,) or (n, N): the torque
        gravity exerts is linear in each body's mass and first moment (Pinocchio's joint
        torque regressor at rest, its mass and first-moment columns)."""
        full = self._full_configurations(q)
        still = np.zeros(self._links.nv)
        columns = np.array([10 * (j - 1) + k for j in self._joint_ids for k in range(4)])
        out = np.empty((len(full), self.n_joints, 4 * self.n_joints))
        for i, row in enumerate(full):
            regressor = pin.computeJointTorqueRegressor(self._links, self._links_data, row,
                                                        still, still)
            out[i] = -regressor[self._v_index][:, columns]
        return out

    def torques(self, q: np.ndarray) -> np.ndarray:
        """tau(q) = -g(q) for joint values ``q`` (N,) or (n, N); same shape (a new array;
        the last few are cached, since identification and selection ask for the torques of
        the same poses several times)."""
        q = np.asarray(q, dtype=float)
        key = (q.shape, q.tobytes())
        cached = self._cache.get(key)
        if cached is None:
            cached = self._gravity_torques(q, self._total)
            if len(self._cache) >= _CACHE_SIZE:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = cached
        return cached.copy()

    def clear_cache(self) -> None:
        """Forget the cached torque arrays (for timing the evaluation itself)."""
        self._cache.clear()

    def link_torques(self, q: np.ndarray) -> np.ndarray:
        """The part of :meth:`torques` due to the links (without the payload; of
        :attr:`link_inertials` where they are set)."""
        return self._gravity_torques(q, self._links)

    def payload_torques(self, q: np.ndarray) -> np.ndarray:
        """The part of :meth:`torques` due to the payload: proportional to its mass."""
        return self.torques(q) - self.link_torques(q)

    def payload_torque_share(self, q: np.ndarray) -> np.ndarray:
        """Per joint, the payload's share rms(payload) / (rms(links) + rms(payload)) of the
        torque over poses ``q`` (n, N); NaN where a joint carries no torque (below 1e-9 of
        the largest joint's). Near 1, an error in the stated payload mass scales the torque
        and so the fitted compliance: only the product c_i x mass is identified."""
        links = np.sqrt(np.mean(self.link_torques(np.atleast_2d(q)) ** 2, axis=0))
        payload = np.sqrt(np.mean(self.payload_torques(np.atleast_2d(q)) ** 2, axis=0))
        total = links + payload
        share = np.full(self.n_joints, np.nan)
        carried = total > 1e-9 * total.max(initial=0.0)
        share[carried] = payload[carried] / total[carried]
        return share

    def torque_derivatives(self, q: np.ndarray) -> np.ndarray:
        """d tau_i / d q_j for ``q`` (N,) or (n, N): (N, N) or (n, N, N)."""
        full = self._per_pose(q, self._total, self._total_data,
                              pin.computeGeneralizedGravityDerivatives, (self._total.nv,) * 2)
        derivatives = -full[:, self._v_index][:, :, self._v_index]
        return derivatives[0] if np.ndim(q) == 1 else derivatives

    def _full_configurations(self, q) -> np.ndarray:
        """The model's configurations (n, nq) of chain joint values ``q`` (N,) or (n, N), the
        other joints at their neutral value."""
        q = np.asarray(q, dtype=float)
        if q.shape[-1:] != (self.n_joints,) or q.ndim > 2:
            raise InputError(f"joint values must have shape ({self.n_joints},) or "
                             f"(n, {self.n_joints}), got {q.shape}")
        poses = q.reshape(-1, self.n_joints)
        full = np.tile(self._neutral, (len(poses), 1))
        full[:, self._q_index] = poses
        return full

    def _gravity_torques(self, q, model: pin.Model) -> np.ndarray:
        """The chain's entries of tau = -g(q) of ``model``, (N,) or (n, N) as ``q``: all poses
        in one call of Pinocchio's batched RNEA (zero velocity and acceleration: g(q)), on
        one thread (a third faster than a call per pose)."""
        full = self._full_configurations(q)
        pool = self._pools.get(id(model))
        if pool is None:
            pool = self._pools[id(model)] = pin.ModelPool(model, 1)
        still = np.zeros((model.nv, len(full)), order="F")
        g = pin.rneaInParallel(1, pool, np.asfortranarray(full.T), still, still)
        torques = -np.reshape(g, (model.nv, len(full)))[self._v_index].T  # one pose: (nv,)
        return torques[0] if np.ndim(q) == 1 else torques

    def _per_pose(self, q, model, data, evaluate, shape) -> np.ndarray:
        """``evaluate(model, data, q_full)`` of every pose (n, *shape), the other joints at
        their neutral value, copied into one preallocated array (a quarter faster than
        stacking)."""
        full = self._full_configurations(q)
        out = np.empty((len(full), *shape))
        for k, row in enumerate(full):
            out[k] = evaluate(model, data, row)
        return out


_CACHE_SIZE = 8  # torque arrays kept by GravityTorques.torques
