"""Command-line options of the joint-compliance model (issue #12), for the lead to attach:

- ``--compliance all|none|J1,J2,...``: the joints whose compliances are identified (identify,
  calibrate, simulate, select, identifiability);
- ``--payload KG[,X,Y,Z]``: payload mass (kg) and centre of mass in the tip frame (mm);
- ``--gravity floor|ceiling|X,Y,Z``: gravity direction in the robot base frame; for the
  commands that identify compliances also ``level`` (along the measurement frame's -z: a
  levelled tracker's) or ``measurement:X,Y,Z`` (a direction in the measurement frame).

:func:`compliance_options` decorates a command with all three, :func:`payload_options` with
the last two (fk, ik, view, correct: the payload at use), :func:`joint_error_prior_option`
the selecting commands (select, calibrate) with ``--joint-error-prior MRAD``. identify's
``--validate-payload KG[,X,Y,Z]`` (:func:`validation_payload_of`) states the payload its
``--validate`` poses were measured with. :func:`compliance_options_of` and
:func:`compliance_setup_of` turn the values into the library's `ComplianceOptions` and
`ComplianceSetup`.
"""

from __future__ import annotations

import click
import numpy as np

from calibkit.cli.errors import echo_warning
from calibkit.cli.types import NON_NEGATIVE
from calibkit.dynamics.setup import (
    COM_LOOKS_LIKE_METRES_MM,
    LEVEL,
    ComplianceSetup,
    GravityFrame,
    Mount,
    setup_of_mm,
)
from calibkit.errors import InvalidOption
from calibkit.identification.compliance import ComplianceOptions, compliance_joints
from calibkit.io.numbers import parse_number
from calibkit.units import mm_to_m, mrad_to_rad

PAYLOAD_EXPECTED = "KG or KG,X,Y,Z (mass >= 0 in kg, centre of mass in the tip frame in mm)"
GRAVITY_EXPECTED = "floor, ceiling or X,Y,Z (a direction in the robot base frame)"
MEASUREMENT_PREFIX = "measurement:"
GRAVITY_STATED_EXPECTED = ("floor, ceiling or X,Y,Z (a direction in the robot base frame), "
                           f"level or {MEASUREMENT_PREFIX}X,Y,Z (in the measurement frame)")


GRAVITY_HELP = ("Gravity direction in the robot base frame: floor (0,0,-1), ceiling (0,0,1) "
                "or X,Y,Z (e.g. 1,0,0 for a wall mount whose base x points down)")
GRAVITY_MEASUREMENT_HELP = (
    "; or in the measurement frame, which the calibration turns into the base frame (by the "
    "registration, or with the identified base, so that the mount's and joint 1's tilts "
    f"load the joints as they do): level (a levelled tracker: its -z) or {MEASUREMENT_PREFIX}"
    "X,Y,Z (e.g. measurement:0,-1,0 for a motion-capture frame whose y is up)")


def _payload_options(function, gravity_default: str | None, gravity_help: str):
    function = click.option("--gravity", "gravity_text", default=gravity_default,
                            show_default=gravity_default is not None,
                            help=gravity_help)(function)
    return click.option(
        "--payload", "payload_text", default=None,
        help="Payload for the gravity torques: KG[,X,Y,Z], mass in kg and centre of mass in "
             "the tip frame in mm (default: none).")(function)


def payload_options(function):
    """--payload KG[,X,Y,Z] and --gravity floor|ceiling|X,Y,Z of the commands that use
    identified compliances (fk, ik, correct, view): the gravity direction defaults to the one
    they were identified with (a robot stays on its mount)."""
    return _payload_options(function, None, GRAVITY_HELP + " (default: the direction the "
                            "compliances were identified with, from the parameters.json "
                            "beside --parameters; else floor).")


def compliance_options(function):
    """--compliance, --payload and --gravity."""
    function = _payload_options(function, Mount.FLOOR.value,
                                GRAVITY_HELP + GRAVITY_MEASUREMENT_HELP + ".")
    return click.option(
        "--compliance", "compliance_text", default="none", show_default=True,
        help="Joint compliances under gravity to identify: all, none or joints J1,J2,... "
             "(chain order); --model stays the geometric choice.")(function)


def joint_gains_option(function):
    """--joint-gains all|none|J1,J2,... (identify, calibrate, select, identifiability): the
    joints whose gain (scale error) is identified, or designed for (since 0.2.26)."""
    return click.option(
        "--joint-gains", "joint_gains_text", default="none", show_default=True,
        help="Joint gains (scale errors: the joint moves (1 + gain) q for commanded q) to "
             "identify: all, none or joints J1,J2,... (chain order); written to "
             "parameters.csv as gain1..gainN in ppm.")(function)


def joint_error_prior_option(function):
    """--joint-error-prior MRAD of the commands that select poses with compliances (select,
    calibrate): the model-robust refinement's prior (``joint_error_prior_rad``)."""
    return click.option(
        "--joint-error-prior", "joint_error_prior_mrad", type=NON_NEGATIVE, default=None,
        help="Prior standard deviation (mrad; mm for a prismatic joint) of the "
             "joint-angle-dependent errors of the model-robust (DuMouchel-Jones) refinement, "
             "which after the selection method refines the set for the I criterion of the "
             "model with those errors, whatever --index (so it is no longer --index's "
             "optimum), skipped where the prior is negligible; 0 turns it off "
             "(default: 0.1 with --compliance, else 0).")(function)


def joint_error_prior_rad(joint_error_prior_mrad: float | None) -> float | None:
    """--joint-error-prior in the library's unit (rad; m for a prismatic joint); None: the
    default."""
    return None if joint_error_prior_mrad is None else mrad_to_rad(joint_error_prior_mrad)


def parse_payload(text: str | None, option: str = "payload"
                  ) -> tuple[float, tuple[float, float, float]]:
    """``KG[,X,Y,Z]`` as (mass in kg, centre of mass in mm); an error names ``option``."""
    if text is None or not str(text).strip():
        return 0.0, (0.0, 0.0, 0.0)
    parsed = [parse_number(p.strip()) for p in str(text).split(",")]
    numbers = [float(p) for p in parsed if p is not None]
    if len(parsed) not in (1, 4) or len(numbers) != len(parsed) or numbers[0] < 0:
        raise InvalidOption(option, text, PAYLOAD_EXPECTED)
    com = (numbers[1], numbers[2], numbers[3]) if len(numbers) == 4 else (0.0, 0.0, 0.0)
    return numbers[0], com


def parse_gravity(text: str | None, measurement_frame: bool = False
                  ) -> str | tuple[float, float, float]:
    """``floor``, ``ceiling`` or ``X,Y,Z`` (any length, not zero); with
    ``measurement_frame`` also ``level`` and ``measurement:X,Y,Z`` (:func:`stated_gravity`
    says in which frame)."""
    return stated_gravity(text, measurement_frame)[0]


def stated_gravity(text: str | None, measurement_frame: bool = False
                   ) -> tuple[str | tuple[float, float, float], GravityFrame]:
    """(``floor``, ``ceiling``, ``level`` as they are, or the vector of ``X,Y,Z`` or
    ``measurement:X,Y,Z``; the frame it is in: the measurement frame's for ``level`` and
    ``measurement:``), which only ``measurement_frame`` accepts."""
    value = Mount.FLOOR.value if text is None else str(text).strip().lower()
    if value in (m.value for m in Mount):
        return value, GravityFrame.BASE
    frame = GravityFrame.MEASUREMENT if value == LEVEL or value.startswith(
        MEASUREMENT_PREFIX) else GravityFrame.BASE
    if frame is GravityFrame.MEASUREMENT:
        if not measurement_frame:
            raise InvalidOption("gravity", text, "floor, ceiling or X,Y,Z, a direction in the "
                                "robot base frame (a gravity in the measurement frame is for "
                                "identifying compliances from measured data, identify and "
                                "calibrate; candidate poses, a simulated robot and a "
                                "calibration at use take the base frame's, which "
                                "parameters.json records)")
        if value == LEVEL:
            return value, frame
        value = value.removeprefix(MEASUREMENT_PREFIX)
    parsed = [parse_number(p.strip()) for p in value.split(",")]
    numbers = [float(p) for p in parsed if p is not None]
    if len(parsed) != 3 or len(numbers) != 3 or not any(numbers):
        raise InvalidOption("gravity", text, GRAVITY_STATED_EXPECTED if measurement_frame
                            else GRAVITY_EXPECTED)
    return (numbers[0], numbers[1], numbers[2]), frame


def stated_payload(text: str | None, option: str = "payload"
                   ) -> tuple[float, tuple[float, float, float]]:
    """``--payload`` (or the payload ``option``) as :func:`parse_payload`'s (kg, mm), with a
    warning for a centre of mass within COM_LOOKS_LIKE_METRES_MM of the tip but not at it
    (metres given for mm)."""
    mass, com_mm = parse_payload(text, option)
    distance = float(np.linalg.norm(com_mm))
    if mass > 0 and 0 < distance < COM_LOOKS_LIKE_METRES_MM:
        echo_warning(f"--{option.replace('_', '-')} {text}: the centre of mass is "
                     f"{distance:.3g} mm from the tip frame; its X,Y,Z are in mm (a centre of "
                     "mass 0.2 m away is 0,0,200)")
    return mass, com_mm


def validation_payload_of(text: str | None
                          ) -> tuple[float | None, tuple[float, float, float]]:
    """``--validate-payload KG[,X,Y,Z]`` as the API's ``validation_payload_mass_kg`` (None
    when not given) and ``validation_payload_com_tip_m`` (m, tip frame)."""
    if text is None:
        return None, (0.0, 0.0, 0.0)
    mass, com_mm = stated_payload(text, "validate_payload")
    x, y, z = (mm_to_m(v) for v in com_mm)
    return mass, (x, y, z)


def compliance_setup_of(payload_text: str | None, gravity_text: str | None,
                        measurement_frame: bool = False) -> ComplianceSetup:
    """The `ComplianceSetup` of --payload and --gravity (``measurement_frame``: a gravity in
    the measurement frame is accepted, for an identification); a warning for a centre of mass
    within COM_LOOKS_LIKE_METRES_MM of the tip but not at it (metres given for mm)."""
    mass, com_mm = stated_payload(payload_text)
    gravity, frame = stated_gravity(gravity_text, measurement_frame)
    return setup_of_mm(mass, com_mm, gravity, gravity_frame=frame)  # warned of above


def compliance_options_of(compliance_text: str | None, payload_text: str | None,
                          gravity_text: str | None, measured: bool = False
                          ) -> ComplianceOptions:
    """The `ComplianceOptions` of --compliance, --payload and --gravity (a payload or a
    gravity direction without --compliance is the library's error: it would change
    nothing); ``measured``: for an identification from measured data, which also takes a
    gravity in the measurement frame (a selection or identifiability analysis of candidate
    poses has no measurement frame)."""
    joints = compliance_joints(compliance_text if compliance_text is not None else "none")
    return ComplianceOptions(joints, compliance_setup_of(payload_text, gravity_text,
                                                         measurement_frame=measured))
