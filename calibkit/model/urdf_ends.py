"""Where the chains of a URDF start and end: its root link (the child of no joint) and its
leaves (links that are the parent of none), for a robot given without ``base`` or ``tip``."""

from __future__ import annotations

from pathlib import Path

from calibkit.model.urdf_chain import parsed_urdf, read_urdf_text


def urdf_chain_ends(path: Path) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(root links, leaf links) of the URDF at ``path``, each in the file's order (one root
    in a valid URDF)."""
    document = parsed_urdf(read_urdf_text(path))
    links = [link.get("name") for link in document.findall("link")]
    joints = document.findall("joint")  # the robot's (a <transmission> holds <joint> too)
    parents = {j.find("parent").get("link") for j in joints if j.find("parent") is not None}
    children = {j.find("child").get("link") for j in joints if j.find("child") is not None}
    return (tuple(n for n in links if n not in children),
            tuple(n for n in links if n not in parents))
