"""Joint-angle representatives inside joint limits."""

from __future__ import annotations

import math

TWO_PI = 2.0 * math.pi


def representative_in_limits(angle_rad: float, lower: float, upper: float,
                             near: float = 0.0, tol: float = 1e-12) -> float | None:
    """The value angle + 2 pi k inside [lower, upper] nearest ``near``; None if there is none.
    An infinite limit (a continuous joint) bounds nothing on its side."""
    k_min = math.ceil((lower - tol - angle_rad) / TWO_PI) if math.isfinite(lower) else -math.inf
    k_max = math.floor((upper + tol - angle_rad) / TWO_PI) if math.isfinite(upper) else math.inf
    if k_min > k_max:
        return None
    k = min(max(round((near - angle_rad) / TWO_PI), k_min), k_max)
    return min(max(angle_rad + k * TWO_PI, lower), upper)
