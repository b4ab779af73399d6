"""URDF -> modified DH / Hayati: Khalil frames from the joint axis lines of any serial chain.

Frame k has z along joint k's axis (so the MDH joint variable equals the URDF's, sign +1, and
the URDF's zero becomes the constant theta/d offset) and x along the common normal to the
next axis. Where the convention leaves a choice (intersecting axes: the sign of x; parallel
axes: the height of the normal), the URDF joint frame decides, so a URDF already in MDH form
gives back its own table. Consecutive axes closer than ``parallel_tol_rad`` to parallel get a
Hayati beta instead of a far-away common normal; parallel axes that are nearly one line
(within ``COAXIAL_TOL_M``) also get the shift ``b`` along y (0 here) where the second joint
is revolute, without which the model could move its axis sideways only by turning the joint
before through a lever of less than that. The
base (link 0) and the tip (link L) follow Eq. 3.14 and 3.17; a residual that these cannot
carry goes into the chain's constant ``base_fixed`` / ``tool_fixed`` transforms, so the MDH
forward kinematics equals the URDF's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from calibkit.errors import NumericalError
from calibkit.geometry import rotation_between
from calibkit.model.joints import JointType
from calibkit.model.mdh import MdhLink, MdhRobot
from calibkit.model.urdf_chain import UrdfChain

DEFAULT_PARALLEL_TOL_RAD = 1e-2
# Parallel consecutive axes (within parallel_tol_rad) closer than this to one line get a
# y-shift b: the model's other way to move the second axis sideways, theta of the joint
# before, has the lever a between them, and a 1 mm shift over a lever of 1 mm takes a turn
# of 0.8 rad, which the fit took for data of another robot (a CAD URDF's axes 10 um apart
# did the same at 1.57 rad); from 20 mm a millimetre is 0.05 rad. b and theta of the joint
# itself then move the tool alike to first order (theta becomes N), as they do for one line.
COAXIAL_TOL_M = 0.02
_EPS_M = 1e-12


@dataclass(frozen=True)
class _Line:
    point: np.ndarray
    direction: np.ndarray
    reference_x: np.ndarray  # preferred x direction where the convention is free


def mdh_from_urdf(chain: UrdfChain, name: str | None = None,
                  parallel_tol_rad: float = DEFAULT_PARALLEL_TOL_RAD) -> MdhRobot:
    """Modified-DH/Hayati description of ``chain`` whose FK equals the URDF's."""
    axis_lines, tip = chain.axis_lines()
    n = chain.n_joints
    lines = [_Line(a.point, a.direction, a.urdf_frame.rotation[:, 0]) for a in axis_lines]

    # Base: z0 must be parallel to z1 (Eq. 3.14 has alpha0 = a0 = 0) or meet it normally.
    base_fixed = pin.SE3.Identity()
    z_base = np.array([0.0, 0.0, 1.0])
    z1 = _same_sense(lines[0].direction, z_base)
    if _angle(z_base, z1) < parallel_tol_rad:
        base_fixed = pin.SE3(rotation_between(z_base, z1), np.zeros(3))
    line0 = _Line(np.zeros(3), base_fixed.rotation[:, 2], base_fixed.rotation[:, 0])

    # Tip: make z_L exactly parallel to z_N when it is nearly so.
    tool_fixed = pin.SE3.Identity()
    zn = _same_sense(lines[-1].direction, tip.rotation[:, 2])
    if _angle(tip.rotation[:, 2], zn) < parallel_tol_rad:
        tip_mdh = pin.SE3(rotation_between(tip.rotation[:, 2], zn) @ tip.rotation,
                          tip.translation)
        tool_fixed = tip_mdh.actInv(tip)
    else:
        tip_mdh = tip
    line_tip = _Line(tip_mdh.translation, tip_mdh.rotation[:, 2], tip_mdh.rotation[:, 0])

    all_lines = [line0, *lines, line_tip]
    preferred = [np.zeros(3), *[a.point for a in axis_lines]]
    frames: list[pin.SE3] = []
    hayati = [False] * (n + 1)  # hayati[k]: link k (1..N) carries a beta
    coaxial = [False] * (n + 1)  # coaxial[k]: link k (1..N) also carries a b
    for k in range(n + 1):
        current, following = all_lines[k], all_lines[k + 1]
        interior = 1 <= k <= n - 1
        if _angle(current.direction, _same_sense(following.direction, current.direction)) \
                >= parallel_tol_rad:
            frames.append(_normal_frame(current, following))
        elif interior:
            frames.append(_hayati_frame(current, following, preferred[k]))
            hayati[k + 1] = True
            # a prismatic joint's line has no place, only a direction: no b to give it
            revolute = chain.joints.types[k] is JointType.REVOLUTE
            coaxial[k + 1] = revolute and _coaxial(current, following, preferred[k],
                                                   parallel_tol_rad)
        else:
            frames.append(_parallel_frame(current, following, preferred[k]))

    theta0, d0 = _rz_tz(base_fixed.actInv(frames[0]))
    links = tuple(_decompose(frames[k].actInv(frames[k + 1]), hayati[k + 1], coaxial[k + 1])
                  for k in range(n))
    tool = _decompose(frames[n].actInv(tip_mdh), beta=False)
    robot = MdhRobot(
        name=name or chain.path.stem, joints=chain.joints,
        theta0=theta0, d0=d0, links=links, tool=tool, base_name=chain.base_name,
        tip_name=chain.tip_name, base_fixed=base_fixed, tool_fixed=tool_fixed,
        other_joint_names=chain.other_joint_names,
        side_joint_names=chain.side_joint_names,
        past_tip_joint_names=chain.past_tip_joint_names,
    )
    _check_equivalent(robot, chain)
    return robot


def _angle(u: np.ndarray, v: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(u, v)), np.dot(u, v)))


def _coaxial(current: _Line, following: _Line, preferred: np.ndarray,
             parallel_tol_rad: float) -> bool:
    """Whether two axis lines are parallel (to ``parallel_tol_rad``) and nearly one line
    (COAXIAL_TOL_M apart at the preferred point)."""
    direction = _same_sense(following.direction, current.direction)
    origin = _project(preferred, current)
    return _angle(current.direction, direction) < parallel_tol_rad and \
        float(np.linalg.norm(_project(origin, following) - origin)) < COAXIAL_TOL_M


def _same_sense(v: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``v`` or ``-v``, whichever points with ``reference`` (for the parallel test)."""
    return v if np.dot(v, reference) >= 0 else -v


def _perpendicular(vector: np.ndarray, z: np.ndarray, fallback: np.ndarray) -> np.ndarray:
    """Unit vector of ``vector`` without its z component, else of ``fallback``."""
    for candidate in (vector, fallback, np.array([1.0, 0, 0]), np.array([0, 1.0, 0])):
        p = candidate - np.dot(candidate, z) * z
        norm = np.linalg.norm(p)
        if norm > 1e-9 * max(1.0, float(np.linalg.norm(candidate))):
            return p / norm
    raise ValueError(f"no direction perpendicular to {z}: not a unit vector")


def _frame(origin: np.ndarray, x: np.ndarray, z: np.ndarray) -> pin.SE3:
    x = x - np.dot(x, z) * z
    x /= np.linalg.norm(x)
    return pin.SE3(np.column_stack([x, np.cross(z, x), z]), origin)


def _project(point: np.ndarray, line: _Line) -> np.ndarray:
    return line.point + np.dot(point - line.point, line.direction) * line.direction


def _normal_frame(current: _Line, following: _Line) -> pin.SE3:
    """Frame on ``current`` with x along the common normal to a non-parallel ``following``."""
    z, w = current.direction, following.direction
    cross = np.cross(z, w)
    offset = following.point - current.point
    # closest points: current.point + s z, following.point + t w
    b = np.dot(z, w)
    denominator = 1.0 - b * b
    s = (np.dot(offset, z) - b * np.dot(offset, w)) / denominator
    t = (b * np.dot(offset, z) - np.dot(offset, w)) / denominator
    origin = current.point + s * z
    foot = following.point + t * w
    normal = foot - origin
    # x is along z x w (the common normal's direction, exact to round-off for any pair that
    # is not parallel), toward the next axis; the difference of the closest points alone
    # gave it to 1e-8 rad when they are nanometres apart (axes that nearly meet, as a
    # URDF's rpy 1.5707963 makes), and the model missed the URDF by 2e-8
    if np.linalg.norm(normal) > 1e-9:
        x = cross if np.dot(cross, normal) >= 0 else -cross
    else:  # intersecting axes: x = +-(z x w), the sign that agrees with the URDF frame
        x = cross if np.dot(cross, current.reference_x) >= 0 else -cross
    return _frame(origin, x, z)


def _parallel_frame(current: _Line, following: _Line, preferred: np.ndarray) -> pin.SE3:
    """Frame on ``current`` at the height of ``preferred``, x towards the parallel line."""
    z = current.direction
    origin = _project(preferred, current)
    x = _perpendicular(_project(origin, following) - origin, z, current.reference_x)
    return _frame(origin, x, z)


def _hayati_frame(current: _Line, following: _Line, preferred: np.ndarray) -> pin.SE3:
    """Frame for a (nearly) parallel pair: origin at the height of ``preferred``, x turned
    about z until Ry(beta) x meets the next axis (Eq. 3.10)."""
    z = current.direction
    origin = _project(preferred, current)
    x0 = _perpendicular(_project(origin, following) - origin, z, current.reference_x)
    y0 = np.cross(z, x0)

    def miss(phi: float) -> float:
        frame = _frame(origin, np.cos(phi) * x0 + np.sin(phi) * y0, z)
        beta, _ = _beta_alpha(frame.rotation.T @ following.direction)
        x_tilted = frame.rotation @ np.array([np.cos(beta), 0.0, -np.sin(beta)])
        return float(np.dot(following.point - origin, np.cross(x_tilted, following.direction)))

    phi = 0.0
    for _ in range(50):
        value = miss(phi)
        if abs(value) < 1e-15:
            break
        slope = (miss(phi + 1e-7) - miss(phi - 1e-7)) / 2e-7
        if abs(slope) < 1e-300:
            break
        phi -= value / slope
    return _frame(origin, np.cos(phi) * x0 + np.sin(phi) * y0, z)


def _beta_alpha(w: np.ndarray) -> tuple[float, float]:
    """beta, alpha with Ry(beta) Rx(alpha) e_z = w, beta small for (anti)parallel axes."""
    sense = 1.0 if w[2] >= 0 else -1.0
    beta = float(np.arctan2(sense * w[0], sense * w[2]))
    alpha = float(np.arctan2(-w[1], sense * np.hypot(w[0], w[2])))
    return beta, alpha


def _rz_tz(transform: pin.SE3) -> tuple[float, float]:
    r = transform.rotation
    return float(np.arctan2(r[1, 0], r[0, 0])), float(transform.translation[2])


def _decompose(transform: pin.SE3, beta: bool, shift: bool = False) -> MdhLink:
    """[Ry(beta)] Rx(alpha) Tx(a) [Ty(b)] Rz(theta) Tz(d) of a transform built to have that
    form (``shift``: with b, the translation's part along Rx(alpha) y)."""
    beta_value = None
    if beta:
        beta_value, _ = _beta_alpha(transform.rotation[:, 2])
        transform = pin.SE3(pin.exp3(np.array([0.0, -beta_value, 0.0])), np.zeros(3)) * transform
    r, p = transform.rotation, transform.translation
    alpha = float(np.arctan2(-r[1, 2], r[2, 2]))
    theta = float(np.arctan2(-r[0, 1], r[0, 0]))
    d = float(np.dot(p, r[:, 2]))
    b = float(np.dot(p, np.cross(r[:, 2], np.array([1.0, 0.0, 0.0])))) if shift else None
    return MdhLink(alpha=alpha, a=float(p[0]), theta=theta, d=d, beta=beta_value, b=b)


def _check_equivalent(robot: MdhRobot, chain: UrdfChain, tol_m: float = 1e-9) -> None:
    """The MDH model must reproduce the URDF at a few configurations."""
    from calibkit.model.parametric import ParametricModel

    mdh = ParametricModel(robot.to_chain())
    rng = np.random.default_rng(0)
    lower, upper = chain.joints.sampling_bounds()
    for q in [np.zeros(chain.n_joints), *rng.uniform(lower, upper, (5, chain.n_joints))]:
        error = pin.log6(mdh.fk(q).actInv(chain.fk(q))).vector
        if np.max(np.abs(error)) > tol_m:
            raise NumericalError(
                f"the MDH model of '{chain.path}' misses the URDF by {np.abs(error).max():.3g} "
                "(m/rad): nearly parallel axes beyond what a Hayati beta resolves (mdh_from_urdf's "
                "parallel_tol_rad decides which pairs get one)")
