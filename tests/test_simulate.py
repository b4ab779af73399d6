"""``calibkit simulate``: thesis chapter 5 on the built-in IRB 6600 (default sensor, seed 0)."""

from __future__ import annotations

import csv
import json

import pytest

from calibkit.cli import main

# pytest-xdist (--dist loadgroup): one worker runs this module, so that its module
# fixtures are made once
pytestmark = pytest.mark.xdist_group("simulate-runs")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("simulate")
    for noise in ("N1", "N2", "N3"):  # the report is looked at for N1
        report = [] if noise == "N1" else ["--no-report"]
        assert main(["simulate", "--noise", noise, *report, "--out", str(folder / noise)]) == 0
    return folder


def summary(runs, noise):
    return json.loads((runs / noise / "summary.json").read_text())


POSITIONS = ("px_mm", "py_mm", "pz_mm")
ORIENTATIONS = ("ox_mrad", "oy_mrad", "oz_mrad")


def test_outputs_and_layouts(runs):
    for name in ("summary.json", "estimation_errors.csv", "rms.csv", "candidates.csv",
                 "report.html"):
        assert (runs / "N1" / name).is_file()
    s = summary(runs, "N1")
    assert s["n_parameters"] == 26 and s["n_poses_identification"] == 30
    assert s["n_poses_validation"] == 270 and s["random_sets"]["count"] == 100
    with open(runs / "N1" / "estimation_errors.csv") as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 26 and {r["unit"] for r in rows} == {"um", "mrad"}
    with open(runs / "N1" / "candidates.csv") as stream:
        candidates = list(csv.DictReader(stream))
    assert len(candidates) == 300 and sum(int(r["selected"]) for r in candidates) == 30
    bound = s["design_bound"]["position_mm"]
    assert f"position {bound['selected']:.4f} / {bound['lower_bound']:.4f} mm" in \
        (runs / "N1" / "report.html").read_text()


# A realised validation RMS^2 is one draw of d^T A d with d ~ N(0, C): a weighted sum of
# chi^2_1 variables with mean its prediction. Whatever the weights, P(ratio^2 > 10.83) <= 0.1 %
# (for thresholds above ~1.54 the heaviest tail is a single chi^2_1: Szekely & Bakirov,
# "Extremal probabilities for Gaussian quadratic forms", 2003), so ratio <= 3.29.
REALISED_OVER_PREDICTED_999 = 3.29


def test_n1_selected_design_meets_the_thesis_claims(runs):
    """Sec. 5.3's N1 claims (positions <= 0.03 mm, orientations <= 0.1 mrad per component,
    reductions >= 98 %) for what the selected set guarantees, its predicted validation RMS;
    one noise draw meets them or not by chance (16 and 12 of 20 seeds with two selection
    methods of the same design quality: scripts/chapter5_claims_over_seeds.py). The draw
    itself must be a plausible draw of that prediction."""
    s = summary(runs, "N1")
    predicted = s["rms_after_cramer_rao"]
    for key in POSITIONS:
        assert predicted[key] <= 0.03
    for key in ORIENTATIONS:
        assert predicted[key] <= 0.1
    for key in POSITIONS + ORIENTATIONS:
        assert predicted[key] <= 0.02 * s["rms_initial"][key]
        assert s["rms_after"][key] <= REALISED_OVER_PREDICTED_999 * predicted[key]


def test_n2_orientation_bound(runs):
    s = summary(runs, "N2")
    for key in ORIENTATIONS:
        assert s["rms_after"][key] <= 0.5


def test_n3_position_reduction(runs):
    s = summary(runs, "N3")
    for key in POSITIONS:
        assert s["reduction_percent"][key] >= 85.0


@pytest.mark.parametrize("noise", ["N1", "N2", "N3"])
def test_random_sets_attain_the_cramer_rao_bound(runs, noise):
    with open(runs / noise / "estimation_errors.csv") as stream:
        ratios = [float(r["random_rms_over_crb_rms"]) for r in csv.DictReader(stream)]
    assert 0.9 <= sum(ratios) / len(ratios) <= 1.1
    assert all(0.7 <= r <= 1.3 for r in ratios)


def test_same_seed_same_bytes(runs, tmp_path):
    """The same files from the same seed, with or without the report (--no-report leaves
    report.html out, and only it)."""
    assert main(["simulate", "--noise", "N1", "--no-report", "--out",
                 str(tmp_path / "again")]) == 0
    assert sorted(p.name for p in (tmp_path / "again").iterdir()) == sorted(
        p.name for p in (runs / "N1").iterdir() if p.name != "report.html")
    for name in ("estimation_errors.csv", "rms.csv", "candidates.csv"):
        assert (tmp_path / "again" / name).read_bytes() == (runs / "N1" / name).read_bytes()
    first, second = summary(runs, "N1"), json.loads((tmp_path / "again" / "summary.json")
                                                    .read_text())
    first.pop("seconds"), second.pop("seconds")
    assert first == second


def test_other_seed_other_numbers(runs, tmp_path):
    assert main(["simulate", "--noise", "N1", "--seed", "7", "--random-sets", "2",
                 "--no-report", "--out", str(tmp_path / "s7")]) == 0
    assert (tmp_path / "s7" / "candidates.csv").read_bytes() != \
        (runs / "N1" / "candidates.csv").read_bytes()


def test_bad_noise_is_exit_2(tmp_path, capsys):
    assert main(["simulate", "--noise", "N9", "--out", str(tmp_path / "x")]) == 2
    assert "--noise takes N1, N2, N3" in capsys.readouterr().err
    # sigmas no measurement system has ended as "rank-deficient design" (exit 3)
    for noise in ("1e300,1", "1e-12,1", "1,1e-300"):
        assert main(["simulate", "--noise", noise, "--out", str(tmp_path / "x")]) == 2
        assert "--noise: from 1e-06 to 100 mm and 1e-06 to 100 mrad" in \
            capsys.readouterr().err
    # sigmas 1e8 apart (mm, mrad) left the light rows' parameters to round-off: "rank-
    # deficient design" of poses that identify everything at N1, and advice to use --fix,
    # which simulate does not have
    assert main(["simulate", "--noise", "1e-6,100", "--out", str(tmp_path / "x")]) == 2
    assert "more than 100000 times apart" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_random_deviations_are_seeded_and_of_table_5_1_size(tmp_path):
    import numpy as np

    from calibkit.robots.irb6600 import TABLE_5_1_DEVIATIONS

    def deviations(seed, name):
        out = tmp_path / name
        assert main(["simulate", "--noise", "N1", "--deviations", "random", "--seed", str(seed),
                     "--random-sets", "3", "--candidates", "60", "--no-report", "--out",
                     str(out)]) == 0
        with open(out / "estimation_errors.csv") as stream:
            return {r["parameter"]: float(r["true_deviation"]) for r in csv.DictReader(stream)}

    first, again, other = deviations(3, "a"), deviations(3, "b"), deviations(4, "c")
    assert first == again and first != other
    table = {k: v * (1e6 if not k.startswith(("alpha", "theta", "beta")) else 1e3)
             for k, v in TABLE_5_1_DEVIATIONS.items()}
    assert first != {k: table[k] for k in first}
    lengths = [first[k] for k in first if not k.startswith(("alpha", "theta", "beta"))]
    reference = [table[k] for k in first if not k.startswith(("alpha", "theta", "beta"))]
    ratio = np.sqrt(np.mean(np.square(lengths))) / np.sqrt(np.mean(np.square(reference)))
    assert 0.5 < ratio < 2.0  # the same size as Table 5.1, not the same values


def test_complete_model_is_measured_in_its_own_parameters(tmp_path):
    """The complete model moves part of link 1 and of the tool into base_* and tool_*; against
    its own best fit to the noise-free poses, its random-set errors sit at the bound too."""
    out = tmp_path / "complete"
    assert main(["simulate", "--noise", "N2", "--model", "complete", "--random-sets", "40",
                 "--no-report", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["n_parameters"] == 30
    assert 0.85 <= s["efficiency"]["mean"] <= 1.15


@pytest.mark.parametrize("noise", ["N1", "N2", "N3"])
def test_validation_errors_are_what_the_bound_predicts(runs, noise):
    """Over the 100 random sets, the quadratic mean of the validation RMS equals the RMS that
    the Cramer-Rao covariance predicts on those poses, component by component."""
    random_sets = summary(runs, noise)["random_sets"]
    realised = random_sets["rms_after_quadratic_mean"]
    predicted = random_sets["rms_after_cramer_rao_quadratic_mean"]
    for key, value in predicted.items():
        assert 0.9 <= realised[key] / value <= 1.1, key


@pytest.mark.parametrize("noise", ["N1", "N2", "N3"])
def test_selected_set_is_near_the_best_any_selection_could_do(runs, noise):
    """The certified design bound: no 30 of the candidates can predict less. The selected
    set is above it and within 5 % of it; its prediction over all candidates (nominal model)
    agrees within 5 % with the Cramer-Rao prediction on the validation poses (true model)."""
    s = summary(runs, noise)
    for group, keys in (("position_mm", POSITIONS), ("orientation_mrad", ORIENTATIONS)):
        bound = s["design_bound"][group]
        assert bound["lower_bound"] <= bound["selected"] <= 1.05 * bound["lower_bound"]
        on_validation = (sum(s["rms_after_cramer_rao"][k] ** 2 for k in keys) / 3) ** 0.5
        assert on_validation == pytest.approx(bound["selected"], rel=0.05)


def test_work_cell_checks_apply_to_the_candidates(tmp_path, irb6600):
    """--floor and --beam-radius: every candidate keeps its frames above the floor
    (independent Table 3.2 product) and an unblocked beam; the settings are recorded."""
    import numpy as np

    from calibkit.selection.workcell import RobotGeometry
    from tests.independent_irb6600 import frame_origins

    out = tmp_path / "cell"
    assert main(["simulate", "--noise", "N2", "--candidates", "60", "--select", "20",
                 "--random-sets", "0", "--floor", "400", "--beam-radius", "10",
                 "--no-report", "--out", str(out)]) == 0
    with open(out / "candidates.csv") as stream:
        joints = np.array([[float(r[f"q{k}"]) for k in range(1, 7)]
                           for r in csv.DictReader(stream)])
    assert min(frame_origins(q)[1:, 2].min() for q in joints) >= 0.4
    geometry = RobotGeometry(irb6600)
    assert not any(geometry.beam_blocked(q, np.array([3.5, 0.0, 1.5]), 0.01) for q in joints)
    settings = summary(tmp_path, "cell")["settings"]
    assert settings["floor_mm"] == 400 and settings["beam_radius_mm"] == 10
