"""How far a parameter vector moves a chain's base or tool segment from the nominal one,
leaving out what its joint's own offset makes of it: a revolute joint's turn about its axis
(joint 1's zero offset, or base_rz standing in for it in the complete model; a tool's twist
about the last joint), a prismatic joint's shift along it, is a calibration's business; a
base metres away, along the axis or not, is another frame. Also :func:`split_twist`, the
swing-twist split of a correction the calibrated URDF folds into its last joint,
:func:`last_joint_axial_change`, the last joint's turn and shift the URDF gives the tool, and
:func:`attachment_miss`, how far a URDF joint frame is from its MDH frame's axis (the URDF is
then not the chain's model)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from calibkit.model.chain import JointType, KinematicChain

# A base or tool segment farther than this from the nominal one (turns about and shifts
# along its joint's axis left out) is not a robot's error but another frame: the tracker's
# that a base identified carries, or that a complete model's base_* absorb from tracker data
# said to be in the robot frame
ANOTHER_FRAME_M = 0.05
ANOTHER_FRAME_RAD = 0.05


def split_twist(correction: pin.SE3) -> tuple[pin.SE3, pin.SE3]:
    """(Rz(phi) Tz(delta), remainder) with ``correction = Rz(phi) Tz(delta) remainder``: the
    twist about and translation along z (swing-twist split), and what is left, which turns
    about an axis normal to z and moves normal to z. The remainder is the identity exactly
    when ``correction`` is a motion along and about z."""
    quaternion = pin.Quaternion(correction.rotation)
    phi = 2.0 * np.arctan2(quaternion.z, quaternion.w)
    twist = pin.SE3(pin.exp3(np.array([0.0, 0.0, phi])),
                    np.array([0.0, 0.0, correction.translation[2]]))
    return twist, twist.actInv(correction)


# m and rad: the URDF must be the chain's model to this accuracy (the calibrated URDF, the
# calibrated geometry's torques)
ATTACHMENT_TOL = 1e-9


def attachment_miss(attachment: pin.SE3, urdf_axis: np.ndarray) -> float:
    """How far X_k = M_k(0)^-1 U_k(0) (the MDH frame of joint k to its URDF joint frame) is
    from commuting with the joint's motion (m and rad): the URDF axis ``urdf_axis`` (in its
    joint frame) turned into the MDH frame, against z, and the URDF origin's distance from
    the MDH z axis. Above ATTACHMENT_TOL the URDF is not the chain's model."""
    axis_in_mdh = attachment.rotation @ np.asarray(urdf_axis, dtype=float)
    return max(float(np.linalg.norm(axis_in_mdh - [0.0, 0.0, 1.0])),
               float(np.linalg.norm(attachment.translation[:2])))


def last_joint_axial_change(chain: KinematicChain, values: np.ndarray,
                             nominal: np.ndarray) -> pin.SE3:
    """Rz(dtheta) Tz(dd): how the calibrated ``values`` turn the last joint's frame about
    and move it along the joint's axis, beyond the nominal (its theta and d changed); it
    commutes with the joint's motion (for a revolute as for a prismatic joint), so it may
    sit on either side of it. The calibrated URDF gives it to the tool frame: the data
    cannot tell it from the tool's, and the last link's body (a flange, tool0) stays where the
    URDF has it."""
    n = chain.n_joints
    kept = np.array(values, dtype=float)
    for name in (f"theta{n}", f"d{n}"):
        if name in chain.table.names:
            kept[chain.table.index(name)] = nominal[chain.table.index(name)]
    change = chain.segment_transform(n - 1, kept).actInv(chain.segment_transform(n - 1, values))
    twist, remainder = split_twist(change)
    if not np.allclose(remainder.homogeneous, np.eye(4), atol=1e-12):
        raise ValueError("the last joint's theta and d moved its frame off its axis")
    return twist


def set_up_change(chain: KinematicChain, values: np.ndarray, tool: bool = False
                  ) -> tuple[float, float]:
    """(m, rad): the translation and rotation angle by which ``values`` move the base segment
    (reference frame to joint 1's frame; ``tool``: the last joint's frame to the tip) from
    the nominal one, without what that joint's own offset makes of it: a revolute joint's
    turn about its axis (the translation, along the axis too, counts), a prismatic joint's
    shift along it (the rotation counts)."""
    nominal = chain.table.nominal()
    k = chain.n_joints if tool else 0
    joint = chain.joint_types[-1 if tool else 0]
    before, after = chain.segment_transform(k, nominal), chain.segment_transform(k, values)
    # in the joint's own frame, whose z is its axis: at the segment's end for the base,
    # at its start for the tool
    change = after * before.inverse() if tool else before.actInv(after)
    translation, rotation = np.array(change.translation), np.array(change.rotation)
    if joint is JointType.REVOLUTE:  # the turn about z left out: the axis' tilt (swing)
        angle = float(np.arccos(np.clip(rotation[2, 2], -1.0, 1.0)))
        return float(np.linalg.norm(translation)), angle
    translation[2] = 0.0  # prismatic: its shift along z left out
    return float(np.linalg.norm(translation)), float(np.linalg.norm(pin.log3(rotation)))
