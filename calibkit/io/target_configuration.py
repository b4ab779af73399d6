"""Per-target arm configurations in a targets CSV: an optional ``branch`` column (0..7, the
closed-form branch) or the four ABB confdata columns ``cf1, cf4, cf6, cfx`` (integers, cfx
0..7; see ``calibkit.kinematics.abb_confdata``)."""

from __future__ import annotations

from calibkit.errors import InputError
from calibkit.io.csv_table import CsvTable
from calibkit.io.numbers import parse_integer
from calibkit.kinematics.abb_confdata import Confdata
from calibkit.kinematics.arm_configuration import confdata_reader
from calibkit.kinematics.configuration import TargetConfiguration
from calibkit.robots.registry import Controller, Robot

CONFDATA_COLUMNS = ("cf1", "cf4", "cf6", "cfx")


def read_target_configurations(table: CsvTable, robot: Robot
                               ) -> list[TargetConfiguration] | None:
    """The configuration of every row, or None when the file has no configuration column; a
    file with both a ``branch`` and the confdata columns (correct's output) must give each
    row the same branch in both."""
    has_branch = table.has("branch")
    confdata_columns = [c for c in CONFDATA_COLUMNS if table.has(c)]
    if not has_branch and not confdata_columns:
        return None
    if robot.closed_form_ik is None and (has_branch or confdata_reader(robot) is None):
        raise InputError(f"robot '{robot.name}' has no closed-form IK and so no branch "
                         f"numbers: drop column '{'branch' if has_branch else 'cfx'}' and give "
                         "`seeds` (joint values in the configuration to keep)"
                         + (", or only the ABB 'cf1,cf4,cf6,cfx' columns"
                            if confdata_reader(robot) is not None else ""),
                         file=table.source)
    if has_branch and not confdata_columns:
        return [TargetConfiguration(value) for value in _integers(table, "branch", 0, 7)]
    missing = [c for c in CONFDATA_COLUMNS if c not in confdata_columns]
    if missing:
        raise InputError(f"confdata needs the four columns cf1, cf4, cf6, cfx; missing "
                         f"{', '.join(missing)}", file=table.source)
    if robot.controller is not Controller.ABB:
        raise InputError(f"confdata (cf1, cf4, cf6, cfx) is ABB's; robot '{robot.name}' is not "
                         "an ABB robot calibkit knows: give a 'branch' column instead",
                         file=table.source)
    columns = [_integers(table, "cf1"), _integers(table, "cf4"), _integers(table, "cf6"),
               _integers(table, "cfx", 0, 7)]
    configurations = [TargetConfiguration.from_confdata(Confdata(*row))
                      for row in zip(*columns)]
    if has_branch:  # both (correct's own output, or fk's of it): they must agree
        for i, (branch, asked) in enumerate(zip(_integers(table, "branch", 0, 7),
                                                configurations)):
            if branch != asked.branch:
                raise InputError(f"branch {branch} is not the branch of the row's confdata "
                                 f"(cfx {columns[3][i]}: branch {asked.branch}); give one of "
                                 "them, or both alike", file=table.source,
                                 row=table.line_number(i), column="branch")
    return configurations


def _integers(table: CsvTable, column: str, low: int | None = None,
              high: int | None = None) -> list[int]:
    values = []
    expected = "an integer" if low is None else f"an integer in {low}..{high}"
    for i, text in enumerate(table.column_text(column)):
        value = parse_integer(text)
        if value is None or (low is not None and high is not None and not low <= value <= high):
            raise InputError(f"expected {expected}, got {text.strip()!r}", file=table.source,
                             row=table.line_number(i), column=column)
        values.append(value)
    return values
