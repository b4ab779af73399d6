"""Modified Denavit-Hartenberg (Khalil-Dombre) description of a serial arm, with the Hayati
beta on links whose axis is parallel to the previous one, and its parametric chain.

Link i (Eq. 3.9/3.10): ``i-1_T_i = [Rot(y, beta_i)] Rot(x, alpha_i) Trans(x, a_i)
[Trans(y, b_i)] Rot(z, theta_i) Trans(z, d_i)``; a revolute joint adds q_i to theta_i, a
prismatic one to d_i. ``b_i`` (nominally 0) is there only on a revolute link whose joint
axis is parallel to the one before it and within 20 mm of its line (coaxial, a_i = 0, or
nearly: ``adapter.COAXIAL_TOL_M``): there theta_(i-1) cannot shift axis i sideways, or only
over that short a lever, so a shift along y_(i-1) needs its own parameter (as in
Hayati-Mirmirani's and the S-model's four parameters of a line: alpha, beta, a, b).
Base (Eq. 3.14): ``R_T_0 = Rot(z, theta0) Trans(z, d0)``; tool (Eq. 3.17): ``N_T_L =
Rot(x, alphaL) Trans(x, aL) Rot(z, thetaL) Trans(z, dL)``. The chain also carries six
base perturbations ``base_x..base_rz`` (in front of link 0) and six tool perturbations
``tool_x..tool_rz`` (after L), nominally zero, for the complete model.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pinocchio as pin

from calibkit.model.chain import Element, KinematicChain
from calibkit.model.joints import Joints
from calibkit.model.parameters import MotionKind, Parameter, ParameterTable

ROT, TRANS = MotionKind.ROTATION, MotionKind.TRANSLATION
X, Y, Z = 0, 1, 2
BASE_PERTURBATION = (("x", TRANS, X), ("y", TRANS, Y), ("z", TRANS, Z),
                     ("rx", ROT, X), ("ry", ROT, Y), ("rz", ROT, Z))


@dataclass(frozen=True)
class MdhLink:
    """One link's modified-DH parameters (m, rad); ``beta`` is None unless Hayati, ``b`` None
    unless the link's axis is (nearly) coaxial with the previous one."""

    alpha: float
    a: float
    theta: float
    d: float
    beta: float | None = None
    b: float | None = None  # the shift along y_(i-1); None unless (nearly) coaxial with i-1


@dataclass(frozen=True, eq=False)
class MdhRobot:
    """A serial arm in modified DH / Hayati form, from reference frame R to tip frame L.

    ``base_fixed`` and ``tool_fixed`` are constant transforms before link 0 and after L; they
    stay the identity unless a URDF's base or tip cannot be put in MDH form exactly.
    """

    name: str
    joints: Joints
    theta0: float
    d0: float
    links: tuple[MdhLink, ...]
    tool: MdhLink
    base_name: str = "base"
    tip_name: str = "L"
    base_fixed: pin.SE3 = field(default_factory=pin.SE3.Identity)
    tool_fixed: pin.SE3 = field(default_factory=pin.SE3.Identity)
    other_joint_names: tuple[str, ...] = ()
    side_joint_names: tuple[str, ...] = ()
    past_tip_joint_names: tuple[str, ...] = ()

    def to_chain(self) -> KinematicChain:
        """The parametric chain with thesis parameter names (alpha1, a1, ..., beta3, thetaL)."""
        parameters: list[Parameter] = []

        def add(name: str, kind: MotionKind, axis: int, nominal: float, link: str) -> int:
            parameters.append(Parameter(name, kind, axis, float(nominal), link))
            return len(parameters) - 1

        segment: list[Element] = [self.base_fixed]
        for suffix, kind, axis in BASE_PERTURBATION:
            segment.append(add(f"base_{suffix}", kind, axis, 0.0, "base"))
        segment.append(add("theta0", ROT, Z, self.theta0, "0"))
        segment.append(add("d0", TRANS, Z, self.d0, "0"))
        segments: list[tuple[Element, ...]] = []
        for i, link in enumerate(self.links, start=1):
            segment.extend(_link_elements(add, str(i), link))
            segments.append(tuple(segment))
            segment = []
        segment.extend(_link_elements(add, "L", self.tool))
        for suffix, kind, axis in BASE_PERTURBATION:
            segment.append(add(f"tool_{suffix}", kind, axis, 0.0, "tool"))
        segment.append(self.tool_fixed)
        segments.append(tuple(segment))
        return KinematicChain(
            name=self.name, joints=self.joints, table=ParameterTable(tuple(parameters)),
            segments=tuple(segments),
            base_name=self.base_name, tip_name=self.tip_name,
            other_joint_names=self.other_joint_names,
            side_joint_names=self.side_joint_names,
            past_tip_joint_names=self.past_tip_joint_names,
        )


def _link_elements(add, label: str, link: MdhLink) -> list[Element]:
    elements: list[Element] = []
    if link.beta is not None:
        elements.append(add(f"beta{label}", ROT, Y, link.beta, label))
    elements.append(add(f"alpha{label}", ROT, X, link.alpha, label))
    elements.append(add(f"a{label}", TRANS, X, link.a, label))
    if link.b is not None:
        elements.append(add(f"b{label}", TRANS, Y, link.b, label))
    elements.append(add(f"theta{label}", ROT, Z, link.theta, label))
    elements.append(add(f"d{label}", TRANS, Z, link.d, label))
    return elements
