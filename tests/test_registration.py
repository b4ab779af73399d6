"""Registration of the tracker frame from reference guides (Table 6.2)."""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from calibkit.cli import main
from calibkit.errors import CalibkitWarning, InputError
from calibkit.registration import TABLE_6_2_GUIDES_MM, register, rigid_fit
from calibkit.units import mm_to_m

SIGMA_M = 0.02e-3


def guides_m():
    return {k: np.array(v) / 1000 for k, v in TABLE_6_2_GUIDES_MM.items()}


def test_recovers_a_known_transform_to_the_noise_limit():
    """With n = 4 points and 6 unknowns, the registered frame predicts the guide points with a
    mean squared error of 6/n sigma^2 and leaves residuals of (3n - 6)/n sigma^2 per point."""
    rng = np.random.default_rng(50)
    nominal = guides_m()
    prediction, residual = [], []
    for _ in range(1000):
        rotation = Rotation.from_rotvec(rng.normal(0, 1.0, 3)).as_matrix()
        translation = rng.normal(0, 3.0, 3)
        # tracker coordinates of the guides: p_t = R^T (p_r - t), plus noise
        measured = {k: rotation.T @ (p - translation) + rng.normal(0, SIGMA_M, 3)
                    for k, p in nominal.items()}
        fit = register(measured, nominal)
        truth = pin.SE3(rotation, translation)
        errors = [fit.robot_T_tracker.act(rotation.T @ (p - translation)) - truth.act(
            rotation.T @ (p - translation)) for p in nominal.values()]
        prediction.append(np.mean(np.sum(np.square(errors), axis=1)))
        residual.append(np.mean(np.sum(fit.residuals ** 2, axis=1)))
    assert np.mean(prediction) / SIGMA_M ** 2 == pytest.approx(6 / 4, rel=0.1)
    assert np.mean(residual) / SIGMA_M ** 2 == pytest.approx((12 - 6) / 4, rel=0.1)


def test_rejects_two_points_and_collinear_points():
    nominal = guides_m()
    with pytest.raises(InputError, match="at least 3"):
        register({k: nominal[k] for k in ("Pr1", "Pr2")}, nominal)
    line = {"a": np.zeros(3), "b": np.array([1.0, 0, 0]), "c": np.array([2.0, 0, 0])}
    with pytest.raises(InputError, match="collinear"):
        register(line, line)


@pytest.mark.parametrize("off_um, refused", [(0.5, True), (5.0, False)])
def test_guides_a_micrometre_off_one_line_are_collinear(tmp_path, capsys, off_um, refused):
    """Three guides 1 m apart, the middle one off their line by off_um: the centred points'
    second singular value is sqrt(2/3) off_um (0.41 um, 4.1 um). Below 1 um the rotation
    about the line is set by the noise: refused as collinear (exit 2, one line naming the
    file); 5 um off is a frame (the same points both ways: the identity, to rounding), with
    the warning that the points lie nearly on a line."""
    points = {"a": np.zeros(3), "b": np.array([1.0, off_um * 1e-6, 0.0]),
              "c": np.array([2.0, 0.0, 0.0])}
    assert np.linalg.svd(np.array(list(points.values())) - points["b"] / 3 - [1.0, 0, 0],
                         compute_uv=False)[1] == pytest.approx(np.sqrt(2 / 3) * off_um * 1e-6)
    files = {}
    for name in ("guides", "nominal"):
        files[name] = tmp_path / f"{name}.csv"
        files[name].write_text("point,x,y,z\n" + "".join(
            f"{k},{','.join(repr(float(v)) for v in 1e3 * p)}\n" for k, p in points.items()))
    arguments = ["register", "--guides", str(files["guides"]), "--nominal",
                 str(files["nominal"]), "--out", str(tmp_path / "frame.json")]
    if refused:
        with pytest.raises(InputError, match="collinear") as caught:
            register(points, points, source="guides.csv")
        assert caught.value.file == "guides.csv"
        assert main(arguments) == 2
        err = capsys.readouterr().err
        assert "collinear" in err and "guides.csv" in err and err.count("\n") == 1
        assert not (tmp_path / "frame.json").exists()
    else:
        with pytest.warns(CalibkitWarning, match="nearly on a line"):
            frame = register(points, points).robot_T_tracker
        np.testing.assert_allclose(frame.rotation, np.eye(3), atol=1e-9)
        np.testing.assert_allclose(frame.translation, 0.0, atol=1e-9)
        assert main(arguments) == 0
        assert "nearly on a line" in capsys.readouterr().err


def test_rejects_degenerate_nominal_points_and_a_fit_that_pairs_nothing():
    """The nominal set needs 3 non-collinear points too (four coincident ones registered with
    an identity rotation and 400 mm residuals, exit 0); guides measured in metres, read as
    mm, leave residuals the size of the points' spread: named as a units or naming mistake.
    A point name is shown escaped (a NUL reached the terminal)."""
    measured = guides_m()
    coincident = {name: np.zeros(3) for name in measured}
    with pytest.raises(InputError, match="collinear") as caught:
        register(measured, coincident, nominal_source="nom.csv")
    assert caught.value.file == "nom.csv"
    in_metres = {name: point / 1000 for name, point in measured.items()}
    with pytest.raises(InputError, match=r"are both sets in mm, and do the point names pair"):
        register(in_metres, guides_m())
    # the share is where it says: 5 % of the spread passes, 15 % does not
    nominal = guides_m()
    names, targets = list(nominal), np.array(list(nominal.values()))
    spread = np.sqrt(np.mean(np.sum((targets - targets.mean(axis=0)) ** 2, axis=1)))
    noise = np.random.default_rng(7).normal(size=targets.shape)
    for share, passes in ((0.05, True), (0.15, False)):
        for _ in range(30):  # scale the noise until the best fit leaves that share
            points = targets + noise
            frame = rigid_fit(points, targets)
            left = targets - (points @ frame.rotation.T + frame.translation)
            noise *= share * spread / np.sqrt(np.mean(np.sum(left ** 2, axis=1)))
        noisy = dict(zip(names, targets + noise))
        if passes:  # millimetres off: each point is warned of
            with pytest.warns(CalibkitWarning, match="misses its nominal position"):
                fitted = register(noisy, nominal)
            assert fitted.rms_m == pytest.approx(share * spread, rel=1e-6)
        else:
            with pytest.raises(InputError, match="15% of their spread"):
                register(noisy, nominal)
    with pytest.raises(InputError, match=r"point '\\x00Pr1' has no nominal position"):
        register({"\x00Pr1": np.zeros(3), **measured}, guides_m())


def test_register_command(tmp_path, capsys):
    guides = tmp_path / "guides.csv"
    rotation = Rotation.from_euler("z", 30, degrees=True).as_matrix()
    lines = ["point,x,y,z"]
    for name, p in TABLE_6_2_GUIDES_MM.items():
        tracker = rotation.T @ (np.array(p) - [1000.0, 2000.0, 0.0])
        if name == "Pr3":
            tracker = tracker + [0.5, 0, 0]  # a guide knocked by 0.5 mm
        lines.append(f"{name}," + ",".join(repr(float(v)) for v in tracker))
    guides.write_text("\n".join(lines) + "\n")
    out = tmp_path / "frame.json"
    assert main(["register", "--guides", str(guides), "--out", str(out)]) == 0
    err = capsys.readouterr().err
    assert "warning: point Pr3" in err
    document = json.loads(out.read_text())
    np.testing.assert_allclose(document["robot_T_tracker"]["translation_mm"],
                               [1000, 2000, 0], atol=0.5)
    guides.write_text("point,x,y,z\nPr1,0,0,0\nPr2,1,0,0\n")
    assert main(["register", "--guides", str(guides), "--out", str(tmp_path / "x.json")]) == 2
    err = capsys.readouterr().err
    assert "at least 3 non-collinear" in err and err.count("\n") == 1
    assert not (tmp_path / "x.json").exists()


def test_register_gives_a_levelled_trackers_gravity_in_the_base_frame(tmp_path, capsys):
    """A tracker turned 30 deg about the vertical and tilted 2 mrad about x from the robot's
    base: frame.json holds gravity's direction in the base frame for a levelled tracker,
    R (0, 0, -1) with R the true rotation, and the command prints it as the --gravity of a
    compliance calibration; a tracker turned about the vertical alone (the base level with
    it) prints nothing more."""
    for tilt_mrad in (2.0, 0.0):
        rotation = Rotation.from_euler("zx", [30.0, np.degrees(tilt_mrad * 1e-3)],
                                       degrees=True).as_matrix()
        guides = tmp_path / f"guides{tilt_mrad}.csv"
        guides.write_text("point,x,y,z\n" + "".join(
            f"{name}," + ",".join(repr(float(v)) for v in
                                  rotation.T @ (np.array(p) - [1000.0, 2000.0, 0.0])) + "\n"
            for name, p in TABLE_6_2_GUIDES_MM.items()))
        out = tmp_path / f"frame{tilt_mrad}.json"
        assert main(["register", "--guides", str(guides), "--out", str(out)]) == 0
        printed = capsys.readouterr().out
        document = json.loads(out.read_text())
        expected = rotation @ [0.0, 0.0, -1.0]
        np.testing.assert_allclose(document["gravity_direction_base_if_tracker_level"],
                                   expected, atol=1e-9)
        assert document["base_tilt_from_level_tracker_mrad"] == pytest.approx(tilt_mrad,
                                                                              abs=1e-6)
        down = ",".join(f"{v:.6f}" for v in np.round(expected, 6) + 0.0)
        if tilt_mrad:
            assert (f"the robot's base is tilted 2 mrad from it: calibrate compliances with "
                    f"--gravity {down} (or --gravity level with this registration)") \
                in printed
        else:
            assert "--gravity" not in printed


def test_a_registration_file_whose_copies_disagree_is_refused(tmp_path):
    """calibkit reads robot_T_tracker's rotation and translation; an edited quaternion or an
    edited inverse (tracker_T_robot) describes another frame and would be ignored (it was):
    refused, naming the copy; the file as written reads back the frame, and without its
    copies too."""
    from calibkit.io.json_files import json_text
    from calibkit.io.registration_json import read_registration, registration_document

    frame = pin.SE3(Rotation.from_euler("xyz", [0.3, -0.2, 1.1]).as_matrix(),
                    np.array([1.2, -0.4, 0.3]))
    measured = {k: frame.actInv(v) for k, v in guides_m().items()}
    document = registration_document(register(measured, guides_m()), 0.1)
    path = tmp_path / "frame.json"
    path.write_text(json_text(document))
    assert read_registration(path).isApprox(frame, 1e-9)
    bare = {"robot_T_tracker": {k: document["robot_T_tracker"][k]
                                for k in ("rotation", "translation_mm")}}
    path.write_text(json_text(bare))
    assert read_registration(path).isApprox(frame, 1e-9)
    turned = json.loads(json_text(document))
    turned["robot_T_tracker"]["quaternion_wxyz"] = [1.0, 0.0, 0.0, 0.0]
    moved = json.loads(json_text(document))
    moved["tracker_T_robot"]["translation_mm"][0] += 1.0  # 1 mm
    for edited, name in ((turned, "robot_T_tracker.quaternion_wxyz"),
                         (moved, "tracker_T_robot")):
        path.write_text(json_text(edited))
        with pytest.raises(InputError, match=f"frame.json: {name} describes another frame"):
            read_registration(path)


def test_base_offset_reproduces_the_frame(tmp_path, irb6600):
    """The JSON's base_offset, given as --set, places the robot where the tracker sees it."""
    from calibkit.model.parametric import ParametricModel

    rng = np.random.default_rng(51)
    rotation = Rotation.from_rotvec([0.05, -0.1, 2.0]).as_matrix()
    translation = np.array([2.5, -1.0, 0.3])  # robot origin in the tracker frame, m
    lines = ["point,x,y,z"]
    for name, p in TABLE_6_2_GUIDES_MM.items():
        tracker = rotation @ (np.array(p) / 1000) + translation + rng.normal(0, 1e-8, 3)
        lines.append(f"{name}," + ",".join(repr(float(v * 1000)) for v in tracker))
    (tmp_path / "guides.csv").write_text("\n".join(lines) + "\n")
    assert main(["register", "--guides", str(tmp_path / "guides.csv"),
                 "--out", str(tmp_path / "frame.json")]) == 0
    offset = json.loads((tmp_path / "frame.json").read_text())["base_offset"]
    values = irb6600.chain.table.nominal().copy()
    for text in offset["set"]:
        name, value = text.split("=")
        k = irb6600.chain.table.index(name)
        values[k] = float(value) / (1000 if irb6600.chain.table[k].is_length else 1)
    q = np.array([0.3, 0.2, -0.4, 0.5, 0.6, 0.7])
    in_tracker = ParametricModel(irb6600.chain, values).fk(q)
    in_robot = ParametricModel(irb6600.chain).fk(q)
    np.testing.assert_allclose(in_tracker.translation, rotation @ in_robot.translation
                               + translation, atol=1e-7)


def _layout_spread(nominal_m: np.ndarray, noise_m: float, draws: int, seed: int) -> float:
    """The rotation error's standard deviation about its worst axis over ``draws`` noisy
    measurements of ``nominal_m`` (Monte Carlo: the covariance of the fitted rotation)."""
    rng = np.random.default_rng(seed)
    errors = []
    for _ in range(draws):
        measured = nominal_m + rng.normal(0.0, noise_m, nominal_m.shape)
        fitted = rigid_fit(measured, nominal_m)
        errors.append(pin.log3(fitted.rotation))
    return float(np.sqrt(np.linalg.eigvalsh(np.cov(np.array(errors).T))[-1]))


def test_a_layout_that_leaves_the_rotation_loose_is_warned_of(tmp_path, capsys):
    """Three points 2 mm off a 1 m line fixed the frame's rotation to a few mrad (15 mm at the
    robot's origin) with a residual RMS of 0.002 mm and no word. The rotation's standard
    error about its worst axis (from the points' layout and the residuals' noise) is the
    spread of the fitted rotation over noise draws, and above 0.1 mrad it is warned of;
    the Table 6.2 square is not."""
    import warnings

    from calibkit.registration import fit_rotation_std_rad

    line = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.002], [0.5, 0.002, 0.0]])
    square = mm_to_m(np.array(list(TABLE_6_2_GUIDES_MM.values())))
    for points, seed in ((line, 1), (square, 2)):
        np.testing.assert_allclose(fit_rotation_std_rad(points, 1e-5),
                                   _layout_spread(points, 1e-5, 4000, seed), rtol=0.08)
    rng = np.random.default_rng(7)
    measured = {f"P{k}": p + rng.normal(0.0, 1e-5, 3) for k, p in enumerate(line)}
    with pytest.warns(CalibkitWarning, match=r"the reference points fix the frame's rotation "
                                             r"to [\d.]+ mrad only"):
        loose = register(measured, {f"P{k}": p for k, p in enumerate(line)})
    assert loose.rotation_std_rad > 1e-3
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        tight = register({n: p + rng.normal(0.0, 1e-5, 3) for n, p in
                          zip(TABLE_6_2_GUIDES_MM, square)},
                         dict(zip(TABLE_6_2_GUIDES_MM, square)))
    assert tight.rotation_std_rad < 1e-4 and tight.layout_warning is None
    # a good layout with noisy points is no layout to warn of: the guides at 0.05 mm (the
    # rotation's standard error 0.09 mrad, the noise estimate of 6 degrees of freedom
    # scattering past 0.1 mrad in a quarter of the draws) never warn; the noise estimate
    # itself is right on average (its mean square is the noise's)
    from calibkit.registration import point_noise_m

    estimates = []
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        for _ in range(300):
            noisy = register({n: p + rng.normal(0.0, 5e-5, 3) for n, p in
                              zip(TABLE_6_2_GUIDES_MM, square)},
                             dict(zip(TABLE_6_2_GUIDES_MM, square)),
                             warn_mm=1.0)  # a residual past 0.1 mm at this noise is named
            estimates.append(point_noise_m(noisy.residuals))
    assert np.sqrt(np.mean(np.square(estimates))) == pytest.approx(5e-5, rel=0.05)
    guides = tmp_path / "line.csv"
    guides.write_text("point,x,y,z\n" + "".join(
        f"{k},{','.join(f'{v * 1e3:.6f}' for v in p)}\n" for k, p in measured.items()))
    nominal = tmp_path / "line_nominal.csv"
    nominal.write_text("point,x,y,z\n" + "".join(
        f"P{k},{','.join(f'{v * 1e3:.6f}' for v in p)}\n" for k, p in enumerate(line)))
    status = main(["register", "--guides", str(guides), "--nominal", str(nominal), "--out",
                   str(tmp_path / "frame.json")])
    err = capsys.readouterr().err
    assert status == 0, err
    assert err.startswith("warning: the reference points fix the frame's "
                                          "rotation") and err.count("\n") == 1
    document = json.loads((tmp_path / "frame.json").read_text())
    assert document["rotation_std_mrad"] == pytest.approx(1e3 * loose.rotation_std_rad,
                                                          rel=0.3)


def test_register_warns_of_a_point_off_its_nominal_position_as_the_command_does(tmp_path,
                                                                               capsys):
    """ck.register gave no warning for a guide 0.5 mm off its nominal position, which only the
    command named (review r223 M5): it warns of each point whose residual is longer than
    ``warn_mm`` (0.1 mm), the residuals those of scipy's own rigid fit here, and the command
    prints each line once (not its own line beside the library's)."""
    frame = pin.SE3(Rotation.from_euler("zyx", [30, -5, 2], degrees=True).as_matrix(),
                    np.array([1.2, 2.5, -0.3]))
    nominal = guides_m()
    measured = {n: frame.actInv(p) for n, p in nominal.items()}
    measured["Pr3"] = measured["Pr3"] + [5e-4, 0.0, 0.0]
    names = list(nominal)
    tracker = np.array([measured[n] for n in names])
    robot = np.array([nominal[n] for n in names])
    rotation, _ = Rotation.align_vectors(robot - robot.mean(axis=0),
                                         tracker - tracker.mean(axis=0))
    residual = robot - (rotation.apply(tracker - tracker.mean(axis=0)) + robot.mean(axis=0))
    lengths_mm = 1e3 * np.linalg.norm(residual, axis=1)
    assert lengths_mm[names.index("Pr3")] > 0.3 and min(lengths_mm) < 0.1  # both kinds
    for warn_mm in (0.1, 0.2):
        with pytest.warns(CalibkitWarning) as caught:
            register(measured, nominal, warn_mm=warn_mm)
        assert [str(w.message) for w in caught] == [
            f"point {n} misses its nominal position by {length:.3f} mm (> {warn_mm:g} mm, "
            "`warn_mm`): check its measurement and its nominal position, or leave it out"
            for n, length in zip(names, lengths_mm) if length > warn_mm]
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        register(measured, nominal, warn_mm=1.0)  # none beyond 1 mm
    guides = tmp_path / "guides.csv"
    guides.write_text("point,x,y,z\n" + "".join(
        f"{n},{','.join(repr(float(v)) for v in measured[n] * 1e3)}\n" for n in names))
    assert main(["register", "--guides", str(guides), "--out", str(tmp_path / "r.json")]) == 0
    err = capsys.readouterr().err
    assert err.count("warning: point Pr3 misses its nominal position by") == 1
    assert f"Pr3 misses its nominal position by {lengths_mm[2]:.3f} mm (> 0.1 mm, --warn-mm)" \
        in err
    assert json.loads((tmp_path / "r.json").read_text())["warnings"] == [
        n for n, length in zip(names, lengths_mm) if length > 0.1]
    assert main(["register", "--guides", str(guides), "--warn-mm", "1", "--out",
                 str(tmp_path / "r1.json")]) == 0
    assert "misses its nominal position" not in capsys.readouterr().err


def test_write_registration_is_what_the_command_writes_and_reads_back(tmp_path):
    """A registration made in Python is written as `calibkit register` writes it (no Python
    way before): read_registration gives its frame back, and the command writes the same
    text through it."""
    import calibkit as ck

    frame = pin.SE3(Rotation.from_euler("zyx", [30, -5, 2], degrees=True).as_matrix(),
                    np.array([1.2, 2.5, -0.3]))
    nominal = guides_m()
    registration = ck.register({n: frame.actInv(p) for n, p in nominal.items()}, nominal)
    path = tmp_path / "frame.json"
    document = ck.write_registration(path, registration, warn_mm=0.1)
    read = ck.read_registration(path)
    np.testing.assert_allclose(read.homogeneous, registration.robot_T_tracker.homogeneous,
                               rtol=0, atol=1e-12)
    assert json.loads(path.read_text()) == json.loads(json.dumps(document))
    guides = tmp_path / "guides.csv"
    guides.write_text("point,x,y,z\n" + "".join(
        f"{n},{','.join(repr(float(v)) for v in frame.actInv(p) * 1e3)}\n"
        for n, p in nominal.items()))
    assert main(["register", "--guides", str(guides), "--out", str(tmp_path / "cli.json")]) == 0
    written = ck.read_points(guides)
    again = ck.write_registration(tmp_path / "api.json", ck.register(written, nominal))
    assert (tmp_path / "cli.json").read_text() == (tmp_path / "api.json").read_text()
    assert again["warn_mm"] == 0.1
    with pytest.raises(ck.InputError, match="`path` .* is one of the input files"):
        ck.write_registration(path, registration, protected=[path])
