"""Anchor ``scipy-de``: scipy's ``differential_evolution`` in our own environment, vectorised
(one generation of popsize·d = 15·d points per call: the batch simulator's price), Sobol
initial population, no final polish (L-BFGS-B evaluations that no ``maxiter`` bounds), no
convergence stop (tol = atol = 0: it runs until the counter stops it)."""

from __future__ import annotations

import contextlib

import numpy as np

from verify.bench.hard.anchors.counting import Counter, RunEndedError
from verify.box import F64

NAME = "scipy-de"


def versions() -> dict[str, str]:
    import scipy

    return {"scipy": scipy.__version__, "numpy": np.__version__}


def run(counter: Counter, lo: F64, hi: F64, seed: int) -> None:
    from scipy.optimize import differential_evolution

    def generation(x: F64) -> F64:
        # vectorized=True hands the population as (d, S).  Only the budget left is
        # evaluated: returning fewer values would make scipy raise, so the counter stops.
        return counter.batch(np.atleast_2d(x.T) if x.ndim == 2 else x[None, :])

    with contextlib.suppress(RunEndedError):
        differential_evolution(generation, list(zip(lo.tolist(), hi.tolist())), rng=seed,
                               maxiter=10**9, tol=0, atol=0, polish=False, vectorized=True,
                               updating="deferred", init="sobol")
