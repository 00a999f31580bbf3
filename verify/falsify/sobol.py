"""``sobol``: scrambled Sobol points, space-filling; auto's first batch."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np

from verify.box import F64
from verify.falsify.evaluator import Evaluator
from verify.falsify.optimiser import BATCH, Problem


def next_sobol(sampler: Any, k: int) -> F64:
    """The next k points of a scrambled Sobol sequence (any k: a prefix of the sequence is
    what a budget allows, so scipy's power-of-two warning does not apply)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(sampler.random(k), dtype=np.float64)


def sobol_points(ev: Evaluator, rng: np.random.Generator, n: int | None = None) -> None:
    """``n`` scrambled Sobol points (None: the budget left), in batches."""
    from scipy.stats import qmc

    todo = ev.left if n is None else min(n, ev.left)
    sampler = qmc.Sobol(d=ev.box.dim, scramble=True, seed=rng)
    while todo > 0 and not ev.done:
        k = min(BATCH, todo)
        ev(next_sobol(sampler, k), "sobol")
        todo -= k


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    sobol_points(ev, rng)
