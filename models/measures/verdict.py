"""What the controller said: its first unsafe verdict, FSM's fuzzy metrics (numeric backend)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from models.measures.base import Accumulator, Freeze, MeasureInfo, Verdict


class FirstUnsafeTime(Accumulator):
    info = MeasureInfo("first_unsafe_time", "s", "lower",
                       "time of the model's first unsafe verdict (NaN if never)")
    freeze = Freeze.IF_STOP_AT_CONTACT
    initial = np.nan

    def on_verdict(self, v: Verdict) -> None:
        first = v.unsafe & ~v.was_latched & ~v.closed
        if first.any():
            self.value[first] = v.time


class _FuzzyMax(Accumulator):
    """The maximum of one of FSM's per-step metrics (0 for the other models)."""

    freeze = Freeze.IF_STOP_AT_CONTACT
    metric: ClassVar[str]
    """The Verdict field it follows."""

    def on_verdict(self, v: Verdict) -> None:
        value = getattr(v, self.metric)
        if value is not None:
            np.maximum(self.value, value, out=self.value)


class MaxPFS(_FuzzyMax):
    info = MeasureInfo("max_pfs", "-", "higher", "FSM: maximum proactive fuzzy safety metric")
    metric = "pfs"


class MaxCFS(_FuzzyMax):
    info = MeasureInfo("max_cfs", "-", "higher", "FSM: maximum critical fuzzy safety metric")
    metric = "cfs"
