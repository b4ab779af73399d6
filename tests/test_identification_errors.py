"""Identification's errors: specific classes with their data, messages in the library's words
(backticked API names) and the command line's flags in its one error line."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.errors import InvalidOption, NoConvergence, RankDeficient
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.io.measurements_csv import format_measurements
from calibkit.workflows.calibrate import calibrate
from tests.helpers import pose_data, random_joints, shared_data_missing, table_5_1_robot


@pytest.fixture(scope="module")
def data(irb6600):
    space = ParameterSpace.build(irb6600.chain)
    rng = np.random.default_rng(70)
    return pose_data(space, table_5_1_robot(space), random_joints(irb6600.chain, 30, rng),
                     rng=rng)


def test_no_convergence_is_its_own_error_naming_the_api_options(irb6600, data):
    options = IdentifyOptions(solver=SolverSettings(solver="gauss-newton", max_iterations=1))
    with pytest.raises(NoConvergence) as caught:
        calibrate(irb6600, data, None, options, None)
    error = caught.value
    assert error.iterations == 1
    assert error.solver_message == "maximum number of iterations reached"
    assert "`max_iterations`" in str(error) and "--" not in str(error)


@pytest.mark.parametrize("make, option", [
    (lambda: SolverSettings(solver="newton"), "solver"),
    (lambda: SolverSettings(loss="cauchy"), "loss"),
    (lambda: SolverSettings(solver="gauss-newton", loss="huber"), "loss"),
    (lambda: SolverSettings(max_iterations=-1), "max_iterations"),
    (lambda: SolverSettings(ftol=-1.0), "ftol"),
    (lambda: IdentifyOptions(variance_factor="posterior"), "variance_factor"),
])
def test_bad_options_are_invalid_options(make, option):
    with pytest.raises(InvalidOption) as caught:
        make()
    assert caught.value.option == option
    assert str(caught.value).startswith(f"`{option}` must be")


def test_the_command_line_shows_flags_for_the_options(tmp_path, irb6600, data, capsys):
    path = tmp_path / "measured.csv"
    joints = data.joints.copy()
    path.write_text(format_measurements(data, irb6600.chain))
    status = main(["identify", "--robot", "irb6600", "--measurements", str(path), "--base-known",
                   "--solver", "gauss-newton", "--max-iter", "1", "--no-report",
                   "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert status == 3
    assert "raise --max-iter, loosen --ftol/--xtol" in err and "`" not in err
    # a design where joint 3 never moves: exit 3, and the line names joint 3 and --fix
    joints[:, 2] = 0.4
    still = pose_data(ParameterSpace.build(irb6600.chain), table_5_1_robot(
        ParameterSpace.build(irb6600.chain)), joints, rng=np.random.default_rng(71))
    path.write_text(format_measurements(still, irb6600.chain))
    status = main(["identify", "--robot", "irb6600", "--measurements", str(path), "--base-known",
                   "--no-report", "--out", str(tmp_path / "out2")])
    err = capsys.readouterr().err
    assert status == 3
    assert "joint 3 barely moves" in err and "--fix" in err and len(err.strip().splitlines()) == 1


def test_rank_deficient_carries_parameters_and_joints():
    error = RankDeficient("message", parameters=["a4", "d4"], joints=[3])
    assert error.parameters == ("a4", "d4") and error.joints == (3,)


def test_a_choice_is_shown_as_its_text():
    """A loss that does not go with Gauss-Newton is shown as the text it was given ('huber'),
    not as the enum member it was turned into."""
    with pytest.raises(InvalidOption) as caught:
        SolverSettings(solver="gauss-newton", loss="huber")
    assert str(caught.value).endswith("got 'huber'"), str(caught.value)


def test_another_robots_data_moving_the_arms_links_far_is_named(tmp_path):
    """The UR5 example's measurements identified as a UR10: a3 and a4 come out at the
    UR5's own 425 and 392 mm, at tens of thousands of standard errors, 189 and 180 mm from
    the UR10's: named, with the likely cause. The UR5's own calibration and the real
    TIAGo's (lengths 15 mm off, undetermined) are not."""
    import calibkit as ck

    example = Path(__file__).resolve().parents[1] / "examples" / "ur5" / "measurements.csv"
    options = ck.IdentifyOptions(model="complete")
    for name, warned in (("ur10", True), ("ur5", False)):
        robot = ck.load_robot(name)
        calibration = ck.identify(robot, ck.read_measurements(example, robot), options,
                                  warn=False)
        found = [w for w in calibration.warnings if "from the URDF's" in w]
        assert bool(found) == warned, found
        if warned:
            assert found[0].startswith("a3 = 423.2 mm, -188.8 mm from the URDF's 612 (")
            assert "a4 = 392.41 mm, -179.9 mm" in found[0] and "d2 = " in found[0]
            assert "of another robot than ur10's URDF" in found[0]
            a3 = calibration.result.space.table.index("a3")
            assert abs(calibration.values[a3] - 0.425) < 0.005  # the UR5's upper arm
            # the same data stated 10^4 times noisier (a-priori): 6.5 standard errors, which
            # such data cannot tell from noise
            data = ck.read_measurements(example, robot)
            noisy = ck.MeasurementSet(**{**vars(data),
                                         "sigma_position": data.sigma_position * 1e4})
            again = ck.identify(robot, noisy, replace(options, variance_factor="a-priori"),
                                warn=False)
            assert again.values[a3] == pytest.approx(calibration.values[a3], abs=1e-6)
            assert not [w for w in again.warnings if "from the URDF's" in w]
    tiago = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"
    if not shared_data_missing(tiago):
        robot = ck.load_robot(str(tiago / "tiago_48_schunk.urdf"), base="base_link",
                              tip="wrist_ft_tool_link")
        data = ck.read_measurements(tiago / "qualisys_2021-11-30_static_postures.csv", robot,
                                    length_unit="m", sigma_position_m=3e-4)
        calibration = ck.identify(robot, data, options, warn=False)
        assert not [w for w in calibration.warnings if "from the URDF's" in w]


def test_a_joint_zero_far_from_the_urdfs_is_named():
    """A UR10 whose joint 3 reads 0.3 rad (17 degrees) from the URDF's zero: the
    calibration finds theta3 0.3 rad off at thousands of standard errors, and says its
    zero positions may differ; 0.2 rad (under the 0.25 rad limit) is a calibration."""
    import calibkit as ck

    ur10 = ck.load_robot("ur10")
    table = ur10.chain.table
    rng = np.random.default_rng(4)
    joints = rng.uniform(-2.5, 2.5, (40, 6))
    for offset, warned in ((0.3, True), (0.2, False)):
        true = table.nominal().copy()
        true[table.index("theta3")] += offset
        data = ck.simulate_measurements(ur10, joints, true, sigma_position_m=5e-5,
                                        sigma_rotation_rad=1e-4, rng=rng)
        calibration = ck.identify(ur10, data, ck.IdentifyOptions(model="complete"),
                                  base_known=True, warn=False)
        found = [w for w in calibration.warnings if "from the URDF's" in w]
        assert bool(found) == warned, found
        if warned:
            assert found[0].startswith("theta3 = 0.3")  # and noise
            assert " rad, +0.3 rad from the URDF's 0 (" in found[0]
            assert "zero positions differ" in found[0]
