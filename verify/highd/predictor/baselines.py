"""The two rules the learned predictor must beat, from the same samples' current state.

- **Constant velocity (TTC).**  Both vehicles keep their current speeds: the gap changes
  linearly, so the TTC at t0 + h is the current TTC (current gap over closing speed) minus h,
  finite when that is in (0, TTC_CAP]; a current TTC <= h means F has reached C's position by
  then (in its own lane, under constant velocity): infinite at h, as the target counts it.
- **Time to lane crossing (cut-in).**  C keeps its current lateral speed toward F's lane:
  TTLC = distance to the marking / lateral speed toward it (inf when it moves away or not at
  all, 0 on or beyond the marking); a cut-in within h is predicted when TTLC <= h.  Its score
  for the ranking metrics is −TTLC.

Neither rule predicts what the other does; the evaluation table leaves those cells empty.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from verify.highd.predictor.features import Samples
from verify.highd.predictor.labels import ttc_of

F64 = npt.NDArray[np.float64]


def ttlc(s: Samples) -> F64:
    """s, the time to lane crossing of each sample (module docstring)."""
    dist = s.column("dist_marking")
    v = s.column("v_toward")
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(v > 0, dist / v, np.inf)
    return np.where(dist <= 0, 0.0, t)


def constant_velocity_ttc(s: Samples, horizon: float) -> F64:
    """s, the TTC at t0 + ``horizon`` under constant velocities: finite or inf."""
    gap = s.column("gap_follower")
    closing = -s.column("rel_speed_follower")
    # (the cap applies at t0 + horizon only: a TTC of 12 s now is 10 s two seconds later)
    with np.errstate(divide="ignore", invalid="ignore"):
        now = np.where((gap > 0) & (closing > 0), gap / closing, np.inf)
    return ttc_of(now - horizon, np.ones_like(now))
