"""Selection with compliance: the design has the compliance columns of the model being
identified; the model-robust refinement (potential joint-error terms, DuMouchel-Jones prior,
I criterion) against finite differences, the definition and exhaustive single swaps."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.errors import InvalidOption
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.measurements import MeasurementKind
from calibkit.selection.design import design_blocks
from calibkit.selection.robust import (
    robust_design,
    robust_exchange,
    robust_value,
)
from calibkit.selection.select import (
    ROBUST_PRIOR_RAD,
    SelectionSettings,
    candidate_set,
    select_poses,
)
from tests.gravity_robots import irb120_robot

SIGMA = 2e-5
PRIOR = 1e-4


@pytest.fixture(scope="module")
def setting():
    robot = irb120_robot()
    gravity = GravityTorques(robot, ComplianceSetup.from_mm(0.5, (20.0, 0.0, 40.0)))
    space = ParameterSpace.build(robot.chain, (1, 2, 3), gravity)
    values = space.table.nominal().copy()
    values[space.marker_start:] = [0.06, 0, 0.025, -0.03, 0.052, 0.025, -0.03, -0.052, 0.025]
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = np.random.default_rng(0).uniform(0.9 * lower, 0.9 * upper, (120, 6))
    candidates = candidate_set(joints, MeasurementKind.POSITION, SIGMA, 1.0, (1, 2, 3))
    return robot, space, values, candidates


def test_the_design_has_the_identified_compliances(setting):
    _, space, values, candidates = setting
    geometric = design_blocks(space, candidates, "complete", values, True)
    compliant = design_blocks(space, candidates, "complete", values, True, range(6))
    extra = [n for n in compliant.names if n not in geometric.names]
    assert extra == ["c2", "c3", "c4", "c5", "c6"]  # c1: no torque on a floor mount
    problem = CalibrationProblem(space, candidates)
    index = [space.table.index(n) for n in compliant.names]
    _, jacobian = problem.weighted(values, jacobian=True)
    expected = (jacobian[:, index] * unit_scale(problem, index)).reshape(
        compliant.blocks.shape)
    np.testing.assert_allclose(compliant.blocks, expected, rtol=1e-12, atol=1e-15)


def test_potential_columns_are_joint_error_derivatives(setting):
    """Column (joint j, sin k): d (weighted residual) / d a of the error a sin(k q_j) on
    joint j, times the prior, by central differences of the residuals."""
    _, space, values, candidates = setting
    primary = design_blocks(space, candidates, "complete", values, True, range(6))
    design = robust_design(space, candidates, values, primary, PRIOR)
    p = primary.n_parameters
    assert design.potential.shape == (120, 9, 36)
    problem = CalibrationProblem(space, candidates)
    step = 1e-7
    for j, k, kind in ((1, 2, "sin"), (4, 1, "cos"), (5, 3, "sin")):
        function = np.sin if kind == "sin" else np.cos
        column = design.names.index(f"~q{j + 1}_{kind}{k}") - p

        def residual(amplitude, j=j, k=k, function=function):
            moved = candidates.joints.copy()
            moved[:, j] += amplitude * function(k * candidates.joints[:, j])
            return CalibrationProblem(space, replace(candidates, joints=moved)).weighted(
                values)[0]

        numeric = (residual(step) - residual(-step)) / (2 * step) * PRIOR
        np.testing.assert_allclose(design.potential[:, :, column].ravel(), numeric,
                                   rtol=1e-5, atol=1e-6 * np.abs(numeric).max())
    del problem


def brute_force_value(design, rows):
    blocks = design.blocks
    flat = blocks[rows].reshape(-1, blocks.shape[2])
    task = np.mean([b.T @ b for b in blocks], axis=0)
    return float(np.trace(np.linalg.inv(design.prior + flat.T @ flat) @ task))


def test_robust_exchange_against_the_definition_and_all_single_swaps(setting):
    _, space, values, candidates = setting
    small = candidates.subset(range(40))
    primary = design_blocks(space, small, "complete", values, True, range(6))
    design = robust_design(space, small, values, primary, PRIOR)
    start = list(range(0, 40, 2))[:12] + [1, 3, 5, 7, 9, 11, 13, 15]
    start = sorted(start)
    assert robust_value(design, start) == pytest.approx(brute_force_value(design, start))
    rows, value, swaps = robust_exchange(design, start)
    assert swaps > 0 and len(rows) == len(start) == len(set(rows))
    assert value == pytest.approx(brute_force_value(design, rows), rel=1e-9)
    assert value < brute_force_value(design, start)
    outside = [i for i in range(40) if i not in rows]
    best_swap = min(brute_force_value(design, sorted([*rows[:k], i, *rows[k + 1:]]))
                    for k in range(len(rows)) for i in outside)
    assert best_swap >= value * (1 - 1e-9)  # no single swap improves: swap-optimal


def test_the_robust_refinement_runs_with_compliance_and_not_without(setting):
    _, space, values, candidates = setting
    geometric = SelectionSettings(count=20, model="complete")
    compliant = SelectionSettings(count=20, model="complete", compliance="all")
    assert geometric.robust_prior_rad == 0.0 and compliant.robust_prior_rad == ROBUST_PRIOR_RAD
    assert replace(compliant, joint_error_prior_rad=0.0).robust_prior_rad == 0.0
    with pytest.raises(InvalidOption, match="`joint_error_prior_rad`"):
        SelectionSettings(count=20, joint_error_prior_rad=-1.0)
    plain = select_poses(space, candidates, replace(compliant, joint_error_prior_rad=0.0),
                         values, True)
    refined = select_poses(space, candidates, compliant, values, True)
    assert plain.robust is None and "robust" not in plain.seconds
    assert refined.robust["swaps"] > 0 and refined.seconds["robust"] > 0
    assert refined.robust["criterion_after"] < refined.robust["criterion_before"]
    assert refined.run.history[-1].step == "robust"
    assert refined.run.rows != plain.run.rows
    assert "c2" in refined.design.names and "~q2_sin1" not in refined.design.names
    design = robust_design(space, candidates, values, refined.design, ROBUST_PRIOR_RAD)
    assert refined.robust["criterion_after"] == pytest.approx(
        robust_value(design, refined.run.rows), rel=1e-9)


def test_robust_exchange_never_takes_a_pose_twice(setting):
    """Three poses of a set of 60 ten times as informative as the rest, the candidates
    outside a hundred times less: taking a strong pose twice would lower the criterion most
    (the exchange without its guard takes 6 duplicates), but a pose is measured once."""
    from calibkit.selection.design import DesignBlocks
    from calibkit.selection.robust import RobustDesign

    _, space, values, candidates = setting
    primary = design_blocks(space, candidates, "complete", values, True, range(6))
    design = robust_design(space, candidates, values, primary, PRIOR)
    scale = np.ones(120)
    scale[[0, 1, 2]] = 10.0
    scale[60:] = 0.01
    strong = RobustDesign(DesignBlocks(primary.blocks * scale[:, None, None], primary.names),
                          design.potential * scale[:, None, None], design.names)
    rows, value, _ = robust_exchange(strong, list(range(60)))
    assert len(set(rows)) == 60 and {0, 1, 2} <= set(rows)
    assert value == pytest.approx(brute_force_value(strong, rows), rel=1e-9)


def test_position_selection_with_compliance_places_the_markers_after_the_compliances():
    """ck.select_poses and identifiability with markers and compliance: the markers go to
    their own rows (after c1..cN), not from the chain's end (a ValueError traceback in
    `select --measure position --compliance all` and `identifiability` before)."""
    import calibkit as ck
    from calibkit.api.poses import space_with_markers
    from calibkit.identification.compliance import ComplianceOptions

    robot = irb120_robot()
    markers = [(0.01, 0.02, 0.05), (-0.03, 0.0, 0.04)]
    options = ComplianceOptions("all", ComplianceSetup.from_mm(0.5, (0.0, 0.0, 0.0)))
    space, vector = space_with_markers(robot, MeasurementKind.POSITION, markers,
                                       compliance=options)
    np.testing.assert_array_equal(space.marker_offsets(vector), markers)
    np.testing.assert_array_equal(vector[space.n_chain:space.marker_start], 0.0)
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = np.random.default_rng(3).uniform(0.9 * lower, 0.9 * upper, (60, 6))
    chosen = ck.select_poses(robot, joints, ck.SelectionSettings(20, compliance="all"),
                             kind=ck.MeasurementKind.POSITION, markers_m=markers,
                             compliance=options)
    assert len(set(chosen.run.rows)) == 20
    assert {"c2", "c3", "marker2_x"} <= set(chosen.design.names)


def test_the_robust_exchange_keeps_a_pose_the_others_cannot_replace(tmp_path, capsys):
    """Nine UR5 poses measured at one point with compliance (27 equations for 25 unknowns):
    removing some of them leaves the information singular, and the robust refinement's
    update raised numpy's "Singular matrix" traceback (exit 1). Such a pose is not swapped
    out; the selection ends normally."""
    from calibkit.cli import main

    candidates = tmp_path / "c.csv"
    assert main(["candidates", "--robot", "ur5", "--count", "40", "--out",
                 str(candidates)]) == 0
    status = main(["select", "--robot", "ur5", "--candidates", str(candidates), "--measure",
                   "position", "--compliance", "all", "--count", "9", "--method",
                   "modified-detmax", "--out", str(tmp_path / "s.csv")])
    err = capsys.readouterr().err
    assert status == 0, err
    assert len((tmp_path / "s.csv").read_text().splitlines()) == 10


def test_the_selections_compliance_joints_come_from_one_place():
    """`settings` and `compliance` naming different joints is an InputError (the
    `compliance` joints had been taken silently), and joints from `settings` alone design
    for no payload with a warning (review r223 api L2)."""
    import warnings

    import calibkit as ck
    from calibkit import CalibkitWarning
    from calibkit.errors import InputError
    from calibkit.identification.compliance import ComplianceOptions

    robot = irb120_robot()
    lower, upper = robot.chain.joints.sampling_bounds()
    joints = np.random.default_rng(3).uniform(0.9 * lower, 0.9 * upper, (60, 6))
    options = ComplianceOptions("all", ComplianceSetup.from_mm(0.5, (0.0, 0.0, 0.0)))
    with pytest.raises(InputError, match="different compliance joints"):
        ck.select_poses(robot, joints, ck.SelectionSettings(20, compliance=(2, 3)),
                        compliance=options)
    # the same joints said twice ("all" and every joint) are one source
    same = ck.select_poses(robot, joints, ck.SelectionSettings(
        20, compliance=(1, 2, 3, 4, 5, 6)), compliance=options)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", CalibkitWarning)
        alone = ck.select_poses(robot, joints, ck.SelectionSettings(20, compliance="all"))
    assert [w for w in caught if "with no payload" in str(w.message)]
    assert {"c2", "c3"} <= set(alone.design.names) and {"c2", "c3"} <= set(same.design.names)
