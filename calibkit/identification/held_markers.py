"""Marker coordinates that the data cannot identify: they stay at their start value (guessed
from the data, not a nominal value: the URDF does not place the markers), and the parameters
that move the measured points as they do absorb that choice. On a SCARA (every axis along z)
a marker's z and base_z are one quantity: held at a guess 0.32 mm from the true marker, the
fit reported base_z at -0.333 +- 0.016 mm for a true 0, 21 standard errors off."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from calibkit.identification.problem import CalibrationProblem, ParameterSpace
from calibkit.identification.solvers import unit_scale
from calibkit.measurements import MeasurementSet
from calibkit.units import m_to_mm

# a parameter absorbs a held marker coordinate when its share of that coordinate's column
# (least squares on the identified columns, in solver units: mm, mrad) is at least this
# fraction of the largest share
ABSORBING_SHARE = 0.1
MAX_ABSORBING = 4  # named at most


@dataclass(frozen=True)
class HeldMarker:
    """A marker coordinate (``name``, as the fit names it) the data cannot identify, held at
    ``value_m`` (its start: ``source`` "data", the closed-form guess from the measurements,
    or "start", a value given), and the identified parameters that absorb it
    (``absorbed_by``: their values and standard errors hold for that choice)."""

    name: str
    value_m: float
    source: str
    absorbed_by: tuple[str, ...]

    def summary(self) -> dict:
        """An entry of summary.json's ``held_markers``."""
        return {"name": self.name, "held_at_mm": m_to_mm(self.value_m),
                "from": "start value given (`start`, --set)" if self.source == "start" else
                "guessed from the data (the least-squares offset on the nominal robot)",
                "absorbed_by": list(self.absorbed_by)}


def held_markers(space: ParameterSpace, data: MeasurementSet, values: np.ndarray,
                 free: Sequence[int], not_identifiable: Sequence[int],
                 given: Sequence[str] = ()) -> tuple[HeldMarker, ...]:
    """The marker coordinates among ``not_identifiable`` (indices of ``space``), each with
    its value in ``values`` and the parameters of ``free`` whose columns of the Jacobian of
    ``data`` at ``values`` make up its own (``given``: the names whose start was given)."""
    held = [int(i) for i in not_identifiable if space.table[int(i)].link.startswith("marker")]
    if not held or not len(free):
        return ()
    free = [int(i) for i in free]
    columns = free + held
    problem = CalibrationProblem(space, data)
    _, jacobian = problem.residuals(values, jacobian=True, columns=np.asarray(columns))
    jacobian = jacobian * unit_scale(problem, columns)
    found = []
    for k, index in enumerate(held):
        shares = np.linalg.lstsq(jacobian[:, : len(free)], jacobian[:, len(free) + k],
                                 rcond=None)[0]
        largest = float(np.max(np.abs(shares))) if len(shares) else 0.0
        order = [j for j in np.argsort(-np.abs(shares), kind="stable")
                 if largest > 0 and abs(shares[j]) >= ABSORBING_SHARE * largest]
        name = space.table[index].name
        found.append(HeldMarker(name, float(values[index]),
                                "start" if name in given else "data",
                                tuple(space.table[free[j]].name
                                      for j in order[:MAX_ABSORBING])))
    return tuple(found)


def held_markers_warning(held: Sequence[HeldMarker], point_is_tool: bool = False) -> str | None:
    """One line naming the held marker coordinates, where they are held and why, and what
    absorbs them; None when there are none. ``point_is_tool``: the data's point is the
    end-effector frame's (x, y, z columns), whose offset parameters.csv writes as tool_*."""
    if not held:
        return None
    clauses = []
    for marker in held:
        names = marker.absorbed_by
        absorbed = ", ".join(names) if names else "no identified parameter"
        source = "the start value given (`start`)" if marker.source == "start" else \
            "its start value guessed from the data, not a nominal value"
        clauses.append(
            f"{marker.name} is not identifiable from these data (it moves the measured "
            f"points only as {absorbed} {'does' if len(names) == 1 else 'do'}): it is held "
            f"at {m_to_mm(marker.value_m):.4g} mm ({source}), and {absorbed} "
            f"absorb{'s' if len(names) == 1 else ''} it, so "
            + (f"{names[0]}'s value and standard error hold" if len(names) == 1 else
               "their values and standard errors hold")
            + f" for {marker.name} = {m_to_mm(marker.value_m):.4g} mm"
            + (" as given" if marker.source == "start" else ", not for the true marker"))
    where = " (the measured point's offset: tool_* in parameters.csv)" if point_is_tool \
        else ""
    guessed = [marker.name for marker in held if marker.source != "start"]
    advice = "" if not guessed else (
        f"; set {', '.join(guessed)} where known (`start`) for the fit to describe the robot")
    return "; ".join(clauses) + where + advice
