"""The record of a falsification run: every evaluation counted, recorded and timed, within the
budget.  Methods see the box as the unit cube; the evaluator maps their points to parameters."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cases import InputError
from verify.box import F64, Box

Simulator = Callable[[F64], F64]
"""A batch simulator: (n, d) parameter vectors in → (n,) objective values out."""


@dataclass
class History:
    """Every evaluation of a run in order: parameters, value, and which stage asked for it."""

    params: list[F64] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    stages: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.values)


class Evaluator:
    """Counts, records and times the evaluations of one run; enforces the budget."""

    def __init__(self, simulator: Simulator, box: Box, budget: int, threshold: float,
                 stop_at: float | None, progress: Callable[[int, int, float], None] | None
                 ) -> None:
        self.simulator = simulator
        self.box = box
        self.budget = budget
        self.threshold = threshold
        self.stop_at = stop_at
        self.progress = progress
        self.history = History()
        self.sim_seconds = 0.0
        self.best = math.inf
        self.first: int | None = None
        self.prior_seconds = 0.0
        """Of the optimiser's time, what a method spent ranking candidates (auto's prior)."""

    @property
    def left(self) -> int:
        return self.budget - len(self.history)

    @property
    def done(self) -> bool:
        return self.left <= 0 or (self.stop_at is not None and self.best < self.stop_at)

    def __call__(self, u: F64, stage: str) -> F64:
        """Evaluates the unit-cube points ``u`` (at most the budget left) by simulation."""
        u = np.atleast_2d(np.asarray(u, dtype=np.float64))[: max(self.left, 0)]
        if u.shape[0] == 0:
            return np.zeros(0)
        x = self.box.to_params(u)
        t0 = time.perf_counter()
        y = np.asarray(self.simulator(x), dtype=np.float64).reshape(-1)
        self.sim_seconds += time.perf_counter() - t0
        if y.shape[0] != x.shape[0]:
            raise InputError(f"the simulator returned {y.shape[0]} values for {x.shape[0]} "
                             "parameter vectors")
        self.record(x, y, stage)
        return y

    def record(self, x: F64, y: F64, stage: str) -> None:
        for xi, yi in zip(np.atleast_2d(x), np.atleast_1d(y)):
            value = math.inf if np.isnan(yi) else float(yi)  # NaN: no verdict; -inf stays
            self.history.params.append(np.array(xi, dtype=np.float64))
            self.history.values.append(value)
            self.history.stages.append(stage)
            if value < self.best:
                self.best = value
            if self.first is None and value < self.threshold:
                self.first = len(self.history)
        if self.progress is not None:
            self.progress(len(self.history), self.budget, self.best)

    def best_index(self) -> int:
        return int(np.argmin(self.history.values))
