"""The ARCH-COMP falsification protocol's figures per (problem, method): falsification rate
with its exact (Clopper–Pearson) 95 % interval, and simulations to the first falsification,
over the falsified runs and counting a run that never falsifies as the budget."""

from __future__ import annotations

from typing import Any

import numpy as np

CONFIDENCE = 0.95


def clopper_pearson(k: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """The exact two-sided interval of a binomial proportion after k successes in n trials:
    the beta quantiles, 0 at k = 0 and 1 at k = n."""
    from scipy.stats import beta

    alpha = (1 - confidence) / 2
    low = 0.0 if k == 0 else float(beta.ppf(alpha, k, n - k + 1))
    high = 1.0 if k == n else float(beta.ppf(1 - alpha, k + 1, n - k))
    return low, high


def first_falsification(values: np.ndarray, threshold: float) -> int | None:
    """Simulations up to and including the first value below ``threshold`` (None: none)."""
    hit = np.flatnonzero(values < threshold)
    return int(hit[0]) + 1 if hit.size else None


def figures(runs: list[dict[str, Any]], budget: int, threshold: float) -> dict[str, Any]:
    """The protocol's figures over ``runs`` (each with ``values`` up to the first
    falsification, ``simulations`` made, ``optimiser_seconds`` and ``seconds``)."""
    firsts = [first_falsification(r["values"], threshold) for r in runs]
    hits = [f for f in firsts if f is not None]
    every = [budget if f is None else f for f in firsts]
    bests = [float(np.min(r["values"])) for r in runs]
    low, high = clopper_pearson(len(hits), len(runs))
    return {
        "runs": len(runs), "falsified": len(hits), "fr": len(hits) / len(runs),
        "fr_interval": [low, high],
        "mean_sims": float(np.mean(hits)) if hits else None,
        "median_sims": float(np.median(hits)) if hits else None,
        "mean_sims_all": float(np.mean(every)), "median_sims_all": float(np.median(every)),
        "best": min(bests), "median_best": float(np.median(bests)), "worst_best": max(bests),
        # (per run, the optimiser's own time over its simulations; then the mean over runs)
        "optimiser_ms_per_eval": float(np.mean([1e3 * r["optimiser_seconds"]
                                                / r["simulations"] for r in runs])),
        "seconds_per_run": float(np.mean([r["seconds"] for r in runs])),
    }
