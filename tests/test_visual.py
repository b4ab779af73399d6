"""Scenes and reports, checked in a real headless Chromium (Debian's chromium and
chromium-driver, installed by .ci/run): the 3-D canvas shows something, images load, and the
page logs no errors; a UR5 fills a reasonable part of the picture and the label does not cover
the robot. Without Chromium the tests fail in CI and are skipped elsewhere."""

from __future__ import annotations

import io
import os
import shutil
import time

import matplotlib.image
import numpy as np
import pytest

from calibkit.cli import main

# pytest-xdist (--dist loadgroup): one worker runs this module, so that its module
# fixtures are made once
pytestmark = pytest.mark.xdist_group("browser")

CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
CHROMEDRIVER = shutil.which("chromedriver") or "/usr/bin/chromedriver"


@pytest.fixture(scope="module")
def browser():
    if not (os.path.exists(CHROMIUM) and os.path.exists(CHROMEDRIVER)):
        if os.environ.get("CI"):
            pytest.fail("Chromium/ChromeDriver missing: .ci/run must install the Debian "
                        "packages chromium and chromium-driver")
        pytest.skip("Chromium not installed (apt-get install chromium chromium-driver)")
    webdriver = pytest.importorskip("selenium.webdriver")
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


def load(driver, path, settle_s=3.0, stable_s=0.3, poll_s=0.1):
    """A screenshot of the page once it has stopped changing (the same picture for
    ``stable_s``; at most ``2 settle_s`` in all) and its SEVERE console entries. (The first
    screenshot already waits until the page's scripts have built the scene: 2.7 s for the
    UR5's meshes.)"""
    driver.get_log("browser")  # drop what earlier pages logged
    driver.get(path.resolve().as_uri())
    screenshot = stable_screenshot(driver, settle_s, stable_s, poll_s)
    errors = [e for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    return screenshot, errors


def stable_screenshot(driver, settle_s=3.0, stable_s=0.3, poll_s=0.1):
    """The page's picture once it has not changed for ``stable_s`` (at most ``2 settle_s``)."""
    started, previous, same_since = time.monotonic(), None, None
    while time.monotonic() - started < 2 * settle_s:
        time.sleep(poll_s)
        png = driver.get_screenshot_as_png()
        now = time.monotonic()
        if png != previous:
            previous, same_since = png, now
        elif now - same_since >= stable_s:
            break
    return matplotlib.image.imread(io.BytesIO(previous), format="png")[..., :3]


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
    return folder


def hide(driver, nodes):
    """Hide the scene's ``nodes`` (below /meshcat) with meshcat's own command, as the Python
    API's ``set_property("visible", False)`` sends it."""
    driver.execute_script("""
        for (const name of arguments[0]) {
            viewer.handle_command({type: "set_property", path: "/meshcat/" + name,
                                   property: "visible", value: false});
        }""", list(nodes))


def changed(first, second, threshold=0.1):
    """Pixels (mask) where two screenshots differ by more than ``threshold`` in a channel."""
    return np.abs(first - second).max(axis=2) > threshold


def test_ur5_fills_a_reasonable_part_of_the_picture(browser, ur5, tmp_path):
    """The UR5 (stretched out at q = 0, 1 m long) covers 5-60 % of the picture: its pixels are
    those that change when the two robots are hidden in the same page (meshcat's own
    ``set_property visible`` command, as the Python API sends it)."""
    from calibkit.visual.scene import SceneInputs, record_scene

    window, drawn = record_scene(SceneInputs(robot=ur5,
                                             calibrated_values=ur5.chain.table.nominal()))
    full = tmp_path / "ur5.html"
    full.write_text(window.html())
    with_robot, errors = load(browser, full)
    assert not errors, errors
    # the camera stands where the framing put it, looking at its centre (three.js is y-up:
    # meshcat's scene is turned by -pi/2 about x), and the grid moved with the scene
    position, direction, grid, root = browser.execute_script("""
        const T = MeshCat.THREE, v = () => new T.Vector3();
        const find = p => viewer.scene_tree.find(p).object;
        return [viewer.camera.getWorldPosition(v()).toArray(),
                viewer.camera.getWorldDirection(v()).toArray(),
                find(["Grid"]).getWorldPosition(v()).toArray(),
                find(["meshcat"]).getWorldPosition(v()).toArray()];""")
    # the ghost's links are the triangles Pinocchio loaded (not the COLLADA text): at the same
    # values each covers the same world box as the calibrated robot's link, which three.js's
    # COLLADA loader read from the file itself
    boxes = browser.execute_script("""
        const T = MeshCat.THREE, boxes = {};
        for (const robot of ["nominal", "calibrated"]) {
            const links = viewer.scene_tree.find(["meshcat", robot, "visuals"]);
            for (const [name, node] of Object.entries(links.children)) {
                const box = new T.Box3().setFromObject(node.object);
                boxes[robot + "/" + name] = [box.min.toArray(), box.max.toArray()];
            }
        }
        return boxes;""")
    links = sorted(k.split("/")[1] for k in boxes if k.startswith("nominal/"))
    assert len(links) == 7 and links == sorted(k.split("/")[1] for k in boxes
                                              if k.startswith("calibrated/"))
    for link in links:
        ghost, solid = np.array(boxes["nominal/" + link]), np.array(boxes["calibrated/" + link])
        assert np.ptp(solid, axis=0).min() > 0.01  # m: a real box, not a point
        np.testing.assert_allclose(ghost, solid, atol=1e-5, err_msg=link)
    hide(browser, ("calibrated",))
    ghost_only = stable_screenshot(browser)
    hide(browser, ("nominal",))
    without = stable_screenshot(browser)
    share = float(np.mean(changed(with_robot, without)))
    # the ghost alone covers the picture the solid robot covers: its triangles are drawn
    ghost = changed(ghost_only, without, threshold=0.02)
    solid = changed(with_robot, without)
    print(f"ghost/solid overlap {np.sum(ghost & solid) / np.sum(ghost | solid):.3f}")
    assert np.sum(ghost & solid) >= 0.9 * np.sum(ghost | solid)
    print(f"UR5 pixel share {share:.3f}")
    assert 0.05 <= share <= 0.60
    view = drawn["framing"]
    offset = view.camera - view.center
    assert np.allclose(position, [offset[0], offset[2], -offset[1]], atol=1e-6)
    assert np.allclose(direction, -np.array([offset[0], offset[2], -offset[1]])
                       / np.linalg.norm(offset), atol=1e-6)
    center = view.center  # shifted to the origin, about which meshcat's camera orbits
    assert np.allclose(root, [-center[0], -center[2], center[1]], atol=1e-9)
    assert np.allclose(grid, root, atol=1e-9)


def test_label_is_below_the_robot(browser, irb6600, scenes, tmp_path):
    """With measurements, the error-scale label is drawn and covers none of the robot."""
    from calibkit.io.csv_table import CsvTable
    from calibkit.io.parameters_csv import read_parameters
    from calibkit.measurements import measurements_from_table
    from calibkit.visual.scene import SceneInputs, record_scene

    measured = measurements_from_table(CsvTable.read(scenes / "sim" / "candidates.csv"),
                                       irb6600.chain, "mm")
    values = read_parameters(scenes / "cal" / "parameters.csv", irb6600.chain.table)
    inputs = SceneInputs(robot=irb6600, calibrated_values=values, measurements=measured)
    window, _ = record_scene(inputs)
    full = tmp_path / "irb.html"
    full.write_text(window.html())
    shots = [load(browser, full)[0]]
    for nodes in (("label",), ("calibrated", "nominal")):  # hidden cumulatively
        hide(browser, nodes)
        shots.append(stable_screenshot(browser))
    label = changed(shots[0], shots[1])
    robot = changed(shots[1], shots[2])
    print(f"label {label.mean():.4f}, robot {robot.mean():.4f}, "
          f"overlap {np.mean(label & robot):.5f} of the picture")
    assert label.mean() > 0.01 and robot.mean() > 0.02
    assert np.sum(label & robot) <= 0.002 * np.sum(robot)


def test_scene_shows_the_urdf_meshes(scenes, capsys):
    """The UR5's nominal ghost is made of its own meshes, not of the fallback cylinders."""
    assert main(["view", "--robot", "ur5", "--html", str(scenes / "ur5_check.html")]) == 0
    assert "warning" not in capsys.readouterr().err
    # the UR5's visual meshes (.dae, several MB) are embedded; cylinders alone take < 1 MB
    assert (scenes / "ur5_check.html").stat().st_size > 5_000_000


def test_scene_is_deterministic(scenes):
    assert (scenes / "scene.html").read_bytes() == (scenes / "scene_again.html").read_bytes()


def test_scene_renders_the_robot(browser, scenes, tmp_path):
    """The page ``view`` writes draws something (the UR5's meshes: in
    test_ur5_fills_a_reasonable_part_of_the_picture)."""
    shot, errors = load(browser, scenes / "scene.html")
    assert not errors, errors
    assert shot.reshape(-1, 3).std(axis=0).max() > 0.02  # not a uniform page
    browser.execute_script("""viewer.handle_command({type: "set_property", path: "/meshcat",
                                                     property: "visible", value: false});""")
    empty = stable_screenshot(browser)  # the viewer's grid and background only
    changed = np.mean(np.abs(shot - empty).max(axis=2) > 0.1)
    assert changed > 0.01, f"only {changed:.4f} of the pixels differ from the empty page"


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
