"""Observability indices over the singular values s_1 >= ... >= s_k of the (scaled, weighted)
identification Jacobian (thesis Sec. 4.3)."""

from __future__ import annotations

import numpy as np


def observability_indices(singular_values: np.ndarray) -> dict[str, float]:
    """O1 = (s_1 ... s_k)^(1/k) / sqrt(k) (Borm-Menq), O2 = s_min / s_max (Driels-Pathre),
    O3 = s_min (Nahvi-Hollerbach), O4 = s_min^2 / s_max."""
    s = np.sort(np.asarray(singular_values, dtype=float))[::-1]
    k = len(s)
    if k == 0 or s[-1] <= 0:
        return {"O1": 0.0, "O2": 0.0, "O3": 0.0, "O4": 0.0}
    o1 = float(np.exp(np.mean(np.log(s))) / np.sqrt(k))
    return {"O1": o1, "O2": float(s[-1] / s[0]), "O3": float(s[-1]), "O4": float(s[-1] ** 2 / s[0])}
