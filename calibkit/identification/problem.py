"""The calibration problem: parameters (chain + marker offsets), measurements, and the
residuals r = measured - computed (Eq. 4.14-4.18) with their analytic Jacobian."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.identification.kinematic_jacobian import KinematicJacobian
from calibkit.measurements import MeasurementKind, MeasurementSet
from calibkit.model.chain import KinematicChain
from calibkit.model.parameters import MotionKind, Parameter, ParameterTable


@dataclass(frozen=True, eq=False)
class ParameterSpace:
    """The chain's parameters followed by three offsets (in frame L, m) per marker."""

    chain: KinematicChain
    table: ParameterTable
    marker_ids: tuple[int, ...]

    @classmethod
    def build(cls, chain: KinematicChain, marker_ids: tuple[int, ...] = ()) -> ParameterSpace:
        markers = tuple(
            Parameter(f"marker{k}_{axis_name}", MotionKind.TRANSLATION, axis, 0.0, f"marker{k}")
            for k in marker_ids for axis, axis_name in enumerate("xyz"))
        return cls(chain, ParameterTable(chain.table.parameters + markers), tuple(marker_ids))

    @property
    def n_chain(self) -> int:
        return len(self.chain.table)

    def chain_values(self, values: np.ndarray) -> np.ndarray:
        return np.asarray(values[: self.n_chain])

    def marker_offsets(self, values: np.ndarray) -> np.ndarray:
        """(K, 3) marker positions in frame L, m."""
        return np.asarray(values[self.n_chain:]).reshape(len(self.marker_ids), 3)


def orientation_errors(rotations_measured: np.ndarray, rotations_computed: np.ndarray):
    """u*alpha per pose (n, 3), R_meas = Rot(u, alpha) R_calc (Eq. 4.16-4.17), rad."""
    return np.array([pin.log3(m @ c.T) for m, c in zip(rotations_measured, rotations_computed)])


class CalibrationProblem:
    """Residuals and Jacobian of ``measurements`` for any parameter vector of ``space``.

    Residual rows per pose: [dp (3); u*alpha (3)] for full poses, [dp_k (3)] per marker for
    positions. ``weights`` are 1/sigma per row (Eq. 4.30).
    """

    def __init__(self, space: ParameterSpace, measurements: MeasurementSet) -> None:
        if measurements.kind is MeasurementKind.POSITION and \
                tuple(measurements.marker_ids) != space.marker_ids:
            raise ValueError(f"markers {measurements.marker_ids} vs space {space.marker_ids}")
        self.space = space
        self.measurements = measurements
        self.weights = 1.0 / measurements.sigma_rows().ravel()
        self._kinematics = KinematicJacobian(space.chain)

    @property
    def n_rows(self) -> int:
        return len(self.measurements) * self.measurements.rows_per_pose

    def predict(self, values: np.ndarray, jacobian: bool = False):
        """Computed positions (n, K, 3), rotations (n, 3, 3) and, if asked, d positions and
        d orientation w.r.t. all parameters: (n, K, 3, P), (n, 3, P)."""
        space = self.space
        self._kinematics.set_values(space.chain_values(values))
        tip = self._kinematics.evaluate(self.measurements.joints)
        if self.measurements.kind is MeasurementKind.POSE:
            positions = tip.positions[:, None, :]
            offsets_world = np.zeros((len(positions), 1, 3))
        else:
            offsets = space.marker_offsets(values)
            offsets_world = np.einsum("nij,kj->nki", tip.rotations, offsets)
            positions = tip.positions[:, None, :] + offsets_world
        if not jacobian:
            return positions, tip.rotations, None, None
        n, k_markers = positions.shape[:2]
        n_params = len(space.table)
        d_position = np.zeros((n, k_markers, 3, n_params))
        d_orientation = np.zeros((n, 3, n_params))
        j_position, j_orientation = tip.jacobian[:, :3, :], tip.jacobian[:, 3:, :]
        d_orientation[:, :, : space.n_chain] = j_orientation
        for k in range(k_markers):
            # p_k = p_L + R_L m_k: d p_k = d p_L + omega x (R_L m_k)
            lever = offsets_world[:, k, :]
            d_position[:, k, :, : space.n_chain] = j_position - np.cross(
                lever[:, :, None], j_orientation, axisa=1, axisb=1, axisc=1)
            if self.measurements.kind is MeasurementKind.POSITION:
                start = space.n_chain + 3 * k
                d_position[:, k, :, start:start + 3] = tip.rotations
        return positions, tip.rotations, d_position, d_orientation

    def residuals(self, values: np.ndarray, jacobian: bool = False):
        """Unweighted residual vector (m,) and, if asked, its Jacobian (m, P)."""
        m = self.measurements
        positions, rotations, d_position, d_orientation = self.predict(values, jacobian)
        position_error = m.positions - positions  # (n, K, 3)
        if m.kind is MeasurementKind.POSE:
            orientation = orientation_errors(m.pose_rotations(), rotations)
            r = np.hstack([position_error[:, 0, :], orientation]).ravel()
        else:
            r = position_error.reshape(-1)
        if not jacobian:
            return r, None
        if m.kind is MeasurementKind.POSE:
            measured_rotations = m.pose_rotations()
            errors = [measured_rotations[i] @ rotations[i].T for i in range(len(m))]
            jlog = np.array([pin.Jlog3(e) for e in errors])
            d_rotation_error = -np.einsum("nij,njp->nip", jlog, d_orientation)
            jac = np.concatenate([-d_position[:, 0], d_rotation_error], axis=1)
        else:
            jac = -d_position
        return r, jac.reshape(len(r), -1)

    def weighted(self, values: np.ndarray, jacobian: bool = False):
        """Residuals and Jacobian divided row-wise by sigma."""
        r, jac = self.residuals(values, jacobian)
        w = self.weights
        return r * w, (None if jac is None else jac * w[:, None])
