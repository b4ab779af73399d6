"""Review r224 (hostile) F4, F6, F7, F9 and F10's API items: the data a script or a file hands
to a fit are checked as the other entry points check them. Degrees given to ``identify``
(F4), a marker column that copies another (F6: the standard errors shrink by sqrt(copies),
measured here), ``from_arrays``' arguments (F7), a marker numbered 0 (F9), the SI noise
fields, ``jobs``, ``from_mm`` in metres, a marker 1e308 away and a second header (F10)."""

from __future__ import annotations

import csv
import dataclasses
import re
import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit import CalibkitWarning
from calibkit.errors import InputError, InvalidOption
from calibkit.identification.identify import IdentifyOptions
from calibkit.identification.identify import identify as identify_chain
from calibkit.io.marker_copies import copied_markers
from calibkit.simulation.parallel import checked_jobs

MARKERS_M = ((0.1, 0.0, 0.05), (0.0, 0.1, 0.05))


@pytest.fixture(scope="module")
def ur5_data():
    robot = ck.load_robot("ur5")
    rng = np.random.default_rng(3)
    joints = rng.uniform(0.8 * robot.chain.lower, 0.8 * robot.chain.upper, (40, 6))
    data = ck.simulate_measurements(robot, joints, kind="position", markers_m=MARKERS_M,
                                    sigma_position_m=2e-5, rng=rng)
    return robot, data


@pytest.fixture(scope="module")
def irb_data():
    robot = ck.load_robot("irb6600")
    rng = np.random.default_rng(0)
    joints = rng.uniform(0.7 * robot.chain.lower, 0.7 * robot.chain.upper, (30, 6))
    data = ck.simulate_measurements(robot, joints, sigma_position_m=2e-5,
                                    sigma_rotation_rad=1e-4, rng=rng)
    return robot, joints, data


def _first_outside(robot, joints):
    """(row, joint) of the first value (row by row) beyond the limits widened by 5 % of the
    range: worked out here from the limits, not by calibkit's rule."""
    lower, upper = robot.chain.lower, robot.chain.upper
    margin = 0.05 * (upper - lower)
    outside = (joints < lower - margin) | (joints > upper + margin)
    i, k = np.argwhere(outside)[0]
    return int(i), int(k), int(outside.sum())


# F4 ----------------------------------------------------------------------------------------

def test_identify_refuses_degrees_given_as_radians(irb_data):
    robot, joints, data = irb_data
    degrees = np.degrees(joints)
    i, k, count = _first_outside(robot, degrees)
    arrays = ck.MeasurementSet.from_arrays(degrees, data.positions[:, 0], data.rotations)
    expected = (f"`measurements` (arrays) row {i + 1}, q{k + 1}: {degrees[i, k]:g} rad is "
                f"outside the joint's limits")
    with pytest.raises(InputError, match=re.escape(expected)) as raised:
        ck.identify(robot, arrays, base_known=True, warn=False)
    assert f"{count} value(s) in all); are these degrees?" in str(raised.value)
    assert "(`check_joint_limits=False` accepts them)" in str(raised.value)
    with pytest.raises(InputError, match=re.escape(expected)):
        ck.calibrate(robot, arrays, 20, base_known=True, warn=False)
    # the escape: the fit runs (and fails as a fit, far from any irb6600)
    with pytest.raises(ck.NumericalError):
        ck.identify(robot, arrays, base_known=True, warn=False, check_joint_limits=False)
    with pytest.raises(InvalidOption, match="`check_joint_limits` must be True or False"):
        ck.identify(robot, arrays, base_known=True, check_joint_limits="no")


def test_held_out_data_in_degrees_are_refused_too(irb_data, tmp_path):
    robot, joints, data = irb_data
    good = ck.MeasurementSet.from_arrays(joints, data.positions[:, 0], data.rotations)
    held = ck.MeasurementSet.from_arrays(np.degrees(joints[:10]), data.positions[:10, 0],
                                         data.rotations[:10])
    with pytest.raises(InputError, match=r"^`validation` \(arrays\) row 1, q1: "):
        ck.identify(robot, good, base_known=True, validation=held, warn=False)
    # a file read with the check off names its line and column at the fit
    path = tmp_path / "deg.csv"
    ck.write_measurements(path, held, robot)
    read = ck.read_measurements(path, robot, check_joint_limits=False)
    i, k, _ = _first_outside(robot, read.joints)
    with pytest.raises(InputError, match=re.escape(f"{path}, line {i + 2}, column "
                                                   f"'q{k + 1}': ")):
        ck.identify(robot, good, base_known=True, validation=read, warn=False)
    calibration = ck.identify(robot, good, base_known=True, validation=read, warn=False,
                              check_joint_limits=False)
    assert calibration.validation_rms() is not None


# F6 ----------------------------------------------------------------------------------------

def _chain_std(result):
    std = np.sqrt(np.diag(result.covariance))
    return {i: s for i, s in zip(result.free, std) if i < result.space.n_chain}


@pytest.mark.parametrize("copies", [2, 3])
def test_copied_markers_shrink_the_standard_errors_by_sqrt_copies(ur5_data, copies):
    """Why copies are refused: every marker measured ``copies`` times (the rows repeated, one
    offset per copy) leaves the chain's information copies times as large (its Schur
    complement scales), so a-priori standard errors fall by sqrt(copies) exactly: measured
    through the low-level fit, which does not check."""
    robot, data = ur5_data
    data = dataclasses.replace(data, sigmas_from_file=True)
    options = IdentifyOptions(variance_factor="a-priori")
    once = _chain_std(identify_chain(robot.chain, data, options))
    copied = dataclasses.replace(data, positions=np.concatenate([data.positions] * copies, 1),
                                 marker_ids=tuple(range(1, 2 * copies + 1)))
    many = _chain_std(identify_chain(robot.chain, copied, options))
    assert sorted(once) == sorted(many) and len(once) >= 15
    ratios = np.array([once[i] / many[i] for i in once])
    assert np.allclose(ratios, np.sqrt(copies), rtol=1e-9, atol=0.0)


def _write_with_copy(source, path, original, copy):
    """``source``'s rows with columns x<copy>, y<copy>, z<copy> added, holding marker
    ``original``'s cells."""
    with open(source, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    taken = [header.index(f"{a}{original}") for a in "xyz"]
    out = [header + [f"{a}{copy}" for a in "xyz"]] + [r + [r[j] for j in taken]
                                                     for r in rows[1:]]
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(out)
    return len(rows) - 1


def test_a_file_with_a_copied_marker_column_is_refused(root, tmp_path, ur5):
    path = tmp_path / "copied.csv"
    _write_with_copy(root / "examples/ur5/measurements.csv", path, 2, 7)
    with pytest.raises(InputError) as raised:
        ck.read_measurements(path, ur5)
    text = str(raised.value)
    assert text.startswith(f"{path}: markers 2 and 7 have the same coordinates in every row "
                           "(columns x7, y7, z7 repeat x2, y2, z2): ")
    assert "sqrt(k)" in text and "(`markers`)" in text
    # choosing the markers leaves the copy out
    assert ck.read_measurements(path, ur5, markers=[1, 2, 3]).marker_ids == (1, 2, 3)


def test_markers_apart_in_one_cell_or_never_seen_are_no_copies(root, tmp_path, ur5):
    path = tmp_path / "near.csv"
    n = _write_with_copy(root / "examples/ur5/measurements.csv", path, 1, 4)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows[n][-1] = repr(float(rows[n][-1]) + 1e-6)  # 1 nm apart in the last line's z4
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    assert ck.read_measurements(path, ur5).marker_ids == (1, 2, 3, 4)
    blank = np.full((5, 2, 3), np.nan)
    blank[:, 0] = 1.0  # the second and a third marker never seen: nothing to copy
    assert copied_markers(np.concatenate([blank, np.full((5, 1, 3), np.nan)], 1)) == []
    signed = np.zeros((3, 2, 3))
    signed[:, 1] = -0.0  # -0.0 is the same coordinate as 0.0
    assert copied_markers(signed) == [(0, 1)]


def test_identify_refuses_arrays_with_a_copied_marker(ur5_data):
    robot, data = ur5_data
    positions = np.concatenate([data.positions, data.positions[:, 1:2]], axis=1)
    arrays = ck.MeasurementSet.from_arrays(data.joints, positions, marker_ids=[1, 2, 5])
    with pytest.raises(InputError, match=re.escape(
            "`measurements` (arrays): markers 2 and 5 have the same coordinates in every row "
            "(columns x5, y5, z5 repeat x2, y2, z2): ")):
        ck.identify(robot, arrays, base_known=True, warn=False)
    good = ck.MeasurementSet.from_arrays(data.joints, data.positions)
    with pytest.raises(InputError, match=r"^`validation` \(arrays\): markers 1 and 3 "):
        ck.identify(robot, good, base_known=True, warn=False,
                    validation=ck.MeasurementSet.from_arrays(
                        data.joints, np.concatenate([data.positions, data.positions[:, :1]],
                                                    axis=1)))


# F7 ----------------------------------------------------------------------------------------

def _arguments(irb_data):
    _, joints, data = irb_data
    n = len(joints)
    P, R = data.positions[:, 0], data.rotations
    return joints, P, R, n


@pytest.mark.parametrize("case", [
    "str joints", "object joints", "dict joints", "complex joints", "bool joints",
    "ragged joints", "str positions", "str rotations", "object sigma", "str sigma",
    "complex sigma", "int marker_ids", "str marker_ids", "sigma_rotation without rotations",
    "marker_ids with rotations", "marker_ids with a frame point", "marker_ids too few",
    "source not text"])
def test_from_arrays_refuses_what_is_no_such_array(irb_data, case):
    joints, P, R, n = _arguments(irb_data)
    F = ck.MeasurementSet.from_arrays
    two = np.stack([P, P + 0.1], axis=1)
    calls = {
        "str joints": ("joints", lambda: F([["a"] * 6] * n, P, R)),
        "object joints": ("joints", lambda: F(np.array([object()] * 6 * n).reshape(n, 6),
                                              P, R)),
        "dict joints": ("joints", lambda: F({"q1": joints[:, 0]}, P, R)),
        "complex joints": ("joints", lambda: F(joints + 1j, P, R)),
        "bool joints": ("joints", lambda: F(joints > 0, P, R)),
        "ragged joints": ("joints", lambda: F([[0.0] * 6, [0.0] * 5], P[:2])),
        "str positions": ("positions", lambda: F(joints, [["a"] * 3] * n, R)),
        "str rotations": ("rotations", lambda: F(joints, P, "abc")),
        "object sigma": ("sigma_position_m", lambda: F(joints, P, R,
                                                       sigma_position_m=object())),
        "str sigma": ("sigma_position_m", lambda: F(joints, P, R, sigma_position_m="0.02")),
        "complex sigma": ("sigma_rotation_rad", lambda: F(joints, P, R,
                                                          sigma_rotation_rad=1e-4 + 0j)),
        "int marker_ids": ("marker_ids", lambda: F(joints, P[:, None], marker_ids=5)),
        "str marker_ids": ("marker_ids", lambda: F(joints, two, marker_ids="12")),
        "sigma_rotation without rotations": ("sigma_rotation_rad", lambda: F(
            joints, two, sigma_rotation_rad=1e-4)),
        "marker_ids with rotations": ("marker_ids", lambda: F(joints, P, R, marker_ids=[7])),
        "marker_ids with a frame point": ("marker_ids", lambda: F(joints, P, marker_ids=[3])),
        "marker_ids too few": ("marker_ids", lambda: F(joints, two, marker_ids=[4])),
        "source not text": ("source", lambda: F(joints, P, R, source=5)),
    }
    name, call = calls[case]
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's ComplexWarning is no answer either
        with pytest.raises(InvalidOption) as raised:
            call()
    assert raised.value.option == name
    assert str(raised.value).startswith(f"`{name}` must be ")


def test_from_arrays_takes_what_it_takes(irb_data):
    joints, P, R, n = _arguments(irb_data)
    F = ck.MeasurementSet.from_arrays
    listed = F(joints.tolist(), P.tolist(), R.tolist(), sigma_position_m=[2e-5, 2e-5, 3e-5])
    assert np.array_equal(listed.joints, joints) and listed.kind is ck.MeasurementKind.POSE
    assert np.allclose(listed.sigma_position[-1], (2e-5, 2e-5, 3e-5), rtol=0.0, atol=0.0)
    two = F(np.zeros((n, 6), dtype=int), np.stack([P, P + 0.1], 1), marker_ids=np.array([3, 9]))
    assert two.marker_ids == (3, 9) and two.sigma_rotation is None
    assert two.joints.dtype == float
    assert F(joints, P[:, None], marker_ids=(4,)).marker_ids == (4,)


# F9 ----------------------------------------------------------------------------------------

def test_a_marker_column_numbered_0_is_named(root, tmp_path, ur5):
    text = (root / "examples/ur5/measurements.csv").read_text()
    header, rest = text.split("\n", 1)
    path = tmp_path / "x0.csv"
    path.write_text(header.replace("x2,y2,z2", "x0,y0,z0") + "\n" + rest)
    with pytest.raises(InputError, match=re.escape(
            f"{path}, line 1, column 'x0': markers are numbered from 1")):
        ck.read_measurements(path, ur5)


# F10 ---------------------------------------------------------------------------------------

@pytest.mark.parametrize(("position", "rotation", "named"), [
    (1e308, 1e-4, "noise_position_m"), (1e-12, 1e-4, "noise_position_m"),
    (2e-5, 1e308, "noise_rotation_rad"), (2e-5, 1e-12, "noise_rotation_rad"),
    (0.1 * (1 + 1e-12), 1e-4, "noise_position_m")])
def test_si_noise_fields_are_named_with_their_range(position, rotation, named):
    with pytest.raises(InvalidOption) as raised:
        ck.SimulationSettings(noise_position_m=position, noise_rotation_rad=rotation)
    assert raised.value.option == named
    unit = "m" if named == "noise_position_m" else "rad"
    assert f"must be a finite number >= 1e-09 and <= 0.1 ({unit})" in str(raised.value)


def test_si_noise_fields_take_their_range_and_keep_the_ratio_rule():
    for position, rotation, text in ((1e-9, 1e-9, "1e-06,1e-06"), (0.1, 0.1, "100,100"),
                                     (2e-5, 1e-4, "0.02,0.1")):
        settings = ck.SimulationSettings(noise_position_m=position,
                                         noise_rotation_rad=rotation)
        assert settings.noise == text
    # 1e-6 mm against 0.2 mrad: 2e5 apart in the file units, beyond the 1e5 the text allows
    with pytest.raises(InputError, match=r"^noise_position_m 1e-09 m and noise_rotation_rad "
                                         r"0\.0002 rad are more than 100000 times apart"):
        ck.SimulationSettings(noise_position_m=1e-9, noise_rotation_rad=2e-4)
    assert ck.SimulationSettings(noise_position_m=1e-9, noise_rotation_rad=5e-5).noise == \
        "1e-06,0.05"


def test_jobs_takes_numpy_integers_up_to_the_command_lines_cap():
    assert checked_jobs(np.int64(2)) == 2 and type(checked_jobs(np.int64(2))) is int
    assert checked_jobs(np.uint8(0)) == 0 and checked_jobs(1024) == 1024
    for wrong in (1025, 10**9, -1, True, 2.0, "2", None):
        with pytest.raises(InvalidOption, match=r"`jobs` must be an integer from 0 to 1024 "):
            checked_jobs(wrong)
    with pytest.raises(InvalidOption, match="`jobs` must be an integer from 0 to 1024"):
        ck.simulate(ck.SimulationSettings(random_sets=2), jobs=10**9)


@pytest.mark.parametrize(("mass", "com_mm", "warned"), [
    (150.0, (0.0, 0.0, 0.2), True), (150.0, (0.6, 0.0, 0.799), True),
    (150.0, (0.6, 0.0, 0.8), False), (150.0, (0.0, 0.0, 200.0), False),
    (0.0, (0.0, 0.0, 0.2), False), (150.0, (0.0, 0.0, 0.0), False)])
def test_from_mm_warns_of_a_centre_of_mass_in_metres(mass, com_mm, warned):
    """Within 1 mm of the tip (|(0.6, 0, 0.799)| = 0.99940 mm, |(0.6, 0, 0.8)| = 1 mm), with
    a mass, but not at the tip, as the command line's --payload."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        setup = ck.ComplianceSetup.from_mm(mass, com_mm)
    assert np.allclose(setup.payload_com_tip_m, np.array(com_mm) / 1000, rtol=0.0,
                       atol=1e-15)
    texts = [str(w.message) for w in caught if issubclass(w.category, CalibkitWarning)]
    assert len(caught) == len(texts) == (1 if warned else 0)
    if warned:
        distance = float(np.linalg.norm(com_mm))
        assert texts[0].startswith(f"payload_com_tip_mm ({com_mm[0]:g}, {com_mm[1]:g}, "
                                   f"{com_mm[2]:g}): the payload's centre of mass is "
                                   f"{distance:.3g} mm from the tip frame")


def test_the_command_line_payload_warns_once(capsys):
    from calibkit.cli.compliance_options import compliance_setup_of

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        compliance_setup_of("150,0,0,0.2", None)
    assert caught == []  # its own line, not the library's as well
    assert capsys.readouterr().err.count("warning:") == 1


def test_a_marker_1e308_away_is_shown_as_a_distance(irb6600):
    with pytest.raises(InvalidOption) as raised:
        ck.simulate_measurements(irb6600, np.zeros((2, 6)), kind="position",
                                 markers_m=[np.array([1e305, 0.0, 0.0])])
    assert str(raised.value).endswith("got marker 1 1e+305 m away")  # not inf, not array(


@pytest.mark.parametrize("bom", [False, True])
def test_a_second_header_line_says_files_concatenated(root, tmp_path, ur5, bom):
    text = (root / "examples/ur5/measurements.csv").read_text()
    lines = text.splitlines()
    path = tmp_path / "joined.csv"
    path.write_text("\n".join(lines + [("\ufeff" if bom else "") + lines[0]] + lines[1:3])
                    + "\n", encoding="utf-8")
    after = ", after a byte order mark" if bom else ""
    with pytest.raises(InputError, match=re.escape(
            f"{path}, line {len(lines) + 1}: a second header line (the column names of line "
            f"1 again{after}): files concatenated?")):
        ck.read_measurements(path, ur5)


def test_a_cell_after_a_byte_order_mark_is_shown_without_it(tmp_path, ur5):
    path = tmp_path / "bom.csv"
    path.write_text("q1,q2,q3,q4,q5,q6,x,y,z\n0,0,0,0,0,0,1,2,3\n\ufeffabc,0,0,0,0,0,1,2,3\n",
                    encoding="utf-8")
    with pytest.raises(InputError) as raised:
        ck.read_measurements(path, ur5)
    assert str(raised.value).endswith("got 'abc' (after a byte order mark)")
    assert "\\ufeff" not in str(raised.value) and "\ufeff" not in str(raised.value)
