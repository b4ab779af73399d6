"""The set-up of the gravity-compliance model (calibkit.dynamics.setup) and the compliance
parameters' names and units (calibkit.dynamics.compliance_parameters, calibkit.units)."""

from __future__ import annotations

import numpy as np
import pytest

from calibkit.dynamics.compliance_parameters import (
    compliance_parameters,
    compliances_from_file_units,
    compliances_to_file_units,
)
from calibkit.dynamics.setup import ComplianceSetup, DeflectionForm, gravity_direction
from calibkit.errors import InvalidOption
from calibkit.units import compliance_from_file_unit, compliance_to_file_unit
from tests.gravity_robots import tiago


def test_defaults_are_a_floor_mount_without_payload():
    setup = ComplianceSetup()
    assert setup.gravity_direction_base == (0.0, 0.0, -1.0)
    assert setup.payload_mass_kg == 0.0 and not setup.has_payload
    assert setup.form is DeflectionForm.CONSISTENT
    np.testing.assert_allclose(setup.gravity_base_m_s2, [0, 0, -9.80665], rtol=0, atol=0)


def test_direction_is_normalised_and_mounts_have_names():
    setup = ComplianceSetup(gravity_direction_base=(0.0, 3.0, -4.0))
    assert setup.gravity_direction_base == pytest.approx((0.0, 0.6, -0.8), abs=1e-15)
    assert gravity_direction("ceiling") == (0.0, 0.0, 1.0)
    assert gravity_direction("floor") == (0.0, 0.0, -1.0)
    assert gravity_direction([1, 0, 0]) == (1.0, 0.0, 0.0)


def test_from_mm_converts_the_centre_of_mass():
    setup = ComplianceSetup.from_mm(175, (10.0, -20.0, 300.0), "ceiling", "one-step",
                                    max_iterations=5)
    assert setup.payload_com_tip_m == pytest.approx((0.01, -0.02, 0.3), abs=1e-15)
    assert setup.gravity_direction_base == (0.0, 0.0, 1.0)
    assert setup.form is DeflectionForm.ONE_STEP and setup.max_iterations == 5
    # the constructor's name of the gravity is not from_mm's (a raw TypeError before, r219b)
    with pytest.raises(InvalidOption, match="`gravity_direction_base` must be left out: "
                                            "from_mm takes"):
        ComplianceSetup.from_mm(175, (0.0, 0.0, 0.0), gravity_direction_base=(0, 0, 1))


@pytest.mark.parametrize("options, option", [
    ({"payload_mass_kg": -1.0}, "payload_mass_kg"),
    ({"payload_mass_kg": float("nan")}, "payload_mass_kg"),
    ({"payload_mass_kg": float("inf")}, "payload_mass_kg"),
    ({"payload_com_tip_m": (0.0, 0.0)}, "payload_com_tip_m"),
    ({"payload_com_tip_m": (0.0, float("nan"), 0.0)}, "payload_com_tip_m"),
    ({"gravity_direction_base": (0.0, 0.0, 0.0)}, "gravity_direction_base"),
    ({"gravity_direction_base": (0.0, float("inf"), 1.0)}, "gravity_direction_base"),
    ({"gravity_direction_base": (1.0, 0.0)}, "gravity_direction_base"),
    ({"form": "two-step"}, "form"),
    ({"max_iterations": 0}, "max_iterations"),
    ({"max_iterations": 2.5}, "max_iterations"),
    ({"tolerance": 0.0}, "tolerance"),
])
def test_invalid_options_name_the_api_option(options, option):
    with pytest.raises(InvalidOption, match=f"`{option}` must be") as error:
        ComplianceSetup(**options)
    assert error.value.option == option


def test_invalid_mount_name():
    with pytest.raises(InvalidOption, match="`gravity_direction` must be one of floor, "
                                            "ceiling, a vector x,y,z, got 'wall'"):
        gravity_direction("wall")


def test_parameter_names_and_units(irb6600):
    parameters = compliance_parameters(irb6600.chain)
    assert [p.name for p in parameters] == [f"c{k}" for k in range(1, 7)]
    assert [p.joint_name for p in parameters] == list(irb6600.chain.joint_names)
    assert {p.unit for p in parameters} == {"rad/Nm"}
    assert {p.file_unit for p in parameters} == {"urad/Nm"}


def test_prismatic_joint_has_a_linear_compliance():
    parameters = compliance_parameters(tiago().chain)
    assert parameters[0].joint_name == "torso_lift_joint"
    assert (parameters[0].unit, parameters[0].file_unit) == ("m/N", "um/N")
    assert (parameters[1].unit, parameters[1].file_unit) == ("rad/Nm", "urad/Nm")


def test_file_units_are_micro():
    # 22 kNm/rad (an IRB 120 joint 2) is 45.45 urad/Nm; 2 um/N is 2e-6 m/N
    assert compliance_to_file_unit(1 / 22e3, revolute=True) == pytest.approx(45.4545454545)
    assert compliance_from_file_unit(2.0, revolute=False) == pytest.approx(2e-6, rel=1e-15)
    parameters = compliance_parameters(tiago().chain)
    values = np.array([2e-6, *np.linspace(1e-7, 1e-4, 7)])
    in_file = compliances_to_file_units(parameters, values)
    np.testing.assert_allclose(in_file, values * 1e6, rtol=1e-15)
    np.testing.assert_allclose(compliances_from_file_units(parameters, in_file), values,
                               rtol=1e-15)


def test_a_gravity_in_the_measurement_frame():
    """``level`` is gravity along the measurement frame's -z; a vector there is normalised;
    until a calibration turns it into the base frame (resolved, by the rotation of the
    measurement frame in the base frame) the base frame's is the same; stated() undoes
    resolved(). A mount name names the base frame's gravity, not the measurement frame's."""
    level = ComplianceSetup.from_mm(100.0, gravity="level")
    assert level.gravity_direction_measurement == (0.0, 0.0, -1.0)
    assert level.gravity_direction_base == (0.0, 0.0, -1.0)
    tilted = ComplianceSetup.from_mm(100.0, gravity=(0.0, -3.0, 4.0),
                                     gravity_frame="measurement")
    assert tilted.gravity_direction_measurement == pytest.approx((0.0, -0.6, 0.8), abs=1e-15)
    angle = 0.3
    base_R_measurement = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(angle), -np.sin(angle)],
                                   [0.0, np.sin(angle), np.cos(angle)]])
    resolved = tilted.resolved(base_R_measurement, "registration")
    np.testing.assert_allclose(resolved.gravity_direction_base,
                               base_R_measurement @ [0.0, -0.6, 0.8], rtol=0, atol=1e-15)
    assert resolved.gravity_direction_measurement == tilted.gravity_direction_measurement
    assert resolved != tilted and resolved.stated() == tilted
    base = ComplianceSetup.from_mm(100.0, gravity="ceiling")
    assert base.gravity_direction_measurement is None
    assert resolved.gravity_placed_by == "registration" and tilted.gravity_placed_by is None
    assert resolved.at_use().gravity_placed_by is None
    assert base.resolved(base_R_measurement, "registration") == base and base.stated() == base
    with pytest.raises(InvalidOption, match="`gravity` must be level or a vector"):
        ComplianceSetup.from_mm(100.0, gravity="floor", gravity_frame="measurement")
    with pytest.raises(InvalidOption, match="`gravity_frame` must be one of base, measurement"):
        ComplianceSetup.from_mm(100.0, gravity=(0, 0, -1), gravity_frame="tracker")
    with pytest.raises(InvalidOption, match="`gravity_direction_measurement` must be"):
        ComplianceSetup(gravity_direction_measurement=(0.0, 0.0, 0.0))
    with pytest.raises(InvalidOption, match="`gravity_placed_by` must be None, or one of "
                                            "registration, identified base"):
        ComplianceSetup(gravity_placed_by="registration")  # nothing stated to place
