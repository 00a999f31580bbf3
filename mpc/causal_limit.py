"""The causal limit over a scenario family: how many collisions must *any* causal controller have?

The avoidability oracle (:mod:`mpc.oracle`) knows each scenario's whole future.  A controller
does not: scenarios that look the same so far must get the same control.  In the cut-in case,
scenarios that start alike and differ only in the cut-in's final lateral speed v_lat look
identical until the slower one's lateral speed stops growing: it builds up at 1.5 m/s² from
rest, so v_lat = 0.8 and 1.7 m/s cannot be told apart before 0.53 s (``same_start_family``
builds such a family: the grids' dx0 is the gap at the lane crossing, so it is adjusted).
A clairvoyant plan that passes the v_lat = 0.8 cut-in and one that brakes behind the
v_lat = 1.7 one may differ from t = 0 on; then no controller can carry out both, and at least
one of the two scenarios collides for every controller — although the oracle finds each
avoidable on its own.

``family_limit`` gives, for a family of scenarios (one world, same ego start), the largest
number of the given scenarios that one non-anticipative control can keep contact-free:

    max Σ_s z_s  over accelerations a_s(k) per scenario, z_s ∈ {0, 1}, sides σ_s ∈ {0, 1}
    s.t. a_s(k) = a_r(k) while the two scenarios' other vehicles have been identical,
         per scenario with z_s = 1: behind (σ_s = 0) or ahead (σ_s = 1) of the other
         vehicle on every sample of lateral overlap, by at least −``tolerance``,
         the oracle's bounds (acceleration, jerk, 0 ≤ v ≤ v_max).

A mixed-integer LP (scipy's HiGHS), the sides and the "saved" flags as binaries with big-M rows
bounded by 0 ≤ X_k ≤ v_max·t_k.  The dynamics are the oracle's LP's (the acceleration held over
each 0.1 s step, as the simulator holds a command).  The control of step k is chosen at sample
k from what the planner observes: the other vehicle's gap, lateral position and lateral speed
at samples 0..k (``shared_steps``).  ``p.blind_time`` holds a = 0 on the first steps, as in the
oracle: the limit of a controller that does not act before the cut-in moves.

What the count means.  The optimal control is itself a causal controller for the family (a
table of controls over the observation histories), so ``saved`` is attained.  It is generous
in two ways — it knows the family (here a grid of v_lat values, in reality a continuum) and a
scenario counts as saved with a separation down to −``tolerance`` (1 cm, above the 9.5 mm
discretisation bound of the oracle's LP) — so ``forced_collisions`` is a lower bound on what
every causal controller that faces the family must give up.

Only in-lane options (keep the lane; the cut-in grids have no escape lane).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import Bounds, LinearConstraint, milp
from scipy.sparse import coo_matrix

from models.ops import NUMPY
from mpc.oracle import OracleParams

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class FamilyLimit:
    saved: int
    """Largest number of the scenarios one causal control keeps contact-free."""
    scenarios: int
    """Scenarios asked about."""
    saved_mask: NDArray[np.bool_]
    """Which ones the optimal control saves (one optimum of several, possibly)."""
    accel: F64
    """m/s², (scenarios, steps): that control's acceleration on every step."""

    @property
    def forced_collisions(self) -> int:
        """Collisions every causal controller has among the scenarios (a lower bound)."""
        return self.scenarios - self.saved


def _samples(world: Any) -> tuple[F64, F64, F64]:
    """The single other vehicle's front gap, lateral position and lateral speed at every sample,
    (scenarios, samples each): what a controller observes of it."""
    n = np.asarray(world.ego_speed0).shape[0]
    (other,) = world.others
    ts = [k / world.freq for k in range(world.n_steps + 1)]

    def series(fn: Any) -> F64:
        return np.stack([np.broadcast_to(fn(NUMPY, t), (n,)) for t in ts],
                        axis=1).astype(np.float64)

    return series(other.front), series(other.lateral), series(other.lateral_speed)


def shared_steps(*observed: F64, same: float = 1e-9) -> NDArray[np.int64]:
    """(scenarios, scenarios): how many first control steps two scenarios must share.  The
    control on step k (from sample k to k + 1) is chosen at sample k, so it is shared while
    every observed series agrees (to ``same``) at samples 0..k."""
    samples = observed[0].shape[1]
    differ = np.zeros(observed[0].shape[:1] * 2 + (samples,), dtype=bool)
    for series in observed:
        differ |= np.abs(series[:, None, :] - series[None, :, :]) > same
    return np.where(differ.any(axis=2), differ.argmax(axis=2), samples).astype(np.int64)


def family_limit(world: Any, p: OracleParams | None = None, tolerance: float = 0.01,
                 time_limit: float = 120.0) -> FamilyLimit:
    """The largest number of the world's scenarios one non-anticipative control keeps
    contact-free (see the module docstring).  The scenarios must share the ego's start."""
    p = p or OracleParams()
    if world.escape_lanes:
        raise ValueError("family_limit covers in-lane options only (world has escape lanes)")
    if len(world.others) != 1:
        raise ValueError("family_limit covers one other vehicle")
    v0 = np.asarray(world.ego_speed0, dtype=np.float64)
    n = v0.shape[0]
    plan = np.broadcast_to(np.asarray(world.plan_speed, dtype=np.float64), (n,))
    if np.ptp(v0) > 0 or np.ptp(plan) > 0:
        raise ValueError("family_limit: the scenarios must share the ego's start")
    dt = 1.0 / world.freq
    fronts, lats, lateral_speeds = _samples(world)
    (other,) = world.others
    side = (world.ego_shape.width + other.shape.width) / 2
    half = (world.ego_shape.length + other.shape.length) / 2
    overlap = np.abs(lats) - side < 0  # ego keeps y = 0
    last = int(np.max(np.nonzero(overlap.any(axis=0))[0], initial=0))
    steps = max(last, 1)  # accelerations on steps 0..steps−1 move samples 1..steps
    shared = shared_steps(fronts, lats, lateral_speeds)

    # Variables per scenario s: a[s, j] (j < steps), v[s, k] and X[s, k] (k = 1..steps; the
    # position since t = 0), then z[s], then σ[s].  Sparse dynamics rows, per step:
    #   v_{k+1} = v_k + a_k·dt,   X_{k+1} = X_k + v_k·dt + a_k·dt²/2.
    per = 3 * steps
    zi, si = n * per, n * per + n
    n_var = n * per + 2 * n

    def a_col(s: int, j: int) -> int:
        return s * per + j

    def v_col(s: int, k: int) -> int:  # k ≥ 1
        return s * per + steps + k - 1

    def x_col(s: int, k: int) -> int:  # k ≥ 1
        return s * per + 2 * steps + k - 1

    times = np.arange(fronts.shape[1]) * dt
    rows: list[list[int]] = []
    vals: list[list[float]] = []
    lo: list[float] = []
    hi: list[float] = []

    def add(col: list[int], val: list[float], low: float, high: float) -> None:
        rows.append(col)
        vals.append(val)
        lo.append(low)
        hi.append(high)

    for s in range(n):
        for k in range(steps):
            # v_{k+1} − v_k − dt·a_k = 0 (v_0 = v0);  X_{k+1} − X_k − dt·v_k − dt²/2·a_k = 0
            if k == 0:
                add([v_col(s, 1), a_col(s, 0)], [1.0, -dt], v0[0], v0[0])
                add([x_col(s, 1), a_col(s, 0)], [1.0, -dt * dt / 2], v0[0] * dt, v0[0] * dt)
            else:
                add([v_col(s, k + 1), v_col(s, k), a_col(s, k)], [1.0, -1.0, -dt], 0.0, 0.0)
                add([x_col(s, k + 1), x_col(s, k), v_col(s, k), a_col(s, k)],
                    [1.0, -1.0, -dt, -dt * dt / 2], 0.0, 0.0)
        for sample in np.flatnonzero(overlap[s, 1:steps + 1]) + 1:
            k = int(sample)
            # Big-M bounds from 0 ≤ X_k ≤ v_max·t_k, so each row is as tight as it can be.
            behind = fronts[s, k] + plan[0] * times[k] + tolerance  # X_k ≤ behind
            m_b = max(0.0, p.max_speed * times[k] - behind)
            add([x_col(s, k), zi + s, si + s], [1.0, m_b, -m_b], -np.inf, behind + m_b)
            ahead = -fronts[s, k] - 2 * half - plan[0] * times[k] + tolerance  # −X_k ≤ ahead
            m_a = max(0.0, -ahead)
            add([x_col(s, k), zi + s, si + s], [-1.0, m_a, m_a], -np.inf, ahead + 2 * m_a)
        if p.max_jerk is not None:
            jump = p.max_jerk * dt
            add([a_col(s, 0)], [1.0], -jump, jump)  # from a = 0 at t = 0
            for j in range(1, steps):
                add([a_col(s, j), a_col(s, j - 1)], [1.0, -1.0], -jump, jump)
    # Non-anticipativity: equal accelerations on the shared steps (chained within classes).
    for j in range(steps):
        seen = np.zeros(n, dtype=bool)
        for s in range(n):
            if seen[s]:
                continue
            members = np.flatnonzero(shared[s] > j)
            seen[members] = True
            for a, b in pairwise(members):
                add([a_col(int(a), j), a_col(int(b), j)], [1.0, -1.0], 0.0, 0.0)
    r_idx = np.concatenate([np.full(len(c), i) for i, c in enumerate(rows)])
    matrix = coo_matrix((np.concatenate([np.asarray(v, dtype=np.float64) for v in vals]),
                         (r_idx, np.concatenate([np.asarray(c) for c in rows]))),
                        shape=(len(rows), n_var)).tocsr()
    cost = np.zeros(n_var)
    cost[zi:zi + n] = -1.0
    lower = np.zeros(n_var)
    upper = np.ones(n_var)
    # A blind controller (``p.blind_time``) holds a = 0 on its first steps, as the oracle's.
    blind = min(round(p.blind_time * world.freq), steps)
    for s in range(n):
        lower[a_col(s, 0):a_col(s, 0) + steps] = [0.0] * blind + [-p.max_decel] * (steps - blind)
        upper[a_col(s, 0):a_col(s, 0) + steps] = [0.0] * blind + [p.max_accel] * (steps - blind)
        upper[v_col(s, 1):v_col(s, 1) + steps] = p.max_speed  # (v, X >= 0: lower is 0)
        upper[x_col(s, 1):x_col(s, 1) + steps] = p.max_speed * times[1:steps + 1]
    integrality = np.zeros(n_var)
    integrality[zi:] = 1
    res = milp(cost, constraints=LinearConstraint(matrix, np.asarray(lo), np.asarray(hi)),
               integrality=integrality, bounds=Bounds(lower, upper),
               options={"time_limit": time_limit})
    if res.status != 0 or res.x is None:
        raise RuntimeError(f"family_limit: MILP not solved to optimality: {res.message}")
    z = np.round(res.x[zi:zi + n]).astype(bool)
    accel = np.stack([res.x[a_col(s, 0):a_col(s, 0) + steps] for s in range(n)])
    return FamilyLimit(saved=int(z.sum()), scenarios=n, saved_mask=z, accel=accel)


def same_start_family(case: Any, point: dict[str, float], hidden: str, values: F64,
                      adjust: str, freq: float = 10.0, n_steps: int = 360
                      ) -> tuple[Any, F64]:
    """The world of the scenarios that start as ``point`` does but differ in the parameter
    ``hidden`` (one per value, ``point``'s own included): ``adjust`` (a parameter that shifts
    the other vehicle's initial gap one for one, as cut_in's dx0, defined at the lane
    crossing) is set so that every scenario starts with the same gap.  Display units.
    Returns the world and its values of ``hidden`` (sorted, point's own included)."""
    from models.profile import DEFAULT
    from models.rss import RSS

    rss = RSS()  # the world does not depend on the ego's model

    def build(pts: dict[str, F64]) -> Any:
        return case.build(NUMPY, DEFAULT, rss, case.space.to_si(pts), None, freq, n_steps)

    def gap0(world: Any) -> F64:
        n = np.asarray(world.ego_speed0).shape[0]
        return np.broadcast_to(np.asarray(world.others[0].front(NUMPY, 0.0)), (n,))

    target = float(gap0(build({k: np.array([v]) for k, v in point.items()}))[0])
    vals = np.unique(np.concatenate([np.asarray(values, dtype=np.float64), [point[hidden]]]))
    pts = {k: np.full(vals.size, v) for k, v in point.items()}
    pts[hidden] = vals
    pts[adjust] = pts[adjust] + target - gap0(build(pts))
    world = build(pts)
    if not np.allclose(gap0(world), target, rtol=0, atol=1e-9):
        raise ValueError(f"{adjust} does not shift the initial gap one for one")
    return world, vals
