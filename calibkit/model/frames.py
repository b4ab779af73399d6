"""Frames of a Pinocchio model by name, where a URDF gives a link and a joint the same name
(the Z1's tip link ``gripperStator`` on a fixed joint of that name): Pinocchio then has two
frames of that name and wants their type. A link's frame is what calibkit means by a frame
name. (A moving joint named like a link, the SO-100's ``gripper``, is renamed before
Pinocchio reads the URDF: ``urdf_chain.pinocchio_urdf_text``.)"""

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
