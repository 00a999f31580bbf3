"""``auto`` (the default): the physics prior's most critical points, a small Sobol batch, then
refinement of the most promising points: gradient starts from the best points where the model
and the objective allow it, then CMA-ES around the best point until the budget is spent."""

from __future__ import annotations

import time

import numpy as np

from verify.falsify.cmaes import cmaes
from verify.falsify.evaluator import Evaluator
from verify.falsify.gradient import descend, replay_best
from verify.falsify.optimiser import Problem
from verify.falsify.prior import physics_prior
from verify.falsify.sobol import sobol_points

AUTO_PRIOR = 4
"""auto: the oracle's most critical candidates simulated first (see :func:`physics_prior`)."""
AUTO_SOBOL = 16
"""auto: the quasi-random batch before refinement (small: refinement is what saves runs)."""
AUTO_GRADIENT_STARTS = 2
AUTO_GRADIENT_ITERATIONS = 20
"""auto: IPOPT iterations per gradient start."""
AUTO_GRADIENT_SIMULATIONS = 30
"""auto: simulations per gradient start (IPOPT's line search may take several per
iteration)."""
AUTO_SIGMA = 0.15
"""auto: CMA-ES's initial step around the best point (unit cube)."""


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    sim = problem.simulator
    if problem.prior and sim is not None and sim.profile.world == "exact":
        t0 = time.perf_counter()
        candidates = physics_prior(sim, rng)
        ev.prior_seconds = time.perf_counter() - t0
        for u0 in candidates[:AUTO_PRIOR]:
            if ev.done:
                break
            ev(u0[None, :], "prior")
    sobol_points(ev, rng, AUTO_SOBOL)
    if problem.symbolic and sim is not None and not ev.done:
        order = np.argsort(ev.history.values)[:AUTO_GRADIENT_STARTS]
        starts = np.array([ev.box.to_unit(ev.history.params[i]) for i in order])
        descend(ev, sim, problem.smooth, starts, max_iter=AUTO_GRADIENT_ITERATIONS,
                per_start=AUTO_GRADIENT_SIMULATIONS)
        replay_best(ev)
    if not ev.done:
        cmaes(ev, rng, ev.box.to_unit(ev.history.params[ev.best_index()]), sigma0=AUTO_SIGMA)
