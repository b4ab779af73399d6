"""Shared fixtures: robots are loaded once per session."""

from __future__ import annotations

from pathlib import Path

import pytest

from calibkit.robots.registry import load_robot

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"


@pytest.fixture(scope="session")
def irb6600():
    return load_robot("irb6600")


@pytest.fixture(scope="session")
def ur5():
    return load_robot("ur5")


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT
