"""Review r225 M4, L1-L3: a reflector given twice to candidates / select is refused; the
model-robust refinement (the I criterion, whatever the index) is skipped where the prior
cannot matter;
max_range_m refuses millimetres as max_z_m does; select takes candidates' --marker syntax.
Independent numbers: pairwise distances by plain numpy, the task matrix's potential block by
plain numpy, and the set of prior 0."""

from __future__ import annotations

import json
from dataclasses import replace
from itertools import combinations

import numpy as np
import pytest

from calibkit.api.poses import candidate_poses, select_poses
from calibkit.cli import main
from calibkit.errors import InvalidOption
from calibkit.identification.problem import ParameterSpace
from calibkit.io.marker_copies import COINCIDENT_MARKERS_M, coincident_markers
from calibkit.measurements import MeasurementKind
from calibkit.robots.registry import load_robot
from calibkit.selection.criteria import index_of_set
from calibkit.selection.design import design_blocks
from calibkit.selection.robust import (
    NEGLIGIBLE_POTENTIAL_SHARE,
    potential_variance,
    robust_design,
    robust_exchange,
)
from calibkit.selection.select import SelectionSettings, candidate_set
from calibkit.selection.select import select_poses as select_from_space
from calibkit.selection.workcell import WorkcellConstraint


def test_coincident_markers_against_all_pairwise_distances():
    rng = np.random.default_rng(4)
    for trial in range(200):
        points = rng.uniform(-0.01, 0.01, (int(rng.integers(1, 6)), 3))
        distances = np.linalg.norm(points[:, None] - points[None], axis=2)
        close = [(i, j) for i, j in combinations(range(len(points)), 2)
                 if distances[i, j] < COINCIDENT_MARKERS_M]
        found = coincident_markers(points)
        if not close:
            assert found is None, trial
        else:  # the first by the later point's index, then the earlier's
            assert found == min(close, key=lambda pair: (pair[1], pair[0])), trial
    # 0.5 mm apart: one point; 1.5 mm: two
    assert coincident_markers([[0, 0, 0.05], [0, 0, 0.0505]]) == (0, 1)
    assert coincident_markers([[0, 0, 0.05], [0, 0, 0.0515]]) is None


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


def test_candidates_and_select_refuse_a_reflector_given_twice(tmp_path, capsys, irb6600):
    """The review's repro: two copies met --min-markers 2 with one reflector (exit 0), and
    select's O1 rose from 9.37 to 12.10 with a copy. A copy 0.5 mm off, or with another
    normal, is the same point."""
    out = str(tmp_path / "c.csv")
    for markers in (["0,0,50", "0,0,50", "0,0,50:0,0,-1"], ["0,0,50", "0,0,50.5:0,0,-1"]):
        args = ["candidates", "--count", "5", "--out", out, "--min-markers", "2"]
        for marker in markers:
            args += ["--marker", marker]
        assert main(args) == 2
        err = one_line_error(capsys)
        assert "--marker 0,0,50 and --marker 0,0,50" in err
        assert "give each reflector once" in err
    assert not (tmp_path / "c.csv").exists()
    assert main(["candidates", "--count", "30", "--out", out]) == 0
    capsys.readouterr()
    select = ["select", "--candidates", out, "--count", "12", "--measure", "position"]
    assert main([*select, "--out", str(tmp_path / "s.csv"), "--marker", "0,0,50",
                 "--marker", "0,0,50"]) == 2
    assert "one point" in one_line_error(capsys)
    with pytest.raises(InvalidOption, match="`markers_m`.*markers 1 and 2 0.0005 m apart"):
        candidate_poses(irb6600, 5, markers_m=[[0, 0, 0.05], [0, 0, 0.0505]])
    joints = np.loadtxt(out, delimiter=",", skiprows=1)[:, :6]  # q1..q6, incline_deg
    with pytest.raises(InvalidOption, match="`markers_m`"):
        select_poses(irb6600, np.deg2rad(joints), 12, kind=MeasurementKind.POSITION,
                     markers_m=[[0, 0, 0.05], [0, 0, 0.05]])


def test_select_takes_candidates_marker_syntax(tmp_path, capsys):
    """`select --marker X,Y,Z:NX,NY,NZ` (candidates' syntax, refused before) selects what
    the points alone select; an empty normal after ':' is refused by both commands."""
    out = str(tmp_path / "c.csv")
    assert main(["candidates", "--count", "30", "--out", out]) == 0
    select = ["select", "--candidates", out, "--count", "12", "--measure", "position"]
    assert main([*select, "--out", str(tmp_path / "a.csv"), "--marker", "0,0,50",
                 "--marker", "0,80,20"]) == 0
    assert main([*select, "--out", str(tmp_path / "b.csv"), "--marker", "0,0,50:0,0,1",
                 "--marker", "0,80,20:0,-0.5,0.866"]) == 0
    a, b = (json.loads((tmp_path / name).read_text()) for name in ("a.json", "b.json"))
    assert a["rows"] == b["rows"] and a["index"] == b["index"]
    capsys.readouterr()
    for command in (["candidates", "--count", "5", "--out", str(tmp_path / "d.csv")],
                    [*select, "--out", str(tmp_path / "e.csv")]):
        assert main([*command, "--marker", "0,0,50: "]) == 2
        assert "nothing after ':'" in one_line_error(capsys)


def test_the_records_message_names_out_and_the_json(tmp_path, capsys):
    out = tmp_path / "s2.csv"
    assert main(["candidates", "--count", "30", "--out", str(tmp_path / "c.csv")]) == 0
    (tmp_path / "s2.json").mkdir()
    capsys.readouterr()
    assert main(["select", "--candidates", str(tmp_path / "c.csv"), "--count", "12",
                 "--out", str(out)]) == 2
    assert f"--out {out}'s record {tmp_path / 's2.json'} is a folder" in one_line_error(capsys)


def test_max_range_refuses_millimetres_as_max_z_does(tmp_path, capsys):
    assert WorkcellConstraint(max_range_m=80.0).max_range_m == 80.0
    for field in ("max_range_m", "max_z_m"):
        with pytest.raises(InvalidOption, match=f"`{field}`.*millimetres given as metres"):
            WorkcellConstraint(**{field: 5000.0})
    assert main(["candidates", "--count", "5", "--out", str(tmp_path / "c.csv"),
                 "--max-range", "200000"]) == 2
    assert "--max-range" in one_line_error(capsys)


@pytest.fixture(scope="module")
def ur5_design():
    robot = load_robot("ur5")
    space = ParameterSpace.build(robot.chain, ())
    values = space.table.nominal()
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = np.random.default_rng(7).uniform(lower, upper, (36, robot.chain.n_joints))
    candidates = candidate_set(joints, MeasurementKind.POSE, 5e-5, 2.5e-4)
    primary = design_blocks(space, candidates, "thesis", values)
    return space, candidates, values, primary


def test_potential_variance_is_the_trace_of_the_tasks_potential_block(ur5_design):
    space, candidates, values, primary = ur5_design
    p = primary.n_parameters
    for prior in (1e-3, 2e-3):
        design = robust_design(space, candidates, values, primary, prior)
        task = np.mean([b.T @ b for b in design.blocks], axis=0)  # A, by plain numpy
        assert potential_variance(design) == pytest.approx(np.trace(task[p:, p:]), rel=1e-12)
    small, large = (potential_variance(robust_design(space, candidates, values, primary, x))
                    for x in (1e-3, 2e-3))
    assert large == pytest.approx(4.0 * small, rel=1e-12)  # as the prior squared


def test_a_negligible_prior_keeps_the_methods_set(ur5_design):
    """Review r225 L1: 1e-12 mrad switched an O1 selection to the I criterion's set (O1
    8.045 -> 7.956). A prior whose terms could add under 1 % to the set's predicted variance
    (trace of A's potential block against the set's I) now keeps the method's set; one above
    it refines (for I, as documented)."""
    space, candidates, values, primary = ur5_design
    settings = SelectionSettings(count=14)
    plain = select_from_space(space, candidates, replace(settings, joint_error_prior_rad=0.0),
                              values)
    i_plain = index_of_set(primary, plain.run.rows, "I")
    share = {}
    for prior in (1e-15, 1e-7, 1e-5, 1e-3):
        design = robust_design(space, candidates, values, primary, prior)
        share[prior] = float(np.trace(np.mean([b.T @ b for b in design.potential],
                                              axis=0))) / i_plain
        chosen = select_from_space(space, candidates,
                                   replace(settings, joint_error_prior_rad=prior), values)
        if share[prior] < NEGLIGIBLE_POTENTIAL_SHARE:
            assert chosen.robust is None and chosen.run.rows == plain.run.rows, prior
            assert chosen.indices["O1"] == pytest.approx(plain.indices["O1"], rel=1e-12)
        else:
            assert chosen.robust is not None and chosen.robust["swaps"] > 0, prior
            assert chosen.run.rows != plain.run.rows
    assert share[1e-15] < NEGLIGIBLE_POTENTIAL_SHARE < share[1e-3]
    # without the skip, even 1e-15 rad re-selects for I: another set
    design = robust_design(space, candidates, values, primary, 1e-15)
    assert robust_exchange(design, plain.run.rows)[0] != plain.run.rows
