"""Pose selection from candidate configurations: the design at the nominal model, the chosen
algorithm, the final O1-O4 and I of the selected set, and the check that the set identifies
the parameters (at the tolerance ``identify`` uses).

``PoseSelection.seconds`` (wall-clock seconds):
- ``jacobian``: the identification Jacobian of all candidates (``design_blocks``);
- ``initial``, ``detmax``, ``swaps``, ``exchange``, ``restarts``: the phases of the algorithm
  (``detmax.PHASES``; 0 for a phase the method does not run);
- ``robust``: the model-robust refinement (``robust.py``), only when it runs;
- ``indices``: O1-O4 and I of the selected set and the identifiability check;
- ``total``: everything ``select_poses`` did, the Jacobian included.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from calibkit.arguments import integer, optional_number
from calibkit.blas_threads import one_blas_thread
from calibkit.errors import InputError, RankDeficient, choice
from calibkit.identification.compliance import (
    NONE,
    ComplianceOptions,
    chosen_joint_indices,
    compliance_joints,
)
from calibkit.identification.identifiability import classify_columns
from calibkit.identification.identify import barely_moving_joints, barely_moving_phrase
from calibkit.identification.models import Model
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet, geometry_only
from calibkit.observability import observability_indices
from calibkit.selection.criteria import Criterion, Index, index_of_set
from calibkit.selection.design import DesignBlocks, design_blocks
from calibkit.selection.detmax import (
    DEFAULT_METHOD,
    PHASES,
    Init,
    Method,
    Progress,
    SelectionRun,
    SelectionStep,
    select,
)
from calibkit.selection.robust import (
    NEGLIGIBLE_POTENTIAL_SHARE,
    potential_variance,
    robust_design,
    robust_exchange,
    robust_value,
)

# the automatic `joint_error_prior_rad` with compliance: 0.1 mrad, the size of the joint-angle
# errors (gear transmission, encoder eccentricity) that remain after a calibration to 0.1 mm
ROBUST_PRIOR_RAD = 1e-4


@dataclass(frozen=True)
class SelectionSettings:
    """``removal_fraction`` None: automatic (``removal.py``): one by one from 10 m poses
    down, 10 % of the excess at once above. ``compliance``: ``"none"``, ``"all"`` or the
    joint numbers (1-based) whose compliances are identified with ``model`` (their columns
    join the design; the space passed to ``select_poses`` needs a gravity model).

    ``joint_error_prior_rad``: prior standard deviation (rad; m for a prismatic joint) of the
    potential joint-angle-dependent errors of the model-robust refinement (``robust.py``):
    after ``method`` the set is refined for the model-robust I criterion, whatever ``index``
    (the criterion scripts/evaluate_compliance.py validated; O1 on the marginal information
    validated 1.08 times random 50, against 0.95), unless the potential terms add less than
    NEGLIGIBLE_POTENTIAL_SHARE of the method's set's predicted variance (its I; since
    0.2.25: the refinement is then skipped); 0: no refinement
    (the variance-only criterion alone); None (default): :data:`ROBUST_PRIOR_RAD` when
    compliances are identified (a compliance column J_q tau(q) is a function of the joint
    angles, and a variance-only set aliases other joint-angle errors into it), else 0."""

    count: int
    index: Index = Index.O1
    method: Method = DEFAULT_METHOD
    init: Init = Init.DECREASED
    seed: int = 0
    removal_fraction: float | None = None
    model: str = "thesis"
    restarts: int = 0
    compliance: str | tuple[int, ...] = NONE
    joint_error_prior_rad: float | None = None
    # "none", "all" or the joint numbers whose gains are identified with ``model`` (their
    # columns join the design; since 0.2.26)
    joint_gains: str | tuple[int, ...] = NONE

    def __post_init__(self) -> None:
        set_field = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731
        set_field("count", integer("count", self.count, 1))
        set_field("index", choice(Index, "index", self.index))
        set_field("method", choice(Method, "method", self.method))
        set_field("init", choice(Init, "init", self.init))
        set_field("seed", integer("seed", self.seed, 0))
        set_field("removal_fraction", optional_number("removal_fraction",
                                                      self.removal_fraction, 0.0, 1.0))
        set_field("model", choice(Model, "model", self.model).value)
        set_field("restarts", integer("restarts", self.restarts, 0))
        set_field("compliance", compliance_joints(self.compliance))
        set_field("joint_error_prior_rad", optional_number(
            "joint_error_prior_rad", self.joint_error_prior_rad, 0.0, unit="rad"))
        set_field("joint_gains", compliance_joints(self.joint_gains, "joint_gains"))

    @property
    def robust_prior_rad(self) -> float:
        """The prior in effect: ``joint_error_prior_rad``, or its automatic value."""
        if self.joint_error_prior_rad is not None:
            return float(self.joint_error_prior_rad)
        return ROBUST_PRIOR_RAD if self.compliance != NONE else 0.0

    def record(self) -> dict:
        """The settings as select's JSON and calibrate's summary record them: every field
        (the seed, start and restarts that decide the rows among them), the model-robust
        prior in effect (``robust_prior_rad``) and whether the refinement runs
        (``robust_refinement``: the prior is above 0; the refinement is still skipped where
        the prior is negligible, ``PoseSelection.robust`` None)."""
        return {**{name: list(value) if isinstance(value, tuple) else value
                   for name, value in asdict(self).items()},
                "robust_prior_rad": self.robust_prior_rad,
                "robust_refinement": self.robust_prior_rad > 0}


def candidate_set(joints: np.ndarray, kind: MeasurementKind, sigma_position_m: float,
                  sigma_rotation_rad: float, marker_ids: tuple[int, ...] = (1,)) -> MeasurementSet:
    """A measurement set carrying only the geometry (joints) and the sigmas of the candidates."""
    return geometry_only(joints, kind, marker_ids, sigma_position_m, sigma_rotation_rad,
                         source="candidates")


@dataclass(frozen=True, eq=False)
class PoseSelection:
    """A selection: the run (rows, history), the design it worked on, the selected set's indices,
    the seconds per phase and the model-robust refinement (if run)."""
    run: SelectionRun
    design: DesignBlocks
    indices: dict[str, float]
    seconds: dict[str, float]  # see the module docstring
    # the model-robust refinement: prior, criterion before/after, swaps, the method's set
    # (rows_before) and its index (index_before); None: not run
    robust: dict | None = None

    @property
    def seconds_jacobian(self) -> float:
        """Seconds spent on the Jacobian of the candidates."""
        return self.seconds["jacobian"]


@one_blas_thread
def select_poses(space: ParameterSpace, candidates: MeasurementSet, settings: SelectionSettings,
                 values: np.ndarray | None = None, identify_base: bool = False,
                 progress: Progress = None) -> PoseSelection:
    """Select ``settings.count`` of ``candidates`` (Jacobian at ``values``, nominal default);
    ``progress(1)`` after each improvement of the set, if given.

    Raises :class:`RankDeficient` if the selected set does not identify every parameter that
    the model identifies (what ``identify`` would refuse), naming them."""
    started = time.perf_counter()
    compliance = ComplianceOptions(settings.compliance).joint_indices(space.chain.n_joints)
    gains = chosen_joint_indices(settings.joint_gains, space.chain.n_joints, "joint_gains")
    design = design_blocks(space, candidates, settings.model, values, identify_base,
                           compliance, gains)
    seconds = {"jacobian": time.perf_counter() - started}
    n, r, p = design.blocks.shape
    if settings.count > n:
        raise InputError(f"cannot select {settings.count} poses: that is more than the {n} "
                         "candidates")
    if settings.count * r <= p:  # identification needs an equation to spare
        needed = p // r + 1
        raise InputError(f"cannot select {settings.count} poses: {p} identifiable parameters "
                         f"need at least {needed} poses of {r} equations (one equation to "
                         "spare)")
    barely_moving = tuple(barely_moving_joints(space.chain, candidates.joints))
    check_candidates_identify(design, barely_moving)
    run = select(Criterion(design, settings.index), settings.count, settings.method,
                 settings.init, settings.seed, settings.removal_fraction,
                 restarts=settings.restarts, progress=progress)
    clock = time.perf_counter()
    robust = None
    prior = settings.robust_prior_rad
    refined = None
    if prior > 0:
        values = space.table.nominal() if values is None else values
        refined = robust_design(space, candidates, values, design, prior)
        if potential_variance(refined) < NEGLIGIBLE_POTENTIAL_SHARE * index_of_set(
                design, run.rows, "I"):
            refined = None  # a prior that cannot matter: the method's set is kept
    if refined is not None:
        before = robust_value(refined, run.rows)
        rows_before = list(run.rows)
        index_before = index_of_set(design, rows_before, settings.index)
        rows, after, swaps = robust_exchange(refined, run.rows)
        run.rows = rows
        run.history.append(SelectionStep("robust", index_of_set(design, rows, settings.index),
                                         time.perf_counter() - started))
        robust = {"joint_error_prior_rad": prior, "criterion_before": before,
                  "criterion_after": after, "swaps": swaps,
                  "potential_terms": len(refined.names) - design.n_parameters,
                  # the set `method` chose, before the refinement: the index's optimum
                  "rows_before": rows_before, "index_before": index_before}
        if progress is not None:
            progress(1)
        seconds["robust"] = time.perf_counter() - clock
        clock = time.perf_counter()
    check_identifies(design, run.rows)
    singular = np.linalg.svd(design.stacked(run.rows), compute_uv=False)
    indices = {**observability_indices(singular), "I": index_of_set(design, run.rows, "I")}
    seconds.update({phase: run.seconds[phase] for phase in PHASES})
    seconds["indices"] = time.perf_counter() - clock
    seconds["total"] = time.perf_counter() - started
    return PoseSelection(run, design, indices, seconds, robust)


def check_candidates_identify(design: DesignBlocks,
                              barely_moving: tuple[int, ...] = ()) -> None:
    """Raise :class:`RankDeficient` naming the parameters that all the candidates together
    do not identify, by the ordered QR ``identify`` uses (on their whole Jacobian's
    triangular factor): no selection of them can, and the exchange searched for minutes
    before it said so. ``barely_moving``: the joints (1-based) that barely move in them,
    named as the cause."""
    names = _unidentified(design, design.blocks.reshape(-1, design.n_parameters))
    if not names:
        return
    if barely_moving:
        phrase, named = barely_moving_phrase(barely_moving, "them")
        cause = f"no set of these poses can: {phrase}; add poses that move {named}"
    else:
        cause = ("no set of these poses can; add poses that spread the joint values more "
                 "widely")
    raise RankDeficient(f"the {len(design.blocks)} candidates together do not identify "
                        f"{', '.join(names)}; {cause}", parameters=names)


def _unidentified(design: DesignBlocks, jacobian: np.ndarray) -> list[str]:
    """The names of the design's parameters that ``jacobian`` (rows of its weighted,
    mm/mrad Jacobian) does not identify, by the ordered QR ``identify`` uses."""
    found = classify_columns(jacobian, list(range(design.n_parameters)))
    return [design.names[c] for c in (*found.not_identifiable, *found.no_effect)]


def check_identifies(design: DesignBlocks, rows: list[int]) -> None:
    """Raise :class:`RankDeficient` naming the parameters that the poses ``rows`` do not
    identify, by the ordered QR ``identify`` uses on the same (weighted, mm/mrad) Jacobian
    (the candidates together do: :func:`check_candidates_identify`)."""
    names = _unidentified(design, design.stacked(rows))
    if not names:
        return
    raise RankDeficient(f"the {len(rows)} selected poses do not identify "
                        f"{', '.join(names)}; select more poses, or try `restarts`",
                        parameters=names)
