"""Arm configuration of any joint vector (closed-form branch) and ABB confdata."""

from __future__ import annotations

import math

import numpy as np
import pytest

from calibkit.kinematics.abb_confdata import (
    Confdata,
    branch_from_cfx,
    cfx_from_branch,
    confdata_of,
    quadrant,
)
from calibkit.kinematics.configuration import branch_flags, branch_of, changed_flags
from calibkit.model.parametric import ParametricModel


@pytest.fixture(scope="module")
def nominal(irb6600):
    return ParametricModel(irb6600.chain)


def test_branch_of_a_joint_vector_is_the_branch_the_closed_form_returns_it_on(irb6600,
                                                                               nominal):
    ik = irb6600.closed_form_ik
    rng = np.random.default_rng(21)
    seen = set()
    for q in rng.uniform(irb6600.chain.lower, irb6600.chain.upper, (1500, 6)):
        solutions = ik.solve(nominal.fk(q), near=q)
        same = [s.branch for s in solutions if np.allclose(s.q, q, atol=1e-7)]
        assert same == [branch_of(ik, q)]
        seen.add(same[0])
    assert seen == set(range(8))


def abb_cfx_from_frames(nominal, q) -> int:
    """ABB's table from the geometry itself (FK joint frames, not the closed form's
    formulas): wrist centre (origin of frame 5) behind axis 1 = negative x in frame 1;
    behind the lower arm = on the other side of the lower arm's line (frame 2's x axis, joint
    2 to joint 3) than at q = 0; axis 5 negative."""
    frames = nominal.joint_frames(q)
    wrist = frames[4].translation
    behind_axis1 = frames[0].actInv(wrist)[0] < 0
    home = nominal.joint_frames(np.zeros(6))
    front_side = np.sign(home[1].actInv(home[4].translation)[1])
    behind_lower_arm = np.sign(frames[1].actInv(wrist)[1]) != front_side
    return 4 * int(behind_axis1) + 2 * int(behind_lower_arm) + int(q[4] < 0)


def test_cfx_follows_abbs_table_on_random_configurations(irb6600, nominal):
    ik = irb6600.closed_form_ik
    rng = np.random.default_rng(22)
    for q in rng.uniform(irb6600.chain.lower, irb6600.chain.upper, (1500, 6)):
        confdata = confdata_of(q, branch_of(ik, q))
        assert confdata.cfx == abb_cfx_from_frames(nominal, q)
        assert branch_from_cfx(confdata.cfx) == branch_of(ik, q)


def test_confdata_of_constructed_configurations(irb6600, nominal):
    """Configurations built by hand: the calibration pose with axis 5 tilted either way, the
    arm bent back over the base (behind axis 1), the elbow folded (behind the lower arm),
    and angles of axes 1, 4, 6 in chosen quadrants, also past +-180 deg."""
    ik = irb6600.closed_form_ik
    deg = np.radians
    cases = [  # q (deg), expected [cf1, cf4, cf6, cfx]
        ([0, 0, 0, 0, 30, 0], (0, 0, 0, 0)),
        ([0, 0, 0, 0, -30, 0], (0, 0, 0, 1)),
        ([100, 0, 0, -200, 30, 300], (1, -3, 3, 0)),
        ([-10, 0, 0, 10, -30, -355], (-1, 0, -4, 1)),
        ([170, 10, 0, 95, 20, -95], (1, 1, -2, 0)),
        # joint 2 far back: the wrist centre behind axis 1 (and, with joint 3 down, behind the
        # lower arm too)
        ([0, -60, -70, 0, 30, 0], (0, 0, 0, 4)),
        ([0, -60, -110, 0, -30, 0], (0, 0, 0, 7)),
        # elbow folded past the lower arm's line: behind the lower arm
        ([0, 60, -170, 0, 30, 0], (0, 0, 0, 2)),
    ]
    for q_deg, expected in cases:
        q = deg(np.array(q_deg, dtype=float))
        confdata = confdata_of(q, branch_of(ik, q))
        assert (confdata.cf1, confdata.cf4, confdata.cf6, confdata.cfx) == expected, q_deg
        assert confdata.cfx == abb_cfx_from_frames(nominal, q)


def test_quadrants_and_cfx_round_trip():
    assert [quadrant(math.radians(a)) for a in (0, 89.9, 90.1, 179, 181, 359, -0.1, -90.1,
                                                 -270.1, -359.9)] == \
        [0, 0, 1, 1, 2, 3, -1, -2, -4, -4]
    for branch in range(8):
        assert branch_from_cfx(cfx_from_branch(branch)) == branch
    assert {cfx_from_branch(b) for b in range(8)} == set(range(8))
    with pytest.raises(ValueError):
        Confdata(0, 0, 0, 8)


def test_flags_on_the_wrist_singularity_fit_both_sides(irb6600):
    ik = irb6600.closed_form_ik
    q = np.array([0.3, 0.2, -0.5, 0.7, 0.0, -0.4])
    assert branch_flags(ik, q)[2] is None
    assert not changed_flags((0, 0, 0), branch_flags(ik, q))
    assert not changed_flags((0, 0, 1), branch_flags(ik, q))
    q[4] = 1e-3
    assert changed_flags((0, 0, 0), branch_flags(ik, q)) == ["wrist"]


@pytest.mark.parametrize("nudges", [True, False])
def test_ik_labels_each_refined_solution_with_its_own_branch(irb6600, nudges, monkeypatch):
    """On a calibrated model near the stretched arm (beyond the nominal reach) the closed
    form's clamped starts of both elbows refine to solutions whose configuration is checked:
    each label is the solution's own branch, no solution is listed twice. Without the
    nudges toward each elbow a solution that slid onto the other elbow is dropped, not
    listed under the wrong label (nor twice: a whole turn of axis 4 or 6 is another
    command)."""
    from calibkit.identification.problem import ParameterSpace
    from calibkit.kinematics.inverse import inverse_kinematics
    from tests.helpers import table_5_1_robot

    ik = irb6600.closed_form_ik
    actual = ParametricModel(irb6600.chain, table_5_1_robot(ParameterSpace.build(
        irb6600.chain)))
    psi = math.atan2(ik.d4, ik.a4)
    for d in (0.03, -0.03):
        q = np.array([0.2, 0.4, -psi + d, 0.3, 0.6, 0.2])
        if not nudges:
            monkeypatch.setattr("calibkit.kinematics.configuration.ELBOW_NUDGES_RAD", ())
        solutions = inverse_kinematics(irb6600, actual, actual.fk(q))
        assert not nudges or branch_of(ik, q) in [b for b, _ in solutions]
        for label, found in solutions:
            assert branch_of(ik, found) == label
        for i, (_, a) in enumerate(solutions):
            for _, b in solutions[i + 1:]:
                # another configuration, or the same one a whole turn of a joint away (axes
                # 4 and 6 span more than a turn: other commands, listed since 0.2.21)
                assert np.abs(np.angle(np.exp(1j * (a - b)))).max() > 1e-6 \
                    or np.abs(a - b).max() > np.pi
