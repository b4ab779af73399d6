"""Identified joint compliances applied to commanded joints: the deflected joints
q_eff = q + C tau(q_eff) under a stated payload and gravity (for forward kinematics, inverse
kinematics and ``correct`` with a calibrated compliance model)."""

from __future__ import annotations

import numbers
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calibkit.arguments import described, flag, instance, vector
from calibkit.dynamics.deflection import check_compliance, deflect, deflection_jacobians
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import CalibkitWarning, InvalidOption
from calibkit.model.chain import JointType
from calibkit.robots.registry import Robot

# gravity loads at use above which a joint whose compliance was not identified deflects
# materially: 1 Nm at 3e-6..1e-4 rad/Nm (an IRB 6600's wrist .. a small arm's) turns it by
# 3-100 urad
UNMODELLED_TORQUE_NM = 1.0
UNMODELLED_FORCE_N = 10.0
# ... and above this share of the largest load at use of a joint of its kind (torques
# against revolute joints', forces against prismatic joints'; identifiability's
# NEGLIGIBLE_TORQUE_FRACTION): less would need a joint that many times softer than the most
# loaded one to deflect as much (review r221b: a floor IRB 6600's joint 1, 2.7 Nm under its
# calibrated base's tilt beside 10,000 Nm on joint 2, turns by a fraction of a urad, and
# was warned of on the documented workflow)
UNMODELLED_LOAD_FRACTION = 1e-3
# a load at the calibration poses below this (Nm, N) is none: a floor-mounted joint 1's
# rounding (2e-13 Nm)
ROUNDING_LOAD = 1e-6


class InvalidField(InvalidOption, ValueError):
    """A JointCompliance field that is not what it takes: an :class:`InvalidOption` that is
    also the ValueError the fields raised before."""


@dataclass(frozen=True, eq=False)
class JointCompliance:
    """Compliances ``values`` (rad/Nm or m/N, chain order; read-only copy) of the robot whose
    torques ``gravity`` gives, under its payload and gravity direction (the payload at use,
    which may differ from the one of the calibration)."""

    gravity: GravityTorques
    values: np.ndarray
    # chain joints (0-based) whose compliance was not identified at calibration and is 0
    # here: not identifiable (its poses did not load it, or loaded it alike), left out by
    # PRESS, or fixed at 0; a load at use beyond the calibration's deflects it unseen
    unidentified: tuple[int, ...] = ()
    # per unidentified joint, the range (low, high) of its load (Nm, N on a prismatic joint)
    # over the calibration poses, or one number for a load that did not vary (a vertical
    # axis's constant weight, whose deflection the joint's offset took in); (0, 0) where not
    # known (any load at use is then beyond it)
    calibration_loads: tuple[tuple[float, float], ...] = ()
    # the payload the compliances were identified with: (mass kg, centre of mass m in the tip
    # frame), None where not known (a JointCompliance made by hand, a record before it);
    # a payload at use other than it is checked (calibkit.kinematics.payload_transfer)
    calibration_payload: tuple[float, tuple[float, float, float]] | None = None

    def __post_init__(self) -> None:
        values = check_compliance(self.gravity, self.values).copy()
        values.setflags(write=False)
        object.__setattr__(self, "values", values)
        given = _joint_indices(self.unidentified, len(values))
        if not isinstance(self.calibration_loads, Sequence) \
                or isinstance(self.calibration_loads, str):
            raise InvalidField("calibration_loads", self.calibration_loads,
                               "a sequence of loads, one per unidentified joint",
                               shown=described(self.calibration_loads))
        loads = [_load_range(v) for v in self.calibration_loads] if self.calibration_loads \
            else [(0.0, 0.0)] * len(given)
        if len(loads) != len(given) or any(r is None for r in loads):
            raise InvalidField("calibration_loads", self.calibration_loads,
                               f"one per unidentified joint {tuple(given)}, each a finite "
                               "load or a range (low, high)")
        if self.calibration_payload is not None:
            object.__setattr__(self, "calibration_payload",
                               _payload(self.calibration_payload))
        pairs = sorted(zip(given, loads))  # each load stays with its joint
        object.__setattr__(self, "unidentified", tuple(j for j, _ in pairs))
        object.__setattr__(self, "calibration_loads", tuple(r for _, r in pairs))

    @classmethod
    def of(cls, robot: Robot, values: np.ndarray, setup: ComplianceSetup | None = None,
           unidentified: tuple[int, ...] = (),
           calibration_loads: Sequence[float | tuple[float, float]] = (), *,
           absorbed: Sequence[float] | None = None, geometry: np.ndarray | None = None,
           base_identified: bool = True,
           calibration_payload: tuple[float, Sequence[float]] | None = None,
           link_inertials: np.ndarray | None = None
           ) -> JointCompliance:
        """The compliances ``values`` of ``robot`` under ``setup`` (default: no payload,
        floor mount); ``unidentified`` and ``calibration_loads`` as the fields (``absorbed``:
        calibkit 0.2.10's name, one constant load per joint). ``geometry``: the calibrated
        chain parameters (m, rad; ``robot.chain``'s table), whose links' weights the torques
        are of (:meth:`GravityTorques.placed_at`, with ``base_identified``), as the fit
        computed them; None: the URDF's. It has no calibration to take gravity from: a
        ``setup`` made here (``ComplianceSetup.from_mm``, or None) has a floor mount's
        gravity, (0, 0, -1) in the base frame, whatever direction the compliances were
        identified under (a ceiling mount, a levelled tracker's resolved into a tilted
        base: review r222b, ten times the noise lost in silence); for a calibration's
        compliances under another payload, use ``Calibration.joint_compliance(
        payload_mass_kg=..., payload_com_tip_m=...)``, which keeps its gravity.
        ``calibration_payload``: (kg, centre of mass in m in the tip frame) the compliances
        were identified with, whose change at use is warned of where it matters (since
        0.2.24; None: not checked). ``link_inertials``: each chain body's mass (kg) and
        first moment (kg m, in its joint's frame), (N, 4), a calibration with two or more
        payloads identified (:meth:`GravityTorques.with_link_inertials`; NaN: the URDF's;
        since 0.2.25), None: the URDF's."""
        if absorbed is not None:
            if not isinstance(calibration_loads, tuple) or calibration_loads != ():
                raise InvalidOption("absorbed", absorbed, "left out beside "
                                    "`calibration_loads` (its 0.2.10 name)")
            if not isinstance(absorbed, Sequence | np.ndarray) or isinstance(absorbed, str):
                raise InvalidOption("absorbed", absorbed, "a sequence of loads (Nm, N), one "
                                    "per unidentified joint", shown=described(absorbed))
            calibration_loads = tuple(absorbed)
        instance("robot", robot, Robot, "a Robot (ck.load_robot)")
        compliances = vector("values", values, robot.chain.n_joints,
                             "finite compliances (rad/Nm; m/N for a prismatic joint), in "
                             "chain order")
        if setup is not None:
            instance("setup", setup, ComplianceSetup,
                     "None (no payload, floor mount) or a ComplianceSetup")
            setup.refuse_measurement_frame("setup", "a set-up with gravity",
                                           "compliances at use")
        loads = tuple(calibration_loads) if isinstance(calibration_loads, Sequence) \
            and not isinstance(calibration_loads, str) else calibration_loads
        gravity = GravityTorques(robot, setup)
        if geometry is not None:
            gravity = gravity.placed_at(vector("geometry", geometry, len(robot.chain.table),
                                               "the calibrated chain parameters (m, rad; the "
                                               "chain table's order)"),
                                        flag("base_identified", base_identified))
        if link_inertials is not None:
            given = np.array(link_inertials, dtype=float)
            if given.shape != (robot.chain.n_joints, 4):
                raise InvalidOption("link_inertials", link_inertials, f"an array "
                                    f"({robot.chain.n_joints}, 4): each chain body's mass (kg) "
                                    "and first moment (kg m)", shown=described(link_inertials))
            urdf = gravity.gravity_parameters()
            gravity = gravity.with_link_inertials(np.where(np.isnan(given), urdf, given))
        return cls(gravity, compliances, unidentified,
                   loads,  # type: ignore[arg-type] # normalised there
                   calibration_payload)  # type: ignore[arg-type] # normalised there

    def unmodelled_load(self, q: np.ndarray) -> str | None:
        """A one-line note when the gravity at use loads, at some of the configurations ``q``
        (N,) or (n, N), a joint whose compliance was not identified at calibration beyond
        the range of load it had there (``calibration_loads``; by more than
        UNMODELLED_TORQUE_NM, or UNMODELLED_FORCE_N on a prismatic joint, and by more than
        UNMODELLED_LOAD_FRACTION of the largest load at use of a joint of its kind): that
        deflection is not corrected. None otherwise."""
        if not self.unidentified:
            return None
        q = np.asarray(q, dtype=float).reshape(-1, len(self.values))
        if not len(q):
            return None
        torques = self.gravity.torques(q)
        ranges = dict(zip(self.unidentified, self.calibration_loads))
        beyond = {j: float(np.max(np.maximum(torques[:, j] - ranges[j][1],
                                             ranges[j][0] - torques[:, j])))
                  for j in self.unidentified}
        prismatic = self.gravity.prismatic
        largest = {kind: float(np.max(np.abs(torques[:, prismatic == kind]), initial=0.0))
                   for kind in (False, True)}
        loaded = [j for j in self.unidentified if beyond[j] > max(
            UNMODELLED_FORCE_N if prismatic[j] else UNMODELLED_TORQUE_NM,
            UNMODELLED_LOAD_FRACTION * largest[bool(prismatic[j])])]
        if not loaded:
            return None
        names = ", ".join(f"c{j + 1}" for j in loaded)
        loads = ", ".join(f"joint {j + 1} {beyond[j]:.3g} {'N' if prismatic[j] else 'Nm'}"
                          + _beyond_text(ranges[j], 'N' if prismatic[j] else 'Nm')
                          for j in loaded)
        return (f"{names} {'was' if len(loaded) == 1 else 'were'} not identified at "
                f"calibration (not identifiable from its poses, left out by PRESS, or fixed "
                f"at 0) and {'is' if len(loaded) == 1 else 'are'} used as 0, but the payload "
                f"and gravity at use load {loads} at most: that deflection is not corrected; "
                "calibrate with the payload and mount of use")

    def under_calibration_payload(self) -> JointCompliance | None:
        """These compliances, torques and gravity under the payload they were identified
        with (:attr:`calibration_payload`); None where it is not known or is the payload at
        use (mass within 1e-6 kg, centre of mass within 1e-6 m)."""
        if self.calibration_payload is None:
            return None
        mass, com = self.calibration_payload  # normalised in __post_init__
        setup = self.gravity.setup
        if abs(mass - setup.payload_mass_kg) <= PAYLOAD_SAME_KG and np.allclose(
                com, setup.payload_com_tip_m, rtol=0.0, atol=PAYLOAD_SAME_M):
            return None
        return JointCompliance(self.gravity.under(setup.with_payload(mass, com)), self.values,
                               self.unidentified, self.calibration_loads)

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


# a payload at use within these of the calibration's (kg, m) is the calibration's
PAYLOAD_SAME_KG, PAYLOAD_SAME_M = 1e-6, 1e-6


def _payload(value: object) -> tuple[float, tuple[float, float, float]]:
    """``value`` as (mass kg >= 0, centre of mass (x, y, z) m), finite; an InvalidField
    (`calibration_payload`) otherwise."""
    mass: float = np.nan
    x = y = z = 0.0
    try:
        pair: tuple = tuple(value)  # type: ignore[arg-type]
        if len(pair) != 2:
            raise ValueError
        mass = float(pair[0])
        x, y, z = (float(v) for v in pair[1])
    except (TypeError, ValueError):
        mass = np.nan
    if not (np.isfinite([mass, x, y, z]).all() and mass >= 0.0):
        raise InvalidField("calibration_payload", value, "None or (mass kg >= 0, centre of "
                           "mass x, y, z in m in the tip frame)", shown=described(value))
    return mass, (x, y, z)


def _joint_indices(value: object, count: int) -> list[int]:
    """``value`` as chain joint indices (0-based, each once, below ``count``); an
    :class:`InvalidField` (`unidentified`) otherwise."""
    given = list(value) if isinstance(value, Sequence | np.ndarray) \
        and not isinstance(value, str) else None
    indices = [int(j) for j in given if isinstance(j, numbers.Integral)
               and not isinstance(j, bool | np.bool_)] if given is not None else []
    if given is None or len(indices) != len(given) \
            or not all(0 <= j < count for j in indices) or len(set(indices)) != len(indices):
        raise InvalidField("unidentified", value, f"chain joint indices (0-based, within "
                           f"0..{count - 1}), each once", shown=described(value))
    return indices


def _load_range(value: object) -> tuple[float, float] | None:
    """A calibration load as its range (low, high): a number v is (v, v); None for anything
    but a finite number or a finite pair low <= high."""
    try:
        pair = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        return None
    if pair.size == 1:
        pair = np.repeat(pair, 2)
    if pair.shape != (2,) or not np.all(np.isfinite(pair)) or pair[0] > pair[1]:
        return None
    return float(pair[0]), float(pair[1])


def _beyond_text(load_range: tuple[float, float], unit: str) -> str:
    """" beyond the calibration's 120 Nm" for a constant load (the same to 3 digits),
    " beyond the calibration's -30..80 Nm" for a range, "" for none."""
    low, high = (f"{v:.3g}" for v in load_range)
    if load_range == (0.0, 0.0):
        return ""
    return f" beyond the calibration's {low}{'' if low == high else '..' + high} {unit}"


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
