"""The ego's evasive lane change: whether and when it started (numeric backend)."""

from __future__ import annotations

from typing import Any

import numpy as np

from models.measures.base import Accumulator, Final, Measure, MeasureInfo, Sample


class LaneChangeTime(Accumulator):
    info = MeasureInfo("lane_change_time", "s", "lower", "start of the lane change (NaN if none)")
    initial = np.nan

    def on_sample(self, s: Sample) -> None:
        if s.ego.changing_lane is False:
            return
        # (a lane change started after the first contact is not physics: not counted)
        started = np.asarray(s.ego.changing_lane) & np.isnan(self.value) & ~s.closed
        if started.any():
            self.value[started] = s.time


class LaneChange(Measure):
    info = MeasureInfo("lane_change", "-", "higher", "the ego started an evasive lane change")

    def result(self, final: Final) -> Any:
        return ~np.isnan(final.value(LaneChangeTime.info.key))
