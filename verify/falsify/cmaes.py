"""``cmaes``: CMA-ES (the ``cma`` package, Hansen's reference implementation) in the unit cube
with restarts of doubled population (IPOP), each from a random point."""

from __future__ import annotations

import math

import numpy as np

from verify.box import F64
from verify.falsify.evaluator import Evaluator
from verify.falsify.localrun import one_dimension_options
from verify.falsify.optimiser import Problem


def cmaes(ev: Evaluator, rng: np.random.Generator, x0: F64 | None = None,
           sigma0: float = 0.3) -> None:
    """CMA-ES in the unit cube from ``x0`` (default: a random point) with IPOP restarts (each
    from a random point, with twice the population)."""
    import cma

    popsize = 4 + int(3 * math.log(ev.box.dim))
    start = rng.uniform(0, 1, ev.box.dim) if x0 is None else np.clip(x0, 0, 1)
    while not ev.done:
        opts = {**one_dimension_options(ev.box.dim),
                "bounds": [0.0, 1.0], "popsize": popsize, "seed": int(rng.integers(1, 2**31)),
                "verbose": -9, "tolfun": 1e-9, "tolx": 1e-9}
        es = cma.CMAEvolutionStrategy(list(start), sigma0, opts)
        while not es.stop() and not ev.done:
            cand = np.asarray(es.ask(), dtype=np.float64)
            y = ev(cand, "cmaes")
            if y.shape[0] < cand.shape[0]:
                return
            es.tell(list(cand), [float(v) if np.isfinite(v) else 1e30 for v in y])
        popsize *= 2
        start = rng.uniform(0, 1, ev.box.dim)


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    cmaes(ev, rng, problem.start, 0.3 if problem.scale is None else problem.scale)
