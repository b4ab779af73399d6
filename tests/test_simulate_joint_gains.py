"""``simulate --joint-gains`` (since 0.2.26): a simulated robot whose joints move (1 + k) q for
commanded q, identified with its gains, against independent numbers: the true poses from the
gainless truth evaluated at the scaled joints, the Cramer-Rao column from finite differences,
the Monte Carlo spread over the random sets, the true gains themselves, and the fit of the
same data without gains.

Monte Carlo sizes (chosen before the run; seed 0): 300 candidates, sets of 20, 80 random
sets. The measured candidates are drawn once for all sets (the thesis's design), so the
sets' errors share one noise draw: the efficiency over the sets has a standard deviation of
about sqrt((1/sets + 1/candidates) / 2) = 0.089 (tests/test_simulate_compliance.py), and the
window [0.6, 1.5] is 4.5 of them below 1 and 5.6 above: a false failure below 1e-5 per gain,
6e-5 for the six. For the same reason the random sets' mean estimate scatters about the
truth not by std / sqrt(sets) alone: two sets share select^2 / candidates poses on average,
so Var(mean) = C / sets + (select / candidates) C (C a set's covariance, its Cramer-Rao
bound squared), the standard error the recovery test uses.
"""

from __future__ import annotations

import csv
import io
import json
from dataclasses import replace

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.problem import CalibrationProblem
from calibkit.simulation.measurements import simulate_measurements
from calibkit.workflows.simulate import SimulationSettings, run_simulation
from calibkit.workflows.simulation_tables import estimation_errors_csv, simulation_summary

TRUE_GAINS_PPM = (400.0, -300.0, 250.0, 600.0, -500.0, 800.0)
MONTE_CARLO = dict(candidates=300, select=20, random_sets=80, seed=0)
EFFICIENCY_WINDOW = (0.6, 1.5)
GAINS = [f"gain{k}" for k in range(1, 7)]


@pytest.fixture(scope="module")
def monte_carlo():
    return run_simulation(SimulationSettings(joint_gains="all", true_gains_ppm=TRUE_GAINS_PPM,
                                             **MONTE_CARLO))


def _rows(result) -> dict[str, dict[str, str]]:
    return {r["parameter"]: r for r in csv.DictReader(io.StringIO(
        estimation_errors_csv(result)))}


def test_the_gains_are_identified_at_the_cramer_rao_bound(monte_carlo):
    """Per gain: RMS error over the 80 random sets / RMS of their Cramer-Rao standard
    deviations in [0.6, 1.5] (module docstring), in estimation_errors.csv (ppm) and in
    summary.json's ``efficiency_gains``."""
    rows = _rows(monte_carlo)
    efficiency = simulation_summary(monte_carlo)["efficiency_gains"]
    for name in GAINS:
        assert rows[name]["unit"] == "ppm"
        ratio = float(rows[name]["random_rms_over_crb_rms"])
        assert EFFICIENCY_WINDOW[0] < ratio < EFFICIENCY_WINDOW[1], name
        assert efficiency[name] == pytest.approx(ratio, rel=1e-12)


def test_the_selected_sets_gain_errors_against_its_cramer_rao_bound(monte_carlo):
    """The selected set's gain errors (estimate - truth, ppm) over its Cramer-Rao standard
    deviations: each within 4 (a false failure 6e-5 per gain), their squares summing to
    a chi-square of 6 below its 99.99 % point (27.9); and crb_selected is
    sqrt(diag((J^T W J)^-1)) with J the central differences of the selected measurements'
    weighted residuals at the reference."""
    result, rows = monte_carlo, _rows(monte_carlo)
    space = result.space
    estimate = space.gain_values(result.selected.result.estimate) * 1e6
    crb = np.array([float(rows[name]["crb_selected"]) for name in GAINS])
    z = (estimate - np.array(TRUE_GAINS_PPM)) / crb
    assert np.all(np.abs(z) < 4.0), z
    assert float(np.sum(z ** 2)) < 27.9
    np.testing.assert_allclose([float(rows[n]["selected"]) for n in GAINS],
                               np.abs(estimate - np.array(TRUE_GAINS_PPM)), rtol=1e-6,
                               atol=1e-6)
    free = list(result.selected.result.free)
    problem = CalibrationProblem(space, result.measured.subset(result.selected.rows))
    columns = []
    for index in free:
        step = 1e-7  # m, rad and (gains) dimensionless
        plus, minus = result.reference_values.copy(), result.reference_values.copy()
        plus[index] += step
        minus[index] -= step
        columns.append((problem.weighted(plus)[0] - problem.weighted(minus)[0]) / (2 * step))
    jacobian = np.array(columns).T
    bound = np.sqrt(np.diag(np.linalg.inv(jacobian.T @ jacobian)))
    for k, name in enumerate(GAINS):
        index = free.index(space.table.index(name))
        assert crb[k] == pytest.approx(bound[index] * 1e6, rel=1e-4), name


def test_the_true_gains_are_recovered(monte_carlo):
    """The reference fit (the model's best fit to the noise-free poses: true_deviation)
    is the true gains, and the random sets' mean estimate lies within 4 standard errors
    (module docstring: the shared noise draw counted) of them, per gain (6e-5 each)."""
    result, rows = monte_carlo, _rows(monte_carlo)
    np.testing.assert_allclose([float(rows[n]["true_deviation"]) for n in GAINS],
                               TRUE_GAINS_PPM, atol=1e-3)
    space = result.space
    estimates = np.array([space.gain_values(o.result.estimate) for o in result.random]) * 1e6
    free = list(result.selected.result.free)
    columns = [free.index(space.table.index(n)) for n in GAINS]
    crb_squared = np.array([o.cramer_rao_std[columns] ** 2 for o in result.random]).mean(0)
    sets, share = len(result.random), MONTE_CARLO["select"] / MONTE_CARLO["candidates"]
    standard_error = np.sqrt(estimates.var(axis=0, ddof=1) / sets + share * crb_squared * 1e12)
    z = (estimates.mean(axis=0) - np.array(TRUE_GAINS_PPM)) / standard_error
    assert np.all(np.abs(z) < 4.0), z


def test_the_fit_without_gains_shows_the_error_the_gains_leave(monte_carlo):
    """The same selected poses identified without gains (``without_gains``): the truth's
    gains (hundreds of ppm on joints that turn by radians at arm's length) move the tool by
    a millimetre, which the geometry cannot take: its validation RMS is more than 10 times
    the gained fit's, whose every axis is a plausible draw of its Cramer-Rao prediction
    (realised <= 3.29 x predicted with probability >= 99.9 %, tests/test_simulate.py);
    the model without gains warns of the error it leaves."""
    summary = simulation_summary(monte_carlo)
    without = summary["without_gains"]
    with_gains = summary["rms_after"]["position_mm"]
    assert without["rms_after"]["position_mm"] > 10 * with_gains
    assert without["rms_after_over_with_gains"]["position_mm"] == pytest.approx(
        without["rms_after"]["position_mm"] / with_gains)
    assert without["n_parameters"] == summary["n_parameters"] - 6
    for key in ("px_mm", "py_mm", "pz_mm", "ox_mrad", "oy_mrad", "oz_mrad"):
        assert summary["rms_after"][key] <= 3.29 * summary["rms_after_cramer_rao"][key]
    assert summary["settings"]["joint_gains"] == "all"
    assert summary["settings"]["true_gains_ppm"] == list(TRUE_GAINS_PPM)


@pytest.mark.parametrize("compliance", [False, True])
def test_the_true_robot_moves_its_joints_by_the_gains(compliance):
    """The true poses of a gained truth are those of the same truth without gains at the
    joints (1 + k) q, evaluated by the gainless model (with compliance: the moved joints
    deflect, q_eff = (1 + k) q + C tau(q_eff), as the gainless compliant model at (1 + k) q
    has it)."""
    extra = dict(compliance="all", payload_mass_kg=175.0) if compliance else {}
    sizes = dict(candidates=30, select=12, random_sets=0, **extra)
    gained = run_simulation(SimulationSettings(joint_gains="all", true_gains_ppm=TRUE_GAINS_PPM,
                                               **sizes))
    plain = run_simulation(SimulationSettings(**sizes))
    np.testing.assert_array_equal(gained.joints, plain.joints)
    space = plain.space
    if compliance:
        space = replace(space, gravity=space.gravity.placed_at(
            space.chain_values(plain.true_values), False))
    moved = gained.joints * (1.0 + np.array(TRUE_GAINS_PPM) * 1e-6)
    expected = simulate_measurements(space, plain.true_values, moved, plain.exact.kind,
                                     1e-5, 1e-5, None)
    np.testing.assert_allclose(gained.exact.positions, expected.positions, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gained.exact.rotations, expected.rotations, rtol=0, atol=1e-12)
    assert np.max(np.abs(gained.exact.positions - plain.exact.positions)) > 1e-4


def _gain_file(path, values_ppm) -> str:
    path.write_text("name,unit,identified\n" + "".join(
        f"gain{k},ppm,{v}\n" for k, v in enumerate(values_ppm, start=1)))
    return str(path)


def test_a_deviations_files_gain_rows_are_the_true_gains(tmp_path):
    """With `joint_gains`, a deviations file's gain rows (ppm) are the true gains: recorded
    in the settings and recovered by the reference fit; with `true_gains_ppm` as well, an
    InputError (one source of the truth)."""
    path = _gain_file(tmp_path / "deviations.csv", TRUE_GAINS_PPM)
    settings = ck.SimulationSettings(deviations="file", deviations_file=path,
                                     joint_gains="all", candidates=40, select=15,
                                     random_sets=0)
    simulation = ck.simulate(settings)
    summary = simulation.summary()
    assert summary["settings"]["true_gains_ppm"] == list(TRUE_GAINS_PPM)
    rows = _rows(simulation.result)
    np.testing.assert_allclose([float(rows[n]["true_deviation"]) for n in GAINS],
                               TRUE_GAINS_PPM, atol=1e-3)
    with pytest.raises(InputError, match="not both"):
        ck.simulate(replace(settings, true_gains_ppm=(0.0,) * 6))


def test_true_gains_go_with_joint_gains():
    """As a stiffness without `compliance`: true gains without `joint_gains` (nothing would
    identify them) are refused, and the count must be the chain's."""
    with pytest.raises(InputError, match="goes with `joint_gains`"):
        SimulationSettings(true_gains_ppm=TRUE_GAINS_PPM)
    with pytest.raises(InvalidOption, match="6 values"):
        run_simulation(SimulationSettings(joint_gains="all", true_gains_ppm=(1.0, 2.0),
                                          candidates=20, select=8, random_sets=0))


@pytest.mark.parametrize("arguments, message", [
    (["--joint-gains", "all", "--true-gains", "1,2,3"], "6 values"),
    (["--joint-gains", "all", "--true-gains", "1,x,3,4,5,6"], "--true-gains takes"),
    (["--joint-gains", "all", "--true-gains", "nan,0,0,0,0,0"], "--true-gains takes"),
    (["--joint-gains", "all", "--true-gains", "100001,0,0,0,0,0"], "-100000 to 100000"),
    (["--true-gains", "1,2,3,4,5,6"], "goes with --joint-gains"),
])
def test_cli_errors(tmp_path, capsys, arguments, message):
    assert main(["simulate", *arguments, "--candidates", "20", "--select", "8",
                 "--random-sets", "0", "--no-report", "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]
    assert not (tmp_path / "x").exists()


def test_cli_deviations_file_gain_rows_need_joint_gains(tmp_path, capsys):
    path = _gain_file(tmp_path / "deviations.csv", TRUE_GAINS_PPM)
    assert main(["simulate", "--deviations", path, "--candidates", "20", "--select", "8",
                 "--random-sets", "0", "--no-report", "--out", str(tmp_path / "x")]) == 2
    assert "add --joint-gains" in capsys.readouterr().err


def _outputs(folder):
    files = {name: (folder / name).read_bytes() for name in
             ("estimation_errors.csv", "rms.csv", "candidates.csv")}
    summary = json.loads((folder / "summary.json").read_text())
    summary.pop("seconds")
    return files, summary


def test_jobs_give_the_same_bytes_with_joint_gains(tmp_path):
    arguments = ["simulate", "--joint-gains", "J2,J3", "--true-gains", "0,300,-200,0,0,0",
                 "--candidates", "60", "--select", "12", "--random-sets", "6", "--no-report"]
    assert main([*arguments, "--jobs", "1", "--out", str(tmp_path / "one")]) == 0
    assert main([*arguments, "--jobs", "2", "--out", str(tmp_path / "two")]) == 0
    one, two = _outputs(tmp_path / "one"), _outputs(tmp_path / "two")
    assert one == two
    assert b"gain2,ppm" in one[0]["estimation_errors.csv"]
    assert b"gain1,ppm" not in one[0]["estimation_errors.csv"]
    assert one[1]["settings"]["joint_gains"] == ["J2", "J3"]


def test_the_report_shows_the_gains(monte_carlo):
    """report.html: the true gains, their efficiency and the fit without them."""
    html = ck.api.simulation.Simulation(monte_carlo).files()["report.html"]
    assert "The simulated robot's joint gains" in html
    assert "gain5 -500 ppm" in html
    assert "identified without gains" in html
