"""Robustness: the closest the ego came to contact (the falsifier's and certifier's number)."""

from __future__ import annotations

from typing import Any

import numpy as np

from models.measures.base import BIG, Accumulator, Freeze, MeasureInfo, Sample


class Robustness(Accumulator):
    """min over samples and other vehicles of max(lon_sep, lat_gap), m (see the package)."""

    info = MeasureInfo("robustness", "m", "lower", "min over samples of max(lon_sep, lat_gap)")
    freeze = Freeze.AT_CLOSE
    symbolic = True

    def start(self) -> Any:
        return self.run.ops.full(self.run.like, BIG)

    def on_sample(self, s: Sample) -> None:
        ops = self.run.ops
        if ops.exact:
            # Later samples are masked by the freeze at the first contact.
            np.minimum(self.value, s.sep, out=self.value)
            return
        # Symbolic and interval backends keep no snapshot: mask the samples after a contact.
        alive = ops.logical_not(s.contact)
        self.value = ops.where(alive, ops.minimum(self.value, s.sep), self.value)
