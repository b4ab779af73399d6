"""Best fits for arms of fewer than 6 joints: their tool poses form a set of fewer dimensions
(5 for a 5-joint arm), which a calibration moves off the nominal arm's, so a pose the nominal
arm reaches is in general off the calibrated arm's. Their IK solutions are best fits: the tool
point on the target's position, the orientation the nearest the arm reaches there
(:func:`~calibkit.kinematics.numerical.solve_position_first_ik`), named in a warning. A miss
past BEST_FIT_ROTATION_LIMIT_RAD is refused when the nominal arm misses the target by as
much (an orientation the arm does not reach: a typo, another tool), not when it is the
calibration's (a 3-joint arm, or one near a singularity, turns its tool by more than the
calibration's milliradians to keep the tool point; correct's jump check guards the joints)."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from calibkit.errors import CalibkitWarning
from calibkit.kinematics.numerical import (
    NumericalIkResult,
    solve_numerical_ik,
    solve_position_first_ik,
)
from calibkit.model.chain import KinematicChain
from calibkit.model.parametric import ParametricModel

if TYPE_CHECKING:
    from calibkit.kinematics.compliant import CalibratedModel

# an arm of fewer joints gets best fits
FULL_POSE_JOINTS = 6
# a best fit whose orientation misses the target by more, as the nominal arm's does, is
# refused: a calibration moves a tool by milliradians, a larger miss of the nominal arm is a
# target the arm does not reach
BEST_FIT_ROTATION_LIMIT_RAD = 0.01
# a best fit's tool point is on the target's position to this (m)
BEST_FIT_POSITION_TOL_M = 1e-9
# a best fit's orientation miss (rad) past which a warning names it: the solve's round-off
BEST_FIT_WARNING_RAD = 1e-9
SHOWN_ROWS = 8


def best_fits(n_joints: int) -> bool:
    """Whether an arm of ``n_joints`` joints gets best fits rather than full-pose IK."""
    return n_joints < FULL_POSE_JOINTS


# the nominal arm's check of a best fit starts at the calibrated fit, which the calibration's
# deviations put millimetres off the point on the nominal links (11 mm on r221d's row 214,
# whose check had failed, ending 126 mm off, where SLSQP reaches the point at 7.02 mrad): from this
# near (m) SLSQP finishes that check (solve_position_first_ik's ``rescue_within_m``)
NOMINAL_RESCUE_WITHIN_M = 0.05


def nominal_arm_in_frame(chain: KinematicChain, values: np.ndarray) -> ParametricModel:
    """The nominal arm standing where the calibrated ``values`` (m, rad) put its set-up: the
    chain's nominal links with ``values``' base_* and tool_* (the frame of the targets, the
    tracker's where a calibration identified its base, and the measured tool), the model
    :func:`solve_tool_pose` asks whether a best fit's miss is the arm's (review r221c: the
    URDF's own base, metres from an identified base's frame, never reached those targets,
    so every best fit past the limit was refused as the nominal arm's miss too)."""
    arm = chain.table.nominal().copy()
    for k, name in enumerate(chain.table.names):
        if name.startswith(("base_", "tool_")):
            arm[k] = values[k]
    return ParametricModel(chain, arm)


def solve_tool_pose(model: CalibratedModel, target: pin.SE3,
                    start: np.ndarray, nominal: ParametricModel,
                    hold_at_limits: bool = True) -> NumericalIkResult:
    """Full-pose numerical IK, or for an arm of fewer than 6 joints the best fit, not
    converged when its orientation misses the target's by more than
    BEST_FIT_ROTATION_LIMIT_RAD and so does the ``nominal`` model's (the arm's nominal
    links in the targets' frame: :func:`nominal_arm_in_frame`) started at the fit (a fit of
    another local optimum than the nominal arm's solution misses by as much as the nominal
    arm's fit there). ``hold_at_limits``: that of
    :func:`~calibkit.kinematics.numerical.solve_numerical_ik`."""
    if not best_fits(model.chain.n_joints):
        return solve_numerical_ik(model, target, start, hold_at_limits=hold_at_limits)
    result = solve_position_first_ik(model, target, start, BEST_FIT_POSITION_TOL_M)
    if result.converged and result.rotation_error_rad > BEST_FIT_ROTATION_LIMIT_RAD:
        # from the fit found: the nominal arm's fit there, not another configuration's
        of_nominal = solve_position_first_ik(nominal, target, result.q,
                                             BEST_FIT_POSITION_TOL_M,
                                             rescue_within_m=NOMINAL_RESCUE_WITHIN_M)
        if not of_nominal.converged \
                or of_nominal.rotation_error_rad > BEST_FIT_ROTATION_LIMIT_RAD:
            return replace(result, converged=False)
    return result


def unreachable_orientation(n_joints: int, miss_rad: float) -> str:
    """Why a best fit missing the orientation by ``miss_rad`` is refused."""
    return (f"the calibrated arm reaches the tool point, but its orientation misses the "
            f"target's by {miss_rad * 1e3:.3g} mrad at best, and the nominal arm's by over "
            f"{BEST_FIT_ROTATION_LIMIT_RAD * 1e3:g} mrad too (a {n_joints}-joint arm reaches "
            f"a {n_joints}-dimensional set of tool poses: give an orientation the arm "
            "reaches, as the nominal FK at the joints of the job)")


def warn_of_best_fits(misses_rad: Sequence[float], labels: Sequence[str], n_joints: int,
                      source: str | None, what: str, where: tuple[str, str],
                      stacklevel: int = 3) -> str | None:
    """A :class:`CalibkitWarning` (also returned) naming the ``what`` (``labels``: their
    rows or lines, ``where``: how one and several are introduced) whose best fits miss the
    target's orientation by ``misses_rad``; None for an arm of 6 joints or more, or when
    none misses. ``stacklevel``: that of the warning, as for :func:`warnings.warn` (3: the
    caller's caller)."""
    if not best_fits(n_joints):
        return None
    missed = [(label, miss) for label, miss in zip(labels, misses_rad)
              if miss > BEST_FIT_WARNING_RAD]
    if not missed:
        return None
    # each label once: the rows of one file line (ik's solutions and their whole turns,
    # review r221c) are named by that line
    named = list(dict.fromkeys(label for label, _ in missed))
    largest = max(miss for _, miss in missed)
    message = ("" if source is None else f"{source}: ") + (
        f"{len(missed)} of the {len(misses_rad)} {what} "
        f"({where[0] if len(named) == 1 else where[1]} {', '.join(named[:SHOWN_ROWS])}"
        f"{', ...' if len(named) > SHOWN_ROWS else ''}) are best fits: the {n_joints}-joint "
        f"calibrated arm reaches their tool point, not their orientation, missed by up to "
        f"{largest * 1e3:.3g} mrad: its tool poses form a set the calibration moved off the "
        "nominal arm's")
    warnings.warn(message, CalibkitWarning, stacklevel=stacklevel)
    return message


def pose_miss(model: CalibratedModel, target: pin.SE3,
              q: np.ndarray) -> tuple[float, float]:
    """(m, rad): how far ``model``'s tool frame at ``q`` is from ``target`` (both in the
    model's reference frame): the distance of the tool points and the angle between the
    orientations."""
    pose = model.fk(q)
    return (float(np.linalg.norm(pose.translation - target.translation)),
            float(np.linalg.norm(pin.log3(pose.rotation.T @ target.rotation))))
