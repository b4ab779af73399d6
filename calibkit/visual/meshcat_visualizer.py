"""Pinocchio's meshcat visualizer, imported without trimesh when viser is not installed.

``pinocchio.visualize`` imports its viser viewer whenever coal is installed, and that module
first imports trimesh (installed for yourdfpy; 1.6 s with networkx) and then viser, which is
not a dependency: the import fails and the viewer is marked unavailable, trimesh's time
spent for nothing. Without viser, :func:`meshcat_visualizer_class` makes the trimesh import
fail at once, which leaves Pinocchio in the same state (its viser viewer unavailable), and
removes the block again: a later ``import trimesh`` (yourdfpy's) works as usual."""

from __future__ import annotations

import importlib.util
import sys
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from pinocchio.visualize import MeshcatVisualizer


def meshcat_visualizer_class() -> type[MeshcatVisualizer]:
    """``pinocchio.visualize.MeshcatVisualizer``."""
    blocked = "trimesh" not in sys.modules and "pinocchio.visualize" not in sys.modules \
        and importlib.util.find_spec("viser") is None
    if blocked:
        sys.modules["trimesh"] = None  # type: ignore[assignment]  # import -> ImportError
    try:
        from pinocchio.visualize import MeshcatVisualizer as visualizer  # noqa: PLC0415
    finally:
        if blocked:
            del sys.modules["trimesh"]
    return visualizer
