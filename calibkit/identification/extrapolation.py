"""Where a calibration extrapolates: held-out poses at which the calibrated model's predicted
position is far less certain than at any pose it was identified on.

The predicted position of a measured point at joints q has, through the estimate's error,
the covariance J(q) C J(q)^T (J: the point's position rows of the identification Jacobian, C:
the fit's parameter covariance, with its variance factor: a-posteriori, from the residuals,
when the file states no sigmas, so that a model error then widens it as it widens the
residuals; 1 for sigmas a file states). Its standard error here is the square root of that
covariance's trace (the RMS length of the predicted position's error), averaged over the
pose's points in the square.

A D-optimal design puts its largest prediction variance at its own poses (Kiefer-Wolfowitz);
a held-out pose whose standard error exceeds EXTRAPOLATION_FACTOR times the largest over the
identification poses, and the noise its own sigmas state (times the square root of the
variance factor: the noise the fit found), lies where the data did not tie
the model down: past a joint's identified range, or in a combination of joints the poses did
not cover. There the calibration's error grows without the residuals showing it: on the real
TIAGo (../shared/data/tiago_mocap, the complete model fitted on 37 postures of marker 1, BL,
as its protocol scores) the two held-out postures flagged had standard errors of 7 and 11 mm,
against at most 1.8 mm at the identification poses, and missed by 16 and 21 mm; the others'
largest error was 4.7 mm."""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from calibkit.errors import CalibkitWarning
from calibkit.identification.accuracy import pose_errors
from calibkit.identification.model_error_rule import leaves_model_error
from calibkit.identification.problem import BLOCK_POSES, CalibrationProblem, ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet, geometry_only
from calibkit.model.joint_range import JointRange
from calibkit.model.joints import JointType
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.units import m_to_mm

if TYPE_CHECKING:  # fk and correct use this module without identify's solvers (scipy.optimize)
    from calibkit.identification.identify import IdentificationResult

# a held-out pose's predicted standard error over this many times the identification
# poses' largest is extrapolation (a factor 4 in variance)
EXTRAPOLATION_FACTOR = 2.0
SHOWN_LINES = 10
# a standard error below this (m) is a noise-free fit's rounding, not an uncertainty
MIN_STD_M = 1e-6
SHOWN_RANGES = 2  # flagged poses whose joints past their ranges the warning names


def predicted_position_std_m(problem: CalibrationProblem, values: np.ndarray,
                             free: np.ndarray, covariance: np.ndarray) -> np.ndarray:
    """Per pose of ``problem``'s measurements, the standard error (m) of the predicted
    position at ``values`` through ``covariance`` (over the parameters ``free``): the square
    root of the mean over the pose's points of trace(J C J^T). The measured values do not
    enter it (the Jacobian of data equal to the prediction: a design's too)."""
    measurements = problem.measurements
    if len(measurements) > BLOCK_POSES:  # a large file's whole Jacobian is not held
        return np.concatenate([predicted_position_std_m(
            CalibrationProblem(problem.space, measurements.subset(np.arange(
                first, min(first + BLOCK_POSES, len(measurements))))), values, free,
            covariance) for first in range(0, len(measurements), BLOCK_POSES)])
    _, jacobian = problem.residuals(values, jacobian=True, columns=free, at_model=True)
    blocks = jacobian.reshape(len(measurements), measurements.rows_per_pose, len(free))
    position = blocks[:, :3] if measurements.kind is MeasurementKind.POSE else blocks
    points = measurements.seen_mask().sum(axis=1)  # a marker not seen: zero rows
    # trace(J C J^T) row by row: sum over the rows of (J C) * J
    variance = np.einsum("nrc,cd,nrd->n", position, covariance, position) / points
    return np.sqrt(np.maximum(variance, 0.0))


def tool_position_std_m(space: ParameterSpace, values: np.ndarray,
                        covariance: ParameterCovariance, joints: np.ndarray) -> np.ndarray:
    """Per configuration (rows of ``joints``, rad and m), the standard error (m) of the tool
    point's position of ``space`` (the calibrated robot's chain, and its compliances under the
    gravity at use if it has them) at ``values`` through ``covariance`` (of the calibrated
    parameters, by name; a recorded parameter the space lacks, a compliance not used, drops
    out: its marginal). Zero where none of the recorded parameters is in the space."""
    return _position_std_m(space, values, covariance, joints, ())


def marker_position_std_m(space: ParameterSpace, values: np.ndarray,
                          covariance: ParameterCovariance, joints: np.ndarray) -> np.ndarray:
    """:func:`tool_position_std_m` at the markers of ``space`` (its values the offsets):
    the RMS over the markers, as :func:`predicted_position_std_m` of marker data."""
    return _position_std_m(space, values, covariance, joints, space.marker_ids)


def _position_std_m(space: ParameterSpace, values: np.ndarray,
                    covariance: ParameterCovariance, joints: np.ndarray,
                    marker_ids: tuple[int, ...]) -> np.ndarray:
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    names = space.table.names
    kept = [k for k, name in enumerate(covariance.names) if name in names]
    if not kept or not len(joints):
        return np.zeros(len(joints))
    columns = np.array([space.table.index(covariance.names[k]) for k in kept])
    design = geometry_only(joints, MeasurementKind.POSITION, marker_ids) if marker_ids else \
        geometry_only(joints, MeasurementKind.POSE)
    return predicted_position_std_m(CalibrationProblem(space, design), values, columns,
                                    covariance.matrix[np.ix_(kept, kept)])


def warn_of_uncertain_prediction(std_m: np.ndarray, largest: float | None, point: str,
                                 source: str | None, what: str,
                                 lines: tuple[int, ...] | None = None,
                                 compliance: bool = False,
                                 noise_m: float | None = None) -> str | None:
    """A :class:`~calibkit.errors.CalibkitWarning` (also returned) naming the rows (the
    ``what`` of a command, on file ``lines`` if given, else 0-based rows) whose standard
    error ``std_m`` at the ``point`` ("tool point", "marker", ...) exceeds
    EXTRAPOLATION_FACTOR times ``largest``, its largest over the identification poses, and
    MIN_STD_M and the measurement noise ``noise_m`` (if known), as :func:`extrapolation`
    judges held-out poses; None otherwise or without ``largest``. ``source``: the rows' file (None:
    none); ``compliance``: compliances are used (their uncertainty grows with the load at
    use)."""
    std_m = np.asarray(std_m, dtype=float)
    if largest is None or not len(std_m):
        return None
    rows = np.flatnonzero((std_m > EXTRAPOLATION_FACTOR * largest) & (std_m > MIN_STD_M)
                          & (std_m > (0.0 if noise_m is None else noise_m)))
    if not len(rows):
        return None
    named = [str(lines[i]) if lines is not None else str(i) for i in rows]
    shown = ", ".join(named[:SHOWN_LINES]) + (", ..." if len(named) > SHOWN_LINES else "")
    where = ("on line" if len(rows) == 1 else "on lines") if lines is not None else \
        ("row, 0-based," if len(rows) == 1 else "rows, 0-based,")
    spread = _span(tuple(m_to_mm(float(v)) for v in std_m[rows]))
    message = ("" if source is None else f"{source}: ") + (
        f"{len(rows)} of the {len(std_m)} {what} ({where} {shown}) "
        f"{'has' if len(rows) == 1 else 'have'} a predicted standard error of {spread} mm "
        f"at the {point}, over {EXTRAPOLATION_FACTOR:g} times the largest at an identification "
        f"pose ({m_to_mm(largest):.3g} mm)"
        # the noise, where it is the higher bar, also decides which rows are named
        + (f" and over the identification noise ({m_to_mm(noise_m):.3g} mm)"
           if noise_m is not None and noise_m > EXTRAPOLATION_FACTOR * largest else "")
        + ": there the calibration extrapolates; identify on "
        f"poses near {'it' if len(rows) == 1 else 'them'}"
        + (", under the payload of use," if compliance else "") + " to use it there")
    warnings.warn(message, CalibkitWarning, stacklevel=3)
    return message


def position_noise_m(data: MeasurementSet, variance_factor: float) -> np.ndarray:
    """Per pose, the RMS length of a position error the pose's own sigmas state, times the
    square root of a fit's ``variance_factor`` (m): sqrt(f (sx^2 + sy^2 + sz^2))."""
    return np.sqrt(variance_factor * np.sum(np.asarray(data.sigma_position) ** 2, axis=1))


@dataclass(frozen=True, eq=False)
class Extrapolation:
    """Every held-out pose's file line, predicted standard error and validation error (m;
    the RMS over its points), which of them lie where the calibration extrapolates
    (``flagged``), the identification poses' largest standard error (m), and per flagged pose
    its joints past the identified ranges; the rest is derived from these."""

    line_numbers: tuple[int, ...]
    pose_std_m: np.ndarray
    pose_error_m: np.ndarray
    flagged: np.ndarray                # bool, per held-out pose
    identification_std_max_m: float
    outside_range: tuple[str, ...]     # per flagged pose, its joints past their range
    source: str
    pose_points: np.ndarray  # per held-out pose, the points it saw (markers not seen: fewer)

    @property
    def lines(self) -> tuple[int, ...]:
        """The flagged poses' file lines."""
        return tuple(int(line) for line, f in zip(self.line_numbers, self.flagged) if f)

    @property
    def std_mm(self) -> tuple[float, ...]:
        """The flagged poses' predicted standard errors (mm)."""
        return tuple(m_to_mm(float(v)) for v in self.pose_std_m[self.flagged])

    @property
    def error_mm(self) -> tuple[float, ...]:
        """The flagged poses' validation errors (mm)."""
        return tuple(m_to_mm(float(v)) for v in self.pose_error_m[self.flagged])

    @property
    def identification_std_max_mm(self) -> float:
        """The identification poses' largest predicted standard error (mm)."""
        return m_to_mm(self.identification_std_max_m)

    @property
    def validation_std_max_mm(self) -> float:
        """The held-out poses' largest predicted standard error (mm)."""
        return m_to_mm(float(np.max(self.pose_std_m)))

    @property
    def rms_mm(self) -> float:
        """The validation position RMS (mm)."""
        return m_to_mm(_rms(self.pose_error_m, self.pose_points))

    @property
    def rms_without_mm(self) -> float | None:
        """The validation position RMS without the flagged poses (mm); None when every
        held-out pose is flagged."""
        kept = ~self.flagged
        return m_to_mm(_rms(self.pose_error_m[kept], self.pose_points[kept])) \
            if kept.any() else None

    @property
    def pose_std_mm(self) -> np.ndarray:
        """Every held-out pose's predicted standard error (mm): the report's figure."""
        return m_to_mm(self.pose_std_m)

    @property
    def pose_error_mm(self) -> np.ndarray:
        """Every held-out pose's validation error (mm): the report's figure."""
        return m_to_mm(self.pose_error_m)

    @property
    def warning(self) -> str | None:
        """One line naming the poses, None if there are none."""
        if not self.lines:
            return None
        several = len(self.lines) > 1
        shown = ", ".join(str(line) for line in self.lines[:SHOWN_LINES]) + \
            (", ..." if len(self.lines) > SHOWN_LINES else "")
        past = [f"line {line}: {text}" for line, text in zip(self.lines, self.outside_range)
                if text]
        past = past[:SHOWN_RANGES] + (["and more"] if len(past) > SHOWN_RANGES else [])
        spread = "their predicted positions there have standard errors" if several else \
            "its predicted position there has a standard error"
        return (f"{self.source}: the held-out {'poses on lines' if several else 'pose on line'}"
                f" {shown} {'lie' if several else 'lies'} where the calibration extrapolates:"
                f" {spread} of {_span(self.std_mm)} mm, over {EXTRAPOLATION_FACTOR:g} "
                f"times the largest at an identification pose "
                f"({self.identification_std_max_mm:.3g} mm), and "
                f"{'they miss' if several else 'it misses'} by {_span(self.error_mm)} mm"
                + ("" if self.rms_without_mm is None else
                   f" (validation RMS {self.rms_mm:.4g} mm with "
                   f"{'them' if several else 'it'}, {self.rms_without_mm:.4g} mm without)")
                + (f"; past the identified joint ranges: {'; '.join(past)}" if past else "")
                + f". Identify on poses near {'them' if several else 'it'} to use the "
                "calibration there")

    def summary(self) -> dict:
        """summary.json's ``extrapolation``."""
        return {"lines": list(self.lines), "predicted_std_mm": list(self.std_mm),
                "error_mm": list(self.error_mm),
                "identification_predicted_std_max_mm": self.identification_std_max_mm,
                "validation_predicted_std_max_mm": self.validation_std_max_mm,
                "rms_position_mm": self.rms_mm, "rms_position_without_mm": self.rms_without_mm,
                "outside_joint_range": list(self.outside_range),
                "factor": EXTRAPOLATION_FACTOR,
                # every held-out pose's file line and position error (mm, RMS over its points)
                "validation_lines": [int(line) for line in self.line_numbers],
                "validation_error_mm": [float(v) for v in self.pose_error_mm]}


def _span(values: tuple[float, ...]) -> str:
    low, high = min(values), max(values)
    return f"{low:.3g}" if f"{low:.3g}" == f"{high:.3g}" else f"{low:.3g}-{high:.3g}"


def extrapolation(space: ParameterSpace, result: IdentificationResult, values: np.ndarray,
                  identification: MeasurementSet, validation: MeasurementSet,
                  joint_types: tuple[JointType, ...], joint_names: tuple[str, ...],
                  held_out_space: ParameterSpace | None = None) -> Extrapolation | None:
    """The held-out poses of ``validation`` where the fit ``result`` (at ``values``, in the
    chart and frame of ``space``, the fit's own; identified on ``identification``)
    extrapolates; None without held-out poses or a covariance (nothing free).
    ``held_out_space``: ``space`` with the payload the held-out poses were measured with
    (default: ``space``, the identification's)."""
    free = np.asarray(result.free, dtype=int)
    if not len(validation) or not len(free):
        return None
    covariance = np.asarray(result.covariance)
    at_identification = predicted_position_std_m(CalibrationProblem(space, identification),
                                                 values, free, covariance)
    problem = CalibrationProblem(space if held_out_space is None else held_out_space,
                                 validation)
    std = predicted_position_std_m(problem, values, free, covariance)
    largest = float(np.max(at_identification))
    flagged = (std > EXTRAPOLATION_FACTOR * largest) & (std > MIN_STD_M) \
        & (std > position_noise_m(validation, result.position_variance_factor))
    position_error, _ = pose_errors(problem, values)  # (n, K, 3)
    error = np.sqrt(np.nanmean(np.sum(position_error ** 2, axis=2), axis=1))  # points seen
    ranges = JointRange.of(identification.joints)
    joints = validation.joints[flagged]
    outside = tuple(ranges.describe_past(q, past, joint_types, joint_names)
                    for q, past in zip(joints, ranges.outside(joints, joint_types)))
    return Extrapolation(tuple(validation.line_numbers), std, error, flagged, largest, outside,
                         validation.source, validation.seen_mask().sum(axis=1))


def _rms(pose_errors_m: np.ndarray, points: np.ndarray) -> float:
    """RMS over the points of poses with these per-pose errors (each the RMS over its
    ``points`` points)."""
    return float(np.sqrt(np.sum(points * pose_errors_m ** 2) / np.sum(points)))


def unexplained_error_warning(covariance: ParameterCovariance) -> str | None:
    """The warning for a calibration whose fit left an error its sigmas do not explain
    (``covariance.model_error_ratio`` past identify's rule,
    :func:`~calibkit.identification.identify.leaves_model_error`): the predicted standard
    error leaves it out, the new-measurement spread includes it; None otherwise (or not
    recorded)."""
    ratio = covariance.model_error_ratio
    if ratio is None or not leaves_model_error(ratio, covariance.sigmas_stated):
        return None
    unexplained = covariance.unexplained_position_rms_m
    sigmas = "its stated sigmas" if covariance.sigmas_stated else "the default sigmas"
    left = "" if unexplained is None else \
        f", {m_to_mm(unexplained):.3g} mm per point unexplained (model error and noise)"
    return (f"the calibration's fit left a position RMS {ratio:.3g} times what {sigmas} "
            f"predict{left}: predicted_std_mm (predicted_std_m) covers the identified "
            "parameters' and the registration's uncertainty only; new_measurement_std_mm "
            "(new_measurement_std_m) includes the fit's unexplained error, the spread to "
            "expect of the positions reached")
