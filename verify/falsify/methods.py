"""The falsification methods by name (all seeded and reproducible); ``auto`` first, the
default."""

from __future__ import annotations

from verify.falsify import auto, cmaes, gradient, random, sobol
from verify.falsify.optimiser import Optimiser

METHODS: dict[str, Optimiser] = {
    "auto": auto.search,
    "random": random.search,
    "sobol": sobol.search,
    "cmaes": cmaes.search,
    "gradient": gradient.search,
}

VARIANTS: dict[str, Optimiser] = auto.VARIANTS
"""``auto`` with one component off (the ablation table); ``falsify`` accepts their names."""
