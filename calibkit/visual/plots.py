"""Figures for the reports (matplotlib, Agg), returned as base64 PNG text for inlining."""

from __future__ import annotations

import base64
import io

import matplotlib
import matplotlib.collections
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

# Colour of each step of a selection history (selection.detmax and selection.select name
# the steps); anything else is drawn black.
STEP_COLOURS = {"initial": "tab:blue", "detmax": "tab:red", "modified": "tab:green",
                "exchange": "tab:orange", "restart": "tab:purple", "robust": "tab:brown"}


# Margins of each kind of figure (fractions of the figure), fixed rather than computed by
# tight_layout: that costs a second drawing of the figure, 40 % of the time of a report's
# figures. They leave room for the rotated parameter names of the bar charts.
ONE_AXIS = dict(left=0.13, right=0.97, bottom=0.16, top=0.90)
SIDE_BY_SIDE = dict(left=0.07, right=0.98, bottom=0.16, top=0.85, wspace=0.22)
STACKED_NAMES = dict(left=0.13, right=0.98, bottom=0.12, top=0.93, hspace=0.55)


def _png(figure, margins: dict[str, float], fit: bool = False) -> str:
    """The figure as base64 PNG with fixed ``margins``; ``fit``: cropped to what is drawn
    (tick labels of unknown width: one more drawing, for that figure only)."""
    buffer = io.BytesIO()
    figure.subplots_adjust(**margins)
    figure.savefig(buffer, format="png", dpi=90, metadata={"Software": None},
                   **(dict(bbox_inches="tight", pad_inches=0.1) if fit else {}))
    plt.close(figure)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


# superscript digits and minus (U+2070-U+207B, in DejaVu Sans, matplotlib's default font)
_SUPERSCRIPT = str.maketrans("-0123456789", "\u207b\u2070\u00b9\u00b2\u00b3\u2074\u2075"
                                            "\u2076\u2077\u2078\u2079")


def decade_label(value: float, _position: int | None = None) -> str:
    """A log axis's tick label as plain text: 10 with a superscript exponent at a power of
    ten (10⁻³, as matplotlib's own labels read), ``%g`` elsewhere. matplotlib writes its
    labels as mathtext, whose parser took a quarter of a report's figure time."""
    if not (np.isfinite(value) and value > 0):
        return ""
    exponent = float(np.log10(value))
    if abs(exponent - round(exponent)) > 1e-9:
        return f"{value:g}"
    return "10" + str(int(round(exponent))).translate(_SUPERSCRIPT)


def _log_axis_plainly(axis) -> None:
    """The y axis of a log plot with :func:`decade_label` labels and no minor ticks: they
    are half of the figure's drawing time (a tick is two lines and two labels), and the grid
    and the decade labels carry the scale."""
    axis.yaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(decade_label))
    axis.yaxis.set_minor_locator(matplotlib.ticker.NullLocator())


def ssq_per_iteration(ssq: list[float]) -> str:
    """Weighted sum of squares per iteration, log scale."""
    figure, axis = plt.subplots(figsize=(6, 3.2))
    axis.semilogy(range(len(ssq)), np.maximum(ssq, 1e-300), "o-")
    _log_axis_plainly(axis)
    axis.set_xlabel("iteration")
    axis.set_ylabel("weighted sum of squares")
    axis.set_title("Sum of squares per iteration")
    axis.grid(True, alpha=0.3)
    return _png(figure, ONE_AXIS)


def observability_history(history: list[dict], index: str = "O1") -> str:
    """Thesis Figure A.10: the index after each improvement, coloured by the step."""
    figure, axis = plt.subplots(figsize=(6, 3.2))
    for k, entry in enumerate(history):
        axis.plot(k, entry["index"], "o", color=STEP_COLOURS.get(entry["step"], "black"))
    axis.plot(range(len(history)), [h["index"] for h in history], "-", color="grey", lw=0.8)
    for step, colour in STEP_COLOURS.items():
        if any(h["step"] == step for h in history):
            axis.plot([], [], "o", color=colour, label=step)
    axis.legend(loc="lower right")
    axis.set_xlabel("improvement")
    axis.set_ylabel(index)
    axis.set_title("Observability index during pose selection")
    axis.grid(True, alpha=0.3)
    # an index such as 37.4653 has wide tick labels, which pushed the label off the fixed
    # margin (review r222 F7): the figure is fitted to what it draws
    return _png(figure, ONE_AXIS, fit=True)


def deviations_with_bars(names: list[str], deviations: np.ndarray, std: np.ndarray,
                         units: list[str]) -> str:
    """Identified deviations with 2-sigma bars (um for lengths, mrad for angles)."""
    figure, axes = plt.subplots(2, 1, figsize=(7, 5))
    for axis, unit in zip(axes, ("um", "mrad")):
        picked = [i for i, u in enumerate(units) if u == unit]
        if not picked:
            axis.set_visible(False)
            continue
        x = np.arange(len(picked))
        axis.errorbar(x, deviations[picked], yerr=2 * np.nan_to_num(std[picked]), fmt="o",
                      capsize=3)
        axis.axhline(0, color="grey", lw=0.8)
        axis.set_xticks(x, [names[i] for i in picked], rotation=60, fontsize=8)
        axis.set_ylabel(f"deviation ({unit})")
    axes[0].set_title("Identified deviations from nominal, 2-sigma bars")
    return _png(figure, STACKED_NAMES)


def errors_before_after(before_mm: np.ndarray, after_mm: np.ndarray) -> str:
    """Histogram and per-pose position errors (norms, mm) before and after calibration."""
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.2))
    bins = np.linspace(0, max(before_mm.max(), after_mm.max()) * 1.05, 30)
    for values, label in ((before_mm, "before"), (after_mm, "after")):
        # one filled outline per histogram: what hist draws, without a patch per bin
        left.stairs(np.histogram(values, bins)[0], bins, fill=True, alpha=0.6, label=label)
    left.set_xlabel("position error (mm)")
    left.set_ylabel("poses")
    left.legend()
    right.plot(before_mm, ".", label="before")
    right.plot(after_mm, ".", label="after")
    right.set_xlabel("pose")
    right.set_ylabel("position error (mm)")
    if np.any(np.concatenate([before_mm, after_mm]) > 0):  # exact data: zeros, linear
        right.set_yscale("log")
        _log_axis_plainly(right)
    right.legend()
    figure.suptitle("Position errors")
    return _png(figure, SIDE_BY_SIDE)


def error_against_predicted_std(std_mm: np.ndarray, error_mm: np.ndarray,
                                threshold_mm: float, named: np.ndarray) -> str:
    """Each held-out pose's position error (mm) against the calibrated position's standard
    error there (mm), log-log; the poses past ``threshold_mm`` (twice the largest at an
    identification pose) and their noise, ``named`` (a mask), where the calibration
    extrapolates, in red."""
    figure, axis = plt.subplots(figsize=(6, 3.6))
    values = np.concatenate([std_mm, error_mm, [threshold_mm]])
    positive = values[values > 0]
    # exact zeros (a noise-free fit's) a decade below the smallest other value, on the log axes
    floor = positive.min() / 10 if positive.size else 1.0
    std, error = np.maximum(std_mm, floor), np.maximum(error_mm, floor)
    if np.any(~named):
        axis.loglog(std[~named], error[~named], ".", color="tab:blue", label="held-out pose")
    if np.any(named):
        axis.loglog(std[named], error[named], "o", color="tab:red",
                    label="the calibration extrapolates")
    axis.axvline(max(threshold_mm, floor), color="grey", ls="--", lw=0.8,
                 label="twice the largest at an identification pose")
    axis.set_xscale("log")
    axis.set_yscale("log")
    for scale in (axis.xaxis, axis.yaxis):  # 1, 2, 5 per decade, plainly labelled: the
        # minor labels of a span narrower than a decade (1.025x10^1 ...) crowded the label out
        scale.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        scale.set_major_formatter(matplotlib.ticker.FormatStrFormatter("%g"))
        scale.set_minor_locator(matplotlib.ticker.NullLocator())
    axis.set_xlabel("predicted standard error of the position (mm)")
    axis.set_ylabel("position error (mm)")
    axis.set_title("Held-out errors against the calibration's own uncertainty")
    axis.legend(fontsize=8)
    return _png(figure, ONE_AXIS)


def _bars(axis, x: np.ndarray, heights: np.ndarray, width: float, label: str,
          colour: str) -> None:
    """Bars from 0 to ``heights`` centred on ``x`` as one collection (one artist, not one
    patch per bar: a third of the figure's drawing time); a missing height draws no bar."""
    shown = np.isfinite(heights)
    left, right, top = x[shown] - width / 2, x[shown] + width / 2, heights[shown]
    corners = np.stack([np.stack([left, np.zeros_like(top)], 1), np.stack([left, top], 1),
                        np.stack([right, top], 1), np.stack([right, np.zeros_like(top)], 1)],
                       axis=1)
    axis.add_collection(matplotlib.collections.PolyCollection(
        list(corners), facecolors=colour, edgecolors="none", label=label))


def selected_random_bound(names: list[str], selected: np.ndarray, random_mean: np.ndarray,
                          bound_selected: np.ndarray, bound_random: np.ndarray,
                          units: list[str]) -> str:
    """Estimation errors of the selected set and the random sets beside the Cramer-Rao std:
    one panel for the lengths (um), one for the angles (mrad) and, where identified, one for
    the joint gains (ppm, since 0.2.26)."""
    panels = ("um", "mrad", "ppm") if "ppm" in units else ("um", "mrad")
    figure, axes = plt.subplots(len(panels), 1, figsize=(8, 2.75 * len(panels)))
    for axis, unit in zip(axes, panels):
        picked = [i for i, u in enumerate(units) if u == unit]
        x = np.arange(len(picked))
        for k, (values, label) in enumerate(((selected, "selected set"),
                                             (random_mean, "random sets (mean)"),
                                             (bound_selected, "CRB, selected"),
                                             (bound_random, "CRB, random (mean)"))):
            _bars(axis, x + 0.2 * k - 0.3, values[picked], 0.2, label, f"C{k}")
        axis.autoscale_view()
        axis.set_ylim(bottom=0.0)
        axis.set_xticks(x, [names[i] for i in picked], rotation=60, fontsize=8)
        axis.set_ylabel(f"|error| ({unit})")
    axes[0].legend(fontsize=7, ncol=4)
    axes[0].set_title("Absolute estimation errors and the Cramer-Rao bound")
    return _png(figure, STACKED_NAMES)
