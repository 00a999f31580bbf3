"""The one interface of a falsification method: it spends an evaluator's budget on points of
the unit cube and returns; the evaluator records what it found.  A method learns what else it
may use (the case's simulator, a symbolic closed loop) from the :class:`Problem`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol

import numpy as np

from verify.box import F64
from verify.falsify.evaluator import Evaluator

if TYPE_CHECKING:  # (a type only: a black box's run never loads the cases' simulator)
    from verify.falsify.simulator import CaseSimulator

BATCH = 64
"""Points per simulator call of the space-filling stages (the simulator is vectorised)."""


@dataclass(frozen=True)
class Problem:
    """What a method may use beside the evaluator."""

    simulator: CaseSimulator | None
    """The case's simulator; None for a black box (then the points' values are all there is)."""
    symbolic: bool
    """The closed loop has a symbolic form with exact gradients (model, objective, profile)."""
    smooth: float | None = None
    """gradient: the sigmoid scale that replaces each ``where`` on a comparison (None: exact)."""
    prior: bool = True
    """auto: simulate the physics prior's most critical points first (our cases only)."""
    start: F64 | None = None
    """The user's start point in the unit cube (None: none given).  falsify() has evaluated it
    first (stage ``start``); a method may centre its local search on it."""
    scale: float | None = None
    """The user's initial step of the local search, as a fraction of each box side (0, 1]
    (None: the method's own)."""


class Optimiser(Protocol):
    def __call__(self, ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
        """Evaluates points through ``ev`` until ``ev.done`` (or the method has no more)."""
