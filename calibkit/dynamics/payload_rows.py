"""Gravity torques of poses measured with different payloads: each row of a data set under
its own payload (mass and centre of mass in the tip frame), the rest of the set-up (gravity,
links and their gravity parameters, deflection solver) shared. Two or more payloads give each
compliance two torque patterns, which tell the compliance from an error of the URDF's link
masses (the links' gravity parameters, :meth:`GravityTorques.with_link_inertials`;
since 0.2.25).

The rows are grouped by payload (a calibration has a few sessions, each at one payload),
and each group's torques come from a :class:`GravityTorques` under that payload, so a data
set at one payload costs what it did.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.row_payloads import RowPayloads
from calibkit.dynamics.setup import ComplianceSetup


class RowGravity:
    """The torques of ``gravity`` (its links and their gravity parameters, gravity, solver) with
    row i of every joint array under ``payloads``' payload i: ``torques(q)`` takes exactly
    ``len(payloads)`` rows. What :func:`~calibkit.dynamics.deflection.deflect` and
    :func:`~calibkit.dynamics.deflection.deflection_jacobians` need of a torque model."""

    def __init__(self, gravity: GravityTorques, payloads: RowPayloads,
                 _models: list[GravityTorques] | None = None) -> None:
        self.base = gravity
        self.payloads = payloads
        distinct, self._index = payloads.sessions()
        self._groups = [np.flatnonzero(self._index == k) for k in range(len(distinct))]
        self._models = _models if _models is not None else [
            gravity.under(replace(gravity.setup, payload_mass_kg=m, payload_com_tip_m=c))
            for m, c in distinct]

    @property
    def setup(self) -> ComplianceSetup:
        """The shared set-up (gravity, solver); its payload is the first row's."""
        return self._models[0].setup if self._models else self.base.setup

    @property
    def n_joints(self) -> int:
        """The number of chain joints."""
        return self.base.n_joints

    @property
    def prismatic(self) -> np.ndarray:
        """Boolean mask of the prismatic chain joints."""
        return self.base.prismatic

    def _rows(self, q: np.ndarray) -> np.ndarray:
        q = np.atleast_2d(np.asarray(q, dtype=float))
        if len(q) != len(self.payloads):
            raise ValueError(f"{len(q)} joint rows for {len(self.payloads)} payload rows")
        return q

    def _each(self, q: np.ndarray, what: str, shape: tuple[int, ...]) -> np.ndarray:
        q = self._rows(q)
        out = np.empty((len(q), *shape))
        for rows, model in zip(self._groups, self._models):
            out[rows] = getattr(model, what)(q[rows])
        return out

    def torques(self, q: np.ndarray) -> np.ndarray:
        """tau (n, N) of the n rows ``q``, each under its payload."""
        return self._each(q, "torques", (self.n_joints,))

    def torque_derivatives(self, q: np.ndarray) -> np.ndarray:
        """d tau / d q (n, N, N), each row under its payload."""
        return self._each(q, "torque_derivatives", (self.n_joints, self.n_joints))

    def link_torques(self, q: np.ndarray) -> np.ndarray:
        """The links' share of :meth:`torques`, (n, N)."""
        return self.base.link_torques(self._rows(q))

    def gravity_regressor(self, q: np.ndarray) -> np.ndarray:
        """d tau / d (the links' gravity parameters), (n, N, 4N): the payload's does not
        change it (:meth:`GravityTorques.gravity_regressor`)."""
        return self.base.gravity_regressor(self._rows(q))

    def payload_torques(self, q: np.ndarray) -> np.ndarray:
        """The payloads' share of :meth:`torques`, (n, N)."""
        return self.torques(q) - self.link_torques(q)

    def payload_torque_share(self, q: np.ndarray) -> np.ndarray:
        """:meth:`GravityTorques.payload_torque_share` over these rows."""
        return GravityTorques.payload_torque_share(self, q)  # type: ignore[arg-type]

    def with_link_inertials(self, parameters: np.ndarray | None) -> RowGravity:
        """These torques with the links' gravity parameters ``parameters``
        (:meth:`GravityTorques.with_link_inertials`)."""
        return RowGravity(self.base.with_link_inertials(parameters), self.payloads,
                          [model.with_link_inertials(parameters) for model in self._models])

    def rows(self, poses: slice) -> RowGravity:
        """These torques for the rows ``poses`` only."""
        payloads = self.payloads.subset(poses)
        distinct, local = payloads.sessions()
        parent = self._index[poses]  # each row's session among this object's
        mine = [self._models[parent[np.flatnonzero(local == k)[0]]]
                for k in range(len(distinct))]
        return RowGravity(self.base, payloads, mine)
