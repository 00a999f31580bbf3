"""The ego's lane change: a minimum-jerk lateral profile bounded in acceleration and jerk.

Minimum-jerk transition over a lateral distance D in time T (Flash & Hogan 1985, the classic
smooth point-to-point profile; used for lane changes e.g. by Werling et al. 2010):

    y(τ) = D · (10 s³ − 15 s⁴ + 6 s⁵),  s = τ / T ∈ [0, 1]

Its peak lateral acceleration is (10/√3)·D/T² and its peak jerk 60·D/T³, so the shortest
duration that respects both bounds is ``T = max(sqrt(10/√3 · D / a_max), cbrt(60 · D / j_max))``.
The profile is non-decreasing in s, which the interval backend uses (``ops.monotone``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from models.base import LANE_WIDTH
from models.ops import Ops, Value


@dataclass(frozen=True)
class LaneChangeParams:
    lateral_distance: float = LANE_WIDTH
    """m, one lane (lanes are 3.5 m wide, models.base.LANE_WIDTH)."""
    max_lateral_accel: float = 3.0
    """m/s², ours: about 0.3 g, a firm but controlled evasive lane change (comfort lane
    changes stay near 1 m/s²; tyres allow about 8 m/s² on dry asphalt)."""
    max_lateral_jerk: float = 10.0
    """m/s³, ours: the order of the R157 braking jerk (12.65 m/s³) for a lateral manoeuvre."""

    @property
    def duration(self) -> float:
        """s, the shortest minimum-jerk duration within both bounds (2.76 s by default)."""
        d = self.lateral_distance
        by_accel = math.sqrt(10.0 / math.sqrt(3.0) * d / self.max_lateral_accel)
        by_jerk = (60.0 * d / self.max_lateral_jerk) ** (1.0 / 3.0)
        return max(by_accel, by_jerk)


def progress(ops: Ops, s: Value) -> Value:
    """Fraction of the lateral distance covered at normalised time s (clipped to [0, 1])."""

    def shape(x: Value) -> Value:
        x = ops.clip(x, 0.0, 1.0)
        x3 = x * x * x
        return x3 * (10.0 + x * (-15.0 + 6.0 * x))

    return ops.monotone(shape, (s,), (+1,))


def progress_rate(ops: Ops, s: Value) -> Value:
    """d(progress)/ds = 30 s² (1 − s)² on [0, 1], 0 outside."""
    x = ops.clip(s, 0.0, 1.0)
    return 30.0 * ops.square(x) * ops.square(1.0 - x)
