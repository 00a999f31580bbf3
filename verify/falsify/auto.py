"""``auto`` (the default): the physics prior's most critical points, a small Sobol batch,
gradient starts where the model and the objective allow them, then a portfolio of local
CMA-ES runs and global Sobol points that keeps exploring until the budget is spent.

On a black box (``falsify(simulator=f)``) there is no prior and no gradient: ``auto`` is the
Sobol batch and the portfolio (:mod:`verify.falsify.portfolio`).  Each stage is switched by
:class:`AutoConfig`; the ablation variants in :data:`VARIANTS` are ``auto`` with one component
off, and ``auto/single-cmaes`` the earlier design (the Sobol batch, then one CMA-ES run from
the best point with IPOP restarts), kept to measure what the portfolio adds.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from verify.falsify.cmaes import cmaes
from verify.falsify.evaluator import Evaluator
from verify.falsify.optimiser import Optimiser, Problem
from verify.falsify.portfolio import PortfolioConfig, portfolio

AUTO_PRIOR = 4
"""auto: the oracle's most critical candidates simulated first (see
:func:`~verify.falsify.prior.physics_prior`)."""
AUTO_SOBOL = 16
"""auto: the quasi-random batch before refinement (small: refinement is what saves runs)."""
AUTO_GRADIENT_STARTS = 2
AUTO_GRADIENT_ITERATIONS = 20
"""auto: IPOPT iterations per gradient start."""
AUTO_GRADIENT_SIMULATIONS = 30
"""auto: simulations per gradient start (IPOPT's line search may take several per
iteration)."""


@dataclass(frozen=True)
class AutoConfig:
    """Which of ``auto``'s stages run (all of them by default)."""

    prior: bool = True
    """The physics prior's candidates first (our cases, exact world)."""
    gradient: bool = True
    """IPOPT starts where the closed loop has a symbolic form."""
    single_cmaes: bool = False
    """The earlier last stage (one CMA-ES run with IPOP restarts) instead of the portfolio."""
    portfolio: PortfolioConfig = field(default_factory=PortfolioConfig)


def run(ev: Evaluator, rng: np.random.Generator, problem: Problem,
        config: AutoConfig = AutoConfig()) -> None:
    from scipy.stats import qmc

    from verify.falsify.sobol import next_sobol

    sim = problem.simulator
    if config.prior and problem.prior and sim is not None and sim.profile.world == "exact":
        from verify.falsify.prior import physics_prior

        t0 = time.perf_counter()
        candidates = physics_prior(sim, rng)
        ev.prior_seconds = time.perf_counter() - t0
        for u0 in candidates[:AUTO_PRIOR]:
            if ev.done:
                break
            ev(u0[None, :], "prior")
    # One scrambled Sobol sequence: its first points here, the portfolio's global arm
    # continues it (never the same point twice, space-filling as a whole).
    sampler = qmc.Sobol(d=ev.box.dim, scramble=True, seed=rng)
    if not ev.done:
        ev(next_sobol(sampler, min(AUTO_SOBOL, ev.left)), "sobol")
    if config.gradient and problem.symbolic and sim is not None and not ev.done:
        from verify.falsify.gradient import descend, replay_best

        order = np.argsort(ev.history.values)[:AUTO_GRADIENT_STARTS]
        starts = np.array([ev.box.to_unit(ev.history.params[i]) for i in order])
        descend(ev, sim, problem.smooth, starts, max_iter=AUTO_GRADIENT_ITERATIONS,
                per_start=AUTO_GRADIENT_SIMULATIONS)
        replay_best(ev)
    if ev.done:
        return
    start, scale = problem.start, problem.scale
    if config.single_cmaes:
        x0 = ev.box.to_unit(ev.history.params[ev.best_index()]) if start is None else start
        cmaes(ev, rng, x0, sigma0=0.15 if scale is None else scale)
        return
    portfolio(ev, rng, sampler, start, scale, config.portfolio)


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    run(ev, rng, problem)


def _variant(config: AutoConfig) -> Optimiser:
    def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
        run(ev, rng, problem, config)
    return search


VARIANTS: dict[str, Optimiser] = {
    "auto/no-prior": _variant(AutoConfig(prior=False)),
    "auto/no-gradient": _variant(AutoConfig(gradient=False)),
    "auto/no-global": _variant(AutoConfig(portfolio=PortfolioConfig(global_arm=False))),
    "auto/no-restarts": _variant(AutoConfig(portfolio=PortfolioConfig(restarts=False))),
    "auto/no-new-basins": _variant(AutoConfig(portfolio=PortfolioConfig(new_basins=False))),
    "auto/no-hill-valley": _variant(AutoConfig(portfolio=PortfolioConfig(hill_valley=False))),
    "auto/no-bandit": _variant(AutoConfig(portfolio=PortfolioConfig(bandit=False))),
    "auto/single-cmaes": _variant(AutoConfig(single_cmaes=True)),
}
"""``auto`` with one component off, for the ablation table (names accepted by ``falsify``)."""
