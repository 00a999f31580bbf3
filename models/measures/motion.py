"""The ego's own motion: its hardest braking and its largest jerk (numeric backend)."""

from __future__ import annotations

from typing import Any

import numpy as np

from models.measures.base import Accumulator, Freeze, MeasureInfo, RunInfo
from models.ops import Value


class MaxDeceleration(Accumulator):
    info = MeasureInfo("max_deceleration", "m/s²", "higher", "largest deceleration of the ego")
    freeze = Freeze.AT_CLOSE

    def on_applied(self, accel: Value) -> None:
        np.maximum(self.value, -accel, out=self.value)


class MaxJerk(Accumulator):
    info = MeasureInfo("max_jerk", "m/s³", "higher", "largest |jerk| of the ego")
    freeze = Freeze.AT_CLOSE

    def __init__(self, run: RunInfo) -> None:
        super().__init__(run)
        self.previous = np.zeros(run.size)
        """m/s², the acceleration over the step before (0 before the first step)."""

    def on_applied(self, accel: Value) -> None:
        jerk = np.abs(accel - self.previous) * self.run.freq
        np.maximum(self.value, jerk, out=self.value)
        self.previous = np.asarray(accel, dtype=np.float64)

    def take(self, keep: Any) -> None:
        super().take(keep)
        self.previous = self.previous[keep]
