"""Identification from start to uncertainty: model candidates, identifiability on the model
and on the design, the solver, covariance, observability and suspected outliers."""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np
import scipy.linalg

from calibkit.arguments import flag, instance, number, parameter_names
from calibkit.blas_threads import single_blas_thread
from calibkit.dynamics.compliance_parameters import is_compliance_name
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import tilt_rad
from calibkit.errors import (
    CalibkitError,
    InputError,
    InvalidOption,
    NoConvergence,
    NumericalError,
    RankDeficient,
    choice,
)
from calibkit.identification.compliance import (
    NONE,
    ComplianceOptions,
    chosen_joint_indices,
    compliance_joints,
    gravity_of_placed_base,
)
from calibkit.identification.compliance_report import ComplianceFit, compliance_fit
from calibkit.identification.identifiability import (
    NEGLIGIBLE_INERTIAL_FRACTION,
    Identifiability,
    classify_columns,
    negligible_torques,
    structural_identifiability,
)
from calibkit.identification.model_error_rule import (
    LARGE_MODEL_ERROR_RATIO,
    SIGMA_TEST_FALSE_ALARM,
    UNDERSTATED_SIGMA_RATIO,
    chi_square_p_value,
    p_text,
    sigmas_rejected,
    variance_ratio_p_value,
)
from calibkit.identification.models import Model, candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.robust_covariance import resisted_rows, robust_covariance_scaled
from calibkit.identification.serial_correlation import SerialCorrelation, serial_correlation
from calibkit.identification.solvers import (
    REDUCE_ABOVE_ROWS,
    Evaluation,
    Loss,
    Solver,
    SolverOutcome,
    SolverSettings,
    check_finite_start,
    evaluate,
    reduces,
    robust_psi,
    robust_variance_ratio,
    solve,
    step_with_jacobian,
    unit_scale,
)
from calibkit.identification.variance_components import (
    KINDS,
    VCE_ITERATED_REDUNDANCY,
    VCE_MAX_ITERATIONS,
    VCE_MIN_REDUNDANCY,
    VCE_TOLERANCE,
    VarianceComponents,
    group_redundancy,
    kinds_to_estimate,
    pooled,
    row_kinds,
    scaled,
    updated,
)
from calibkit.measurements import (
    DEFAULT_SIGMA_POSITION_M,
    MeasurementKind,
    MeasurementSet,
    refuse_markers_never_seen,
)
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.equivalent_charts import nearest_chart
from calibkit.model.parameters import LINK_DEVIATION_TEXT
from calibkit.observability import observability_indices
from calibkit.units import MRAD_PER_RAD, m_to_mm


class VarianceFactor(StrEnum):
    """The covariance's scale: a-posteriori (the residuals' variance) unless the file gives
    per-row sigmas (auto), or always one of the two."""

    AUTO = "auto"
    A_PRIORI = "a-priori"
    A_POSTERIORI = "a-posteriori"


VARIANCE_FACTORS = tuple(m.value for m in VarianceFactor)


@dataclass(frozen=True)
class IdentifyOptions:
    """``fixed``: names kept at their start value; ``start``: name -> value (SI: m, rad,
    rad/Nm, m/N) replacing the nominal; ``outlier_threshold``: in standard deviations of the
    weighted residual; ``compliance``: the joint compliances identified besides ``model``'s
    geometric parameters (none by default); ``joint_gains``: the joints whose gain (scale
    error: the joint moves (1 + k) q) is identified, ``"none"``, ``"all"`` or joint numbers
    (1-based; since 0.2.26); ``identify_base``: the six base parameters join
    the model; None (the default): as the measurement frame says (``ck.identify`` and
    ``ck.calibrate`` identify the base unless ``registration`` or ``base_known`` gives it,
    and refuse a True or False that contradicts that; the low-level ``identify``: not)."""

    model: Model = Model.THESIS
    solver: SolverSettings = field(default_factory=SolverSettings)
    fixed: tuple[str, ...] = ()
    start: tuple[tuple[str, float], ...] = ()
    variance_factor: VarianceFactor = VarianceFactor.AUTO
    outlier_threshold: float = 4.0
    identify_base: bool | None = None
    compliance: ComplianceOptions = field(default_factory=ComplianceOptions)
    # "none", "all" or joint numbers (1-based) whose gain (scale error) is identified (since
    # 0.2.26; the parameter space then has gain1..gainN)
    joint_gains: str | tuple[int, ...] = NONE

    def __post_init__(self) -> None:
        object.__setattr__(self, "model", choice(Model, "model", self.model))
        object.__setattr__(self, "joint_gains", compliance_joints(self.joint_gains,
                                                                  "joint_gains"))
        object.__setattr__(self, "variance_factor",
                           choice(VarianceFactor, "variance_factor", self.variance_factor))
        if not isinstance(self.compliance, ComplianceOptions):
            raise InvalidOption("compliance", self.compliance, "a ComplianceOptions")
        instance("solver", self.solver, SolverSettings)
        object.__setattr__(self, "fixed", parameter_names("fixed", self.fixed))
        object.__setattr__(self, "start", start_values(self.start))
        object.__setattr__(self, "outlier_threshold", number(
            "outlier_threshold", self.outlier_threshold, 0.0, low_open=True,
            unit="standard deviations"))
        if self.identify_base is not None:
            object.__setattr__(self, "identify_base", flag("identify_base",
                                                           self.identify_base))
        for option, names in (("fixed", list(self.fixed)),
                              ("start", [name for name, _ in self.start])):
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise InvalidOption(option, ", ".join(twice),
                                    "given once per parameter (this one is given twice)")

    def gain_joint_indices(self, n_joints: int) -> tuple[int, ...]:
        """The 0-based chain joints whose gain is a candidate."""
        return chosen_joint_indices(self.joint_gains, n_joints, "joint_gains")


def start_values(pairs: object) -> tuple[tuple[str, float], ...]:
    """``IdentifyOptions.start`` as (name, value) pairs of a text and a finite number."""
    if isinstance(pairs, dict):
        pairs = tuple(pairs.items())
    if isinstance(pairs, str) or not isinstance(pairs, tuple | list) or not all(
            isinstance(p, tuple | list) and len(p) == 2 and isinstance(p[0], str) for p in pairs):
        raise InvalidOption("start", pairs, "(name, value) pairs: a parameter name and its "
                            "start value (m, rad, rad/Nm, m/N)")
    return tuple((name, number("start", value, unit=f"the start value of {name}"))
                 for name, value in pairs)


@dataclass(frozen=True)
class SuspectedOutlier:
    """A pose whose largest studentized residual component exceeds the threshold: its
    0-based ``row`` in the data and its ``line`` in the file."""

    row: int
    line: int
    max_studentized_residual: float


# a training RMS this many times the noise's is no model error of a real robot (its
# geometric residual floor is a few times the noise): a wrong robot, frame, unit or column
GROSS_MODEL_ERROR_RATIO = 100.0
# a training RMS below this share of the sigmas' prediction is data without noise (exact
# simulated poses), not an instrument better than stated
NOISE_FREE_RATIO = 1e-6
# ... and only when below these in absolute terms too (a nanometre, a nanoradian: the least
# sigma a file may state, SIGMA_POSITION_RANGE_MM): sigmas of 100 m stated beside a 0.053 mm
# residual made a ratio of 3e-7 and silenced the overstated-sigma warnings, with standard
# errors 1e6 times too large (review r225 M1)
NOISE_FREE_POSITION_RMS_MM = 1e-6
NOISE_FREE_ORIENTATION_RMS_MRAD = 1e-6
# a file's orientation sigma (sgx..sgz, rad) above this (mrad) is no instrument's (a 6-DoF
# probe's are 0.05-0.2 mrad): the orientation sigma warning asks whether mrad were written
FILE_SIGMA_SLIP_MRAD = 10.0
# what stated a fit's position sigmas (ModelErrorIndicator.stated_by), as its warnings name it
STATED_BY = {"file": "the file's sigmas (sx, sy, sz) predict",
             "data": "the data's sigmas predict",
             "argument": "`sigma_position_m` predicts"}


# a barely moving joint is warned of when some geometric standard error exceeds this
# (1 mm or 1 mrad: no calibration's worth)
POORLY_DETERMINED_SI = 1e-3
# one pose whose weighted residual is this many times the next pose's is named as a likely
# outlier in those warnings
DOMINANT_POSE_RATIO = 3.0


@dataclass(frozen=True)
class ModelErrorIndicator:
    """The training position RMS of a fit beside the RMS its measurement noise alone
    predicts, sqrt(sum sigma_i^2 (1 - h_ii) / points) over the position rows (h: leverage),
    both in mm: a ratio well above 1 is error the model does not explain (when the sigmas
    are the real noise: ``sigmas_from_file``). ``unexplained_position_rms_mm``: what the fit
    leaves per point, noise and unmodelled error together, without the fit's optimism,
    sqrt(sum e_i^2 / (1 - h_ii) / points) over the same rows (e_i the row's position
    residual; e_i^2 / (1 - h_ii) is unbiased for the row's variance): the spread a new
    measurement's error adds to the calibrated position's standard error (None: not
    computed)."""

    training_position_rms_mm: float
    noise_position_rms_mm: float
    sigmas_from_file: bool
    # what may explain a gross error: a prismatic joint that barely moves (in metres in a
    # file read in mm?)
    hints: tuple[str, ...] = ()
    # the lines of the poses both RMS leave out: those a robust loss resisted (blunders,
    # which it does not fit and which are no model error)
    left_out_lines: tuple[int, ...] = ()
    # what stated the position sigmas (STATED_BY): the file's sx, sy, sz, the data's own (a
    # simulation's), an argument (an option typed, `sigma_position_m` given); "" for the
    # default, which nobody stated
    stated_by: str = ""
    # the gravity deflection the model may get wrong (:func:`gravity_cause`)
    gravity_cause: str = ""
    # the per-point position RMS a new measurement's error has from what the fit leaves
    # (noise and unmodelled error): sqrt(sum e_i^2 / (1 - h_ii) / points), mm
    unexplained_position_rms_mm: float | None = None
    # pose data: the training RMS of the orientation error's norm and what the stated
    # orientation sigmas predict, as for positions (mrad); None for position data
    training_orientation_rms_mrad: float | None = None
    noise_orientation_rms_mrad: float | None = None
    # what stated the orientation sigmas (:func:`orientation_sigmas_stated_by`): "file"
    # (sgx, sgy, sgz), "argument", "data", "" for the default
    orientation_stated_by: str = ""
    # the position rows' weighted chi-square, sum r_i^2 (r: residual over sigma), and its
    # degrees of freedom, sum (1 - h_ii), over the rows both RMS judge (None: not computed)
    position_chi_square: float | None = None
    position_dof: float | None = None
    # pose data: the rotation rows' sum (1 - h_ii), as ``position_dof`` (None: positions)
    orientation_dof: float | None = None
    # the fit estimated the position rows' own variance factor (``variance_components``,
    # not held at its limit): their weight against the orientations' is then the data's,
    # whatever the default position sigma, which is no longer worth a warning
    position_factor_estimated: bool = False
    # ... and the orientation rows' (the orientation sigmas' warnings then say nothing the
    # estimate has not mended)
    orientation_factor_estimated: bool = False
    # the model has the joint gains (False: the warnings name them among the errors it
    # misses, since 0.2.26)
    gains_modelled: bool = True

    @property
    def gain_cause(self) -> str:
        """A joint's scale error, where the model has no joint gains ("" where it has)."""
        return "" if self.gains_modelled else GAIN_CAUSE

    @property
    def missed_causes(self) -> str:
        """The errors of the joints the model may miss: :attr:`gravity_cause`, then
        :attr:`gain_cause`, "; "-joined ("" for none)."""
        return "; ".join(c for c in (self.gravity_cause, self.gain_cause) if c)

    @property
    def sigmas_stated(self) -> bool:
        """Whether the position sigmas were stated (not the default)."""
        return bool(self.stated_by)

    @property
    def ratio(self) -> float:
        """Training RMS over the RMS the noise predicts (well above 1: model error)."""
        return self.training_position_rms_mm / max(self.noise_position_rms_mm, 1e-300)

    @property
    def noise_free(self) -> bool:
        """Whether the positions are data without noise (a simulation's exact poses): a
        training RMS under NOISE_FREE_RATIO of the sigmas' prediction and under
        NOISE_FREE_POSITION_RMS_MM."""
        return not (self.ratio > NOISE_FREE_RATIO
                    or self.training_position_rms_mm >= NOISE_FREE_POSITION_RMS_MM)

    @property
    def orientation_noise_free(self) -> bool:
        """Whether the orientations are without noise, as :attr:`noise_free` (False for
        position data)."""
        ratio, rms = self.orientation_ratio, self.training_orientation_rms_mrad
        return ratio is not None and rms is not None and not (
            ratio > NOISE_FREE_RATIO or rms >= NOISE_FREE_ORIENTATION_RMS_MRAD)

    @property
    def position_chi_square_p(self) -> float | None:
        """The probability that noise of the stated sigmas leaves at least this position
        chi-square (``model_error_rule.chi_square_p_value``); None when not computed."""
        if self.position_chi_square is None or self.position_dof is None:
            return None
        return chi_square_p_value(self.position_chi_square, self.position_dof)

    @property
    def sigmas_rejected(self) -> bool:
        """Whether the position residuals reject the sigmas (``model_error_rule``'s
        ``sigmas_rejected``: over 1.5 times their RMS, chi-square p below 1e-3)."""
        return sigmas_rejected(self.ratio, self.position_chi_square, self.position_dof)

    @property
    def unexplained_beyond_noise_mm(self) -> float:
        """What the fit leaves per point beyond its noise, sqrt(training^2 - noise^2) of the
        position RMS (mm): a model error's size, which the standard errors of a fit do not
        carry (review r223b: 2000 poses leaving 2.16 times the noise, told "too small by about
        that factor", erred 33 times the predicted)."""
        return math.sqrt(max(self.training_position_rms_mm ** 2
                             - self.noise_position_rms_mm ** 2, 0.0))

    @property
    def chi_square_text(self) -> str:
        """'chi-square 412 on 77.2 degrees of freedom, p < 1e-15' for the warnings."""
        p = self.position_chi_square_p
        if p is None:
            return ""
        return (f"chi-square {self.position_chi_square:.4g} on {self.position_dof:.4g} "
                f"degrees of freedom, p {p_text(p)}")

    @property
    def orientation_ratio(self) -> float | None:
        """Pose data: the training orientation RMS over what the stated orientation sigmas
        predict (None for position data)."""
        if self.training_orientation_rms_mrad is None or self.noise_orientation_rms_mrad is None:
            return None
        return self.training_orientation_rms_mrad / max(self.noise_orientation_rms_mrad, 1e-300)

    def orientation_sigmas_warning_beside(self, model_error_explained: bool,
                                          position_error_explained: bool = False
                                          ) -> str | None:
        """A warning when the orientation sigmas disagree with the position sigmas by more
        than UNDERSTATED_SIGMA_RATIO: the fit leaves under 1 / UNDERSTATED_SIGMA_RATIO of
        the orientation RMS they predict (no model error lowers a residual) and that much
        less, relatively, than of the position RMS (review r222: sgx..sgz of 0.17, mrad in a
        rad column, weighed the orientations 1e6 times too little, and held-out orientations
        came out 18-20 times worse, with exit 0 and no word), or over UNDERSTATED_SIGMA_RATIO
        times what they predict and that much more than for positions (understated, or an
        error of the orientation the model cannot represent). The weights of the two kinds
        of rows are then wrong against each other, which a variance factor does not mend.
        ``model_error_explained``: the complete model would lower the orientation RMS to
        within UNDERSTATED_SIGMA_RATIO times what the sigmas predict
        (``CompleteModelCheck.explains_orientation``), so that a model error, which that
        check names, explains an orientation RMS over what they predict: no "too small"
        then (review r222b: a tool rotated 1 mrad about its x, which the thesis model cannot
        represent, was blamed on right sigmas); a residual under what they predict no model
        error explains. With the default position sigma (which nobody stated), also when the
        position ratio is off by more than UNDERSTATED_SIGMA_RATIO and disagrees with the
        orientation ratio by as much (review r223: positions 10 times noisier than the
        default 0.05 mm weighed them 100 times too much against the orientations, silently),
        over it not when ``position_error_explained`` (the complete model's step would leave
        at most UNDERSTATED_SIGMA_RATIO times the position RMS the sigma predicts:
        ``CompleteModelCheck.explains_position``). None for position data and data without
        noise."""
        ratio = self.orientation_ratio
        if ratio is None or self.noise_free or self.orientation_noise_free:
            return None
        relative = ratio / self.ratio
        stated = {"file": "the file's sgx, sgy, sgz (rad)", "argument": "`sigma_rotation_rad`",
                  "data": "the data's"}.get(self.orientation_stated_by,
                                            "the default (0.25 mrad, or --sigma-rot), which "
                                            "nobody stated")
        found = (f"the fit leaves {ratio:.3g} times the orientation RMS that the "
                 f"{'stated ' if self.orientation_stated_by else 'default '}"
                 f"orientation sigmas predict ({self.training_orientation_rms_mrad:.4g} "
                 f"against {self.noise_orientation_rms_mrad:.3g} mrad) and {self.ratio:.3g} "
                 "times the position RMS that the position sigmas predict")
        estimated = self.orientation_factor_estimated  # the weights are then the data's
        if ratio < 1.0 / UNDERSTATED_SIGMA_RATIO and relative < 1.0 / UNDERSTATED_SIGMA_RATIO \
                and not estimated:
            # about sqrt(3) sigma per pose; ignored, the orientations miss by more than the
            # noise, so the factor is a lower bound (1000 times gave 101)
            each = self.noise_orientation_rms_mrad / np.sqrt(3.0)
            slip = f" ({each:.3g} mrad each is no instrument's: sgx, sgy, sgz are in rad)" \
                if self.orientation_stated_by == "file" and each > FILE_SIGMA_SLIP_MRAD else ""
            return (f"{found}: the orientation sigmas, {stated}, are at least "
                    f"{1.0 / relative:.3g} times too large for the position ones{slip}, so "
                    "the fit all but ignores the orientations (their held-out error grows) "
                    "and their standard errors are too large; state them as the "
                    "instrument's")
        if ratio > UNDERSTATED_SIGMA_RATIO and relative > UNDERSTATED_SIGMA_RATIO and \
                not model_error_explained and not estimated:
            return (f"{found}: the orientation sigmas, {stated}, are about {relative:.3g} "
                    "times too small for the position ones, or the model misses an error of "
                    "the orientation (the tool's or the base's: the complete model); the fit "
                    "weighs the orientations too much against the positions")
        if self.stated_by and self.ratio < 1.0 / UNDERSTATED_SIGMA_RATIO and \
                relative > UNDERSTATED_SIGMA_RATIO and not self.position_factor_estimated:
            # the mirror of the first: stated position sigmas far above the noise (review
            # r223 api M1: 20 mm stated in memory for a 0.02 mm tracker, a predicted error 320
            # times the true one, no word); no model error lowers a residual; not where the
            # fit estimated the position factor (a typed --sigma-pos: review r225 M2)
            source = {"file": "the file's sx, sy, sz", "data": "the data's"}.get(
                self.stated_by, "`sigma_position_m`")
            return (f"{found}: the position sigmas ({source}) are at least "
                    f"{relative:.3g} times too large for the orientation ones, so the fit all "
                    "but ignores the positions (their held-out error grows) and their "
                    "standard errors are too large; state them as the instrument's")
        return self._default_position_sigma_warning(relative, position_error_explained)

    def _default_position_sigma_warning(self, relative: float,
                                        position_error_explained: bool) -> str | None:
        """:meth:`orientation_sigmas_warning_beside`'s warning of the default position sigma
        (``relative``: the orientation ratio over the position ratio). The factor is a
        lower bound either way: the rows weighed too much leave the others more than their
        noise (positions 10 times the default's: 6.5-8.5)."""
        if self.sigmas_stated or self.position_factor_estimated:
            return None
        small = self.ratio > UNDERSTATED_SIGMA_RATIO and \
            relative < 1.0 / UNDERSTATED_SIGMA_RATIO and not position_error_explained
        large = self.ratio < 1.0 / UNDERSTATED_SIGMA_RATIO and relative > UNDERSTATED_SIGMA_RATIO
        # and beyond the chance of right relative sigmas (few poses scatter both ratios:
        # 8 poses' position ratio spans 0.3-1.8)
        if not (small or large) or self.orientation_dof is None or self.position_dof is None:
            return None
        dofs = (self.position_dof, self.orientation_dof)
        if not variance_ratio_p_value(relative ** (2 if large else -2),
                                      *(dofs[::-1] if large else dofs)) < \
                SIGMA_TEST_FALSE_ALARM:
            return None
        factor = 1.0 / relative if small else relative
        stated = {"file": "the file's sgx, sgy, sgz predict", "data": "the data's sigmas predict"
                  }.get(self.orientation_stated_by, "`sigma_rotation_rad` predicts")
        return (f"the fit leaves {self.ratio:.3g} times the position RMS that the default "
                f"position sigma predicts ({self.training_position_rms_mm:.4g} against "
                f"{self.noise_position_rms_mm:.3g} mm; {DEFAULT_SIGMA_POSITION_M * 1e3:g} mm, "
                f"which nobody stated) and {self.orientation_ratio:.3g} times the orientation "
                f"RMS that {stated}: the default position sigma is at least "
                f"{factor:.3g} times too {'small' if small else 'large'} for the orientation "
                "ones" + (" (or the model misses an error of the positions)" if small else "")
                + f", so the fit weighs the positions at least {factor ** 2:.3g} times too "
                f"{'much' if small else 'little'} against the orientations, which a variance "
                "factor does not mend; state `sigma_position_m` as the instrument's")

    @property
    def gross_warning(self) -> str | None:
        """A warning when the fit leaves more than GROSS_MODEL_ERROR_RATIO times what the
        noise predicts (none of a real robot's model errors does: the data are not of this
        robot, or not in its frame, units or columns); None otherwise."""
        if not self.ratio > GROSS_MODEL_ERROR_RATIO:
            return None
        return (f"the fit leaves a position RMS of {self.training_position_rms_mm:.4g} mm, "
                f"{self.ratio:.3g} times what the measurement noise predicts "
                f"({self.noise_position_rms_mm:.3g} mm): check the robot, the measurement "
                "frame, and the file's units and columns (or the model cannot represent "
                "this robot"
                + (f": {self.gravity_cause}, which leaves hundreds of times a tracker's "
                   "noise on a heavy robot at its payload" if self.gravity_cause else "")
                + (f"; {self.gain_cause}" if self.gain_cause else "")
                + ", or the sigmas are far too small)"
                + "".join(f"; {hint}" for hint in self.hints))

    @property
    def large_warning(self) -> str | None:
        """A warning when the sigmas leave a fit more than LARGE_MODEL_ERROR_RATIO (and at
        most GROSS_MODEL_ERROR_RATIO) times what they predict: no noise, and more than a
        real robot's model error, unless the sigmas are far from the instrument's (a TALOS
        hand with 7 of 19 rows flipped fitted 40 mm, 92 times the noise, without a word);
        None otherwise. (With the file's sigmas taken a-priori,
        ``IdentificationResult.understated_sigmas_warning`` says more, and
        ``large_residual_warning`` leaves it to that.)"""
        if not LARGE_MODEL_ERROR_RATIO < self.ratio <= GROSS_MODEL_ERROR_RATIO:
            return None
        return (f"the fit leaves a position RMS of {self.training_position_rms_mm:.4g} mm, "
                f"{self.ratio:.3g} times what the sigmas predict "
                f"({self.noise_position_rms_mm:.3g} mm): no noise does that; blunders (a "
                "robust `loss`, soft_l1 or huber, resists them and names them), an error the "
                "model cannot represent"
                + (f" ({self.missed_causes})" if self.missed_causes else "")
                + ", or sigmas (`sigma_position_m`) far from the instrument's"
                + "".join(f"; {hint}" for hint in self.hints))

    def summary(self) -> dict:
        """The ``model_error`` block of summary.json."""
        means = ("training RMS over the RMS that the stated position sigmas alone would "
                 "leave after the fit; well above 1: model error; "
                 "unexplained_position_rms_mm: the RMS per point of the position error the "
                 "fit leaves, noise and unmodelled error together, corrected for the fit's "
                 "optimism (sqrt(sum e_i^2 / (1 - h_ii) / points), h: leverage), what a new "
                 "measurement's error adds to the calibrated position's standard error "
                 "(fk's new_measurement_std_mm)")
        block: dict = {"training_position_rms_mm": self.training_position_rms_mm,
                       "noise_predicted_position_rms_mm": self.noise_position_rms_mm,
                       "unexplained_position_rms_mm": self.unexplained_position_rms_mm,
                       "ratio": self.ratio, "sigmas_from_file": self.sigmas_from_file,
                       "sigmas_stated": self.sigmas_stated, "means": means}
        if self.position_chi_square is not None:
            block.update(position_chi_square=self.position_chi_square,
                         position_chi_square_dof=self.position_dof,
                         position_chi_square_p=self.position_chi_square_p)
        if self.orientation_ratio is not None:
            block.update(training_orientation_rms_mrad=self.training_orientation_rms_mrad,
                         noise_predicted_orientation_rms_mrad=self.noise_orientation_rms_mrad,
                         orientation_ratio=self.orientation_ratio)
        if self.left_out_lines:
            block["without_lines"] = list(self.left_out_lines)
            block["means"] = (f"{means}; both without the poses of `without_lines`, which "
                              "the robust loss resisted")
        return block


@dataclass(frozen=True, eq=False)
class IdentificationResult:
    """Everything an identification produced; values in m and rad, covariance over ``free``.
    ``estimate`` is in the chart nearest ``start`` (a fit a whole turn of a theta, or a coaxial
    joint's half turn, away is moved back: ``model.equivalent_charts``)."""

    space: ParameterSpace
    model: str
    structural: Identifiability
    free: tuple[int, ...]
    start: np.ndarray
    estimate: np.ndarray
    covariance: np.ndarray
    variance_factor: float
    converged: bool
    iterations: int
    ssq_history: list[float]
    message: str
    condition_number: float
    observability: dict[str, float]
    outliers: list[SuspectedOutlier]
    seconds: dict[str, float]  # per phase and "total"
    # poses that stand apart from the rest at the median absolute residual's scale
    # (:func:`_blunders`, of the fit or of its robust re-fit), worst first, their values at
    # that scale
    blunders: tuple[SuspectedOutlier, ...] = ()
    # blunders measured twice: (the blunder's line, the line with its joints, their largest
    # position difference in mm), worst blunder first (:func:`repeated_joints`)
    repeated_blunders: tuple[tuple[int, int, float], ...] = ()
    compliance: ComplianceFit | None = None
    model_error: ModelErrorIndicator | None = None
    # joints (1-based) whose values span less than BARELY_MOVING_FRACTION of their range
    barely_moving_joints: tuple[int, ...] = ()
    fixed: tuple[str, ...] = ()  # the parameters `fixed` kept at their start values
    # parameters identified only because a redundant partner was fixed (theta0 for theta1)
    stand_ins: tuple[str, ...] = ()
    # the parameters of `fixed` that are not the model's (kept at their start values anyway)
    idle_fixed: tuple[str, ...] = ()
    equations: int = 0  # residual rows of the fit (0: not recorded)
    loss: str = "linear"  # the solver's loss (SolverSettings.loss)
    # the rows' noise variance the fit leaves, in sigmas^2: SSQ / (n - p), or for a robust
    # loss from the median absolute residual (the outliers it resisted left out)
    residual_variance: float = float("nan")
    variance_from_fit: bool = False  # the covariance scaled by residual_variance (a-posteriori)
    # least squares: the lag-1 autocorrelation of the position residuals in the file's
    # order (drift, or a model error smooth along a path); None where not computed
    serial_correlation: SerialCorrelation | None = None
    # pose data: the variance factor of each kind of row the fit took against the data's
    # sigmas (``identification.variance_components``; the fit's sigmas are the data's
    # scaled by them, and ``covariance`` and ``variance_factor`` are of those); None: one
    # factor for all rows
    variance_components: VarianceComponents | None = None

    @property
    def position_variance_factor(self) -> float:
        """The variance factor of the data's position sigmas: ``variance_factor`` times the
        position rows' component (summary.json's ``variance_factor``)."""
        components = self.variance_components
        return self.variance_factor * (1.0 if components is None else components.factors[0])

    def fitted_data(self, data: MeasurementSet) -> MeasurementSet:
        """``data`` with the sigmas the fit took (each kind's scaled by its component), the
        scale of its ``covariance`` and residuals; ``data`` itself without components."""
        return data if self.variance_components is None else \
            scaled(data, self.variance_components.factors)

    def __post_init__(self) -> None:
        # read-only copies: a script's in-place edit of what it was handed (`dev =
        # result.estimate; dev -= nominal`) had changed the calibration itself (its values,
        # standard errors, RMS and every file saved after)
        for name in ("start", "estimate", "covariance"):
            array = np.array(getattr(self, name), dtype=float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @property
    def robust_scale_ratio(self) -> float | None:
        """For a robust loss: the noise's scale the fit leaves over the stated sigmas (1
        where they are the noise); None for least squares."""
        return None if self.loss == "linear" else float(np.sqrt(self.residual_variance))

    @property
    def barely_moving_warning(self) -> str | None:
        """A warning when some joint barely moves in the data and some geometric parameter's
        standard error exceeds POORLY_DETERMINED_SI (the design check passed, but what that
        joint alone excites is poorly determined); None otherwise."""
        joints = self.barely_moving_joints
        if not joints:
            return None
        errors = self.std_error  # the geometric ones compared in mm and mrad
        geometric = np.array([np.nan if p.is_compliance else 1.0 for p in self.space.table])
        if not np.any(np.isfinite(errors * geometric)):
            return None
        worst = int(np.nanargmax(errors * geometric))
        if not errors[worst] > POORLY_DETERMINED_SI:
            return None  # what the joint excites is determined all the same (or fixed)
        parameter = self.space.table[worst]
        phrase, named = barely_moving_phrase(joints, "the data")
        return (f"{phrase}: the parameters {'it' if len(joints) == 1 else 'they'} alone "
                f"{'excites' if len(joints) == 1 else 'excite'} are poorly determined "
                f"({parameter.name} +- {errors[worst] * parameter.unit.deviation_scale:.3g} "
                f"{parameter.unit.deviation_unit}); add poses that move {named}, or add those "
                "parameters to `fixed`")

    @property
    def stand_in_warning(self) -> str | None:
        """A warning when fixing parameters let their redundant partners (N in the model)
        be identified in their place, so that the fit is the unfixed model's; None
        otherwise."""
        if not self.stand_ins:
            return None
        return (f"with {', '.join(self.fixed)} fixed, {', '.join(self.stand_ins)} "
                f"{'is' if len(self.stand_ins) == 1 else 'are'} identified in their place "
                "(the same motions at the nominal geometry, which the model marks N: the "
                "fit is nearly that of the model without `fixed`); fix those too to keep "
                "the pair at its start values")

    @property
    def idle_fixed_warning(self) -> str | None:
        """A warning naming the parameters of ``fixed`` that the model does not identify
        anyway (``--fix d3`` with the thesis model, theta1 of a prismatic joint): fixing
        them changes nothing, which may not be what was meant; None otherwise."""
        if not self.idle_fixed:
            return None
        several = len(self.idle_fixed) > 1
        if all(is_compliance_name(name) for name in self.idle_fixed):
            return (f"`fixed` {', '.join(self.idle_fixed)}: not among the compliances "
                    f"identified (`compliance`), so fixing {'them' if several else 'it'} "
                    "changes nothing (a compliance not identified is 0)")
        what = "parameters" if several else "a parameter"
        return (f"`fixed` {', '.join(self.idle_fixed)}: not {what} of the {self.model} "
                f"model, so fixing {'them' if several else 'it'} changes nothing (the model "
                "leaves it at its start value); a typo, or another model meant?")

    @property
    def understated_sigmas_warning(self) -> str | None:
        """A warning when the standard errors rest on the file's sigmas (a-priori variance
        factor) while the fit leaves more than UNDERSTATED_SIGMA_RATIO times what they
        predict (and not so much that ``gross_warning`` says more); None otherwise."""
        indicator = self.model_error
        if indicator is None or not indicator.sigmas_from_file or self.variance_factor == 0:
            return None
        if self.robust_scale_ratio is not None:  # the outliers the loss resisted left out
            ratio = self.robust_scale_ratio
            if self.variance_from_fit or not UNDERSTATED_SIGMA_RATIO < ratio or \
                    indicator.ratio > GROSS_MODEL_ERROR_RATIO:  # gross_warning says more
                return None
            return (f"the robust fit's residual scale is {ratio:.3g} times the stated sigmas: "
                    "they are understated (or the model misses an error); the standard "
                    "errors take them as they are, so they are too small by about that factor "
                    "(`variance_factor` a-posteriori scales them by the fit)")
        if self.variance_factor != 1.0 or not indicator.sigmas_rejected \
                or indicator.ratio > GROSS_MODEL_ERROR_RATIO:
            return None
        return (f"the fit leaves {indicator.ratio:.3g} times the position RMS the stated "
                f"sigmas predict ({indicator.training_position_rms_mm:.4g} against "
                f"{indicator.noise_position_rms_mm:.3g} mm; {indicator.chi_square_text}: "
                "beyond their noise's chance): the sigmas are understated, or "
                "the model misses an error (an outlier, a non-geometric one"
                + (f": {indicator.missed_causes}" if indicator.missed_causes else "")
                + "); understated sigmas leave the standard errors, which take them as they "
                "are, too small by about that factor: state the instrument's sigmas, or let "
                "the fit estimate them (`variance_factor` a-posteriori scales them by the "
                "fit); a model error leaves about "
                f"{indicator.unexplained_beyond_noise_mm:.3g} mm per point beyond the noise, "
                "which no standard error carries, however many the poses (fk's and "
                "correct's new_measurement_std_mm does)"
                + "".join(f"; {hint}" for hint in indicator.hints))

    @property
    def stated_sigma_warning(self) -> str | None:
        """A warning when the position sigmas were stated (an option typed, an argument
        given, the file's columns; not the default) and the fit leaves more than
        UNDERSTATED_SIGMA_RATIO times the position RMS they predict, and at most
        LARGE_MODEL_ERROR_RATIO (above, ``large_warning`` speaks): a model error (a robot
        deflecting under gravity fitted without compliance left 10 to 30 times) or
        understated sigmas, which an a-posteriori variance factor takes into the standard
        errors without a word. None otherwise, and where ``understated_sigmas_warning``
        judges the fit (the file's sigmas taken a-priori); a robust loss's ratio leaves out
        the poses it resisted."""
        indicator = self.model_error
        if indicator is None or not indicator.sigmas_stated \
                or (indicator.sigmas_from_file and not self.variance_from_fit) \
                or not indicator.ratio <= LARGE_MODEL_ERROR_RATIO:
            return None
        # scaled by the fit, a model error's size is the news (a real robot's leaves a few
        # times the noise); taken as they are, sigmas the residuals reject (chi-square)
        if not (UNDERSTATED_SIGMA_RATIO < indicator.ratio if self.variance_from_fit
                else indicator.sigmas_rejected):
            return None
        without = ", without the poses the robust loss resisted" \
            if indicator.left_out_lines else ""
        causes = "; ".join(c for c in (indicator.missed_causes, "backlash", "an outlier") if c)
        errors = "the standard errors are scaled by the fit" if self.variance_from_fit else (
            "an understated sigma leaves the standard errors, which take the sigmas as they "
            "are, too small by about that factor: state the instrument's sigmas, or let the "
            "fit estimate them (`variance_factor` a-posteriori); a model error leaves about "
            f"{indicator.unexplained_beyond_noise_mm:.3g} mm per point beyond the noise, "
            "which no standard error carries (fk's and correct's new_measurement_std_mm "
            "does)")
        chance = "" if self.variance_from_fit else f"; {indicator.chi_square_text}"
        return (f"the fit leaves {indicator.ratio:.3g} times the position RMS that "
                f"{STATED_BY[indicator.stated_by]} ({indicator.training_position_rms_mm:.4g} "
                f"against {indicator.noise_position_rms_mm:.3g} mm{without}{chance}): the model "
                f"misses an error ({causes}) or the stated sigma is understated; {errors}"
                + "".join(f"; {hint}" for hint in indicator.hints))

    @property
    def large_residual_warning(self) -> str | None:
        """The model error's ``large_warning``, except where the file's sigmas are taken
        a-priori (``understated_sigmas_warning`` covers them; with the variance factor
        a-posteriori nothing else would: a 63 times fit went unsaid)."""
        indicator = self.model_error
        if indicator is None or (indicator.sigmas_from_file and not self.variance_from_fit):
            return None
        return indicator.large_warning

    @property
    def overstated_sigmas_warning(self) -> str | None:
        """A warning when the standard errors rest on stated sigmas (the file's, the data's
        or an argument's, a-priori, least squares; review r223 api M1: only the file's had it)
        while the fit leaves less than 1 / UNDERSTATED_SIGMA_RATIO of what they
        predict: the standard errors are then that many times too large (sigmas 10 times
        the noise went unsaid); None otherwise, and for data without noise (a simulation's
        exact poses: ``ModelErrorIndicator.noise_free``)."""
        indicator = self.model_error
        if indicator is None or not indicator.stated_by or self.variance_factor != 1.0 \
                or self.loss != "linear" or self.equations - len(self.free) < len(self.free) \
                or indicator.noise_free or not indicator.ratio < 1.0 / UNDERSTATED_SIGMA_RATIO:
            return None
        return (f"the fit leaves {indicator.ratio:.3g} times the position RMS the stated "
                f"sigmas predict ({indicator.training_position_rms_mm:.4g} against "
                f"{indicator.noise_position_rms_mm:.3g} mm): they are overstated (the "
                "instrument is better than they say); the standard errors take them as they "
                f"are, so they are about {1.0 / max(indicator.ratio, 1e-12):.3g} times too "
                "large (`variance_factor` a-posteriori scales them by the fit)")

    @property
    def gross_outliers_warning(self) -> str | None:
        """A warning naming the blunders of a least-squares fit (:attr:`blunders`: the
        GROSS_OUTLIER_COUNT worst, and how many more): poses that move the whole fit (one
        5 mm point put held-out poses 0.1 mm off, where a robust loss reached 0.008) and that
        a model error alone does not make; for a robust loss, which resists them, those it
        resisted (its estimate and model-error ratio leave them out); None otherwise."""
        if not self.blunders:
            return None
        gross, more = self.blunders[:GROSS_OUTLIER_COUNT], \
            max(len(self.blunders) - GROSS_OUTLIER_COUNT, 0)
        several = len(gross) > 1
        lines = ", ".join(str(o.line) for o in gross) + (f" (and {more} more)" if more else "")
        if self.loss != "linear":
            poses = "poses on lines" if several else "pose on line"
            return (f"the robust loss resisted the {poses} {lines} (studentized residual "
                    f"{gross[0].max_studentized_residual:.3g}"
                    f"{', the largest,' if several else ''} at the median residual's scale): "
                    f"{'blunders' if several else 'a blunder'}? The fit discounts "
                    f"{'them' if several else 'it'} and the model-error ratio leaves "
                    f"{'them' if several else 'it'} out; check {'them' if several else 'it'}"
                    + self._repeated_blunders_note)
        return (f"the {'poses on lines' if several else 'pose on line'} {lines} "
                f"{'have' if several else 'has'} a studentized residual of "
                f"{gross[0].max_studentized_residual:.3g}"
                f"{' (the largest)' if several else ''} at the median residual's scale "
                f"(past {GROSS_OUTLIER_SIGMAS:g}, and each {BLUNDER_GAP:g} times the poses "
                "below it): "
                f"{'blunders' if several else 'a blunder'}? "
                f"{'They move' if several else 'It moves'} the whole fit; check "
                f"{'them' if several else 'it'}, or resist {'them' if several else 'it'} "
                "with a robust `loss` (huber)" + self._repeated_blunders_note)

    @property
    def _repeated_blunders_note(self) -> str:
        """'; lines 32 and 2 have the same joints and differ by 1 mm ...' for the blunders
        measured twice (:attr:`repeated_blunders`), '' for none."""
        if not self.repeated_blunders:
            return ""
        pairs = "; ".join(f"lines {line} and {other} have the same joints and differ by "
                          f"{difference_mm:.3g} mm" for line, other, difference_mm in
                          self.repeated_blunders[:GROSS_OUTLIER_COUNT])
        held = "the fit discounts the first" if self.loss != "linear" else (
            "the fit holds both, and its standard errors, which take both as good, are too "
            "small")
        return (f"; {pairs}: a pose measured twice, one of the two wrong ({held}); remove "
                "the wrong line and fit again")

    @property
    def pooled_factor_warning(self) -> str | None:
        """A warning when one variance factor was pooled over the position and orientation
        rows of pose data whose sigmas nobody stated (too few redundant equations to
        estimate each kind's: ``VarianceComponents.pooled``); None otherwise."""
        components = self.variance_components
        return None if components is None else components.pooled_warning(self.variance_factor)

    @property
    def few_equations_warning(self) -> str | None:
        """A warning when the fit has fewer redundant equations (rows - free parameters)
        than free parameters: it nearly passes through the data, so its residual says little
        of the model and its standard errors rest on the stated sigmas; None otherwise."""
        spare = self.equations - len(self.free)
        if not self.equations or spare >= len(self.free):
            return None
        return (f"only {spare} redundant equations for {len(self.free)} parameters (rows "
                f"{self.equations}): the fit nearly passes through the data, so its residual "
                "and standard errors say little; measure more poses or identify fewer "
                "parameters")

    @property
    def std_error(self) -> np.ndarray:
        """Standard error per parameter of the table (NaN for parameters not identified)."""
        out = np.full(len(self.space.table), np.nan)
        out[list(self.free)] = np.sqrt(np.diag(self.covariance))
        return out

    def status(self) -> list[str]:
        """Per parameter: I identified, N not identifiable, - not in the model (or fixed)."""
        free = set(self.free)
        return ["I" if i in free else ("N" if i in self.structural.not_identifiable else "-")
                for i in range(len(self.space.table))]

    def correlations(self) -> np.ndarray:
        """Correlation matrix of the identified parameters (the order of ``free``)."""
        s = np.sqrt(np.diag(self.covariance))
        return self.covariance / np.outer(s, s)


def identify(chain: KinematicChain, measurements: MeasurementSet,
             options: IdentifyOptions = IdentifyOptions(),
             initial: np.ndarray | None = None,
             gravity: GravityTorques | None = None, *,
             candidates: Sequence[int] | None = None) -> IdentificationResult:
    """Identify ``options.model``'s parameters (and ``options.compliance``'s) from
    ``measurements``; ``candidates`` (indices into the parameter space's table, in
    identifiability order) replaces the model's candidates, e.g. a union of two models for
    forward selection.

    ``gravity``: the torque model of the compliances (`GravityTorques` of the robot under
    ``options.compliance.setup``); with it the parameter space has c1..cN after the chain's
    parameters (and ``initial`` must be a vector of that space), needed when
    ``options.compliance`` identifies any. ``initial`` (full parameter vector) replaces the
    nominal start where given. Raises
    :class:`NumericalError` for too few poses and :class:`RankDeficient` for a design that does
    not identify the model (naming the joints that barely move). ``seconds`` of the result:
    ``structural`` (the model's identifiability, cached), ``design_check`` (with the Jacobian
    at the start, which the solver reuses), ``solve``, ``covariance`` (with observability and
    the outlier test) and ``total``.
    """
    if options.compliance.enabled and gravity is None:
        raise InputError("`compliance` needs the robot's gravity model: pass `gravity` "
                         "(GravityTorques(robot, options.compliance.setup))")
    if options.compliance.enabled and gravity is not None and \
            gravity.setup.stated() != options.compliance.setup.stated():
        raise InputError("`gravity` was built for another payload or gravity direction than "
                         "`compliance` states; build it from options.compliance.setup")
    refuse_markers_never_seen(measurements, "pose")
    with single_blas_thread():
        return _identify(chain, measurements, options, initial, gravity, candidates)


def _compliances_before_link_inertials(problem: CalibrationProblem, start: np.ndarray,
                                     free: list[int], options: IdentifyOptions) -> np.ndarray:
    """``start``, or where the links' gravity parameters are free and every compliance
    starts at 0, the fit with those held at their start: they act through the compliances
    (d q_eff / d p = (I - C T)^-1 C Y), so at c = 0 their columns vanish and the design check
    and the solver's first step would see none of them."""
    space = problem.space
    scales = set(int(i) for i in space.link_inertial_indices) & set(free)
    if not scales or np.any(start[space.compliance_indices]):
        return start
    first = [i for i in free if i not in scales]
    return solve(problem, start, first, options.solver).values


def _inertials_the_start_sees(problem: CalibrationProblem, start: np.ndarray, free: list[int],
                              structural: Identifiability, reduced: bool
                              ) -> tuple[list[int], Identifiability, Evaluation | None]:
    """(free, structural, the evaluation at ``start`` of that ``free`` where this made it,
    else None) with the links' gravity parameters that the data cannot identify
    at ``start`` (the compliances fitted first) moved to N: they act through the fitted
    compliances, and a body that only a stiff joint's torque carries (joint 1's under a
    levelled tracker's tilt, c1 fitted about 0) is identified by none (review r225b H1: a
    fit had run mcx1 to 5e9 kg mm at a condition number of 2.5e18, unwarned), nor a body
    whose weight no significant compliance carries (:func:`_significant_compliances`; a
    stiff robot: review r225c M1, mcy5 6e6 +- 3e7 kg mm at a condition number of 1.2e10).
    Other parameters are left to the design check."""
    space = problem.space
    inertial = set(int(i) for i in space.link_inertial_indices) & set(free)
    if not inertial:
        return free, structural, None
    significant = _significant_compliances(problem, start, [i for i in free
                                                            if i not in inertial], reduced)
    # body k weighs on joints 1..k of the chain: its parameters need one of them compliant
    carried = np.logical_or.accumulate(significant)
    unseen = [i for i in inertial
              if not carried[(i - int(space.link_inertial_indices[0])) // 4]]
    free = [i for i in free if i not in unseen]
    inertial -= set(unseen)
    if not inertial:
        return free, _moved_to_n(structural, unseen), None
    at = evaluate(problem, start, free, reduced)
    matrix = at.jacobian if at.jacobian is not None else at.r_factor()
    local = classify_columns(matrix, list(range(len(free))), rows=len(at.residual))
    unseen += [free[i] for i in (*local.not_identifiable, *local.no_effect)
               if free[i] in inertial]
    # and those whose column (R's has J's norms) is a small share of the largest such
    # column's: a compliance fitted about 0 carries them by as little
    columns = [k for k, i in enumerate(free) if i in inertial]
    norms = np.linalg.norm(matrix[:, columns], axis=0)
    unseen += [free[k] for k, n in zip(columns, norms)
               if n < NEGLIGIBLE_INERTIAL_FRACTION * norms.max() and free[k] not in unseen]
    if not unseen:
        return free, structural, at  # the design check's and the solver's start
    return [i for i in free if i not in unseen], _moved_to_n(structural, unseen), None


def _moved_to_n(structural: Identifiability, moved: list[int]) -> Identifiability:
    """``structural`` with the identifiable parameters ``moved`` not identifiable (N)."""
    moved_set = set(moved) & set(structural.identifiable)
    return dataclasses.replace(
        structural, identifiable=tuple(i for i in structural.identifiable if i not in moved_set),
        not_identifiable=tuple(sorted((*structural.not_identifiable, *moved_set))),
        rank=structural.rank - len(moved_set))


# a compliance this many standard errors from 0 (at the compliances-first fit) carries the
# links' weight into the data
SIGNIFICANT_COMPLIANCE_SIGMAS = 3.0


def _significant_compliances(problem: CalibrationProblem, start: np.ndarray, free: list[int],
                             reduced: bool) -> np.ndarray:
    """Per chain joint, whether its compliance at ``start`` (the compliances fitted first)
    lies beyond SIGNIFICANT_COMPLIANCE_SIGMAS of its standard error (the fit's own, the
    noise from its residual) from 0: a joint whose deflection the data do not show carries
    no link's weight into them."""
    space = problem.space
    out = np.zeros(space.chain.n_joints, dtype=bool)
    at = evaluate(problem, start, free, reduced)
    inverse = scipy.linalg.solve_triangular(at.r_factor(), np.eye(len(free)))
    dof = problem.n_equations - len(free)
    noise = float(at.residual @ at.residual) / dof if dof > 0 else np.inf
    std = np.sqrt(np.einsum("ij,ij->i", inverse, inverse) * noise) * unit_scale(problem, free)
    for k, i in enumerate(free):
        j = i - space.n_chain
        if 0 <= j < space.n_compliance:
            out[j] = abs(start[i]) > SIGNIFICANT_COMPLIANCE_SIGMAS * std[k]
    return out


def fixed_indices(space: ParameterSpace, names: Iterable[str]) -> list[int]:
    """The indices in ``space`` of the parameters ``names`` (``fixed``); an UnknownParameter
    naming ``fixed`` for one it lacks, and an InputError saying so for a compliance c<k> of a
    space without compliances."""
    indices = []
    for name in names:
        if is_compliance_name(name) and name not in space.table.names \
                and not space.has_compliance:
            raise InputError(f"`fixed` names the compliance {name}, which the model has only "
                             "when `compliance` asks for the joints' compliances")
        indices.append(space.table.index(name, "fixed"))
    return indices


@dataclass(frozen=True, eq=False)
class ModelStructure:
    """What an identification of a model identifies before any fit: its parameter
    ``space``, the ``start`` values (m, rad), the model's candidates (``model_candidates``;
    ``fixed`` among them or not), the structural analysis of the candidates left free and
    the parameters it identifies (``free``), and the stand-ins of fixed parameters."""

    space: ParameterSpace
    start: np.ndarray
    fixed: tuple[int, ...]
    model_candidates: tuple[int, ...]
    structural: Identifiability
    free: tuple[int, ...]
    stand_ins: tuple[str, ...]

    @property
    def idle_fixed(self) -> tuple[str, ...]:
        """The fixed parameters that are not the model's (kept at their start anyway)."""
        return tuple(self.space.table[i].name for i in self.fixed
                     if i not in self.model_candidates)


def model_structure(chain: KinematicChain, measurements: MeasurementSet,
                    options: IdentifyOptions, initial: np.ndarray | None = None,
                    gravity: GravityTorques | None = None,
                    candidates: Sequence[int] | None = None) -> ModelStructure:
    """The :class:`ModelStructure` of :func:`identify` with the same arguments, without the
    fit (the data's kind and markers only): InputErrors for start values no calibration
    gives and for a model with nothing left to identify."""
    markers = measurements.marker_ids if measurements.kind.value == "position" else ()
    gains = options.gain_joint_indices(chain.n_joints)
    space = ParameterSpace.build(chain, markers, gravity, measurements.payloads,
                                 joint_gains=bool(gains))
    if initial is not None and len(initial) != len(space.table):
        # a start of a wider space: the whole data's (two payloads) for some of its poses
        # (one), or one with joint gains for a fit that has none among its candidates (the
        # PRESS selection's base model)
        for inertials, with_gains in ((None, True), (True, bool(gains)), (True, True)):
            widened = ParameterSpace.build(chain, markers, gravity, measurements.payloads,
                                           inertials, joint_gains=with_gains)
            if len(initial) == len(widened.table):
                space = widened
                break
    start = space.table.nominal().copy() if initial is None else np.array(initial, dtype=float)
    if start.shape != (len(space.table),):
        raise ValueError(f"`initial` has {start.size} values, the parameter space "
                         f"{len(space.table)}")
    for name, value in options.start:
        parameter = space.table[space.table.index(name, "start")]
        if not (parameter.plausible(value) and parameter.plausible_deviation(value)):
            raise InvalidOption("start", dict(options.start),
                                "start values in m and rad (rad/Nm, m/N), a link's within "
                                f"{LINK_DEVIATION_TEXT} of its nominal value",
                                shown=f"{name} = {value:.6g} {parameter.unit.unit} (nominal "
                                      f"{parameter.nominal:.6g})")
        start[space.table.index(name)] = value
    fixed = set(fixed_indices(space, options.fixed))
    compliance = options.compliance.joint_indices(chain.n_joints)
    model_candidates = candidate_parameters(space, options.model, measurements.kind,
                                            bool(options.identify_base), compliance, gains) \
        if candidates is None else [int(i) for i in candidates]
    left_free = [i for i in model_candidates if i not in fixed]
    structure_at = space.structure_values(start)  # the model's set, whatever the start
    structural = structural_identifiability(space, measurements.kind, structure_at, left_free)
    free = list(structural.identifiable)
    stand_ins: tuple[str, ...] = ()
    if fixed:  # a fixed parameter's redundant partner, N in the model, takes its place
        own = set(structural_identifiability(space, measurements.kind, structure_at,
                                             model_candidates).identifiable)
        stand_ins = tuple(space.table[i].name for i in free if i not in own)
    if not free:
        raise InputError(
            f"no parameter left to identify: every parameter of the {options.model.value} "
            "model is in `fixed`" if not left_free else
            f"none of the {options.model.value} model's parameters left free is identifiable "
            f"from {measurements.kind.value} data; fix fewer parameters")
    return ModelStructure(space, start, tuple(sorted(fixed)), tuple(model_candidates),
                          structural, tuple(free), stand_ins)


def _identify(chain, measurements, options, initial, gravity,
              given_candidates=None) -> IdentificationResult:
    clock = _PhaseClock()
    if gravity is not None and options.identify_base and \
            gravity.setup.gravity_direction_measurement is not None and \
            gravity.setup.gravity_placed_by is None:
        # a measurement-frame gravity not placed yet (``prepare`` places it at this start),
        # in the base frame the start's base places
        gravity = gravity.under(gravity_of_placed_base(
            gravity, chain, chain.table.nominal() if initial is None
            else np.asarray(initial, dtype=float)[: len(chain.table)]))
    structure = model_structure(chain, measurements, options, initial, gravity,
                                given_candidates)
    space, start, structural = structure.space, structure.start, structure.structural
    free, stand_ins, fixed = list(structure.free), structure.stand_ins, set(structure.fixed)
    clock.lap("structural")
    problem = CalibrationProblem(space, measurements)
    rows = problem.n_equations  # a marker not seen gives none
    if rows <= len(free):  # no redundant equation: the fit passes through the data
        # at the equations these poses give each (fewer with markers not seen)
        needed = int(len(free) * len(measurements) // rows) + 1 if rows else \
            len(free) // measurements.rows_per_pose + 1
        raise NumericalError(
            f"{measurements.source}: {len(measurements)} "
            f"{'pose gives' if len(measurements) == 1 else 'poses give'} {rows} equations "
            f"for {len(free)} identifiable parameters, none to spare (a fit through every "
            f"point, with no residual to judge it by); at least {needed} poses are needed, "
            "and several times as many make a calibration (or add some parameters to "
            "`fixed`)")
    reduced = reduces(problem, options.solver)
    # the solver's start: the compliances fitted first where the links' gravity parameters
    # are free (``start`` stays the recorded one: parameters.csv's nominal of a compliance)
    begin = _compliances_before_link_inertials(problem, start, free, options)
    free, structural, evaluated = _inertials_the_start_sees(problem, begin, free, structural,
                                                            reduced)
    at_start = evaluate(problem, begin, free, reduced) if evaluated is None else evaluated
    check_finite_start(at_start)
    _check_design(space, measurements, at_start, free)
    clock.lap("design_check")
    outcome = solve(problem, begin, free, options.solver, at_start)
    if gravity is not None:
        space, problem, outcome = _torques_at_fit(problem, outcome, free, options)
        unloaded = _unloaded_at_fit(problem, free, options)
        if unloaded:  # N, and the fit again without them (from the start, at 0)
            free = [i for i in free if i not in unloaded]
            structural = dataclasses.replace(
                structural, identifiable=tuple(i for i in structural.identifiable
                                               if i not in unloaded),
                not_identifiable=tuple(sorted(structural.not_identifiable + unloaded)),
                rank=structural.rank - len(unloaded))
            again = np.array(begin, dtype=float)
            again[list(unloaded)] = start[list(unloaded)]
            outcome = solve(problem, again, free, options.solver)
            space, problem, outcome = _torques_at_fit(problem, outcome, free, options)
    original = problem  # the data's own sigmas, which the model-error indicator judges
    components = None
    estimated = kinds_to_estimate(measurements, options.variance_factor, options.solver.loss)
    if estimated and outcome.converged and rows > len(free):
        problem, outcome, components = _variance_components(problem, outcome, free, options,
                                                            estimated)
    clock.lap("solve")
    at = outcome.at_solution
    r = at.residual
    seen = problem.seen_rows()  # the rows that hold a measurement (statistics over them)
    dof = rows - len(free)
    ssq = float(r @ r)
    # a robust loss is an M-estimator: covariance (J^T J)^-1 sum(psi^2) / (n - p) /
    # mean(psi')^2 (Huber's), or E[psi^2] / E[psi']^2 of Gaussian rows with the stated
    # sigmas; the plain sum of squares, which still held the outliers the loss resisted,
    # had made the standard errors up to 1.6 times too large
    terms = robust_psi(r[seen], options.solver)
    use_posterior = options.variance_factor == "a-posteriori" or (
        options.variance_factor == "auto" and not measurements.sigmas_from_file)
    if components is not None and len(components.estimated) == 1:
        use_posterior = False  # one kind stated (a-priori), the other's factor estimated
    if terms is None:
        residual_variance = ssq / dof if dof > 0 else float("nan")
        factor = residual_variance if (use_posterior and dof > 0) else 1.0
    else:
        residual_variance, posterior = robust_variances(terms, r[seen], dof)
        factor = posterior if (use_posterior and dof > 0) else \
            robust_variance_ratio(options.solver)
    r_factor = at.r_factor()
    singular = np.linalg.svd(r_factor, compute_uv=False)
    try:
        # J = J_s S^-1 (S: unit scale), so (J^T J)^-1 = S R^-1 R^-T S with J_s = Q R
        inverse = scipy.linalg.solve_triangular(r_factor, np.eye(len(free)))
    except np.linalg.LinAlgError:
        raise NumericalError("the normal matrix J^T W J is singular at the solution; add the "
                             "parameters with the largest correlations to `fixed`") from None
    root = inverse * unit_scale(problem, free)[:, None]
    # reported in the chart nearest the start: a fit that ended a whole turn, or a coaxial
    # joint's half turn, away is the same robot (model.equivalent_charts)
    chart = nearest_chart(space.table, outcome.values, start, free)
    covariance = chart.covariance((root @ root.T) * factor, free)
    leverage = _leverage(problem, outcome.values, free, at, inverse)
    # studentized by the noise's variance: the stated one, or the one the fit leaves
    noise = residual_variance if (use_posterior and dof > 0) else 1.0
    outliers = _outliers(problem, r, leverage, noise, options.outlier_threshold)
    # blunders against the median absolute residual's scale, which they do not move (the
    # sum of squares holds them: five 1-5 mm blunders among 120 poses made themselves 8
    # "standard deviations" and no warning, while the clean poses left 0.035 mm); with the
    # sigmas stated, against them unless the bulk of the residuals is larger
    robust = mad_variance(r[seen], dof)
    if not (np.isfinite(robust) and robust > 0):
        robust = residual_variance if dof > 0 else 1.0
    blunder_scale = _blunder_scale(_row_variances(problem, r, dof, robust),
                                   use_posterior and dof > 0)
    # a robust loss's resisted rows are no full equations (robust_covariance)
    jacobian = at.jacobian
    resisted = None if terms is None or jacobian is None else \
        resisted_rows(r, leverage, blunder_scale, seen)
    if jacobian is not None and resisted is not None and resisted.any():
        scale = unit_scale(problem, free)
        covariance = chart.covariance(np.outer(scale, scale) * robust_covariance_scaled(
            jacobian, r, resisted, seen, options.solver, use_posterior and dof > 0), free)
    blunders = _blunders(problem, r, leverage, blunder_scale)
    # a robust loss does not fit the blunders it resisted: they are no model error
    # judged against the data's own sigmas: a factor estimated for a kind would hide its
    # excess (a fit 1,580 times the noise is no noise of 1,580 times the sigma)
    model_error = _model_error(original, r if components is None else r * np.sqrt(
        np.asarray(components.factors)[row_kinds(measurements)]), leverage,
        () if options.solver.loss == "linear" else tuple(o.row for o in blunders))
    if components is not None:
        mended = [kind for kind in components.estimated if kind not in components.limited]
        model_error = dataclasses.replace(
            model_error, position_factor_estimated="position" in mended,
            orientation_factor_estimated="orientation" in mended)
    # data without noise (a simulation's exact poses) leave a residual of round-off and
    # linearisation, correlated by nature
    serial = None if options.solver.loss != "linear" or at.jacobian is None or \
        model_error.noise_free else serial_correlation(
            r, position_rows(problem.measurements)[0], len(measurements),
            at.jacobian @ inverse, seen)
    clock.lap("covariance")
    # least squares spreads blunders over their neighbours (and a large one hides smaller
    # ones): where its worst residual at that scale is beyond a Gaussian maximum, a robust
    # re-fit judges them, and names more if it finds more
    if options.solver.loss == "linear" and dof > 0 and \
            problem.n_rows <= REDUCE_ABOVE_ROWS and float(
            _worst_studentized(problem, r, leverage, blunder_scale).max()) > \
            gaussian_maximum(rows) + 1.0:
        refitted = _robust_blunders(problem, outcome.values, free, options.solver, leverage,
                                    robust, use_posterior and dof > 0)
        if len(refitted) > len(blunders):
            blunders = refitted
    clock.lap("blunders")
    twins = repeated_joints(measurements, [o.row for o in blunders])
    result = IdentificationResult(
        space=space, model=options.model.value, structural=structural, free=tuple(free),
        start=start, estimate=chart.values, covariance=covariance, variance_factor=factor,
        converged=outcome.converged, iterations=outcome.iterations,
        ssq_history=outcome.ssq_history, message=outcome.message,
        condition_number=float(singular[0] / singular[-1]),
        observability=observability_indices(singular), outliers=outliers,
        blunders=tuple(blunders), repeated_blunders=twins,
        seconds=clock.phases(), model_error=model_error, equations=rows,
        loss=str(options.solver.loss), residual_variance=residual_variance,
        variance_from_fit=bool(use_posterior and dof > 0) or (
            components is not None and "position" in components.estimated),
        serial_correlation=serial, variance_components=components,
        barely_moving_joints=tuple(barely_moving_joints(chain, measurements.joints)),
        fixed=tuple(space.table[i].name for i in sorted(fixed)), stand_ins=stand_ins,
        idle_fixed=structure.idle_fixed)
    if gravity is None:
        return result
    fit = compliance_fit(problem, result.estimate, result.std_error, result.status(),
                         options.compliance.payload_mass_known)
    return dataclasses.replace(result, compliance=fit)


# the fits with the torques of the fitted geometry (GravityTorques.placed_at) after the one
# with the URDF's, while they would change a joint's deflection c tau by more than
# TORQUE_REFIT_TOL (rad, m; 0.25 um at 2.5 m): each moves the geometry by the torques' change
# times the compliance, a thousandth of the last (an IRB 6600 at 175 kg: the URDF's torques
# to the fit's changed a deflection by 16 urad, the first re-fit's by 0.025 urad, the next
# would have by 5e-5 urad)
TORQUE_REFITS = 3
TORQUE_REFIT_TOL = 1e-7
# a free compliance's torques moving by more than this share of themselves (RMS over the
# poses) make the fit's Jacobian column of it stale for the re-fit (_torques_at_fit)
STALE_TORQUE_CHANGE = 0.01


def torques_kept(before: np.ndarray, after: np.ndarray, joints: list[int]) -> bool:
    """Whether the torques (n, N) of the chain ``joints`` (0-based) moved by at most
    STALE_TORQUE_CHANGE of their own RMS from ``before`` to ``after`` (a joint without torque
    before that has some after has moved by all of it)."""
    for k in joints:
        size = float(np.sqrt(np.mean(before[:, k] ** 2)))
        moved = float(np.sqrt(np.mean((after[:, k] - before[:, k]) ** 2)))
        if moved > STALE_TORQUE_CHANGE * size:
            return False
    return True


def _torques_at_fit(problem: CalibrationProblem, outcome: SolverOutcome, free: list[int],
                    options: IdentifyOptions
                    ) -> tuple[ParameterSpace, CalibrationProblem, SolverOutcome]:
    """(space, problem, outcome) of the fit whose compliances deflect the joints under the
    gravity torques of its own geometry: a fitted link stands elsewhere than the URDF's, and
    so does its weight's lever (calibrated.urdf's torques, which a user of its compliances
    computes). Re-fitted from a converged fit whose compliances (identified or fixed) are not
    all 0; the measurement frame a base identifies (``options.identify_base``) turns nothing
    under gravity, unless gravity is stated in it (``gravity_direction_measurement``: a
    levelled tracker's), which then turns with the fitted base into the base frame. The space
    returned has the torques of the returned fit's geometry and gravity."""
    space = problem.space
    gravity = space.gravity
    if gravity is None or not outcome.converged or \
            not np.any(space.compliance_values(outcome.values)):
        return space, problem, outcome  # (a fit that did not converge is re-tried or refused)
    base_identified = bool(options.identify_base)
    joints = problem.measurements.joints
    used = problem.torque_model(outcome.values).torques(joints)  # each row's payload
    # from a fit this near, one Gauss-Newton step with the fit's Jacobian (which the torques'
    # thousandth changes as little) reaches the new minimum to a thousandth of its move: two
    # residual evaluations, where LM's trust region took three to five with Jacobians; a
    # robust loss re-weights its rows as the fit did, a reduced problem has no Jacobian kept
    fit_jacobian = None if options.solver.loss != Loss.LINEAR or outcome.at_solution.reduced \
        else (outcome.at_solution, unit_scale(problem, free))
    # the fit's iterations stay its own (`max_iterations` bounds them, r219b); the history
    # shows the re-fit's steps too
    iterations, history = outcome.iterations, list(outcome.ssq_history)
    for refit in range(TORQUE_REFITS + 1):
        geometry = space.chain_values(outcome.values)
        # a measurement-frame gravity follows the fitted base (the measurement frame's place)
        placed = gravity.placed_at(geometry, base_identified, gravity_of_placed_base(
            gravity, space.chain, geometry) if base_identified else None)
        problem = problem.with_gravity(placed)
        space = problem.space
        torques = problem.torque_model(outcome.values).torques(joints)
        change = np.abs(space.compliance_values(outcome.values) * (torques - used)).max()
        if change < TORQUE_REFIT_TOL or refit == TORQUE_REFITS:
            break
        # the fit's Jacobian holds each compliance's column at the torques it was taken at: a
        # free compliance whose torques moved by over STALE_TORQUE_CHANGE of themselves (a
        # tilted gravity's joint 1, all of whose torque the fitted tilt of link 1 makes)
        # needs a fresh solve, one step of the old columns stopped short of the minimum
        # (ssq 1775.68 where 1769.00 is reached, 0.6-0.95 standard errors off: r224c)
        stale = fit_jacobian is not None and torques_kept(
            used, torques, [k for k, index in enumerate(space.compliance_indices)
                            if index in free])
        try:
            step = step_with_jacobian(problem, outcome.values, free, *fit_jacobian) \
                if stale and fit_jacobian is not None else \
                solve(problem, outcome.values, free, options.solver)
        except NoConvergence:  # a step to compliances whose deflection does not settle
            break
        used, outcome = torques, step
        history += step.ssq_history
    return space, problem, dataclasses.replace(outcome, iterations=iterations,
                                               ssq_history=history)


def _unloaded_at_fit(problem: CalibrationProblem, free: list[int],
                     options: IdentifyOptions) -> tuple[int, ...]:
    """The free compliances whose joint's RMS torque over the poses is negligible
    (:func:`negligible_torques`) under the gravity the fit placed, where the fit placed it:
    a measurement-frame gravity (a levelled tracker's) with the base identified. The model's
    structure judged them under the start's base, a guess 0.5-2 mrad off, which loads joint 1
    of a level robot with 5e-4..2e-3 of joint 2's torque: at the fitted, level base that
    torque is gone, and an IRB 120's c1 came out at -212,601 +- 91,602 urad/Nm, warned of as
    a fit absorbing another error (review r226c M1; a tilted robot's joint 1 stays loaded)."""
    space = problem.space
    gravity = space.gravity
    if gravity is None or not options.identify_base or \
            gravity.setup.gravity_direction_measurement is None:
        return ()
    negligible = negligible_torques(problem.torque_rms(), space.chain.joint_types)
    return tuple(int(index) for j, index in enumerate(space.compliance_indices)
                 if negligible[j] and int(index) in free)


def _variance_components(problem: CalibrationProblem, outcome: SolverOutcome, free: list[int],
                         options: IdentifyOptions, estimated: tuple[str, ...]
                         ) -> tuple[CalibrationProblem, SolverOutcome,
                                    VarianceComponents | None]:
    """(problem, outcome, components) of the fit re-weighted by Helmert's variance
    components of the kinds ``estimated`` (``variance_components``), from the fit
    ``outcome`` of ``problem`` (the data's sigmas): each kind's factor times r_k^T r_k /
    sum (1 - h_ii) over its rows, re-fitted from the last fit until every factor changes by
    under VCE_TOLERANCE (VCE_MAX_ITERATIONS at most; one re-weighting where an estimated
    kind has under VCE_ITERATED_REDUNDANCY redundant equations). The input unchanged with
    None where
    both kinds are estimated and one has under VCE_MIN_REDUNDANCY redundant equations, with
    the record of the factor pooled then (``variance_components.pooled``); one kind
    estimated beside a stated one is estimated however few its redundant equations (review
    r225 H1)."""
    data = problem.measurements
    leverage = _fit_leverage(problem, outcome, free)
    redundancy = group_redundancy(data, leverage)
    if len(estimated) == 2 and min(redundancy) < VCE_MIN_REDUNDANCY:
        return problem, outcome, pooled(data, redundancy)
    factors, fitted, refits = (1.0, 1.0), problem, 0
    limited: tuple[str, ...] = ()
    few = min(redundancy[KINDS.index(kind)] for kind in estimated) < VCE_ITERATED_REDUNDANCY
    for _ in range(1 if few else VCE_MAX_ITERATIONS):
        new, change, limited = updated(factors, estimated, outcome.at_solution.residual,
                                       leverage, data)
        if change < VCE_TOLERANCE or not (np.all(np.isfinite(new)) and min(new) > 0.0):
            break  # converged, or rows that the fit meets exactly (no sigma of 0)
        factors = new
        fitted = CalibrationProblem(problem.space, scaled(data, factors))
        step = solve(fitted, outcome.values, free, options.solver)
        if problem.space.gravity is not None:
            _, fitted, step = _torques_at_fit(fitted, step, free, options)
        refits += 1
        outcome = dataclasses.replace(step, iterations=outcome.iterations + step.iterations,
                                      ssq_history=outcome.ssq_history + step.ssq_history)
        leverage = _fit_leverage(fitted, outcome, free)
    return fitted, outcome, VarianceComponents(
        factors, estimated, group_redundancy(data, leverage), refits, limited)


def _fit_leverage(problem: CalibrationProblem, outcome: SolverOutcome,
                  free: list[int]) -> np.ndarray:
    """The hat matrix's diagonal at the fit ``outcome`` of ``problem``."""
    at = outcome.at_solution
    inverse = scipy.linalg.solve_triangular(at.r_factor(), np.eye(len(free)))
    return _leverage(problem, outcome.values, free, at, inverse)


def robust_variances(terms: tuple[np.ndarray, np.ndarray], weighted_residual: np.ndarray,
                     dof: int) -> tuple[float, float]:
    """(noise variance, covariance factor), in sigmas^2, of a robust fit with rows' (psi,
    psi') ``terms`` and ``dof`` redundant equations: the noise from the median absolute
    residual (1.4826 MAD, over 1 - p/n), which the outliers the loss resisted do not move;
    the factor of (J^T J)^-1 Huber's sum(psi^2) / (n - p) / mean(psi')^2 times his
    small-sample K^2, K = 1 + (p / n) var(psi') / mean(psi')^2 (without it the standard
    errors were 15 % small at f_scale 0.5)."""
    if dof <= 0:
        return float("nan"), float("nan")
    psi, slope = terms
    n = len(psi)
    p = n - dof
    mean_slope = max(float(np.mean(slope)), 1e-12)
    k = 1.0 + (p / n) * float(np.var(slope)) / mean_slope ** 2
    posterior = float(psi @ psi) / dof / mean_slope ** 2 * k ** 2
    return mad_variance(weighted_residual, dof), posterior


def mad_variance(weighted_residual: np.ndarray, dof: int) -> float:
    """The noise variance (in sigmas^2) from the median absolute residual: (1.4826 MAD)^2
    over the share dof / n of redundant equations; a few blunders do not move it."""
    n = len(weighted_residual)
    if dof <= 0 or n == 0:
        return float("nan")
    return (1.4826 * float(np.median(np.abs(weighted_residual)))) ** 2 / (dof / n)


# A studentized residual (at the median absolute residual's scale) beyond this is no noise
# (p ~ 1e-50); it is a blunder when it also stands BLUNDER_GAP times above every pose below
# it: a smooth error the model cannot represent reaches 9-16 on its worst pose, but its
# tail is continuous (16.0, 14.5, 14.2: an unmodelled gravity deflection), while blunders
# stand apart (25.8-104 above 7.9); the GROSS_OUTLIER_COUNT worst are named
GROSS_OUTLIER_SIGMAS = 15.0
BLUNDER_GAP = 2.0
BLUNDER_FLOOR = 8.0  # the least of several blunders, when the worst is past 15
GROSS_OUTLIER_COUNT = 3

# a joint "barely moves" in a data set when its values span less than this fraction of its
# range (upper - lower limit; 2 pi rad or 1 m where a limit is infinite)
BARELY_MOVING_FRACTION = 0.01


def barely_moving_phrase(joints: Sequence[int], where: str) -> tuple[str, str]:
    """'joint 4 barely moves in ``where`` (values spanning less than 1% of the joint range)'
    for the 1-based ``joints``, and their name for advice ('joint 4', 'joints 2, 3')."""
    single = len(joints) == 1
    named = f"{'joint' if single else 'joints'} {', '.join(str(j) for j in joints)}"
    return (f"{named} barely {'moves' if single else 'move'} in {where} (values spanning less "
            f"than {BARELY_MOVING_FRACTION:.0%} of the joint range)", named)


def barely_moving_joints(chain: KinematicChain, joints: np.ndarray) -> list[int]:
    """The joints (1-based) whose values in ``joints`` (n, N) span less than
    :data:`BARELY_MOVING_FRACTION` of their range."""
    joints = np.atleast_2d(joints)
    spread = joints.max(axis=0) - joints.min(axis=0)
    default = np.array([2 * np.pi if t is JointType.REVOLUTE else 1.0 for t in chain.joint_types])
    span = np.asarray(chain.upper) - np.asarray(chain.lower)
    span = np.where(np.isfinite(span) & (span > 0), span, default)
    return [int(j) + 1 for j in np.flatnonzero(spread < BARELY_MOVING_FRACTION * span)]


# two joints whose values correlate this closely over the poses move only together (one is
# an affine function of the other): the design sees their motions as one
COUPLED_CORRELATION = 0.9999


def coupled_joints(joints: np.ndarray, moving: Sequence[int] = ()
                   ) -> list[tuple[int, int, float, float, float]]:
    """Tuples (i, j, a, b, correlation) of 1-based joints i < j whose values over the poses
    ``joints`` (n, N; rad, m) follow q_j = a q_i + b (least squares) with |correlation| above
    :data:`COUPLED_CORRELATION`, among ``moving`` (1-based; all joints if empty): those two
    move only together."""
    joints = np.atleast_2d(np.asarray(joints, dtype=float))
    moving = list(moving) or list(range(1, joints.shape[1] + 1))
    centred = joints - joints.mean(axis=0)
    found = []
    for k, i in enumerate(moving):
        for j in moving[k + 1:]:
            x, y = centred[:, i - 1], centred[:, j - 1]
            norm = float(np.sqrt((x @ x) * (y @ y)))
            correlation = float(x @ y) / norm if norm > 0 else 0.0
            if abs(correlation) > COUPLED_CORRELATION:
                slope = float(x @ y) / float(x @ x)
                found.append((i, j, slope, float(np.mean(joints[:, j - 1])
                                                 - slope * np.mean(joints[:, i - 1])),
                              correlation))
    return found


def coupled_phrase(pairs: Sequence[tuple[int, int, float, float, float]], where: str) -> str:
    """'joints 2 and 3 move only together in ``where`` (q3 = -1 q2 - 1, correlation -1):
    add poses that move one without the other' for :func:`coupled_joints`' tuples."""
    relations = "; ".join(f"q{j} = {a:.4g} q{i} {'-' if b < 0 else '+'} {abs(b):.4g}, "
                          f"correlation {c:.6g}" for i, j, a, b, c in pairs)
    named = ", ".join(f"{i} and {j}" for i, j, *_ in pairs)
    return (f"joints {named} move only together in {where} ({relations}): add poses that "
            "move one without the other")


def _check_design(space: ParameterSpace, measurements: MeasurementSet, at: Evaluation,
                  free: list[int]) -> None:
    """Raise :class:`RankDeficient` unless the data identify every parameter in ``free``."""
    matrix = at.jacobian if at.jacobian is not None else at.r_factor()
    local = classify_columns(matrix, list(range(len(free))), rows=len(at.residual))
    bad = [free[i] for i in (*local.not_identifiable, *local.no_effect)]
    if not bad:
        return
    names = [space.table[i].name for i in bad]
    joints = barely_moving_joints(space.chain, measurements.joints)
    coupled = coupled_joints(measurements.joints, [
        j for j in range(1, space.chain.n_joints + 1) if j not in joints])
    if joints:
        phrase, named = barely_moving_phrase(joints, "them")
        advice = f"{phrase}: add poses that move {named}, or add those parameters to `fixed`"
    elif not coupled:
        advice = ("add poses that spread the joint values more widely, or add those "
                  "parameters to `fixed`")
    if coupled:
        advice = (f"{advice}; " if joints else "") + \
            f"{coupled_phrase(coupled, 'them')}, or add those parameters to `fixed`"
    distinct = len(np.unique(np.round(measurements.joints, 9), axis=0))
    if distinct < len(measurements):  # repeats add no direction to the design
        advice = (f"only {distinct} of them are distinct configurations (the others repeat "
                  f"them); {advice}")
    raise RankDeficient(
        f"rank-deficient design: {', '.join(names)} cannot be identified from these "
        f"{len(measurements)} poses; {advice}", parameters=names, joints=joints)


class _PhaseClock:
    """Wall time of consecutive phases, s."""

    def __init__(self) -> None:
        self.began = self.last = time.perf_counter()
        self.seconds: dict[str, float] = {}

    def lap(self, name: str) -> None:
        now = time.perf_counter()
        self.seconds[name] = now - self.last
        self.last = now

    def phases(self) -> dict[str, float]:
        return {**self.seconds, "total": time.perf_counter() - self.began}


# joints this close (rad, m) in every joint are one pose measured again
REPEATED_JOINTS_TOLERANCE = 1e-6


def repeated_joints(measurements: MeasurementSet, rows: Sequence[int]
                    ) -> tuple[tuple[int, int, float], ...]:
    """For each 0-based row of ``rows`` (in order) the other poses with its joints (within
    :data:`REPEATED_JOINTS_TOLERANCE` in every joint): (its line, the other's line, the
    largest distance in mm between the two poses' positions of a marker both saw)."""
    joints, positions = measurements.joints, measurements.positions
    lines = measurements.line_numbers
    found = []
    for row in rows:
        same = np.max(np.abs(joints - joints[row]), axis=1) <= REPEATED_JOINTS_TOLERANCE
        for other in np.flatnonzero(same):
            distance = np.linalg.norm(positions[other] - positions[row], axis=-1)
            if other != row and np.any(np.isfinite(distance)):
                found.append((int(lines[row]), int(lines[other]),
                              float(np.nanmax(distance)) * 1e3))
    return tuple(found)


def _leverage(problem: CalibrationProblem, values: np.ndarray, free: list[int],
              at: Evaluation, r_inverse: np.ndarray) -> np.ndarray:
    """Diagonal of the hat matrix J (J^T J)^-1 J^T with J = Q R: h_i = |R^-T j_i|^2 (the
    squared row norms of Q = J R^-1), block by block (a reduced evaluation has no whole
    Jacobian: its blocks are computed again)."""
    if at.jacobian is not None:
        blocks: Iterable = ((slice(None), at.jacobian),)
    else:
        scale = unit_scale(problem, free)
        blocks = ((rows, jac * scale) for rows, _, jac in
                  problem.weighted_blocks(values, np.asarray(free, dtype=int)))
    leverage = np.empty(problem.n_rows)
    for rows, jac in blocks:
        q = jac @ r_inverse
        leverage[rows] = np.einsum("ij,ij->i", q, q)
    return np.clip(leverage, 0.0, 1.0 - 1e-12)


def _model_error(problem: CalibrationProblem, weighted_residual: np.ndarray,
                 leverage: np.ndarray, left_out: tuple[int, ...] = ()) -> ModelErrorIndicator:
    """Training position RMS against the noise's prediction (:class:`ModelErrorIndicator`),
    both over the poses not in ``left_out`` (0-based rows)."""
    m = problem.measurements
    position, sigma = position_rows(m)
    kept = np.ones(len(m), dtype=bool)
    kept[list(left_out)] = False
    if not kept.any():  # nothing left to judge by: every pose
        kept[:], left_out = True, ()
    position = position & np.repeat(kept, len(position) // len(m))
    points = int(position.sum()) // 3
    error = weighted_residual[position] * sigma[position]
    training = float(np.sqrt(np.sum(error ** 2) / points))
    predicted = float(np.sqrt(np.sum(sigma[position] ** 2 * (1.0 - leverage[position]))
                              / points))
    # each row's e^2 / (1 - h) is unbiased for its variance, whatever part is noise
    unexplained = float(np.sqrt(np.sum(error ** 2 / (1.0 - leverage[position])) / points))
    orientation: tuple[float | None, float | None] = (None, None)
    orientation_dof = None
    if m.kind is MeasurementKind.POSE:  # the rotation rows, as the position ones
        by_pose = np.zeros((len(m), 6), dtype=bool)
        by_pose[:, 3:] = kept[:, None]
        rotation = by_pose.ravel()
        poses = int(rotation.sum()) // 3
        turned = weighted_residual[rotation] * sigma[rotation]
        orientation = (
            float(np.sqrt(np.sum(turned ** 2) / poses)) * MRAD_PER_RAD,
            float(np.sqrt(np.sum(sigma[rotation] ** 2 * (1.0 - leverage[rotation])) / poses))
            * MRAD_PER_RAD)
        orientation_dof = float(np.sum(1.0 - leverage[rotation]))
    chain = problem.space.chain
    hints = tuple(
        f"prismatic joint {j} ({chain.joint_names[j - 1]}) spans "
        f"{m_to_mm(np.ptp(m.joints[:, j - 1])):.3g} mm of its "
        f"{m_to_mm(chain.upper[j - 1] - chain.lower[j - 1]):.3g} mm range (in metres in a "
        "file read in mm?)" for j in barely_moving_joints(chain, m.joints)
        if chain.joint_types[j - 1] is JointType.PRISMATIC)
    hints += _measurement_gravity_hint(problem.space)
    per_pose = np.linalg.norm(weighted_residual.reshape(len(m), -1), axis=1) * kept
    if len(per_pose) >= 3:
        second, first = np.argsort(per_pose)[-2:]
        if per_pose[first] > DOMINANT_POSE_RATIO * per_pose[second]:
            hints += (f"the pose of line {m.line_numbers[first]} has by far the largest "
                      f"residual ({per_pose[first] / per_pose[second]:.3g} times the next): "
                      "an outlier? (a robust `loss`, e.g. huber, resists it)",)
    return ModelErrorIndicator(m_to_mm(training), m_to_mm(predicted),
                               m.sigmas_from_file if m.kind is MeasurementKind.POSITION
                               else m.position_sigmas_a_priori,
                               hints, tuple(m.line_numbers[i] for i in sorted(left_out)),
                               sigmas_stated_by(m), gravity_cause(problem.space),
                               m_to_mm(unexplained), *orientation,
                               orientation_sigmas_stated_by(m),
                               float(np.sum(weighted_residual[position] ** 2)),
                               float(np.sum(1.0 - leverage[position])), orientation_dof,
                               gains_modelled=problem.space.joint_gains)


# a gravity stated in the measurement frame that the fit turns this far from the base
# frame's -z is named beside a model error (a y-up frame stated level came out horizontal)
MEASUREMENT_GRAVITY_HINT_DEG = 30.0


def _measurement_gravity_hint(space: ParameterSpace) -> tuple[str, ...]:
    """A hint for the model-error warnings when gravity was stated in the measurement frame
    and the fit placed it more than MEASUREMENT_GRAVITY_HINT_DEG from the base frame's -z
    (a robot mounted so is no mistake, but a y-up frame stated level is: review r220's fit
    left 142 times the noise)."""
    setup = None if space.gravity is None else space.gravity.setup
    if setup is None or setup.gravity_direction_measurement is None:
        return ()
    angle = float(np.degrees(tilt_rad(setup.gravity_direction_base)))
    if angle <= MEASUREMENT_GRAVITY_HINT_DEG:
        return ()
    stated = ", ".join(f"{v:.3g}" for v in setup.gravity_direction_measurement)
    return (f"the gravity stated in the measurement frame ({stated}) is {angle:.3g} deg from "
            "the base frame's -z where the fit placed that frame: unless the robot is "
            "mounted so, check `gravity` (level is the measurement frame's -z; a frame whose "
            "y is up takes measurement:0,-1,0)",)


# what the model-error warnings say of a joint's scale error, where the model has no gains
GAIN_CAUSE = "a joint's scale error (a gear ratio, a track's pitch): `joint_gains`"


def gravity_cause(space: ParameterSpace) -> str:
    """What of the gravity deflection a fit in ``space`` may get wrong, as its warnings name
    it: without compliances, the deflection itself (an IRB 6600 under 150 kg, fitted
    without, left 300 times a tracker's 0.03 mm); with them and no payload stated, a
    payload on the robot (its stiffnesses came out 17 to 73 times their errors off); with
    one, its mass or centre of mass, or link masses other than the URDF's (a payload 20 %
    off biased c2 and c3 by 5-15 %)."""
    if not space.has_compliance:
        return ("joint compliance under gravity or a payload, which the model leaves out: "
                "`compliance`, `payload_mass_kg`")
    if space.gravity is None or space.gravity.setup.payload_mass_kg == 0.0:
        return "a payload on the robot that `payload_mass_kg` does not state"
    return ("a payload mass or centre of mass other than `payload_mass_kg` states, or link "
            "masses other than the URDF's")


def sigmas_stated_by(m: MeasurementSet) -> str:
    """What stated the position sigmas of ``m`` (a key of STATED_BY), "" for the default."""
    if m.source_table is not None and m.source_table.has("sx"):
        return "file"
    if m.sigmas_from_file:
        return "data"
    return "argument" if m.sigmas_stated else ""


def orientation_sigmas_stated_by(m: MeasurementSet) -> str:
    """What stated the orientation sigmas of pose data ``m``: "file" (sgx, sgy, sgz),
    "argument" (``sigma_rotation_rad`` given to ``MeasurementSet.from_arrays``), "data" (a
    simulation's own), "" for the default or a typed --sigma-rot (estimated, not stated)."""
    if m.source_table is not None:
        return "file" if m.source_table.has("sgx") else ""
    if m.rotation_sigmas_from_file:
        return "argument"
    return "data" if m.sigmas_from_file else ""


def position_rows(m: MeasurementSet) -> tuple[np.ndarray, np.ndarray]:
    """Which residual rows of ``m`` are position rows that hold a measurement (a flat mask:
    a marker not seen has none), and every row's sigma (m and rad)."""
    rows = m.sigma_rows()  # (n, rows_per_pose)
    mask = np.zeros(rows.shape, dtype=bool)
    mask[:, :3 if m.kind.value == "pose" else rows.shape[1]] = True
    return (mask & m.seen_rows()).ravel(), rows.ravel()


def position_rms_m(m: MeasurementSet, weighted_residual: np.ndarray) -> float:
    """RMS over the measured points of ``m`` of the position error's norm (m), from its
    weighted residual rows (rows / sigma)."""
    position, sigma = position_rows(m)
    error = weighted_residual[position] * sigma[position]
    return float(np.sqrt(np.sum(error ** 2) / (int(position.sum()) // 3)))


def _robust_blunders(problem: CalibrationProblem, values: np.ndarray, free: list[int],
                     settings: SolverSettings, leverage: np.ndarray, noise: float,
                     a_posteriori: bool) -> list[SuspectedOutlier]:
    """:func:`_blunders` of a soft-L1 re-fit from the least-squares ``values`` (its scale
    ROBUST_REFIT_SCALE times the noise's, ``noise`` in sigmas^2): least squares spreads
    several blunders over their neighbours, and at its median residual's scale three
    50-sigma blunders of a UR10's x, y, z data scored 4-14, none past the threshold; the
    robust fit leaves them whole (37-50). Only the diagnosis: the estimate stays the least
    squares one. Empty when the re-fit does not converge (in at least REFIT_ITERATIONS)."""
    robust = dataclasses.replace(settings, solver=Solver.LM, loss=Loss.SOFT_L1,
                                 f_scale=ROBUST_REFIT_SCALE * float(np.sqrt(noise)),
                                 max_iterations=max(REFIT_ITERATIONS, settings.max_iterations))
    try:
        refit = solve(problem, values, free, robust)
    except CalibkitError:
        return []
    if not refit.converged:
        return []
    residual = refit.at_solution.residual
    dof = problem.n_equations - len(free)
    scale = mad_variance(residual[problem.seen_rows()], dof)
    if not (np.isfinite(scale) and scale > 0):
        return []
    return _blunders(problem, residual, leverage,
                     _blunder_scale(_row_variances(problem, residual, dof, scale),
                                    a_posteriori))


def _row_variances(problem: CalibrationProblem, weighted_residual: np.ndarray, dof: int,
                   fallback: float) -> np.ndarray:
    """Per residual row, the noise variance (sigmas^2) of its kind from its median absolute
    residual: position and orientation rows apart (one shared median let orientation noise
    10 times its stated ratio to the positions' hide every position blunder); ``fallback``
    where a kind's is not finite and positive."""
    position, _ = position_rows(problem.measurements)
    seen = problem.seen_rows()
    variances = np.full(len(weighted_residual), float(fallback))
    if dof <= 0:
        return variances
    share = dof / int(seen.sum())  # of redundant equations, as mad_variance's
    for rows in (position, ~position & seen):
        if rows.any():
            value = (1.4826 * float(np.median(np.abs(weighted_residual[rows])))) ** 2 / share
            if np.isfinite(value) and value > 0:
                variances[rows] = value
    return variances


def _blunder_scale(noise: np.ndarray, a_posteriori: bool) -> np.ndarray:
    """The noise variance per row (sigmas^2) blunders are judged against: the median
    residual's ``noise``; with the sigmas stated (a-priori), they, unless the bulk is
    larger."""
    return noise if a_posteriori else np.maximum(1.0, noise)


def gaussian_maximum(rows: int) -> float:
    """About the largest |z| of ``rows`` standard normal values, sqrt(2 ln(2 rows)): a
    least-squares fit whose worst studentized residual at the median residual's scale
    exceeds it by 1 or more has outliers that a robust re-fit looks at
    (:func:`_robust_blunders`); below, it is noise (600,000 rows reach 5.3)."""
    return float(np.sqrt(2.0 * np.log(2.0 * max(rows, 1))))


# the robust re-fit's soft-L1 scale, in noise standard deviations: residuals within it
# count as least squares does, those beyond it grow like their square root
ROBUST_REFIT_SCALE = 2.0
REFIT_ITERATIONS = 50  # the re-fit's budget, at least (the fit's own if larger)


def _blunders(problem: CalibrationProblem, weighted_residual: np.ndarray,
              leverage: np.ndarray, factor: float | np.ndarray) -> list[SuspectedOutlier]:
    """The poses (worst first) that stand apart, when the worst studentized residual (at the
    noise variance ``factor``) exceeds GROSS_OUTLIER_SIGMAS: the k worst, for the largest k
    whose k-th exceeds BLUNDER_FLOOR and BLUNDER_GAP times the next pose's (ten blunders of
    14-26 sigma above a bulk of 4); none if no k does."""
    worst = _worst_studentized(problem, weighted_residual, leverage, factor)
    order = np.argsort(-worst, kind="stable")
    values = np.append(worst[order], 0.0)
    if not values[0] > GROSS_OUTLIER_SIGMAS:
        return []
    candidates = np.flatnonzero((values[:-1] > BLUNDER_FLOOR)
                                & (values[:-1] >= BLUNDER_GAP * values[1:]))
    count = int(candidates[-1]) + 1 if len(candidates) else 0
    lines = problem.measurements.line_numbers
    return [SuspectedOutlier(int(i), int(lines[i]), float(worst[i])) for i in order[:count]]


def _worst_studentized(problem: CalibrationProblem, weighted_residual: np.ndarray,
                       leverage: np.ndarray, factor: float | np.ndarray) -> np.ndarray:
    """Per pose, its largest studentized residual component |r_i| / sqrt(factor (1 - h_ii))
    (h: leverage, the diagonal of the hat matrix; ``factor`` one variance, or one per
    row)."""
    studentized = np.abs(weighted_residual) / np.sqrt(factor * (1.0 - leverage))
    return studentized.reshape(len(problem.measurements), -1).max(axis=1)


def _outliers(problem: CalibrationProblem, weighted_residual: np.ndarray,
              leverage: np.ndarray, factor: float, threshold: float) -> list[SuspectedOutlier]:
    """Poses with a studentized residual component r_i / (sigma sqrt(1 - h_ii)) above
    ``threshold`` (h: leverage, the diagonal of the hat matrix), worst first."""
    worst = _worst_studentized(problem, weighted_residual, leverage, factor)
    flagged = sorted(np.flatnonzero(worst > threshold), key=lambda i: -worst[i])
    return [SuspectedOutlier(int(i), int(problem.measurements.line_numbers[i]), float(worst[i]))
            for i in flagged]
