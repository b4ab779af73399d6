"""The per-pose blocks of the identification Jacobian that pose selection works on: the
Jacobian of the model being identified, geometric columns and (when the space has a gravity
model and compliances are candidates) the joint-compliance columns, at the start model."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calibkit.identification.identifiability import (
    structural_identifiability,
    with_link_inertials_seen,
)
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.measurements import MeasurementSet


@dataclass(frozen=True, eq=False)
class DesignBlocks:
    """``blocks[i]`` is pose i's rows of the weighted Jacobian (rows_per_pose x p), columns
    the identifiable parameters ``names`` in solver units (mm, mrad; a compliance in units
    of 1 mrad deflection at the candidates' RMS torque); the information matrix of a set S is
    sum_{i in S} blocks[i]^T blocks[i]."""

    blocks: np.ndarray  # (N, r, p)
    names: tuple[str, ...]

    @property
    def n_candidates(self) -> int:
        """The number of candidate poses."""
        return self.blocks.shape[0]

    @property
    def n_parameters(self) -> int:
        """The number of identifiable parameters (columns)."""
        return self.blocks.shape[2]

    def information(self, rows) -> np.ndarray:
        """sum_{i in rows} B_i^T B_i (one GEMM)."""
        flat = self.blocks[np.asarray(rows, dtype=int)].reshape(-1, self.n_parameters)
        return flat.T @ flat

    def stacked(self, rows) -> np.ndarray:
        """The blocks of ``rows`` stacked into one weighted, scaled Jacobian."""
        return self.blocks[np.asarray(rows, dtype=int)].reshape(-1, self.n_parameters)


def design_blocks(space: ParameterSpace, candidates: MeasurementSet, model: str,
                  values: np.ndarray | None = None, identify_base: bool = False,
                  compliance: Sequence[int] = (), gains: Sequence[int] = ()
                  ) -> DesignBlocks:
    """Blocks of every candidate at ``values`` (nominal by default): one Jacobian pass.
    ``compliance``: 0-based joints whose compliance is identified too (``space`` must have
    a gravity model); ``gains``: 0-based joints whose gain is (``space`` must have joint
    gains)."""
    values = space.table.nominal() if values is None else values
    problem = CalibrationProblem(space, candidates)
    model_candidates = candidate_parameters(space, model, candidates.kind, identify_base,
                                            compliance, gains)
    # the links' gravity parameters act through the compliances, at 0 in a design's start
    values = with_link_inertials_seen(problem, values, model_candidates)
    structural = structural_identifiability(
        space, candidates.kind, space.structure_values(values), model_candidates)
    free = list(structural.identifiable)
    jacobian = problem.design_jacobian(values, np.asarray(free, dtype=int))
    scaled = jacobian * unit_scale(problem, free)
    blocks = scaled.reshape(len(candidates), candidates.rows_per_pose, len(free))
    return DesignBlocks(np.ascontiguousarray(blocks), tuple(space.table[i].name for i in free))
