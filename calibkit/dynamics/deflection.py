"""Joint values deflected by gravity: q_eff = q + C tau(q_eff), C = diag(c) the joint
compliances (rad/Nm for revolute, m/N for prismatic joints), tau the gravity torques.

The consistent form is solved by fixed-point iteration from q; it contracts by about
|C dtau/dq| per step (2e-3 on the IRB 6600 with 175 kg, so five or six torque evaluations
reach a step of 1e-13 rad). The one-step form q + C tau(q) takes the torque at the
commanded joints. Derivatives (for identification and for inverse kinematics with
deflection), with T = dtau/dq at q_eff:

    d q_eff / d c = (I - C T)^-1 diag(tau(q_eff)),    d q_eff / d q = (I - C T)^-1,

and for the one-step form diag(tau(q)) and I + C T(q).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Union

import numpy as np

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import DeflectionForm, deflection_form
from calibkit.errors import InputError, NoConvergence

if TYPE_CHECKING:
    from calibkit.dynamics.payload_rows import RowGravity

# the torques of one payload for any joints, or of each row's own payload (a set of poses)
TorqueModel = Union[GravityTorques, "RowGravity"]


@dataclass(frozen=True, eq=False)
class Deflection:
    """Deflected joint values ``q_effective`` (n, N) of commanded ``q`` (n, N).

    ``torques`` are tau at the last point the solve evaluated (for the consistent form the
    last iterate before ``q_effective``, within the tolerance of it; for the one-step form
    tau(q)); ``iterations`` counts the torque evaluations (1 for the one-step form).
    """

    q: np.ndarray
    q_effective: np.ndarray
    torques: np.ndarray
    form: DeflectionForm
    iterations: int
    last_step: float  # largest |change| of q_effective in the last iteration (rad or m)

    @property
    def deflection(self) -> np.ndarray:
        """q_effective - q (rad or m)."""
        return self.q_effective - self.q


def check_compliance(gravity: TorqueModel, compliance: np.ndarray) -> np.ndarray:
    """``compliance`` as a finite float vector with one value per chain joint."""
    c = np.asarray(compliance, dtype=float)
    if c.shape != (gravity.n_joints,) or not np.all(np.isfinite(c)):
        raise InputError(f"`compliance` must be {gravity.n_joints} finite numbers (rad/Nm or "
                         f"m/N, chain order), got shape {c.shape}")
    return c


def deflect(gravity: TorqueModel, q: np.ndarray, compliance: np.ndarray,
            form: DeflectionForm | str | None = None,
            start: np.ndarray | None = None) -> Deflection:
    """The deflected joint values of commanded ``q`` (N,) or (n, N) (the result is always
    (n, N)) for ``compliance`` (N,), in ``form`` (default: the gravity model's set-up).

    ``start`` (n, N): where the consistent form's iteration starts instead of q + C tau(q),
    e.g. the deflected joints for nearby compliances (an identification's previous step):
    the fixed point is the same, fewer torque evaluations reach it."""
    setup = gravity.setup
    form = setup.form if form is None else deflection_form(form)
    c = check_compliance(gravity, compliance)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    if start is not None and form is DeflectionForm.CONSISTENT:
        q_eff = np.asarray(start, dtype=float)
        if q_eff.shape != q.shape:
            raise ValueError(f"`start` has shape {q_eff.shape}, the joints {q.shape}")
        first = 1
    else:
        torques = gravity.torques(q)
        q_eff = q + c * torques
        first = 2
        if form is DeflectionForm.ONE_STEP:
            return Deflection(q, q_eff, torques, form, 1, float(np.max(np.abs(q_eff - q),
                                                                     initial=0.0)))
    step = np.inf
    for iteration in range(first, setup.max_iterations + 1):
        torques = gravity.torques(q_eff)
        q_next = q + c * torques
        step = float(np.max(np.abs(q_next - q_eff), initial=0.0))
        q_eff = q_next
        if not np.isfinite(step):
            break
        if step <= setup.tolerance:
            return Deflection(q, q_eff, torques, form, iteration, step)
    # plain words, not option names: the tolerance, iterations and form are set-up fields of
    # the library (ComplianceSetup) that no command-line option sets
    raise NoConvergence(
        f"the deflection q + c tau(q_eff) did not settle to {setup.tolerance:g} in "
        f"{setup.max_iterations} fixed-point steps (last step {step:.3g}): the compliances are "
        "far too large for the torques (units rad/Nm and m/N; a stiffness is 1/c), or a "
        "payload far heavier than the arm carries (kg; a payload_kg column's too); from "
        "Python, the one-step form avoids the iteration", iterations=setup.max_iterations)


def deflection_jacobians(gravity: TorqueModel, deflection: Deflection,
                         compliance: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(d q_eff / d c, d q_eff / d q), each (n, N, N), of ``deflection`` for ``compliance``."""
    d_dc, d_dq, _ = deflection_jacobians_with_inertials(gravity, deflection, compliance, False)
    return d_dc, d_dq


def deflection_jacobians_with_inertials(gravity: TorqueModel, deflection: Deflection,
                                        compliance: np.ndarray, inertials: bool = True
                                        ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(d q_eff / d c, d q_eff / d q) (n, N, N) and d q_eff / d p (n, N, 4N) of
    ``deflection`` for ``compliance``, p the links' gravity parameters (each body's mass and
    first moment, :meth:`GravityTorques.with_link_inertials`): d q_eff / d p = (I - C T)^-1
    C Y, Y = d tau / d p the gravity regressor, C Y(q) in the one-step form; None unless
    ``inertials``."""
    c = check_compliance(gravity, compliance)
    n_joints = gravity.n_joints
    identity = np.eye(n_joints)
    if deflection.form is DeflectionForm.ONE_STEP:
        derivative = gravity.torque_derivatives(deflection.q)
        d_dc = identity * deflection.torques[:, None, :]
        d_dp = c[:, None] * gravity.gravity_regressor(deflection.q) if inertials else None
        return d_dc, identity + c[:, None] * derivative, d_dp
    derivative = gravity.torque_derivatives(deflection.q_effective)
    system = identity - c[:, None] * derivative  # I - C T, row i scaled by c_i
    d_dq = np.linalg.inv(system)
    d_dc = d_dq * deflection.torques[:, None, :]  # (I - C T)^-1 diag(tau)
    d_dp = d_dq @ (c[:, None] * gravity.gravity_regressor(deflection.q_effective)) \
        if inertials else None
    return d_dc, d_dq, d_dp
