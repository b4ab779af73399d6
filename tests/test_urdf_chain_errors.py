"""Bad URDF chains are refused with a one-line InputError naming the file."""

from __future__ import annotations

import pytest

from calibkit.errors import InputError
from calibkit.model.urdf_chain import UrdfChain
from calibkit.robots import example_robot_data

PANDA, PANDA_BASE, PANDA_TIP = example_robot_data.urdf("panda")


def test_unknown_frame_lists_the_valid_ones():
    with pytest.raises(InputError, match="unknown frame 'nope'.*panda_link0") as info:
        UrdfChain(PANDA, PANDA_BASE, "nope")
    assert "\n" not in str(info.value) and str(PANDA) in str(info.value)


def test_not_serial_between_links():
    # the two fingers hang on different branches below the hand
    with pytest.raises(InputError, match="no serial chain"):
        UrdfChain(PANDA, "panda_leftfinger", "panda_rightfinger")


def test_tip_above_base():
    with pytest.raises(InputError, match="no serial chain"):
        UrdfChain(PANDA, "panda_hand", PANDA_BASE)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match="not found"):
        UrdfChain(tmp_path / "missing.urdf", "a", "b")


def test_not_a_urdf(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text("<robot name='x'><link name='a'/><joint name='j' type='revolute'>")
    with pytest.raises(InputError, match="broken.urdf"):
        UrdfChain(path, "a", "b")
