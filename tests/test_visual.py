"""Scenes and reports, checked in a real headless Chromium (Debian's chromium and
chromium-driver, installed by .ci/run): the 3-D canvas shows something, images load, and the
page logs no errors. Without Chromium the tests fail in CI and are skipped elsewhere."""

from __future__ import annotations

import io
import os
import shutil
import subprocess
import sys
import time

import matplotlib.image
import numpy as np
import pytest

from calibkit.cli import main

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def browser():
    if not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)):
        if os.environ.get("CI"):
            pytest.fail("Chromium/ChromeDriver missing: .ci/run must install the Debian "
                        "packages chromium and chromium-driver")
        pytest.skip("Chromium not installed (apt-get install chromium chromium-driver)")
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in ("--headless=new", "--no-sandbox", "--disable-gpu",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync", "--no-first-run", "--window-size=1000,700"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    yield driver
    driver.quit()


def load(driver, path, settle_s=3.0):
    driver.get_log("browser")  # drop what earlier pages logged
    driver.get(path.resolve().as_uri())
    time.sleep(settle_s)
    screenshot = matplotlib.image.imread(io.BytesIO(driver.get_screenshot_as_png()),
                                         format="png")[..., :3]
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    return screenshot, errors


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scenes")
    assert main(["simulate", "--noise", "N1", "--random-sets", "5", "--candidates", "80",
                 "--out", str(folder / "sim")]) == 0
    assert main(["calibrate", "--measurements", str(folder / "sim" / "candidates.csv"),
                 "--select", "30", "--base-known", "--sigma-pos", "0.05",
                 "--out", str(folder / "cal")]) == 0
    common = ["view", "--parameters", str(folder / "cal" / "parameters.csv"), "--measurements",
              str(folder / "sim" / "candidates.csv"), "--sensor", "3500,0,1500",
              "--beam-radius", "10"]
    assert main([*common, "--html", str(folder / "scene.html")]) == 0
    assert main([*common, "--html", str(folder / "scene_again.html")]) == 0
    assert main(["view", "--robot", "ur5", "--html", str(folder / "ur5.html")]) == 0
    return folder


def test_scene_shows_the_urdf_meshes(scenes, capsys):
    """The UR5's nominal ghost is made of its own meshes, not of the fallback cylinders."""
    assert main(["view", "--robot", "ur5", "--html", str(scenes / "ur5_check.html")]) == 0
    assert "warning" not in capsys.readouterr().err
    # the UR5's visual meshes (.dae, several MB) are embedded; cylinders alone take < 1 MB
    assert (scenes / "ur5_check.html").stat().st_size > 5_000_000


def test_scene_is_deterministic(scenes):
    assert (scenes / "scene.html").read_bytes() == (scenes / "scene_again.html").read_bytes()


def test_scene_renders_the_robot(browser, scenes, tmp_path):
    from calibkit.visual.static_window import deterministic_ids, recording_visualizer

    with deterministic_ids():
        _, empty_window = recording_visualizer()
    (tmp_path / "empty.html").write_text(empty_window.html())
    empty, _ = load(browser, tmp_path / "empty.html")
    for name in ("scene.html", "ur5.html"):
        shot, errors = load(browser, scenes / name)
        assert not errors, errors
        assert shot.reshape(-1, 3).std(axis=0).max() > 0.02  # not a uniform page
        changed = np.mean(np.abs(shot - empty).max(axis=2) > 0.1)
        assert changed > 0.01, f"{name}: only {changed:.4f} of the pixels differ from empty"


@pytest.mark.parametrize("report", ["sim/report.html", "cal/report.html"])
def test_reports_render(browser, scenes, report):
    shot, errors = load(browser, scenes / report, settle_s=1.0)
    assert not errors, errors
    images = browser.execute_script(
        "return Array.from(document.images).map(i => [i.complete, i.naturalWidth]);")
    assert len(images) >= 3 and all(ok and width > 0 for ok, width in images)
    html = (scenes / report).read_text()
    assert "http://" not in html and "https://" not in html  # nothing fetched from a network
    assert shot.reshape(-1, 3).std(axis=0).max() > 0.02


def test_reports_are_deterministic(scenes, tmp_path):
    assert main(["simulate", "--noise", "N1", "--random-sets", "5", "--candidates", "80",
                 "--out", str(tmp_path / "sim")]) == 0
    assert (tmp_path / "sim" / "report.html").read_bytes() == \
        (scenes / "sim" / "report.html").read_bytes()


def test_progress_bar_on_a_terminal_and_quiet_when_piped(tmp_path):
    command = [sys.executable, "-m", "calibkit", "simulate", "--noise", "N1", "--candidates",
               "60", "--random-sets", "30"]
    piped = subprocess.run([*command, "--out", str(tmp_path / "piped")], capture_output=True,
                           text=True)
    assert piped.returncode == 0 and "set/s" not in piped.stderr and "%|" not in piped.stderr
    import fcntl
    import struct
    import termios

    master, slave = os.openpty()  # a terminal of 24 x 100 characters
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))
    process = subprocess.Popen([*command, "--out", str(tmp_path / "tty")], stdin=slave,
                               stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    output = bytearray()
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # EIO: the terminal closed
            break
        if not data:
            break
        output.extend(data)
    os.close(master)
    assert process.wait() == 0
    text = output.decode(errors="replace")
    assert "simulate N1" in text and "%|" in text
