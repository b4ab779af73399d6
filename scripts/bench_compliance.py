"""Numbers of docs/compliance.md and timings of the gravity-compliance model.

Torques at a typical pose (IRB 6600 + 175 kg, IRB 120 + 0.5 kg), the deflections the
stiffnesses of calibkit/robots/irb6600.py and irb120.py give, consistent against one-step
form, and the time for 1,000 poses (target: a few ms for the torques).
Usage: python scripts/bench_compliance.py
"""

from __future__ import annotations

import numpy as np
from benchmark_timing import best_of

from calibkit.dynamics.deflection import deflect, deflection_jacobians
from calibkit.dynamics.gravity import GravityTorques
from calibkit.dynamics.setup import ComplianceSetup, DeflectionForm
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb120, irb6600
from calibkit.robots.registry import load_robot

HOME = np.zeros(6)
TYPICAL = np.deg2rad([0.0, 20.0, 10.0, 0.0, 30.0, 0.0])


def describe(title: str, robot, setup: ComplianceSetup, stiffness) -> None:
    gravity = GravityTorques(robot, setup)
    compliance = 1.0 / np.asarray(stiffness)
    fk = ParametricModel(robot.chain)
    print(f"\n{title}: link masses {gravity.link_mass_kg:.1f} kg, payload "
          f"{setup.payload_mass_kg} kg at {setup.payload_com_tip_m} m (tip frame)")
    print("  stiffness (kNm/rad):", np.round(np.asarray(stiffness) / 1e3, 1))
    for name, q in (("home", HOME), ("typical", TYPICAL)):
        consistent = deflect(gravity, q, compliance)
        one_step = deflect(gravity, q, compliance, DeflectionForm.ONE_STEP)
        tip = fk.fk(q).translation
        tip_eff = fk.fk(consistent.q_effective[0]).translation
        tip_one = fk.fk(one_step.q_effective[0]).translation
        print(f"  {name} q (deg) {np.round(np.rad2deg(q), 1)}")
        print(f"    torque (Nm)         {np.round(gravity.torques(q), 1)}")
        print(f"      of which payload  {np.round(gravity.payload_torques(q), 1)}")
        print(f"    deflection (mrad)   {np.round(consistent.deflection[0] * 1e3, 3)}"
              f"  ({consistent.iterations} iterations)")
        print(f"    tip moves (mm)      {np.round((tip_eff - tip) * 1e3, 3)}")
        joints = np.abs(consistent.q_effective - one_step.q_effective).max()
        print(f"    consistent - one-step: joints {joints * 1e6:.3f} urad, "
              f"tip {np.linalg.norm(tip_eff - tip_one) * 1e6:.2f} um")
    rng = np.random.default_rng(0)
    chain = robot.chain
    q = rng.uniform(chain.lower, chain.upper, (1000, chain.n_joints))
    consistent = deflect(gravity, q, compliance)
    one_step = deflect(gravity, q, compliance, DeflectionForm.ONE_STEP)
    difference = np.abs(consistent.q_effective - one_step.q_effective).max(axis=1)
    tip_eff = fk.fk_batch(consistent.q_effective)[0]
    tips = tip_eff - fk.fk_batch(one_step.q_effective)[0]
    deflection_tip = tip_eff - fk.fk_batch(q)[0]
    print(f"  1,000 random poses in the joint ranges: tip deflection RMS "
          f"{np.sqrt(np.mean(np.sum(deflection_tip**2, axis=1))) * 1e3:.3f} mm, max "
          f"{np.linalg.norm(deflection_tip, axis=1).max() * 1e3:.3f} mm; consistent - one-step "
          f"max {difference.max() * 1e6:.3f} urad, tip max "
          f"{np.linalg.norm(tips, axis=1).max() * 1e6:.2f} um; iterations "
          f"{consistent.iterations}")


def timings(robot, setup: ComplianceSetup, stiffness) -> None:
    gravity = GravityTorques(robot, setup)
    compliance = 1.0 / np.asarray(stiffness)
    rng = np.random.default_rng(1)
    q = rng.uniform(robot.chain.lower, robot.chain.upper, (1000, robot.chain.n_joints))
    consistent = deflect(gravity, q, compliance)

    def uncached(work):
        """``work`` with the torque cache emptied first: GravityTorques keeps the torques of
        the last few pose arrays, so a repeated call would time a dictionary look-up."""
        def run():
            gravity.clear_cache()
            return work()
        return run

    rows = [
        ("torques", best_of(5, uncached(lambda: gravity.torques(q)))),
        ("torque derivatives", best_of(5, lambda: gravity.torque_derivatives(q))),
        (f"consistent deflection ({consistent.iterations} it.)",
         best_of(5, uncached(lambda: deflect(gravity, q, compliance)))),
        ("one-step deflection", best_of(5, uncached(lambda: deflect(
            gravity, q, compliance, DeflectionForm.ONE_STEP)))),
        ("derivatives d q_eff/d c, d q_eff/d q",
         best_of(5, lambda: deflection_jacobians(gravity, consistent, compliance))),
    ]
    print(f"\ntimings, 1,000 poses ({robot.name}); target: a few ms for the torques")
    for label, seconds in rows:
        print(f"  {label:42s} {seconds * 1e3:8.2f} ms")


def main() -> None:
    robot_6600 = load_robot("irb6600")
    setup_6600 = ComplianceSetup(irb6600.RATED_PAYLOAD_KG, (0.0, 0.0, 0.2))
    describe("IRB 6600-175/2.55 + 175 kg", robot_6600, setup_6600,
             irb6600.ASSUMED_STIFFNESS_NM_PER_RAD)
    robot_120 = load_robot(str(irb120.URDF_PATH), irb120.BASE_NAME, irb120.TIP_NAME)
    setup_120 = ComplianceSetup(0.5, (0.0, 0.0, 0.05))
    describe("IRB 120 + 0.5 kg", robot_120, setup_120, irb120.STIFFNESS_NM_PER_RAD)
    timings(robot_6600, setup_6600, irb6600.ASSUMED_STIFFNESS_NM_PER_RAD)


if __name__ == "__main__":
    main()
