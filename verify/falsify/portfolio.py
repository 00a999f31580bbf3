"""``auto``'s search after its first stages: a portfolio that shares the budget between a
global space-filling arm and local CMA-ES runs, so that no single wrong basin can take the
whole budget.

- **Local runs** (:class:`~verify.falsify.localrun.LocalRun`): the first starts at the best
  point so far; each run is scored by its recent progress toward the threshold, and a run
  whose progress has died out (it converged, perhaps above the threshold) is closed and its
  best point remembered, so that no later run starts within reach of it (*restarts*).
- **The bandit**: each generation goes to the open run with the highest progress score (ties:
  the oldest).  A new run starts with the score of the best open run, so it is tried as soon
  as that run's next generation brings no more progress than before, and keeps its share only
  while it progresses.
- **The global arm**: after every ``local_per_global`` local evaluations, ``global_chunk``
  more points of the scrambled Sobol sequence: the budget keeps reaching where nothing has
  been tried (a quarter of it with the defaults).
- **New basins** (after each global chunk): the point the quadratic surrogate finds most
  surprising (:mod:`verify.falsify.surprise`: far better than the trend of the others), if it
  is surprising enough and far from every run, opens a new run — once a *hill-valley test*
  says it lies in another basin than each open run: a point on the segment between it and the
  run's best (a fifth and half of the way) is worse than both (two evaluations per open run).
  Without the test, points of the basin a run is already descending open runs that only halve
  its share.  When no run
  is open, the best point far from every closed run starts one.

Every decision depends on the evaluations made so far, never on the budget: a smaller
budget's run is the prefix of a larger one.  The random streams of the local runs are drawn
in the order the runs open, from a generator of their own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from verify.box import F64
from verify.falsify.evaluator import Evaluator
from verify.falsify.localrun import LocalRun, population
from verify.falsify.sobol import next_sobol
from verify.falsify.surprise import surprise


@dataclass(frozen=True)
class PortfolioConfig:
    """The portfolio's settings (unit cube; evaluations counted as simulations).  The
    switches exist for the ablation table (``cutin bench falsify --suite hard --ablation``)."""

    global_chunk: int = 16
    """Sobol points per global step."""
    local_per_global: int = 48
    """Local evaluations between two global steps (global share: 16 / (16 + 48) = 1/4)."""
    max_runs: int = 4
    """Local runs open at once."""
    sigma_first: float = 0.15
    """Step size of the first run, from the best early point (fraction of each side)."""
    sigma_new: float = 0.1
    """Step size of every later run."""
    tabu: float = 0.15
    """A closed run's best point keeps new starts at least tabu·√d away (unit cube)."""
    surprise_below: float = -2.0
    """Standardised residual below which a point may open a new run."""
    surprise_clip: float = 0.9
    """The surrogate's clip quantile (see :data:`~verify.falsify.surprise.CLIP_QUANTILE`)."""
    candidates: int = 8
    """The most surprising points looked at after each global step."""
    tests_per_step: int = 2
    """Hill-valley-tested candidates per global step, at most."""
    global_arm: bool = True
    restarts: bool = True
    """Close converged runs and start new ones (otherwise the first run runs to the end)."""
    new_basins: bool = True
    """Open runs at surprising points."""
    hill_valley: bool = True
    hill_valley_points: tuple[float, ...] = (0.2, 0.5)
    """Where on the segment from a candidate to a run's best the hill-valley test looks (as
    a fraction of the way): the midpoint alone misses the rim of a narrow basin, which lies
    near the candidate, whenever the broad basin is already lower at the midpoint."""
    bandit: bool = True
    """Give each generation to the most progressing run (otherwise to the oldest)."""


class _Points:
    """The run's evaluations as unit-cube arrays, kept in step with the evaluator's history
    (every stage's points count, the earlier stages' too)."""

    def __init__(self, ev: Evaluator) -> None:
        self.ev = ev
        self.x = np.zeros((0, ev.box.dim))
        self.y = np.zeros(0)

    def sync(self) -> None:
        h = self.ev.history
        n = self.y.shape[0]
        if len(h) > n:
            new_x = self.ev.box.to_unit(np.array(h.params[n:]))
            new_y = np.array(h.values[n:], dtype=np.float64)
            self.x = np.concatenate([self.x, new_x])
            self.y = np.concatenate([self.y, np.where(np.isfinite(new_y), new_y, 1e30)])


def portfolio(ev: Evaluator, rng: np.random.Generator, sampler: Any,
              start: F64 | None = None, sigma: float | None = None,
              config: PortfolioConfig = PortfolioConfig()) -> None:
    """Spends the rest of ``ev``'s budget (see the module's description).  ``sampler``: the
    scrambled Sobol sequence whose first points the earlier stages used; ``start``/``sigma``:
    the first run's start (default: the best point so far) and step size."""
    cfg = config
    d = ev.box.dim
    lam = population(d)
    run_seeds = np.random.default_rng(rng.integers(2**63))
    pts = _Points(ev)
    pts.sync()
    runs: list[LocalRun] = []
    closed: list[F64] = []
    tested: set[int] = set()
    reach = cfg.tabu * math.sqrt(d)

    def open_run(x0: F64, step: float) -> None:
        score = max((r.score for r in runs), default=1.0)
        runs.append(LocalRun(x0, step, lam, int(run_seeds.integers(1, 2**31)), score))

    def far_from_closed(x: F64) -> bool:
        return all(np.linalg.norm(x - q) > reach for q in closed)

    def far_from_runs(x: F64) -> bool:
        """Not within reach of a closed run's best point or an open run's mean (an open
        run's own points are the most surprising of all while it descends)."""
        return far_from_closed(x) and all(
            np.linalg.norm(x - np.asarray(r.es.mean)) > reach for r in runs)

    def in_another_basin(i: int) -> bool:
        for r in runs:
            if not math.isfinite(r.best):
                continue
            between = np.array([pts.x[i] + t * (r.best_x - pts.x[i])
                                for t in cfg.hill_valley_points])
            v = ev(between, "hill-valley")
            pts.sync()
            if v.shape[0] < between.shape[0] or not np.any(v > max(pts.y[i], r.best)):
                return False
        return True

    def new_basins() -> None:
        pts.sync()
        if not runs:
            for i in np.argsort(pts.y, kind="stable"):
                if far_from_closed(pts.x[i]):
                    open_run(pts.x[i], cfg.sigma_new)
                    return
            if not cfg.global_arm:
                # Every point is within reach of a closed run and no global step will bring
                # new ones: restart from the best point rather than end before the budget.
                open_run(pts.x[int(np.argmin(pts.y))], cfg.sigma_new)
            return
        if (not cfg.new_basins or len(runs) >= cfg.max_runs
                or pts.y.shape[0] < 2 * d + 2):
            return  # (no fit of the surrogate when no run could open anyway)
        z = surprise(pts.x, pts.y, cfg.surprise_clip)
        tries = 0
        for i in (int(j) for j in np.argsort(z, kind="stable")[:cfg.candidates]):
            if z[i] >= cfg.surprise_below or i in tested or not far_from_runs(pts.x[i]):
                continue
            tested.add(i)
            tries += 1
            if not cfg.hill_valley or in_another_basin(i):
                open_run(pts.x[i], cfg.sigma_new)
                return
            if tries >= cfg.tests_per_step or ev.done:
                return

    def global_step() -> None:
        ev(next_sobol(sampler, cfg.global_chunk), "global")
        pts.sync()

    first = pts.x[int(np.argmin(pts.y))] if start is None else start
    open_run(first, cfg.sigma_first if sigma is None else sigma)
    local_since = 0
    while not ev.done:
        if (cfg.global_arm and local_since >= cfg.local_per_global) or not runs:
            if cfg.global_arm:
                global_step()
                local_since = 0
                if ev.done:
                    return
            new_basins()
            if not runs:
                continue
        k = max(range(len(runs)), key=lambda j: (runs[j].score, -j)) if cfg.bandit else 0
        run = runs[k]
        points = run.ask()
        values = ev(points, "cmaes")
        if values.shape[0] < points.shape[0]:
            return
        run.tell(points, values, ev.threshold)
        local_since += values.shape[0]
        if cfg.restarts and run.finished:
            closed.append(run.best_x)
            runs.pop(k)
    pts.sync()
