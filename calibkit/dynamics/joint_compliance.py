"""Identified joint compliances applied to commanded joints: the deflected joints
q_eff = q + C tau(q_eff) under a stated payload and gravity (for forward kinematics, inverse
kinematics and ``correct`` with a calibrated compliance model)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calibkit.dynamics.deflection import check_compliance, deflect, deflection_jacobians
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning
from calibkit.model.chain import JointType
from calibkit.robots.registry import Robot

# gravity loads at use above which a joint whose compliance was not identified deflects
# materially: 1 Nm at 3e-6..1e-4 rad/Nm (an IRB 6600's wrist .. a small arm's) turns it by
# 3-100 urad
UNMODELLED_TORQUE_NM = 1.0
UNMODELLED_FORCE_N = 10.0


@dataclass(frozen=True, eq=False)
class JointCompliance:
    """Compliances ``values`` (rad/Nm or m/N, chain order; read-only copy) of the robot whose
    torques ``gravity`` gives, under its payload and gravity direction (the payload at use,
    which may differ from the one of the calibration)."""

    gravity: GravityTorques
    values: np.ndarray
    # chain joints (0-based) whose compliance was not identifiable at calibration (its poses
    # did not load them, or loaded them alike): used as 0, so a load at use beyond the
    # calibration's deflects them unseen
    unidentified: tuple[int, ...] = ()
    # per unidentified joint, the load (Nm, N on a prismatic joint) that held at the
    # calibration poses, whose deflection the joint's offset took in (a vertical axis's
    # constant weight); 0 where not known (the load then is any at use)
    absorbed: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        values = check_compliance(self.gravity, self.values).copy()
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        given = [int(j) for j in self.unidentified]
        if any(not 0 <= j < len(values) for j in given) or len(set(given)) != len(given):
            raise ValueError(f"unidentified joints {tuple(given)}: each once, within the "
                             f"chain's 0..{len(values) - 1}")
        loads = [float(v) for v in self.absorbed] if self.absorbed else [0.0] * len(given)
        if len(loads) != len(given) or not all(np.isfinite(loads)):
            raise ValueError(f"absorbed loads {self.absorbed} should be finite, one per "
                             f"unidentified joint {tuple(given)}")
        pairs = sorted(zip(given, loads))  # each load stays with its joint
        object.__setattr__(self, "unidentified", tuple(j for j, _ in pairs))
        object.__setattr__(self, "absorbed", tuple(v for _, v in pairs))

    @classmethod
    def of(cls, robot: Robot, values: np.ndarray, setup: ComplianceSetup | None = None,
           unidentified: tuple[int, ...] = (), absorbed: tuple[float, ...] = ()
           ) -> JointCompliance:
        """The compliances ``values`` of ``robot`` under ``setup`` (default: no payload,
        floor mount); ``unidentified`` and ``absorbed`` as the fields."""
        return cls(GravityTorques(robot, setup), np.asarray(values, dtype=float), unidentified,
                   absorbed)

    def unmodelled_load(self, q: np.ndarray) -> str | None:
        """A one-line note when the gravity at use loads, at some of the configurations ``q``
        (N,) or (n, N), a joint whose compliance was not identifiable at calibration beyond
        the load it had there (``absorbed``; by more than UNMODELLED_TORQUE_NM, or
        UNMODELLED_FORCE_N on a prismatic joint): that deflection is not corrected. None
        otherwise."""
        if not self.unidentified:
            return None
        q = np.asarray(q, dtype=float).reshape(-1, len(self.values))
        if not len(q):
            return None
        torques = self.gravity.torques(q)
        absorbed = dict(zip(self.unidentified, self.absorbed))
        peak = {j: float(np.abs(torques[:, j] - absorbed[j]).max()) for j in self.unidentified}
        prismatic = self.gravity.prismatic
        loaded = [j for j in self.unidentified if peak[j] > (
            UNMODELLED_FORCE_N if prismatic[j] else UNMODELLED_TORQUE_NM)]
        if not loaded:
            return None
        names = ", ".join(f"c{j + 1}" for j in loaded)
        loads = ", ".join(f"joint {j + 1} {peak[j]:.3g} {'N' if prismatic[j] else 'Nm'}"
                          + (f" beyond the calibration's {absorbed[j]:.3g}" if absorbed[j]
                             else "") for j in loaded)
        alike = any(absorbed[j] for j in loaded)  # a constant load: no payload varies it
        return (f"{names} could not be identified at calibration (its poses did not load "
                f"{'that joint' if len(loaded) == 1 else 'those joints'}, or loaded "
                f"{'it' if len(loaded) == 1 else 'them'} alike) and "
                f"{'is' if len(loaded) == 1 else 'are'} used as 0, but the payload and gravity "
                f"at use load {loads} at most: that deflection is not corrected; calibrate "
                + ("with the payload and mount of use" if alike else
                   "with a payload that loads them"))

    @property
    def setup(self) -> ComplianceSetup:
        """The payload and gravity direction the torques are computed under."""
        return self.gravity.setup

    def effective(self, q: np.ndarray) -> np.ndarray:
        """The deflected joints of ``q`` (N,) or (n, N), same shape."""
        q = np.asarray(q, dtype=float)
        q_eff = deflect(self.gravity, q, self.values).q_effective
        return q_eff[0] if q.ndim == 1 else q_eff

    def effective_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(q_eff, d q_eff / d q) of one configuration ``q`` (N,): (N,) and (N, N)."""
        deflection = deflect(self.gravity, np.asarray(q, dtype=float), self.values)
        d_dq = deflection_jacobians(self.gravity, deflection, self.values)[1]
        return deflection.q_effective[0], d_dq[0]


def warn_of_unmodelled_load(compliance: JointCompliance | None, q: np.ndarray) -> None:
    """A :class:`~calibkit.errors.CalibkitWarning` with ``compliance.unmodelled_load(q)``'s
    note, if it has one (the commanded joints ``q`` of a kinematics or correction call)."""
    note = None if compliance is None else compliance.unmodelled_load(q)
    if note is not None:
        warnings.warn(note, CalibkitWarning, stacklevel=3)


# a negative compliance this many standard errors below 0 is not a fit's noise about 0
NEGATIVE_SIGMAS = 3.0


def warn_of_compliances_at_use(values: np.ndarray, joint_types: Sequence[JointType],
                               source: str, gravity_recorded: bool, gravity_given: bool,
                               std_errors: np.ndarray | None = None) -> None:
    """CalibkitWarnings for compliances read from ``source`` to be used: a negative one (no
    physical joint is; a hand edit, or a fit's stand-in for another error: -5 urad/Nm
    deflected fk 142 mm without a word), unless it lies within NEGATIVE_SIGMAS of its
    ``std_errors`` (the file's; NaN: none) of 0; and, when no gravity is given, a direction
    no parameters.json records (floor is assumed)."""
    std = np.full(len(values), np.nan) if std_errors is None else np.asarray(std_errors)
    negative = [k for k, c in enumerate(values, start=1) if c < 0 and not (
        np.isfinite(std[k - 1]) and c >= -NEGATIVE_SIGMAS * std[k - 1])]
    if negative:  # in the file's units, urad/Nm and um/N
        listed = ", ".join(
            f"c{k} = {values[k - 1] * 1e6:.4g} "
            f"{'urad/Nm' if joint_types[k - 1] is JointType.REVOLUTE else 'um/N'}"
            for k in negative)
        warnings.warn(f"{source}: {listed} negative, beyond its standard error: no "
                      "physical joint is (a hand edit, or a fit's stand-in for another "
                      "error); it deflects the joints as it is", CalibkitWarning, stacklevel=3)
    if not gravity_recorded and not gravity_given:
        warnings.warn(f"{source}: no parameters.json beside it records the gravity direction "
                      "its compliances were identified with: floor (0, 0, -1) is assumed; "
                      "give `gravity` if the robot is mounted otherwise", CalibkitWarning,
                      stacklevel=3)
