"""Compensated targets (thesis Sec. 2.2.4, "fake targets") that keep each target's arm
configuration: for desired poses, the joints that bring the *calibrated* robot there, and the
Cartesian targets to give a controller that only knows the nominal model (its FK at them).

**Configuration asked.** Robots with a closed form (``Robot.closed_form_ik``): each target
asks for one branch 0..7 (``calibkit.kinematics.configuration``), taken from, in order, the
target's own :class:`TargetConfiguration` (a ``branch`` column, or ABB confdata whose
quadrants also choose the turn of axes 1, 4 and 6), the one `branch` given for all targets,
or the branch of the target's seed. Without any of them the call is an :class:`InputError`:
calibkit never picks a branch silently. Robots without a closed form have no branch numbers:
the configuration is the seed's neighbourhood, so `seeds` are needed (branch -1 in the
output). ABB robots without one (the built-in IRB 120) read their configuration from the
joint axes (``calibkit.kinematics.arm_configuration``): their corrections carry confdata, a
seed's configuration is kept as a closed-form robot's is, and a target may ask for ABB
confdata instead of a seed (solved from the nominal arm's analytic solutions in that
configuration, ``Robot.screw_ik``); `branch` stays refused (still -1 in the output).

**Solving.** The start is the nominal closed-form solution on the asked branch (each angle's
turn nearest the seed, else the middle of the confdata quadrant, else zero; joint ranges
widened by the jump limit, so that a target whose nominal solution lies just past a limit is
reported as such, not as unreachable; a pose beyond the nominal reach, clamped onto the
stretched arm, is first turned a little toward the asked elbow), refined by numerical IK on
the calibrated model. With a seed, the seed itself is the first start (at a singularity of
the calibrated arm, where the solutions form a continuum, it keeps the seed's q4 exactly).
The first converged solution that passes every check is kept.

**Arms of fewer than 6 joints** reach a set of tool poses of fewer dimensions (5 for a
5-joint arm), which the calibration moves: a pose the nominal arm reaches is in general off
the calibrated arm's. Their targets are best fits: the tool point on the target's position
(to 1e-9 m), the orientation nearest the target's (``calibkit.kinematics.best_fit``); the
angle it misses by is the correction's ``rotation_error_rad``, refused as unreachable beyond
``BEST_FIT_ROTATION_LIMIT_RAD`` (10 mrad) when the nominal arm misses it by as much.

**Compliance.** With ``compliance`` (the calibrated joint compliances under the payload at
use, which may differ from the calibration's: a change of payload is an input here, not a new
calibration) the calibrated model is FK(q_eff(q)), q_eff = q + C tau(q_eff): each target's
joints are the commanded ones whose deflected pose is the target (numerical IK with the
Jacobian J(q_eff) d q_eff / d q). The nominal target is the nominal rigid FK at those joints
(the controller knows neither the calibration nor the deflection).

**Safety checks**, on every target before anything is raised; any failure raises
:class:`UnsafeTargets` listing every affected target (0-based row, file line, check, joint and
values):

- ``limit``: a joint outside its limits by more than ``LIMIT_TOL`` (1e-9 rad or m); an arm
  of more than 6 joints whose solve ends past a limit is first solved again with that joint
  held at the limit (``kinematics.numerical``), so the check fails only where its other
  joints do not reach the target there;
- ``configuration``: a branch flag (shoulder, elbow, wrist) defined both in the asked and in
  the found configuration and different (a flag within ``BOUNDARY_TOL`` of its singular
  boundary fits either side), or, with confdata, an axis 1/4/6 angle outside its quadrant by
  more than the jump limit;
- ``jump``: a joint farther than `max_jump` from its reference: the seed, or without seeds the
  nominal closed-form solution on the asked branch (what the nominal controller would
  command). Calibration changes joints by milliradians; a larger change is the arm passing
  near a singularity (q5 near 0, where only q4 + q6 is defined) or onto another turn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.arguments import number as checked_number
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.errors import InputError, NumericalError, UnsafeTargets
from calibkit.kinematics.abb_confdata import (
    QUADRANT_JOINTS,
    Confdata,
    cfx_from_branch,
    confdata_of,
    quadrant_bounds,
    quadrant_middles,
)
from calibkit.kinematics.arm_configuration import confdata_reader
from calibkit.kinematics.best_fit import (
    BEST_FIT_POSITION_TOL_M,
    best_fits,
    nominal_arm_in_frame,
    solve_tool_pose,
    unreachable_orientation,
    warn_of_best_fits,
)
from calibkit.kinematics.compliant import calibrated_model
from calibkit.kinematics.configuration import (
    Flags,
    TargetConfiguration,
    branch_flags,
    branch_number,
    changed_flags,
    flags_of_branch,
    mirrored_starts,
    nudged_starts,
)
from calibkit.kinematics.inverse import NominalFrames, closed_form_seeds
from calibkit.kinematics.joint_limits import described_violation, limit_violations
from calibkit.model.chain import JointType
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Controller, Robot
from calibkit.units import m_to_mm, mm_to_m

LIMIT_TOL = 1e-9  # rad or m past a joint limit: numerical noise, not a violation
MAX_LISTED = 8  # targets named in the error message; the rest are counted
# a nominal closed-form solution farther than this from the target was clamped (pose beyond
# the nominal reach): not a reference for the jump check
NOMINAL_REACH_TOL_M, NOMINAL_REACH_TOL_RAD = 1e-6, 1e-6


@dataclass(frozen=True)
class JumpLimit:
    """Largest allowed change of one joint from its reference: rad (revolute), m
    (prismatic)."""

    revolute_rad: float = math.radians(10.0)
    prismatic_m: float = 0.010

    def __post_init__(self) -> None:
        for name, unit in (("revolute_rad", "rad"), ("prismatic_m", "m")):
            limit = checked_number("max_jump", getattr(self, name), 0.0, low_open=True,
                                   unit=unit)
            object.__setattr__(self, name, limit)

    @classmethod
    def from_degrees_mm(cls, value: float) -> JumpLimit:
        """One number for all joints: degrees for revolute joints, mm for prismatic ones."""
        degrees_or_mm = checked_number("max_jump", value, 0.0, low_open=True, unit="deg or mm")
        return cls(math.radians(degrees_or_mm), mm_to_m(degrees_or_mm))

    def per_joint(self, joint_types: Sequence[JointType]) -> np.ndarray:
        """The limit per joint: rad for revolute, m for prismatic joints."""
        return np.array([self.revolute_rad if t is JointType.REVOLUTE else self.prismatic_m
                         for t in joint_types])


@dataclass(frozen=True)
class Correction:
    """The compensated joints of one target (row ``pose_row``) and their configuration."""

    pose_row: int
    branch: int  # -1: a robot without closed form
    q: np.ndarray
    nominal_target: pin.SE3  # what to command a controller with the nominal model
    position_error_m: float
    rotation_error_rad: float
    confdata: Confdata | None = None  # ABB robots
    # the standard error (m) of the calibrated tool position at q through the calibration's
    # parameter covariance (None: no covariance given)
    predicted_std_m: float | None = None
    # the spread (m) of the position reached about the target: predicted_std_m with the
    # position error the calibration's fit left per point (model error, noise) added in
    # quadrature (None: no covariance, or one that does not record that error)
    new_measurement_std_m: float | None = None


def correct_targets(robot: Robot, calibrated_values: np.ndarray, targets: Sequence[pin.SE3],
                    seeds: np.ndarray | None = None, branch: int | None = None, *,
                    configurations: Sequence[TargetConfiguration] | None = None,
                    max_jump: JumpLimit = JumpLimit(),
                    line_numbers: Sequence[int] | None = None,
                    compliance: JointCompliance | None = None,
                    joint_gains: np.ndarray | None = None) -> list[Correction]:
    """One correction per target, each on its asked configuration (module docstring).

    ``seeds`` (one joint row per target), one ``branch`` for all, or per-target
    ``configurations``; ``line_numbers`` (the file lines of the targets) only for messages;
    ``compliance``: the calibrated compliances under the payload at use (None: rigid);
    ``joint_gains`` (N,): the calibrated joint gains (None: none; the joints move
    (1 + k) q, the corrections' q are the commanded joints). Raises :class:`InputError`
    when no configuration is given where one is needed, and
    :class:`UnsafeTargets` listing every target that fails a check.
    """
    _check_arguments(robot, len(targets), seeds, branch, configurations)
    solver = _Solver(robot, calibrated_values, max_jump, compliance, joint_gains)
    corrections, problems = [], []
    for i, target in enumerate(targets):
        seed = None if seeds is None else np.asarray(seeds[i], dtype=float)
        asked = configurations[i] if configurations is not None else (
            TargetConfiguration(branch) if branch is not None else None)
        correction, found = solver.correct(i, target, seed, asked)
        if correction is not None:
            corrections.append(correction)
        problems += [(i, check, detail) for check, detail in found]
    if problems:
        raise UnsafeTargets(_message(problems, len(targets), line_numbers), problems)
    return corrections


def _check_arguments(robot: Robot, count: int, seeds: np.ndarray | None, branch: int | None,
                     configurations: Sequence[TargetConfiguration] | None) -> None:
    if seeds is not None and len(seeds) != count:
        raise InputError(f"{len(seeds)} `seeds` for {count} targets; expected one per target")
    if configurations is not None and len(configurations) != count:
        raise InputError(f"{len(configurations)} target configurations for {count} targets")
    if branch is not None and configurations is not None:
        raise InputError("the targets give their own configuration (branch or confdata "
                         "columns): drop `branch`, or drop those columns")
    if branch is not None:
        TargetConfiguration(branch)  # validates
    if robot.closed_form_ik is None and confdata_reader(robot) is not None:
        if branch is not None or (configurations is not None and any(
                c.quadrants is None for c in configurations)):
            raise InputError(
                f"robot '{robot.name}' has no closed-form IK and so no branch numbers: give "
                "`seeds`, or ABB 'cf1,cf4,cf6,cfx' columns in the targets file")
        if seeds is None and configurations is None:
            raise InputError(
                f"robot '{robot.name}' has no closed-form IK: give `seeds` (one joint row "
                "per target, in the arm configuration to keep) or ABB 'cf1,cf4,cf6,cfx' "
                "columns in the targets file")
        return
    if robot.closed_form_ik is None:
        if branch is not None or configurations is not None:
            raise InputError(
                f"robot '{robot.name}' has no closed-form IK and so no branch numbers: its "
                "configuration is the neighbourhood of each target's seed; give `seeds` "
                "instead of a branch or confdata")
        if seeds is None:
            raise InputError(
                f"robot '{robot.name}' has no closed-form IK: give `seeds` (one joint row "
                "per target, in the arm configuration to keep)")
        return
    if seeds is not None and branch is not None:
        # the seeds' configuration is kept and one branch asked for all: where they differ
        # every target failed as a configuration change, exit 3 (review r222 hostile 8)
        raise InputError("give `seeds` or `branch`, not both: each target keeps its seed's "
                         "arm configuration, which one branch for all targets would "
                         "contradict wherever a seed lies on another branch")
    if branch is None and configurations is None and seeds is None:
        raise InputError(
            "each target needs its arm configuration: give `seeds` (joint values near each "
            "target), a 'branch' (0..7) or ABB 'cf1,cf4,cf6,cfx' columns in the targets file, "
            "or one `branch` for all targets; calibkit does not choose one")
    if configurations is not None and robot.controller is not Controller.ABB and any(
            c.quadrants is not None for c in configurations):
        raise InputError(f"confdata (cf1, cf4, cf6, cfx) is ABB's; robot '{robot.name}' is not "
                         "an ABB robot calibkit knows: give a 'branch' column instead")


class _Solver:
    def __init__(self, robot: Robot, calibrated_values: np.ndarray, max_jump: JumpLimit,
                 compliance: JointCompliance | None = None,
                 joint_gains: np.ndarray | None = None):
        self.robot, self.chain, self.ik = robot, robot.chain, robot.closed_form_ik
        self.reader = confdata_reader(robot)  # without the closed form: from the axes
        self.calibrated = calibrated_model(robot.chain, calibrated_values, compliance,
                                           joint_gains)
        self.nominal = ParametricModel(robot.chain)
        # the nominal links where the calibration put the set-up: whether a best fit's miss
        # is the arm's (the nominal-controller targets are those of self.nominal)
        self.nominal_in_frame = nominal_arm_in_frame(robot.chain, self.calibrated.values)
        self.nominal_frames = NominalFrames.of(robot.chain, self.calibrated.values)
        self.max_jump = max_jump
        self.jump = max_jump.per_joint(robot.chain.joint_types)
        self.revolute = [t is JointType.REVOLUTE for t in robot.chain.joint_types]

    def correct(self, row: int, target: pin.SE3, seed: np.ndarray | None,
                asked: TargetConfiguration | None
                ) -> tuple[Correction | None, list[tuple[str, str]]]:
        """The correction of one target, or None and its problems (check, detail)."""
        if self.ik is None and asked is not None and self.reader is not None:
            return self._correct_in_configuration(row, target, seed, asked)
        if self.ik is None:
            if seed is None:
                raise InputError("`seeds` are needed without a closed-form IK")
            flags = None if self.reader is None else self.reader.flags(seed)
            return self._first_safe(row, target, [seed], seed, "seed", flags, None)
        if asked is not None:
            flags, quadrants = flags_of_branch(asked.branch), asked.quadrants
        elif seed is not None:
            flags, quadrants = branch_flags(self.ik, seed), None
        else:
            raise InputError("a target needs `seeds`, a `branch` or its own configuration")
        near = seed if seed is not None else (
            quadrant_middles(quadrants) if quadrants is not None else None)
        # the nominal arm's solutions of the target (carried over the calibrated base or tool
        # where that is another frame: an identified base may be the tracker's)
        nominal_target = self.nominal_frames.target(target)
        try:
            solutions = closed_form_seeds(self.ik, nominal_target, near,
                                          limit_margin_rad=self.max_jump.revolute_rad)
        except NumericalError:
            solutions = []
        origin = np.zeros(6) if near is None else near
        on_branch = sorted((s.q for s in solutions
                            if not changed_flags(flags, branch_flags(self.ik, s.q))),
                           key=lambda q: float(np.linalg.norm(q - origin)))
        if not on_branch and seed is None:
            return None, [("unreachable", f"the nominal arm has no solution on branch "
                           f"{branch_number(flags)} near this pose (out of reach, or past the "
                           "joint limits by more than `max_jump`)")]
        reference: np.ndarray | None
        if seed is not None:
            reference, name = seed, "seed"
        elif self._reaches(on_branch[0], nominal_target):
            reference, name = on_branch[0], "nominal solution of the branch"
        else:  # beyond the nominal arm's reach: no nominal solution to compare with
            reference, name = None, ""
        starts = [] if seed is None else [seed]
        starts += [start for q in on_branch for start in nudged_starts(self.ik, q, flags)]
        # then the other branches' solutions: next to a singularity a calibration moves the
        # boundary, and the asked branch's start may not converge while another's lands on it
        starts += sorted((s.q for s in solutions
                          if changed_flags(flags, branch_flags(self.ik, s.q))),
                         key=lambda q: float(np.linalg.norm(q - origin)))
        return self._first_safe(row, target, starts, reference, name, flags, quadrants)

    def _correct_in_configuration(self, row: int, target: pin.SE3, seed: np.ndarray | None,
                                  asked: TargetConfiguration
                                  ) -> tuple[Correction | None, list[tuple[str, str]]]:
        """The correction of a target asking for ABB confdata on a robot without the closed
        form: the nominal arm's analytic solutions (``Robot.screw_ik``) in that
        configuration as starts, as the closed form's are (without its nudges)."""
        assert self.reader is not None and asked.quadrants is not None
        flags, quadrants = flags_of_branch(asked.branch), asked.quadrants
        near = seed if seed is not None else quadrant_middles(quadrants)
        screw = self.robot.screw_ik
        solutions = [] if screw is None else screw.solve(
            self.nominal_frames.target(target), near,
            limit_margin_rad=self.max_jump.revolute_rad)
        by_distance = sorted(solutions, key=lambda q: float(np.linalg.norm(q - near)))
        on_branch = [q for q in by_distance if not changed_flags(flags, self.reader.flags(q))]
        if not on_branch and seed is None:
            return None, [("unreachable", f"the nominal arm has no solution in configuration "
                           f"cfx {cfx_from_branch(asked.branch)} near this pose (out of "
                           "reach, or past the joint limits by more than `max_jump`)")]
        reference, name = (seed, "seed") if seed is not None else (
            on_branch[0], "nominal solution of the configuration")
        starts = ([] if seed is None else [seed]) + on_branch + [
            q for q in by_distance if changed_flags(flags, self.reader.flags(q))]
        return self._first_safe(row, target, starts, reference, name, flags, quadrants)

    def _reaches(self, q: np.ndarray, target: pin.SE3) -> bool:
        error = pin.log6(self.nominal.fk(q).actInv(target)).vector
        return bool(np.linalg.norm(error[:3]) < NOMINAL_REACH_TOL_M
                    and np.linalg.norm(error[3:]) < NOMINAL_REACH_TOL_RAD)

    def _first_safe(self, row, target, starts, reference, name, flags, quadrants):
        first_problems = None
        starts, mirrored = list(starts), False
        few = best_fits(self.chain.n_joints)
        missed = None  # the smallest orientation miss past the limit of a best fit
        closest = None  # the unconverged solve that came nearest the target
        for start in starts:  # grows once, by the mirror of a refinement across a boundary
            result = solve_tool_pose(self.calibrated, target, start, self.nominal_in_frame)
            if few and not result.converged \
                    and result.position_error_m < BEST_FIT_POSITION_TOL_M:
                missed = result.rotation_error_rad if missed is None else min(
                    missed, result.rotation_error_rad)
            if not (result.converged or (not few and reached(result))):
                if closest is None or result.position_error_m < closest.position_error_m:
                    closest = result
                continue
            problems = self._problems(result.q, reference, name, flags, quadrants)
            if not problems:
                return self._correction(row, result, flags), []
            if first_problems is None:
                first_problems = problems
            crossed = [] if self.ik is None or flags is None else \
                changed_flags(flags, branch_flags(self.ik, result.q))
            if crossed and not mirrored:
                starts += mirrored_starts(self.ik, result.q, flags, crossed)
                mirrored = True
        if first_problems is not None:
            return None, first_problems
        if missed is not None:
            return None, [("unreachable", unreachable_orientation(self.chain.n_joints, missed))]
        return None, [("unreachable", ("the tool point-first solve" if few else
                                       "numerical IK") + " on the calibrated model did not "
                       "converge from the nominal solution of its configuration"
                       + (" nor from the seed" if name == "seed" else "")
                       + ("" if closest is None else _closest_phrase(closest)))]

    def _correction(self, row, result, flags) -> Correction:
        q = result.q
        branch, confdata = -1, None
        if self.ik is not None:
            branch = branch_number(branch_flags(self.ik, q), flags)
            if self.robot.controller is Controller.ABB:
                confdata = confdata_of(q, branch)
        elif self.reader is not None:
            confdata = self.reader.confdata(q, (None, None, None) if flags is None else flags)
        return Correction(row, branch, q, self.nominal.fk(q), result.position_error_m,
                          result.rotation_error_rad, confdata)

    def _problems(self, q: np.ndarray, reference: np.ndarray | None, name: str,
                  flags: Flags | None,
                  quadrants: tuple[int, int, int] | None) -> list[tuple[str, str]]:
        problems = []
        for violation in limit_violations(q, self.chain, LIMIT_TOL):
            problems.append(("limit", described_violation(violation, self.chain)))
        if flags is not None and (self.ik is not None or self.reader is not None):
            found = branch_flags(self.ik, q) if self.ik is not None else \
                self.reader.flags(q)  # type: ignore[union-attr]
            changed = changed_flags(flags, found)
            if changed:
                asked_number, found_number = branch_number(flags), branch_number(found, flags)
                numbers = (f"branch {asked_number} asked, {found_number} found"
                           if self.ik is not None else f"cfx {cfx_from_branch(asked_number)} "
                           f"asked, {cfx_from_branch(found_number)} found")
                problems.append(("configuration", f"{'/'.join(changed)} changed ({numbers})"))
        if quadrants is not None:
            for k, number in zip(QUADRANT_JOINTS, quadrants):
                low, high = quadrant_bounds(number)
                if not low - self.jump[k] <= q[k] <= high + self.jump[k]:
                    problems.append(("configuration", f"q{k + 1} = {self._value(k, q[k])} "
                                     f"outside quadrant cf{k + 1} = {number} "
                                     f"[{math.degrees(low):g}, {math.degrees(high):g}] deg "
                                     "by more than `max_jump`"))
        if reference is None:
            return problems
        jumped = [int(j) for j in np.flatnonzero(np.abs(q - reference) > self.jump)]
        for k in jumped:
            problems.append(("jump", f"q{k + 1} moved {self._size(k, q[k] - reference[k])} "
                             f"from the {name} ({self._value(k, reference[k])} -> "
                             f"{self._value(k, q[k])}; `max_jump` "
                             f"{self._size(k, self.jump[k])})"))
        revolute = [k for k in jumped if self.revolute[k]]
        aligned = aligned_axes(self.nominal.joint_frames(reference), revolute)
        if aligned is not None:
            i, j, angle = aligned
            problems.append(("singularity", f"q{i + 1} and q{j + 1} turn about lines "
                             f"{math.degrees(angle):.2g} deg apart at the {name} (only "
                             "their combined turn is defined there)"))
        return problems

    def _value(self, k: int, value: float) -> str:
        if self.revolute[k]:
            return f"{math.degrees(value):.4f} deg"
        return f"{m_to_mm(value):.4f} mm"

    def _size(self, k: int, value: float) -> str:
        if self.revolute[k]:
            return f"{math.degrees(value):.3g} deg"
        return f"{m_to_mm(value):.3g} mm"


def warn_of_best_fits_of(corrections: Sequence[Correction], n_joints: int,
                         source: str | None,
                         line_numbers: Sequence[int] | None) -> str | None:
    """:func:`~calibkit.kinematics.best_fit.warn_of_best_fits` of ``corrections``: the
    targets of an arm of fewer than 6 joints that are best fits, by file line if given."""
    labels = [str(c.pose_row) if line_numbers is None else str(line_numbers[c.pose_row])
              for c in corrections]
    where = ("row, 0-based,", "rows, 0-based,") if line_numbers is None else ("line", "lines")
    return warn_of_best_fits([c.rotation_error_rad for c in corrections], labels, n_joints,
                             source, "targets", where, stacklevel=4)


def _message(problems: list[tuple[int, str, str]], count: int,
             line_numbers: Sequence[int] | None) -> str:
    by_row: dict[int, list[str]] = {}
    for row, check, detail in problems:
        by_row.setdefault(row, []).append(f"{check}: {detail}")
    entries = []
    for row, items in by_row.items():
        where = f"row {row}" if line_numbers is None else \
            f"row {row} (line {line_numbers[row]})"
        entries.append(f"{where} {', '.join(items)}")
    shown = entries[:MAX_LISTED]
    more = len(entries) - len(shown)
    checks = {check for _, check, _ in problems}
    advice = []
    if "unreachable" in checks:
        advice.append("move unreachable targets into the workspace")
        unreachable = {row for row, check, _ in problems if check == "unreachable"}
        if count > 1 and len(unreachable) == count:  # not one: another frame, or units
            advice.append("none of the targets is reachable: are they in the frame the "
                          "calibration's parameters place the robot in (the robot's with a "
                          "registration or a known base, the measurement frame where the "
                          "base was identified) and in the file's length unit?")
    if "limit" in checks:
        advice.append("move targets away from the joint limits")
    if "configuration" in checks:
        advice.append("check the configuration asked (`seeds`, `branch`, the targets' "
                      "branch or confdata columns)")
    if "jump" in checks:
        advice.append("give `seeds` nearer the targets or raise `max_jump`")
    if "singularity" in checks:
        advice.append("near a singularity the calibrated arm may need large turns of the "
                      "aligned joints for a small change of the target: move the target off "
                      "it, or raise `max_jump` where those turns are safe (`seeds` choose the "
                      "split only at the singularity itself)")
    return (f"{len(entries)} of {count} target(s) have no safe compensated solution: "
            + "; ".join(shown) + (f"; and {more} more" if more else "")
            + f" ({'; '.join(advice)})")


# a solve that stalls this near its target reaches it (its miss is in the output): next to
# a singularity or at the edge of the reach the last nanometres come slowly (a target
# 0.5 um past a calibrated IRB 6600's stretched elbow, a UR10 target at its wrist
# singularity 0.8 um off were refused), while a robot repeats to tens of micrometres
REACHED_POSITION_M = 1e-6
REACHED_ROTATION_RAD = 1e-6


def reached(result) -> bool:
    """Whether an IK solve that did not converge to its tolerance still ended within
    REACHED_POSITION_M and REACHED_ROTATION_RAD of the target."""
    return result.position_error_m <= REACHED_POSITION_M \
        and result.rotation_error_rad <= REACHED_ROTATION_RAD


# two revolute joints whose axes lie within this angle of one line (their closest approach
# within SINGULAR_AXIS_DISTANCE_M, where the joints are: not farther along either axis than
# the joints are apart) turn the tool about nearly the same line: a singularity (a spherical
# wrist's q4 and q6 at q5 = 0: axis 6 crosses axis 4 at the wrist centre at the angle q5),
# where only a combination of the two is defined and a small change of the target moves
# each of them by tens of degrees
SINGULAR_AXIS_ANGLE_RAD = math.radians(5.0)
SINGULAR_AXIS_DISTANCE_M = 1e-3


def aligned_axes(frames: Sequence[pin.SE3], joints: Sequence[int]
                 ) -> tuple[int, int, float] | None:
    """The first pair (i, j, angle in rad) of ``joints`` (0-based, revolute) whose axes, the
    z axes of their joint ``frames`` (world placements, one per joint: MDH), lie within
    SINGULAR_AXIS_ANGLE_RAD of each other and come within SINGULAR_AXIS_DISTANCE_M of each
    other where the joints are (their closest points no farther along either axis from its
    frame's origin than the two origins are apart; parallel axes: the distance between the
    lines); None if none do. (Not the closest approach alone: two lines in one plane meet
    unless exactly parallel, however far from the joints: parallel axes 425 mm apart tilted
    by 1 urad meet 425 km away.)"""
    for position, i in enumerate(joints):
        for j in joints[position + 1:]:
            approach = _closest_approach(frames[i], frames[j])
            if approach is not None and approach[0] <= SINGULAR_AXIS_ANGLE_RAD \
                    and approach[1] <= SINGULAR_AXIS_DISTANCE_M:
                return i, j, approach[0]
    return None


def _closest_approach(first: pin.SE3, second: pin.SE3) -> tuple[float, float] | None:
    """(angle in rad, distance in m) between the z axes of two frames, the distance at their
    closest approach; None where that lies farther along either axis from its frame's
    origin than the origins are apart."""
    u, v = first.rotation[:, 2], second.rotation[:, 2]
    offset = second.translation - first.translation
    normal = np.cross(u, v)
    sine = float(np.linalg.norm(normal))
    angle = math.atan2(sine, abs(float(u @ v)))
    if sine < 1e-9:  # parallel: the distance between the lines, anywhere
        return angle, float(np.linalg.norm(np.cross(offset, u)))
    # first.translation + s u and second.translation + t v are the closest points
    s = float(np.cross(offset, v) @ normal) / sine ** 2
    t = float(np.cross(offset, u) @ normal) / sine ** 2
    reach = float(np.linalg.norm(offset)) + SINGULAR_AXIS_DISTANCE_M
    if abs(s) > reach or abs(t) > reach:
        return None
    return angle, abs(float(offset @ normal)) / sine


def _closest_phrase(result) -> str:
    """How near the calibrated arm came to a target it did not reach: its closest solve's
    position and orientation misses (a target just past the calibrated arm's reach, at a
    stretched elbow, misses by a fraction of a millimetre)."""
    return (f" (the closest it came: {m_to_mm(result.position_error_m):.3g} mm and "
            f"{1e3 * result.rotation_error_rad:.3g} mrad from the target: past the calibrated "
            "arm's reach, or at a singularity?)")
