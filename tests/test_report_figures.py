"""The figures of a simulate report (calibkit/report/figures.py): in the report's order, each
the picture of its own plot, the same bytes whether one or two processes draw them."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.report import figures
from calibkit.report.figures import simulation_figures
from calibkit.visual import plots

ERRORS_CSV = ("parameter,unit,selected,random_mean,crb_selected,crb_random_mean\n"
              "d2,um,12.0,15.0,10.0,13.0\nt2,mrad,0.2,0.3,0.15,0.25\n")
SUMMARY = {"selection_history": [{"index": 1.0, "step": "initial"},
                                 {"index": 1.2, "step": "exchange"}],
           "ssq_history": [900.0, 31.0, 30.9]}


def expected_figures(before, after):
    return {
        "Observability index during pose selection (Figure A.10)":
            plots.observability_history(SUMMARY["selection_history"]),
        "Sum of squares per iteration (selected set)":
            plots.ssq_per_iteration(SUMMARY["ssq_history"]),
        "Selected set, random sets and the Cramer-Rao bound": plots.selected_random_bound(
            ["d2", "t2"], np.array([12.0, 0.2]), np.array([15.0, 0.3]),
            np.array([10.0, 0.15]), np.array([13.0, 0.25]), ["um", "mrad"]),
        "Position errors on the validation poses (selected set)":
            plots.errors_before_after(before, after),
    }


def test_figures_come_in_the_reports_order_each_from_its_plot(monkeypatch):
    """The same figures from one process and from two, where the workers draw every figure:
    this process has not imported matplotlib (the workers' server of `simulate --jobs N`
    has), so with jobs the plots fail here and the figures still come."""
    before, after = np.linspace(1.0, 5.0, 40), np.linspace(0.01, 0.2, 40)
    expected = expected_figures(before, after)
    assert list(simulation_figures(SUMMARY, ERRORS_CSV, before, after, 1).items()) \
        == list(expected.items())
    monkeypatch.setattr(figures, "_plots", lambda: pytest.fail("a figure drawn here"))
    assert list(simulation_figures(SUMMARY, ERRORS_CSV, before, after, 2).items()) \
        == list(expected.items())


def test_exact_data_draw_the_errors_without_a_log_scale_warning():
    """A calibration of noise-free data of the nominal robot (errors 0 before and after)
    leaked matplotlib's "Data has no positive values, and therefore cannot be log-scaled";
    its errors are drawn on a linear axis. Errors with positive values keep the log axis."""
    import warnings  # noqa: PLC0415

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert plots.errors_before_after(np.zeros(5), np.zeros(5))
        assert plots.errors_before_after(np.array([2.0, 3.0]), np.array([0.0, 0.01]))
