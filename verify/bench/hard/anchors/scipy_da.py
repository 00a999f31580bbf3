"""Anchor ``scipy-da``: scipy's generalised simulated annealing, ``dual_annealing`` with
``no_local_search=True`` (what psy-taliro's DualAnnealing runs), in our own environment."""

from __future__ import annotations

import contextlib

import numpy as np

from verify.bench.hard.anchors.counting import Counter, RunEndedError
from verify.box import F64

NAME = "scipy-da"


def versions() -> dict[str, str]:
    import scipy

    return {"scipy": scipy.__version__, "numpy": np.__version__}


def run(counter: Counter, lo: F64, hi: F64, seed: int) -> None:
    """Until the counter stops it (its cap, or the first falsification): ``maxfun`` and
    ``maxiter`` are set out of reach so that they decide nothing."""
    from scipy.optimize import dual_annealing

    with contextlib.suppress(RunEndedError):
        dual_annealing(counter.one, list(zip(lo.tolist(), hi.tolist())), rng=seed,
                       maxfun=10**9, maxiter=10**9, no_local_search=True)
