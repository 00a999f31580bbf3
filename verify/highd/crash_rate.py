"""Crash probabilities of models on the ``cut_in`` case: a Monte Carlo estimate under a fitted
distribution, or the empirical rate at the events' own parameters, each with a Clopper-Pearson
95% interval (docs/highd-fit.md).

A crash is what every sweep counts: the run's ``contact`` measure (the two boxes touched at a
sample), in the ``default`` profile at the case's horizon.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from verify.api.simulate import simulate

CASE = "cut_in"


def clopper_pearson(crashes: int, samples: int, level: float = 0.95) -> tuple[float, float]:
    """The exact (Clopper-Pearson) two-sided interval of a binomial proportion: it holds its
    level at every p, 0 crashes included (where Wilson's is fine too but the normal one
    collapses to [0, 0]); conservative, never too narrow."""
    from scipy.stats import beta  # (loaded when a command counts)

    alpha = 1.0 - level
    lo = 0.0 if crashes == 0 else float(beta.ppf(alpha / 2, crashes, samples - crashes + 1))
    hi = 1.0 if crashes == samples else float(beta.ppf(1 - alpha / 2, crashes + 1,
                                                        samples - crashes))
    return lo, hi


def estimate(contact: np.ndarray) -> dict[str, Any]:
    """``{"crashes", "samples", "probability", "ci95"}`` of a crash flag per scenario."""
    flags = np.asarray(contact, dtype=bool)
    k, n = int(flags.sum()), int(flags.size)
    return {"crashes": k, "samples": n, "probability": k / n if n else None,
            "ci95": list(clopper_pearson(k, n)) if n else None}


def crash_flags(model: str, points: Mapping[str, np.ndarray], *, chunk: int | None = None,
                progress: Callable[[int, int], None] | None = None) -> np.ndarray:
    """The ``contact`` flag of each scenario of ``points`` (display units) under ``model``."""
    kwargs: dict[str, Any] = {} if chunk is None else {"chunk": chunk}
    res = simulate(CASE, model, points, profile="default", progress=progress, **kwargs)
    return np.asarray(res.measures["contact"], dtype=bool)
