"""Compliances used at another payload than the one they were identified with (review r224
M1; since 0.2.24).

A calibration at one payload fits each compliance c to the deflection c tau its torques
show; the torques of the links come from the URDF's masses, whose relative error e the
compliances absorb at that payload (c is fitted (1 + e) times too large where the links'
weight is the whole torque). At another payload the deflection's change, D = the tip's
displacement between the deflection under the payload at use and under the calibration's,
both with the calibrated compliances, is then off by about e D / (1 + e): the error of the
URDF's link masses carried into the payload's deflection, which no standard error of a
one-payload fit contains (it cannot separate the compliances from the link masses).

:func:`payload_transfer` computes D over the configurations at use;
:func:`warn_of_payload_transfer` warns where a 10 % mass error (MASS_ERROR_SHOWN, common for
vendor and CAD URDFs) would err them beyond the predicted standard error: 0.1 D (RMS) above
the predicted standard error's RMS, or above NO_COVARIANCE_STD_M where no covariance is
recorded. The check is a session measured at that payload, validated under it (identify
--validate ... --validate-payload).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from calibkit.dynamics.joint_compliance import JointCompliance
from calibkit.errors import CalibkitWarning
from calibkit.kinematics.compliant import CompliantModel
from calibkit.model.chain import KinematicChain

# the relative error of a URDF's link masses the warning quotes (a vendor's or CAD model's)
MASS_ERROR_SHOWN = 0.1
# the predicted standard error (m) compared with where no covariance is recorded
NO_COVARIANCE_STD_M = 2e-5


@dataclass(frozen=True)
class PayloadTransfer:
    """The payloads (kg; centre of mass m in the tip frame) at use and at calibration, and
    per configuration the tip's displacement (m) between the deflections under them."""

    at_use_kg: float
    at_use_com_m: tuple[float, float, float]
    calibration_kg: float
    calibration_com_m: tuple[float, float, float]
    displacement_m: np.ndarray

    @property
    def rms_m(self) -> float:
        """D's RMS over the configurations (m)."""
        return float(np.sqrt(np.mean(self.displacement_m ** 2)))

    @property
    def max_m(self) -> float:
        """D's largest (m)."""
        return float(np.max(self.displacement_m))


def payload_transfer(chain: KinematicChain, values: np.ndarray | None,
                     compliance: JointCompliance | None, q: np.ndarray
                     ) -> PayloadTransfer | None:
    """D at the commanded joints ``q`` (n, N) of ``chain`` at ``values`` (m, rad; None:
    nominal) with ``compliance``; None without compliances, without a known calibration
    payload, at the calibration's own payload, or for no configurations."""
    if compliance is None:
        return None
    identified = compliance.under_calibration_payload()
    q = np.asarray(q, dtype=float).reshape(-1, chain.n_joints)
    if identified is None or not len(q):
        return None
    at_use = CompliantModel(chain, values, compliance).fk_batch(q)[0]
    at_calibration = CompliantModel(chain, values, identified).fk_batch(q)[0]
    setup, other = compliance.setup, identified.setup
    return PayloadTransfer(setup.payload_mass_kg, setup.payload_com_tip_m,
                           other.payload_mass_kg, other.payload_com_tip_m,
                           np.linalg.norm(at_use - at_calibration, axis=1))


def _payload_text(mass_kg: float, com_m: tuple[float, float, float]) -> str:
    return f"{mass_kg:g} kg at ({', '.join(f'{v * 1e3:g}' for v in com_m)}) mm"


def payload_transfer_warning(transfer: PayloadTransfer | None,
                             predicted_std_m: np.ndarray | None, what: str) -> str | None:
    """The warning of :func:`warn_of_payload_transfer` (``what``: the rows, "targets"),
    None where MASS_ERROR_SHOWN D does not exceed the predicted standard error."""
    if transfer is None:
        return None
    std = NO_COVARIANCE_STD_M if predicted_std_m is None or not len(predicted_std_m) else \
        float(np.sqrt(np.mean(np.asarray(predicted_std_m, dtype=float) ** 2)))
    error = MASS_ERROR_SHOWN * transfer.rms_m
    if not error > std:
        return None
    compared = f"predicted_std_mm ({std * 1e3:.3g} mm RMS)" if predicted_std_m is not None \
        else f"{NO_COVARIANCE_STD_M * 1e3:g} mm (no covariance recorded)"
    return (f"the payload at use, {_payload_text(transfer.at_use_kg, transfer.at_use_com_m)}, "
            f"is not the one the compliances were identified with, "
            f"{_payload_text(transfer.calibration_kg, transfer.calibration_com_m)}: the "
            f"deflection's change between them, D = {transfer.rms_m * 1e3:.3g} mm RMS "
            f"({transfer.max_m * 1e3:.3g} max) over the {what}, rests on the URDF's link "
            f"masses, which a calibration at one payload cannot check; a "
            f"{MASS_ERROR_SHOWN * 100:g} % error of them (common for vendor and CAD URDFs) "
            f"would err the {what} by about {error * 1e3:.3g} mm beyond {compared}; check on "
            "a session measured at that payload: identify --validate FILE --validate-payload "
            "KG,X,Y,Z (API: validation_payload_mass_kg), or calibrate from poses of two or "
            "more payloads (a payload_kg column: the links' masses are then fitted)")


def warn_of_payload_transfer(chain: KinematicChain, values: np.ndarray | None,
                             compliance: JointCompliance | None, q: np.ndarray,
                             predicted_std_m: np.ndarray | None, what: str) -> None:
    """A CalibkitWarning (:func:`payload_transfer_warning`) for the commanded joints ``q``
    of a kinematics or correction call with ``compliance`` at a payload other than the
    calibration's."""
    note = payload_transfer_warning(payload_transfer(chain, values, compliance, q),
                                    predicted_std_m, what)
    if note is not None:
        warnings.warn(note, CalibkitWarning, stacklevel=3)
