"""The calibrated URDF: the user's own URDF with only what calibration changed.

Each link's body is attached to its modified-DH frame by a constant transform X_k = M_k(0)^-1
U_k(0) (MDH frame k to URDF joint frame k, both at q = 0 in the base link frame). X_k maps the
URDF joint axis onto z and translates along it, so it commutes with the joint motion and the
calibrated URDF joint frame is U_k(q) = M_k^cal(q) X_k for every q. Hence the new origin of
chain joint k is ``F_k^-1 X_{k-1}^-1 S_{k-1}^cal X_k`` (S: the calibrated MDH segment, F_k:
the unchanged fixed joints between joint k-1's child link and joint k's parent link), and
every mesh, inertial and collision of every link stays where it was on its body.

Two frames are added, never moving the robot's root:

* ``calibkit_measurement`` below the chain's base link: the frame in which the data were
  measured (the identified base ``base_fixed * base_*`` relative to the nominal base; the
  base link itself when the data were in the robot frame, whose base_* then place joint 1);
* ``calibkit_tool`` below the user's tip link: the identified tip frame, with the last
  joint's calibrated turn about and shift along its own axis (its theta and d), which the
  data cannot tell from the tool's: the last link's body, and frames on it such as a flange
  or tool0, stay where the URDF has them (a probe 111 mm out along the last axis and turned
  0.3 rad about it had moved link 6, its flange and tool0 by as much, when that part was
  folded into the last joint's origin).

and, for position data, ``calibkit_marker<k>`` below the tool frame at each marker offset.
A name already in the URDF gets a suffix (``_2``, ``_3``, ...).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from calibkit.errors import InputError
from calibkit.export.urdf_document import FIXED, UrdfDocument
from calibkit.model.base_fold import BASE_NAMES
from calibkit.model.chain import KinematicChain
from calibkit.model.segment_change import (
    ATTACHMENT_TOL,
    attachment_miss,
    last_joint_axial_change,
)
from calibkit.model.urdf_writer import chain_to_urdf
from calibkit.robots.registry import Robot
from calibkit.units import PPM_PER_UNIT

MEASUREMENT_FRAME = "calibkit_measurement"
TOOL_FRAME = "calibkit_tool"
MARKER_FRAME = "calibkit_marker"


@dataclass(frozen=True)
class CalibratedUrdf:
    """URDF text and the names of its frames: ``base_link`` and ``tip_link`` (the user's),
    ``measurement_frame``, ``tool_frame`` and ``marker_frames`` (added links)."""

    text: str
    base_link: str
    tip_link: str
    measurement_frame: str
    tool_frame: str
    marker_frames: tuple[str, ...] = ()


def joint_gain_note(joint_gains: np.ndarray) -> str | None:
    """What a URDF of a calibration with non-zero joint gains k (N,) leaves out (None when
    every gain is 0): URDF cannot scale a joint, so its joints move as commanded."""
    gains = np.asarray(joint_gains, dtype=float)
    if not np.any(gains):
        return None
    shown = ", ".join(f"gain{k} {v * PPM_PER_UNIT:.4g} ppm" for k, v in enumerate(gains, 1)
                      if v != 0.0)
    return ("calibrated.urdf leaves out the identified joint gains (URDF cannot scale a "
            f"joint: {shown}): joint i moves (1 + gain_i) q_i for the commanded q_i, so a "
            "URDF user multiplies each commanded joint by 1 + gain_i, and calibkit fk, ik, "
            "correct and view apply parameters.csv's gain rows")


def calibrated_urdf(robot: Robot, chain: KinematicChain, values: np.ndarray,
                    marker_offsets_m: np.ndarray | None = None,
                    marker_ids: Sequence[int] = (), comment: str = "",
                    base_identified: bool = True,
                    joint_gains: np.ndarray | None = None) -> CalibratedUrdf:
    """The URDF of ``robot`` corrected for the identified ``chain`` with ``values`` (m, rad).

    ``chain`` is the chain that was identified: ``robot.chain``, or the same with the guessed
    measurement frame in its ``base_fixed``. ``marker_offsets_m`` (K, 3) are marker positions
    in the tip frame for ``marker_ids``. ``base_identified``: the base parameters (base_x ..
    base_rz) place the measurement frame, which the fit found (they then go into
    ``calibkit_measurement``); False when the data were in the robot's frame (a known base, a
    registration): they are the robot's own geometry, the place of joint 1 on the base link,
    and go into joint 1's origin (``calibkit_measurement`` is then the base link itself).
    Without a URDF (``robot.urdf_path`` None) the chain is written as a stick figure
    (:func:`calibkit.model.urdf_writer.chain_to_urdf`). URDF has no joint scale: non-zero
    ``joint_gains`` (N,; since 0.2.26) are named in the file's comment
    (:func:`joint_gain_note`), not applied.
    """
    note = None if joint_gains is None else joint_gain_note(joint_gains)
    if note is not None:
        comment = f"{comment}; {note}" if comment else note
    values = chain.check_values(values)
    offsets = np.zeros((0, 3)) if marker_offsets_m is None else \
        np.asarray(marker_offsets_m, dtype=float).reshape(-1, 3)
    if len(offsets) != len(marker_ids):
        raise ValueError(f"{len(offsets)} marker offsets for {len(marker_ids)} marker ids")
    if chain.table.names != robot.chain.table.names:
        raise ValueError(f"chain '{chain.name}' does not have the parameters of robot "
                         f"'{robot.name}'")
    if robot.urdf_path is None:
        return CalibratedUrdf(chain_to_urdf(chain, values, comment=comment), chain.base_name,
                              chain.tip_name, chain.base_name, chain.tip_name)

    document = UrdfDocument(robot.urdf_path)
    base_link = document.frame_link(chain.base_name)
    tip_link = document.frame_link(chain.tip_name)
    layout = _ChainLayout(document, base_link, tip_link, chain.joint_names)
    attachments = _attachments(layout, robot.chain)

    if base_identified:
        measurement_T_base, segment0 = _split_base(chain, values, robot.chain)
    else:
        measurement_T_base, segment0 = pin.SE3.Identity(), chain.segment_transform(0, values)
    segments = [segment0] + [chain.segment_transform(k, values)
                             for k in range(1, chain.n_joints + 1)]
    # the last joint's turn about and shift along its own axis (its theta and d changed):
    # the data cannot tell it from the tool's, so it goes with the tool, and the last link's
    # body (a flange, tool0) stays where the URDF has it
    axial = last_joint_axial_change(chain, values, robot.chain.table.nominal())
    segments[-2] = segments[-2] * axial.inverse()
    joint_frames = [pin.SE3.Identity(), *attachments]
    for k, joint in enumerate(layout.chain_joints):
        origin = layout.fixed_before[k].inverse() * joint_frames[k].inverse() * \
            segments[k] * joint_frames[k + 1]
        document.set_origin(joint, origin)
    # tool frame in the tip link: (X_N G)^-1 Delta S_tool, Delta the axial change above
    # (with the nominal X_N G = S_tool: the identity when nothing changed)
    tip_T_tool = (attachments[-1] * layout.fixed_after).inverse() * axial * segments[-1]

    normalised = sum(document.normalise_axis(joint) for joint in layout.chain_joints)
    relative_meshes = document.absolute_mesh_paths()
    document.add_comment(
        "added by calibkit: the measurement frame (below the base link), the calibrated tool "
        "frame (below the tip link) and marker frames; the chain's joint origins are "
        "calibrated" + (f" ({comment})" if comment else "")
        + (f"; {relative_meshes} relative mesh path(s) made absolute (from "
           f"{robot.urdf_path.parent.resolve()})" if relative_meshes else "")
        + (f"; {normalised} prismatic joint axis/axes written as unit vectors" if normalised
           else ""))
    measurement, _ = document.add_fixed_frame(base_link, MEASUREMENT_FRAME,
                                              measurement_T_base.inverse())
    tool, _ = document.add_fixed_frame(tip_link, TOOL_FRAME, tip_T_tool)
    markers = tuple(
        document.add_fixed_frame(tool, f"{MARKER_FRAME}{k}", pin.SE3(np.eye(3), offset))[0]
        for k, offset in zip(marker_ids, offsets))
    return CalibratedUrdf(document.to_string(), base_link, tip_link, measurement, tool, markers)


def check_urdf_writable(robot: Robot) -> None:
    """The InputError that :func:`calibrated_urdf` would raise for ``robot``'s chain (a base
    link that is not above the tip, a document that is not a plain URDF), raised now: a
    calibration checks this before its fit rather than fail after it."""
    if robot.urdf_path is None:
        return
    path = Path(robot.urdf_path)
    try:
        state = path.stat()
    except OSError:
        state = None  # UrdfDocument names what is wrong with the file
    _check_writable(str(path), None if state is None else (state.st_mtime_ns, state.st_size),
                    robot.chain.base_name, robot.chain.tip_name, robot.chain.joint_names)


@lru_cache(maxsize=64)
def _check_writable(path: str, version: tuple[int, int] | None, base: str, tip: str,
                    joint_names: tuple[str, ...]) -> None:
    """:func:`check_urdf_writable` for one version of a file (its parse costs a millisecond;
    a script identifies many times on one robot)."""
    document = UrdfDocument(path)
    _ChainLayout(document, document.frame_link(base), document.frame_link(tip), joint_names)


class _ChainLayout:
    """The URDF joints from the base link to the tip link: the chain's joints in order, the
    fixed joints before each (``fixed_before[k]``: their product, joint k-1's child link to
    joint k's parent link) and after the last (``fixed_after``: to the tip link)."""

    def __init__(self, document: UrdfDocument, base_link: str, tip_link: str,
                 joint_names: tuple[str, ...]) -> None:
        self.document = document
        self.chain_joints: list[etree._Element] = []
        self.fixed_before: list[pin.SE3] = []
        fixed = pin.SE3.Identity()
        for joint in document.joints_between(base_link, tip_link):
            if document.joint_type(joint) == FIXED:
                fixed = fixed * document.origin(joint)
                continue
            self.chain_joints.append(joint)
            self.fixed_before.append(fixed)
            fixed = pin.SE3.Identity()
        self.fixed_after = fixed
        found = tuple(j.get("name") for j in self.chain_joints)
        if found != joint_names:
            raise InputError(f"the joints from '{base_link}' to '{tip_link}' are "
                             f"{', '.join(found)}; the model has {', '.join(joint_names)}",
                             file=str(document.path))


def _attachments(layout: _ChainLayout, nominal: KinematicChain) -> list[pin.SE3]:
    """X_k = M_k(0)^-1 U_k(0) for k = 1..N; checks that each commutes with its joint and that
    the nominal tip is the URDF's (else the URDF is not the robot's model)."""
    document = layout.document
    placements = nominal.placements(None)
    mdh = pin.SE3.Identity()
    urdf = pin.SE3.Identity()
    attachments = []
    for k, joint in enumerate(layout.chain_joints):
        mdh = mdh * placements[k]
        urdf = urdf * layout.fixed_before[k] * document.origin(joint)
        attachment = mdh.actInv(urdf)
        miss = attachment_miss(attachment, document.axis(joint))
        if miss > ATTACHMENT_TOL:
            raise InputError(f"joint '{joint.get('name')}' of the URDF is not joint {k + 1} of "
                             f"the robot's model (off by {miss:.3g} m/rad)",
                             file=str(document.path))
        attachments.append(attachment)
        urdf = attachment  # continue in MDH frame k: M_k^-1 U_k = X_k
        mdh = pin.SE3.Identity()
    tip_miss = pin.log6(placements[-1].actInv(attachments[-1] * layout.fixed_after)).vector
    if np.abs(tip_miss).max() > ATTACHMENT_TOL:
        raise InputError(f"the URDF's tip frame is not the robot model's (off by "
                         f"{np.abs(tip_miss).max():.3g} m/rad)", file=str(document.path))
    return attachments


def base_T_measurement(chain: KinematicChain, values: np.ndarray,
                       nominal: KinematicChain) -> pin.SE3:
    """The measurement frame that an identified base (``values``' base_*, m and rad, on the
    fitted ``chain``) places, in the robot's base frame (``nominal``: the robot's own chain):
    where the calibrated URDF puts ``calibkit_measurement`` below the base link."""
    return _split_base(chain, values, nominal)[0].inverse()


def _split_base(chain: KinematicChain, values: np.ndarray,
                nominal: KinematicChain) -> tuple[pin.SE3, pin.SE3]:
    """(measurement_T_base, segment 0 from the base link): the identified base
    ``base_fixed * Trans Rot(base_*)`` relative to the nominal ``base_fixed``, and the rest of
    segment 0 (theta0, d0, link 1) after the nominal ``base_fixed``."""
    elements = chain.segments[0]
    base_indices = tuple(chain.table.index(n) for n in BASE_NAMES)
    nominal_fixed = nominal.segments[0][0]
    if not isinstance(elements[0], pin.SE3) or tuple(elements[1:7]) != base_indices \
            or not isinstance(nominal_fixed, pin.SE3):
        raise ValueError(f"chain '{chain.name}' does not start with base_fixed and base_*")
    identified = elements[0]
    for k in base_indices:
        identified = identified * chain.table[k].transform(float(values[k]))
    rest = pin.SE3.Identity()
    for element in elements[7:]:
        rest = rest * (element if isinstance(element, pin.SE3)
                       else chain.table[element].transform(float(values[element])))
    return identified * nominal_fixed.inverse(), nominal_fixed * rest
