"""The calibration problem: parameters (chain + joint compliances + marker offsets),
measurements, and the residuals r = measured - computed (Eq. 4.14-4.18) with their analytic
Jacobian, for all poses at once (no Python loop over poses).

With joint compliance (issue #12) the kinematics is evaluated at the deflected joints
q_eff = q + C tau(q_eff) (``calibkit.dynamics``; tau from the nominal URDF's inertials and the
stated payload, never from the calibrated geometry, so q_eff does not depend on the geometric
parameters). The geometric columns are those of the kinematics at q_eff, and the compliance
columns J_joints(q_eff) d q_eff / d c, with the same marker lever arms as the geometric ones.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from calibkit.dynamics.compliance_parameters import compliance_parameters
from calibkit.dynamics.deflection import (
    Deflection,
    TorqueModel,
    deflect,
    deflection_jacobians_with_inertials,
)
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.payload_rows import RowGravity
from calibkit.dynamics.row_payloads import RowPayloads
from calibkit.geometry import jlog3_batch, log3_batch
from calibkit.identification.kinematic_jacobian import KinematicJacobian, TipKinematics
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.joint_gains import JointGains, gain_table
from calibkit.model.parameters import MotionKind, Parameter, ParameterTable, Quantity

COMPLIANCE_LINK = "compliance"  # the ``link`` of the compliance parameters c1..cN
LINK_INERTIAL_LINK = "link inertial"  # the ``link`` of the links' gravity parameters


@dataclass(frozen=True, eq=False)
class ParameterSpace:
    """The chain's geometric parameters, then (with a gravity model) the joint compliances
    c1..cN of every chain joint (and, with several payloads, each body's gravity
    parameters), then (with ``joint_gains``) the joint gains gain1..gainN, then three offsets
    (in frame L, m) per marker.

    ``gravity`` gives the torques of the compliance model; None: no compliance parameters
    (the space of a geometric model, as before issue #12).
    """

    chain: KinematicChain
    table: ParameterTable
    marker_ids: tuple[int, ...]
    gravity: GravityTorques | None = None
    # the payloads of the data (two or more): the space then carries the links' gravity
    # parameters (mass1, mcx1, mcy1, mcz1, ...) after the compliances (since 0.2.25); None:
    # one payload, the URDF's inertials
    payloads: RowPayloads | None = None
    # each joint's gain k (the joint moves (1 + k) q for commanded q: since 0.2.26)
    joint_gains: bool = False

    @classmethod
    def build(cls, chain: KinematicChain, marker_ids: tuple[int, ...] = (),
              gravity: GravityTorques | None = None,
              payloads: RowPayloads | None = None,
              link_inertials: bool | None = None,
              joint_gains: bool = False) -> ParameterSpace:
        """The space of ``chain``: its parameters, c1..cN when ``gravity`` is given (and
        each chain body's mass and first moment when ``payloads`` holds two or more
        payloads, or any with ``link_inertials`` True: a subset of such data), gain1..gainN
        with ``joint_gains``, then three offsets per marker."""
        if gravity is not None and tuple(gravity.joints.names) != tuple(chain.joint_names):
            raise ValueError(f"the gravity model's joints {gravity.joints.names} are not the "
                             f"chain's {chain.joint_names}")
        wanted = payloads is not None and (payloads.n_payloads >= 2 if link_inertials is None
                                           else link_inertials and len(payloads) > 0)
        if gravity is None or not wanted:
            payloads = None
        compliances = () if gravity is None else compliance_table(chain)
        scales = () if payloads is None or gravity is None else link_inertial_table(
            chain, gravity.gravity_parameters())
        markers = tuple(
            Parameter(f"marker{k}_{axis_name}", MotionKind.TRANSLATION, axis, 0.0, f"marker{k}")
            for k in marker_ids for axis, axis_name in enumerate("xyz"))
        gains = gain_table(chain) if joint_gains else ()
        return cls(chain, ParameterTable(chain.table.parameters + compliances + scales + gains
                                         + markers), tuple(marker_ids), gravity, payloads,
                   bool(joint_gains))

    @property
    def n_chain(self) -> int:
        """The number of geometric (chain) parameters, first in the table."""
        return len(self.chain.table)

    @property
    def n_compliance(self) -> int:
        """The number of compliance parameters (N with a gravity model, else 0)."""
        return 0 if self.gravity is None else self.chain.n_joints

    @property
    def has_compliance(self) -> bool:
        """Whether the space carries the compliances c1..cN."""
        return self.gravity is not None

    @property
    def compliance_indices(self) -> np.ndarray:
        """Table indices of c1..cN (empty without compliance)."""
        return np.arange(self.n_chain, self.n_chain + self.n_compliance)

    @property
    def n_link_inertial(self) -> int:
        """The number of the links' gravity parameters (4N with two or more payloads, each
        chain body's mass and first moment, else 0)."""
        return 0 if self.payloads is None else 4 * self.chain.n_joints

    @property
    def link_inertial_indices(self) -> np.ndarray:
        """Table indices of mass1, mcx1, mcy1, mcz1, mass2, ... (empty without them)."""
        start = self.n_chain + self.n_compliance
        return np.arange(start, start + self.n_link_inertial)

    @property
    def n_gain(self) -> int:
        """The number of joint gains (N with ``joint_gains``, else 0)."""
        return self.chain.n_joints if self.joint_gains else 0

    @property
    def gain_indices(self) -> np.ndarray:
        """Table indices of gain1..gainN (empty without them)."""
        start = self.n_chain + self.n_compliance + self.n_link_inertial
        return np.arange(start, start + self.n_gain)

    @property
    def marker_start(self) -> int:
        """Table index of the first marker offset."""
        return self.n_chain + self.n_compliance + self.n_link_inertial + self.n_gain

    @property
    def moves_joints(self) -> bool:
        """Whether parameters besides the chain's change the joints the kinematics sees
        (compliances, joint gains): their columns are J_joints d q_eff / d p."""
        return self.gravity is not None or self.joint_gains

    def chain_values(self, values: np.ndarray) -> np.ndarray:
        """The chain's geometric parameters (m, rad) of a vector of this space."""
        return np.asarray(values[: self.n_chain])

    def structure_values(self, values: np.ndarray) -> np.ndarray:
        """``values`` with the chain's parameters at their nominal values (compliances and
        marker offsets kept): where a model's identifiable set is found. Off the nominal the
        exact redundancies of parallel and coaxial axes (theta6 and thetaL, d6 and dL) are
        near ones, which a structure found there would free: a start 2 mrad off in alphaL
        (a previous calibration's) freed thetaL, and theta6 ran to 1.2 rad (review r223)."""
        at = np.array(values, dtype=float)
        at[: self.n_chain] = self.table.nominal()[: self.n_chain]
        return at

    def compliance_values(self, values: np.ndarray) -> np.ndarray:
        """c1..cN (rad/Nm, m/N); zeros without compliance parameters."""
        if self.gravity is None:
            return np.zeros(self.chain.n_joints)
        return np.asarray(values[self.n_chain:self.n_chain + self.n_compliance], dtype=float)

    def gain_values(self, values: np.ndarray) -> np.ndarray:
        """The joint gains gain1..gainN (dimensionless); zeros without them."""
        if not self.joint_gains:
            return np.zeros(self.chain.n_joints)
        return np.asarray(values[self.gain_indices], dtype=float)

    def moved_joints(self, values: np.ndarray, q: np.ndarray) -> np.ndarray:
        """The joints (rad, m) commanded ``q`` moves to under the gains of ``values``
        ((1 + k) q; ``q`` itself without gains)."""
        if not self.joint_gains:
            return q
        return JointGains(self.gain_values(values)).moved(q)

    def link_inertial_values(self, values: np.ndarray) -> np.ndarray | None:
        """Each chain body's (mass kg, first moment kg m in its joint's frame), (N, 4); None
        without them."""
        if self.payloads is None:
            return None
        return np.asarray(values[self.link_inertial_indices], dtype=float).reshape(-1, 4)

    def torque_model(self, values: np.ndarray | None = None,
                     payloads: RowPayloads | None = None) -> TorqueModel:
        """The gravity torques of the links' gravity parameters in ``values`` (None, or a
        space without them: the gravity model's), each row under its payload of
        ``payloads`` (where given; else the gravity model's own)."""
        if self.gravity is None:
            raise ValueError("the space has no gravity model (compliance)")
        inertials = None if values is None else self.link_inertial_values(values)
        gravity = self.gravity if inertials is None else self.gravity.with_link_inertials(
            inertials)
        if payloads is None:
            return gravity
        return RowGravity(gravity, payloads)

    def marker_offsets(self, values: np.ndarray) -> np.ndarray:
        """(K, 3) marker positions in frame L, m."""
        return np.asarray(values[self.marker_start:]).reshape(len(self.marker_ids), 3)


def link_inertial_table(chain: KinematicChain, nominal: np.ndarray | None = None
                        ) -> tuple[Parameter, ...]:
    """Each chain body's gravity parameters: mass{k} (kg) and mcx{k}, mcy{k}, mcz{k} (its
    first moment m c, kg m, in joint k's frame), ``nominal`` (N, 4) the URDF's (None: 0):
    the body of joint k is the links it moves up to the next joint, with what is fixed to
    them."""
    values = np.zeros((chain.n_joints, 4)) if nominal is None else np.asarray(nominal)
    out = []
    for k in range(chain.n_joints):
        out.append(Parameter(f"mass{k + 1}", MotionKind.TRANSLATION, 2, float(values[k, 0]),
                             LINK_INERTIAL_LINK, Quantity.MASS))
        out += [Parameter(f"mc{axis}{k + 1}", MotionKind.TRANSLATION, a, float(values[k, a + 1]),
                          LINK_INERTIAL_LINK, Quantity.FIRST_MOMENT)
                for a, axis in enumerate("xyz")]
    return tuple(out)


def compliance_table(chain: KinematicChain) -> tuple[Parameter, ...]:
    """The compliance parameters c1..cN of ``chain``'s joints, nominally 0: each has its
    joint's motion (rotation or translation about z) and a compliance quantity."""
    out = []
    for parameter in compliance_parameters(chain):
        revolute = parameter.joint_type is JointType.REVOLUTE
        out.append(Parameter(parameter.name,
                             MotionKind.ROTATION if revolute else MotionKind.TRANSLATION, 2,
                             0.0, COMPLIANCE_LINK,
                             Quantity.ROTARY_COMPLIANCE if revolute
                             else Quantity.LINEAR_COMPLIANCE))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class Prediction:
    """Computed measurements of n poses for one parameter vector, reference frame, SI units.

    ``d_position[i, k, :, c]`` and ``d_orientation[i, :, c]`` are the derivatives of marker k's
    position and of the rotation vector (R(p + dp) = exp(omega) R(p)) with respect to parameter
    ``columns[c]`` (every parameter of the space unless columns were chosen); None unless the
    Jacobian was asked for.
    """

    positions: np.ndarray  # (n, K, 3) m
    rotations: np.ndarray  # (n, 3, 3)
    d_position: np.ndarray | None = None  # (n, K, 3, c)
    d_orientation: np.ndarray | None = None  # (n, 3, c)


def orientation_errors(rotations_measured: np.ndarray,
                       rotations_computed: np.ndarray) -> np.ndarray:
    """u*alpha per pose (n, 3), R_meas = Rot(u, alpha) R_calc (Eq. 4.16-4.17), rad."""
    return log3_batch(rotations_measured @ np.swapaxes(rotations_computed, 1, 2))


# poses per block of :meth:`CalibrationProblem.weighted_blocks`
BLOCK_POSES = 2048


class CalibrationProblem:
    """Residuals and Jacobian of ``measurements`` for any parameter vector of ``space``.

    Residual rows per pose: [dp (3); u*alpha (3)] for full poses, [dp_k (3)] per marker for
    positions. ``weights`` are 1/sigma per row (Eq. 4.30); the weighted residuals are taken
    along the axes the sigmas are stated for (``MeasurementSet.sigma_axes``: a tracker's,
    when the data were registered into the robot frame).
    """

    def __init__(self, space: ParameterSpace, measurements: MeasurementSet) -> None:
        if measurements.kind is MeasurementKind.POSITION and \
                tuple(measurements.marker_ids) != space.marker_ids:
            raise ValueError(f"markers {measurements.marker_ids} vs space {space.marker_ids}")
        self.space = space
        self.measurements = measurements
        # the rows of a marker not seen hold no measurement: their residual and Jacobian
        # rows are zero (:meth:`_residuals`), as if left out (None: every row holds one)
        self._seen_rows = None if measurements.seen is None else measurements.seen_rows()
        self.weights = 1.0 / measurements.sigma_rows().ravel()
        # weighted residuals are taken along the sigmas' axes (MeasurementSet.sigma_axes):
        # each 3-vector of the error (a position, an orientation error u*alpha) turned by A^T
        axes = measurements.sigma_axes
        self._sigma_axes = None if axes is None or np.allclose(axes, np.eye(3), rtol=0.0,
                                                                atol=1e-15) else axes
        self._kinematics = KinematicJacobian(space.chain)
        # each row's payload where the data state them (MeasurementSet.payloads)
        self._payloads = measurements.payloads if space.gravity is not None else None
        self._row_gravity: dict[tuple, RowGravity] = {}
        self._deflections: dict[tuple, tuple] = {}
        self._torque_rms: np.ndarray | None = None
        # where a deflection of all poses starts when none is cached (with_gravity's)
        self._deflection_start: np.ndarray | None = None
        # the compliance columns' units where they are another problem's (with_gravity's)
        self._column_torque_rms: np.ndarray | None = None

    def with_gravity(self, gravity: GravityTorques) -> CalibrationProblem:
        """This problem with the compliances' torques of ``gravity`` (the same robot and
        set-up, its links placed elsewhere: :meth:`GravityTorques.placed_at`): the same data,
        weights and kinematics, the deflections computed anew, each starting from this
        problem's last one of all poses (a thousandth away: fewer fixed-point steps). The
        compliance columns keep this problem's units (:meth:`column_torque_rms`), so that a
        Jacobian of this problem is one of the copy's; :meth:`torque_rms` is the copy's
        own."""
        if self.space.gravity is None or gravity is None:
            raise ValueError("with_gravity changes the torques of a space with compliances")
        copy = object.__new__(CalibrationProblem)
        copy.__dict__.update(self.__dict__)
        copy.space = replace(self.space, gravity=gravity)
        copy._deflections, copy._torque_rms, copy._row_gravity = {}, None, {}
        copy._column_torque_rms = self.column_torque_rms()
        every = [d for (*_, first, stop, _), (d, *_) in self._deflections.items()
                 if (first, stop) == (None, None)]
        copy._deflection_start = every[-1].q_effective if every else self._deflection_start
        return copy

    def deflection(self, values: np.ndarray, poses: slice = slice(None)) -> Deflection | None:
        """The deflected joints of the poses ``poses`` for the compliances in ``values``
        (None without compliance parameters)."""
        if self.space.gravity is None:
            return None
        return self._deflection(values, poses, False)[0]

    def torque_model(self, values: np.ndarray | None, poses: slice = slice(None)
                     ) -> TorqueModel:
        """The gravity torques of the poses ``poses`` at the links' gravity parameters of
        ``values`` (None: the URDF's links), each pose under its own payload where the data
        state one."""
        if self._payloads is None:
            return self.space.torque_model(values)
        if self.space.gravity is None:
            raise ValueError("the space has no gravity model (compliance)")
        key = (poses.start, poses.stop)
        rows = self._row_gravity.get(key)
        if rows is None:  # each payload's model made once per problem, shared by the blocks
            every = self._row_gravity.get((None, None))
            if every is None:
                every = self._row_gravity[(None, None)] = RowGravity(self.space.gravity,
                                                                     self._payloads)
            rows = self._row_gravity[key] = every.rows(poses)
        inertials = None if values is None else self.space.link_inertial_values(values)
        return rows if inertials is None else rows.with_link_inertials(inertials)

    def column_torque_rms(self) -> np.ndarray:
        """The torque RMS the compliance columns are scaled by (the solver's units,
        :func:`~calibkit.identification.solvers.unit_scale`): :meth:`torque_rms`, or that of
        the problem this one was copied from (:meth:`with_gravity`)."""
        return self.torque_rms() if self._column_torque_rms is None else \
            self._column_torque_rms

    def torque_rms(self) -> np.ndarray:
        """RMS of each joint's gravity torque over the poses at the commanded joints (Nm or
        N; zeros without compliance): the size of the compliance columns."""
        if self._torque_rms is None:
            if self.space.gravity is None:
                self._torque_rms = np.zeros(self.space.chain.n_joints)
            else:
                torques = self.torque_model(None).torques(self.measurements.joints)
                self._torque_rms = np.sqrt(np.mean(np.atleast_2d(torques) ** 2, axis=0))
        return self._torque_rms

    def _deflection(self, values: np.ndarray, poses: slice, derivatives: bool):
        """(Deflection, d q_eff / d (c, p) or None, d q_eff / d q_moved or None) of
        ``poses`` for the compliances (and the links' gravity parameters p) of ``values``,
        the joints moved by its gains first ((1 + k) q), the last few cached (the solver
        asks for the same compliances again, and geometric steps do not change them). The
        derivatives are (n, N, N) with respect to c1..cN, and (n, N, 5N) with p (4 per body)
        after them where the space has them; d q_eff / d q_moved (n, N, N) with joint
        gains."""
        space = self.space
        if space.gravity is None:
            raise ValueError("deflections need the space's gravity model (compliance)")
        compliance = space.compliance_values(values)
        inertials = space.link_inertial_values(values)
        gains = space.gain_values(values) if space.joint_gains else None
        key = (compliance.tobytes(), None if inertials is None else inertials.tobytes(),
               None if gains is None else gains.tobytes(), poses.start, poses.stop,
               derivatives)
        cached = self._deflections.get(key)
        if cached is not None:
            return cached
        gravity = self.torque_model(values, poses)
        q = space.moved_joints(values, self.measurements.joints[poses])
        d_dq = None
        if not np.any(compliance):  # nominal: q_eff = q, d q_eff / d c = diag(tau(q))
            torques = gravity.torques(np.atleast_2d(q))
            result = Deflection(q, q.copy(), torques, gravity.setup.form, 1, 0.0)
            d_dc = np.eye(len(compliance)) * torques[:, None, :] if derivatives else None
            if d_dc is not None and inertials is not None:  # d q_eff / d p = C Y = 0
                d_dc = np.concatenate([d_dc, np.zeros((len(q), len(compliance),
                                                       inertials.size))], axis=2)
            if derivatives and gains is not None:
                d_dq = np.broadcast_to(np.eye(len(compliance)), (len(q),) + (len(gains),) * 2)
        else:
            # start from the deflection of the same poses at the last compliances asked for
            near = [d.q_effective for (*_, first, stop, _), (d, *_)
                    in self._deflections.items() if (first, stop) == (poses.start, poses.stop)]
            if not near and self._deflection_start is not None:
                near = [self._deflection_start[poses]]
            result = deflect(gravity, q, compliance, start=near[-1] if near else None)
            d_dc = None
            if derivatives:
                d_dc, d_dq, d_dp = deflection_jacobians_with_inertials(
                    gravity, result, compliance, inertials is not None)
                if d_dp is not None:
                    d_dc = np.concatenate([d_dc, d_dp], axis=2)
                if gains is None:
                    d_dq = None
        if len(self._deflections) >= 4:
            self._deflections.pop(next(iter(self._deflections)))
        self._deflections[key] = (result, d_dc, d_dq)
        return result, d_dc, d_dq

    def _moved_joints(self, values: np.ndarray, poses: slice, derivatives: bool
                      ) -> tuple[np.ndarray, np.ndarray | None]:
        """(the joints the kinematics sees (n, N), their derivatives (n, N, c) with respect to
        the space's parameters after the chain's and before the markers: compliances, the
        links' gravity parameters, joint gains, in table order; None unless
        ``derivatives``) of ``poses``: the commanded joints moved by the gains, then
        deflected."""
        space = self.space
        q = self.measurements.joints[poses]
        if space.gravity is None:  # gains alone: q_eff = (1 + k) q, d q_eff / d k = diag(q)
            moved = space.moved_joints(values, q)
            return moved, q[:, :, None] * np.eye(q.shape[1]) if derivatives else None
        deflection, d_dc, d_dq = self._deflection(values, poses, derivatives)
        if not derivatives or not space.joint_gains:
            return deflection.q_effective, d_dc
        # d q_eff / d k = d q_eff / d q_moved diag(q)
        return deflection.q_effective, np.concatenate([d_dc, d_dq * q[:, None, :]], axis=2)

    @property
    def n_rows(self) -> int:
        """Residual rows: 6 per pose, or 3 per marker and pose (a marker not seen keeps its
        rows, at zero)."""
        return len(self.measurements) * self.measurements.rows_per_pose

    @property
    def n_equations(self) -> int:
        """The residual rows that hold a measurement (:attr:`n_rows` less those of the
        markers not seen): what degrees of freedom count."""
        return self.measurements.n_equations

    def seen_rows(self) -> np.ndarray:
        """(n_rows,) booleans: which residual rows hold a measurement."""
        if self._seen_rows is None:
            return np.ones(self.n_rows, dtype=bool)
        return self._seen_rows.ravel()

    def predict(self, values: np.ndarray, jacobian: bool = False,
                columns: np.ndarray | None = None) -> Prediction:
        """Computed positions and rotations and, if asked, their derivatives with respect to
        the parameters ``columns`` (indices into the space's table; default all)."""
        return self._predict(values, jacobian, columns, slice(None))[0]

    def _predict(self, values, jacobian, columns,
                 poses: slice) -> tuple[Prediction, np.ndarray | None]:
        """The prediction for the poses ``poses`` and, with the Jacobian, one buffer
        (n, rows_per_pose, c) that holds d_position (and, for pose data, d_orientation) in
        residual row order."""
        space = self.space
        n_chain = space.n_chain
        columns = np.arange(len(space.table)) if columns is None else \
            np.asarray(columns, dtype=int)
        chain_columns = columns[columns < n_chain]
        joint_columns = columns[(columns >= n_chain) & (columns < space.marker_start)]
        self._kinematics.set_values(space.chain_values(values))
        q = self.measurements.joints[poses]
        d_joints = None
        if space.moves_joints:
            q, d_joints = self._moved_joints(values, poses, jacobian and len(joint_columns) > 0)
        tip = self._kinematics.evaluate(q, chain_columns, jacobian,
                                        joints=d_joints is not None)
        if d_joints is not None:  # J_joints(q_eff) d q_eff / d (c, p, k)
            if tip.jacobian is None or tip.joint_jacobian is None:
                raise ValueError("the joint Jacobian was not evaluated")
            j_compliance = tip.joint_jacobian @ d_joints[:, :, joint_columns - n_chain]
            tip = TipKinematics(tip.positions, tip.rotations,
                                    np.concatenate([tip.jacobian, j_compliance], axis=2))
        pose = self.measurements.kind is MeasurementKind.POSE
        if pose:
            positions = tip.positions[:, None, :]
        else:
            offsets_world = tip.rotations @ space.marker_offsets(values).T  # (n, 3, K)
            positions = tip.positions[:, None, :] + np.swapaxes(offsets_world, 1, 2)
        if tip.jacobian is None:
            return Prediction(positions, tip.rotations), None
        n, k_markers = positions.shape[:2]
        # the columns that move frame L (geometric, then compliance: j_tip's order)
        in_chain = np.concatenate([np.flatnonzero(columns < n_chain), np.flatnonzero(
            (columns >= n_chain) & (columns < space.marker_start))])
        j_tip = tip.jacobian
        if pose:
            if len(in_chain) == len(columns) and np.array_equal(
                    in_chain, np.arange(len(columns))):
                buffer = j_tip
            else:
                buffer = np.zeros((n, 6, len(columns)))
                buffer[:, :, in_chain] = j_tip
            d_position = buffer[:, None, :3, :]
            d_orientation = buffer[:, 3:, :]
            return Prediction(positions, tip.rotations, d_position, d_orientation), buffer
        d_orientation = np.zeros((n, 3, len(columns)))
        d_orientation[:, :, in_chain] = j_tip[:, 3:, :]
        buffer = np.zeros((n, 3 * k_markers, len(columns)))
        d_position = buffer.reshape(n, k_markers, 3, len(columns))
        j_position, j_orientation = j_tip[:, :3, :], j_tip[:, 3:, :]
        for k in range(k_markers):
            # p_k = p_L + R_L m_k: d p_k = d p_L + omega x (R_L m_k) = d p_L - (R_L m_k) x omega
            lever = offsets_world[:, :, k, None]  # (n, 3, 1)
            block = d_position[:, k]
            block[:, :, in_chain] = j_position
            block[:, 0, in_chain] -= lever[:, 1] * j_orientation[:, 2] - \
                lever[:, 2] * j_orientation[:, 1]
            block[:, 1, in_chain] -= lever[:, 2] * j_orientation[:, 0] - \
                lever[:, 0] * j_orientation[:, 2]
            block[:, 2, in_chain] -= lever[:, 0] * j_orientation[:, 1] - \
                lever[:, 1] * j_orientation[:, 0]
            start = space.marker_start + 3 * k
            for axis in range(3):  # d p_k / d m_k[axis] = R_L e_axis
                hit = np.flatnonzero(columns == start + axis)
                if len(hit):
                    block[:, :, hit[0]] = tip.rotations[:, :, axis]
        return Prediction(positions, tip.rotations, d_position, d_orientation), buffer

    def _residuals(self, values, jacobian, columns, poses: slice, row_weights=None,
                   at_model: bool = False):
        """Residuals of the poses ``poses`` and their Jacobian, both multiplied row-wise by
        ``row_weights`` (those rows' weights) if given; ``at_model``: the Jacobian of
        measurements that equal the model's prediction (orientation rows without the Jlog3
        of the residual: a design's, whose placeholder rotations are not measurements)."""
        m = self.measurements
        prediction, buffer = self._predict(values, jacobian, columns, poses)
        position_error = m.positions[poses] - prediction.positions  # (n, K, 3)
        if m.kind is MeasurementKind.POSE:
            orientation = orientation_errors(m.pose_rotations()[poses], prediction.rotations)
            r = np.concatenate([position_error[:, 0, :], orientation], axis=1).ravel()
        else:
            r = position_error.reshape(-1)
        unseen = None if self._seen_rows is None else ~self._seen_rows[poses].ravel()
        if unseen is not None:
            r[unseen] = 0.0  # no measurement (NaN): no residual
        axes = self._sigma_axes if row_weights is not None else None
        if axes is not None:
            r = (r.reshape(-1, 3) @ axes).ravel()  # each row vector v -> A^T v
        if row_weights is not None:
            r *= row_weights
        if buffer is None:
            return r, None
        # the buffer is ours (a fresh array): the residual Jacobian is built in place
        if m.kind is MeasurementKind.POSE and not at_model:
            # R_meas R^T exp(-omega): d log = -Jlog3(log) omega
            buffer[:, 3:, :] = jlog3_batch(orientation) @ buffer[:, 3:, :]
        jac = buffer.reshape(len(r), -1)
        if unseen is not None:
            jac[unseen] = 0.0
        if axes is not None:
            jac = np.einsum("ji,bjc->bic", axes, jac.reshape(-1, 3, jac.shape[1])).reshape(
                len(r), -1)
        if row_weights is None:
            np.negative(jac, out=jac)
        else:
            np.multiply(jac, -row_weights[:, None], out=jac)
        return r, jac

    def residuals(self, values: np.ndarray, jacobian: bool = False,
                  columns: np.ndarray | None = None, at_model: bool = False):
        """Unweighted residual vector (m,) and, if asked, its Jacobian (m, c) with respect to
        the parameters ``columns`` (default all); ``at_model``: the Jacobian of measurements
        that equal the model's prediction (as :meth:`design_jacobian`, unweighted)."""
        return self._residuals(values, jacobian, columns, slice(None), at_model=at_model)

    def weighted(self, values: np.ndarray, jacobian: bool = False,
                 columns: np.ndarray | None = None):
        """Residuals and Jacobian (columns ``columns``, default all) divided row-wise by
        sigma."""
        return self._residuals(values, jacobian, columns, slice(None), self.weights)

    def design_jacobian(self, values: np.ndarray, columns: np.ndarray | None = None
                        ) -> np.ndarray:
        """The weighted Jacobian (columns ``columns``, default all) of measurements that
        equal the model's prediction at ``values``: what a design (pose selection, its
        observability indices and bounds) weighs before anything is measured. The
        measurements' own rotations do not enter it: a design's candidates carry identity
        rotations as placeholders, and the Jlog3 of log(R^T) they gave made the orientation
        rows up to 1.4 times too large (O1 of a UR5 design 8 % high)."""
        _, jac = self._residuals(values, True, columns, slice(None), self.weights,
                                 at_model=True)
        return jac

    def weighted_blocks(self, values: np.ndarray, columns: np.ndarray | None = None,
                        block_poses: int = BLOCK_POSES):
        """:meth:`weighted` with the Jacobian, ``block_poses`` poses at a time: yields (the
        rows as a slice, residuals, Jacobian) so that a large problem never holds its whole
        Jacobian."""
        rows_per_pose = self.measurements.rows_per_pose
        for first in range(0, len(self.measurements), block_poses):
            poses = slice(first, first + block_poses)
            rows = slice(first * rows_per_pose, (first + block_poses) * rows_per_pose)
            r, jac = self._residuals(values, True, columns, poses, self.weights[rows])
            yield rows, r, jac
