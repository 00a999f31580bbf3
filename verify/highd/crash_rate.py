"""Crash probabilities of models on the ``cut_in`` case: a Monte Carlo estimate under a fitted
distribution, or the empirical rate at the events' own parameters, each with a Clopper-Pearson
95% interval (docs/highd-fit.md).

A crash is what every sweep counts: the run's ``contact`` measure (the two boxes touched at a
sample), in the ``default`` profile at the case's horizon.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from verify.api.simulate import simulate
from verify.highd.fit import PARAMETERS, Fit, in_box
from verify.registry import PLANNERS

CASE = "cut_in"

Progress = Callable[[str, int, int], None]
"""``progress(label, done, total)``: scenarios done of a model's batch."""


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


def events_in_box(fitted: Fit, columns: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The events inside the fit's box (the ones its goodness of fit is measured on)."""
    inside = in_box(np.stack([columns[p] for p in PARAMETERS], axis=1), fitted.box)
    return {p: v[inside] for p, v in columns.items()}


def crash_estimates(fitted: Fit, columns: dict[str, np.ndarray], models: list[str],
                    samples: int, mpc_samples: int, seed: int,
                    progress: Progress | None = None
                    ) -> tuple[dict[str, Any], dict[str, Any], dict[str, np.ndarray]]:
    """Per model: the Monte Carlo estimate under the fit (``samples`` draws, ``mpc_samples``
    for a planner: the first of the same draws), the empirical rate at the events in the box
    (a planner: the first ``mpc_samples``) and that rate's crash flags; ``progress(label,
    done, total)`` is told of each batch."""
    draws = fitted.sample(samples, seed)
    at = events_in_box(fitted, columns)
    mc: dict[str, Any] = {}
    own: dict[str, Any] = {}
    flags: dict[str, np.ndarray] = {}
    for name in models:
        n = mpc_samples if name in PLANNERS else samples
        # (a planner's runs are one scenario at a time anyway: small chunks show progress)
        chunk = {"chunk": max(1, min(n, 10))} if name in PLANNERS else {}
        mc[name] = estimate(crash_flags(
            name, {p: v[:n] for p, v in draws.items()},
            progress=_told(progress, f"{name} (fit)"), **chunk))
        flags[name] = crash_flags(
            name, {p: v[:n] for p, v in at.items()},
            progress=_told(progress, f"{name} (events)"), **chunk)
        own[name] = estimate(flags[name])
    return mc, own, flags


def _told(progress: Progress | None, label: str) -> Callable[[int, int], None] | None:
    return None if progress is None else functools.partial(progress, label)
