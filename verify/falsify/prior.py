"""The physics prior of ``auto``: candidate points ranked by the avoidability oracle."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from verify.box import F64

if TYPE_CHECKING:  # (types only: auto on a black box imports this module, not the models)
    from verify.falsify.simulator import CaseSimulator


def physics_prior(sim: CaseSimulator, rng: np.random.Generator, n: int = 4096) -> F64:
    """Candidate points ranked by the avoidability oracle, most critical first — no model
    simulation: the oracle is the case's physics (the best any admissible control could do),
    the same for every model.

    Returns unit-cube points, most critical first.  For the ``avoidable`` objective the
    candidates are the scenarios the oracle avoids with a margin above m, tightest first (a
    model must be nearly optimal there); for the others every scenario, the smallest margin
    first (where the physical limit is closest to contact or beyond it).  A model that does
    not change lanes is ranked by the margin without a lane change (except for ``avoidable``,
    whose margin counts a lane change).  A model that changes lanes is ranked by the margin
    of the best *immediate* escape, keeping the lane or changing it at once: where neither
    saves it, only a lane change timed for a gap that opens later does, and that is where a
    lane-changing controller fails (ranked by the margin with a lane change at any time, those
    points would rank as harmless: the late lane change that saves them hides them).  The
    fast path of the oracle is used (for two vehicles a lower bound of the margin): a ranking,
    not a proof.
    """
    from scipy.stats import qmc

    from mpc.oracle import OracleParams, oracle

    u = qmc.Sobol(d=sim.box.dim, scramble=True, seed=rng).random_base2(
        int(math.log2(n)))
    world = sim.world(sim.box.to_params(u))
    if sim.objective.name == "avoidable":
        # The objective's own margin (a lane change counts, whether the model makes one or
        # not: a collision a lane change avoids was preventable).
        best = oracle(world, use_lp=False)
        key = np.where(best.margin > sim.margin, best.margin, np.inf)
    elif sim.model.changes_lanes:
        key = oracle(world, OracleParams(lane_change_latest=0.0), use_lp=False).margin
    else:
        key = oracle(world, use_lp=False).keep_margin
    order = np.argsort(key, kind="stable")
    return u[order[np.isfinite(key[order])]]
