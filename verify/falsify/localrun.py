"""One local CMA-ES run as an ask/tell arm of ``auto``'s portfolio: it keeps its own best
value and a score of its recent progress toward the threshold, so that a scheduler can give
generations to the run that is getting somewhere and close the one that has converged."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from verify.box import F64

PROGRESS_MEMORY = 0.3
"""Weight of the newest generation in a run's progress score (an exponential moving average:
about the last three generations count)."""
CLOSE_SCORE = 0.01
"""A run whose progress score falls below this (it closes less than 1% of its remaining gap
to the threshold per generation) has converged or stalled: it is closed."""
MIN_GENERATIONS = 3
"""A run is not judged before this many generations (its first steps adapt the step size)."""


def population(dim: int) -> int:
    """CMA-ES's default population size, 4 + ⌊3 ln d⌋ (Hansen, The CMA Evolution Strategy:
    A Tutorial, 2016, Table 1)."""
    return 4 + int(3 * math.log(dim))


def one_dimension_options(dim: int) -> dict[str, Any]:
    """cma 4.x fails in one dimension ("not yet initialized (dimension needed)") when it
    clips the step size to the bounds' range: the clipping is switched off there (in two
    dimensions and more nothing changes)."""
    return {"maxstd_boundrange": math.inf} if dim == 1 else {}


class LocalRun:
    """CMA-ES (Hansen's ``cma`` package) from one start in the unit cube.

    The run's *progress* in a generation is the fraction of its remaining gap to the
    threshold that the generation closed, (b_before − b_after) / (b_before − threshold): it
    does not depend on the objective's units, and a run converging to a value above the
    threshold (a near-miss basin) sees it fall to 0 however fast it still moves in its basin.
    """

    def __init__(self, start: F64, sigma: float, popsize: int, seed: int, score: float
                 ) -> None:
        import cma

        self.start = np.clip(np.asarray(start, dtype=np.float64), 0.0, 1.0)
        # cma's own stopping tolerances are set far below anything that matters in the unit
        # cube: the progress score decides when a run ends (cma's defaults let a smooth
        # basin converge for ~100 generations past the point where it can still help).
        self.es: Any = cma.CMAEvolutionStrategy(
            list(self.start), sigma,
            {"bounds": [0.0, 1.0], "popsize": popsize, "seed": seed, "verbose": -9,
             "tolfun": 1e-11, "tolx": 1e-11, **one_dimension_options(self.start.size)})
        self.best = math.inf
        self.best_x = self.start
        self.score = score
        self.generations = 0

    def ask(self) -> F64:
        return np.asarray(self.es.ask(), dtype=np.float64)

    def tell(self, points: F64, values: F64, threshold: float) -> None:
        finite = np.where(np.isfinite(values), values, 1e30)
        self.es.tell(list(points), list(finite))
        before = self.best
        i = int(np.argmin(finite))
        if finite[i] < self.best:
            self.best, self.best_x = float(finite[i]), points[i].copy()
        self.generations += 1
        if math.isfinite(before):
            gap = before - threshold
            progress = min((before - self.best) / gap, 1.0) if gap > 0 else 0.0
            self.score = (1 - PROGRESS_MEMORY) * self.score + PROGRESS_MEMORY * progress

    @property
    def finished(self) -> bool:
        return ((self.generations >= MIN_GENERATIONS and self.score < CLOSE_SCORE)
                or bool(self.es.stop()))
