"""The range of each joint over the poses a calibration was identified on, and the warning
when a command (fk, ik, correct) needs joints past it: there the calibrated model extrapolates
(:mod:`calibkit.identification.extrapolation` measures how far at held-out poses)."""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.model.joints import JointType

_SHOWN_LINES = 10  # file lines a warning names, then "..."
# at use (fk, ik, correct), a joint counts as past the identified range beyond this share of
# the range's width on either side (the prediction's uncertainty grows smoothly), and at
# least RANGE_MARGIN_FLOOR (rad, m: a joint held still while measured, its encoder's jitter)
RANGE_MARGIN_SHARE = 0.05
RANGE_MARGIN_FLOOR = 1e-3


@dataclass(frozen=True, eq=False)
class JointRange:
    """The range of each joint (rad; m for a prismatic one) over the poses a calibration was
    identified on: ``lower`` <= ``upper``, finite, one entry per joint (else an
    :class:`~calibkit.errors.InvalidOption` naming ``joint_range``)."""

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        try:
            lower, upper = (np.array(v, dtype=float) for v in (self.lower, self.upper))
        except (TypeError, ValueError, OverflowError):
            lower = upper = np.empty((0, 0))
        if not (lower.ndim == 1 and lower.shape == upper.shape and lower.size
                and np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))
                and np.all(lower <= upper)):
            raise InvalidOption("joint_range", self, "a JointRange of finite lower <= upper "
                                "bounds, one per joint (rad, m)",
                                shown=f"lower {self.lower!r}, upper {self.upper!r}"[:120])
        lower.flags.writeable = upper.flags.writeable = False
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @classmethod
    def of(cls, joints: np.ndarray) -> JointRange:
        """The range of the configurations ``joints`` (rows, at least one)."""
        joints = np.asarray(joints, dtype=float)
        if joints.ndim != 2 or not joints.size:
            raise InvalidOption("joints", joints, "configurations as rows (n >= 1, N)",
                                shown=f"an array of shape {joints.shape}")
        return cls(joints.min(axis=0), joints.max(axis=0))

    def outside(self, joints: np.ndarray, joint_types: tuple[JointType, ...]
                ) -> list[list[int]]:
        """Per configuration (rows of ``joints``), the 0-based joints outside the range,
        widened on each side by RANGE_MARGIN_SHARE of its width (at least
        RANGE_MARGIN_FLOOR); a revolute joint is inside when its value a whole number of
        turns away is (the same placement of the arm)."""
        joints = np.asarray(joints, dtype=float)
        widen = np.maximum(RANGE_MARGIN_SHARE * (self.upper - self.lower), RANGE_MARGIN_FLOOR)
        low, high = self.lower - widen, self.upper + widen
        revolute = np.array([t is JointType.REVOLUTE for t in joint_types])
        # a revolute value's turns moved to the first at or above the widened range's low end
        turned = np.where(revolute, low + np.mod(joints - low, 2 * np.pi), joints)
        beyond = (turned < low) | (turned > high)
        return [np.flatnonzero(row).tolist() for row in beyond]

    def record(self, joint_types: tuple[JointType, ...]) -> list[list[float]]:
        """parameters.json's ``identified_range`` per joint: [low, high] in rad (mm for a
        prismatic joint)."""
        return [[float(v * joint_unit(t)[0]) for v in (low, high)]
                for low, high, t in zip(self.lower, self.upper, joint_types)]

    def describe(self, joint: int, value: float, joint_type: JointType, name: str,
                 length_unit: str = "mm") -> str:
        """'q3 = -3.14 rad, identified over -2.854...-0.06086' (a prismatic joint in
        ``length_unit``, mm or m)."""
        scale, unit = joint_unit(joint_type, length_unit)
        return (f"{name} = {value * scale:.4g} {unit}, identified over "
                f"{self.lower[joint] * scale:.4g}...{self.upper[joint] * scale:.4g}")

    def describe_past(self, q: np.ndarray, joints: list[int],
                      joint_types: tuple[JointType, ...], joint_names: tuple[str, ...],
                      length_unit: str = "mm") -> str:
        """:meth:`describe` of each of ``joints`` (past the range, from :meth:`outside`) of
        the configuration ``q``, joined by '; '."""
        return "; ".join(self.describe(j, float(q[j]), joint_types[j], joint_names[j],
                                       length_unit) for j in joints)


# a prismatic joint whose values all lie below this share of its identified range's extent,
# and inside that range once multiplied by 1000, was read in the wrong length unit
UNIT_SLIP_SHARE = 0.01
# A joint read in the wrong unit is refused only if, times 1000, its values also spread
# over this share of the range they are judged against (the URDF's limits for identify's
# measurements, the identified range for fk's and correct's joints): a calibration moves
# its track (a file in metres: 0.31...5.62 "mm" of a 0...6000 mm track), while a track
# parked near 0 mm (its home) is good data that the two rules above alone refuse (review
# r221c: fk refused a track at home, 0 mm in every row, beside a range identified from
# 0.003 mm). Good data meeting all three stay within the range's first thousandth (6 mm of
# a 6 m track) yet spread over a ten-thousandth of it (0.6 mm): no pose design does that
# (a parked track moves by its encoder's jitter, microns; a moved one far past 6 mm), and
# such data identify nothing of the joint (identify says it barely moves);
# --ignore-joint-limits accepts them
UNIT_SLIP_SPREAD_SHARE = 0.1


def check_prismatic_units(joint_range: JointRange | None, joints: np.ndarray,
                          joint_names: tuple[str, ...], joint_types: tuple[JointType, ...],
                          source: str | None, length_unit: str = "mm") -> None:
    """An InputError naming ``length_unit`` where a prismatic joint's values (rows of
    ``joints``, SI) are a thousandth of what the calibration was identified over
    (:func:`refuse_unit_slip`: a file in metres read as mm, a TIAGo's torso at
    0.0149...0.350 mm, which its range's margin and its limits, from 0, let pass), spread
    over UNIT_SLIP_SPREAD_SHARE of it once multiplied by 1000: rows at one place (a track
    parked at its home, 0 mm, inside a range identified from 0: review r221c) are accepted.
    Nothing without a recorded range. The command line skips it with
    --ignore-joint-limits."""
    if joint_range is None or not len(joints):
        return
    refuse_unit_slip(joint_range.lower, joint_range.upper, joints, joint_names, joint_types,
                     source, length_unit, "the calibration was identified over",
                     UNIT_SLIP_SPREAD_SHARE, accepted_by="`check_joint_limits=False`")


def refuse_unit_slip(lower: np.ndarray, upper: np.ndarray, joints: np.ndarray,
                     joint_names: tuple[str, ...], joint_types: tuple[JointType, ...],
                     source: str | None, length_unit: str, against: str,
                     min_spread_share: float = 0.0, columns: list[str] | None = None,
                     accepted_by: str = "") -> None:
    """An InputError naming ``length_unit`` where a prismatic joint's values (rows of
    ``joints``, SI) are a thousandth of the range ``lower``..``upper`` (``against``: what
    that range is): all within UNIT_SLIP_SHARE of its extent, inside it (widened by
    RANGE_MARGIN_SHARE) once multiplied by 1000, and, times 1000, spread over at least
    ``min_spread_share`` of its width (0: any, as one row of fk's). Nothing for a range not
    finite or narrower than 10 RANGE_MARGIN_FLOOR. ``columns``: the joints' columns in the
    file (the message names the one); ``accepted_by``: the option that accepts the rows
    anyway, named in the message."""
    joints = np.asarray(joints, dtype=float)
    if not len(joints):
        return
    for j, joint_type in enumerate(joint_types):
        if joint_type is not JointType.PRISMATIC:
            continue
        low, high = float(lower[j]), float(upper[j])
        if not (np.isfinite(low) and np.isfinite(high) and high - low > 10 * RANGE_MARGIN_FLOOR):
            continue
        extent = max(abs(low), abs(high))
        values = joints[:, j]
        widen = max(RANGE_MARGIN_SHARE * (high - low), RANGE_MARGIN_FLOOR)
        if np.all(np.abs(values) < UNIT_SLIP_SHARE * extent) and \
                np.all((1000 * values >= low - widen) & (1000 * values <= high + widen)) and \
                1000 * np.ptp(values) >= min_spread_share * (high - low):
            scale, unit = joint_unit(joint_type, length_unit)
            accepted = f"; {accepted_by} accepts them as they are" if accepted_by else ""
            raise InputError(
                f"{joint_names[j]} (prismatic) is {values.min() * scale:.4g}..."
                f"{values.max() * scale:.4g} {unit} in every row, a thousandth of the "
                f"{low * scale:.4g}...{high * scale:.4g} {unit} {against}: is the file in "
                f"another length unit (check `length_unit`{accepted})?", file=source,
                column=None if columns is None else columns[j])


def joint_unit(joint_type: JointType, length_unit: str = "mm") -> tuple[float, str]:
    """(scale from SI, unit) of a joint value in a file: rad, or ``length_unit`` (mm or m)
    for a prismatic joint."""
    if joint_type is JointType.REVOLUTE:
        return 1.0, "rad"
    return (1.0, "m") if length_unit == "m" else (1e3, "mm")


def warn_of_extrapolation(joint_range: JointRange | None, joints: np.ndarray,
                          joint_names: tuple[str, ...], joint_types: tuple[JointType, ...],
                          source: str | None, what: str, lines: tuple[int, ...] | None = None,
                          length_unit: str = "mm", per_line: bool = False) -> str | None:
    """A :class:`~calibkit.errors.CalibkitWarning` (also returned) when configurations of
    ``joints`` (rows: the ``what`` of a command, on file ``lines`` if given, else 0-based
    rows) need a joint past ``joint_range``, the ranges a calibration was identified over,
    by more than its margin (:meth:`JointRange.outside`); None otherwise or without a
    recorded range. ``source``: the file of the rows (None: none); ``length_unit``: the
    file's, for a prismatic joint's value; ``per_line``: the rows are several per line
    (ik's solutions of each target), counted and named by line as the ``what``."""
    message = extrapolation_message(joint_range, joints, joint_names, joint_types, source,
                                    what, lines, length_unit, per_line)
    if message is not None:
        warnings.warn(message, CalibkitWarning, stacklevel=3)
    return message


def extrapolation_message(joint_range: JointRange | None, joints: np.ndarray,
                          joint_names: tuple[str, ...], joint_types: tuple[JointType, ...],
                          source: str | None, what: str, lines: tuple[int, ...] | None = None,
                          length_unit: str = "mm", per_line: bool = False,
                          validated: str | None = None) -> str | None:
    """:func:`warn_of_extrapolation`'s message, not emitted (identify lists it among its
    warnings, for its held-out rows); ``validated``: what the rows' validation found there
    (identify's), said instead of "neither fitted nor validated"."""
    if joint_range is None or not len(joints):
        return None
    past = joint_range.outside(joints, joint_types)
    rows = [i for i, joint_list in enumerate(past) if joint_list]
    if not rows:
        return None
    named = list(dict.fromkeys(str(lines[i]) if lines is not None else str(i) for i in rows))
    total = len(set(lines)) if per_line and lines is not None else len(joints)
    count = len(named) if per_line else len(rows)
    shown = ", ".join(named[:_SHOWN_LINES]) + (", ..." if len(named) > _SHOWN_LINES else "")
    first = rows[0]
    examples = joint_range.describe_past(joints[first], past[first], joint_types, joint_names,
                                         length_unit)
    where = ("on line" if len(named) == 1 else "on lines") if lines is not None else \
        ("row, 0-based," if len(named) == 1 else "rows, 0-based,")
    need = ("has a solution that needs" if count == 1 else "have solutions that need") \
        if per_line else ("needs" if count == 1 else "need")
    message = ("" if source is None else f"{source}: ") + (
        f"{count} of the {total} {what} ({where} {shown}) {need} joints past the ranges the "
        f"calibration was identified over (first: {examples}): there the calibrated model "
        f"extrapolates, {'neither fitted nor validated' if validated is None else validated}; "
        "identify on poses that cover them")
    return message
