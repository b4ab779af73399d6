"""Is the identified model complete enough for the data? A score test of the complete model
at the fit.

The thesis model has 26 parameters where a full pose constrains 30 (4R + 2P + 6): it cannot
represent some base and tool errors (a tool tilted about y6; a base shifted along y0 when
the base is known). A fit with it still converges, with a residual that looks like model
error of any kind. At the fitted values, one Gauss-Newton step in the complete model's
columns (``complete`` with the same compliances) tells what the complete model would add:
the weighted sum of squares it would remove, ``ssq_reduction`` = |r|^2 - min_d |J_c d + r|^2
(the fitted model's own columns remove nothing at its optimum), over ``extra`` = rank(J_c) -
(fitted parameters) more parameters. The F statistic (reduction / extra) / (remaining /
(rows - rank J_c)) does not depend on the stated sigmas; with the sigmas right and the
fitted model complete enough it follows F(extra, rows - rank J_c). The predicted training
position RMS is that of the linearised residual after the step (for a problem too large to
hold its Jacobian, applied block by block as the Jacobian was built). A fit with a robust
loss is not at the least-squares optimum of its own columns, so the step would credit their
re-fit to the complete model: the check is made for the linear loss only (the caller's
choice).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg
import scipy.special

from calibkit.identification.identifiability import structural_identifiability
from calibkit.identification.identify import IdentificationResult, position_rms_m
from calibkit.identification.model_error_rule import UNDERSTATED_SIGMA_RATIO, p_text
from calibkit.identification.models import Model, candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import REDUCE_ABOVE_ROWS, evaluate, unit_scale
from calibkit.measurements import MeasurementKind
from calibkit.model.parameters import Quantity
from calibkit.units import MRAD_PER_RAD, m_to_mm

# the check warns when the complete model would remove this much of the training position RMS
# with a p-value below SIGNIFICANCE (real robots' non-geometric errors make any fit's
# residual exceed its noise; a complete model that helps only by a few per cent is no news)
MATERIAL_RMS_FRACTION = 0.10
SIGNIFICANCE = 1e-6
# A PRESS selection leaves out parameters that fit the training poses but do not generalise,
# so a training drop is no news there; but a fit that leaves over PRESS_MISSED_RATIO times
# what the sigmas predict, where the complete model's step would leave at most
# PRESS_AT_NOISE_RATIO times it (at p below PRESS_SIGNIFICANCE: the RMS ratios guard against
# noise, and 6 full poses leave the complete model 6 redundant equations, whose F test
# cannot reach 1e-6), left out errors of the robot: 6 UR5 poses, 1.05 mm down to 0.06 (noise
# 0.068), validated at 5.26 mm against the complete model's 0.41. The real TIAGo's PRESS
# fits (2.4-4.4 times the noise after the step) do not qualify. Whether so few poses
# estimate the complete model is another matter (a 6-pose Panda's validated at 27.8 mm
# against PRESS's 2.9): held-out poses tell (the step's validation RMS, ``stepped_values``).
PRESS_MISSED_RATIO = 3.0
PRESS_AT_NOISE_RATIO = 2.0
PRESS_SIGNIFICANCE = 1e-3
# the step recommended over a PRESS selection validates at least this share better
PRESS_HELD_OUT_GAIN = 0.05


# a link parameter identified this far from its nominal value (m, rad) is past what a
# calibration corrects (millimetres, milliradians): a fit from the nominal may stop in a
# local minimum there (review r223 numerics 1: truths 50 mm / 50 mrad off); the warning
# names that cause only then (review r223b: it had for a robot 1 mm off; r223c: for the
# TIAGo's theta6, its encoder's known 50 mrad, where the complete model's step shows an
# ordinary model error)
FAR_FROM_NOMINAL_M, FAR_FROM_NOMINAL_RAD = 0.02, 0.06


def far_from_nominal(space: ParameterSpace, values: np.ndarray) -> bool:
    """Whether a link parameter of ``values`` (not the base's or tool's six-dof transforms,
    whose start is guessed) is FAR_FROM_NOMINAL_M or _RAD from its nominal value."""
    for index in range(space.n_chain):
        parameter = space.table[index]
        if parameter.link in ("base", "tool"):
            continue
        limit = FAR_FROM_NOMINAL_M if parameter.unit is Quantity.LENGTH else \
            FAR_FROM_NOMINAL_RAD
        if abs(parameter.deviation(values[index])) > limit:
            return True
    return False


@dataclass(frozen=True)
class CompleteModelCheck:
    """What the complete model would add at a fit (module docstring); RMS in mm."""

    model: str
    extra_parameters: int
    ssq_reduction: float
    f_statistic: float
    p_value: float
    training_position_rms_mm: float
    predicted_position_rms_mm: float
    noise_position_rms_mm: float  # what the stated sigmas alone leave (model_error)
    # pose data: the same for the orientation error's norm (mrad); None for positions
    training_orientation_rms_mrad: float | None = None
    predicted_orientation_rms_mrad: float | None = None
    noise_orientation_rms_mrad: float | None = None
    # the fit's parameters were chosen by PRESS (its own warning: :meth:`press_warning_text`)
    selected: bool = False
    poses: int = 0  # the fit's identification poses
    # the fit's parameter vector after the step (SI; the complete model linearised at it)
    stepped_values: np.ndarray | None = field(default=None, compare=False, repr=False)
    complete_parameters: int = 0  # the complete model's identifiable parameters
    equations: int = 0  # the fit's equations
    # a link parameter of the fit FAR_FROM_NOMINAL_M or _RAD from its nominal value: where a
    # local minimum of the fit from the nominal is one of the causes the warning names
    far_from_nominal: bool = False

    @property
    def material(self) -> bool:
        """Whether the complete model would lower the training position RMS, or the
        orientation RMS of pose data, by at least MATERIAL_RMS_FRACTION of it and by as
        much of what the stated noise leaves, at a p-value below SIGNIFICANCE (noise-free
        data fitted to round-off: a drop of 1e-13 mm is no error of the model; a tool tilt
        can show in the orientations alone)."""
        def lowered(training, predicted, noise) -> bool:
            drop = training - predicted
            return drop >= MATERIAL_RMS_FRACTION * training and \
                drop >= MATERIAL_RMS_FRACTION * noise

        orientation = self.training_orientation_rms_mrad is not None and lowered(
            self.training_orientation_rms_mrad, self.predicted_orientation_rms_mrad,
            self.noise_orientation_rms_mrad)
        return self.p_value < SIGNIFICANCE and (orientation or lowered(
            self.training_position_rms_mm, self.predicted_position_rms_mm,
            self.noise_position_rms_mm))

    @property
    def explains_orientation(self) -> bool:
        """Pose data: whether the complete model's step would leave at most
        UNDERSTATED_SIGMA_RATIO times the orientation RMS that the stated sigmas predict, so
        that what the fit leaves over that is an error of the model, not sigmas too small
        (``ModelErrorIndicator.orientation_sigmas_warning_beside``); False for positions."""
        if self.predicted_orientation_rms_mrad is None or \
                self.noise_orientation_rms_mrad is None:
            return False
        return self.predicted_orientation_rms_mrad <= \
            UNDERSTATED_SIGMA_RATIO * self.noise_orientation_rms_mrad

    @property
    def explains_position(self) -> bool:
        """Whether the complete model's step would leave at most UNDERSTATED_SIGMA_RATIO
        times the position RMS that the sigmas predict, so that a model error explains what
        the fit leaves over that (``ModelErrorIndicator.orientation_sigmas_warning_beside``
        for the default position sigma)."""
        return self.predicted_position_rms_mm <= \
            UNDERSTATED_SIGMA_RATIO * self.noise_position_rms_mm

    @property
    def warning(self) -> str | None:
        """A warning when the check is :attr:`material` (the thesis or the offsets model),
        else None. ``offsets`` is a minimal model chosen as such, but one that leaves tens of
        times the noise (3 mm off a robot with millimetre link errors, exit 0) says so too."""
        if self.selected or self.model not in (Model.THESIS.value, Model.OFFSETS.value) \
                or not self.material:
            return None
        orientation = "" if self.training_orientation_rms_mrad is None else (
            f" and orientation RMS of {self.training_orientation_rms_mrad:.4g} mrad")
        lowered = "" if self.predicted_orientation_rms_mrad is None else (
            f" and {self.predicted_orientation_rms_mrad:.4g} mrad")
        return (f"the {self.model} model leaves a training position RMS of "
                f"{self.training_position_rms_mm:.4g} mm{orientation}; the complete model's "
                f"{self.extra_parameters} more parameters would lower them to about "
                f"{self.predicted_position_rms_mm:.4g} mm{lowered} (one Gauss-Newton step, "
                "F test "
                f"p {p_text(self.p_value)}): the data show an error the {self.model} model "
                "cannot represent (e.g. of the tool or base)"
                + (", or its fit stopped in a local minimum (on a robot tens of millimetres "
                   "or milliradians from its nominal model; the complete model, with a "
                   "six-dof base and tool, does not stop there)" if self.far_from_nominal
                   else "")
                + "; identify with `model` complete")

    @property
    def press_missed(self) -> bool:
        """Whether a PRESS selection left out errors the data show: the fit leaves over
        PRESS_MISSED_RATIO times the sigmas' noise and the complete model's step at most
        PRESS_AT_NOISE_RATIO times it, at p below PRESS_SIGNIFICANCE."""
        noise = self.noise_position_rms_mm
        return self.selected and self.p_value < PRESS_SIGNIFICANCE and noise > 0 and \
            self.training_position_rms_mm > PRESS_MISSED_RATIO * noise and \
            self.predicted_position_rms_mm <= PRESS_AT_NOISE_RATIO * noise

    def press_warning_text(self, sigmas: str = "the stated sigmas",
                           held_out: tuple[float, float, int] | None = None) -> str | None:
        """:attr:`press_missed`'s warning (None without it); ``sigmas``: what set the noise
        ("the stated sigmas", "the default `sigma_position_m`"); ``held_out``: (this
        fit's, the step's position RMS in mm, poses) on held-out poses, which decide the
        advice (None: none held out)."""
        if not self.press_missed:
            return None
        noise = self.noise_position_rms_mm
        found = (f"PRESS left out {self.extra_parameters} parameters of the complete model "
                 f"that would bring the training position RMS from "
                 f"{self.training_position_rms_mm:.4g} mm to about "
                 f"{self.predicted_position_rms_mm:.3g} mm, within "
                 f"{PRESS_AT_NOISE_RATIO:g} times the {noise:.3g} mm {sigmas} leave (one "
                 f"Gauss-Newton step, F test p {p_text(self.p_value)}): the error this fit "
                 "leaves is most likely theirs")
        if held_out is None:
            return (found + f"; whether {self.poses} poses ({self.equations} equations) "
                    f"estimate the complete model's {self.complete_parameters} parameters "
                    "well, only held-out poses tell: compare it (no `parameter_selection`) on "
                    "held-out poses, or identify on more poses")
        this, stepped, count = held_out
        if not stepped < (1.0 - PRESS_HELD_OUT_GAIN) * this:  # too few poses for either
            return (found + f", but the step validates at {stepped:.4g} mm position RMS on "
                    f"the {count} held-out poses, no better than this fit's {this:.4g} mm: "
                    f"{self.poses} poses estimate neither well; identify on more poses")
        return (found + f", and the step validates at {stepped:.4g} mm position RMS on the "
                f"{count} held-out poses against this fit's {this:.4g} mm: identify the "
                "complete model (no `parameter_selection`), or on more poses")

    def summary(self) -> dict:
        """The ``complete_model`` entry of summary.json's ``model_error``."""
        return {"model": self.model, "extra_parameters": self.extra_parameters,
                "f_statistic": self.f_statistic, "p_value": self.p_value,
                "training_position_rms_mm": self.training_position_rms_mm,
                "predicted_position_rms_mm": self.predicted_position_rms_mm,
                "training_orientation_rms_mrad": self.training_orientation_rms_mrad,
                "predicted_orientation_rms_mrad": self.predicted_orientation_rms_mrad,
                "warning": self.warning,
                "parameter_selection": "press" if self.selected else "qr",
                "means": "one Gauss-Newton step of the complete model (same compliances) "
                         "from the fit: the training position (and orientation) RMS it "
                         "would leave, and the F test of its extra parameters"}


def complete_model_check(problem: CalibrationProblem, result: IdentificationResult,
                         compliance_joints: Sequence[int] = (),
                         fixed: Sequence[str] = (),
                         selected: bool = False) -> CompleteModelCheck | None:
    """The check of ``result`` (a fit to ``problem``'s data; ``compliance_joints``: the
    0-based joints whose compliances it had as candidates; ``fixed``: the parameters it kept
    at their start values, which the complete model keeps too; ``selected``: its parameters
    were chosen by PRESS, from whichever model); None for the complete model itself (unless
    ``selected``), or when the complete model adds no parameter."""
    if (result.model == Model.COMPLETE.value and not selected) or result.model_error is None:
        return None
    space, kind, free = problem.space, problem.measurements.kind, result.free
    kept = {space.table.index(name) for name in fixed}
    # the fit's joint gains stay candidates (the same model of the joints, as compliances)
    gains = [k for k, i in enumerate(space.gain_indices) if i in result.structural.candidates]
    candidates = [i for i in candidate_parameters(space, Model.COMPLETE.value, kind,
                                                  compliance=compliance_joints, gains=gains)
                  if i not in kept]
    complete = list(structural_identifiability(space, kind, space.structure_values(
        result.start), candidates).identifiable)
    at = evaluate(problem, result.estimate, complete,
                  reduced=problem.n_rows > REDUCE_ABOVE_ROWS)
    matrix, vector = at.matrix, at.residual if at.jacobian is not None else at.vector
    singular = np.linalg.svd(matrix, compute_uv=False)
    rank = int(np.sum(singular > singular[0] * 1e-10)) if singular.size else 0
    extra = rank - len(free)
    dof = problem.n_equations - rank
    if extra <= 0 or dof <= 0:  # nothing to add, or no redundant equation to test it with
        return None
    step = scipy.linalg.lstsq(matrix, -vector, cond=1e-10)[0]
    after = vector + matrix @ step
    ssq, remaining = float(vector @ vector), float(after @ after)
    reduction = max(ssq - remaining, 0.0)
    f_statistic = (reduction / extra) / (remaining / dof) if remaining > 0 else float("inf")
    p_value = float(scipy.special.fdtrc(extra, dof, f_statistic))  # F's survival function
    if at.jacobian is None:  # the residual after the step, block by block as the Jacobian
        after = at.residual.copy()
        scale = unit_scale(problem, complete)
        for rows, residual, jacobian in problem.weighted_blocks(
                result.estimate, np.asarray(complete, dtype=int)):
            after[rows] = residual + (jacobian * scale) @ step
    orientation: tuple[float | None, ...] = (None, None, None)
    if kind is MeasurementKind.POSE:
        sigma_rotation = problem.measurements.pose_sigma_rotation()
        orientation = (_orientation_rms_mrad(problem, at.residual),
                       _orientation_rms_mrad(problem, after),
                       float(np.sqrt(np.mean(np.sum(sigma_rotation ** 2, axis=1)))
                             * MRAD_PER_RAD))
    stepped = np.array(result.estimate, dtype=float)
    stepped[complete] += unit_scale(problem, complete) * step
    return CompleteModelCheck(result.model, extra, reduction, float(f_statistic), p_value,
                              result.model_error.training_position_rms_mm,
                              m_to_mm(position_rms_m(problem.measurements, after)),
                              result.model_error.noise_position_rms_mm,
                              training_orientation_rms_mrad=orientation[0],
                              predicted_orientation_rms_mrad=orientation[1],
                              noise_orientation_rms_mrad=orientation[2],
                              selected=selected, poses=len(problem.measurements),
                              stepped_values=stepped, complete_parameters=rank,
                              far_from_nominal=far_from_nominal(space, result.estimate),
                              equations=problem.n_equations)


def _orientation_rms_mrad(problem: CalibrationProblem, weighted_residual: np.ndarray
                          ) -> float:
    """RMS over poses of the orientation error norm (mrad) of weighted residual rows."""
    sigma = problem.measurements.sigma_rows()  # (n, 6): position, then orientation
    error = weighted_residual.reshape(sigma.shape)[:, 3:] * sigma[:, 3:]
    return float(np.sqrt(np.mean(np.sum(error ** 2, axis=1))) * MRAD_PER_RAD)
