"""Identification's errors: specific classes with their data, messages in the library's words
(backticked API names) and the command line's flags in its one error line."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.cli import main
from calibkit.errors import InvalidOption, NoConvergence, RankDeficient
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.problem import ParameterSpace
from calibkit.identification.solvers import SolverSettings
from calibkit.io.measurements_csv import format_measurements
from calibkit.workflows.calibrate import calibrate
from tests.helpers import pose_data, random_joints, table_5_1_robot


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
