"""The joint-compliance parameters c1..cN of a chain: names, joints, units (rad/Nm or m/N
inside, urad/Nm or um/N in files)."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

from calibkit.model.chain import JointType, KinematicChain
from calibkit.units import compliance_file_unit, compliance_from_file_unit, compliance_to_file_unit


@dataclass(frozen=True)
class ComplianceParameter:
    """Compliance ``name`` (c1, c2, ...) of chain joint ``joint_name``."""

    name: str
    joint_name: str
    joint_type: JointType

    @property
    def revolute(self) -> bool:
        """Whether the joint rotates (compliance in rad/Nm), else slides (m/N)."""
        return self.joint_type is JointType.REVOLUTE

    @property
    def unit(self) -> str:
        """The SI unit used inside: rad/Nm or m/N."""
        return "rad/Nm" if self.revolute else "m/N"

    @property
    def file_unit(self) -> str:
        """The unit in files and reports: urad/Nm or um/N."""
        return compliance_file_unit(self.revolute)


_COMPLIANCE_NAME = re.compile(r"c\d+")


def is_compliance_name(name: str) -> bool:
    """Whether ``name`` is a compliance's, as :func:`compliance_parameters` names them."""
    return _COMPLIANCE_NAME.fullmatch(name) is not None


def compliance_parameters(chain: KinematicChain) -> tuple[ComplianceParameter, ...]:
    """One compliance per chain joint, in chain order, named c1..cN."""
    return tuple(ComplianceParameter(f"c{k + 1}", name, kind) for k, (name, kind)
                 in enumerate(zip(chain.joint_names, chain.joint_types)))


def compliances_to_file_units(parameters: tuple[ComplianceParameter, ...],
                              values: np.ndarray) -> np.ndarray:
    """Compliances (rad/Nm, m/N) in the file units (urad/Nm, um/N), one per parameter."""
    return np.array([compliance_to_file_unit(float(v), p.revolute)
                     for p, v in zip(parameters, values, strict=True)])


def compliances_from_file_units(parameters: tuple[ComplianceParameter, ...],
                                values: np.ndarray) -> np.ndarray:
    """Compliances in the file units (urad/Nm, um/N) back to rad/Nm, m/N."""
    return np.array([compliance_from_file_unit(float(v), p.revolute)
                     for p, v in zip(parameters, values, strict=True)])
