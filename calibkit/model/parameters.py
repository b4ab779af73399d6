"""Named model parameters and the immutable table that holds them.

A geometric parameter is an elementary motion (rotation about or translation along a local
axis, rad or m); a joint compliance (issue #12) scales the gravity torque on its joint into a
joint deflection (rad/Nm for a revolute, m/N for a prismatic joint). Each parameter has a
:class:`Quantity` that says its unit inside (SI), in files, in the deviation and standard
error columns, and what values are plausible at all."""

from __future__ import annotations

from dataclasses import dataclass, replace
from enum import Enum
from typing import cast

import numpy as np
import pinocchio as pin

from calibkit.errors import UnknownParameter
from calibkit.geometry import rot, trans
from calibkit.units import MM_PER_M, MRAD_PER_RAD, PPM_PER_UNIT, UM_PER_M, URAD_PER_RAD

# Bounds beyond which a parameter value is a mistake (a unit slip, an overflow), not a robot.
PLAUSIBLE_LENGTH_M = 100.0
PLAUSIBLE_ANGLE_RAD = 100.0
# a link's calibrated length or angle off its nominal by more than this is another robot, a
# unit mistake or a joint-zero convention, not a calibration
PLAUSIBLE_LINK_DEVIATION_M = 0.5
PLAUSIBLE_LINK_DEVIATION_RAD = 0.5
LINK_DEVIATION_TEXT = (f"{PLAUSIBLE_LINK_DEVIATION_M * 1e3:g} mm or "
                       f"{PLAUSIBLE_LINK_DEVIATION_RAD:g} rad")
# A joint that turns by 1 rad under 1 Nm (or moves 1 m under 1 N) is no robot joint: real
# compliances are 1e-7..1e-4 rad/Nm; a value above this bound is a unit slip (rad/Nm written
# where urad/Nm belongs multiplies by 1e6).
PLAUSIBLE_ROTARY_COMPLIANCE_RAD_PER_NM = 1.0
PLAUSIBLE_LINEAR_COMPLIANCE_M_PER_N = 1.0
# a link's mass (kg) or first moment (kg m) beyond these is no robot's
PLAUSIBLE_MASS_KG = 1e4
PLAUSIBLE_FIRST_MOMENT_KG_M = 1e5
# a joint's gain (its scale error: a gear ratio, an encoder's counts per turn, a linear
# axis's pitch) beyond 10 % is a wrong transmission in the controller, not a calibration
PLAUSIBLE_JOINT_GAIN = 0.1


class MotionKind(Enum):
    """Whether a parameter rotates (rad) or translates (m); for a compliance, the motion of
    the joint it deflects."""

    ROTATION = "rotation"
    TRANSLATION = "translation"


class Quantity(Enum):
    """What a parameter's value measures, with its units:

    ========================  ========  ============  =====================
    quantity                  inside    file column   deviation, std_error
    ========================  ========  ============  =====================
    length                    m         mm            um
    angle                     rad       rad           mrad
    rotary compliance         rad/Nm    urad/Nm       urad/Nm
    linear compliance         m/N       um/N          um/N
    mass                      kg        kg            kg
    first moment (m c)        kg m      kg mm         kg mm
    joint gain                1         ppm           ppm
    ========================  ========  ============  =====================

    A joint gain k_j scales its joint's value: the joint moves (1 + k_j) q_j where the
    controller commands q_j (since 0.2.26).
    """

    LENGTH = "length"
    ANGLE = "angle"
    ROTARY_COMPLIANCE = "rotary compliance"
    LINEAR_COMPLIANCE = "linear compliance"
    MASS = "mass"
    FIRST_MOMENT = "first moment"
    JOINT_GAIN = "joint gain"

    @property
    def unit(self) -> str:
        """The SI unit used inside."""
        return _UNITS[self][0]

    @property
    def file_unit(self) -> str:
        """The unit of the nominal and identified columns of parameters.csv."""
        return _UNITS[self][1]

    @property
    def file_scale(self) -> float:
        """SI value times this = value in :attr:`file_unit`."""
        return _UNITS[self][2]

    @property
    def deviation_unit(self) -> str:
        """The unit of the deviation and std_error columns."""
        return _UNITS[self][3]

    @property
    def deviation_scale(self) -> float:
        """SI value times this = value in :attr:`deviation_unit`."""
        return _UNITS[self][4]

    @property
    def plausible_limit(self) -> float:
        """The largest magnitude (SI) a robot's parameter of this quantity can have."""
        return _UNITS[self][5]

    @property
    def is_compliance(self) -> bool:
        """Whether the quantity is a joint compliance (rad/Nm or m/N)."""
        return self in (Quantity.ROTARY_COMPLIANCE, Quantity.LINEAR_COMPLIANCE)


_UNITS = {
    Quantity.LENGTH: ("m", "mm", MM_PER_M, "um", UM_PER_M, PLAUSIBLE_LENGTH_M),
    Quantity.ANGLE: ("rad", "rad", 1.0, "mrad", MRAD_PER_RAD, PLAUSIBLE_ANGLE_RAD),
    Quantity.ROTARY_COMPLIANCE: ("rad/Nm", "urad/Nm", URAD_PER_RAD, "urad/Nm", URAD_PER_RAD,
                                 PLAUSIBLE_ROTARY_COMPLIANCE_RAD_PER_NM),
    Quantity.LINEAR_COMPLIANCE: ("m/N", "um/N", UM_PER_M, "um/N", UM_PER_M,
                                 PLAUSIBLE_LINEAR_COMPLIANCE_M_PER_N),
    Quantity.MASS: ("kg", "kg", 1.0, "kg", 1.0, PLAUSIBLE_MASS_KG),
    Quantity.FIRST_MOMENT: ("kg m", "kg mm", MM_PER_M, "kg mm", MM_PER_M,
                            PLAUSIBLE_FIRST_MOMENT_KG_M),
    Quantity.JOINT_GAIN: ("1", "ppm", PPM_PER_UNIT, "ppm", PPM_PER_UNIT, PLAUSIBLE_JOINT_GAIN),
}


@dataclass(frozen=True)
class Parameter:
    """One parameter. A geometric one is an elementary motion along/about ``axis`` (0=x, 1=y,
    2=z) of the frame in which it acts, with its nominal value in SI units (m or rad); a
    compliance has the ``kind`` of its joint's motion, axis 2 (the joint's z) and a
    compliance ``quantity``. ``quantity`` None: length for translations, angle for
    rotations."""

    name: str
    kind: MotionKind
    axis: int
    nominal: float
    link: str
    quantity: Quantity | None = None

    def __post_init__(self) -> None:
        if self.quantity is None:
            object.__setattr__(self, "quantity", Quantity.LENGTH
                               if self.kind is MotionKind.TRANSLATION else Quantity.ANGLE)

    @property
    def unit(self) -> Quantity:
        """The parameter's :class:`Quantity` (never None after construction)."""
        return cast(Quantity, self.quantity)  # set in __post_init__

    @property
    def is_length(self) -> bool:
        """True for geometric translations (m internally, mm in files)."""
        return self.unit is Quantity.LENGTH

    @property
    def is_compliance(self) -> bool:
        """True for a joint compliance (rad/Nm or m/N)."""
        return self.unit.is_compliance

    @property
    def is_joint_gain(self) -> bool:
        """True for a joint's gain (its scale error, dimensionless; ppm in files)."""
        return self.unit is Quantity.JOINT_GAIN

    @property
    def is_link_inertial(self) -> bool:
        """True for a link's gravity parameter: its mass (kg) or a first moment m c (kg m)."""
        return self.unit in (Quantity.MASS, Quantity.FIRST_MOMENT)

    def plausible(self, value: float) -> bool:
        """Whether ``value`` (SI) can be a robot's parameter at all: finite and within its
        quantity's :attr:`Quantity.plausible_limit` (a length within +-PLAUSIBLE_LENGTH_M, an
        angle within +-PLAUSIBLE_ANGLE_RAD, a compliance below 1 rad/Nm or 1 m/N)."""
        return bool(np.isfinite(value) and abs(value) <= self.unit.plausible_limit)

    def deviation(self, value: float) -> float:
        """``value`` (SI) minus the nominal value (SI); an angle's wrapped to (-pi, pi] (a
        ceiling mount's base_rx from -3.14052 to +3.14101 rad is a -1.46 mrad change, not
        6281.5 mrad; since 0.2.24)."""
        deviation = float(value) - self.nominal
        if self.unit is Quantity.ANGLE:
            return wrap_angle(deviation)
        return deviation

    def plausible_deviation(self, value: float) -> bool:
        """Whether ``value`` (SI) can be a calibration of this parameter: for the geometric
        parameters of links 1..N (not links 0 and L, base_*, tool_* or markers, which carry
        the set-up and the tool), within PLAUSIBLE_LINK_DEVIATION_M or _RAD of the nominal
        value (an angle give or take one turn); a real link is off by millimetres and
        milliradians."""
        if not self.link.isdigit() or self.link == "0" or self.is_compliance:
            return True
        # pi and -pi are one angle (the deviation wraps); 90 (degrees) and pi/2 are not
        return bool(abs(self.deviation(value)) <= (PLAUSIBLE_LINK_DEVIATION_M if self.is_length
                                                   else PLAUSIBLE_LINK_DEVIATION_RAD))

    @property
    def link_key(self) -> str:
        """The parameter's key within its link's group of parameters.json's ``links``
        (``alpha`` of alpha2, ``x`` of base_x and marker1_x): :func:`name_in_link` inverts
        it."""
        if self.link in ("base", "tool"):
            return self.name.removeprefix(f"{self.link}_")
        if self.link.startswith("marker"):
            return self.name.split("_")[-1]
        return self.name[: -len(self.link)]

    def to_file_unit(self, value: float) -> float:
        """``value`` (SI) in the parameters file's unit (mm, rad, urad/Nm, um/N)."""
        return value * self.unit.file_scale

    def from_file_unit(self, value: float) -> float:
        """``value`` in the parameters file's unit back to SI."""
        return value / self.unit.file_scale

    def transform(self, value: float) -> pin.SE3:
        """The elementary motion for ``value`` (m or rad) of a geometric parameter."""
        return trans(self.axis, value) if self.kind is MotionKind.TRANSLATION else \
            rot(self.axis, value)


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) moved by one turn where that brings it into (-pi, pi] (a deviation
    across +-pi); one beyond 3 pi stays as it is (no calibration's deviation: degrees typed
    as radians, say, are not made to look small)."""
    angle = float(angle)
    if np.pi < angle <= 3 * np.pi:
        return angle - 2 * np.pi
    if -3 * np.pi < angle <= -np.pi:
        return angle + 2 * np.pi
    return angle


def name_in_link(link: str, key: str) -> str:
    """The parameter name of ``key`` in the ``link`` group of parameters.json's ``links``
    (:attr:`Parameter.link_key`'s inverse: 2, alpha -> alpha2; base, x -> base_x)."""
    return f"{link}_{key}" if link in ("base", "tool") or link.startswith("marker") \
        else f"{key}{link}"


@dataclass(frozen=True, eq=False)
class ParameterTable:
    """Ordered, immutable collection of :class:`Parameter`, looked up by index or exact name."""

    parameters: tuple[Parameter, ...]

    def __post_init__(self) -> None:
        names = [p.name for p in self.parameters]
        if len(set(names)) != len(names):
            raise ValueError(f"duplicate parameter names in {names}")
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(names)})

    def __len__(self) -> int:
        return len(self.parameters)

    def __iter__(self):
        return iter(self.parameters)

    def __getitem__(self, i: int) -> Parameter:
        return self.parameters[i]

    @property
    def names(self) -> tuple[str, ...]:
        """The parameters' names, in table order."""
        return tuple(p.name for p in self.parameters)

    def index(self, name: str, option: str | None = None) -> int:
        """Index of the parameter called exactly ``name``; an UnknownParameter otherwise,
        naming ``option`` (the API option that gave the name) if given."""
        try:
            return self._index[name]  # type: ignore[attr-defined]
        except KeyError:
            raise UnknownParameter(name, self.names, option=option) from None

    def nominal(self) -> np.ndarray:
        """Nominal values (SI) as a read-only vector."""
        values = np.array([p.nominal for p in self.parameters], dtype=float)
        values.setflags(write=False)
        return values

    def deviations(self, values: np.ndarray) -> np.ndarray:
        """``values`` (SI) minus the nominal values, angles wrapped to (-pi, pi]
        (:meth:`Parameter.deviation`)."""
        values = np.asarray(values, dtype=float)
        return np.array([p.deviation(v) for p, v in zip(self.parameters, values)], dtype=float)

    def with_nominal(self, values: np.ndarray) -> ParameterTable:
        """A new table whose nominal values are ``values`` (SI)."""
        values = np.asarray(values, dtype=float)
        if values.shape != (len(self),):
            raise ValueError(f"values should have shape ({len(self)},) but got {values.shape}")
        return ParameterTable(tuple(replace(p, nominal=float(v))
                                    for p, v in zip(self.parameters, values)))
