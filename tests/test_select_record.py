"""``calibkit select`` with compliance: sel.json's settings record the load the design was
taken under and the model-robust refinement (review r224 cell M4: two payloads gave other
rows and the same settings, the 0.1 mrad prior applied recorded as null); with the
refinement off (``--joint-error-prior 0``) the set is the exchange's, optimal on O1 over
every single swap; with it on, the echo line says so and names the exchange's O1."""

from __future__ import annotations

import json

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.identification.compliance import ComplianceOptions
from calibkit.selection.select import ROBUST_PRIOR_RAD

COUNT = 12


@pytest.fixture(scope="module")
def candidates(tmp_path_factory):
    folder = tmp_path_factory.mktemp("selrec")
    path = folder / "c.csv"
    assert main(["candidates", "--robot", "irb6600", "--count", "120", "--seed", "0",
                 "--out", str(path)]) == 0
    return path


def candidate_joints(path):
    table = np.genfromtxt(path, delimiter=",", names=True)
    return np.column_stack([table[f"q{k}"] for k in range(1, 7)])


def select(candidates, out, capsys, *options):
    status = main(["select", "--robot", "irb6600", "--candidates", str(candidates), "--count",
                   str(COUNT), "--compliance", "all", *options, "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 0, captured.err
    return json.loads(out.with_suffix(".json").read_text()), captured.out


def o1(design, rows):
    """Borm-Menq's O1 of the rows by the singular values: their geometric mean / sqrt(p)."""
    singular = np.linalg.svd(design.stacked(list(rows)), compute_uv=False)
    return float(np.exp(np.mean(np.log(singular))) / np.sqrt(len(singular)))


def improving_swaps(design, rows, n):
    value = o1(design, rows)
    outside = [i for i in range(n) if i not in rows]
    return [(k, i) for k in range(len(rows)) for i in outside
            if o1(design, [*rows[:k], i, *rows[k + 1:]]) > value * (1 + 1e-12)]


def test_the_settings_record_the_load_and_prior_applied(candidates, tmp_path, capsys):
    heavy, _ = select(candidates, tmp_path / "heavy.csv", capsys, "--payload", "150,0,0,200")
    bare, _ = select(candidates, tmp_path / "bare.csv", capsys, "--payload", "0")
    wall, _ = select(candidates, tmp_path / "wall.csv", capsys, "--payload", "150,0,0,200",
                     "--gravity", "2,0,0", "--joint-error-prior", "0.05")
    assert heavy["rows"] != bare["rows"] and heavy["settings"] != bare["settings"]
    assert (heavy["settings"]["payload_mass_kg"], heavy["settings"]["payload_com_tip_mm"],
            heavy["settings"]["gravity_direction_base"]) == (150.0, [0, 0, 200], [0, 0, -1])
    assert (bare["settings"]["payload_mass_kg"], bare["settings"]["payload_com_tip_mm"]) == \
        (0.0, [0, 0, 0])
    assert wall["settings"]["gravity_direction_base"] == [1.0, 0.0, 0.0]  # normalised
    for record, prior in ((heavy, ROBUST_PRIOR_RAD), (bare, ROBUST_PRIOR_RAD), (wall, 5e-5)):
        settings = record["settings"]
        assert settings["compliance"] == "all"
        assert settings["robust_prior_rad"] == pytest.approx(prior, rel=1e-12)
        assert settings["robust_refinement"] is True
        assert record["robust"]["joint_error_prior_rad"] == pytest.approx(prior, rel=1e-12)
        assert record["history"][-1]["step"] == "robust"
        # what was recorded is what was applied: the API under the recorded load and prior
        # selects the same rows
        setup = ComplianceSetup.from_mm(settings["payload_mass_kg"],
                                        settings["payload_com_tip_mm"],
                                        tuple(settings["gravity_direction_base"]))
        chosen = ck.select_poses(
            ck.load_robot("irb6600"), candidate_joints(candidates),
            ck.SelectionSettings(COUNT, compliance="all",
                                 joint_error_prior_rad=settings["robust_prior_rad"]),
            compliance=ComplianceOptions("all", setup))
        assert chosen.run.rows == record["rows"]


def test_without_the_refinement_the_set_is_swap_optimal_on_o1(candidates, tmp_path, capsys):
    off, off_echo = select(candidates, tmp_path / "off.csv", capsys, "--payload",
                           "150,0,0,200", "--joint-error-prior", "0")
    on, on_echo = select(candidates, tmp_path / "on.csv", capsys, "--payload", "150,0,0,200")
    assert off["robust"] is None and off["settings"]["robust_refinement"] is False
    assert off["settings"]["robust_prior_rad"] == 0.0
    assert [s["step"] for s in off["history"]][-1] != "robust"
    assert "model-robust" not in off_echo
    options = ComplianceOptions("all", ComplianceSetup.from_mm(150.0, (0.0, 0.0, 200.0)))
    design = ck.select_poses(ck.load_robot("irb6600"), candidate_joints(candidates),
                             ck.SelectionSettings(COUNT, compliance="all",
                                                  joint_error_prior_rad=0.0),
                             compliance=options).design
    assert off["index"]["O1"] == pytest.approx(o1(design, off["rows"]), rel=1e-9)
    assert improving_swaps(design, off["rows"], 120) == []  # 12 x 108 swaps, none better
    # on: the exchange's set refined (by design no longer O1's optimum), and said so
    robust = on["robust"]
    assert robust["rows_before"] == off["rows"]
    assert robust["index_before"] == pytest.approx(o1(design, off["rows"]), rel=1e-9)
    assert on["index"]["O1"] < robust["index_before"]
    assert improving_swaps(design, on["rows"], 120)
    assert (f"O1 = {on['index']['O1']:.6g} (model-robust refinement, prior 0.1 mrad; the "
            f"exchange's set had O1 {robust['index_before']:.6g}") in on_echo


def test_the_path_steps_help_says_the_check_is_sampled(capsys):
    """review r224 cell L3: 1 step and a 10 deg cone let 3 of 39 segments leave the cone
    between the points checked; the help says the check is sampled."""
    assert main(["candidates", "--help"]) == 0
    words = " ".join(capsys.readouterr().out.split())
    assert "the check is sampled, not continuous" in words
    assert "--joint-error-prior" not in words  # select's option, not candidates'


def test_calibrate_takes_the_prior_and_says_when_it_refined(candidates, tmp_path, capsys):
    """calibrate --compliance selects as select does: with --joint-error-prior 0 the rows
    select writes with it (the exchange's set), the record saying no refinement and the
    closing line silent about it; so with a prior too small to matter (1e-9 mrad: the
    refinement skipped, recorded as not run and said since 0.2.25: r225c L1); by default
    the 0.1 mrad refinement, recorded and said."""
    robot = ck.load_robot("irb6600")
    joints = candidate_joints(candidates)
    data = ck.simulate_measurements(robot, joints, robot.chain.table.nominal(),
                                    rng=np.random.default_rng(3))
    measured = tmp_path / "m.csv"
    ck.write_measurements(measured, data, robot)
    load = ["--compliance", "all", "--payload", "150,0,0,200"]
    selected, _ = select(measured, tmp_path / "sel.csv", capsys, "--payload", "150,0,0,200",
                         "--joint-error-prior", "0")
    for prior, refined in ((["--joint-error-prior", "0"], False),
                           (["--joint-error-prior", "1e-9"], False), ([], True)):
        out = tmp_path / f"cal{'_'.join(prior)}"
        status = main(["calibrate", "--robot", "irb6600", "--measurements", str(measured),
                       "--select", str(COUNT), "--base-known", *load, *prior, "--no-report",
                       "--out", str(out)])
        said = capsys.readouterr().out
        assert status == 0
        record = json.loads((out / "summary.json").read_text())["selection"]
        assert record["settings"]["robust_refinement"] is refined
        assert ("model-robust refinement, prior 0.1 mrad" in said) is refined, said
        # a negligible prior's skip is said (since 0.2.25), prior 0's is no refinement
        assert ("model-robust refinement skipped: the prior 1e-09 mrad adds under 1 %"
                in said) is (prior == ["--joint-error-prior", "1e-9"]), said
        if not refined:
            assert record["rows"] == selected["rows"]
            assert "robust" not in record
        else:
            assert record["robust"]["rows_before"] == selected["rows"]
            assert record["rows"] != selected["rows"]
