"""Thesis chapter 5 end to end (Sec. 5.1-5.3), on the IRB 6600 or any other robot.

Actual robot = nominal + deviations (Table 5.1 on the IRB 6600, random ones of a given RMS,
or a parameters file's); candidate poses inside the joint limits whose tool z-axis faces the
sensor; measurements with Table 5.2 noise (full poses, or marker positions); the default
selection method (``selection.detmax.DEFAULT_METHOD``) selects a set (Jacobian at the nominal
model); random sets of the same size;
identification of each; validation against the true poses of the candidates that a set did
not use. Beside each estimation error stands its Cramer-Rao standard deviation
sqrt(diag((J^T W J)^-1)) at the reference parameters, with the sigmas the noise was drawn with.

Estimation errors are measured against the model's own best fit to the noise-free poses of
all candidates (the reference): for the ``thesis`` model that is the true robot itself;
``complete`` re-expresses the same robot in its own parameters (part of link 1 and of the tool
moves into base_* and tool_*); ``offsets`` cannot represent the robot, so what it estimates
depends on which poses it sees: its estimation errors and validation RMS both carry that
model error.

The measured set is drawn once for all sets (the thesis's design); random set k takes its
rows from a seed derived from the run's seed and k, and the sets (with the two design bounds)
run as independent tasks, in one process or in ``jobs`` processes with the same bytes out.
All BLAS calls run on one thread: the matrices are small, and several processes then do not
oversubscribe the cores.

With ``compliance`` (issue #12) the true robot's joints deflect under gravity, q_eff = q +
C tau(q_eff), with the payload and gravity direction of the settings and the true stiffnesses
of ``simulation.compliance`` (given, the robot's stated ones, or the 0.5 mrad rule), the
torques those of its own links (where its true geometry puts them); the
exact and measured poses are those of the deflected robot, the reference fit, the selection
(design with the compliance columns) and every set identify the ``compliance`` joints, and
the selected set is identified once more without compliance (``geometric_only``) to show the
error compliance leaves. Without it nothing changes.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np
from threadpoolctl import threadpool_limits

from calibkit.arguments import flag, integer, number, optional_number, point, points, vector
from calibkit.dynamics.setup import ComplianceSetup, Mount, setup_of_mm
from calibkit.errors import InputError, InvalidOption, NoConvergence, NumericalError, choice
from calibkit.identification.accuracy import rms_report
from calibkit.identification.compliance import (
    NONE,
    ComplianceOptions,
    compliance_joints,
    gravity_model,
)
from calibkit.identification.identify import (
    IdentificationResult,
    IdentifyOptions,
    VarianceFactor,
    identify,
)
from calibkit.identification.models import MODELS, Model
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import MAX_ITERATIONS, Solver, SolverSettings
from calibkit.measurements import (
    MAX_MARKER_OFFSET_M,
    SIGMA_POSITION_RANGE_MM,
    SIGMA_ROTATION_RANGE_MRAD,
    MeasurementKind,
    MeasurementSet,
    far_marker,
)
from calibkit.model.parameters import LINK_DEVIATION_TEXT, PLAUSIBLE_JOINT_GAIN, Parameter
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb6600
from calibkit.robots.registry import Robot, is_loaded_from, load_robot, robot_spec
from calibkit.selection.candidates import SensorConstraint, joint_bounds, sample_candidates
from calibkit.selection.criteria import Index
from calibkit.selection.design import DesignBlocks
from calibkit.selection.detmax import SelectionStep
from calibkit.selection.select import SelectionSettings, candidate_set, select_poses
from calibkit.selection.workcell import WorkcellConstraint, workcell_predicate
from calibkit.simulation.compliance import (
    ComplianceEffect,
    TrueCompliance,
    check_stiffness,
    compliance_effect,
    true_compliance,
    with_compliances,
)
from calibkit.simulation.deviations import (
    TABLE_5_1_RMS_MM_MRAD,
    DeviationSource,
    check_scale,
    random_deviations,
    thesis_deviations,
)
from calibkit.simulation.measurements import simulate_measurements
from calibkit.simulation.monte_carlo import (
    STREAM_CANDIDATES,
    STREAM_DEVIATIONS,
    STREAM_NOISE,
    DesignBoundTask,
    DOptimalBoundTask,
    MonteCarloContext,
    SetOutcome,
    SetTask,
    random_set_rows,
    seeded_stream,
)
from calibkit.simulation.parallel import Task, resolve_jobs, run_tasks, start_worker_server
from calibkit.simulation.sensor import check_sensor_location, default_sensor_mm
from calibkit.units import MM_PER_M, MRAD_PER_RAD, PPM_PER_UNIT, m_to_mm, mm_to_m

__all__ = ["NOISE_LEVELS", "GeometricOnlyFit", "SetOutcome", "SimulationResult",
           "SimulationSettings",
           "cramer_rao_covariance", "parse_noise", "predicted_rms", "run_simulation"]

# Table 5.2: (position mm, orientation mrad)
NOISE_LEVELS = {"N1": (0.05, 0.25), "N2": (0.25, 1.0), "N3": (1.0, 10.0)}


MAX_NOISE_MM, MAX_NOISE_MRAD = 100.0, 100.0  # beyond, no pose is measured (1e300: "rank")
# below, the sigmas a measurement file may state
MIN_NOISE_MM, MIN_NOISE_MRAD = SIGMA_POSITION_RANGE_MM[0], SIGMA_ROTATION_RANGE_MRAD[0]
# sigmas in mm and mrad further apart than this weigh one kind of row so far above the other
# that the design's QR sees the lighter kind's parameters as round-off (1e-6,100 ended as a
# "rank-deficient design" of poses that identify everything at N1)
MAX_NOISE_RATIO = 1e5
# a simulated noise below these (1 um, 1 urad) is no measuring system's: SI values typed
# into the mm, mrad text (review r223 M4: "2e-5,1e-4" ran a 20 nm tracker), warned of
MIN_PLAUSIBLE_NOISE_MM, MIN_PLAUSIBLE_NOISE_MRAD = 1e-3, 1e-3
# SI noise fields above these (m, rad) hold mm and mrad: no measuring system calibrates with
# 5 mm or 50 mrad of noise
MAX_PLAUSIBLE_NOISE_M, MAX_PLAUSIBLE_NOISE_RAD = 5e-3, 5e-2


def parse_noise(text: str) -> tuple[str, float, float]:
    """'N1'..'N3' or 'POS_MM,ROT_MRAD' -> (label, sigma position m, sigma rotation rad)."""
    if text in NOISE_LEVELS:
        position_mm, rotation_mrad = NOISE_LEVELS[text]
        return text, mm_to_m(position_mm), rotation_mrad / MRAD_PER_RAD
    try:
        position_mm, rotation_mrad = (float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"`noise` takes N1, N2, N3 or POS_MM,ROT_MRAD, got '{text}'") from None
    if not (position_mm > 0 and rotation_mrad > 0 and np.isfinite(position_mm + rotation_mrad)):
        raise InputError(f"`noise`: both sigmas must be positive, got '{text}'")
    if position_mm > MAX_NOISE_MM or rotation_mrad > MAX_NOISE_MRAD or \
            position_mm < MIN_NOISE_MM or rotation_mrad < MIN_NOISE_MRAD:
        raise InputError(f"`noise`: from {MIN_NOISE_MM:g} to {MAX_NOISE_MM:g} mm and "
                         f"{MIN_NOISE_MRAD:g} to {MAX_NOISE_MRAD:g} mrad (a measurement "
                         f"system's sigmas), got '{text}'")
    if max(position_mm / rotation_mrad, rotation_mrad / position_mm) > MAX_NOISE_RATIO:
        raise InputError(f"`noise`: the sigmas {position_mm:g} mm and {rotation_mrad:g} mrad "
                         f"are more than {MAX_NOISE_RATIO:g} times apart, which leaves the "
                         "lighter-weighted rows' parameters to round-off; bring them closer")
    return text, mm_to_m(position_mm), rotation_mrad / MRAD_PER_RAD


# the largest true joint gain (ppm): a parameters file's and a calibration's limit (10 %)
MAX_TRUE_GAIN_PPM = PLAUSIBLE_JOINT_GAIN * PPM_PER_UNIT


def check_true_gains(values: object) -> tuple[float, ...]:
    """``values`` (the true joint gains, ppm) as floats, each finite and within
    MAX_TRUE_GAIN_PPM of 0; an InvalidOption naming ``true_gains_ppm`` otherwise."""
    try:
        out = tuple(float(v) for v in values)  # type: ignore[attr-defined]
    except (TypeError, ValueError):
        out = ()
    if not out or not all(abs(v) <= MAX_TRUE_GAIN_PPM for v in out):  # NaN fails too
        raise InvalidOption("true_gains_ppm", values, "one number per chain joint (ppm), "
                            f"each from -{MAX_TRUE_GAIN_PPM:g} to {MAX_TRUE_GAIN_PPM:g} (a "
                            "joint's scale error of at most 10 %)")
    return out


@dataclass(frozen=True)
class SimulationSettings:
    """What to simulate. ``None`` means the robot's default (see :func:`resolve_settings`):
    ``deviations`` thesis for the IRB 6600 and random otherwise, ``scale`` (RMS of random
    deviations: lengths mm, angles mrad) Table 5.1's, ``sensor_mm`` the robot's default
    sensor (``calibkit.simulation.sensor``). ``deviations`` = file: the true robot is
    ``deviations_file`` (the API's ``simulate`` reads it; :func:`run_simulation` takes its
    values as ``true_values``). ``markers_mm``: marker offsets in frame L (mm) for
    ``measure`` = position.
    ``compliance``: "none" (rigid robot, as before), "all" or joint numbers whose compliances
    are identified; then ``payload_mass_kg``, ``payload_com_tip_mm`` (tip frame),
    ``gravity`` ("floor", "ceiling" or a base-frame vector) and the true
    ``stiffness_nm_per_rad`` (N/m for prismatic joints, inf rigid; None: the robot's stated
    values or the rule of ``simulation.compliance``, filled in by :func:`run_simulation`)."""

    noise: str = "N1"
    robot: str = irb6600.NAME
    base: str | None = None
    tip: str | None = None
    deviations: str | None = None
    scale: tuple[float, float] | None = None
    deviations_file: str | None = None
    candidates: int = 300
    select: int = 30
    random_sets: int = 100
    index: str = "O1"
    seed: int = 0
    sensor_mm: tuple[float, float, float] | None = None
    max_incline_deg: float = 30.0
    model: str = "thesis"
    solver: str = "gauss-newton"
    max_iterations: int = 10
    restarts: int = 0
    floor_mm: float | None = None  # work-cell checks of the candidates (extensions)
    self_collision: bool = False
    beam_radius_mm: float | None = None
    measure: str = "pose"
    markers_mm: tuple[tuple[float, float, float], ...] = ()
    # joint compliance (issue #12): the joints whose compliances are identified; the true
    # robot deflects under gravity with the payload (kg, centre of mass in the tip frame, mm)
    # and the true stiffnesses (Nm/rad, N/m for prismatic joints; None: see
    # ``simulation.compliance``), all only with ``compliance`` other than "none"
    compliance: str | tuple[int, ...] = NONE
    payload_mass_kg: float = 0.0
    payload_com_tip_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity: str | tuple[float, float, float] = Mount.FLOOR.value
    stiffness_nm_per_rad: tuple[float, ...] | None = None
    # the noise in SI instead of ``noise`` (both or neither; ``noise`` then left at its
    # default, and set to their mm,mrad text): sigma per axis, m and rad
    noise_position_m: float | None = None
    noise_rotation_rad: float | None = None
    # joint gains (since 0.2.26): the joints whose gains every fit identifies ("none", "all"
    # or joint numbers, as IdentifyOptions.joint_gains), and the true robot's gains (ppm, one
    # per chain joint; None: 0 for every joint), the latter only with ``joint_gains``
    joint_gains: str | tuple[int, ...] = NONE
    true_gains_ppm: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        self._check_fields()
        self._take_si_noise()
        parse_noise(self.noise)
        object.__setattr__(self, "compliance", compliance_joints(self.compliance))
        object.__setattr__(self, "joint_gains", compliance_joints(self.joint_gains,
                                                                  "joint_gains"))
        if self.true_gains_ppm is not None:
            if self.joint_gains == NONE:  # as a stiffness without `compliance`
                raise InputError("`true_gains_ppm` goes with `joint_gains`: without it the "
                                 "simulated robot's joints move as commanded (give the "
                                 "joints whose gains to identify, or all)")
            object.__setattr__(self, "true_gains_ppm", check_true_gains(self.true_gains_ppm))
        setup = self.compliance_setup  # validates payload and gravity
        setup.refuse_measurement_frame("gravity", "a gravity", "a simulation, whose data "
                                       "are in the robot's frame")
        if self.compliance == NONE and (setup != ComplianceSetup()
                                        or self.stiffness_nm_per_rad is not None):
            raise InputError("a payload (`payload_mass_kg`), `gravity` or "
                             "`stiffness_nm_per_rad` goes with `compliance`: without it the "
                             "simulated robot is rigid")
        if self.stiffness_nm_per_rad is not None:
            object.__setattr__(self, "stiffness_nm_per_rad",
                               check_stiffness(self.stiffness_nm_per_rad))
        sources = [s.value for s in DeviationSource]
        if self.deviations is not None and self.deviations not in sources:
            raise InvalidOption("deviations", self.deviations, sources)
        if self.scale is not None:
            if self.deviations not in (None, DeviationSource.RANDOM):
                source = f"'{self.deviations}'" if self.deviations_file is None else \
                    f"the deviations file {self.deviations_file} (the true robot it gives)"
                raise InputError(f"`scale` goes with random `deviations`, not with {source}")
            object.__setattr__(self, "scale", check_scale(point("scale", self.scale, 2,
                                                                unit="mm, mrad")))
        if (self.deviations == DeviationSource.FILE) != (self.deviations_file is not None):
            raise InputError("`deviations_file` names the parameters file of file "
                             "`deviations`, and only then")
        if self.model not in MODELS:
            raise InvalidOption("model", self.model, MODELS)
        if self.measure not in (k.value for k in MeasurementKind):
            raise InvalidOption("measure", self.measure, [k.value for k in MeasurementKind])
        if self.markers_mm and self.measure != MeasurementKind.POSITION.value:
            raise InputError("`marker` offsets go with position measurements (`measure`)")
        if self.select >= self.candidates:
            raise InputError(f"`select` {self.select} must leave validation poses among the "
                             f"`candidates` {self.candidates} (fewer than {self.candidates})")

    def _take_si_noise(self) -> None:
        """``noise_position_m`` and ``noise_rotation_rad`` (both or neither) as ``noise``'s
        mm,mrad text; with another ``noise`` given too, an InputError."""
        position, rotation = self.noise_position_m, self.noise_rotation_rad
        if position is None and rotation is None:
            return
        if position is None or rotation is None:
            missing = "noise_position_m" if position is None else "noise_rotation_rad"
            raise InvalidOption(missing, None, "a sigma with the other SI noise field "
                                "(noise_position_m, m, and noise_rotation_rad, rad)")
        # the ranges of the mm,mrad text, in SI (review r224 F10: 1e308 and 1e-12 had been
        # refused as `noise` and a text '1e-09,1e-09' the caller never typed)
        position = number("noise_position_m", position, mm_to_m(MIN_NOISE_MM),
                          mm_to_m(MAX_NOISE_MM), unit="m")
        rotation = number("noise_rotation_rad", rotation, MIN_NOISE_MRAD / MRAD_PER_RAD,
                          MAX_NOISE_MRAD / MRAD_PER_RAD, unit="rad")
        mm_per_mrad = m_to_mm(position) / (MRAD_PER_RAD * rotation)
        if max(mm_per_mrad, 1.0 / mm_per_mrad) > MAX_NOISE_RATIO:
            raise InputError(f"noise_position_m {position:g} m and noise_rotation_rad "
                             f"{rotation:g} rad are more than {MAX_NOISE_RATIO:g} times apart "
                             "in mm and mrad, which leaves the lighter-weighted rows' "
                             "parameters to round-off; bring them closer")
        text = f"{m_to_mm(position):.12g},{MRAD_PER_RAD * rotation:.12g}"
        if self.noise not in ("N1", text):
            raise InputError(f"`noise` {self.noise} and the SI noise fields (noise_position_m "
                             "and noise_rotation_rad) both give the noise; give one of them")
        object.__setattr__(self, "noise_position_m", position)
        object.__setattr__(self, "noise_rotation_rad", rotation)
        object.__setattr__(self, "noise", text)

    @property
    def implausible_noise_warning(self) -> str | None:
        """A warning for a ``noise`` text below a micrometre or a microradian, which no
        measuring system has (SI values typed into the mm,mrad text), or SI fields above
        MAX_PLAUSIBLE_NOISE_M or MAX_PLAUSIBLE_NOISE_RAD (mm and mrad typed into them);
        None otherwise."""
        if self.noise_position_m is not None and self.noise_rotation_rad is not None:
            if self.noise_position_m > MAX_PLAUSIBLE_NOISE_M or \
                    self.noise_rotation_rad > MAX_PLAUSIBLE_NOISE_RAD:
                # mm and mrad typed into the SI fields (review r223b: 0.02 simulated 20 mm)
                return (f"noise_position_m {self.noise_position_m:g} and noise_rotation_rad "
                        f"{self.noise_rotation_rad:g} simulate a measuring system of "
                        f"{m_to_mm(self.noise_position_m):.3g} mm and "
                        f"{MRAD_PER_RAD * self.noise_rotation_rad:.3g} mrad: the SI fields "
                        "are in m and rad (`noise` takes the mm,mrad text)")
            return None
        _, position, rotation = parse_noise(self.noise)
        if m_to_mm(position) >= MIN_PLAUSIBLE_NOISE_MM and \
                MRAD_PER_RAD * rotation >= MIN_PLAUSIBLE_NOISE_MRAD:
            return None
        return (f"`noise` {self.noise} simulates a measuring system of {1e6 * position:.3g} um "
                f"and {1e6 * rotation:.3g} urad: the noise is in mm and mrad (POS_MM,ROT_MRAD; "
                "in Python, noise_position_m and noise_rotation_rad take SI values)")

    def _check_fields(self) -> None:
        """Each field of a type and range it can have (the relations between fields are
        checked after)."""
        set_field = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_field("robot", robot_spec(self.robot, "robot"))
        texts: dict[str, object] = {"noise": self.noise}
        optional_texts: dict[str, object] = {"base": self.base, "tip": self.tip,
                                             "deviations_file": self.deviations_file}
        for name, text in texts.items():
            if not isinstance(text, str):
                raise InvalidOption(name, text, "text")
        for name, text in optional_texts.items():
            if text is not None and not isinstance(text, str):
                raise InvalidOption(name, text, "None or text")
        set_field("candidates", integer("candidates", self.candidates, 2))
        set_field("select", integer("select", self.select, 1))
        set_field("random_sets", integer("random_sets", self.random_sets, 0))
        set_field("index", choice(Index, "index", self.index).value)
        set_field("seed", integer("seed", self.seed, 0))
        if self.sensor_mm is not None:
            set_field("sensor_mm", point("sensor_mm", self.sensor_mm, unit="mm"))
        set_field("max_incline_deg", number("max_incline_deg", self.max_incline_deg, 0.0, 180.0,
                                            unit="deg"))
        set_field("solver", choice(Solver, "solver", self.solver).value)
        set_field("max_iterations", integer("max_iterations", self.max_iterations, 1,
                                            MAX_ITERATIONS))
        set_field("restarts", integer("restarts", self.restarts, 0))
        set_field("floor_mm", optional_number("floor_mm", self.floor_mm, unit="mm"))
        set_field("self_collision", flag("self_collision", self.self_collision))
        set_field("beam_radius_mm", optional_number("beam_radius_mm", self.beam_radius_mm, 0.0,
                                                    low_open=True, unit="mm"))
        markers = points("markers_mm", self.markers_mm, unit="mm")
        far = far_marker(markers, MM_PER_M * MAX_MARKER_OFFSET_M)
        if far is not None:
            raise InvalidOption("markers_mm", self.markers_mm, f"points within "
                                f"{MM_PER_M * MAX_MARKER_OFFSET_M:g} mm of the tip (marker "
                                f"{far[0]} is {far[1]:.4g} mm away: a typo?)")
        set_field("markers_mm", markers)

    @property
    def kind(self) -> MeasurementKind:
        """``measure`` as a MeasurementKind."""
        return MeasurementKind(self.measure)

    @property
    def compliance_setup(self) -> ComplianceSetup:
        """The payload and gravity direction of the compliance model."""
        return setup_of_mm(self.payload_mass_kg, self.payload_com_tip_mm, self.gravity)

    def true_gains(self, n_joints: int) -> np.ndarray:
        """The true robot's joint gains (dimensionless; zeros unless ``true_gains_ppm``); an
        InvalidOption unless ``true_gains_ppm`` has one value per chain joint."""
        if self.true_gains_ppm is None:
            return np.zeros(n_joints)
        if len(self.true_gains_ppm) != n_joints:
            raise InvalidOption("true_gains_ppm", self.true_gains_ppm, f"{n_joints} values "
                                "(ppm), one per chain joint")
        return np.array(self.true_gains_ppm) / PPM_PER_UNIT

    @property
    def compliance_options(self) -> ComplianceOptions:
        """The identification's compliance options (the default ones without compliance);
        the payload of the simulated truth is known exactly (``payload_mass_known``)."""
        if self.compliance == NONE:
            return ComplianceOptions()
        return ComplianceOptions(self.compliance, self.compliance_setup,
                                 payload_mass_known=True)


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """What a simulation computed: the resolved settings, the true and reference parameters (m, rad;
    chain, then marker offsets), the candidates' joints with their true (``exact``) and measured
    poses, the selected and random sets' outcomes, the initial RMS (mm, mrad), the selection's
    history and indices, the design bounds and the timings (s)."""

    settings: SimulationSettings  # resolved: no robot default left as None
    robot_name: str
    space: ParameterSpace
    true_values: np.ndarray  # the actual robot (and the marker offsets)
    reference_values: np.ndarray  # the model's best fit to the noise-free poses
    joints: np.ndarray
    exact: MeasurementSet
    measured: MeasurementSet
    selected: SetOutcome
    random: list[SetOutcome]
    rms_initial: dict[str, float]
    free_names: tuple[str, ...]
    selection_history: list[SelectionStep]
    selection_indices: dict[str, float]
    design_bound: dict[str, dict[str, float]]
    seconds: dict[str, float] = field(default_factory=dict)
    processes: int = 1  # how many processes ran the sets and bounds
    # with compliance: the true stiffnesses, what they do over the candidates, and the
    # selected set identified without compliance (None without compliance)
    true_compliance: TrueCompliance | None = None
    compliance_effect: ComplianceEffect | None = None
    geometric_only: GeometricOnlyFit | None = None
    # with joint gains (since 0.2.26): the selected set identified without them
    without_gains: GeometricOnlyFit | None = None


@dataclass(frozen=True, eq=False)
class GeometricOnlyFit:
    """The selected set identified with the same geometric model but no compliance, on the
    data of the deflecting robot: its result and validation RMS (mm, mrad) on the true poses
    of the other candidates, i.e. the error that compliance leaves when it is not modelled
    (with joint gains, the same for the model without the gains: ``without_gains``)."""

    result: IdentificationResult
    rms_after: dict[str, float]


def resolve_settings(settings: SimulationSettings, robot: Robot) -> SimulationSettings:
    """``settings`` with the robot's defaults filled in; Table 5.1 only for the IRB 6600."""
    deviations = settings.deviations or (DeviationSource.THESIS.value
                                         if robot.name == irb6600.NAME
                                         else DeviationSource.RANDOM.value)
    if deviations == DeviationSource.THESIS and robot.name != irb6600.NAME:
        raise InputError(f"thesis `deviations` (Table 5.1) are the IRB 6600's, not "
                         f"{robot.name}'s: use random `deviations` (with `scale`) or a "
                         "parameters file")
    scale = settings.scale
    if deviations == DeviationSource.RANDOM and scale is None:
        scale = TABLE_5_1_RMS_MM_MRAD
    if settings.sensor_mm is not None:
        check_sensor_location(robot, mm_to_m(np.array(settings.sensor_mm)), "sensor_mm",
                              settings.sensor_mm)
    x, y, z = settings.sensor_mm or default_sensor_mm(robot)
    return replace(settings, deviations=deviations, scale=scale,
                   sensor_mm=(float(x), float(y), float(z)))


def true_robot(space: ParameterSpace, start: np.ndarray, settings: SimulationSettings,
               given: np.ndarray | None) -> np.ndarray:
    """The actual robot's parameters (and the nominal marker offsets ``start`` has)."""
    if (settings.deviations in (DeviationSource.FILE, DeviationSource.VALUES)) != \
            (given is not None):
        raise InputError("the true robot's parameters (`true_values`) go with 'file' "
                         "`deviations` (read from `deviations_file`) or 'values', and only "
                         "then")
    values = start.copy()
    if given is not None:
        values[: space.n_chain] = plausible_true_values(space, vector(
            "true_values", given, space.n_chain, "finite chain parameter values (m, rad)"))
    elif settings.deviations == DeviationSource.THESIS:
        values += thesis_deviations(space)
    else:
        values += random_deviations(space, settings.scale or TABLE_5_1_RMS_MM_MRAD,
                                    seeded_stream(settings.seed, STREAM_DEVIATIONS))
    return values


def plausible_true_values(space: ParameterSpace, values: np.ndarray) -> np.ndarray:
    """``values`` (the true robot's chain parameters, m and rad), each one a robot can have
    (``Parameter.plausible``) and each link's within PLAUSIBLE_LINK_DEVIATION_M or _RAD of its
    nominal value, as a parameters file's deviations must be; an InputError naming the first
    that is not, and millimetres and milliradians where a thousandth of every value would
    pass (the values in mm and mrad had ended in NoConvergence advising `scale`)."""
    def plausible(parameter: Parameter, value: float) -> bool:
        return parameter.plausible(value) and parameter.plausible_deviation(value)

    for parameter, value in zip(space.table, values):
        if plausible(parameter, value):
            continue
        unit = parameter.unit.unit
        hint = ("; a thousandth of each would be a robot's: millimetres and milliradians "
                "given?" if all(plausible(p, v / 1e3) for p, v in zip(space.table, values))
                else "")
        raise InputError(f"`true_values`: {parameter.name} = {value:.6g} {unit} (nominal "
                         f"{parameter.nominal:.6g} {unit}) is no robot's: the true robot's "
                         "chain parameters are in m and rad, a link's within "
                         f"{LINK_DEVIATION_TEXT} of its nominal one, as a parameters file's "
                         f"deviations{hint}")
    return values


def cramer_rao_covariance(space: ParameterSpace, measured_like: MeasurementSet,
                          true_values: np.ndarray, free: tuple[int, ...]) -> np.ndarray:
    """(J^T W J)^-1 at the true parameters, W from the drawn noise's sigmas (the direct
    formula; the simulation takes row subsets of one Jacobian of all candidates)."""
    _, jacobian = CalibrationProblem(space, measured_like).weighted(true_values, jacobian=True)
    j = jacobian[:, list(free)]
    return np.linalg.inv(j.T @ j)


def predicted_rms(space: ParameterSpace, validation: MeasurementSet, values: np.ndarray,
                  free: tuple[int, ...], covariance: np.ndarray) -> dict[str, float]:
    """RMS per pose component (mm, mrad) that parameter errors of ``covariance`` cause on the
    noise-free validation poses: sqrt(mean_i diag(J_i C J_i^T)) (full poses; the direct
    formula of ``monte_carlo.predicted_rms``)."""
    _, jacobian = CalibrationProblem(space, validation).residuals(values, jacobian=True)
    j = jacobian[:, list(free)]
    variance = np.einsum("ip,pq,iq->i", j, covariance, j).reshape(len(validation), -1)
    rms = np.sqrt(variance.mean(axis=0))
    keys = ["px_mm", "py_mm", "pz_mm", "ox_mrad", "oy_mrad", "oz_mrad"]
    return {key: float(value * 1e3) for key, value in zip(keys, rms)}


def _bound_tasks(design: DesignBlocks, kind: MeasurementKind, rows: list[int],
                 rows_per_pose: int, sigma_position: float,
                 sigma_rotation: float) -> dict[str, DesignBoundTask | DOptimalBoundTask]:
    """Design bounds of the selected set: position (and orientation for full poses) on I,
    and O1 against its D-optimal upper bound."""
    selected = tuple(rows)
    tasks: dict[str, DesignBoundTask | DOptimalBoundTask]
    if kind is MeasurementKind.POSE:
        tasks = {"position_mm": DesignBoundTask(design, selected, (0, 1, 2), sigma_position,
                                                MM_PER_M),
                 "orientation_mrad": DesignBoundTask(design, selected, (3, 4, 5),
                                                     sigma_rotation, MRAD_PER_RAD)}
    else:
        tasks = {"position_mm": DesignBoundTask(design, selected, tuple(range(rows_per_pose)),
                                                sigma_position, MM_PER_M)}
    tasks["O1"] = DOptimalBoundTask(design, selected)
    return tasks


def run_simulation(settings: SimulationSettings,
                   progress: Callable[[int], None] | None = None, *, jobs: int = 1,
                   true_values: np.ndarray | None = None,
                   robot: Robot | None = None) -> SimulationResult:
    """Chapter 5 for one noise setting. ``progress(1)`` is called after each identified set;
    ``jobs`` processes share the sets (0: one per core; the result does not depend on it);
    ``true_values``: the true robot's chain parameters (m, rad) for file ``deviations``;
    ``robot``: the loaded ``settings.robot`` (loaded here when not given)."""
    jobs = resolve_jobs(jobs)
    if jobs > 1 and settings.random_sets > 0:
        # the server imports what the workers need while this process prepares the sets
        start_worker_server([SetTask.__module__])
    with threadpool_limits(limits=1):
        return _run(settings, progress, jobs, true_values, robot)


def _run(settings: SimulationSettings, progress: Callable[[int], None] | None, jobs: int,
         given_true_values: np.ndarray | None, robot: Robot | None) -> SimulationResult:
    started = time.perf_counter()
    if robot is None:
        robot = load_robot(settings.robot, settings.base, settings.tip)
    elif not is_loaded_from(robot, settings.robot, settings.base, settings.tip):
        ends = "".join(f", {name} '{link}'" for name, link in
                       (("base", settings.base), ("tip", settings.tip)) if link is not None)
        raise InputError(f"`robot` {robot.name} is not the settings' robot "
                         f"'{settings.robot}'{ends}: name it in SimulationSettings(robot=..., "
                         "base=..., tip=...), or leave `robot` out")
    settings = resolve_settings(settings, robot)
    _, sigma_position, sigma_rotation = parse_noise(settings.noise)
    chain, kind = robot.chain, settings.kind
    marker_ids = tuple(range(1, max(len(settings.markers_mm), 1) + 1)) \
        if kind is MeasurementKind.POSITION else ()
    gains = settings.joint_gains != NONE
    geometric_space = ParameterSpace.build(chain, marker_ids, joint_gains=gains)
    geometric_start = geometric_space.table.nominal().copy()
    if settings.markers_mm:
        geometric_start[geometric_space.marker_start:] = mm_to_m(np.ravel(settings.markers_mm))
    geometric_truth = true_robot(geometric_space, geometric_start, settings, given_true_values)
    if gains:  # the true robot's joints move (1 + k) q (the gains start at 0)
        geometric_truth[geometric_space.gain_indices] = settings.true_gains(chain.n_joints)
        if settings.true_gains_ppm is None:
            settings = replace(settings, true_gains_ppm=(0.0,) * chain.n_joints)
    compliance = settings.compliance_options
    gravity = gravity_model(robot, compliance)
    truth = None
    if gravity is None:
        space, start, true_values = geometric_space, geometric_start, geometric_truth
    else:
        truth = true_compliance(robot, gravity, settings.stiffness_nm_per_rad)
        settings = replace(settings, stiffness_nm_per_rad=truth.stiffness)
        space = ParameterSpace.build(chain, marker_ids, gravity, joint_gains=gains)
        start = with_compliances(space, geometric_start, np.zeros(chain.n_joints))
        true_values = with_compliances(space, geometric_truth, truth.compliance)
    sensor = SensorConstraint(mm_to_m(np.array(settings.sensor_mm or default_sensor_mm(robot))),
                              np.deg2rad(settings.max_incline_deg))
    lower, upper = joint_bounds(chain)
    constraint = WorkcellConstraint.from_mm(settings.floor_mm, settings.self_collision,
                                            settings.beam_radius_mm)
    accept = workcell_predicate(robot, constraint, sensor.location_m)
    candidate_seed = int(seeded_stream(settings.seed, STREAM_CANDIDATES).integers(2**31))
    try:
        joints = sample_candidates(ParametricModel(chain), settings.candidates, sensor, lower,
                                   upper, candidate_seed, accept=accept,
                                   checks=constraint.checks)
    except NumericalError as error:  # in the settings' own names (deg, mm)
        raise NumericalError(str(error).replace("`max_incline_rad`", "`max_incline_deg`")
                             .replace("`beam_radius_m`", "`beam_radius_mm`")) from None
    # the true robot's links weigh where its geometry puts them (the data are in its frame)
    true_space = space if gravity is None else replace(
        space, gravity=gravity.placed_at(space.chain_values(true_values), False))
    exact = simulate_measurements(true_space, true_values, joints, kind, sigma_position,
                                  sigma_rotation, None, source="true poses")
    measured = simulate_measurements(true_space, true_values, joints, kind, sigma_position,
                                     sigma_rotation, seeded_stream(settings.seed, STREAM_NOISE),
                                     source="simulated measurements")
    seconds = {"candidates_and_measurements": time.perf_counter() - started}
    options = IdentifyOptions(model=Model(settings.model), solver=SolverSettings(
        solver=Solver(settings.solver), max_iterations=settings.max_iterations, ftol=1e-10,
        xtol=1e-10), variance_factor=VarianceFactor.A_PRIORI, compliance=compliance,
        joint_gains=settings.joint_gains)
    reference_fit = identify(chain, exact, replace(options, solver=SolverSettings(
        max_iterations=200, ftol=1e-15, xtol=1e-15)), initial=start, gravity=gravity)
    reference = reference_fit.estimate

    t0 = time.perf_counter()
    selection = select_poses(
        space, candidate_set(joints, kind, sigma_position, sigma_rotation, marker_ids or (1,)),
        SelectionSettings(count=settings.select, index=Index(settings.index),
                          model=settings.model, seed=settings.seed, restarts=settings.restarts,
                          compliance=settings.compliance, joint_gains=settings.joint_gains),
        start)
    seconds["selection"] = time.perf_counter() - t0

    t0 = time.perf_counter()
    context = MonteCarloContext(chain, space, measured, exact, options, start, reference,
                                reference_fit.space)
    bounds = _bound_tasks(selection.design, kind, selection.run.rows, measured.rows_per_pose,
                          sigma_position, sigma_rotation)
    sets = [SetTask(tuple(selection.run.rows))] + [
        SetTask(tuple(random_set_rows(settings.seed, k, settings.candidates, settings.select)))
        for k in range(settings.random_sets)]
    tasks: list[Task] = [*bounds.values(), *sets]  # the long bounds first

    def finished(k: int) -> None:
        if progress is not None and k >= len(bounds):
            progress(1)

    outcomes = run_tasks(context, tasks, jobs, finished)
    seconds["monte_carlo"] = time.perf_counter() - t0
    seconds["design_bound"] = sum(o.seconds for o in outcomes[: len(bounds)])
    seconds["identification"] = sum(o.seconds for o in outcomes[len(bounds):])
    design_bound = {key: outcome.value for key, outcome in zip(bounds, outcomes)}
    selected, *random_outcomes = (outcome.value for outcome in outcomes[len(bounds):])
    if not selected.result.converged:  # as identify and calibrate: exit 3, not a table of it
        raise NoConvergence(
            f"the selected set's identification did not converge in "
            f"{selected.result.iterations} iterations ({selected.result.message}); raise "
            "`max_iterations`"
            + (", or take `solver` lm (Gauss-Newton's undamped steps can cycle without "
               "converging)" if settings.solver == "gauss-newton" else "")
            + (", or simulate a true robot nearer the nominal one (`scale`)"
               if settings.deviations == DeviationSource.RANDOM else
               ", or check the true robot's deviations (a true robot far from the nominal "
               "one)"),
            iterations=selected.result.iterations, solver_message=selected.result.message)

    for k, outcome in enumerate(random_outcomes):
        if outcome.result.free != selected.result.free:
            differing = sorted({space.table[i].name for i in
                                set(outcome.result.free) ^ set(selected.result.free)})
            raise NumericalError(
                f"random set {k} and the selected set identified different parameters "
                f"({', '.join(differing)}): the sets' designs do not excite the same parameters; "
                "raise `select` (poses per set) or choose another `model`")
    validation = np.setdiff1d(np.arange(settings.candidates), selection.run.rows)
    rms_initial = rms_report(CalibrationProblem(space, exact.subset(validation)), start)
    names = tuple(space.table[i].name for i in selected.result.free)
    effect = geometric_only = without_gains = None
    if gravity is not None:
        effect = compliance_effect(true_space, true_values, exact)
        t0 = time.perf_counter()
        geometric_only = _refit(geometric_space, measured, exact, selection.run.rows,
                                replace(options, compliance=ComplianceOptions()),
                                geometric_start)
        seconds["geometric_only"] = time.perf_counter() - t0
    if gains:  # the selected set without the gains: the error they leave when not modelled
        t0 = time.perf_counter()
        without_gains = _refit(ParameterSpace.build(chain, marker_ids, gravity), measured, exact,
                               selection.run.rows, replace(options, joint_gains=NONE),
                               np.delete(start, space.gain_indices))
        seconds["without_gains"] = time.perf_counter() - t0
    seconds["total"] = time.perf_counter() - started
    return SimulationResult(
        settings=settings, robot_name=robot.name, space=space, true_values=true_values,
        reference_values=reference, joints=joints, exact=exact, measured=measured,
        selected=selected, random=random_outcomes, rms_initial=rms_initial, free_names=names,
        selection_history=selection.run.history, selection_indices=selection.indices,
        design_bound=design_bound, seconds=seconds,
        processes=len({outcome.process_id for outcome in outcomes}),
        true_compliance=truth, compliance_effect=effect, geometric_only=geometric_only,
        without_gains=without_gains)


def _refit(space: ParameterSpace, measured: MeasurementSet, exact: MeasurementSet,
           rows: list[int], options: IdentifyOptions, start: np.ndarray) -> GeometricOnlyFit:
    """The rows ``rows`` of ``measured`` identified in ``space`` with ``options`` (a model
    without the compliances or without the gains), validated on the true poses of the other
    candidates."""
    result = identify(space.chain, measured.subset(rows), options, initial=start,
                      gravity=space.gravity)
    validation = np.setdiff1d(np.arange(len(exact)), rows)
    return GeometricOnlyFit(result, rms_report(CalibrationProblem(space,
                                                                  exact.subset(validation)),
                                               result.estimate))
