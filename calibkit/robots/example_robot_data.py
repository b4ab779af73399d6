"""URDFs shipped by the ``example-robot-data`` wheel (version 6).

Version 6 installs the robot files under ``<site-packages>/cmeel.prefix/share/example-robot-data/
robots`` and no Python loader; the ``example-robot-data-loaders`` package would pin version 5
(and an older Pinocchio), so calibkit locates the files itself.
"""

from __future__ import annotations

import sysconfig
from pathlib import Path

from calibkit.errors import InputError

# name -> (path below robots/, base link, tip frame)
ROBOTS = {
    "ur5": ("ur_description/urdf/ur5_robot.urdf", "base_link", "tool0"),
    "ur10": ("ur_description/urdf/ur10_robot.urdf", "base_link", "tool0"),
    "panda": ("panda_description/urdf/panda.urdf", "panda_link0", "panda_hand_tcp"),
}


def robots_directory() -> Path:
    """The ``robots`` folder of the installed example-robot-data."""
    for key in ("purelib", "platlib", "data"):
        for base in (Path(sysconfig.get_paths()[key]), Path(sysconfig.get_paths()[key]) / ".."):
            candidate = base / "cmeel.prefix" / "share" / "example-robot-data" / "robots"
            if candidate.is_dir():
                return candidate.resolve()
    raise InputError("example-robot-data is not installed (pip install 'example-robot-data>=6')")


def urdf(name: str) -> tuple[Path, str, str]:
    """(URDF path, base link, tip frame) of a robot in :data:`ROBOTS`."""
    relative, base, tip = ROBOTS[name]
    return robots_directory() / relative, base, tip


def package_directories() -> list[str]:
    """Folders to resolve ``package://example-robot-data/...`` mesh paths."""
    return [str(robots_directory().parent.parent)]
