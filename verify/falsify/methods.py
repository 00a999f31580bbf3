"""The falsification methods by name (all seeded and reproducible); ``auto`` first, the
default.

Each method's module loads when the method runs: ``import verify.falsify`` stays light for a
black-box user (``auto`` and ``gradient`` reach the cases, the models and CasADi)."""

from __future__ import annotations

import numpy as np

from verify.falsify.evaluator import Evaluator
from verify.falsify.optimiser import Optimiser, Problem


def _auto(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    from verify.falsify import auto

    auto.search(ev, rng, problem)


def _random(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    from verify.falsify import random

    random.search(ev, rng, problem)


def _sobol(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    from verify.falsify import sobol

    sobol.search(ev, rng, problem)


def _cmaes(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    from verify.falsify import cmaes

    cmaes.search(ev, rng, problem)


def _gradient(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    from verify.falsify import gradient

    gradient.search(ev, rng, problem)


METHODS: dict[str, Optimiser] = {
    "auto": _auto,
    "random": _random,
    "sobol": _sobol,
    "cmaes": _cmaes,
    "gradient": _gradient,
}



def _variant(name: str) -> Optimiser:
    def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
        from verify.falsify import auto

        auto.VARIANTS[name](ev, rng, problem)
    return search


VARIANT_NAMES = ("auto/no-prior", "auto/no-gradient", "auto/no-global", "auto/no-restarts",
                 "auto/no-new-basins", "auto/no-hill-valley", "auto/no-bandit",
                 "auto/single-cmaes")
VARIANTS: dict[str, Optimiser] = {name: _variant(name) for name in VARIANT_NAMES}
"""``auto`` with one component off (the ablation table; :data:`verify.falsify.auto.VARIANTS`,
a test checks the two lists agree); ``falsify`` accepts their names."""
