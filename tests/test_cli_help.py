"""``calibkit --help`` lists every command with its line without importing any command (a
command's module imports numpy, Pinocchio and matplotlib: listing them took 2.4 s)."""

from __future__ import annotations

import importlib
import importlib.util
import subprocess
import sys

import pytest

from calibkit.cli.app import COMMANDS

LISTING = """
import sys
from calibkit.cli import main
status = main(["--help"])
loaded = [m for m in sys.modules if m.split(".")[0] in ("pinocchio", "matplotlib", "meshcat")
          or m in {module for module, _, _ in COMMANDS.values()}]
print("status", status, "loaded", sorted(loaded))
"""


def fresh_interpreter(script: str) -> str:
    """What ``script`` prints in a new Python process (whose modules none are loaded yet)."""
    return subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          check=True).stdout


def test_the_command_list_imports_no_command():
    lines = fresh_interpreter("from calibkit.cli.app import COMMANDS\n" + LISTING).splitlines()
    assert lines[-1] == "status 0 loaded []"
    listed = lines[lines.index("Commands:") + 1:-1]
    assert [line.split()[0] for line in listed] == sorted(COMMANDS)
    for line in listed:  # each on one line, with its text
        name = line.split()[0]
        assert line.split(None, 1)[1] == COMMANDS[name][2]


def test_every_listed_command_is_that_command():
    """Each entry names the click command of that name, whose own help says more."""
    for name, (module, attribute, line) in COMMANDS.items():
        command = getattr(importlib.import_module(module), attribute)
        assert command.name == name
        assert line.endswith(".") and len(line) <= 60
        assert command.help and len(command.help) > len(line) / 2


def test_commands_that_draw_no_figure_do_not_import_matplotlib():
    """matplotlib (most of a second) is imported where a figure is drawn: the commands that
    draw none, and the API modules of the reports, load without it; drawing one loads it."""
    script = (
        "import sys\n"
        "import calibkit.cli.calibrate, calibkit.cli.identify, calibkit.cli.view\n"
        "import calibkit.api.simulation, calibkit.api.calibration\n"
        "print('before', 'matplotlib' in sys.modules)\n"
        "from calibkit.report.figures import FigureTask\n"
        "FigureTask('ssq_per_iteration', ([3.0, 2.0, 1.0],))(None)\n"
        "print('after', 'matplotlib' in sys.modules)\n")
    assert fresh_interpreter(script).split() == ["before", "False", "after", "True"]


def test_the_commands_that_fit_nothing_do_not_import_scipy_optimize():
    """scipy.optimize (half a second: it imports all of SciPy's optimisers) is imported where
    a least-squares problem is solved: fk, correct and view load without it; numerical IK's
    polishing step loads it, and reaches the target."""
    script = (
        "import sys\n"
        "import numpy as np\n"
        "import calibkit.cli.kinematics, calibkit.cli.correct, calibkit.cli.view\n"
        "print('before', 'scipy.optimize' in sys.modules)\n"
        "import calibkit as ck\n"
        "robot = ck.load_robot('ur5')\n"
        "q = np.array([0.1, -1.0, 1.2, -0.5, 1.1, 0.3])\n"
        "target = ck.forward_kinematics(robot, q)[0]\n"
        "print('fk', 'scipy.optimize' in sys.modules)\n"
        "from calibkit.kinematics.numerical import _polished\n"  # numerical IK's last step
        "from calibkit.model.parametric import ParametricModel\n"
        "q_polished, error = _polished(ParametricModel(robot.chain), target, q + 1e-4,\n"
        "                              np.ones(6, bool))\n"
        "print('ik', 'scipy.optimize' in sys.modules)\n"
        "print('reached', bool(np.linalg.norm(error) < 1e-9))\n")
    assert fresh_interpreter(script).split() == ["before", "False", "fk", "False", "ik",
                                                 "True", "reached", "True"]


def test_the_scene_module_loads_neither_matplotlib_nor_trimesh():
    """``calibkit.visual.scene`` loads without matplotlib (drawn only for the error-scale
    label) and without trimesh (which Pinocchio's viser viewer imports and throws away when
    viser is missing: 1.6 s); Pinocchio's viewers end as they would have (viser's unavailable
    when viser is missing), and trimesh, imported afterwards, works; a label draws."""
    if importlib.util.find_spec("viser") is not None:
        pytest.skip("viser is installed: Pinocchio's viser viewer then uses trimesh")
    script = (
        "import sys\n"
        "import calibkit.visual.scene as scene\n"
        "print('loaded', 'matplotlib' in sys.modules, 'trimesh' in sys.modules)\n"
        "import pinocchio.visualize.viser_visualizer as viser_viewer\n"
        "print('viser', viser_viewer.import_viser_succeed)\n"
        "import trimesh\n"
        "print('trimesh', trimesh.creation.box().volume)\n"
        "print('label', scene._label_png('1 mm')[:4])\n")
    lines = fresh_interpreter(script).splitlines()
    assert lines[0] == "loaded False False"
    assert lines[1] == "viser False"
    assert lines[2] == "trimesh 1.0"
    assert lines[3] == "label b'\\x89PNG'"
