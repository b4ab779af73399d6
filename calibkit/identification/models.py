"""Parameter models: which parameters are candidates for identification, in the column order
that decides, among dependent parameters, which one is kept (Sec. 4.2.1: the ones the
controller can change first; a parameter that depends only on earlier columns is marked N).

- ``thesis``: the marker offsets, then the modified-DH/Hayati parameters of links 1..N (beta
  instead of d on Hayati links, and b on a link (nearly) coaxial with the one before), then those of
  L, then theta0, d0 (Table 4.1 for the IRB 6600,
  whose pose data have no markers).
- ``complete``: full 6-DoF base and tool (or 3 offsets per marker), then every link parameter:
  a complete, minimal, parametrically continuous model of 4R + 2P + 6 (or + 3 per marker);
  on a link (nearly) coaxial with the one before, its four are alpha, beta, a and b (the two
  tilts and shifts of its axis line; its theta only adds to the theta before it, marked N).
- ``offsets``: base and tool (or markers), then the joint zero offsets (theta for revolute,
  d for prismatic joints).

Joint compliances (``compliance``: the joints whose c_i are candidates) go after every
geometric candidate, in joint order: a compliance that depends on geometric columns is the
one marked N (e.g. c1 of a floor-mounted arm, whose joint carries no gravity torque).
Joint gains (``gains``: the joints whose gain_j is a candidate, since 0.2.26) go last.
"""

from __future__ import annotations

from collections.abc import Sequence
from enum import StrEnum

from calibkit.errors import InvalidOption
from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.model.chain import JointType


class Model(StrEnum):
    """The geometric parameter models (module docstring)."""

    THESIS = "thesis"
    COMPLETE = "complete"
    OFFSETS = "offsets"


MODELS = tuple(m.value for m in Model)


def _link_parameters(space: ParameterSpace, link: str) -> list[int]:
    """The MDH parameters of one link in the order a, b, d, alpha, theta, beta (d omitted when
    the link has a beta: Hayati replaces it; b only on a link coaxial with the one before,
    where it goes before theta: theta's column is then that of the joint before, and b is the
    sideways shift the model would miss without it)."""
    table = space.table
    names = [p.name for p in table if p.link == link]
    has_beta = f"beta{link}" in names
    chosen = [f"a{link}", f"b{link}", f"d{link}", f"alpha{link}", f"theta{link}", f"beta{link}"]
    if has_beta:
        chosen.remove(f"d{link}")
    return [table.index(n) for n in chosen if n in names]


def _hayati_d_after_its_partner(space: ParameterSpace, order: list[int]) -> list[int]:
    """``order`` with d_(i-1) moved after link i's parameters wherever link i has a beta
    (its axis parallel or nearly so to the one before), after those of the whole run of such
    links (axes 5, 6 and 7 parallel or nearly). After the tool's six columns, d_(i-1)
    differs from the tool's translation only by sin(beta_i) times a_i's column: first in
    the ordered QR, it kept d_(i-1) and marked a_i N, so that a 0.69 mm error of the distance
    between axes 0.5 deg apart came out as d5 = 74 mm, and 708 mm (refused) on a 7-dof arm
    (review r223 arms H1). Exactly parallel axes leave d_(i-1) N either way."""
    table, names = space.table, set(space.table.names)
    moved = list(order)
    for link in range(2, space.chain.n_joints + 1):
        if f"beta{link}" not in names:
            continue
        d_before = table.index(f"d{link - 1}") if f"d{link - 1}" in names else None
        if d_before is None or d_before not in moved:
            continue
        last = link  # the run of parallel axes this one starts or continues (5-6-7)
        while f"beta{last + 1}" in names:
            last += 1
        run = {str(k) for k in range(link, last + 1)}
        own = [i for i in moved if table[i].link in run]
        if not own:
            continue
        moved.remove(d_before)
        moved.insert(moved.index(own[-1]) + 1, d_before)
    return moved


def _by_link(space: ParameterSpace, link: str) -> list[int]:
    return [i for i, p in enumerate(space.table) if p.link == link]


def candidate_parameters(space: ParameterSpace, model: str, kind: MeasurementKind,
                         identify_base: bool = False,
                         compliance: Sequence[int] = (),
                         gains: Sequence[int] = ()) -> list[int]:
    """Indices (into ``space.table``) of the model's candidates, in identifiability order.

    ``identify_base``: the measurement frame is not the robot frame, so the six base
    parameters join the ``thesis`` model too (first, as in ``complete``). ``compliance``:
    0-based chain joints whose compliance is a candidate (the space must have compliance
    parameters), appended after the geometric ones; ``gains``: 0-based chain joints whose
    gain is a candidate (the space must have joint gains), appended last."""
    order = _geometric_candidates(space, model, kind, identify_base)
    if len(compliance):
        if not space.has_compliance:
            raise ValueError("compliance candidates need a parameter space with a gravity "
                             "model (`ParameterSpace.build(..., gravity=...)`)")
        order += [space.n_chain + int(j) for j in sorted(set(compliance))]
        # with two or more payloads, the links' gravity parameters last, body by body
        order += [int(i) for i in space.link_inertial_indices]
    if len(gains):
        if not space.joint_gains:
            raise ValueError("gain candidates need a parameter space with joint gains "
                             "(`ParameterSpace.build(..., joint_gains=True)`)")
        # last: a gain that depends on the columns before it is the one marked N (a joint
        # held at one value over the poses: its gain is its offset's column times q)
        order += [int(space.gain_indices[int(j)]) for j in sorted(set(gains))]
    return order


def _geometric_candidates(space: ParameterSpace, model: str, kind: MeasurementKind,
                          identify_base: bool) -> list[int]:
    chain = space.chain
    links = [str(i) for i in range(1, chain.n_joints + 1)]
    markers = [i for k in space.marker_ids for i in _by_link(space, f"marker{k}")]
    tool = _by_link(space, "tool") if kind is MeasurementKind.POSE else []
    if model == "thesis":
        # markers before the links: the parameters a marker body absorbs (theta_N, d_N and
        # L's) are the ones marked N, fixed at their nominal values, as in ``complete``; kept
        # instead, they would be fixed only by the markers marked N, at start values guessed
        # from the data, and their standard errors would not be those of any fixed gauge
        order = _by_link(space, "base") if identify_base else []
        order += markers + [i for link in links for i in _link_parameters(space, link)]
        order += _link_parameters(space, "L") + _link_parameters(space, "0")
    elif model == "complete":
        order = _by_link(space, "base") + tool + markers
        order += _hayati_d_after_its_partner(space, [i for link in links
                                                     for i in _link_parameters(space, link)])
    elif model == "offsets":
        order = _by_link(space, "base") + tool + markers
        for link, joint_type in zip(links, chain.joint_types):
            name = f"theta{link}" if joint_type is JointType.REVOLUTE else f"d{link}"
            order.append(space.table.index(name))
    else:
        raise InvalidOption("model", model, MODELS)
    return order
