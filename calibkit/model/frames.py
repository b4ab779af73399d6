"""Frames of a Pinocchio model by name, where a URDF gives a link and a joint the same name
(the Z1's tip link ``gripperStator`` on a fixed joint of that name): Pinocchio then has two
frames of that name and wants their type. A link's frame is what calibkit means by a frame
name. A moving joint named like a link (the SO-100's ``gripper``, every leg joint of ANYmal C)
is renamed with :data:`CLASHING_JOINT_SUFFIX` before Pinocchio reads the URDF
(``urdf_chain.pinocchio_urdf_text``): :func:`joint_id` finds it by its URDF name."""

from __future__ import annotations

import pinocchio as pin

# the kinds of frame a name can mean, in the order calibkit prefers them: a link (BODY), a
# frame added by the user (OP_FRAME), a fixed joint, a moving joint
_PREFERENCE = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT,
               pin.FrameType.JOINT, pin.FrameType.SENSOR)


def frame_index(model: pin.Model, name: str) -> int:
    """The index of the frame ``name`` in ``model``: its link's frame if a joint is called
    the same; a KeyError naming it if there is none."""
    for kind in _PREFERENCE:
        if model.existFrame(name, kind):
            return int(model.getFrameId(name, kind))
    raise KeyError(f"no frame '{name}'")


# A moving joint named like a link gives Pinocchio two frames of one name, and its
# buildReducedModel then fails ("Several frames match the filter"); such a joint is renamed
# with this suffix in the text Pinocchio reads (the user's document is never changed).
CLASHING_JOINT_SUFFIX = "__calibkit_joint"


def joint_id(model: pin.Model, name: str) -> int:
    """The index of the joint the URDF calls ``name`` in a model Pinocchio read from
    ``pinocchio_urdf_text`` (renamed with CLASHING_JOINT_SUFFIX where a link has its name);
    a KeyError naming it if there is none."""
    for candidate in (name, name + CLASHING_JOINT_SUFFIX):
        if model.existJointName(candidate):
            return int(model.getJointId(candidate))
    raise KeyError(f"no joint '{name}'")


def urdf_joint_name(pinocchio_name: str) -> str:
    """The URDF's name of a joint Pinocchio calls ``pinocchio_name``."""
    return pinocchio_name.removesuffix(CLASHING_JOINT_SUFFIX)
