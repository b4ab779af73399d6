"""Poses from Python: candidate configurations a sensor can see (thesis Sec. 4.3 constraints
plus work-cell checks), and the optimal selection among them with its certificates.

SI units: sensor positions in m, angles in rad, sigmas in m and rad.
"""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from calibkit.api.argument_checks import (
    chain_values,
    compliance_argument,
    joints_argument,
    joints_within_limits,
    marker_offsets,
    measurement_kind,
    optional_instance,
    progress_argument,
    robot_argument,
)
from calibkit.arguments import flag, instance, integer, number, point, points, vector
from calibkit.errors import CalibkitWarning, InputError, InvalidOption, NumericalError, choice
from calibkit.identification.compliance import (
    NONE,
    ComplianceOptions,
    chosen_joint_indices,
    compliance_joints,
    gravity_model,
)
from calibkit.identification.identifiability import Identifiability, structural_identifiability
from calibkit.identification.models import Model, candidate_parameters
from calibkit.identification.problem import ParameterSpace
from calibkit.io.columns import LIMIT_MARGIN_SHARE
from calibkit.measurements import (
    DEFAULT_SIGMA_POSITION_M,
    DEFAULT_SIGMA_ROTATION_RAD,
    MeasurementKind,
    measurement_sigmas,
)
from calibkit.model.joints import JointType
from calibkit.model.parametric import ParametricModel
from calibkit.robots.registry import Robot
from calibkit.selection.bound import d_optimal_bound, i_optimal_bound, set_logdet
from calibkit.selection.candidates import (
    MAX_CANDIDATES,
    TOOL_Z,
    SensorConstraint,
    joint_bounds,
    order_as_path,
    sample_candidates,
)
from calibkit.selection.select import PoseSelection, SelectionSettings, candidate_set
from calibkit.selection.select import select_poses as select_from_space
from calibkit.selection.workcell import WorkcellConstraint, workcell_predicate
from calibkit.simulation.sensor import check_sensor_location, default_sensor_mm
from calibkit.units import mm_to_m

Progress = Callable[[int], None]


@dataclass(frozen=True, eq=False)
class CandidatePoses:
    """Configurations (n, N) in rad/m, the angle (rad) between each tool z-axis and the
    direction to the sensor, and where the sensor is (m, reference frame)."""

    joints: np.ndarray
    inclinations_rad: np.ndarray
    sensor_m: np.ndarray
    # (n, k): each marker's normal against the direction from it to the sensor (rad); with
    # markers ``inclinations_rad`` is the ``min_markers``-th smallest (the worst with all)
    marker_inclinations_rad: np.ndarray | None = None


def _bound_within_limits(robot: Robot, name: str, bound: np.ndarray) -> None:
    """An InvalidOption for a sampling bound (a vector of N, or joint 1's (low, high)) of a
    revolute joint past one turn and past its limits (by LIMIT_MARGIN_SHARE of the range):
    degrees given as radians, which had been clipped to the limits without a word. A box
    wider than the limits is a bound that narrows nothing, as on the command line."""
    chain = robot.chain
    joints = [0, 0] if name == "joint1_range_rad" else list(range(chain.n_joints))
    lower, upper = np.asarray(chain.lower, float), np.asarray(chain.upper, float)
    for value, k in zip(bound, joints):
        if chain.joint_types[k] is not JointType.REVOLUTE or abs(value) <= 2 * np.pi:
            continue
        margin = LIMIT_MARGIN_SHARE * (upper[k] - lower[k]) if np.isfinite(
            upper[k] - lower[k]) else 0.0
        if not lower[k] - margin <= value <= upper[k] + margin:
            raise InvalidOption(name, tuple(float(v) for v in bound), "bounds in rad (m for "
                                "a prismatic joint)", shown=f"q{k + 1} {value:g} rad, past a "
                                "turn and the joint's limits [{:g}, {:g}] rad: degrees?".format(
                                    lower[k], upper[k]))


def candidate_poses(robot: Robot, count: int, *, sensor_m: Sequence[float] | None = None,
                    max_incline_rad: float = np.deg2rad(30.0),
                    lower: np.ndarray | None = None, upper: np.ndarray | None = None,
                    joint1_range_rad: tuple[float, float] | None = None,
                    workcell: WorkcellConstraint | None = None, seed: int = 0,
                    path: bool = False, path_steps: int = 20,
                    progress: Progress | None = None,
                    check_joint_limits: bool = True,
                    markers_m: Sequence[Sequence[float]] = (),
                    marker_normals: Sequence[Sequence[float]] | None = None,
                    min_markers: int | None = None) -> CandidatePoses:
    """``count`` random configurations inside the joint limits (narrowed by ``lower``/
    ``upper`` and ``joint1_range_rad``) whose tool z-axis points within ``max_incline_rad``
    of the sensor (default: where ``simulate`` puts it, the thesis's set-up 3.5 m in front and
    1.5 m up for the IRB 6600, else (1.25 R, 0, 0.5 R) by the robot's horizontal reach R:
    :mod:`calibkit.simulation.sensor`), that
    pass the ``workcell`` checks; with ``path`` ordered so that the line of sight (and the
    checks) also hold along the joint-space segments between consecutive poses.
    ``progress(k)``: k more poses drawn (``count``, ten times as many with ``path``), then
    k more joined into the path (``count``). A bound past a turn and the joint's limits
    (degrees given as radians) is an error unless ``check_joint_limits`` is False.
    ``markers_m``: reflectors (m, in the tip frame, as for :func:`select_poses`), each with
    its normal ``marker_normals`` (unit vectors in the tip frame; default the tool z-axis,
    their common normal): then the cone, ``workcell``'s range and beam hold per marker, for
    at least ``min_markers`` of them at once (default all), and ``inclinations_rad`` is the
    ``min_markers``-th smallest marker inclination (the worst marker's by default)."""
    robot = robot_argument(robot)
    count = integer("count", count, 1, MAX_CANDIDATES)
    location = mm_to_m(np.array(default_sensor_mm(robot))) if sensor_m is None \
        else np.array(point("sensor_m", sensor_m, unit="m, in the reference frame"))
    if sensor_m is not None:
        check_sensor_location(robot, location, "sensor_m", sensor_m)
    sensor = SensorConstraint(location, number("max_incline_rad", max_incline_rad, 0.0, np.pi,
                                               unit="rad"),
                              *marker_sight(markers_m, marker_normals, min_markers))
    n_joints = robot.chain.n_joints
    given = {"lower": None if lower is None else vector("lower", lower, n_joints),
             "upper": None if upper is None else vector("upper", upper, n_joints),
             "joint1_range_rad": None if joint1_range_rad is None else np.array(point(
                 "joint1_range_rad", joint1_range_rad, 2, unit="rad"))}
    checked = flag("check_joint_limits", check_joint_limits)
    for name, bound in given.items():
        if bound is not None and checked:
            _bound_within_limits(robot, name, bound)
    low, high = joint_bounds(robot.chain, given["lower"], given["upper"],
                             given["joint1_range_rad"])
    optional_instance("workcell", workcell, WorkcellConstraint)
    seed, path = integer("seed", seed, 0), flag("path", path)
    path_steps = integer("path_steps", path_steps, 1)
    progress_argument(progress)
    model = ParametricModel(robot.chain)
    accept = workcell_predicate(robot, workcell or WorkcellConstraint(), sensor.location_m,
                                sensor)
    oversample = 10 if path else 1
    joints = sample_candidates(model, count * oversample, sensor, low, high, seed,
                               accept=accept, progress=progress,
                               checks=(workcell or WorkcellConstraint()).checks,
                               path_length=count if path else None)
    if path:
        order = order_as_path(model, sensor, joints, path_steps, accept,
                              progress=progress, length=count)
        if len(order) < count:
            checks = "and the work-cell checks " if accept else ""
            raise NumericalError(f"only {len(order)} poses could be chained with line of sight "
                             f"{checks}(asked {count}); raise `max_incline_rad` or move the "
                             "sensor")
        joints = joints[order[:count]]
    positions, rotations = model.fk_batch(joints)
    return CandidatePoses(joints, sensor.inclinations(positions, rotations),
                          np.array(sensor.location_m, dtype=float),
                          sensor.marker_inclinations(positions, rotations))


def marker_sight(markers_m: object, marker_normals: object, min_markers: object
                 ) -> tuple[np.ndarray, np.ndarray, int | None]:
    """(markers (k, 3) in m, unit normals (k, 3), min_markers) of ``candidate_poses``: no
    markers is the tip frame's origin with the tool z-axis."""
    offsets = marker_offsets(markers_m)
    k = max(len(offsets), 1)
    markers = np.array(offsets, dtype=float).reshape(-1, 3) if offsets else np.zeros((1, 3))
    if marker_normals is None:
        normals = np.tile(TOOL_Z, (k, 1))
    else:
        given = points("marker_normals", marker_normals, unit="unit vectors, in the tip frame")
        if len(given) != len(offsets):
            raise InvalidOption("marker_normals", marker_normals, f"one normal per marker "
                                f"({len(offsets)}, `markers_m`)", shown=f"{len(given)}")
        normals = np.array(given, dtype=float).reshape(-1, 3)
        lengths = np.linalg.norm(normals, axis=1)
        if np.any(lengths < 1e-9):
            raise InvalidOption("marker_normals", marker_normals, "non-zero directions",
                                shown=f"marker {int(np.argmin(lengths)) + 1} (0, 0, 0)")
        normals = normals / lengths[:, None]
    if min_markers is not None:
        min_markers = integer("min_markers", min_markers, 1)
        if min_markers > k:
            origin = "" if offsets else ", none given: the tip frame's origin"
            raise InputError(f"`min_markers` {min_markers} is more than the {k} marker"
                             f"{'s' if k > 1 else ''} (`markers_m`{origin}); give as many "
                             "markers or require fewer")
    return markers, normals, min_markers


def select_poses(robot: Robot, joints: np.ndarray, settings: int | SelectionSettings, *,
                 kind: MeasurementKind = MeasurementKind.POSE,
                 markers_m: Sequence[Sequence[float]] = (),
                 sigma_position_m: float = DEFAULT_SIGMA_POSITION_M,
                 sigma_rotation_rad: float = DEFAULT_SIGMA_ROTATION_RAD,
                 values: np.ndarray | None = None,
                 compliance: ComplianceOptions | None = None,
                 progress: Progress | None = None,
                 check_joint_limits: bool = True) -> PoseSelection:
    """Choose ``settings.count`` (or ``settings`` poses) of the candidate configurations
    ``joints`` (n, N) for identifying ``settings.model`` from ``kind`` measurements (with
    ``markers_m``, points in the tip frame, for position data; the tip frame's origin by
    default), at the nominal model or ``values`` of the robot's chain; with ``compliance``
    the design includes the compliance columns (and the model-robust refinement).
    Candidates far outside the joint limits (degrees given as radians) are an error, as in
    a file, unless ``check_joint_limits`` is False."""
    robot = robot_argument(robot)
    joints = joints_argument(robot, joints)
    if flag("check_joint_limits", check_joint_limits):
        joints_within_limits(robot, joints)
    if not isinstance(settings, SelectionSettings):
        settings = SelectionSettings(count=settings)  # type: ignore[arg-type]  # it checks
    kind = measurement_kind(kind)
    sigma_position_m, sigma_rotation_rad = measurement_sigmas(sigma_position_m, sigma_rotation_rad)
    values = chain_values(robot, values)
    progress_argument(progress)
    if compliance is not None:
        compliance = compliance_argument(compliance)
        n = robot.chain.n_joints
        if settings.compliance != NONE and ComplianceOptions(
                settings.compliance).joint_indices(n) != compliance.joint_indices(n):
            # two sources of the joints: `compliance`'s had been taken silently (review
            # r223 api L2)
            raise InputError("`settings` and `compliance` name different compliance joints "
                             f"({settings.compliance!r} and {compliance.joints!r}): give "
                             "them once, in `compliance` (with the payload)")
    if compliance is None and settings.compliance != NONE:
        warnings.warn(CalibkitWarning(
            "the selection's compliance joints come from `settings` without `compliance`: "
            "the design weighs their deflection under the links' own weight with no payload "
            "and a floor mount; give `compliance` (ComplianceOptions with the payload and "
            "gravity at the measurements) for the design of the poses to be measured"),
            stacklevel=2)
        compliance = ComplianceOptions(settings.compliance)
    if compliance is not None and not compliance.enabled:
        compliance = None
    if compliance is not None:
        settings = replace(settings, compliance=compliance.joints)
    space, start = space_with_markers(robot, kind, markers_m, values, compliance,
                                      settings.joint_gains != NONE)
    candidates = candidate_set(joints, kind, sigma_position_m,
                               sigma_rotation_rad, space.marker_ids or (1,))
    return select_from_space(space, candidates, settings, start, progress=progress)


def space_with_markers(robot: Robot, kind: MeasurementKind,
                       markers_m: Sequence[Sequence[float]] = (),
                       values: np.ndarray | None = None,
                       compliance: ComplianceOptions | None = None,
                       joint_gains: bool = False) -> tuple[ParameterSpace, np.ndarray]:
    """The parameter space of ``kind`` data (one marker per entry of ``markers_m``, at least
    one for positions, none for poses; the compliances c1..cN when ``compliance`` is on, the
    gains gain1..gainN with ``joint_gains``) and its vector: the robot's chain at ``values``
    (nominal default), compliances and gains 0, the markers at ``markers_m`` (m, in the tip
    frame)."""
    kind, markers_m = measurement_kind(kind), marker_offsets(markers_m)
    if len(markers_m) and kind is MeasurementKind.POSE:
        raise InputError("`markers_m` go with position measurements (`kind` position)")
    marker_ids = tuple(range(1, max(len(markers_m), 1) + 1)) \
        if kind is MeasurementKind.POSITION else ()
    if compliance is not None:
        compliance.setup.refuse_measurement_frame(
            "compliance", "compliance options whose set-up has gravity",
            "candidate poses, in the robot's frame")
    gravity = None if compliance is None else gravity_model(robot, compliance)
    space = ParameterSpace.build(robot.chain, marker_ids, gravity, joint_gains=joint_gains)
    vector = space.table.nominal().copy()
    if values is not None:
        vector[: space.n_chain] = values
    if len(markers_m):
        vector[space.marker_start:] = np.ravel(np.asarray(markers_m, dtype=float))
    return space, vector


def identifiability(robot: Robot, model: str = "thesis",
                    kind: MeasurementKind = MeasurementKind.POSE,
                    markers_m: Sequence[Sequence[float]] = (), poses: int = 60,
                    seed: int = 0, compliance: ComplianceOptions | None = None,
                    identify_base: bool = False, joint_gains: str | Sequence[int] = NONE
                    ) -> tuple[ParameterSpace, Identifiability]:
    """Which parameters of ``model`` (and of ``compliance``, and the gains of the joints
    ``joint_gains``: ``"none"``, ``"all"`` or joint numbers, since 0.2.26) ``kind`` data can
    identify (thesis Table 4.1): the QR analysis of the Jacobian at ``poses`` random
    configurations (``seed``). ``identify_base``: data in a measurement frame of their own
    (no registration, base not known), whose six base parameters join the model, as
    :func:`identify` then fits them (the thesis's table assumes the robot's frame)."""
    robot = robot_argument(robot)
    model = choice(Model, "model", model).value
    kind = measurement_kind(kind)
    poses, seed = integer("poses", poses, 1), integer("seed", seed, 0)
    if compliance is not None:
        compliance = compliance_argument(compliance)
    gains = chosen_joint_indices(compliance_joints(joint_gains, "joint_gains"),
                                 robot.chain.n_joints, "joint_gains")
    space, values = space_with_markers(robot, kind, markers_m, compliance=compliance,
                                       joint_gains=bool(gains))
    joints = () if compliance is None else compliance.joint_indices(robot.chain.n_joints)
    candidates = candidate_parameters(space, model, kind,
                                      flag("identify_base", identify_base), compliance=joints,
                                      gains=gains)
    rows_per_pose = 6 if kind is MeasurementKind.POSE else 3 * max(len(space.marker_ids), 1)
    needed = -(-len(candidates) // rows_per_pose)
    if poses < needed:
        # fewer equations than candidates: the rank is the data's, not the model's
        raise InvalidOption("poses", poses, f"at least {needed} (the {model} model's "
                            f"{len(candidates)} candidates need as many equations; "
                            f"{rows_per_pose} per pose)")
    return space, structural_identifiability(space, kind, values, candidates, poses, seed)


def design_bounds(selection: PoseSelection) -> dict:
    """How close the selected set is to the best any set of as many candidates could be:
    I against its certified lower bound, O1 (log det) against its certified upper bound
    (the continuous D-optimal design with weights of at most 1, Kiefer-Wolfowitz)."""
    instance("selection", selection, PoseSelection, "a PoseSelection (from select_poses)")
    design, rows = selection.design, selection.run.rows
    i_bound = i_optimal_bound(design, len(rows))
    d_bound = d_optimal_bound(design, len(rows))
    logdet = set_logdet(design, rows)
    upper = d_bound.upper_bound_beside(logdet)
    return {
        "definition": "I = mean over the candidates of the predicted variance of every "
                      "measured component after identification, in units of its sigma^2; "
                      "no set of as many candidates has I below I_lower_bound. O1 from "
                      "log det(J^T J) (J weighted, mm/mrad); no set of as many candidates has "
                      "log det above logdet_upper_bound (the continuous D-optimal design "
                      "with weights of at most 1, Kiefer-Wolfowitz, certified by its "
                      "Frank-Wolfe gap), nor O1 above O1_upper_bound",
        "I_selected": selection.indices["I"], "I_lower_bound": i_bound.lower_bound,
        "O1_selected": d_bound.o1(logdet), "O1_upper_bound": d_bound.o1(upper),
        "O1_ratio": d_bound.o1(logdet) / d_bound.o1(upper),
        "logdet_selected": logdet, "logdet_upper_bound": upper}
