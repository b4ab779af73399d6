"""``parameters.csv`` (INTERFACE.md): name, unit, nominal, identified, deviation, std_error,
identifiable. Lengths in mm, angles in rad; deviation and std_error in um and mrad. Joint
compliances (rows c1..cN, chain joints in order) are in urad/Nm (um/N for a prismatic joint)
in every value column; ``identifiable`` is N where the joint carries no gravity torque. Joint
gains (rows gain1..gainN, since 0.2.26) are in ppm in every value column."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from calibkit.arguments import file_path, flag
from calibkit.errors import InputError, UnknownParameter
from calibkit.io.csv_table import CsvTable, format_csv, format_number
from calibkit.io.files import check_input_file
from calibkit.io.numbers import parse_number
from calibkit.model.chain import JointType, KinematicChain
from calibkit.model.parameters import Parameter, ParameterTable, Quantity

_MARKER = re.compile(r"^marker\d+_[xyz]$")
_COMPLIANCE = re.compile(r"^c(\d+)$")
_LINK_INERTIAL = re.compile(r"^(mass|mcx|mcy|mcz)(\d+)$")
_GAIN = re.compile(r"^gain(\d+)$")
_INERTIAL_FIELDS = ("mass", "mcx", "mcy", "mcz")
HEADER = ["name", "unit", "nominal", "identified", "deviation", "std_error", "identifiable"]


def _file_scale(parameter: Parameter) -> tuple[str, float, float]:
    """(unit, SI -> file unit, SI -> deviation unit)."""
    quantity = parameter.unit
    return quantity.file_unit, quantity.file_scale, quantity.deviation_scale


def format_parameters(table: ParameterTable, identified: np.ndarray,
                      std_error: np.ndarray | None = None,
                      status: list[str] | None = None) -> str:
    """CSV text for ``identified`` values (m, rad) against the table's nominal values;
    ``status`` per parameter: I (identified), N (not identifiable), - (not in the model)."""
    rows = []
    nominal = table.nominal()
    for i, parameter in enumerate(table):
        unit, scale, deviation_scale = _file_scale(parameter)
        std = "" if std_error is None or not np.isfinite(std_error[i]) else \
            format_number(std_error[i] * deviation_scale)
        flag = "" if status is None else status[i]
        rows.append([parameter.name, unit, format_number(nominal[i] * scale),
                     format_number(identified[i] * scale),
                     format_number(parameter.deviation(identified[i]) * deviation_scale), std,
                     flag])
    return format_csv(HEADER, rows)


# the other files a calibration writes beside parameters.csv, by their suffix
_RECORD_SUFFIXES = {".json": "JSON", ".yaml": "YAML", ".yml": "YAML"}
# the first line of a YAML mapping ("robot: irb6600"), which no CSV header is
_YAML_KEY = re.compile(r"^[A-Za-z_][\w-]*:(\s|$)")


def marker_rows(table: CsvTable) -> tuple[str, ...]:
    """The identified marker offset rows (marker1_x, ...) of a parameters file's ``table``
    (:func:`parameters_table`): a calibration from marker positions, whose tip frame stays
    at its nominal place relative to the markers. A file's x, y, z point (its offset is in
    the tool) has marker rows marked '-' (not identified), which are not counted."""
    names = table.column_text("name")
    status = table.column_text("identifiable") if table.has("identifiable") else \
        ["I"] * len(names)
    return tuple(n for n, s in zip(names, status) if _MARKER.match(n) and s.strip() != "-")


def identified_base_rows(table: CsvTable) -> tuple[str, ...]:
    """The base rows (base_x, ...) a parameters file's ``table`` (:func:`parameters_table`)
    marks identified (I) with an identified value other than the nominal one: a calibration
    that fitted its base frame, whose poses are in the measurement frame. A given or
    registered base has them marked '-'; a hand-made file's base rows at nominal and a file
    without the identifiable column say nothing."""
    if not (table.has("identifiable") and table.has("nominal") and table.has("identified")):
        return ()
    rows = zip(table.column_text("name"), table.column_text("identifiable"),
               table.column_text("nominal"), table.column_text("identified"))
    return tuple(name for name, status, nominal, identified in rows
                 if name.startswith("base_") and status.strip() == "I"
                 and _moved(nominal, identified))


def _moved(nominal: str, identified: str) -> bool:
    """Whether two cells of a parameters file hold different numbers (False if either is
    not a number: the file's reading reports that)."""
    a, b = parse_number(nominal.strip()), parse_number(identified.strip())
    return a is not None and b is not None and a != b


def parameters_table(path: str | Path) -> CsvTable:
    """The CSV table of a parameters file; an :class:`InputError` saying to read
    parameters.csv for a JSON or YAML file (the parameters.json / parameters.yaml a
    calibration writes beside it), known by its suffix or its first line."""
    csv_path = Path(file_path("path", path))
    kind = _RECORD_SUFFIXES.get(csv_path.suffix.lower())
    if kind is None:
        check_input_file(csv_path, "a CSV file")  # a FIFO's first line would be waited on
        try:
            with csv_path.open(encoding="utf-8-sig", errors="replace") as file:
                first = file.readline(4096).strip()
        except OSError:
            first = ""  # CsvTable.read names what is wrong with the file
        kind = "JSON" if first.startswith(("{", "[")) else \
            "YAML" if _YAML_KEY.match(first) and "," not in first else None
    if kind is not None:
        raise InputError(f"a {kind} file, not a parameters CSV: read parameters.csv (a "
                         "calibration writes it beside parameters.json and parameters.yaml)",
                         file=str(path))
    return CsvTable.read(csv_path)


def read_parameters(path: str | Path, table: ParameterTable, complete: bool = True
                    ) -> np.ndarray:
    """Parameter values (SI) from a parameters file: the ``identified`` column by name.
    ``complete``: the file must list every parameter of ``table`` (a calibration's file does,
    with the nominal where nothing was identified; a row lost in editing would silently
    apply the nominal); otherwise (a true robot's deviations) the parameters it does not list
    keep their nominal values. Marker offsets (``marker{k}_x|y|z``) describe the measurement
    set-up, not the robot, compliances (``c1..cN``) are read by :func:`read_compliances` and
    joint gains (``gain1..gainN``) by :func:`read_joint_gains`: they are skipped unless
    ``table`` has them, and never required."""
    complete = flag("complete", complete)
    csv_table = parameters_table(path)
    for column in ("name", "identified"):
        if not csv_table.has(column):
            raise InputError(f"missing column '{column}' (a parameters.csv needs name and "
                             "identified)", file=csv_table.source)
    values = table.nominal().copy()
    numbers = csv_table.numbers(["identified"], what="a parameter value")[:, 0]
    units = csv_table.column_text("unit") if csv_table.has("unit") else None
    nominal_in_file = (csv_table.numbers(["nominal"], what="a parameter value")[:, 0]
                       if csv_table.has("nominal") else None)
    deviations = csv_table.column_text("deviation") if csv_table.has("deviation") \
        and nominal_in_file is not None else None
    seen: dict[str, int] = {}
    for i, name in enumerate(csv_table.column_text("name")):
        line = csv_table.line_number(i)
        if name in seen:
            raise InputError(f"parameter {name} appears twice (also on line {seen[name]})",
                             file=csv_table.source, row=line, column="name")
        seen[name] = line
        if (_MARKER.match(name) or _COMPLIANCE.match(name) or _LINK_INERTIAL.match(name)
                or _GAIN.match(name)) and name not in table.names:
            continue
        try:
            k = table.index(name)
        except UnknownParameter as exc:
            raise UnknownParameter(name, exc.valid, file=csv_table.source, row=line,
                                   column="name") from None
        parameter = table[k]
        unit, scale, _ = _file_scale(parameter)
        if units is not None and units[i] != unit:
            raise InputError(f"unit of {name} should be '{unit}', got '{units[i]}'",
                             file=csv_table.source, row=line, column="unit")
        value = numbers[i] / scale
        if not parameter.plausible(value):
            raise InputError(f"{name} = {numbers[i]:g} {unit} cannot be a robot parameter",
                             file=csv_table.source, row=line, column="identified")
        if nominal_in_file is not None and is_arm_link(parameter.link):
            gap = abs(nominal_in_file[i] / scale - parameter.nominal)
            if gap > (NOMINAL_MATCH_M if parameter.is_length else NOMINAL_MATCH_RAD):
                raise InputError(
                    f"nominal {name} = {nominal_in_file[i]:g} {unit}, but this robot's is "
                    f"{parameter.nominal * scale:g} {unit}: the file describes another robot",
                    file=csv_table.source, row=line, column="nominal")
        if not parameter.plausible_deviation(value):
            raise InputError(
                # the difference as typed: degrees read as radians are not wrapped a turn
                f"{name} = {numbers[i]:g} {unit} is {(value - parameter.nominal) * scale:+g} "
                f"{unit} from this robot's nominal {parameter.nominal * scale:g} {unit}; a "
                "calibration moves a link by millimetres and milliradians (degrees or metres "
                "in the file, or another robot?)", file=csv_table.source, row=line,
                column="identified")
        if deviations is not None and deviations[i].strip():
            assert nominal_in_file is not None
            _check_deviation(csv_table, i, parameter, numbers[i], nominal_in_file[i],
                             deviations[i])
        values[k] = value
    _check_status_column(csv_table, [i for i, name in enumerate(csv_table.column_text("name"))
                                     if not (_COMPLIANCE.match(name)
                                             or _LINK_INERTIAL.match(name)
                                             or _GAIN.match(name))], "geometric")
    required = [n for n in table.names if not (_MARKER.match(n) or _COMPLIANCE.match(n)
                                               or _LINK_INERTIAL.match(n) or _GAIN.match(n))]
    missing = [n for n in required if n not in seen]
    if complete and missing:
        listed = ", ".join(missing[:5]) + (f" and {len(missing) - 5} more" if len(missing) > 5
                                            else "")
        raise InputError(f"no row for {listed}: a calibration's parameters file lists every "
                         f"parameter of the robot ({len(required)}; the nominal value where "
                         "nothing was identified)", file=csv_table.source)
    return values


# the ``identifiable`` cells a calibration writes (format_parameters' ``status``)
STATUSES = {"I": "identified", "N": "not identifiable", "-": "not in the model"}
_STATUS_TEXT = ", ".join(f"{k} ({v})" for k, v in STATUSES.items())


def _check_status_column(csv_table: CsvTable, indices: list[int], kind: str) -> None:
    """An InputError naming the line unless the ``identifiable`` column (if any), in the rows
    ``indices`` (0-based: a reader's ``kind`` of rows, geometric or compliance, checked after
    its own checks of them), is empty in every one (a hand-made or true-parameters file
    states no status; compliance rows appended to it may) or holds one of STATUSES in every
    one: a cell '?' or one emptied by hand beside the others had been read as "not
    identified" in silence (which rows are the identified base, marker offsets and
    compliances follows from it)."""
    if not csv_table.has("identifiable"):
        return
    column = csv_table.column_text("identifiable")
    cells = {i: column[i].strip() for i in indices}
    if not any(cells.values()):
        return
    for i, cell in cells.items():
        if cell not in STATUSES:
            what = f"is empty, while other {kind} rows state one" if not cell else \
                f"{cell!r} is not a status"
            raise InputError(f"identifiable {what}: a parameters file's identifiable cells "
                             f"are {_STATUS_TEXT}, or empty in all its {kind} rows",
                             file=csv_table.source, row=csv_table.line_number(i),
                             column="identifiable")


def _check_deviation(csv_table: CsvTable, i: int, parameter: Parameter, identified: float,
                     nominal: float, text: str) -> None:
    """An InputError when row ``i``'s ``deviation`` (um, mrad, a compliance's unit) is not
    its ``identified`` minus its ``nominal`` (file units) within 1 % or a micrometre (a
    microradian; 1e-3 of a compliance's unit): the file says two things, and only
    ``identified`` was read (a hand-made deviations file with 5000 um in ``deviation`` and
    the nominal copied into ``identified`` simulated the nominal robot). Angles a whole turn
    apart agree."""
    line = csv_table.line_number(i)
    try:
        deviation = float(text)
    except ValueError:
        raise InputError(f"deviation {text.strip()!r} is not a number", file=csv_table.source,
                         row=line, column="deviation") from None
    _, scale, deviation_scale = _file_scale(parameter)
    expected = (identified - nominal) / scale * deviation_scale
    floor = (1e-9 if parameter.is_compliance else 1e-6) * deviation_scale
    gap = deviation - expected
    if parameter.unit is Quantity.ANGLE:  # a turn apart is one angle
        turn = 2 * np.pi * deviation_scale
        gap -= turn * np.round(gap / turn)
    if not abs(gap) <= max(0.01 * abs(deviation), floor):
        deviation_unit = parameter.unit.deviation_unit
        raise InputError(f"deviation {deviation:g} {deviation_unit} of {parameter.name} is not "
                         f"identified - nominal = {expected:g} {deviation_unit}; calibkit reads "
                         "'identified' (correct it, or empty the deviation cell)",
                         file=csv_table.source, row=line, column="deviation")


# A parameters file's nominal arm geometry (links 1..N) must be this robot's within these
# (a calibration moves parameters by millimetres; another robot differs by far more).
NOMINAL_MATCH_M = 0.010
NOMINAL_MATCH_RAD = 0.010


def is_arm_link(link: str) -> bool:
    """Links 1..N carry the robot's own geometry (their ``nominal`` column is the robot's);
    0 and L, base, tool and markers depend on the set-up (their ``nominal`` column is the
    start: a guessed base, a guessed tool, a --set value)."""
    return link.isdigit() and link != "0"


def read_values_by_name(path: str | Path, names: list[str]) -> list[float] | None:
    """The ``identified`` values (SI) of ``names`` in a parameters file, or None when the
    file does not list them all (e.g. marker offsets)."""
    csv_table = parameters_table(path)
    listed = dict(zip(csv_table.column_text("name"),
                      csv_table.numbers(["identified"], what="a parameter value")[:, 0]))
    units = dict(zip(csv_table.column_text("name"), csv_table.column_text("unit")))
    if not all(n in listed for n in names):
        return None
    scales = {q.file_unit: q.file_scale for q in Quantity}
    return [float(listed[n]) / scales.get(units.get(n, "rad"), 1.0) for n in names]


@dataclass(frozen=True, eq=False)
class FileCompliances:
    """The compliance rows of a parameters file: ``values`` c1..cN (rad/Nm, m/N; chain
    order), their ``std_errors`` (NaN where a row has none: a hand-made file, a compliance
    not identified) and the chain joints (0-based) marked not identifiable (``identifiable``
    N: their c is 0 for want of data, not a rigid joint)."""

    values: np.ndarray
    std_errors: np.ndarray
    unidentified: tuple[int, ...]
    # each chain body's gravity parameters (mass kg, first moment kg m; N, 4) of a
    # calibration with two or more payloads (since 0.2.25; NaN without a row: the URDF's),
    # None where the file has none
    link_inertials: np.ndarray | None = None


def read_compliances(path: str | Path, chain: KinematicChain, complete: bool = True
                     ) -> np.ndarray | None:
    """The joint compliances c1..cN (rad/Nm, m/N; chain order) of a parameters file, or None
    when it has no compliance rows (:func:`read_compliance_rows`)."""
    rows = read_compliance_rows(path, chain, complete)
    return None if rows is None else rows.values


def read_compliance_rows(path: str | Path, chain: KinematicChain, complete: bool = True
                         ) -> FileCompliances | None:
    """The compliance rows of a parameters file (read once), or None when it has none (a
    geometric calibration). A file with any must have one per joint (a row lost in editing
    would make that joint rigid), unless not ``complete`` (a true robot's deviations: a
    joint without a row is rigid); a row past the chain's joints, a wrong unit (urad/Nm for a
    revolute joint, um/N for a prismatic one) or an implausible value is an
    :class:`InputError` naming the line."""
    found = _joint_rows(path, _COMPLIANCE, chain, "compliance", "compliance",
                        "a compliance value")
    if found is None:
        return None
    csv_table, names, rows, numbers, units, std_texts, status = found
    out = np.zeros(chain.n_joints)
    std_errors = np.full(chain.n_joints, np.nan)
    unidentified = []
    for i, joint in rows:
        revolute = chain.joint_types[joint - 1] is JointType.REVOLUTE
        quantity = Quantity.ROTARY_COMPLIANCE if revolute else Quantity.LINEAR_COMPLIANCE
        value = _row_value(csv_table, i, names[i], numbers[i], units, quantity,
                           "cannot be a joint compliance")
        out[joint - 1] = value
        std_errors[joint - 1] = _std_error(None if std_texts is None else std_texts[i],
                                           quantity.file_scale)
        if status is not None and status[i].strip() == "N":
            unidentified.append(joint - 1)
    missing = [f"c{k}" for k in range(1, chain.n_joints + 1)
               if k not in {joint for _, joint in rows}]
    if missing and flag("complete", complete):
        raise InputError(f"no row for {', '.join(missing)}: a parameters file with "
                         f"compliances lists every joint's (c1..c{chain.n_joints}; 0 where "
                         "none was identified), as calibkit writes them", file=csv_table.source)
    # which compliances were identified (N: not) follows from their status
    _check_status_column(csv_table, [i for i, _ in rows], "compliance")
    return FileCompliances(out, std_errors, tuple(sorted(unidentified)),
                           _link_inertial_rows(csv_table, names, numbers, units, chain, status))


@dataclass(frozen=True, eq=False)
class FileJointGains:
    """The joint-gain rows of a parameters file: ``values`` gain1..gainN (dimensionless;
    chain order), their ``std_errors`` (NaN where a row has none) and the chain joints
    (0-based) whose gain was not identified (``identifiable`` N or -: 0 for want of data or
    left out of the model)."""

    values: np.ndarray
    std_errors: np.ndarray
    unidentified: tuple[int, ...]


def read_joint_gains(path: str | Path, chain: KinematicChain) -> FileJointGains | None:
    """The joint gains of a parameters file (since 0.2.26), or None when it has no gain rows
    (a calibration without them). A file with any lists every joint's (a row lost in editing
    would leave that joint's gain out in silence: 0.05 % of a 6 m track is 3 mm); a row past
    the chain's joints, named twice, in another unit than ppm or beyond 10 % is an
    :class:`InputError` naming the line."""
    found = _joint_rows(path, _GAIN, chain, "gain", "joint gain", "a joint gain")
    if found is None:
        return None
    csv_table, names, rows, numbers, units, std_texts, status = found
    values, std_errors = np.zeros(chain.n_joints), np.full(chain.n_joints, np.nan)
    unidentified = []
    for i, joint in rows:
        values[joint - 1] = _row_value(csv_table, i, names[i], numbers[i], units,
                                       Quantity.JOINT_GAIN,
                                       "is no joint's scale error (at most 10 %, 100000 ppm)")
        std_errors[joint - 1] = _std_error(None if std_texts is None else std_texts[i],
                                           Quantity.JOINT_GAIN.file_scale)
        if status is not None and status[i].strip() in ("N", "-"):
            unidentified.append(joint - 1)
    missing = [f"gain{k}" for k in range(1, chain.n_joints + 1)
               if k not in {joint for _, joint in rows}]
    if missing:
        raise InputError(f"no row for {', '.join(missing)}: a parameters file with joint "
                         f"gains lists every joint's (gain1..gain{chain.n_joints}; 0 where "
                         "none was identified), as calibkit writes them", file=csv_table.source)
    _check_status_column(csv_table, [i for i, _ in rows], "joint gain")
    return FileJointGains(values, std_errors, tuple(sorted(unidentified)))


def _joint_rows(path: str | Path, pattern: re.Pattern, chain: KinematicChain, of: str,
                named_as: str, what: str):
    """The rows of a parameters file named by ``pattern`` (one per chain joint, its number
    the pattern's group), read once: (table, names, [(row, joint)], identified numbers,
    units, std_error cells, identifiable cells), None without any such row; an InputError
    naming the line for a joint named twice (``of``: "the gain of joint 2") or past the
    chain's (``named_as``: "joint gain gain7 names joint 7")."""
    csv_table = parameters_table(path)
    for column in ("name", "identified"):
        if not csv_table.has(column):
            raise InputError(f"missing column '{column}' (a parameters.csv needs name and "
                             "identified)", file=csv_table.source)
    names = csv_table.column_text("name")
    rows = [(i, int(m[1])) for i, n in enumerate(names) if (m := pattern.match(n))]
    if not rows:
        return None
    numbers = csv_table.numbers(["identified"], what=what)[:, 0]
    named: dict[int, str] = {}
    for i, joint in rows:
        line = csv_table.line_number(i)
        if joint in named:
            raise InputError(f"{names[i]} and {named[joint]} both name the {of} of joint "
                             f"{joint}", file=csv_table.source, row=line, column="name")
        named[joint] = names[i]
        if not 1 <= joint <= chain.n_joints:
            raise InputError(f"{named_as} {names[i]} names joint {joint}, but the chain has "
                             f"joints 1..{chain.n_joints}", file=csv_table.source, row=line,
                             column="name")
    units = csv_table.column_text("unit") if csv_table.has("unit") else None
    std_texts = csv_table.column_text("std_error") if csv_table.has("std_error") else None
    status = csv_table.column_text("identifiable") if csv_table.has("identifiable") else None
    return csv_table, names, rows, numbers, units, std_texts, status


def _row_value(csv_table, i: int, name: str, number: float, units: list[str] | None,
               quantity: Quantity, refusal: str) -> float:
    """Row ``i``'s value ``number`` of ``quantity`` in SI; an InputError naming its line for
    another unit than the quantity's file unit, or a value beyond its plausible limit
    ("``name`` = ... ``refusal``")."""
    line = csv_table.line_number(i)
    if units is not None and units[i] != quantity.file_unit:
        raise InputError(f"unit of {name} should be '{quantity.file_unit}', got '{units[i]}'",
                         file=csv_table.source, row=line, column="unit")
    value = number / quantity.file_scale
    if not (np.isfinite(value) and abs(value) <= quantity.plausible_limit):
        raise InputError(f"{name} = {number:g} {quantity.file_unit} {refusal}",
                         file=csv_table.source, row=line, column="identified")
    return value


def _link_inertial_rows(csv_table, names: list[str], numbers: np.ndarray,
                        units: list[str] | None, chain: KinematicChain,
                        status: list[str] | None) -> np.ndarray | None:
    """Each chain body's gravity parameters from the file's mass{k} (kg) and mcx{k},
    mcy{k}, mcz{k} (kg mm) rows, SI (N, 4), None without any; an InputError naming the line
    for a body past the chain's, another unit, a value no link has or a negative mass not
    identified (a URDF's is >= 0: an edit), and one naming the rows missing where some are
    there (a row lost in editing would leave that body's URDF value among fitted ones,
    which take its share: review r225b M3, 0.84 mm against 0.017 predicted)."""
    rows = [(i, m[1], int(m[2])) for i, n in enumerate(names)
            if (m := _LINK_INERTIAL.match(n))]
    if not rows:
        return None
    out = np.full((chain.n_joints, 4), np.nan)
    for i, field, joint in rows:
        line = csv_table.line_number(i)
        if not 1 <= joint <= chain.n_joints:
            raise InputError(f"{names[i]} names the body of joint {joint}, but the chain has "
                             f"joints 1..{chain.n_joints}", file=csv_table.source, row=line,
                             column="name")
        quantity = Quantity.MASS if field == "mass" else Quantity.FIRST_MOMENT
        value = _row_value(csv_table, i, names[i], numbers[i], units, quantity,
                           f"is no link's {quantity.value}")
        if field == "mass" and value < 0 and (status is None or status[i].strip() != "I"):
            raise InputError(f"{names[i]} = {numbers[i]:g} kg is negative: no link weighs less "
                             "than nothing (only a fitted value, identifiable I, stands for a "
                             "combination that may be)", file=csv_table.source, row=line,
                             column="identified")
        out[joint - 1, _INERTIAL_FIELDS.index(field)] = value
    missing = [f"{field}{k + 1}" for k in range(chain.n_joints)
               for a, field in enumerate(_INERTIAL_FIELDS) if np.isnan(out[k, a])]
    if missing:
        listed = ", ".join(missing[:4]) + (f" and {len(missing) - 4} more"
                                           if len(missing) > 4 else "")
        raise InputError(f"no row for {listed}: a parameters file with the links' gravity "
                         f"parameters lists every body's (mass1, mcx1, mcy1, mcz1 .. "
                         f"mcz{chain.n_joints}; the URDF's where not identified), as calibkit "
                         "writes them", file=csv_table.source)
    return out


def _std_error(text: str | None, file_scale: float) -> float:
    """A std_error cell in the file's unit as SI, NaN where empty, unreadable or not > 0."""
    try:
        value = float(text) / file_scale if text is not None else np.nan
    except ValueError:
        return float("nan")
    return value if np.isfinite(value) and value > 0 else float("nan")
