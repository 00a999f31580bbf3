"""``random``: uniform points, the baseline every other method is measured against."""

from __future__ import annotations

import numpy as np

from verify.falsify.evaluator import Evaluator
from verify.falsify.optimiser import BATCH, Problem


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    """Uniform points in batches: the baseline."""
    while not ev.done:
        ev(rng.uniform(0.0, 1.0, (min(BATCH, ev.left), ev.box.dim)), "random")
