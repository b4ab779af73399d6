"""Units, stated once. Internally metres and radians; files use mm, mrad and um.

Joint compliances are rad/Nm (revolute) or m/N (prismatic) inside and urad/Nm or um/N in
files."""

from calibkit.errors import InvalidOption

MM_PER_M = 1000.0
UM_PER_M = 1.0e6
MRAD_PER_RAD = 1000.0
URAD_PER_RAD = 1.0e6
PPM_PER_UNIT = 1.0e6  # a joint gain (dimensionless) in parts per million


def mm_to_m(value_mm):
    """Millimetres to metres (scalars or arrays)."""
    return value_mm / MM_PER_M


def m_to_mm(value_m):
    """Metres to millimetres (scalars or arrays)."""
    return value_m * MM_PER_M


def mrad_to_rad(value_mrad):
    """Milliradians to radians (scalars or arrays)."""
    return value_mrad / MRAD_PER_RAD


def rad_to_mrad(value_rad):
    """Radians to milliradians (scalars or arrays)."""
    return value_rad * MRAD_PER_RAD


# Stiffnesses in reports: N m/rad -> kN m/rad, N/m -> N/mm.
STIFFNESS_REPORT_SCALE = 1.0e-3


def length_scale_to_m(length_unit: str) -> float:
    """Factor that converts a file's length unit ("mm" or "m") to metres."""
    if length_unit == "mm":
        return 1.0 / MM_PER_M
    if length_unit == "m":
        return 1.0
    raise InvalidOption("length_unit", length_unit, ("mm", "m"))


def compliance_to_file_unit(value_si, revolute: bool):
    """A joint compliance from rad/Nm (revolute) or m/N (prismatic) to urad/Nm or um/N."""
    return value_si * (URAD_PER_RAD if revolute else UM_PER_M)


def compliance_from_file_unit(value_file, revolute: bool):
    """A joint compliance from urad/Nm (revolute) or um/N (prismatic) to rad/Nm or m/N."""
    return value_file / (URAD_PER_RAD if revolute else UM_PER_M)


def compliance_file_unit(revolute: bool) -> str:
    """The file unit of a joint compliance: 'urad/Nm' (revolute) or 'um/N' (prismatic)."""
    return "urad/Nm" if revolute else "um/N"
