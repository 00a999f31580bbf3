"""The predicted TTC's spread as the Gaussian TTC risk's input (docs/risk.md).

The exact Gaussian TTC risk (:func:`verify.api.risk.ttc_risk`) is P(0 < D/V <= t) for a gap D
and a closing speed V that are jointly normal.  The predictor gives, at a horizon, the TTC's
mean T and its 16% and 84% quantiles (T16 <= T <= T84).  Its uncertainty is read as the closing
speed's: the gap at the horizon follows from the present state and is measured to centimetres,
while what the follower and the cut-in vehicle will do with their speeds is what is uncertain
(and a normal closing speed is what gives a TTC its long tail near V = 0, the reason the ratio
risk exists).  With the gap D exact (any D > 0: it scales out), V = D / TTC maps the TTC's
quantiles onto V's, reversed: V84 = D / T16, V16 = D / T84, so V ~ N(D / T, sd²) with
sd = (V84 − V16) / 2.  Then

    P(TTC at h <= t) = P(finite at h) × P(0 < D/V <= t),

the second factor from ``ttc_risk`` (gap_sd = 0: it equals Phi((D/T − D/t) / sd)).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from numpy.typing import ArrayLike

from verify.api.risk import ttc_risk

F64 = npt.NDArray[np.float64]

GAP = 1.0
"""m: the exact gap the closing speed is expressed for (it scales out of the probability)."""


def closing_speed_normal(ttc: ArrayLike, ttc_lo: ArrayLike, ttc_hi: ArrayLike
                         ) -> tuple[F64, F64]:
    """(mean, sd) of the closing speed (m/s, for a gap of ``GAP``) whose quantiles are the
    predicted TTC's reversed (module docstring); TTCs in s, positive, lo <= ttc <= hi."""
    t, lo, hi = (np.asarray(x, dtype=np.float64) for x in (ttc, ttc_lo, ttc_hi))
    return GAP / t, (GAP / lo - GAP / hi) / 2.0


def predicted_ttc_risk(p_finite: ArrayLike, ttc: ArrayLike, ttc_lo: ArrayLike,
                       ttc_hi: ArrayLike, t: float) -> F64:
    """P(the TTC at the horizon is at most ``t`` s), from the predictor's outputs at that
    horizon (module docstring)."""
    mean, sd = closing_speed_normal(ttc, ttc_lo, ttc_hi)
    risk = ttc_risk(GAP, 0.0, mean, sd, 0.0, t)
    return np.asarray(p_finite, dtype=np.float64) * np.asarray(risk.exact.probability)
