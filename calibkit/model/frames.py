"""Frames of a Pinocchio model by the URDF's names. A link's frame is what calibkit means by a
frame name. A joint named like a link (the SO-100's ``gripper``, every leg joint of ANYmal C,
the Z1's fixed ``gripperStator``) would give Pinocchio two frames of one name; it is renamed
with :data:`CLASHING_JOINT_SUFFIX` before Pinocchio reads the URDF
(``urdf_chain.pinocchio_urdf_text``): :func:`joint_id` finds it by its URDF name, and the
frame of the renamed joint is none of the URDF's frames (:func:`has_frame`,
:func:`urdf_frame_names`). :func:`frame_index` still prefers the link's frame where a model
read as it is has two of one name."""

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


# A joint named like a link gives Pinocchio two frames of one name, and its buildReducedModel
# then fails ("Several frames match the filter"); such a joint, fixed or moving, is renamed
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


def has_frame(model: pin.Model, name: str) -> bool:
    """Whether the URDF that ``model`` was read from has a link or joint ``name`` (the
    internal names of renamed joints are not the URDF's)."""
    return not name.endswith(CLASHING_JOINT_SUFFIX) and bool(model.existFrame(name))


def urdf_frame_names(model: pin.Model) -> list[str]:
    """The URDF's link and joint names among ``model``'s frames, sorted (renamed joints by
    their URDF names, each name once, without Pinocchio's ``universe``)."""
    return sorted({urdf_joint_name(frame.name) for frame in model.frames} - {"universe"})
