"""A URDF read as an XML document (lxml) and edited in place: the tree of links and joints,
joint origins read and written, fixed frames added. Everything not touched (meshes,
inertials, collisions, limits, transmissions, gazebo and ros2_control tags, comments) stays
as it was written."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pinocchio as pin
from lxml import etree

from calibkit.errors import InputError
from calibkit.io.csv_table import format_number

FIXED = "fixed"
_DEFAULT_AXIS = np.array([1.0, 0.0, 0.0])  # URDF's default joint axis


class UrdfDocument:
    """The links and joints (direct children of ``<robot>``) of one URDF file.

    Joints nested elsewhere (``<transmission><joint>``, ``<ros2_control><joint>``) are not
    joints of the tree and are never touched.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        parser = etree.XMLParser(remove_comments=False, remove_blank_text=False,
                                 resolve_entities=False)
        try:
            raw = self.path.read_bytes()
            self.root = etree.fromstring(raw, parser)
        except (OSError, etree.XMLSyntaxError) as exc:
            raise InputError(f"not a readable URDF ({str(exc).splitlines()[0]})",
                             file=str(self.path)) from None
        # the XML declaration as written (lxml would rewrite it)
        declaration = re.match(rb"\s*(<\?xml[^>]*\?>)", raw)
        self.declaration = declaration.group(1).decode("ascii", "replace") if declaration \
            else None
        if self.root.tag != "robot":
            raise InputError(f"the root element is <{self.root.tag}>, expected <robot>",
                             file=str(self.path))
        self.links = {e.get("name"): e for e in self.root.findall("link")}
        self.joints = {e.get("name"): e for e in self.root.findall("joint")}
        self._parent_joint = {self.child(j): j for j in self.joints.values()}

    # --- the tree -------------------------------------------------------------------------
    def parent(self, joint: etree._Element) -> str:
        """The name of ``joint``'s parent link."""
        return self._link_of(joint, "parent")

    def child(self, joint: etree._Element) -> str:
        """The name of ``joint``'s child link."""
        return self._link_of(joint, "child")

    def _link_of(self, joint: etree._Element, role: str) -> str:
        element = joint.find(role)
        name = None if element is None else element.get("link")
        if name is None:
            raise InputError(f"joint '{joint.get('name')}' has no <{role} link=...>",
                             file=str(self.path))
        return name

    def frame_link(self, frame: str) -> str:
        """The link whose frame is ``frame``: the link of that name, else the child link of
        the joint of that name (a URDF joint's frame is its child link's frame)."""
        if frame in self.links:
            return frame
        if frame in self.joints:
            return self.child(self.joints[frame])
        raise InputError(f"no link or joint named '{frame}'", file=str(self.path))

    def joints_between(self, base_link: str, tip_link: str) -> list[etree._Element]:
        """Joint elements from ``base_link`` down to ``tip_link``, in that order."""
        joints: list[etree._Element] = []
        link = tip_link
        while link != base_link:
            joint = self._parent_joint.get(link)
            if joint is None or len(joints) > len(self.joints):
                common = self._common_ancestor(base_link, tip_link)
                hint = "" if common is None else \
                    f"; their common parent link is '{common}': a base there works"
                raise InputError(f"'{tip_link}' is not below '{base_link}' in the URDF tree, "
                                 "so a calibrated copy of the URDF cannot correct the chain "
                                 f"between them (the base link must be above the tip){hint}",
                                 file=str(self.path))
            joints.append(joint)
            link = self.parent(joint)
        return joints[::-1]

    def _common_ancestor(self, first: str, second: str) -> str | None:
        """The nearest link above (or at) both links, None if they are in separate trees."""
        above: list[str] = []
        link: str | None = first
        while link is not None and link not in above:
            above.append(link)
            joint = self._parent_joint.get(link)
            link = None if joint is None else self.parent(joint)
        link, seen = second, set()
        while link is not None and link not in seen:
            if link in above:
                return link
            seen.add(link)
            joint = self._parent_joint.get(link)
            link = None if joint is None else self.parent(joint)
        return None

    # --- joint geometry -------------------------------------------------------------------
    def joint_type(self, joint: etree._Element) -> str:
        """``joint``'s type attribute (revolute, prismatic, fixed, ...)."""
        return joint.get("type", "")

    def origin(self, joint: etree._Element) -> pin.SE3:
        """parent_T_joint at zero motion (m, rad); the identity when there is no origin."""
        element = joint.find("origin")
        xyz = self._vector(joint, element, "xyz", np.zeros(3))
        rpy = self._vector(joint, element, "rpy", np.zeros(3))
        return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)

    def axis(self, joint: etree._Element) -> np.ndarray:
        """Unit joint axis in the joint frame."""
        axis = self._vector(joint, joint.find("axis"), "xyz", _DEFAULT_AXIS)
        norm = float(np.linalg.norm(axis))
        if norm == 0.0:
            raise InputError(f"joint '{joint.get('name')}' has a zero axis", file=str(self.path))
        return axis / norm

    def _vector(self, joint: etree._Element, element, attribute: str,
                default: np.ndarray) -> np.ndarray:
        text = None if element is None else element.get(attribute)
        if text is None:
            return default.copy()
        try:
            values = np.array([float(v) for v in text.split()])
        except ValueError:
            values = np.zeros(0)
        if values.shape != (3,):
            raise InputError(f"joint '{joint.get('name')}': {attribute}=\"{text}\" is not three "
                             "numbers", file=str(self.path))
        return values

    def set_origin(self, joint: etree._Element, placement: pin.SE3) -> None:
        """Write ``placement`` into the joint's ``<origin>`` (added if missing), exactly."""
        element = joint.find("origin")
        if element is None:
            element = etree.SubElement(joint, "origin")
        element.set("xyz", _triple(placement.translation))
        element.set("rpy", _triple(pin.rpy.matrixToRpy(placement.rotation)))

    def normalise_axis(self, joint: etree._Element) -> bool:
        """Write a prismatic joint's ``<axis>`` as a unit vector if it is not one (URDF
        readers differ: Pinocchio, and so the calibrated model, normalises it, yourdfpy
        moves the joint by q times its length); whether it was rewritten. A revolute
        joint's axis stays as the user wrote it: every reader turns about its direction,
        which the calibration never changes (a joint's new origin is expressed in its own
        URDF joint frame, in which the axis stays put)."""
        element = joint.find("axis")
        if element is None or self.joint_type(joint) != "prismatic":
            return False
        axis = np.array([float(v) for v in element.get("xyz", "1 0 0").split()])
        length = float(np.linalg.norm(axis))
        if abs(length - 1.0) <= 1e-12:
            return False
        element.set("xyz", _triple(axis / length))
        return True

    # --- additions ------------------------------------------------------------------------
    def unused_name(self, wanted: str) -> str:
        """``wanted``, or ``wanted_2``, ``wanted_3``, ... if a link or joint has that name."""
        taken = set(self.links) | set(self.joints)
        name, k = wanted, 1
        while name in taken:
            k += 1
            name = f"{wanted}_{k}"
        return name

    def absolute_mesh_paths(self) -> int:
        """Make every relative mesh ``filename`` (no URI scheme such as package://, not
        absolute) the absolute path it names from the URDF's folder, so that the document
        still finds its meshes when written elsewhere; returns how many were changed."""
        changed = 0
        for mesh in self.root.iter("mesh"):
            name = mesh.get("filename")
            if not name or "://" in name or Path(name).is_absolute():
                continue
            mesh.set("filename", str((self.path.parent / name).resolve()))
            changed += 1
        return changed

    def add_comment(self, text: str) -> None:
        """Append an XML comment (``--`` cannot appear in one and becomes ``- -``)."""
        while "--" in text:
            text = text.replace("--", "- -")
        self._append(etree.Comment(f" {text.rstrip('-')} "))

    def add_fixed_frame(self, parent_link: str, wanted_link: str,
                        parent_T_frame: pin.SE3) -> tuple[str, str]:
        """Add link ``wanted_link`` (renamed if taken) below ``parent_link`` by a fixed joint
        with origin ``parent_T_frame``; returns (link name, joint name)."""
        link_name = self.unused_name(wanted_link)
        link = etree.Element("link", name=link_name)
        self.links[link_name] = link
        joint_name = self.unused_name(f"{link_name}_joint")
        joint = etree.Element("joint", name=joint_name, type=FIXED)
        etree.SubElement(joint, "parent", link=parent_link)
        etree.SubElement(joint, "child", link=link_name)
        self.set_origin(joint, parent_T_frame)
        joint.text = "\n    "
        for element in joint:
            element.tail = "\n    "
        element.tail = "\n  "
        self.joints[joint_name] = joint
        self._parent_joint[link_name] = joint
        self._append(link)
        self._append(joint)
        return link_name, joint_name

    def _append(self, element: etree._Element) -> None:
        """Append at the end of <robot>, indented like a top-level element."""
        children = list(self.root)
        indent = "\n  "
        if children:
            last = children[-1]
            closing = last.tail if last.tail is not None else "\n"
            last.tail = indent
            element.tail = closing
        else:
            self.root.text = indent
            element.tail = "\n"
        self.root.append(element)

    def to_string(self) -> str:
        """The document as text: the input's XML declaration, the comments and processing
        instructions around ``<robot>`` one per line, then ``<robot>`` itself."""
        before: list[etree._Element] = []
        after: list[etree._Element] = []
        sibling = self.root.getprevious()
        while sibling is not None:
            before.insert(0, sibling)
            sibling = sibling.getprevious()
        sibling = self.root.getnext()
        while sibling is not None:
            after.append(sibling)
            sibling = sibling.getnext()
        parts = [] if self.declaration is None else [self.declaration]
        parts += [etree.tostring(e, encoding="unicode", with_tail=False)
                  for e in (*before, self.root, *after)]
        return "\n".join(parts) + "\n"


def _triple(values) -> str:
    return " ".join(format_number(v) for v in values)
