"""The record of a falsification run: every evaluation counted, recorded and timed, within the
budget.  Methods see the box as the unit cube; the evaluator maps their points to parameters."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from cases.errors import InputError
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
    """Counts, records and times the evaluations of one run; enforces the budget.

    ``nan``: what a NaN value means — ``"worst"``, no verdict: recorded as +inf (never a
    falsification) and counted in :attr:`nan_evaluations`; ``"error"``: an InputError naming
    the parameter vector.  The simulator is called with whole batches (it is a batch
    simulator): a run that stops at a value ends after the batch that holds it, and every
    point of that batch is counted."""

    def __init__(self, simulator: Simulator, box: Box, budget: int, threshold: float,
                 stop_at: float | None, progress: Callable[[int, int, float], None] | None,
                 *, nan: str = "worst") -> None:
        self.simulator = simulator
        self.box = box
        self.budget = budget
        self.threshold = threshold
        self.stop_at = stop_at
        self.progress = progress
        self.nan = nan
        self.history = History()
        self.sim_seconds = 0.0
        self.best = math.inf
        self.first: int | None = None
        self.nan_evaluations = 0
        """Values that were NaN, recorded as +inf (``nan="worst"``)."""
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
        return self.at_params(self.box.to_params(u), stage)

    def at_params(self, x: F64, stage: str) -> F64:
        """Evaluates parameter vectors ``x`` (display units; at most the budget left) by
        simulation: the values, fewer than the points where the budget or a stop ended it."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))[: max(self.left, 0)]
        return self._simulate(x, stage) if x.shape[0] else np.zeros(0)

    def _simulate(self, x: F64, stage: str) -> F64:
        t0 = time.perf_counter()
        # A copy: a simulator that writes into its argument must not change the record.
        out = self.simulator(x.copy())
        self.sim_seconds += time.perf_counter() - t0
        y = simulator_values(out, x.shape[0])
        self.record(x, y, stage)
        return y

    def record(self, x: F64, y: F64, stage: str) -> None:
        for xi, yi in zip(np.atleast_2d(x), np.atleast_1d(y)):
            value = float(yi)  # -inf stays: a value below every threshold
            if math.isnan(value):
                if self.nan == "error":
                    raise InputError(
                        f"the simulator returned NaN at {self.point(xi)} (evaluation "
                        f"{len(self.history) + 1}); return a number there, or pass "
                        "nan='worst' to record a NaN as +inf (no verdict, never a "
                        "falsification)")
                self.nan_evaluations += 1
                value = math.inf
            self.history.params.append(np.array(xi, dtype=np.float64))
            self.history.values.append(value)
            self.history.stages.append(stage)
            if value < self.best:
                self.best = value
            if self.first is None and value < self.threshold:
                self.first = len(self.history)
        if self.progress is not None:
            self.progress(len(self.history), self.budget, self.best)

    def point(self, x: F64) -> str:
        """A parameter vector as ``name=value, ...`` (shortest round-tripping decimals)."""
        return ", ".join(f"{k}={v!r}" for k, v in zip(self.box.names, np.asarray(x).tolist()))

    def best_index(self) -> int:
        return int(np.argmin(self.history.values))


def simulator_values(out: object, n: int) -> F64:
    """A simulator's answer for ``n`` parameter vectors as ``n`` float values, or an
    InputError saying what it returned instead: numbers (not booleans: a verdict is no
    objective value, and False would read as 0), one per vector, in a flat array (a column or a
    row of them is one too)."""
    try:
        y = np.asarray(out)
    except (TypeError, ValueError):  # ragged nested lists, objects numpy cannot read
        y = np.asarray(None)
    if y.dtype.kind not in "iuf":
        what = (f"{_type_name(out)}" if y.dtype.kind == "O" or y.ndim == 0
                else f"an array of {y.dtype}")
        raise InputError(f"the simulator returned {what} for {n} parameter vectors; expected "
                         f"{n} objective values (numbers, lower is worse)")
    if y.size != n:
        raise InputError(f"the simulator returned {y.size} values for {n} parameter vectors")
    if sum(side > 1 for side in y.shape) > 1:
        raise InputError(f"the simulator returned an array of shape {y.shape} for {n} "
                         f"parameter vectors; expected shape ({n},)")
    return np.asarray(y, dtype=np.float64).reshape(-1)


def _type_name(out: object) -> str:
    return "None" if out is None else f"a {type(out).__name__}"
