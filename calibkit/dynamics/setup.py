"""What the gravity-deflection model needs to know besides the robot: the payload (mass and
centre of mass in the chain's tip frame), the direction of gravity in the chain's base frame
(or in the measurement frame, for a levelled tracker), and how the deflection is solved."""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from enum import StrEnum

import numpy as np

from calibkit.arguments import integer, number, point
from calibkit.errors import CalibkitWarning, InvalidOption
from calibkit.units import MM_PER_M, mm_to_m

STANDARD_GRAVITY_M_S2 = 9.80665
# the heaviest payloads of industrial arms are about 2.3 t: a larger mass is a unit mistake
MAX_PAYLOAD_KG = 10_000.0
# the longest arms reach about 4 m: a payload's centre of mass farther from the tip frame is
# a unit mistake (its torques would be a thousand times a robot's)
MAX_PAYLOAD_COM_DISTANCE_M = 10.0


class DeflectionForm(StrEnum):
    """``consistent``: q_eff = q + c tau(q_eff), solved by fixed-point iteration;
    ``one-step``: q_eff = q + c tau(q), the torque taken at the commanded joints."""

    CONSISTENT = "consistent"
    ONE_STEP = "one-step"


class Mount(StrEnum):
    """Named mountings: gravity along -z (floor) or +z (ceiling) of the base frame. A wall or
    tilted mount is given by its direction vector instead."""

    FLOOR = "floor"
    CEILING = "ceiling"


_MOUNT_DIRECTIONS = {Mount.FLOOR: (0.0, 0.0, -1.0), Mount.CEILING: (0.0, 0.0, 1.0)}

# gravity along the measurement frame's -z: a levelled laser tracker's (its z vertical, up)
LEVEL = "level"
LEVEL_DIRECTION = (0.0, 0.0, -1.0)


# what turned a measurement-frame gravity into the base frame (ComplianceSetup.resolved)
PLACED_BY_REGISTRATION = "registration"
PLACED_BY_IDENTIFIED_BASE = "identified base"
PLACED_BY = (PLACED_BY_REGISTRATION, PLACED_BY_IDENTIFIED_BASE)


class GravityFrame(StrEnum):
    """The frame a gravity direction is given in: the robot's ``base`` frame, or the
    ``measurement`` frame (a levelled tracker's: gravity along its -z), which a calibration
    places and turns into the base frame (:meth:`ComplianceSetup.resolved`)."""

    BASE = "base"
    MEASUREMENT = "measurement"


def deflection_form(value: DeflectionForm | str) -> DeflectionForm:
    """``value`` as a `DeflectionForm` (``consistent`` or ``one-step``)."""
    try:
        return DeflectionForm(value)
    except ValueError:
        raise InvalidOption("form", value, [f.value for f in DeflectionForm]) from None


def gravity_direction(value: str | Sequence[float]) -> tuple[float, float, float]:
    """The gravity direction in the base frame for a mount name (``floor``, ``ceiling``) or a
    vector ``x, y, z`` (any length; normalised later by `ComplianceSetup`)."""
    if isinstance(value, str):
        try:
            x, y, z = _MOUNT_DIRECTIONS[Mount(value)]
        except ValueError:
            raise InvalidOption("gravity_direction", value,
                                [*(m.value for m in Mount), "a vector x,y,z"]) from None
        return x, y, z
    x, y, z = point("gravity_direction", value, unit="a vector in the base frame")
    return x, y, z


def tilt_rad(down_base) -> float:
    """The angle (rad) between a gravity direction in the base frame (any length) and the
    base's -z."""
    down = np.asarray(down_base, dtype=float)
    return float(np.arccos(np.clip(-float(down[2]) / float(np.linalg.norm(down)), -1.0, 1.0)))


def _unit(name: str, value, unit: str) -> tuple[float, float, float]:
    """``value`` normalised; an InvalidOption naming ``name`` for a zero or non-finite one."""
    direction = np.array(point(name, value, unit=unit))
    norm = float(np.linalg.norm(direction))
    if not np.isfinite(norm) or norm == 0.0:
        raise InvalidOption(name, value, "a finite non-zero vector of 3 numbers")
    x, y, z = (float(v) for v in direction / norm)
    return x, y, z


@dataclass(frozen=True)
class ComplianceSetup:
    """The set-up of a gravity-deflection model.

    ``payload_mass_kg`` (0 to :data:`MAX_PAYLOAD_KG`) sits at ``payload_com_tip_m`` (m, in the
    chain's tip frame);
    ``gravity_direction_base`` is a non-zero vector in the chain's base frame, stored
    normalised (floor mount: (0, 0, -1)); the deflection is solved in ``form``, the consistent
    one by fixed-point iteration until a step is at most ``tolerance`` (rad or m) within
    ``max_iterations``.

    ``gravity_direction_measurement`` (None: not given), a non-zero vector in the frame the
    measurements are in (a levelled tracker's: (0, 0, -1)), stored normalised: gravity is
    known there rather than in the base frame. A calibration turns it into the base frame
    where it places that frame: by the registration, or by the identified base at the fit
    (:meth:`resolved`, which sets ``gravity_direction_base``: the robot's mount tilt, and
    with an identified base joint 1's tilt too, then deflect the links as they do), and
    ``gravity_placed_by`` says which (``registration`` or ``identified base``). Until then
    ``gravity_direction_base`` is that direction, as for data in the robot's frame.
    """

    payload_mass_kg: float = 0.0
    payload_com_tip_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gravity_direction_base: tuple[float, float, float] = (0.0, 0.0, -1.0)
    form: DeflectionForm = DeflectionForm.CONSISTENT
    max_iterations: int = 20
    tolerance: float = 1e-13
    gravity_direction_measurement: tuple[float, float, float] | None = None
    gravity_placed_by: str | None = None

    def __post_init__(self) -> None:
        mass = number("payload_mass_kg", self.payload_mass_kg, 0.0, MAX_PAYLOAD_KG, unit="kg")
        com = point("payload_com_tip_m", self.payload_com_tip_m, unit="m, in the tip frame")
        if not np.linalg.norm(com) <= MAX_PAYLOAD_COM_DISTANCE_M:
            raise InvalidOption("payload_com_tip_m", self.payload_com_tip_m,
                                f"within {MAX_PAYLOAD_COM_DISTANCE_M:g} m of the tip frame "
                                "(m, in the tip frame)")
        direction = _unit("gravity_direction_base", self.gravity_direction_base,
                          "a vector in the base frame")
        if self.gravity_direction_measurement is not None:
            object.__setattr__(self, "gravity_direction_measurement", _unit(
                "gravity_direction_measurement", self.gravity_direction_measurement,
                "a vector in the measurement frame"))
        if self.gravity_placed_by is not None and (
                self.gravity_placed_by not in PLACED_BY
                or self.gravity_direction_measurement is None):
            raise InvalidOption("gravity_placed_by", self.gravity_placed_by,
                                f"None, or one of {', '.join(PLACED_BY)} with "
                                "`gravity_direction_measurement`")
        form = deflection_form(self.form)
        object.__setattr__(self, "max_iterations",
                           integer("max_iterations", self.max_iterations, 1))
        object.__setattr__(self, "tolerance", number("tolerance", self.tolerance, 0.0,
                                                     low_open=True, unit="rad or m"))
        object.__setattr__(self, "payload_mass_kg", mass)
        object.__setattr__(self, "payload_com_tip_m", com)
        object.__setattr__(self, "gravity_direction_base", direction)
        object.__setattr__(self, "form", form)

    @classmethod
    def from_mm(cls, payload_mass_kg: float = 0.0,
                payload_com_tip_mm: Sequence[float] = (0.0, 0.0, 0.0),
                gravity: str | Sequence[float] = Mount.FLOOR,
                form: DeflectionForm | str = DeflectionForm.CONSISTENT,
                gravity_frame: GravityFrame | str = GravityFrame.BASE,
                **solver: int | float) -> ComplianceSetup:
        """From the file units: payload centre of mass in mm, gravity as a mount name or a
        vector in ``gravity_frame`` (``base``, or ``measurement``: the frame of the data),
        or ``level`` (along the measurement frame's -z, a levelled tracker's); ``solver``
        takes ``max_iterations`` and ``tolerance``. A payload's centre of mass within
        COM_LOOKS_LIKE_METRES_MM of the tip but not at it (metres typed: (0, 0, 0.2) for
        200 mm) is warned of (a CalibkitWarning), as the command line's --payload is."""
        setup = cls._of_mm(payload_mass_kg, payload_com_tip_mm, gravity, form, gravity_frame,
                           **solver)
        text = com_in_metres_warning(setup, "payload_com_tip_mm")
        if text is not None:
            warnings.warn(text, CalibkitWarning, stacklevel=2)
        return setup

    @classmethod
    def _of_mm(cls, payload_mass_kg: float = 0.0,
               payload_com_tip_mm: Sequence[float] = (0.0, 0.0, 0.0),
               gravity: str | Sequence[float] = Mount.FLOOR,
               form: DeflectionForm | str = DeflectionForm.CONSISTENT,
               gravity_frame: GravityFrame | str = GravityFrame.BASE,
               **solver: int | float) -> ComplianceSetup:
        """:meth:`from_mm` without its warning (:func:`setup_of_mm`)."""
        unknown = sorted(set(solver) - {"max_iterations", "tolerance"})
        if unknown:  # (a raw TypeError of the constructor's keywords before)
            raise InvalidOption(unknown[0], solver[unknown[0]],
                                "left out: from_mm takes payload_mass_kg, payload_com_tip_mm, "
                                "gravity (a mount name, level or a direction), form, "
                                "gravity_frame, max_iterations and tolerance")
        try:
            frame = GravityFrame(gravity_frame)
        except ValueError:
            raise InvalidOption("gravity_frame", gravity_frame,
                                [f.value for f in GravityFrame]) from None
        if isinstance(gravity, str) and gravity.strip().lower() == LEVEL:
            measured: Sequence[float] | None = LEVEL_DIRECTION
        elif frame is GravityFrame.MEASUREMENT:
            if isinstance(gravity, str):
                raise InvalidOption("gravity", gravity, "level or a vector x, y, z in the "
                                    "measurement frame (a mount names the base frame's)")
            measured = point("gravity", gravity, unit="a vector in the measurement frame")
        else:
            measured = None
        com = point("payload_com_tip_mm", payload_com_tip_mm, unit="mm, in the tip frame")
        if not np.linalg.norm(com) <= MM_PER_M * MAX_PAYLOAD_COM_DISTANCE_M:
            raise InvalidOption("payload_com_tip_mm", payload_com_tip_mm,
                                f"within {MM_PER_M * MAX_PAYLOAD_COM_DISTANCE_M:g} mm of the "
                                "tip frame (mm, in the tip frame)")
        x, y, z = (float(v) for v in mm_to_m(np.array(com)))
        if measured is not None:  # the base frame's until a calibration places the frame
            mx, my, mz = (float(v) for v in measured)
            return cls(payload_mass_kg, (x, y, z), (mx, my, mz), deflection_form(form),
                       gravity_direction_measurement=(mx, my, mz),
                       **solver)  # type: ignore[arg-type]
        return cls(payload_mass_kg, (x, y, z), gravity_direction(gravity),
                   deflection_form(form), **solver)  # type: ignore[arg-type]

    def resolved(self, base_R_measurement: np.ndarray, placed_by: str) -> ComplianceSetup:
        """This set-up with ``gravity_direction_base`` the measurement frame's gravity turned
        into the base frame by ``base_R_measurement`` (the rotation of the measurement frame
        in the base frame), which ``placed_by`` (:data:`PLACED_BY`) gave; this set-up as it
        is when it has no ``gravity_direction_measurement``."""
        if self.gravity_direction_measurement is None:
            return self
        x, y, z = (float(v) for v in np.asarray(base_R_measurement, dtype=float)
                   @ np.asarray(self.gravity_direction_measurement))
        return replace(self, gravity_direction_base=(x, y, z), gravity_placed_by=placed_by)

    def at_use(self) -> ComplianceSetup:
        """This set-up as a calibrated robot uses it: gravity in the base frame only (a
        :meth:`resolved` measurement-frame gravity's record left out)."""
        if self.gravity_direction_measurement is None:
            return self
        return replace(self, gravity_direction_measurement=None, gravity_placed_by=None)

    def with_payload(self, payload_mass_kg: float,
                     payload_com_tip_m: Sequence[float] = (0.0, 0.0, 0.0)) -> ComplianceSetup:
        """This set-up at use (:meth:`at_use`: its gravity in the base frame, as a
        calibration resolved it) with another payload (kg, centre of mass in m in the tip
        frame): a calibrated robot used with another tool keeps its mount's gravity (review
        r222: a new ``from_mm`` set-up's default floor mount had replaced a direction
        resolved 1.6 mrad off it, ten times the noise). A set-up whose gravity is stated in
        the measurement frame and not yet :meth:`resolved` (``gravity_placed_by`` None) is an
        InvalidOption: at use its measurement-frame direction would be taken as the base
        frame's (review r222b: a levelled tracker's, 1.7 deg off the robot's, lost 0.216 mm
        against 0.0012 without a word); the calibration's set-up has it placed."""
        if self.gravity_direction_measurement is not None and self.gravity_placed_by is None:
            raise InvalidOption(
                "gravity_direction_measurement", self.gravity_direction_measurement,
                "placed in the base frame before with_payload (at use gravity is the base "
                "frame's, and this direction would be taken as it): take the calibration's "
                "set-up, which placed it, `Calibration.joint_compliance(payload_mass_kg=...)` "
                "or `Calibration.compliance_setup.with_payload(...)`",
                shown="a set-up whose gravity is stated in the measurement frame "
                f"{self.gravity_direction_measurement}, not yet placed in the base frame")
        x, y, z = point("payload_com_tip_m", payload_com_tip_m, unit="m, in the tip frame")
        return replace(self.at_use(), payload_mass_kg=payload_mass_kg,
                       payload_com_tip_m=(float(x), float(y), float(z)))

    def refuse_measurement_frame(self, option: str, holder: str, where: str) -> None:
        """An InvalidOption naming ``option`` (``holder``: what it must be, "a set-up" say)
        for a gravity stated in the measurement frame, which ``where`` (a robot at use, a
        simulation) has no frame to turn from."""
        if self.gravity_direction_measurement is not None:
            raise InvalidOption(option, self.gravity_direction_measurement,
                                f"{holder} in the robot's base frame ({where}: a gravity in "
                                "the measurement frame, level, is for identifying "
                                "compliances from measured data)",
                                shown="a gravity in the measurement frame "
                                f"{self.gravity_direction_measurement}")

    def stated(self) -> ComplianceSetup:
        """The set-up as stated: a measurement-frame gravity's base direction not yet
        :meth:`resolved` (equal to it)."""
        if self.gravity_direction_measurement is None:
            return self
        return replace(self, gravity_direction_base=self.gravity_direction_measurement,
                       gravity_placed_by=None)

    @property
    def gravity_base_m_s2(self) -> np.ndarray:
        """Gravity's acceleration in the base frame (m/s^2), standard gravity long."""
        return STANDARD_GRAVITY_M_S2 * np.asarray(self.gravity_direction_base)

    @property
    def has_payload(self) -> bool:
        """Whether a payload mass is stated."""
        return self.payload_mass_kg > 0.0


# a payload's centre of mass closer than this to the tip frame's origin (mm), but not at it,
# reads like metres (175,0,0,0.2 for 200 mm put the wrist compliances 50 % off)
COM_LOOKS_LIKE_METRES_MM = 1.0


def com_in_metres_warning(setup: ComplianceSetup, named: str) -> str | None:
    """The warning for ``setup``'s payload centre of mass (given as ``named``, in mm) within
    COM_LOOKS_LIKE_METRES_MM of the tip frame but not at it, with a mass: metres typed into
    millimetres; None otherwise."""
    distance_mm = MM_PER_M * float(np.linalg.norm(setup.payload_com_tip_m))
    if not (setup.payload_mass_kg > 0 and 0 < distance_mm < COM_LOOKS_LIKE_METRES_MM):
        return None
    x, y, z = (MM_PER_M * v for v in setup.payload_com_tip_m)
    return (f"{named} ({x:g}, {y:g}, {z:g}): the payload's centre of mass is "
            f"{distance_mm:.3g} mm from the tip frame; it is in mm (a centre of mass 0.2 m "
            "away is (0, 0, 200))")


def setup_of_mm(payload_mass_kg: float = 0.0,
                payload_com_tip_mm: Sequence[float] = (0.0, 0.0, 0.0),
                gravity: str | Sequence[float] = Mount.FLOOR,
                form: DeflectionForm | str = DeflectionForm.CONSISTENT,
                gravity_frame: GravityFrame | str = GravityFrame.BASE,
                **solver: int | float) -> ComplianceSetup:
    """:meth:`ComplianceSetup.from_mm` without its metres warning: for the command line,
    which warns of --payload in its own words."""
    return ComplianceSetup._of_mm(payload_mass_kg, payload_com_tip_mm, gravity, form,
                                  gravity_frame, **solver)
