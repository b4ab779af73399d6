"""fk's new_measurement_std_mm: the spread of a new measurement's error about the calibrated
position, sqrt(predicted_std_mm^2 + unexplained^2), the unexplained position RMS the fit
leaves per point (summary.json's model_error.unexplained_position_rms_mm, recorded in
parameters.json): a prediction interval's error bar, where predicted_std_mm is a confidence
interval's (review tiago2.md, finding 5: on real TIAGo data the held-out errors are a median
2.8 times predicted_std_mm)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import calibkit as ck
from calibkit.cli import main
from calibkit.errors import InputError
from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from tests.helpers import columns, read_rows, shared_data_missing, table_5_1_robot

SIGMA_M = 1e-4  # per axis: a point's noise is sqrt(3) * 0.1 mm
TRAINING, HELD_OUT = 300, 500
MARKER_M = [[0.15, 0.05, 0.1]]
DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "tiago_mocap"


@pytest.fixture(scope="module")
def simulated(irb6600, tmp_path_factory):
    """The IRB 6600 with Table 5.1's deviations, one marker measured with SIGMA_M per axis at
    TRAINING poses over 80 % of the limits, identified (base known, complete model) and
    saved; fk on HELD_OUT new poses of the same spread, given as a measurement file of their
    noisy marker positions (the same instrument)."""
    rng = np.random.default_rng(11)
    lower, upper = irb6600.chain.lower, irb6600.chain.upper
    training = rng.uniform(0.8 * lower, 0.8 * upper, (TRAINING, 6))
    held_out = rng.uniform(0.8 * lower, 0.8 * upper, (HELD_OUT, 6))
    true = table_5_1_robot(ParameterSpace.build(irb6600.chain))
    data = ck.simulate_measurements(irb6600, training, true, kind=ck.MeasurementKind.POSITION,
                                    markers_m=MARKER_M, sigma_position_m=SIGMA_M, rng=rng)
    new = ck.simulate_measurements(irb6600, held_out, true, kind=ck.MeasurementKind.POSITION,
                                   markers_m=MARKER_M, sigma_position_m=SIGMA_M, rng=rng)
    folder = tmp_path_factory.mktemp("new_std")
    ck.write_measurements(folder / "new.csv", new, irb6600)
    calibration = ck.identify(irb6600, data, ck.IdentifyOptions(model="complete"),
                              base_known=True, warn=False)
    calibration.save(folder / "cal", report=False)
    assert main(["fk", "--robot", "irb6600", "--parameters",
                 str(folder / "cal" / "parameters.csv"), "--joints", str(folder / "new.csv"),
                 "--out", str(folder / "fk.csv")]) == 0
    return calibration, data, folder


def test_the_unexplained_rms_is_the_noise_and_the_new_std_its_error_bar(simulated):
    """Where the model is exact, what the fit leaves per point is the noise: sqrt(3) sigma.
    u^2 = sum_rows e^2 / (1 - h) / n is unbiased for 3 sigma^2 with a relative standard
    deviation of about sqrt(2 / (3 n)) (3n rows, each about chi^2_1): 0.047 for n = 300, so
    0.024 on u; 10 % is 4.2 of those (a false failure about 3e-5). The training RMS is
    smaller (the fit's optimism, by about sqrt(1 - p / 3n)). On the held-out poses, the RMS
    of |predicted - measured| / new_measurement_std_mm is 1: its square's mean over 500
    points of chi^2_3 / 3 has a standard deviation of sqrt(2 / 1500) = 0.037 (0.018 on the
    RMS), u's error adds up to 0.024 and the shared parameter error less: 15 % is over 4.5
    of their at most 0.032 (a false failure below 1e-5). Over 20 seeds of this design (20-39)
    the two were 1.001 +- 0.024 and 0.997 +- 0.024. predicted_std_mm alone leaves the noise
    out: the same RMS against it is several times 1 (5.9 +- 0.1)."""
    calibration, _, folder = simulated
    indicator = calibration.result.model_error
    noise_mm = np.sqrt(3) * SIGMA_M * 1e3
    assert indicator.unexplained_position_rms_mm == pytest.approx(noise_mm, rel=0.1)
    assert indicator.training_position_rms_mm < indicator.unexplained_position_rms_mm
    summary = json.loads((folder / "cal" / "summary.json").read_text())["model_error"]
    assert summary["unexplained_position_rms_mm"] == indicator.unexplained_position_rms_mm
    assert "unexplained_position_rms_mm" in summary["means"]
    header, rows = read_rows(folder / "fk.csv")
    assert header[-7:] == ["predicted_std_mm", "new_measurement_std_mm", "x1_predicted",
                           "y1_predicted", "z1_predicted", "predicted_std_mm_1",
                           "new_measurement_std_mm_1"], header
    error_mm = np.linalg.norm(columns(rows, ["x1_predicted", "y1_predicted", "z1_predicted"])
                              - columns(rows, ["x1", "y1", "z1"]), axis=1)
    new_std = columns(rows, ["new_measurement_std_mm_1"])[:, 0]
    ratio = float(np.sqrt(np.mean((error_mm / new_std) ** 2)))
    assert ratio == pytest.approx(1.0, abs=0.15)
    own = columns(rows, ["predicted_std_mm_1"])[:, 0]
    assert float(np.sqrt(np.mean((error_mm / own) ** 2))) > 2.0


def test_it_is_the_fits_residuals_over_their_leverage_and_fk_adds_it(irb6600, simulated):
    """The recorded value is sqrt(sum e^2 / (1 - h) / points) recomputed here: e the measured
    marker minus the calibrated one (predicted_marker_positions), h the diagonal of the hat
    matrix of the fit's Jacobian (QR); parameters.json records it (mm), the Python API's
    covariance carries it (m), and fk's new_measurement_std_mm(_1) and the API's are
    sqrt(std^2 + it^2) to 1e-9."""
    calibration, data, folder = simulated
    result = calibration.result
    offsets = dict(zip(calibration.space.marker_ids, calibration.marker_offsets_m))
    predicted = ck.predicted_marker_positions(irb6600, data.joints, calibration.chain_values,
                                              offsets)
    e = (data.positions - predicted.positions_m).ravel()
    problem = CalibrationProblem(result.space, calibration.identification_data)
    jacobian = problem.predict(result.estimate, jacobian=True,
                               columns=np.array(result.free)).d_position
    q, _ = np.linalg.qr(jacobian.reshape(len(e), -1))
    h = np.sum(q ** 2, axis=1)
    expected_mm = 1e3 * float(np.sqrt(np.sum(e ** 2 / (1 - h)) / (len(e) // 3)))
    recorded_mm = result.model_error.unexplained_position_rms_mm
    assert recorded_mm == pytest.approx(expected_mm, rel=1e-6)
    document = json.loads((folder / "cal" / "parameters.json").read_text())
    assert document["unexplained_position_rms_mm"] == recorded_mm
    covariance = ck.read_covariance(folder / "cal" / "parameters.csv", irb6600)
    assert covariance.unexplained_position_rms_m == pytest.approx(1e-3 * recorded_mm,
                                                                  rel=1e-12)
    assert calibration.parameter_covariance.unexplained_position_rms_m == pytest.approx(
        1e-3 * recorded_mm, rel=1e-12)
    _, rows = read_rows(folder / "fk.csv")
    for suffix in ("", "_1"):
        std = columns(rows, ["predicted_std_mm" + suffix])[:, 0]
        new = columns(rows, ["new_measurement_std_mm" + suffix])[:, 0]
        np.testing.assert_allclose(new, np.sqrt(std ** 2 + recorded_mm ** 2), rtol=1e-9)
    joints = columns(rows, [f"q{k}" for k in range(1, 7)])
    tool = ck.new_measurement_position_std(irb6600, joints, calibration.chain_values,
                                           covariance)
    np.testing.assert_allclose(1e3 * tool, columns(rows, ["new_measurement_std_mm"])[:, 0],
                               rtol=1e-9)
    markers = ck.predicted_marker_positions(irb6600, joints, calibration.chain_values,
                                            offsets, covariance)
    np.testing.assert_allclose(1e3 * markers.new_measurement_std_m[:, 0],
                               columns(rows, ["new_measurement_std_mm_1"])[:, 0], rtol=1e-9)


def test_an_input_column_of_that_name_is_kept_and_an_older_record_adds_none(irb6600,
                                                                            simulated,
                                                                            tmp_path):
    """A joints file's own new_measurement_std_mm is kept as input_new_measurement_std_mm;
    a parameters.json without the key (before 0.2.16) writes predicted_std_mm alone, and the
    API's new_measurement_position_std refuses its covariance."""
    _, _, folder = simulated
    header, rows = read_rows(folder / "fk.csv")
    joints = tmp_path / "q.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6,new_measurement_std_mm\n"
                      + ",".join(rows[0][f"q{k}"] for k in range(1, 7)) + ",7\n")
    cal = tmp_path / "cal"
    cal.mkdir()
    for name in ("parameters.csv", "parameters.json"):
        (cal / name).write_text((folder / "cal" / name).read_text())
    assert main(["fk", "--robot", "irb6600", "--parameters", str(cal / "parameters.csv"),
                 "--joints", str(joints), "--out", str(tmp_path / "fk.csv")]) == 0
    written, _ = read_rows(tmp_path / "fk.csv")
    assert written[6] == "input_new_measurement_std_mm"
    assert written.count("new_measurement_std_mm") == 1
    document = json.loads((cal / "parameters.json").read_text())
    del document["unexplained_position_rms_mm"]
    (cal / "parameters.json").write_text(json.dumps(document))
    assert main(["fk", "--robot", "irb6600", "--parameters", str(cal / "parameters.csv"),
                 "--joints", str(joints), "--out", str(tmp_path / "old.csv")]) == 0
    old, _ = read_rows(tmp_path / "old.csv")
    assert "predicted_std_mm" in old and "predicted_std_mm_1" in old
    assert not any(c.startswith("new_measurement_std_mm") for c in old), old
    covariance = ck.read_covariance(cal / "parameters.csv", irb6600)
    assert covariance.unexplained_position_rms_m is None
    with pytest.raises(ck.InvalidOption, match="unexplained position RMS"):
        ck.new_measurement_position_std(irb6600, np.zeros(6), covariance=covariance,
                                        values=irb6600.chain.table.nominal())


@pytest.mark.parametrize("value", [-0.5, "loose", True, [2.1]])
def test_a_malformed_record_is_an_input_error_naming_the_key(irb6600, simulated, tmp_path,
                                                            capsys, value):
    """parameters.json's unexplained_position_rms_mm must be a number >= 0 or null: anything
    else is an InputError naming the file and the key (fk exits 2; read_covariance raises)."""
    _, _, folder = simulated
    for name in ("parameters.csv", "parameters.json"):
        (tmp_path / name).write_text((folder / "cal" / name).read_text())
    record = tmp_path / "parameters.json"
    document = json.loads(record.read_text())
    document["unexplained_position_rms_mm"] = value
    record.write_text(json.dumps(document))
    joints = tmp_path / "q.csv"
    joints.write_text("q1,q2,q3,q4,q5,q6\n0,0,0,0,0,0\n")
    capsys.readouterr()
    assert main(["fk", "--robot", "irb6600", "--parameters", str(tmp_path / "parameters.csv"),
                 "--joints", str(joints), "--out", str(tmp_path / "fk.csv")]) == 2
    err = capsys.readouterr().err
    assert "'unexplained_position_rms_mm' should be a position RMS >= 0 (mm) or null, got " \
           f"{value!r}" in err, err
    assert str(record) in err or record.name in err, err
    with pytest.raises(InputError, match="unexplained_position_rms_mm") as raised:
        ck.read_covariance(tmp_path / "parameters.csv", irb6600)
    assert str(record) in str(raised.value)


@pytest.mark.skipif(shared_data_missing(DATA), reason="shared TIAGo data not present")
def test_on_the_real_tiago_the_new_std_covers_the_held_out_errors(tmp_path):
    """The documented TIAGo calibration (marker 1, complete model, PRESS, trained on
    2021-11-30) and fk on the 2021-11-26 postures: 3 new_measurement_std_mm_1 hold over 90 %
    of marker 1's errors, 3 predicted_std_mm_1 under 70 % (the reviewer's 98 % and 57 % over
    22 splits)."""
    urdf = str(DATA / "tiago_48_schunk.urdf")
    validate = str(DATA / "qualisys_2021-11-26_static_postures.csv")
    common = ["--robot", urdf, "--base", "base_link", "--tip", "wrist_ft_tool_link",
              "--length-unit", "m"]
    assert main(["identify", *common, "--measurements",
                 str(DATA / "qualisys_2021-11-30_static_postures.csv"), "--markers", "1",
                 "--model", "complete", "--parameter-selection", "press", "--sigma-pos", "0.3",
                 "--no-report", "--out", str(tmp_path / "cal")]) == 0
    assert main(["fk", *common, "--parameters", str(tmp_path / "cal" / "parameters.csv"),
                 "--joints", validate, "--out", str(tmp_path / "fk.csv")]) == 0
    _, rows = read_rows(tmp_path / "fk.csv")
    error_mm = 1e3 * np.linalg.norm(columns(rows, ["x1_predicted", "y1_predicted",
                                                   "z1_predicted"])
                                    - columns(rows, ["x1", "y1", "z1"]), axis=1)
    new = np.mean(error_mm <= 3 * columns(rows, ["new_measurement_std_mm_1"])[:, 0])
    own = np.mean(error_mm <= 3 * columns(rows, ["predicted_std_mm_1"])[:, 0])
    print(f"within 3 std: new_measurement_std_mm_1 {new:.3f}, predicted_std_mm_1 {own:.3f}")
    assert new > 0.9
    assert own < 0.7
