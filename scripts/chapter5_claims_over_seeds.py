"""How often do the thesis's Table 5.6 claims hold? Seeds 0..19 of ``calibkit simulate``
(default sensor, selected set only: --random-sets 0), for the O1 and the I selections.

Claims (issue 5): N1 every component <= 0.03 mm and <= 0.1 mrad and reduced >= 98 %;
N2 <= 0.1 mm and <= 0.5 mrad; N3 every component reduced >= 70 %, positions >= 85 %.
Prints, per noise setting and index, the share of seeds meeting the claim and the range of
the worst component. Usage: python scripts/chapter5_claims_over_seeds.py [--seeds 20]
(about 1.5-2 minutes on 2 cores: 89 s and 104 s, others sharing them).
"""

from __future__ import annotations

import argparse

import numpy as np

from calibkit.workflows.simulate import SimulationSettings, run_simulation

POSITIONS = ("px_mm", "py_mm", "pz_mm")
ORIENTATIONS = ("ox_mrad", "oy_mrad", "oz_mrad")


def worst(noise: str, initial: dict, after: dict) -> tuple[bool, str, float]:
    """(claim met, what the worst component is, its value) for one run."""
    reduction = {k: 100.0 * (1.0 - after[k] / initial[k]) for k in POSITIONS + ORIENTATIONS}
    if noise == "N1":
        met = (all(after[k] <= 0.03 for k in POSITIONS)
               and all(after[k] <= 0.1 for k in ORIENTATIONS)
               and min(reduction.values()) >= 98.0)
        return met, "smallest reduction (%)", min(reduction.values())
    if noise == "N2":
        met = (all(after[k] <= 0.1 for k in POSITIONS)
               and all(after[k] <= 0.5 for k in ORIENTATIONS))
        return met, "worst position axis (mm)", max(after[k] for k in POSITIONS)
    met = (min(reduction.values()) >= 70.0
           and min(reduction[k] for k in POSITIONS) >= 85.0)
    return met, "smallest orientation reduction (%)", min(reduction[k] for k in ORIENTATIONS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=20)
    args = parser.parse_args()
    for noise in ("N1", "N2", "N3"):
        for index in ("O1", "I"):
            met, values = [], []
            for seed in range(args.seeds):
                result = run_simulation(SimulationSettings(noise=noise, index=index, seed=seed,
                                                           random_sets=0))
                ok, label, value = worst(noise, result.rms_initial, result.selected.rms_after)
                met.append(ok)
                values.append(value)
            print(f"{noise} {index:>2}: claim met in {sum(met)} of {len(met)} seeds "
                  f"({100 * np.mean(met):.0f} %); {label} {min(values):.3f} .. "
                  f"{max(values):.3f}", flush=True)

if __name__ == "__main__":
    main()
