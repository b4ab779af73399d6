"""ABB RAPID module (thesis Sec. 6.1.3): one ``CONST jointtarget`` per target (degrees, 9E9
for absent external axes), a ``PROC`` that runs ``MoveAbsJ name,speed,zone,tool;`` through
them, and the ``PERS tooldata`` of the identified tool frame (mm, unit quaternion w x y z,
ABB's order; the scalar first, sign chosen with w >= 0) and of the nominal tool frame, the
one the nominal-controller targets (``x_nominal..gz_nominal``) belong to (review r222 F1).
With ``motion`` linear or joint the targets are instead ``CONST robtarget``s of those
nominal-controller poses with the compensated joints' confdata, run by ``MoveL`` / ``MoveJ``
with the nominal tool (:mod:`calibkit.export.rapid_targets`; review r222 F2): a controller
with the nominal model then commands the compensated joints at each target, and a linear
path between them.

Only for robots whose controller calibkit knows to be ABB (``Robot.controller``, set for the
built-in irb6600 and irb120): the jointtargets assume that the model's q are ABB's axis
angles, and the tooldata that ``Robot.flange_T_last_frame`` is ABB's flange frame tool0.
Other robots (any URDF, the UR and Panda models) are refused rather than given a program for
a controller they do not have. A jointtarget has no confdata (MoveAbsJ moves the axes
themselves, joint-interpolated between targets: no straight path); each target's
configuration (branch, and ABB confdata [cf1,cf4,cf6,cfx]) is written as a comment beside it,
with its predicted standard error (the parameters' uncertainty) and new-measurement spread
(with the error the calibration's fit left unexplained).
With joint compliance the module's header comments give the compliances and the payload the
targets were compensated for (the jointtargets include the deflection under that payload).
"""

from __future__ import annotations

import re
import warnings
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.arguments import number, point
from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.dynamics.setup import MAX_PAYLOAD_COM_DISTANCE_M, MAX_PAYLOAD_KG, ComplianceSetup
from calibkit.errors import CalibkitWarning, InputError, InvalidOption
from calibkit.export.rapid_targets import (
    DEFAULT_TARGET_PREFIX,
    MOTION_INSTRUCTIONS,
    orient_wxyz,
    rapid_number,
    robtarget_declaration,
    undefined_data_warning,
)
from calibkit.identification.extrapolation import unexplained_error_warning
from calibkit.identification.tip_orientation import unobserved_placement_warning
from calibkit.kinematics.abb_confdata import Confdata
from calibkit.model.parameter_covariance import ParameterCovariance
from calibkit.robots.registry import Controller, Robot
from calibkit.units import (
    MM_PER_M,
    PPM_PER_UNIT,
    compliance_file_unit,
    compliance_to_file_unit,
    m_to_mm,
)
from calibkit.workflows.correct import Correction

# the tooldata's mass where neither the settings nor a payload give one (ABB needs one > 0)
DEFAULT_TOOL_MASS_KG = 1.0
_NAME_CHARS = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_")
MAX_NAME_LENGTH = 32  # RAPID's limit on an identifier
# RAPID's reserved words (RAPID is case-insensitive): none may name a module, routine or data
RESERVED_WORDS = frozenset("""ALIAS AND BACKWARD CASE CONNECT CONST DEFAULT DIV DO ELSE ELSEIF
    ENDFOR ENDFUNC ENDIF ENDMODULE ENDPROC ENDRECORD ENDTEST ENDTRAP ENDWHILE ERROR EXIT FALSE
    FOR FROM FUNC GOTO IF INOUT LOCAL MOD MODULE NOSTEPIN NOT NOVIEW OR PERS PROC RAISE
    READONLY RECORD RETRY RETURN STEP SYSMODULE TEST THEN TO TRAP TRUE TRYNEXT UNDO VAR
    VIEWONLY WHILE WITH XOR""".split())
# the data types the module uses: a module, routine or tool named so would shadow them
USED_TYPES = frozenset({"JOINTTARGET", "TOOLDATA", "SPEEDDATA", "ZONEDATA", "ROBTARGET",
                        "LOADDATA", "POSE", "POS", "ORIENT", "CONFDATA", "EXTJOINT", "ROBJOINT",
                        "WOBJDATA", "NUM", "BOOL", "STRING"})
# ABB's predefined zonedata (fine, z0..z200) and speeddata (v5..v7000, vmax) names: a speed
# named like a zone, or a zone like a speed, has the two swapped
_ZONE_NAME = re.compile(r"(?i)fine|z\d+")
_SPEED_NAME = re.compile(r"(?i)v\d+|vmax")
# the tooldata's mass is written with 3 decimals; ABB needs it > 0
MIN_TOOL_MASS_KG = 0.001


@dataclass(frozen=True)
class RapidSettings:
    """Names and motion settings of the RAPID module, and the tool's load: mass (kg) and
    centre of gravity in tool0, ABB's wrist frame (mm). None: the payload at use (the one
    the targets compensate the deflection for; its centre of mass carried from the tip frame
    into tool0), else DEFAULT_TOOL_MASS_KG at tool0's origin."""
    module: str = "CalibkitTargets"
    procedure: str = "CalibkitPath"
    tool: str = "Tool_TMac"
    speed: str = "v80"
    zone: str = "fine"
    # None: DEFAULT_TARGET_PREFIX of the motion (JointTarget_, Target_)
    target_prefix: str | None = None
    tool_mass_kg: float | None = None
    tool_cog_mm: tuple[float, float, float] | None = None
    # the tooldata of the nominal tool frame (the one the robtargets and correct's
    # x_nominal..gz_nominal belong to)
    nominal_tool: str = "Tool_Nominal"
    # absj: MoveAbsJ to jointtargets; linear, joint: MoveL, MoveJ to robtargets
    motion: str = "absj"

    def __post_init__(self) -> None:
        if self.motion not in MOTION_INSTRUCTIONS:
            raise InvalidOption("motion", self.motion, "one of " + ", ".join(
                MOTION_INSTRUCTIONS))
        if self.target_prefix is None:
            object.__setattr__(self, "target_prefix", DEFAULT_TARGET_PREFIX[self.motion])
        names = (("module", self.module), ("procedure", self.procedure), ("tool", self.tool),
                 ("nominal_tool", self.nominal_tool))
        for option, value in (*names, ("speed", self.speed), ("zone", self.zone)):
            if not _is_identifier(value) or value.upper() in RESERVED_WORDS:
                raise InvalidOption(option, value, f"a RAPID identifier (a letter, then "
                                    f"letters, digits, _; at most {MAX_NAME_LENGTH} "
                                    "characters; not a reserved word such as MODULE)")
        for option, value in names:
            if value.upper() in USED_TYPES:
                raise InvalidOption(option, value, "a name that is not one of the data types "
                                    "the module uses (jointtarget, tooldata, speeddata, ...)")
        for option, value in (("speed", self.speed), ("zone", self.zone)):
            rest = value.upper()[len(self.target_prefix):] \
                if isinstance(self.target_prefix, str) else ""
            if isinstance(self.target_prefix, str) and \
                    value.upper().startswith(self.target_prefix.upper()) and rest.isdigit():
                raise InvalidOption("target_prefix", self.target_prefix,
                                    f"a prefix whose target names (<prefix><k>) are not the "
                                    f"{option} {value} (RAPID names are case-insensitive)")
        if _ZONE_NAME.fullmatch(self.speed):
            raise InvalidOption("speed", self.speed, "a speeddata (such as v80; fine and z<k> "
                                "are zonedata: the speed and zone swapped?)")
        if _SPEED_NAME.fullmatch(self.zone):
            raise InvalidOption("zone", self.zone, "a zonedata (such as fine or z10; v<k> is a "
                                "speeddata: the speed and zone swapped?)")
        # the first target's name, <prefix>1, stands for all: the longest adds digits
        if not isinstance(self.target_prefix, str) or \
                not _is_identifier(f"{self.target_prefix}1") or \
                self.target_prefix.upper() in RESERVED_WORDS:
            raise InvalidOption("target_prefix", self.target_prefix,
                                "the start of a RAPID identifier (a letter, then letters, "
                                f"digits, _; with the target's number at most "
                                f"{MAX_NAME_LENGTH} characters)")
        # the names the module declares must not clash (RAPID is case-insensitive) with each
        # other, with a target's name, or with what the module uses: it would not load
        used = {"TOOL0", "WOBJ0", "LOAD0", *(m.upper() for m in MOTION_INSTRUCTIONS.values()),
                self.speed.upper(), self.zone.upper()}
        declared: dict[str, str] = {}  # name -> the option that declared it
        for option, value in names:
            upper = value.upper()
            target = upper.startswith(self.target_prefix.upper()) and \
                upper[len(self.target_prefix):].isdigit()
            if upper in used or target or upper in declared:
                # of two names alike, the one changed from its default clashed (review r222
                # F5: --rapid-proc Tool_TMac was blamed on --rapid-tool)
                other = declared.get(upper)
                if other is not None and value == _default(option) \
                        and getattr(self, other) != _default(other):
                    option, other = other, option
                raise InvalidOption(option, getattr(self, option), "a name the module does "
                                    "not use otherwise (RAPID names are case-insensitive): "
                                    "not tool0, wobj0, load0, MoveAbsJ, MoveL, MoveJ, the "
                                    "speed or zone, a target's name "
                                    f"({self.target_prefix}<k>), nor the module's, "
                                    "procedure's, tool's or nominal tool's"
                                    + ("" if other is None else f" (`{other}` is {value})"))
            declared[upper] = option
        if self.tool_mass_kg is not None:
            object.__setattr__(self, "tool_mass_kg", number(
                "tool_mass_kg", self.tool_mass_kg, MIN_TOOL_MASS_KG, MAX_PAYLOAD_KG, unit="kg"))
        if self.tool_cog_mm is not None:
            cog = point("tool_cog_mm", self.tool_cog_mm, unit="mm")
            if not np.linalg.norm(cog) <= MM_PER_M * MAX_PAYLOAD_COM_DISTANCE_M:
                raise InvalidOption("tool_cog_mm", self.tool_cog_mm,
                                    f"a centre of gravity within "
                                    f"{MM_PER_M * MAX_PAYLOAD_COM_DISTANCE_M:g} mm of tool0")
            object.__setattr__(self, "tool_cog_mm", cog)

    def tool_load(self, flange_T_tip: pin.SE3, payload: ComplianceSetup | None
                  ) -> tuple[float, np.ndarray, str]:
        """The tooldata's load: mass (kg), centre of gravity in tool0 (mm), and where each
        came from (a comment), for the ``payload`` at use, whose centre of mass is in the
        chain's tip frame, ``flange_T_tip`` in tool0: the nominal tip, where the gravity
        model puts the payload (not the calibrated tool: an IRB 120's probe 111 mm out
        along tool0's z had moved the load's centre of gravity by as much)."""
        loaded = payload is not None and payload.payload_mass_kg > 0
        if self.tool_mass_kg is not None:
            mass, mass_from = self.tool_mass_kg, "as given"
        elif loaded:
            mass, mass_from = payload.payload_mass_kg, "the payload's"  # type: ignore[union-attr]
        else:
            mass, mass_from = DEFAULT_TOOL_MASS_KG, "the default (no payload given)"
        if self.tool_cog_mm is not None:
            cog, cog_from = np.array(self.tool_cog_mm, dtype=float), "as given"
        elif loaded:
            com_tip_m = np.asarray(payload.payload_com_tip_m, dtype=float)  # type: ignore[union-attr]
            cog, cog_from = m_to_mm(flange_T_tip.act(com_tip_m)), "the payload's"
        else:
            cog, cog_from = np.zeros(3), "tool0's origin (no payload given)"
        if not loaded and self.tool_mass_kg is None and self.tool_cog_mm is None:
            return float(mass), cog, (f"tool load: {_number(mass, 3)} kg at tool0's origin, "
                                      "the defaults (no payload given): set it to the tool's")
        return float(mass), cog, (f"tool load: mass {_number(mass, 3)} kg {mass_from}, centre "
                                  f"of gravity {cog_from} (in tool0, mm)")


def _default(option: str) -> object:
    """The default of the RapidSettings field ``option``."""
    return RapidSettings.__dataclass_fields__[option].default


def _is_identifier(value: object) -> bool:
    """A RAPID identifier: a letter, then letters, digits and _, at most MAX_NAME_LENGTH."""
    return isinstance(value, str) and bool(value) and value[0].isascii() and \
        value[0].isalpha() and set(value) <= _NAME_CHARS and len(value) <= MAX_NAME_LENGTH


def check_rapid_robot(robot: Robot) -> None:
    """Raise :class:`InputError` unless ``robot`` is one whose ABB conventions are known."""
    if robot.controller is not Controller.ABB:
        raise InputError(
            f"`rapid` writes ABB RAPID, whose jointtargets are ABB axis angles and whose "
            f"tooldata is given in ABB's flange frame tool0; calibkit knows these conventions "
            f"only for the built-in irb6600 and irb120, not for robot '{robot.name}', so no "
            "module is written")


def compliance_comments(robot: Robot, compliance: JointCompliance) -> list[str]:
    """Header comment lines: the compliances (urad/Nm, um/N) and the payload and gravity
    direction the targets were compensated for."""
    values = []
    for k, (value, revolute) in enumerate(zip(compliance.values,
                                              compliance.gravity.joints.revolute), start=1):
        shown = _number(compliance_to_file_unit(value, revolute), 4)
        values.append(f"c{k} {shown} {compliance_file_unit(revolute)}")
    setup = compliance.setup
    com = ",".join(_number(m_to_mm(v), 3) for v in setup.payload_com_tip_m)
    direction = ",".join(_number(v, 6) for v in setup.gravity_direction_base)
    return [f"joint compliances: {', '.join(values)}",
            f"targets compensate the gravity deflection with a payload of "
            f"{_number(setup.payload_mass_kg, 3)} kg at [{com}] mm in {robot.chain.tip_name}, "
            f"gravity along [{direction}] in {robot.chain.base_name}; another payload needs "
            "new targets"]


def joint_gain_comment(joint_gains: np.ndarray) -> str:
    """The header comment of the joint gains (ppm) the corrections were computed with."""
    shown = ", ".join(f"gain{k} {_number(float(v) * PPM_PER_UNIT, 4)} ppm"
                      for k, v in enumerate(joint_gains, start=1))
    return (f"joint gains: {shown} (the joints move (1 + gain) q; the jointtargets are the "
            "commanded joints, with the gains in them)")


def rapid_module_of(robot: Robot, calibrated_values: np.ndarray,
                    corrections: Sequence[Correction],
                    settings: RapidSettings = RapidSettings(),
                    compliance: JointCompliance | None = None,
                    payload: ComplianceSetup | None = None,
                    covariance: ParameterCovariance | None = None,
                    joint_gains: np.ndarray | None = None) -> str:
    """The module of ``corrections`` on ``robot`` (ABB only), the tool frame of the
    calibrated model and the nominal tool frame in tool0, and each target's configuration
    (and predicted standard error and new-measurement spread, when the corrections have
    them) as a comment; with ``compliance`` (the one the corrections were computed with) its
    values and payload as header comments. The tool load (unless ``settings`` give it) is
    the ``payload`` at use, by default the compliance's. With ``covariance`` (the
    calibration's), header comments repeat the warnings of an error its fit left unexplained
    and of a marker calibration's unobserved tip placement; with ``joint_gains`` (the ones
    the corrections were computed with, since 0.2.26) a header comment gives them (the
    jointtargets are commanded joints: the gains are in them). CalibkitWarnings name a speed
    or zone that is not ABB's predefined, and a tool load that is the placeholder."""
    check_rapid_robot(robot)
    n = robot.chain.n_joints
    flange_T_tool = robot.flange_T_last_frame * robot.chain.segment_transform(
        n, np.asarray(calibrated_values, dtype=float))
    flange_T_tip = robot.flange_T_last_frame * robot.chain.segment_transform(
        n, robot.chain.table.nominal())
    comments = [_target_comment(c) for c in corrections]
    header = [] if compliance is None else compliance_comments(robot, compliance)
    if joint_gains is not None:
        header.append(joint_gain_comment(joint_gains))
    if covariance is not None:
        notes = [unexplained_error_warning(covariance),
                 None if covariance.markers is None else unobserved_placement_warning(
                     "targets")]
        header += [f"warning: {note}" for note in notes if note is not None]
    if payload is None and compliance is not None:
        payload = compliance.setup
    robtargets = None
    if settings.motion != "absj":
        missing = [c.pose_row for c in corrections if c.confdata is None]
        if missing:
            raise InputError(f"robtargets need each target's ABB confdata, which robot "
                             f"'{robot.name}' does not give (target row {missing[0]})")
        robtargets = [(c.nominal_target, c.confdata) for c in corrections
                      if c.confdata is not None]
    _warn_of_module_data(settings, payload, compliance is not None)
    return rapid_module_text(np.array([c.q for c in corrections]), flange_T_tool,
                             robot.chain.lower, robot.chain.upper, settings, comments, header,
                             payload, flange_T_tip, robtargets)


def _target_comment(c: Correction) -> str:
    """A target's comment: its row, configuration, and the spreads of the position reached
    (labelled: the parameters' uncertainty, and with the fit's unexplained error)."""
    text = f"target row {c.pose_row}, branch {c.branch}"
    if c.confdata is not None:
        text += f", confdata {c.confdata.rapid()}"
    if c.predicted_std_m is not None:  # the calibration's own uncertainty there
        text += (f", predicted standard error {m_to_mm(c.predicted_std_m):.3g} mm (the "
                 "parameters' uncertainty only)")
    if c.new_measurement_std_m is not None:
        text += (f", new-measurement std {m_to_mm(c.new_measurement_std_m):.3g} mm (with the "
                 "fit's unexplained error)")
    return text


_number = rapid_number


def tooldata_quaternion(flange_T_tool: pin.SE3) -> np.ndarray:
    """The tool orientation as RAPID's ``orient`` [q1, q2, q3, q4] = [w, x, y, z], w >= 0."""
    return orient_wxyz(flange_T_tool.rotation)


def tooldata_declaration(name: str, flange_T_tool: pin.SE3, mass_kg: float,
                         cog_mm: np.ndarray) -> str:
    """``PERS tooldata name:=[TRUE,[[x,y,z],[q1..q4]],[mass,[cog],[1,0,0,0],0,0,0]];``."""
    xyz = ",".join(_number(v, 3) for v in m_to_mm(flange_T_tool.translation))
    wxyz = ",".join(_number(v, 8) for v in tooldata_quaternion(flange_T_tool))
    cog = ",".join(_number(v, 3) for v in cog_mm)
    return (f"PERS tooldata {name}:=[TRUE,[[{xyz}],[{wxyz}]],[{_number(mass_kg, 3)},"
            f"[{cog}],[1,0,0,0],0,0,0]];")


def rapid_module_text(joint_targets_rad: np.ndarray, flange_T_tool: pin.SE3,
                      lower_rad: np.ndarray, upper_rad: np.ndarray,
                      settings: RapidSettings = RapidSettings(),
                      comments: Sequence[str] | None = None,
                      header_comments: Sequence[str] = (),
                      payload: ComplianceSetup | None = None,
                      flange_T_tip: pin.SE3 | None = None,
                      robtargets: Sequence[tuple[pin.SE3, Confdata]] | None = None) -> str:
    """Module text; ``flange_T_tool`` is the tool frame in the controller's flange frame
    (tool0), ``flange_T_tip`` the nominal tool frame there (the chain's nominal tip; None:
    tool0), declared as ``settings.nominal_tool``. Refuses joint values outside [lower,
    upper] (the controller's limits). ``comments`` (one per target) are written above each
    target, ``header_comments`` below the module's own; the tool load is
    ``settings.tool_load`` with ``payload``, whose centre of mass is in the chain's tip
    frame. With ``settings.motion`` linear or joint, ``robtargets`` (one per target: the
    nominal-controller TCP pose in the base frame, m, and the confdata of the compensated
    joints) are declared and moved to with the nominal tool."""
    q = np.atleast_2d(joint_targets_rad)
    if q.shape[1] != 6:
        raise InputError(f"RAPID jointtargets need 6 robot axes, the model has {q.shape[1]}")
    if comments is not None and len(comments) != len(q):
        raise ValueError(f"{len(comments)} comments for {len(q)} targets")
    if settings.motion != "absj" and (robtargets is None or len(robtargets) != len(q)):
        raise ValueError(f"motion {settings.motion} needs one robtarget per target")
    if not np.all(np.isfinite(q)):
        i, k = np.argwhere(~np.isfinite(q))[0]
        raise InputError(f"target {i}: joint {k + 1} is {q[i, k]}, not a finite angle")
    prefix = str(settings.target_prefix)
    too_many = len(str(len(q))) - 1  # digits beyond the first target's one
    if len(f"{prefix}{len(q)}") > MAX_NAME_LENGTH:
        raise InvalidOption("target_prefix", settings.target_prefix,
                            f"at most {MAX_NAME_LENGTH - 1 - too_many} characters for "
                            f"{len(q)} targets (RAPID names have at most {MAX_NAME_LENGTH})")
    outside = np.argwhere((q < lower_rad - 1e-9) | (q > upper_rad + 1e-9))
    if len(outside):
        i, k = outside[0]
        raise InputError(f"target {i}: joint {k + 1} = {np.degrees(q[i, k]):.3f} deg is outside "
                         f"the controller limits [{np.degrees(lower_rad[k]):g}, "
                         f"{np.degrees(upper_rad[k]):g}] deg")
    nominal_tool = pin.SE3.Identity() if flange_T_tip is None else flange_T_tip
    mass, cog_mm, load_origin = settings.tool_load(nominal_tool, payload)
    absj = settings.motion == "absj"
    lines = [f"MODULE {settings.module}",
             "  ! generated by calibkit: compensated joint targets of the calibrated robot"
             if absj else
             "  ! generated by calibkit: nominal-controller robtargets in the robot's base frame "
             "(wobj0 where the world frame is the base frame, as on a default installation) "
             "whose nominal inverse kinematics are the compensated joints of the calibrated "
             "robot",
             "  ! assumes the model's joint values are the ABB axis angles (deg here) and gives "
             "the tool in tool0",
             f"  ! {settings.tool}: the calibrated tool frame (the calibrated model's, in "
             "tool0)" + (": MoveAbsJ moves the axes, the tool sets the load and TCP speed"
                         if absj else ""),
             f"  ! {settings.nominal_tool}: the nominal tool frame (in tool0), the one "
             + ("correct's nominal-controller targets (x_nominal..gz_nominal) belong to, on a "
                "controller with the nominal model" if absj else
                "these robtargets (correct's x_nominal..gz_nominal) belong to: run them only "
                "with it, on a controller with the nominal model"),
             *(f"  ! {line}" for line in header_comments),
             f"  ! {load_origin}",
             "  " + tooldata_declaration(settings.tool, flange_T_tool, mass, cog_mm),
             "  " + tooldata_declaration(settings.nominal_tool, nominal_tool, mass, cog_mm)]
    names = []
    for i, row in enumerate(q, start=1):
        name = f"{prefix}{i}"
        names.append(name)
        if comments is not None:
            lines.append(f"  ! {name}: {comments[i - 1]}")
        if absj:
            joints = ",".join(_number(np.degrees(v), 4) for v in row)
            lines.append(f"  CONST jointtarget {name}:=[[{joints}],"
                         "[9E9,9E9,9E9,9E9,9E9,9E9]];")
        else:
            assert robtargets is not None  # checked above
            lines.append("  " + robtarget_declaration(name, *robtargets[i - 1]))
    lines.append(f"  PROC {settings.procedure}()")
    instruction = MOTION_INSTRUCTIONS[settings.motion]
    tool = settings.tool if absj else settings.nominal_tool
    if not absj:  # the configuration of each robtarget is monitored (ABB's default)
        lines += ["    ConfL \\On;" if settings.motion == "linear" else "    ConfJ \\On;"]
    for name in names:
        lines.append(f"    {instruction} {name},{settings.speed},{settings.zone},{tool};")
    lines += ["  ENDPROC", "ENDMODULE", ""]
    return "\n".join(lines)


def _warn_of_module_data(settings: RapidSettings, payload: ComplianceSetup | None,
                         compliant: bool) -> None:
    """CalibkitWarnings of data the module references but ABB does not predefine (review
    r222 F4) and of a tooldata load that is the placeholder (F6). The payload is named as a
    way to give the load only for a ``compliant`` calibration: a rigid one's payload
    deflects nothing, and the command line warned so (review r222c)."""
    undefined = undefined_data_warning(settings.speed, settings.zone)
    if undefined is not None:
        warnings.warn(undefined, CalibkitWarning, stacklevel=3)
    if settings.tool_mass_kg is None and (payload is None or payload.payload_mass_kg <= 0):
        payload_too = " or its payload (`payload_mass_kg`)" if compliant else ""
        warnings.warn(f"the tooldata's load is the placeholder {DEFAULT_TOOL_MASS_KG:g} kg "
                      "(no payload or tool mass given): give the tool's mass and centre of "
                      f"gravity (`tool_mass_kg`, `tool_cog_mm`){payload_too}; a wrong load "
                      "degrades the path accuracy and the motion supervision", CalibkitWarning,
                      stacklevel=3)
