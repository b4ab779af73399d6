"""The simulated "true" robot: nominal parameters plus deviations, either Table 5.1's (the
IRB 6600 of the thesis) or random normal ones of a given RMS on the robot's geometric error
parameters (those the ``thesis`` model identifies from full poses, Table 4.1 for the
IRB 6600: exactly the 26 parameters of Table 5.1)."""

from __future__ import annotations

from enum import StrEnum

import numpy as np

from calibkit.errors import InvalidOption
from calibkit.identification.identifiability import structural_identifiability
from calibkit.identification.models import candidate_parameters
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.robots import irb6600
from calibkit.units import MRAD_PER_RAD, m_to_mm, mm_to_m


class DeviationSource(StrEnum):
    """Where the true robot's deviations from the nominal come from."""

    THESIS = "thesis"  # Table 5.1 (IRB 6600 only)
    RANDOM = "random"  # normal, zero mean, RMS ``scale`` (seeded)
    FILE = "file"  # a parameters file gives the true robot
    VALUES = "values"  # the caller's chain parameter values (``simulate(true_values=...)``)


def _rms(values: list[float]) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _table_5_1_rms() -> tuple[float, float]:
    """RMS of Table 5.1's length deviations (mm) and of its angle deviations (mrad)."""
    space = ParameterSpace.build(irb6600.nominal().to_chain())
    lengths: list[float] = []
    angles: list[float] = []
    for name, value in irb6600.TABLE_5_1_DEVIATIONS.items():
        (lengths if space.table[space.table.index(name)].is_length else angles).append(value)
    return m_to_mm(_rms(lengths)), _rms(angles) * MRAD_PER_RAD


# (mm, mrad): about 1.49 mm and 2.38 mrad; the default ``scale`` of random deviations.
TABLE_5_1_RMS_MM_MRAD = _table_5_1_rms()


def error_parameters(space: ParameterSpace) -> list[int]:
    """Indices of the geometric error parameters that random deviations perturb: those the
    ``thesis`` model identifies from full poses (structural check at the nominal model), in
    table order (marker offsets are not the robot's)."""
    candidates = candidate_parameters(space, "thesis", MeasurementKind.POSE)
    structural = structural_identifiability(space, MeasurementKind.POSE, space.table.nominal(),
                                            candidates)
    return sorted(i for i in structural.identifiable if i < space.n_chain)


def thesis_deviations(space: ParameterSpace) -> np.ndarray:
    """Table 5.1 on the IRB 6600's parameters (m, rad), zero elsewhere (markers too)."""
    values = np.zeros(len(space.table))
    for name, deviation in irb6600.TABLE_5_1_DEVIATIONS.items():
        values[space.table.index(name)] = deviation
    return values


def random_deviations(space: ParameterSpace, scale_mm_mrad: tuple[float, float],
                      rng: np.random.Generator) -> np.ndarray:
    """Normal, zero-mean deviations (m, rad) on :func:`error_parameters`, with standard
    deviation ``scale_mm_mrad[0]`` mm on lengths and ``scale_mm_mrad[1]`` mrad on angles;
    drawn in table order from ``rng``."""
    length_mm, angle_mrad = scale_mm_mrad
    if not (np.isfinite(length_mm) and np.isfinite(angle_mrad) and length_mm >= 0
            and angle_mrad >= 0):
        raise InvalidOption("scale", f"{length_mm:g},{angle_mrad:g}",
                            "two finite numbers >= 0 (MM,MRAD)")
    values = np.zeros(len(space.table))
    for k in error_parameters(space):
        sigma = mm_to_m(length_mm) if space.table[k].is_length else angle_mrad / MRAD_PER_RAD
        values[k] = rng.normal(0.0, sigma)
    return values
