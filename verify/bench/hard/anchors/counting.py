"""The count every anchor shares: one function value at one parameter vector is one
evaluation; a run ends at its budget or at its first falsification, whichever comes first.

The cap is enforced here, by raising :class:`RunEndedError` out of the optimiser, never by the
optimiser's own ``maxfun``/``maxiter`` (scipy's dual annealing checks ``maxfun`` only between
its steps, and its schedule would depend on it): so a smaller budget's run is the prefix of a
larger one's, as for our methods.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from verify.box import F64

HUGE = 1e30
"""What an optimiser is told for a non-finite value (scipy's dual annealing refuses NaN and
infinity); the recorded value stays the simulator's."""


class RunEndedError(Exception):
    """Raised through the optimiser at the budget or at the first falsification."""


@dataclass
class Counter:
    """Counts, records and times the evaluations of one anchor run."""

    f: Callable[[F64], F64]
    budget: int
    threshold: float
    values: list[float] = field(default_factory=list)
    sim_seconds: float = 0.0

    @property
    def left(self) -> int:
        return self.budget - len(self.values)

    def batch(self, x: F64) -> F64:
        """The values of the points ``x`` (n, d) for the optimiser, of at most the budget
        left; raises :class:`RunEndedError` after recording them if the budget is spent or one
        falsifies (the points after the first falsifying one are not counted)."""
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))[: max(self.left, 0)]
        if x.shape[0] == 0:
            raise RunEndedError
        t0 = time.perf_counter()
        y = np.asarray(self.f(x), dtype=np.float64).reshape(-1)
        self.sim_seconds += time.perf_counter() - t0
        for v in y:
            self.values.append(float(v))
            if v < self.threshold:
                raise RunEndedError
        if self.left <= 0:
            raise RunEndedError
        return np.where(np.isfinite(y), y, HUGE)

    def one(self, x: F64) -> float:
        return float(self.batch(np.asarray(x)[None, :])[0])

    @property
    def first(self) -> int | None:
        return next((i + 1 for i, v in enumerate(self.values) if v < self.threshold), None)

