"""What an API run records of itself (review r223): the pose selection's settings and the
fingerprint of data built in memory (M3), and a simulation's noise in SI or as the command
line's mm,mrad text (M4)."""

from __future__ import annotations

import hashlib
import warnings

import numpy as np
import pytest

import calibkit as ck
from calibkit.errors import CalibkitWarning


@pytest.fixture(scope="module")
def measured(irb6600):
    joints = ck.candidate_poses(irb6600, 40, seed=3).joints
    return ck.simulate_measurements(irb6600, joints, rng=np.random.default_rng(1))


def _sha256_of_arrays(data: ck.MeasurementSet) -> str:
    """The fingerprint docs/interface.md defines, computed here on its own."""
    parts = [data.joints, data.positions, data.rotations, data.sigma_position,
             data.sigma_rotation]
    return hashlib.sha256(b"".join(np.asarray(a, dtype="<f8").copy(order="C").tobytes()
                                   for a in parts if a is not None)).hexdigest()


def test_a_calibrate_run_records_its_selection_settings_and_in_memory_data(irb6600, measured,
                                                                          tmp_path):
    """summary.json's selection held rows, index and history but not the seed, start and
    restarts that chose them (the reviewer's seeds 1 and 2 selected other rows), and a set
    built from arrays left ``inputs`` empty where a file's run records its SHA-256."""
    runs = {}
    for seed in (1, 2):
        settings = ck.SelectionSettings(12, init="random", seed=seed, restarts=2)
        runs[seed] = ck.calibrate(irb6600, measured, settings, warn=False).summary()
        recorded = runs[seed]["selection"]["settings"]
        assert recorded == {"count": 12, "index": "O1", "method": settings.method.value,
                            "init": "random", "seed": seed, "removal_fraction": None,
                            "model": "thesis", "restarts": 2, "compliance": "none",
                            "joint_error_prior_rad": None, "joint_gains": "none",
                            "robust_prior_rad": 0.0, "robust_refinement": False}
    record = runs[1]["inputs"]["measurements"]
    assert record["source"] == measured.source
    assert record["sha256"] == _sha256_of_arrays(measured)
    assert "float64 little-endian" in record["sha256_of"]
    changed = ck.MeasurementSet(measured.source, measured.joints + 1e-9, measured.kind,
                                measured.positions, measured.rotations,
                                measured.sigma_position, measured.sigma_rotation,
                                measured.marker_ids, measured.line_numbers)
    assert ck.identify(irb6600, changed, warn=False).summary()["inputs"]["measurements"][
        "sha256"] \
        not in (record["sha256"], _sha256_of_arrays(measured))
    path = tmp_path / "measured.csv"  # the same data from a file: the file's digest alone
    ck.write_measurements(path, measured, irb6600)
    from_file = ck.identify(irb6600, ck.read_measurements(path, irb6600),
                            warn=False).summary()["inputs"]
    assert from_file == {"measurements": {
        "path": str(path), "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}}


def test_a_noise_below_a_micrometre_is_warned_of_and_si_noise_is_the_same_run():
    """SimulationSettings.noise is the command line's mm,mrad text: an SI user's
    "2e-5,1e-4" ran a 20 nm tracker in silence (review r223 M4). Below 1 um or 1 urad it is
    warned of; noise_position_m and noise_rotation_rad give the noise in SI (the same run
    as its text, and recorded); both kinds at once are refused."""
    small = dict(candidates=40, select=12, random_sets=0)
    with pytest.warns(CalibkitWarning) as caught:
        tiny = ck.simulate(ck.SimulationSettings(noise="2e-5,1e-4", **small)).summary()
    assert [str(w.message) for w in caught] == [
        "`noise` 2e-5,1e-4 simulates a measuring system of 0.02 um and 0.1 urad: the noise "
        "is in mm and mrad (POS_MM,ROT_MRAD; in Python, noise_position_m and "
        "noise_rotation_rad take SI values)"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", CalibkitWarning)
        text = ck.simulate(ck.SimulationSettings(noise="0.02,0.1", **small)).summary()
        si_settings = ck.SimulationSettings(noise_position_m=2e-5, noise_rotation_rad=1e-4,
                                            **small)
        si = ck.simulate(si_settings).summary()
        for plausible in ("0.001,0.001", "N1"):  # 1 um and 1 urad: a measuring system's
            assert ck.SimulationSettings(noise=plausible,
                                         **small).implausible_noise_warning is None
    for implausible in ("0.0009,0.01", "0.01,0.0009"):
        assert ck.SimulationSettings(noise=implausible, **small).implausible_noise_warning
    # mm and mrad typed into the SI fields (review r223b: 0.02 simulated 20 mm)
    typed = ck.SimulationSettings(noise_position_m=0.02, noise_rotation_rad=0.1, **small)
    assert "the SI fields are in m and rad" in typed.implausible_noise_warning
    for position, rotation in ((5e-3, 1e-4), (2e-5, 5e-2)):  # 5 mm, 50 mrad: a system's
        assert ck.SimulationSettings(noise_position_m=position, noise_rotation_rad=rotation,
                                     **small).implausible_noise_warning is None
    assert si["rms_after"] == text["rms_after"]
    assert si["noise"]["sigma_position_mm"] == pytest.approx(0.02, rel=1e-12)
    assert si["settings"]["noise"] == "0.02,0.1"
    assert (si["settings"]["noise_position_m"], si["settings"]["noise_rotation_rad"]) == (
        2e-5, 1e-4)
    assert "noise_position_m" not in text["settings"]
    # the noise drives the errors: a thousandth of it leaves a thousandth of the error
    assert tiny["rms_after"]["position_mm"] == pytest.approx(
        1e-3 * text["rms_after"]["position_mm"], rel=1e-3)
    with pytest.raises(ck.InputError, match="both give the noise; give one of them"):
        ck.SimulationSettings(noise="N2", noise_position_m=2e-5, noise_rotation_rad=1e-4)
    with pytest.raises(ck.InvalidOption) as caught_option:
        ck.SimulationSettings(noise_position_m=2e-5)
    assert caught_option.value.option == "noise_rotation_rad"
