"""Pose selection from candidate configurations: the design at the nominal model, the chosen
algorithm, and the final O1-O4 and I of the selected set."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from calibkit.errors import InputError
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind, MeasurementSet, geometry_only
from calibkit.observability import observability_indices
from calibkit.selection.criteria import INDICES, Criterion, index_of_set
from calibkit.selection.design import DesignBlocks, design_blocks
from calibkit.selection.detmax import INITS, METHODS, SelectionRun, select


@dataclass(frozen=True)
class SelectionSettings:
    count: int
    index: str = "O1"
    method: str = "modified-detmax"
    init: str = "decreased"
    seed: int = 0
    removal_fraction: float = 0.1
    model: str = "thesis"
    restarts: int = 0

    def __post_init__(self) -> None:
        if self.index not in INDICES:
            raise InputError(f"--index must be one of {', '.join(INDICES)}, got '{self.index}'")
        if self.method not in METHODS:
            raise InputError(f"--method must be one of {', '.join(METHODS)}")
        if self.init not in INITS:
            raise InputError(f"--init must be one of {', '.join(INITS)}")
        if not 0.0 <= self.removal_fraction < 1.0:
            raise InputError("--removal-fraction must be in [0, 1)")
        if self.restarts < 0:
            raise InputError("--restarts must be >= 0")


def candidate_set(joints: np.ndarray, kind: MeasurementKind, sigma_position_m: float,
                  sigma_rotation_rad: float, marker_ids: tuple[int, ...] = (1,)) -> MeasurementSet:
    """A measurement set carrying only the geometry (joints) and the sigmas of the candidates."""
    return geometry_only(joints, kind, marker_ids, sigma_position_m, sigma_rotation_rad,
                         source="candidates")


@dataclass(frozen=True, eq=False)
class PoseSelection:
    run: SelectionRun
    design: DesignBlocks
    indices: dict[str, float]
    seconds_jacobian: float


def select_poses(space: ParameterSpace, candidates: MeasurementSet, settings: SelectionSettings,
                 values: np.ndarray | None = None, identify_base: bool = False) -> PoseSelection:
    """Select ``settings.count`` of ``candidates`` (Jacobian at ``values``, nominal default)."""
    started = time.perf_counter()
    design = design_blocks(space, candidates, settings.model, values, identify_base)
    seconds_jacobian = time.perf_counter() - started
    n, r, p = design.blocks.shape
    if settings.count > n:
        raise InputError(f"cannot select {settings.count} poses: that is more than the {n} "
                         "candidates")
    if settings.count * r < p:
        needed = -(-p // r)
        raise InputError(f"cannot select {settings.count} poses: {p} identifiable parameters "
                         f"need at least {needed} poses of {r} equations")
    run = select(Criterion(design, settings.index), settings.count, settings.method,
                 settings.init, settings.seed, settings.removal_fraction,
                 restarts=settings.restarts)
    singular = np.linalg.svd(design.stacked(run.rows), compute_uv=False)
    indices = {**observability_indices(singular), "I": index_of_set(design, run.rows, "I")}
    return PoseSelection(run, design, indices, seconds_jacobian)
