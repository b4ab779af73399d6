"""How small can chapter 5's validation RMS be with 30 poses, whatever the selection?

For several candidate sets (sensor locations, seeds, no sensor constraint at all, more
candidates) this prints the certified lower bound (calibkit.selection.bound) on the RMS
that 30 poses of that set predict after identification, averaged over the candidates (the
quadratic mean over x, y, z), for N2 positions and N3 orientations, next to the thesis's
Table 5.6 values in the same form and the O1 selection's prediction. The prediction is what
the validation RMS equals on average (tests/test_simulate.py checks that over random sets).
Usage: python scripts/chapter5_design_bound.py  (about 20-30 seconds on 2 cores)
"""

from __future__ import annotations

import numpy as np

from calibkit.identification.problem import ParameterSpace
from calibkit.measurements import MeasurementKind
from calibkit.model.parametric import ParametricModel
from calibkit.robots import irb6600
from calibkit.selection.bound import i_optimal_bound, set_value
from calibkit.selection.candidates import SensorConstraint, joint_bounds, sample_candidates
from calibkit.selection.criteria import Criterion
from calibkit.selection.design import design_blocks
from calibkit.selection.detmax import select
from calibkit.selection.select import candidate_set
from calibkit.workflows.simulate import NOISE_LEVELS

THESIS_N2_POSITION_MM = (0.048, 0.043, 0.040)  # Table 5.6
THESIS_N3_ORIENTATION_MRAD = (0.991, 0.410, 1.174)
SETS = [  # (label, sensor mm or None for no constraint, candidates, seed)
    ("sensor 3500,0,1500 (default)", (3500, 0, 1500), 300, 0),
    ("sensor 3500,0,1500, sampler seed 1", (3500, 0, 1500), 300, 1),
    ("sensor 5000,0,1000", (5000, 0, 1000), 300, 0),
    ("sensor 2500,0,2500", (2500, 0, 2500), 300, 0),
    ("sensor 6000,0,0", (6000, 0, 0), 300, 0),
    ("sensor 2000,0,500", (2000, 0, 500), 300, 0),
    ("no sensor constraint", None, 300, 0),
    ("no sensor constraint, 3000 candidates", None, 3000, 0),
]


def quadratic_mean(values) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def main() -> None:
    chain = irb6600.nominal().to_chain()
    space = ParameterSpace.build(chain)
    lower, upper = joint_bounds(chain)
    print(f"thesis Table 5.6 in the same form: N2 position "
          f"{quadratic_mean(THESIS_N2_POSITION_MM):.4f} mm, N3 orientation "
          f"{quadratic_mean(THESIS_N3_ORIENTATION_MRAD):.3f} mrad")
    print(f"{'candidates':<40}{'N2 position (mm)':>26}{'N3 orientation (mrad)':>28}")
    print(f"{'':<40}{'O1 set | bound':>26}{'O1 set | bound':>28}")
    for label, sensor_mm, count, seed in SETS:
        location = np.array(sensor_mm if sensor_mm else (3500, 0, 1500)) / 1000.0
        sensor = SensorConstraint(location, np.deg2rad(30.0 if sensor_mm else 180.0))
        joints = sample_candidates(ParametricModel(chain), count, sensor, lower, upper, seed)
        line = f"{label:<40}"
        for noise, components in (("N2", (0, 1, 2)), ("N3", (3, 4, 5))):
            position_mm, rotation_mrad = NOISE_LEVELS[noise]
            sigma = position_mm if noise == "N2" else rotation_mrad
            candidates = candidate_set(joints, MeasurementKind.POSE, position_mm * 1e-3,
                                       rotation_mrad * 1e-3)
            design = design_blocks(space, candidates, "thesis")
            bound = i_optimal_bound(design, 30, components, tolerance=1e-4)
            rows = select(Criterion(design, "O1"), 30).rows
            selected = bound.rms(set_value(design, rows, components)) * sigma
            line += f"{selected:>15.4f} | {bound.rms(bound.lower_bound) * sigma:<8.4f}"
        print(line, flush=True)


if __name__ == "__main__":
    main()
