"""Table 4.1 layout: one row per link (0, 1..N, L) with the status of a, d, alpha, theta,
beta, and b on a chain with a link coaxial with the one before it (I identifiable, N not
identifiable, - not in the model / no effect), then the base, tool and marker parameters of
the model, and the joint compliances c1..cN when they are candidates."""

from __future__ import annotations

from calibkit.identification.identifiability import Identifiability
from calibkit.identification.problem import ParameterSpace
from calibkit.model.joint_gains import JOINT_GAIN_LINK

LINK_COLUMNS = ("a", "d", "alpha", "theta", "beta")
COAXIAL_COLUMN = "b"  # a column only where some link has one
EXTRA_COLUMNS = ("x", "y", "z", "rx", "ry", "rz")


def link_columns(space: ParameterSpace) -> tuple[str, ...]:
    """The link columns of ``space``'s layout: LINK_COLUMNS, then b if any link has one."""
    names = set(space.table.names)
    links = range(1, space.chain.n_joints + 1)
    coaxial = any(f"{COAXIAL_COLUMN}{i}" in names for i in links)
    return LINK_COLUMNS + ((COAXIAL_COLUMN,) if coaxial else ())


def identifiability_rows(space: ParameterSpace, result: Identifiability) -> list[list[str]]:
    """Rows of the layout: link, then one status per column."""
    table = space.table
    links = ["0", *(str(i) for i in range(1, space.chain.n_joints + 1)), "L"]
    rows = []
    for link in links:
        cells = []
        for column in link_columns(space):
            name = f"{column}{link}"
            cells.append(result.status(table.index(name)) if name in table.names else "-")
        rows.append([link, *cells])
    candidates = set(result.candidates)
    groups = ["base", "tool", *(f"marker{k}" for k in space.marker_ids), "compliance",
              JOINT_GAIN_LINK]
    for group in groups:
        indices = [i for i, p in enumerate(table) if p.link == group]
        if not candidates.intersection(indices):
            continue
        cells = []
        for i in indices:
            label = table[i].name if table[i].is_compliance or table[i].is_joint_gain \
                else table[i].name.split('_')[-1]
            cells.append(f"{label}:{result.status(i)}")
        rows.append([group, *cells])
    return rows


def format_layout(space: ParameterSpace, result: Identifiability, title: str) -> str:
    """Plain-text table for the terminal."""
    rows = identifiability_rows(space, result)
    lines = [title, f"{'link':<8}" + "".join(f"{c:>7}" for c in link_columns(space))]
    for row in rows:
        if row[0] in ("base", "tool", "compliance") or row[0].startswith("marker"):
            lines.append(f"{row[0]:<8} " + " ".join(row[1:]))
        elif row[0] == JOINT_GAIN_LINK:
            lines.append("gains    " + " ".join(row[1:]))
        else:
            lines.append(f"{row[0]:<8}" + "".join(f"{c:>7}" for c in row[1:]))
    names = [space.table[i].name for i in result.identifiable]
    lines.append(f"{len(names)} identifiable: {', '.join(names)}")
    if result.not_identifiable:
        lines.append("not identifiable: "
                     + ", ".join(space.table[i].name for i in result.not_identifiable))
    return "\n".join(lines)
