"""The range of each joint over the poses a calibration was identified on, and the warning
when a command (fk, ik, correct) needs joints past it: there the calibrated model extrapolates
(:mod:`calibkit.identification.extrapolation` measures how far at held-out poses)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from calibkit.errors import CalibkitWarning
from calibkit.model.joints import JointType

SHOWN_LINES = 10  # file lines a warning names, then "..."


@dataclass(frozen=True)
class JointRange:
    """The range of each joint (rad; m for a prismatic one) over the poses a calibration was
    identified on."""

    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, joints: np.ndarray) -> JointRange:
        """The range of the configurations ``joints`` (rows)."""
        joints = np.asarray(joints, dtype=float)
        return cls(joints.min(axis=0), joints.max(axis=0))

    def outside(self, joints: np.ndarray, margin_share: float = 0.0) -> list[list[int]]:
        """Per configuration (rows of ``joints``), the 0-based joints outside the range
        widened on each side by ``margin_share`` of its width."""
        joints = np.asarray(joints, dtype=float)
        margin = margin_share * (self.upper - self.lower)
        beyond = (joints < self.lower - margin) | (joints > self.upper + margin)
        return [np.flatnonzero(row).tolist() for row in beyond]

    def record(self, joint_types: tuple[JointType, ...]) -> list[list[float]]:
        """parameters.json's ``identified_range`` per joint: [low, high] in rad (mm for a
        prismatic joint)."""
        return [[float(v * _file_scale(t)) for v in (low, high)]
                for low, high, t in zip(self.lower, self.upper, joint_types)]

    def describe(self, joint: int, value: float, joint_type: JointType,
                 name: str) -> str:
        """'q3 = -3.14 rad, identified over -2.1...1.5' (mm for a prismatic joint)."""
        scale = _file_scale(joint_type)
        unit = "rad" if joint_type is JointType.REVOLUTE else "mm"
        return (f"{name} = {value * scale:.3g} {unit}, identified over "
                f"{self.lower[joint] * scale:.3g}...{self.upper[joint] * scale:.3g}")


def _file_scale(joint_type: JointType) -> float:
    """From SI to the files' joint unit: rad, mm for a prismatic joint."""
    return 1.0 if joint_type is JointType.REVOLUTE else 1e3


# at use (fk, ik, correct), a joint counts as past the identified range beyond this share
# of the range's width on either side (the prediction's uncertainty grows smoothly)
RANGE_MARGIN_SHARE = 0.05


def warn_of_extrapolation(joint_range: JointRange | None, joints: np.ndarray,
                          joint_names: tuple[str, ...], joint_types: tuple[JointType, ...],
                          source: str, what: str, lines: tuple[int, ...] | None = None
                          ) -> str | None:
    """A :class:`~calibkit.errors.CalibkitWarning` (also returned) when configurations of
    ``joints`` (rows: the ``what`` of a command, on file ``lines`` if given, else 0-based
    rows) need a joint past ``joint_range``, the ranges a calibration (``source``) was
    identified over, by more than RANGE_MARGIN_SHARE of a range's width; None otherwise or
    without a recorded range. ``source``: the file of the rows (or what the rows are)."""
    if joint_range is None or not len(joints):
        return None
    past = joint_range.outside(joints, RANGE_MARGIN_SHARE)
    rows = [i for i, joint_list in enumerate(past) if joint_list]
    if not rows:
        return None
    # several rows of one line (ik's branches of a target) name it once
    named = list(dict.fromkeys(str(lines[i]) if lines is not None else str(i) for i in rows))
    shown = ", ".join(named[:SHOWN_LINES]) + (", ..." if len(named) > SHOWN_LINES else "")
    first = rows[0]
    examples = "; ".join(joint_range.describe(j, float(joints[first, j]), joint_types[j],
                                              joint_names[j]) for j in past[first])
    where = "on lines" if lines is not None else "in rows (0-based)"
    message = (f"{source}: {len(rows)} of the {len(joints)} {what} ({where} {shown}) need "
               f"joints past the ranges the calibration was identified over (first: "
               f"{examples}): there the calibrated model extrapolates, and its error can be "
               "several times what its validation showed; identify on poses that cover them")
    warnings.warn(message, CalibkitWarning, stacklevel=3)
    return message


