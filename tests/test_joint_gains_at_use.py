"""Joint gains at use (since 0.2.26): a calibration that identified the joints' scale errors
k (joint j moves (1 + k_j) q_j for the commanded q_j) applies them in fk, ik, correct, the
predicted standard errors and the command line. Checked against a plain-Pinocchio truth (the
IRB 6600's URDF with perturbed joint origins, evaluated by Pinocchio itself at (1 + k) q),
central finite differences and `deflect`; a calibration without gains misses the truth by
millimetres where the gains are hundreds of ppm."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import calibkit as ck
from calibkit.dynamics.deflection import deflect
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import ComplianceSetup
from calibkit.io.columns import pose_cells
from calibkit.kinematics.compliant import calibrated_model
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb6600 as irb6600_module
from tests.test_cli_kinematics import read_rows, run, write

TRUE_GAINS = np.array([400e-6, -300e-6, 250e-6, 600e-6, -500e-6, 800e-6])
NOISE_M, NOISE_RAD = 2e-5, 1e-4
# the truth at held-out joints through a calibration with its gains: the fit's own error
# (predicted 14-25 um here) and no more; without them the gains' millimetres remain
WITH_GAINS_M = 1e-4
WITHOUT_GAINS_M = 1e-3


class Truth:
    """The IRB 6600 of perturbed URDF joint origins (1 mm, 1 mrad), moved by TRUE_GAINS:
    Pinocchio's own FK of that URDF at (1 + k) q."""

    def __init__(self, robot, seed: int = 0) -> None:
        rng = np.random.default_rng(seed)

        def joint(match):
            def origin(o):
                xyz = np.array([float(v) for v in o.group(1).split()]) + rng.normal(0, 1e-3, 3)
                rpy = np.array([float(v) for v in o.group(2).split()]) + rng.normal(0, 1e-3, 3)
                xyz_text, rpy_text = " ".join(map(str, xyz.tolist())), " ".join(
                    map(str, rpy.tolist()))
                return f'<origin xyz="{xyz_text}" rpy="{rpy_text}"'
            return re.sub(r'<origin xyz="([^"]*)" rpy="([^"]*)"', origin, match.group(0),
                          count=1)

        text = re.sub(r"<joint .*?</joint>", joint, robot.urdf_path.read_text(), flags=re.S)
        self.model = pin.buildModelFromXML(text)
        self.data = self.model.createData()
        self.tip = self.model.getFrameId("L")

    def pose(self, q_commanded: np.ndarray) -> pin.SE3:
        pin.framesForwardKinematics(self.model, self.data, (1.0 + TRUE_GAINS) * q_commanded)
        return self.data.oMf[self.tip].copy()


@pytest.fixture(scope="module")
def setup(tmp_path_factory):
    robot = ck.load_robot("irb6600")
    truth = Truth(robot)
    rng = np.random.default_rng(1)
    lower, upper = robot.chain.joints.sampling_bounds()
    q = rng.uniform(lower, upper, (40, 6))
    poses = [truth.pose(row) for row in q]
    positions = np.array([p.translation for p in poses]) + rng.normal(0, NOISE_M, (40, 3))
    rotations = np.array([p.rotation @ pin.exp3(rng.normal(0, NOISE_RAD, 3)) for p in poses])
    data = ck.MeasurementSet.from_arrays(q, positions, rotations, sigma_position_m=NOISE_M,
                                        sigma_rotation_rad=NOISE_RAD)
    folder = tmp_path_factory.mktemp("gains")
    runs = {}
    for gains in ("all", "none"):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ck.CalibkitWarning)
            calibration = ck.identify(robot, data, ck.IdentifyOptions(
                model="complete", joint_gains=gains), base_known=True)
            calibration.save(folder / gains)
        runs[gains] = calibration
    held_out = np.random.default_rng(2).uniform(0.9 * lower, 0.9 * upper, (12, 6))
    return {"robot": robot, "truth": truth, "runs": runs, "folder": folder, "data": data,
            "held_out": held_out,
            "saved": ck.read_calibration(folder / "all" / "parameters.csv", robot),
            "saved_none": ck.read_calibration(folder / "none" / "parameters.csv", robot)}


# the warning of a gained calibration's values used without its gains (review r226 H2)
UNGAINED = "which identified joint gains, but no `joint_gains`"


def position_misses(poses, truth, q):
    return np.array([np.linalg.norm(p.translation - truth.pose(row).translation)
                     for p, row in zip(poses, q)])


def test_saved_gains_read_back_and_fk_matches_the_truth(setup):
    """read_calibration gives the gains (ppm in the file) near the true ones, and fk with
    them lands on Pinocchio's truth at held-out joints to the fit's error; the same values
    without the gains, and a calibration without gains, miss by millimetres."""
    robot, truth, q = setup["robot"], setup["truth"], setup["held_out"]
    saved, none = setup["saved"], setup["saved_none"]
    assert none.joint_gains is None
    np.testing.assert_allclose(saved.joint_gains, TRUE_GAINS, atol=15e-6)
    np.testing.assert_array_equal(saved.joint_gains, ck.read_joint_gains(
        setup["folder"] / "all" / "parameters.csv", robot))
    np.testing.assert_array_equal(saved.joint_gains, setup["runs"]["all"].joint_gains())
    assert setup["runs"]["none"].joint_gains() is None
    with_gains = position_misses(ck.forward_kinematics(robot, q, saved.values,
                                                       joint_gains=saved.joint_gains), truth, q)
    assert with_gains.max() < WITH_GAINS_M
    with pytest.warns(ck.CalibkitWarning, match=UNGAINED):  # said, not silent
        left_out = position_misses(ck.forward_kinematics(robot, q, saved.values), truth, q)
    assert left_out.max() > WITHOUT_GAINS_M
    without = position_misses(ck.forward_kinematics(robot, q, none.values), truth, q)
    assert without.max() > WITHOUT_GAINS_M
    # Calibration.model() applies them too
    model = setup["runs"]["all"].model()
    assert position_misses([model.fk(row) for row in q], truth, q).max() < WITH_GAINS_M


def test_without_gains_fk_is_bit_identical(setup):
    """joint_gains None is the model of before: the same bits as the plain ParametricModel."""
    robot, q, values = setup["robot"], setup["held_out"], setup["saved"].values
    plain = ParametricModel(robot.chain, values)
    with pytest.warns(ck.CalibkitWarning, match=UNGAINED):
        poses = ck.forward_kinematics(robot, q, values)
    for pose, row in zip(poses, q):
        assert np.array_equal(pose.homogeneous, plain.fk(row).homogeneous)
    assert isinstance(calibrated_model(robot.chain, values, None, None), ParametricModel)


def test_ik_solutions_are_commanded_joints_the_truth_reaches(setup):
    """The IK solutions of truth poses, moved by the true gains in the truth, reach them."""
    robot, truth, q = setup["robot"], setup["truth"], setup["held_out"][:4]
    saved = setup["saved"]
    for row in q:
        target = truth.pose(row)
        solutions = ck.inverse_kinematics(robot, target, saved.values, seed=row,
                                          joint_gains=saved.joint_gains)
        assert len(solutions) == 1
        reached = truth.pose(solutions[0].q)
        assert np.linalg.norm(reached.translation - target.translation) < WITH_GAINS_M
        assert np.linalg.norm(pin.log3(reached.rotation.T @ target.rotation)) < 1e-4
        with pytest.warns(ck.CalibkitWarning, match=UNGAINED):
            plain = ck.inverse_kinematics(robot, target, saved.values, seed=row)[0]
        assert np.linalg.norm(truth.pose(plain.q).translation - target.translation) > 1e-4


def test_correct_targets_reach_the_truth(setup):
    """correct's compensated joints, given to the truth (which moves them by its gains),
    reach the targets; the nominal-controller target is the nominal FK at those joints."""
    robot, truth, q = setup["robot"], setup["truth"], setup["held_out"][:5]
    saved = setup["saved"]
    targets = [truth.pose(row) for row in q]
    corrections = ck.correct(robot, saved.values, targets, seeds=q,
                             joint_gains=saved.joint_gains, covariance=saved.covariance)
    reached = [truth.pose(c.q) for c in corrections]
    misses = [np.linalg.norm(r.translation - t.translation) for r, t in zip(reached, targets)]
    assert max(misses) < WITH_GAINS_M
    nominal = ParametricModel(robot.chain)
    for c in corrections:
        assert np.allclose(c.nominal_target.homogeneous, nominal.fk(c.q).homogeneous,
                           atol=1e-12)
    with pytest.warns(ck.CalibkitWarning, match=UNGAINED):
        plain = ck.correct(robot, saved.values, targets, seeds=q)
    assert max(np.linalg.norm(truth.pose(c.q).translation - t.translation)
               for c, t in zip(plain, targets)) > WITHOUT_GAINS_M


def central_jacobian(model, q, h=1e-6):
    columns = []
    for j in range(len(q)):
        step = np.zeros(len(q))
        step[j] = h
        columns.append(pin.log6(model.fk(q - step).actInv(model.fk(q + step))).vector / (2 * h))
    return np.column_stack(columns)


@pytest.mark.parametrize("compliant", [False, True])
def test_local_jacobian_matches_central_differences(setup, compliant):
    """The gained model's Jacobian in the commanded joints, rigid or compliant, is the
    central difference of its fk; its fk is the rigid model at deflect((1 + k) q)."""
    robot = setup["robot"]
    values = setup["saved"].values
    gains = np.array([0.02, -0.03, 0.01, 0.05, -0.04, 0.06])  # large: the factors show
    compliance = None
    if compliant:
        gravity = GravityTorques(robot, ComplianceSetup.from_mm(175.0, (50.0, 0.0, 200.0)))
        c = 1.0 / np.asarray(irb6600_module.ASSUMED_STIFFNESS_NM_PER_RAD)
        compliance = JointCompliance(gravity, c)
    model = calibrated_model(robot.chain, values, compliance, gains)
    rigid = ParametricModel(robot.chain, values)
    for q in np.random.default_rng(3).uniform(-1.0, 1.0, (3, 6)):
        np.testing.assert_allclose(model.local_jacobian(q), central_jacobian(model, q),
                                   atol=1e-7)
        moved = (1.0 + gains) * q
        q_eff = deflect(gravity, moved[None], c).q_effective[0] if compliant else moved
        np.testing.assert_allclose(model.fk(q).homogeneous, rigid.fk(q_eff).homogeneous,
                                   atol=1e-12)
        np.testing.assert_allclose(model.effective(q), q_eff, atol=1e-12)


def test_predicted_std_with_gains_is_the_propagated_covariance(setup):
    """predicted_position_std with the gains is sqrt(trace(J Sigma J^T)) of the recorded
    covariance, J by central differences of fk in each recorded parameter (the gains
    among them); without the gains it is the marginal of the others (their share left
    out, and it says so)."""
    robot, saved, q = setup["robot"], setup["saved"], setup["held_out"][:6]
    covariance = saved.covariance
    assert [n for n in covariance.names if n.startswith("gain")] == \
        [f"gain{k}" for k in range(1, 7)]
    names = robot.chain.table.names

    def positions(values, gains):
        return np.array([p.translation for p in ck.forward_kinematics(
            robot, q, values, joint_gains=gains)])

    def jacobian(parameters, gained):
        h, columns = 1e-7, []
        for name in parameters:
            values, gains = saved.values.copy(), saved.joint_gains.copy()
            target, k = (gains, int(name[4:]) - 1) if name.startswith("gain") else \
                (values, names.index(name))
            target[k] += h
            up = positions(values, gains if gained else None)
            target[k] -= 2 * h
            columns.append((up - positions(values, gains if gained else None)) / (2 * h))
        return np.stack(columns, axis=-1)  # (n, 3, p)

    full = jacobian(covariance.names, True)
    expected = np.sqrt(np.einsum("nip,pq,niq->n", full, covariance.matrix, full))
    got = ck.predicted_position_std(robot, q, saved.values, covariance,
                                    joint_gains=saved.joint_gains)
    np.testing.assert_allclose(got, expected, rtol=1e-4)
    with pytest.warns(ck.CalibkitWarning, match="holds the joint gains gain1"):
        without = ck.predicted_position_std(robot, q, saved.values, covariance)
    kept = [i for i, n in enumerate(covariance.names) if not n.startswith("gain")]
    rigid = jacobian([covariance.names[i] for i in kept], False)
    marginal = np.sqrt(np.einsum("nip,pq,niq->n", rigid,
                                 covariance.matrix[np.ix_(kept, kept)], rigid))
    np.testing.assert_allclose(without, marginal, rtol=1e-4)
    assert np.abs(without - got).max() > 1e-3 * got.max()




def test_cli_fk_ik_and_correct_apply_the_gain_rows(setup, tmp_path, capsys):
    """fk, ik and correct read the gain rows of --parameters: fk's poses are the truth's,
    ik's joints and correct's compensated joints reach the truth's poses."""
    truth, q = setup["truth"], setup["held_out"][:4]
    parameters = setup["folder"] / "all" / "parameters.csv"
    joints = write(tmp_path / "joints.csv", "q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in q))
    status, err = run(["fk", "--parameters", parameters, "--joints", joints,
                       "--out", tmp_path / "fk.csv"], capsys)
    assert status == 0, err
    got = np.array([[float(r[a]) for a in "xyz"] for r in read_rows(tmp_path / "fk.csv")])
    expected_mm = np.array([truth.pose(row).translation for row in q]) * 1e3
    assert np.linalg.norm(got - expected_mm, axis=1).max() < WITH_GAINS_M * 1e3
    targets = write(tmp_path / "targets.csv", "x,y,z,gx,gy,gz\n" + "".join(
        ",".join(repr(float(v)) for v in pose_cells(truth.pose(row), "mm")) + "\n"
        for row in q))
    status, err = run(["ik", "--parameters", parameters, "--poses", targets,
                       "--seed-joints", joints, "--out", tmp_path / "ik.csv"], capsys)
    assert status == 0, err
    status, err = run(["correct", "--parameters", parameters, "--targets", targets,
                       "--seed-joints", joints, "--out", tmp_path / "corrected.csv"], capsys)
    assert status == 0, err
    for name in ("ik.csv", "corrected.csv"):
        rows = read_rows(tmp_path / name)
        solved = np.array([[float(r[f"q{k}"]) for k in range(1, 7)] for r in rows])
        reached = np.array([truth.pose(row).translation for row in solved]) * 1e3
        assert np.linalg.norm(reached - expected_mm, axis=1).max() < WITH_GAINS_M * 1e3, name


def test_cli_rapid_module_and_urdf_name_the_gains(setup, tmp_path, capsys):
    """correct --rapid's header gives the gains its jointtargets hold; calibrated.urdf's
    comment and summary.json's calibrated_urdf.joint_gains_left_out say that URDF leaves
    them out (not a warning: the run's files hold them)."""
    q = setup["held_out"][:2]
    truth = setup["truth"]
    folder = setup["folder"] / "all"
    joints = write(tmp_path / "joints.csv", "q1,q2,q3,q4,q5,q6\n" + "".join(
        ",".join(repr(float(v)) for v in row) + "\n" for row in q))
    targets = write(tmp_path / "targets.csv", "x,y,z,gx,gy,gz\n" + "".join(
        ",".join(repr(float(v)) for v in pose_cells(truth.pose(row), "mm")) + "\n"
        for row in q))
    status, err = run(["correct", "--parameters", folder / "parameters.csv", "--targets",
                       targets, "--seed-joints", joints, "--out", tmp_path / "c.csv",
                       "--rapid", tmp_path / "m.mod"], capsys)
    assert status == 0, err
    header = (tmp_path / "m.mod").read_text()
    shown = re.search(r"joint gains: gain1 ([-0-9.e]+) ppm", header)
    assert shown is not None
    assert float(shown[1]) == pytest.approx(setup["saved"].joint_gains[0] * 1e6, rel=1e-3)
    assert "leaves out the identified joint gains" in (folder / "calibrated.urdf").read_text()
    summary = json.loads((folder / "summary.json").read_text())
    note = summary["calibrated_urdf"]["joint_gains_left_out"]
    assert note.startswith("calibrated.urdf leaves out the identified joint gains")
    # only the gains that are not 0 are listed
    listed = re.findall(r"gain(\d) [-0-9.e]+ ppm", note)
    assert listed == [str(k + 1) for k, v in enumerate(setup["saved"].joint_gains) if v != 0]
    # and how far the URDF alone is from the calibrated model, as a warning too (review
    # r226 M4): the tool distance with and without the gains over the identification poses,
    # computed here with the calibrated model and the URDF's own chain values
    calibration = setup["runs"]["all"]
    data = calibration.identification_data
    with_gains = np.array([p.translation for p in ck.forward_kinematics(
        setup["robot"], data.joints, calibration.chain_values,
        joint_gains=calibration.joint_gains())])
    urdf_alone = ParametricModel(setup["robot"].chain,
                                 calibration.chain_values).fk_batch(data.joints)[0]
    gap_mm = np.linalg.norm(with_gains - urdf_alone, axis=1) * 1e3
    shown = re.search(r"they move the tool ([0-9.e]+) mm RMS \(([0-9.e]+) mm", note)
    assert shown is not None
    # four significant digits
    assert float(shown[1]) == pytest.approx(np.sqrt(np.mean(gap_mm ** 2)), rel=1e-3)
    assert float(shown[2]) == pytest.approx(gap_mm.max(), rel=1e-3)
    assert sum("calibrated.urdf cannot hold the joint gains" in w
               for w in calibration.warnings) == 1
    assert json.loads((setup["folder"] / "none" / "summary.json").read_text())[
        "calibrated_urdf"]["joint_gains_left_out"] is None


def edited(folder: Path, tmp_path: Path, edit) -> Path:
    lines = (folder / "parameters.csv").read_text().splitlines(keepends=True)
    (tmp_path / "parameters.csv").write_text("".join(edit(lines)))
    return tmp_path / "parameters.csv"


def test_hostile_gain_rows_and_arguments(setup, tmp_path, capsys):
    """A gain row edited to 2e5 ppm and a missing gain row are exit 2 with one line naming
    the file (and the row); joint gains of the wrong length or in ppm are an InvalidOption."""
    robot, folder, q = setup["robot"], setup["folder"] / "all", setup["held_out"][:1]
    joints = write(tmp_path / "joints.csv", "q1,q2,q3,q4,q5,q6\n"
                   + ",".join(repr(float(v)) for v in q[0]) + "\n")

    def big(lines):
        out = []
        for line in lines:
            cells = line.split(",")
            if cells[0] == "gain2":
                cells[3] = "200000"
            out.append(",".join(cells))
        return out
    bad = tmp_path / "big"
    bad.mkdir()
    path = edited(folder, bad, big)
    line = next(i for i, text in enumerate(path.read_text().splitlines(), 1)
                if text.startswith("gain2,"))
    status, err = run(["fk", "--parameters", path, "--joints", joints,
                       "--out", tmp_path / "fk.csv"], capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert str(path) in err and f"line {line}" in err and "gain2" in err
    gone = tmp_path / "gone"
    gone.mkdir()
    path = edited(folder, gone, lambda lines: [t for t in lines if not t.startswith("gain3,")])
    status, err = run(["fk", "--parameters", path, "--joints", joints,
                       "--out", tmp_path / "fk2.csv"], capsys)
    assert status == 2 and len(err.strip().splitlines()) == 1, err
    assert str(path) in err and "gain3" in err
    values = setup["saved"].values
    with pytest.raises(ck.InvalidOption, match="joint_gains") as wrong:
        ck.forward_kinematics(robot, q, values, joint_gains=np.zeros(5))
    assert "\n" not in str(wrong.value)
    with pytest.raises(ck.InvalidOption, match="gain1 = 400 .ppm") as ppm:
        ck.correct(robot, values, [pin.SE3.Identity()], seeds=q,
                   joint_gains=np.full(6, 400.0))
    assert "\n" not in str(ppm.value)


def test_the_compliance_companion_carries_the_gains(setup):
    """A calibration of compliances and gains: calibrated.compliance.yaml (URDF has
    neither) lists each joint's gain in ppm, the value parameters.csv has."""
    import yaml

    from calibkit.export.compliance_companion import compliance_companion
    robot, data = setup["robot"], setup["data"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ck.CalibkitWarning)
        calibration = ck.identify(robot, data, ck.IdentifyOptions(
            model="complete", joint_gains="all", compliance=ck.ComplianceOptions(
                "all", ComplianceSetup.from_mm(50.0, (0.0, 0.0, 100.0)))), base_known=True)
    document = yaml.safe_load(compliance_companion(calibration.result))
    block = document["joint_gains"]
    assert block["unit"] == "ppm"
    assert [j["joint"] for j in block["joints"]] == list(robot.chain.joint_names)
    np.testing.assert_allclose([j["gain"] for j in block["joints"]],
                               calibration.joint_gains() * 1e6, rtol=1e-12)
    np.testing.assert_allclose(calibration.joint_gains(), TRUE_GAINS, atol=30e-6)
    assert "joint_gains" not in yaml.safe_load(compliance_companion(
        ck.identify(robot, data, ck.IdentifyOptions(
            model="complete", compliance=ck.ComplianceOptions(
                "all", ComplianceSetup.from_mm(50.0, (0.0, 0.0, 100.0)))),
            base_known=True, warn=False).result))
