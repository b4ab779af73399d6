"""What a tilt of the robot against the gravity its compliances were fitted under would leave
in the fit, beside the calibrated positions' standard errors, which leave it out.

Gravity stated along an axis of the robot's base frame (a floor mount, (0, 0, -1); a ceiling
or a wall) is taken as exact: the mount's tilt against the true vertical, and with the base
identified joint 1's tilt (the measurement frame the fit finds takes it, so gravity follows
joint 1's axis), turn the torques the deflections are computed from. A fit cannot see that:
its geometric parameters absorb what they can of the torque error, and the rest stays as a
bias that no standard error covers. A reviewer's IRB 4600-like arm (1.6 mrad of joint 1's
tilt, compliances of a few urad/Nm, 60 kg) kept 0.009 mm of it on held-out poses: hidden
under 40 poses' standard errors (0.022 mm), 1.6 times the 0.007 mm that 400 poses predicted
(review r222). The bias stays while the standard errors shrink as the poses grow in number.

At the fit, gravity is turned by ASSUMED_TILT_RAD about each of the two axes perpendicular
to it; the residual change of each, less its least-squares projection onto the fit's own
columns (the re-fit that absorbs what it can), is the bias that tilt leaves at the
identification poses; the worst tilt direction's RMS position error (the larger singular
value of the two) is compared with the RMS standard error of the fitted positions there (the
parameters' share: sigma^2 times the leverage, scaled as the fit's covariance is). Both are
computed by blocks of poses, as the fit's reduced solver does, so a fit of any size is
checked. A compliance the fit's gravity does not load (joint 1's under a floor mount: not
identifiable) deflects under the tilt; it is taken at the physical compliance identified on
the most loaded joint (:func:`_assumed_compliance`: joint 2 of an industrial arm), so the
bias is a lower bound where joint 1 is more compliant than that (the reviewer's: 5 urad/Nm
against 1.6, review r222b).

Not checked, and said so (:attr:`GravityTiltCheck.not_checked`): gravity stated in the
measurement frame (a levelled tracker's, ``level``), which places both tilts under it;
gravity stated as a measured direction off the base frame's axes, which holds the tilt
already; a robust loss, not at the least-squares optimum the projection assumes; and fits
whose identified compliances are none of them physical.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin
import scipy.linalg

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.joint_compliance import ROUNDING_LOAD
from calibkit.identification.identify import (
    IdentificationResult,
    position_rms_m,
    position_rows,
)
from calibkit.identification.problem import BLOCK_POSES, CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.identification.tall_qr import block_factor, combined_factor
from calibkit.io.parameters_record import GRAVITY_CHANGE_DEG
from calibkit.units import m_to_mm

# a robot's tilt against the vertical that is not unusual: a floor levelled to a millimetre
# over a metre, or joint 1's axis off its base by the robot's own errors
ASSUMED_TILT_RAD = 1e-3
# warned of when the bias that tilt leaves reaches this share of the standard error: the
# error bars are then 12 % short or more (sqrt(1 + 0.5^2)); a quarter (3 %) had warned on
# nearly every heavy arm's fit from 200 poses (review r222b: 0.90 -> 0.95 of err/std at a
# real 1 mrad), a warning users would learn to ignore
TILT_BIAS_SHARE = 0.5
# the joints whose physical compliance may stand in for an unloaded one, the most loaded
# first: those whose gravity torque's RMS over the poses reaches this share of the largest
CARRYING_TORQUE_SHARE = 0.1


@dataclass(frozen=True)
class GravityTiltCheck:
    """The bias ASSUMED_TILT_RAD of tilt leaves at the identification poses (its worst
    direction) and the fitted positions' standard error there, RMS over the poses' measured
    points (m); ``not_checked``: why the check was not made (its numbers then 0)."""

    tilt_rad: float
    bias_position_rms_m: float
    std_position_rms_m: float
    base_identified: bool
    gravity_direction_base: tuple[float, float, float]
    # the compliances not identified that the tilt loads, taken at ``assumed_rad_per_nm``
    # (the physical one identified on the most loaded joint, ``assumed_from``)
    assumed: tuple[str, ...] = ()
    assumed_rad_per_nm: float = 0.0
    assumed_from: str = ""
    not_checked: str = ""

    @property
    def ratio(self) -> float:
        """The bias over the standard error (inf for a zero standard error)."""
        if self.std_position_rms_m > 0:
            return self.bias_position_rms_m / self.std_position_rms_m
        return float("inf") if self.bias_position_rms_m > 0 else 0.0

    @property
    def short_share(self) -> float:
        """How much too short the error bars are with that bias: sqrt(1 + ratio^2) - 1."""
        return float(np.hypot(1.0, self.ratio) - 1.0) if np.isfinite(self.ratio) else np.inf

    @property
    def warning(self) -> str | None:
        """A warning when the bias reaches TILT_BIAS_SHARE of the standard error."""
        if self.not_checked or not self.ratio >= TILT_BIAS_SHARE:
            return None
        tilts = "the mount's, and joint 1's, which the identified base takes" \
            if self.base_identified else "the mount's"
        direction = ", ".join(f"{v:.3g}" for v in self.gravity_direction_base)
        assumed = "" if not self.assumed else (
            f"; {', '.join(self.assumed)}, which this gravity does not load, taken at "
            f"{self.assumed_from}'s {self.assumed_rad_per_nm * 1e6:.3g} urad/Nm: more if "
            "joint 1 is more compliant")
        return (f"the compliances were fitted under gravity stated in the base frame "
                f"({direction}), blind to the robot's tilt against the vertical ({tilts}): "
                f"{self.tilt_rad * 1e3:g} mrad of it would leave "
                f"{m_to_mm(self.bias_position_rms_m):.2g} mm RMS at the identification poses "
                f"after the fit, {self.ratio:.2g} times the calibrated positions' standard "
                f"error ({m_to_mm(self.std_position_rms_m):.2g} mm), which leaves it out (the "
                f"error bars {self.short_share:.0%} short{assumed}); with a levelled tracker "
                "identify with `gravity` level, or give the tracker's gravity direction "
                "(`gravity` measurement:X,Y,Z), to have the tilt fitted")

    def summary(self) -> dict:
        """The ``gravity_tilt_check`` block of summary.json's compliance (mm)."""
        if self.not_checked:
            return {"not_checked": self.not_checked}
        return {"tilt_mrad": self.tilt_rad * 1e3,
                "assumed_compliances": list(self.assumed),
                "assumed_urad_per_nm": self.assumed_rad_per_nm * 1e6,
                "assumed_from": self.assumed_from or None,
                "bias_position_rms_mm": m_to_mm(self.bias_position_rms_m),
                "std_position_rms_mm": m_to_mm(self.std_position_rms_m),
                "ratio": self.ratio, "error_bars_short": self.short_share,
                "warned_from_ratio": TILT_BIAS_SHARE}


def gravity_tilt_check(problem: CalibrationProblem, result: IdentificationResult,
                       base_identified: bool) -> GravityTiltCheck | None:
    """The check (module docstring) of ``result``, a fit to ``problem``; None without
    compliances identified or without a free parameter; one that says why it was
    ``not_checked`` where it does not apply to a compliance fit."""
    space, fit = problem.space, result.compliance
    if space.gravity is None or fit is None or \
            not any(e.status == "I" for e in fit.estimates) or not result.free:
        return None
    setup = space.gravity.setup
    down = np.asarray(setup.gravity_direction_base, dtype=float)
    x, y, z = (float(v) for v in down)

    def skipped(reason: str) -> GravityTiltCheck:
        return GravityTiltCheck(ASSUMED_TILT_RAD, 0.0, 0.0, base_identified, (x, y, z),
                                not_checked=reason)

    if fit.gravity_placed_by is not None:
        return skipped("gravity was stated in the measurement frame and placed by the "
                       f"{fit.gravity_placed_by}: the tilts are under it")
    if _off_axes_deg(down) > GRAVITY_CHANGE_DEG:
        return skipped("gravity was stated as a direction off the base frame's axes (a "
                       "measured one holds the tilt already)")
    if result.loss != "linear":
        return skipped("a robust loss: the fit is not the least-squares optimum the "
                       "projection assumes")
    assumed = _assumed_compliance(fit)
    if assumed is None:
        return skipped("none of the identified compliances is physical (positive, beyond "
                       "its standard errors, without a warning) on a joint that carries the "
                       "arm, to stand in for those this gravity does not load")
    if result.variance_components is not None:
        # the fit weighed each kind of row by its estimated factor, and its covariance's
        # variance factor is of those sigmas: the projection and the standard errors too
        problem = CalibrationProblem(space, result.fitted_data(problem.measurements))
    tilt = TiltProjection(problem, result, assumed[1])
    bias = tilt.bias_position_rms_m([pin.exp3(ASSUMED_TILT_RAD * axis) @ down
                                     for axis in _perpendicular_axes(down)])
    return GravityTiltCheck(ASSUMED_TILT_RAD, bias, tilt.std_position_rms_m, base_identified,
                            (x, y, z), tuple(space.table[i].name for i in tilt.assumed),
                            assumed[1] if tilt.assumed else 0.0,
                            assumed[0] if tilt.assumed else "")


class TiltProjection:
    """A fit's residual under other gravity directions, less what its own columns absorb,
    computed by blocks of poses (the fit's Jacobian is never whole)."""

    def __init__(self, problem: CalibrationProblem, result: IdentificationResult,
                 unloaded_rad_per_nm: float, block_poses: int = BLOCK_POSES) -> None:
        """``unloaded_rad_per_nm``: the compliance of the joints the fit's gravity does not
        load; ``block_poses``: the poses of a block."""
        assert problem.space.gravity is not None  # a compliance fit's
        self.problem, self.gravity = problem, problem.space.gravity
        self.block_poses = block_poses
        self.free = np.asarray(result.free, dtype=int)
        self.scale = unit_scale(problem, list(result.free))
        self.residual = problem.weighted(result.estimate)[0]
        self.estimate = np.asarray(result.estimate, dtype=float)
        self.factor = combined_factor(block_factor(jacobian * self.scale)
                                      for _, _, jacobian in self._blocks())
        self.values, self.assumed = _with_unloaded_compliances(
            problem.space, result, problem.measurements.joints, unloaded_rad_per_nm)
        leverage = np.empty(problem.n_rows)  # the fitted rows' variance over sigma^2
        for rows, _, jacobian in self._blocks():
            leverage[rows] = np.sum(self._whitened(jacobian) ** 2, axis=0)
        # RMS over the measured points of the fitted positions' standard error (m)
        self.std_position_rms_m = position_rms_m(problem.measurements, np.sqrt(
            max(float(result.variance_factor), 0.0) * leverage))

    def _blocks(self):
        return self.problem.weighted_blocks(self.estimate, self.free, self.block_poses)

    def _whitened(self, jacobian: np.ndarray) -> np.ndarray:
        """R^-T (J s)^T of a block: columns whose squared norms are the rows' leverages."""
        return scipy.linalg.solve_triangular(self.factor, (jacobian * self.scale).T,
                                             trans="T", check_finite=False)

    def bias_position_rms_m(self, gravity_directions_base: list[np.ndarray]) -> float:
        """The worst unit combination of the residual changes that gravity along each of
        ``gravity_directions_base`` (the base frame) makes, the compliances the fit's gravity
        does not load at their assumed value, each less its least-squares projection onto
        the fit's columns (the re-fit that absorbs it): its RMS over the measured points
        (m). One direction: that direction's bias."""
        changes = np.column_stack([self._change(d) for d in gravity_directions_base])
        gradient = np.zeros((len(self.free), changes.shape[1]))
        for rows, _, jacobian in self._blocks():
            gradient += (jacobian * self.scale).T @ changes[rows]
        # the re-fit's steps: R^-1 R^-T J^T c
        steps = scipy.linalg.solve_triangular(self.factor, scipy.linalg.solve_triangular(
            self.factor, gradient, trans="T", check_finite=False), check_finite=False)
        bias = changes.copy()
        for rows, _, jacobian in self._blocks():
            bias[rows] -= (jacobian * self.scale) @ steps
        # the position RMS of bias @ u over unit u, as position_rms_m: the square root of the
        # largest eigenvalue of the position errors' Gram matrix over the points
        position, sigma = position_rows(self.problem.measurements)
        errors = bias[position] * sigma[position, None]
        gram = errors.T @ errors / (int(position.sum()) // 3)
        return float(np.sqrt(max(np.linalg.eigvalsh(gram)[-1], 0.0)))

    def _change(self, gravity_direction_base: np.ndarray) -> np.ndarray:
        tilted = self.problem.with_gravity(_along(self.gravity, gravity_direction_base))
        return np.asarray(tilted.weighted(self.values)[0]) - self.residual


def _along(gravity: GravityTorques, direction_base: np.ndarray) -> GravityTorques:
    """``gravity``'s torques (the same links and payload) under gravity along
    ``direction_base`` (the base frame)."""
    x, y, z = (float(v) for v in direction_base)
    return gravity.under(replace(gravity.setup, gravity_direction_base=(x, y, z)))


def _assumed_compliance(fit) -> tuple[str, float] | None:
    """(name, value rad/Nm) of the physical compliance identified on the most loaded
    revolute joint (the largest gravity torque RMS: joint 2 of an industrial arm, whose
    gearbox and load class joint 1 shares; an IRB 6600's are alike), else on the next most
    loaded, down to CARRYING_TORQUE_SHARE of the largest. Not the largest compliance among
    them: under a heavy payload a wrist joint passes that share, and its compliance, six times
    joint 1's, had warned of a level IRB 6600 (review r222c). Physical: positive beyond its
    standard errors and without a warning (TIAGo's PRESS fit kept a c7 of 41,268 urad/Nm that
    it called not physical, and the check had taken it, review r222b). None without one."""
    revolute = [e for e in fit.estimates if e.revolute and np.isfinite(e.torque_rms)]
    if not revolute:
        return None
    largest = max(e.torque_rms for e in revolute)
    carrying = sorted((e for e in revolute if e.torque_rms >= CARRYING_TORQUE_SHARE * largest),
                      key=lambda e: -e.torque_rms)
    chosen = next((e for e in carrying if e.significant and not e.warnings), None)
    return None if chosen is None else (chosen.name, float(chosen.value))


def _with_unloaded_compliances(space: ParameterSpace, result: IdentificationResult,
                               joints: np.ndarray, value: float
                               ) -> tuple[np.ndarray, list[int]]:
    """The fit's values with each revolute joint's compliance that the data could not
    identify (N: gravity along its axis loads it not at all, joint 1 of a floor mount) at
    ``value``, where a tilt loads it at ``joints`` (rad, m; beyond ROUNDING_LOAD: a joint 6
    whose payload sits on its axis stays unloaded). A tilt makes such a joint deflect (the
    reviewer's arm: its joint 1 of 5 urad/Nm left 0.0099 mm after the fit, which this
    projection gives with that value; at 0, 0.0038). Also the table indices set so."""
    values = np.array(result.estimate, dtype=float)
    status = result.status()
    gravity = space.gravity
    assert gravity is not None  # a compliance fit's
    revolute = ~np.asarray(gravity.prismatic)
    indices = space.compliance_indices
    down = np.asarray(gravity.setup.gravity_direction_base, dtype=float)
    loads = np.zeros(len(indices))
    for axis in _perpendicular_axes(down):
        tilted = _along(gravity, pin.exp3(0.1 * axis) @ down)  # a tilt of 0.1 rad
        loads = np.maximum(loads, np.max(np.abs(tilted.torques(joints)), axis=0))
    assumed = [int(i) for j, i in enumerate(indices) if revolute[j] and status[i] == "N"
               and loads[j] > ROUNDING_LOAD]
    values[assumed] = value
    return values, assumed


def _off_axes_deg(direction: np.ndarray) -> float:
    """The angle (deg) of ``direction`` from the nearest of the base frame's six axis
    directions (a floor's, a ceiling's, a wall's)."""
    unit = np.abs(direction) / np.linalg.norm(direction)
    return float(np.degrees(np.arccos(np.clip(np.max(unit), -1.0, 1.0))))


def _perpendicular_axes(direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit axes perpendicular to ``direction`` and to each other."""
    unit = direction / np.linalg.norm(direction)
    helper = np.eye(3)[int(np.argmin(np.abs(unit)))]
    first = np.cross(unit, helper)
    first /= np.linalg.norm(first)
    return first, np.cross(unit, first)
