"""Rigid registration of the measurement (tracker) frame to the robot frame from reference
points (thesis Sec. 6.1.1, Table 6.2): least squares, Kabsch/Umeyama without scale."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from calibkit.arguments import described, number, optional_number, point
from calibkit.errors import CalibkitWarning, InputError, InvalidOption, shown_value
from calibkit.units import m_to_mm

# Table 6.2: nominal positions of the four reference guides on the IRB 6600 base (mm).
TABLE_6_2_GUIDES_MM = {
    "Pr1": (282.8427, 282.8427, 110.5), "Pr2": (-282.8427, 282.8427, 110.5),
    "Pr3": (-282.8427, -282.8427, 110.5), "Pr4": (282.8427, -282.8427, 110.5),
}


@dataclass(frozen=True, eq=False)
class Registration:
    """``robot_T_tracker`` maps tracker coordinates to robot coordinates (m); residuals are
    robot-frame nominal minus registered measured points (m), one per point; ``covariance``
    the frame's 6x6 covariance (m, rad; :func:`fit_covariance`), which a calibration on the
    registered data adds to its predicted standard errors."""

    robot_T_tracker: pin.SE3
    point_names: tuple[str, ...]
    residuals: np.ndarray
    # the points' smallest moment arm about an axis through their centroid (m;
    # rotation_lever_m), None where not computed
    lever_m: float | None = None
    # the frame's 6x6 covariance (SI: m, rad; :func:`fit_covariance` with the residuals'
    # noise): robot_T_tracker perturbed as exp(delta) robot_T_tracker, delta = (dt, dtheta)
    # in the robot frame; None where not known (a plain frame, an older file)
    covariance: np.ndarray | None = None
    # the instrument's point noise as stated (m, per coordinate); None: the residuals' alone
    stated_noise_m: float | None = None

    def __post_init__(self) -> None:
        if self.covariance is not None:
            object.__setattr__(self, "covariance", registration_covariance_argument(
                self.covariance, "covariance"))

    @property
    def rms_m(self) -> float:
        """RMS of the residual distances over the points (m)."""
        return float(np.sqrt(np.mean(np.sum(self.residuals ** 2, axis=1))))

    @property
    def noise_m(self) -> float:
        """The point noise the frame's uncertainty rests on (m, per coordinate): the
        residuals' (:func:`point_noise_m`), or the stated noise where it is larger (three
        or four points leave 3-6 degrees of freedom, whose estimate scatters: a reviewer's
        four guides at 0.01 mm left residuals of 0.0066 mm)."""
        noise = point_noise_m(self.residuals)
        return noise if self.stated_noise_m is None else max(noise, self.stated_noise_m)

    @property
    def rotation_std_rad(self) -> float | None:
        """The rotation's standard error about its worst axis (rad): :attr:`noise_m` over
        the points' moment arm; None without the arm."""
        return None if self.lever_m is None else _std_over_lever(self.noise_m, self.lever_m)

    def points_off_mm(self, warn_mm: float) -> list[tuple[str, float]]:
        """(name, residual length in mm) of the points whose residual is longer than
        ``warn_mm`` (mm): the ones :func:`register` warns of and a registration file lists
        in its ``warnings``."""
        lengths_mm = m_to_mm(np.linalg.norm(self.residuals, axis=1))
        return [(name, float(length)) for name, length in zip(self.point_names, lengths_mm)
                if length > warn_mm]

    @property
    def layout_warning(self) -> str | None:
        """A warning where the points' layout leaves the rotation loose: their smallest
        moment arm below MIN_LEVER_M and the rotation's standard error above
        MAX_ROTATION_STD_RAD about the worst axis; else None. (A good layout with noisy
        points is not warned of here: with the 3n - 6 degrees of freedom of a few points the
        noise estimate scatters, and a point's residual beyond --warn-mm names it.)"""
        std = self.rotation_std_rad
        if std is None or self.lever_m is None \
                or self.lever_m >= MIN_LEVER_M or std <= MAX_ROTATION_STD_RAD:
            return None
        return (f"the reference points fix the frame's rotation to "
                f"{1e3 * std:.3g} mrad only (standard error about the worst "
                f"axis, at a point noise of {m_to_mm(self.noise_m):.3g} mm): "
                f"{1e3 * std:.3g} mm at 1 m from the points. They lie "
                f"nearly on a line, or close together (a moment arm of "
                f"{m_to_mm(self.lever_m):.3g} mm); measure three or more points far apart "
                "and not on one line")


# the point noise a registration assumes at least (m): a laser tracker's, where the few
# residual degrees of freedom of three or four points happen to be small
MIN_POINT_NOISE_M = 5e-6
# a rotation looser than this (rad, one standard error) is warned of: 0.1 mm at 1 m, the
# default --warn-mm on a point
MAX_ROTATION_STD_RAD = 1e-4
# a layout whose smallest moment arm is below this (m) is a line or a cluster: at a tracker's
# 5 um it alone leaves 0.05 mrad (the Table 6.2 guides: 570 mm)
MIN_LEVER_M = 0.1


# a registration covariance may miss symmetry or positive semi-definiteness by this much (at
# the scale of its largest entry: rounding)
COVARIANCE_TOLERANCE = 1e-9


def registration_covariance_argument(value: object, option: str = "registration"
                                     ) -> np.ndarray:
    """``value`` as a registration's 6x6 covariance (m, rad: finite, symmetric, positive
    semi-definite; a read-only copy); an InvalidOption naming ``option`` otherwise."""
    try:
        given = np.asarray(value)
        matrix = np.empty(0) if np.iscomplexobj(given) else np.array(given, dtype=float)
    except (TypeError, ValueError, OverflowError):
        matrix = np.empty(0)
    valid = matrix.shape == (6, 6) and bool(np.all(np.isfinite(matrix)))
    if valid:
        unit = matrix / max(float(np.max(np.abs(matrix))), np.finfo(float).tiny)
        valid = bool(np.all(np.abs(unit - unit.T) <= COVARIANCE_TOLERANCE)
                     and np.min(np.linalg.eigvalsh((unit + unit.T) / 2))
                     >= -COVARIANCE_TOLERANCE)
    if not valid:
        raise InvalidOption(option, value, "None or a registration's 6x6 covariance (m, rad; "
                            "finite, symmetric, positive semi-definite)",
                            shown=f"an array of shape {matrix.shape}")
    matrix = matrix / 2 + matrix.T / 2
    matrix.flags.writeable = False
    return matrix


def point_noise_m(residuals: np.ndarray) -> float:
    """The points' noise (m, per coordinate) from the residuals of a fit of 6 parameters,
    at least MIN_POINT_NOISE_M."""
    redundancy = 3 * len(residuals) - 6
    estimate = float(np.sqrt(np.sum(residuals ** 2) / redundancy)) if redundancy > 0 else 0.0
    return max(estimate, MIN_POINT_NOISE_M)


def rotation_lever_m(points: np.ndarray) -> float:
    """The smallest moment arm (m) of ``points`` (n, 3) about an axis through their
    centroid: sqrt of the smallest eigenvalue of sum_i [d_i]x^T [d_i]x, d_i the points about
    their centroid (0 for points on a line)."""
    centred = points - points.mean(axis=0)
    moments = np.sum(centred ** 2) * np.eye(3) - centred.T @ centred
    return float(np.sqrt(max(float(np.linalg.eigvalsh(moments)[0]), 0.0)))


def fit_rotation_std_rad(points: np.ndarray, noise_m: float) -> float:
    """The standard error (rad) about the worst axis of a rigid fit's rotation to ``points``
    (n, 3) measured with ``noise_m`` per coordinate: noise / :func:`rotation_lever_m`, as
    :attr:`Registration.rotation_std_rad` takes it with the residuals' noise."""
    return _std_over_lever(noise_m, rotation_lever_m(points))


def fit_covariance(points: np.ndarray, noise_m: float) -> np.ndarray:
    """The 6x6 Gauss-Newton covariance (m, rad) of a rigid fit to ``points`` (n, 3, the robot
    frame's, m) measured with ``noise_m`` per coordinate: the fitted robot_T_tracker is
    exp(delta) times the true one, delta = (dt, dtheta) in the robot frame (translation
    first; a point y moves by dt + dtheta x y), and cov(delta) = noise^2 (sum_i J_i^T J_i)^-1,
    J_i = [I, -[y_i]x]. Its rotation block's largest eigenvalue is
    :func:`fit_rotation_std_rad` squared."""
    points = np.asarray(points, dtype=float)
    information = np.zeros((6, 6))
    for y in points:
        jacobian = point_jacobian(y)
        information += jacobian.T @ jacobian
    return noise_m ** 2 * np.linalg.pinv(information)


def point_jacobian(point: np.ndarray) -> np.ndarray:
    """d p / d delta (3 x 6) of a robot-frame point ``point`` under the left perturbation
    exp(delta), delta = (dt, dtheta): [I, -[p]x]."""
    return np.hstack([np.eye(3), -pin.skew(np.asarray(point, dtype=float))])


def point_variance_m2(covariance: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Per robot-frame point (rows of ``points``, m), trace(J Sigma J^T) (m^2): the mean
    squared length of its error through a registration whose 6x6 ``covariance`` is Sigma
    (:func:`fit_covariance`'s parametrisation), J = :func:`point_jacobian`."""
    points = np.atleast_2d(np.asarray(points, dtype=float))
    return np.array([float(np.trace(point_jacobian(p) @ covariance @ point_jacobian(p).T))
                     for p in points])


def _std_over_lever(noise_m: float, lever_m: float) -> float:
    return float("inf") if lever_m <= 0.0 else noise_m / lever_m


def rigid_fit(source: np.ndarray, target: np.ndarray) -> pin.SE3:
    """The rotation and translation T minimising sum |target_i - T source_i|^2 (Kabsch)."""
    source, target = np.asarray(source, float), np.asarray(target, float)
    if source.shape != target.shape or source.ndim != 2 or source.shape[1] != 3:
        raise ValueError(f"point sets should both be (n, 3), got {source.shape}, {target.shape}")
    mean_s, mean_t = source.mean(axis=0), target.mean(axis=0)
    covariance = (target - mean_t).T @ (source - mean_s)
    u, _, vt = np.linalg.svd(covariance)
    d = np.sign(np.linalg.det(u @ vt))
    rotation = u @ np.diag([1.0, 1.0, d]) @ vt
    return pin.SE3(rotation, mean_t - rotation @ mean_s)


def check_geometry(points: np.ndarray, source: str, tol_m: float = 1e-6) -> None:
    """At least three points, not all on one line."""
    if len(points) < 3:
        raise InputError(f"{len(points)} reference points; a frame needs at least 3 "
                         "non-collinear points", file=source)
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[1] < tol_m:
        raise InputError("the reference points are collinear (or coincide); a frame needs "
                         "3 non-collinear points", file=source)


# a point whose residual is longer than this (mm) is warned of (register's ``warn_mm``,
# ``calibkit register --warn-mm``) and listed in the registration file's warnings
DEFAULT_WARN_MM = 0.1


# a fit whose residuals (RMS) exceed this share of the nominal points' spread (their RMS
# distance from their centroid) pairs nothing: other units, or names that do not pair up
# (a registration leaves 0.01-1 mm on guides a metre apart)
MAX_RESIDUAL_SHARE = 0.1


# a point farther than this from its frame's origin (m) is not a reference point of a robot
# cell: the guide files' own limit (io.columns.MAX_DISTANCE_M), for the API's points too
MAX_POINT_DISTANCE_M = 1000.0


def register(measured_tracker_m: dict[str, np.ndarray], nominal_robot_m: dict[str, np.ndarray],
             source: str = "guides", nominal_source: str = "nominal", *,
             sigma_m: float | None = None, warn_mm: float = DEFAULT_WARN_MM) -> Registration:
    """Registration from points named in both sets (names must match); ``source`` and
    ``nominal_source`` name the two sets in errors. Both sets need 3 non-collinear points;
    residuals above :data:`MAX_RESIDUAL_SHARE` of the points' spread are an InputError.
    ``sigma_m``: the instrument's point noise (m, per coordinate), which the frame's
    covariance takes where the residuals' noise is smaller (None: the residuals' alone).
    A CalibkitWarning names each point whose residual is longer than ``warn_mm`` (mm; a
    blunder, or a guide off its nominal position), as ``calibkit register`` does."""
    sigma_m = optional_number("sigma_m", sigma_m, 1e-9, 1.0, low_open=False, unit="m")
    warn_mm = number("warn_mm", warn_mm, 0.0, unit="mm")
    for option, points in (("measured_tracker_m", measured_tracker_m),
                           ("nominal_robot_m", nominal_robot_m)):
        if not isinstance(points, dict):
            raise InvalidOption(option, points, "a dict of point name -> position (3 numbers, "
                                "m)", shown=described(points))
        for name, position in points.items():
            if not isinstance(name, str) or not name.strip():
                raise InvalidOption(option, points, "a dict of point name -> position with a "
                                    "name (text) for each point", shown=f"a name {name!r}")
            xyz = point(f"{option}[{name!r}]", position, unit="m")
            if not float(np.linalg.norm(xyz)) <= MAX_POINT_DISTANCE_M:
                raise InvalidOption(f"{option}[{name!r}]", position, f"a position within "
                                    f"{MAX_POINT_DISTANCE_M:g} m of the frame's origin (a "
                                    "tracker measures tens of metres; are these mm?)")
    unknown = [n for n in measured_tracker_m if n not in nominal_robot_m]
    if unknown:
        raise InputError(f"point {shown_value(unknown[0])} has no nominal position (known: "
                         f"{', '.join(shown_value(n) for n in nominal_robot_m)})", file=source)
    names = tuple(measured_tracker_m)
    measured = np.array([measured_tracker_m[n] for n in names])
    nominal = np.array([nominal_robot_m[n] for n in names])
    check_geometry(measured, source)
    check_geometry(nominal, nominal_source)
    robot_T_tracker = rigid_fit(measured, nominal)
    residuals = nominal - (measured @ robot_T_tracker.rotation.T + robot_T_tracker.translation)
    registration = Registration(robot_T_tracker, names, residuals, rotation_lever_m(nominal),
                                stated_noise_m=sigma_m)
    registration = replace(registration, covariance=fit_covariance(nominal,
                                                                   registration.noise_m))
    spread = float(np.sqrt(np.mean(np.sum((nominal - nominal.mean(axis=0)) ** 2, axis=1))))
    if registration.rms_m > MAX_RESIDUAL_SHARE * spread:
        raise InputError(
            f"the best frame leaves the points {m_to_mm(registration.rms_m):.4g} mm (RMS) from "
            f"their nominal positions, {registration.rms_m / spread:.0%} of their spread "
            f"({m_to_mm(spread):.4g} mm): are both sets in mm, and do the point names pair up?",
            file=source)
    if registration.layout_warning is not None:
        warnings.warn(registration.layout_warning, CalibkitWarning, stacklevel=2)
    for name, length_mm in registration.points_off_mm(warn_mm):
        warnings.warn(f"point {name} misses its nominal position by {length_mm:.3f} mm "
                      f"(> {warn_mm:g} mm, `warn_mm`): check its measurement and its nominal "
                      "position, or leave it out", CalibkitWarning, stacklevel=2)
    return registration
