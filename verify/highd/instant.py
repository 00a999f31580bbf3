"""The reference instant of a recorded cut-in: when its lateral speed reaches the plateau.

The ``cut_in`` case describes the cut-in at the instant its lateral speed toward the ego lane
reaches its plateau ``v_lat`` (after a ramp at 1.5 m/s²), and gives ``dx0``, ``v_ego`` and
``v_cut`` at that instant.  A recorded lateral speed has no plateau: it rises and falls in a
bell.  So the recording's ``v_lat`` is the bell's peak and its reference instant is the first
frame at which the lateral speed reaches ``PLATEAU_SHARE`` of that peak: where a ramp-and-
plateau profile of the same peak would end its ramp, and a point on the bell's steep flank, so
that noise moves it by a frame or two rather than across the flat top, as the frame of the peak
itself would.  The lateral speed is first smoothed by a centred moving average of
``SMOOTHING`` seconds, so that measurement noise does not raise the peak.

The traffic generator labels its planted cut-ins with this same rule applied to its noise-free
lateral speeds, and the extractor applies it to the recorded ones: the two agree up to noise.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]

PLATEAU_SHARE = 0.9
"""The share of the peak lateral speed that marks the reference instant."""

SMOOTHING = 0.4
"""s, the width of the centred moving average applied to the lateral speed first."""


def smooth(values: F64, frame_rate: float) -> F64:
    """Centred moving average over ``SMOOTHING`` seconds (an odd number of frames); the ends
    average over the frames that exist."""
    half = max(round(SMOOTHING * frame_rate / 2), 0)
    x = np.asarray(values, dtype=np.float64)
    if half == 0 or x.size == 0:
        return x.copy()
    c = np.concatenate([[0.0], np.cumsum(x)])
    i = np.arange(x.size)
    lo = np.maximum(i - half, 0)
    hi = np.minimum(i + half + 1, x.size)
    return np.asarray((c[hi] - c[lo]) / (hi - lo), dtype=np.float64)


def reference_index(toward: F64, frame_rate: float) -> tuple[int, float]:
    """(index of the reference instant, v_lat m/s) of one manoeuvre's lateral speed toward the
    target lane (positive toward it), sampled at ``frame_rate`` Hz over the manoeuvre."""
    v = smooth(toward, frame_rate)
    if v.size == 0 or not np.isfinite(v).all():
        raise ValueError("lateral speeds must be finite and not empty")
    peak = float(v.max())
    return int(np.argmax(v >= PLATEAU_SHARE * peak)), peak
