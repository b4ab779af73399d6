"""Variance components of pose data: a factor per kind of row (positions, orientations)
for the kinds whose sigmas nobody stated (since 0.2.24, review r224 F2).

One a-posteriori factor pooled over both kinds scales position rows with the instrument's
sigma and orientation rows with the 0.25 mrad default alike: their weights stay wrong
against each other (an IRB 6600 at 0.02 mm / 0.1 mrad with sx, sy, sz stated had standard
errors 0.79 of the Monte Carlo spread). Helmert's (Foerstner's) estimate gives each kind k
its own factor s_k^2 = r_k^T W_k r_k / rho_k, rho_k = sum over its rows of (1 - h_ii) (h:
the hat matrix's diagonal), iterated with the re-weighted fit to convergence. A kind whose
sigmas were stated (``MeasurementSet.position_sigmas_a_priori``,
``rotation_sigmas_a_priori``) keeps factor 1 (a-priori). With one kind stated, the other
kind's factor is estimated however few its redundant equations (since 0.2.25, review r225
H1: the pooled factor had scaled the stated sigmas too, and 10 poses with correct stated
position sigmas had standard errors 0.79 of the Monte Carlo spread; the estimate gave
0.98-1.03 on 6-14 poses, down to 0.3 redundant orientation equations). With neither stated
and a kind under VCE_MIN_REDUNDANCY redundant equations (both factors' variance 2 / rho_k:
standard errors 5-7 % small), one factor is pooled over both kinds (:func:`pooled`), whose
ratio then rests on the sigmas' (the defaults'), and the fit says so; a robust loss (whose
rows are not Gaussian) and ``variance_factor`` a-posteriori or a-priori keep one factor for
all rows, as chosen.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from calibkit.measurements import MeasurementKind, MeasurementSet

# with neither kind stated, a kind with fewer redundant equations than this leaves one
# factor pooled over both: an estimate of both from 17 (10 IRB 6600 poses) left the
# standard errors 0.917 of the Monte Carlo spread, 12 poses (23) 0.954, where the pooled
# factor gave 0.976 at the defaults' ratio (review r224b M1); 0.67-1.57 at a ratio 2.3-4
# times off it (review r225 H1), which the fit's warning says (VarianceComponents.pooled)
VCE_MIN_REDUNDANCY = 25.0
# re-weighted fits at most, and the change of every factor (relative) that ends them
VCE_MAX_ITERATIONS = 10
# an estimated kind with fewer redundant equations than this at the first fit gets one
# re-weighting, not the iteration: each step gives its rows more weight, the fit meets them
# more closely and their redundancy and factor fall again (review r225d H1: at 8 poses with
# only the orientation sigmas stated, 2 redundant position equations, the position factor
# ran to 0.00017 against a true 0.09 and predicted std came out 2.4-2.6 times too small in
# 15-20 % of draws; one step: held-out (true / predicted)^2 0.75, 96 % coverage)
VCE_ITERATED_REDUNDANCY = 10.0
VCE_TOLERANCE = 1e-3
# an estimated sigma is kept within this many times the one the data give (stated or the
# default) either way: orientations of another convention (R^T) fit to radians, 4,000 times
# the default sigma, and a factor that weighed them out entirely would hide them from the
# checks that name the convention; a real sensor's noisy orientations (10 mrad beside a
# tracker's 0.02 mm: 100 times the default ratio) are estimated, not held (at 30 they had
# been held, weighed 11 times too much, and refused as another convention: review r224b H1)
VCE_SIGMA_LIMIT = 1000.0

KINDS = ("position", "orientation")


@dataclass(frozen=True)
class VarianceComponents:
    """The variance factor of each kind of row against the data's sigmas (``factors``:
    position, orientation), which of them the fit estimated (``estimated``), each kind's
    redundancy sum (1 - h_ii) (``redundancy``) and the re-weighted fits (``iterations``);
    ``limited``: the kinds whose estimate VCE_SIGMA_LIMIT held."""

    factors: tuple[float, float]
    estimated: tuple[str, ...]
    redundancy: tuple[float, float]
    iterations: int
    limited: tuple[str, ...] = ()
    # neither kind stated and too few redundant equations to estimate both: why (the kind
    # short of VCE_MIN_REDUNDANCY), and the sigmas' ratio the pooled factor keeps (mm per
    # mrad); "" and 0: the components were estimated (:func:`pooled`)
    pooled_because: str = ""
    pooled_ratio_mm_per_mrad: float = 0.0

    @property
    def pooled(self) -> bool:
        """Whether one factor was pooled over both kinds (none estimated apart)."""
        return bool(self.pooled_because)

    def pooled_warning(self, variance_factor: float) -> str | None:
        """The warning of a pooled factor (``variance_factor``, the fit's): the standard
        errors rest on the sigmas' ratio, which nobody stated; None when estimated."""
        if not self.pooled:
            return None
        return (f"{self.pooled_because}: one variance factor ({variance_factor:.3g}) scales "
                "the position and the orientation sigmas alike, so the standard errors rest "
                f"on their ratio ({self.pooled_ratio_mm_per_mrad:.3g} mm per mrad, the "
                "defaults' 0.05 mm and 0.25 mrad unless --sigma-pos, --sigma-rot were "
                "typed), which nobody stated as the instrument's, and are too large or "
                "too small by as much as the instrument's ratio differs (0.67-1.57 times "
                "the Monte Carlo spread at a ratio 2.3-4 times off); state the "
                "instrument's sigmas (sx, sy, sz and sgx, sgy, sgz; `sigma_position_m` and "
                "`sigma_rotation_rad`) or measure more poses")

    def summary(self) -> dict:
        """The ``variance_components`` block of summary.json."""
        if self.pooled:
            return {
                "pooled": True, "estimated": [],
                "position_redundancy": self.redundancy[0],
                "orientation_redundancy": self.redundancy[1],
                "not_estimated_because": self.pooled_because,
                "standard_errors_rest_on": (
                    "one a-posteriori factor (variance_factor) over both kinds of rows and "
                    "the ratio of the sigmas the data gave, which nobody stated: "
                    f"{self.pooled_ratio_mm_per_mrad:.6g} mm per mrad"),
                "pooled_ratio_mm_per_mrad": self.pooled_ratio_mm_per_mrad,
                "means": "no variance component estimated: the position and orientation "
                         "sigmas were both unstated and too few redundant equations "
                         "(under VCE_MIN_REDUNDANCY of a kind) to estimate each kind's"}
        return {
            "pooled": False,
            "position_factor": self.factors[0], "orientation_factor": self.factors[1],
            "position_sigma_scale": float(np.sqrt(self.factors[0])),
            "orientation_sigma_scale": float(np.sqrt(self.factors[1])),
            "estimated": list(self.estimated),
            "position_redundancy": self.redundancy[0],
            "orientation_redundancy": self.redundancy[1],
            "iterations": self.iterations, "limited": list(self.limited),
            "means": "variance factor of each kind of row against the data's sigmas "
                     "(stated: 1, a-priori; estimated: Helmert's r^T W r / sum (1 - h) over "
                     "its rows, the fit re-weighted to convergence); sigma_scale: its "
                     "square root, the sigma the fit took over the data's"}


def kinds_to_estimate(data: MeasurementSet, variance_factor: str, loss: str) -> tuple[str, ...]:
    """The kinds of rows whose factor the fit estimates: pose data under ``variance_factor``
    auto and least squares, the kinds whose sigmas were not stated; () otherwise."""
    if data.kind is not MeasurementKind.POSE or variance_factor != "auto" or \
            loss != "linear" or data.sigmas_from_file:
        return ()
    return tuple(kind for kind, stated in zip(KINDS, (data.position_sigmas_a_priori,
                                                      data.rotation_sigmas_a_priori))
                 if not stated)


def pooled(data: MeasurementSet, redundancy: tuple[float, float]) -> VarianceComponents:
    """The record of a fit that pools one factor over both kinds (neither stated, a kind's
    ``redundancy`` under VCE_MIN_REDUNDANCY): factors 1 (the pooled variance factor scales
    the covariance), the reason and the sigmas' ratio it keeps."""
    short = [f"{redundancy[k]:.3g} redundant {kind} equations" for k, kind in
             enumerate(KINDS) if redundancy[k] < VCE_MIN_REDUNDANCY]
    # m per rad is mm per mrad
    ratio = float(np.median(data.sigma_position) / np.median(data.pose_sigma_rotation()))
    return VarianceComponents(
        (1.0, 1.0), (), redundancy, 0,
        pooled_because=(f"{data.source}: neither the position nor the orientation sigmas "
                        f"stated and only {' and '.join(short)} (under "
                        f"{VCE_MIN_REDUNDANCY:g}), too few to estimate each kind's sigma"),
        pooled_ratio_mm_per_mrad=ratio)


def row_kinds(data: MeasurementSet) -> np.ndarray:
    """The kind (0 position, 1 orientation) of each residual row of pose data."""
    return np.tile(np.repeat([0, 1], 3), len(data))


def group_redundancy(data: MeasurementSet, leverage: np.ndarray) -> tuple[float, float]:
    """Each kind's redundancy, sum (1 - h_ii) over its rows."""
    kinds = row_kinds(data)
    return tuple(float(np.sum(1.0 - leverage[kinds == k])) for k in (0, 1))  # type: ignore


def scaled(data: MeasurementSet, factors: tuple[float, float]) -> MeasurementSet:
    """``data`` with each kind's sigmas times the square root of its factor."""
    return dataclasses.replace(
        data, sigma_position=np.asarray(data.sigma_position) * np.sqrt(factors[0]),
        sigma_rotation=data.pose_sigma_rotation() * np.sqrt(factors[1]))


def updated(factors: tuple[float, float], estimated: tuple[str, ...],
            weighted_residual: np.ndarray, leverage: np.ndarray, data: MeasurementSet
            ) -> tuple[tuple[float, float], float, tuple[str, ...]]:
    """(new factors, largest relative change of a factor, kinds held at VCE_SIGMA_LIMIT)
    from the residual of a fit weighted by ``factors`` (over the data's sigmas): each
    estimated kind's factor times its s_k^2 = r_k^T r_k / rho_k (with both estimated, only
    their ratio is bounded: it alone moves the fit)."""
    kinds = row_kinds(data)
    new = list(factors)
    change = 0.0
    for k, kind in enumerate(KINDS):
        if kind not in estimated:
            continue
        rows = kinds == k
        s2 = float(weighted_residual[rows] @ weighted_residual[rows]) / \
            float(np.sum(1.0 - leverage[rows]))
        new[k] = factors[k] * s2
    limited: list[str] = []
    bound = VCE_SIGMA_LIMIT ** 2
    if len(estimated) == 2:  # only the ratio moves the fit: bound it
        ratio = new[1] / new[0]
        if not 1.0 / bound <= ratio <= bound:
            limited.append("orientation")
            new[1] = new[0] * min(max(ratio, 1.0 / bound), bound)
    else:
        for k, kind in enumerate(KINDS):
            if kind in estimated and not 1.0 / bound <= new[k] <= bound:
                limited.append(kind)
                new[k] = min(max(new[k], 1.0 / bound), bound)
    change = max(abs(new[k] / factors[k] - 1.0) for k in (0, 1))
    return (new[0], new[1]), change, tuple(limited)
