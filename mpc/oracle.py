"""The avoidability oracle: was a collision physically preventable at all?

For a concrete scenario, with the other vehicles' future known (their closed forms in the
``default`` world), is there an admissible ego control — acceleration in [−b_max, a_max], an
optional jerk bound, at most one lane change to an escape lane with its start time free on a
grid — that stays behind or passes ahead of each other vehicle whenever it overlaps the ego
laterally?  The answer is the best achievable **margin**:

    margin = max over admissible controls of
             min over samples with lateral overlap of the longitudinal separation

(+inf when no vehicle ever overlaps the ego laterally).  The scenario is avoidable iff
margin >= 0 (contact is overlap in both axes, touching is not contact).

Exactness.  For one choice of option (keep the lane, or change lane starting at sample s) and
of side (behind / ahead) per vehicle, every constraint bounds the ego's position at a sample
from one side.  If all constraints are upper bounds (stay behind every vehicle), braking as hard
as allowed from t = 0 minimises the position at every sample at once, so it is optimal; if all
are lower bounds, full acceleration is.  That is the fast path, vectorised over scenarios and
exact for the simulator's kinematics.  A mixed choice (behind one vehicle, ahead of another) is
an LP (:func:`mixed_lp`, scipy's HiGHS), solved only where an upper bound on its margin (each
side alone, at its extremal control) beats the best so far.  The LP has piecewise-constant
accelerations with v >= 0 at the samples, so it cannot stop inside a step as the simulator can;
its positions differ from the fast path's by at most b_max·dt²/8 (9.5 mm at 0.1 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models import kinematics
from models.base import GRAVITY
from models.controller import NEVER
from models.ops import NUMPY

F64 = NDArray[np.float64]
B = NDArray[np.bool_]


@dataclass(frozen=True)
class OracleParams:
    max_decel: float = 0.774 * GRAVITY
    """m/s², b_max: the strongest braking the reference models use (0.774 g)."""
    max_accel: float = 3.0
    """m/s², a_max: RSS's a_acc (the reference), a brisk but ordinary car's acceleration."""
    max_jerk: float | None = 50.0
    """m/s³, bound on the rate of change of the acceleration (None: none).  50 m/s³ is how
    fast brake-by-wire builds up full braking (about 0.15 s; ours, and the MPC's); an
    instantaneous jump is not physical."""
    max_speed: float = 250.0 / 3.6
    """m/s, the cases' speed bound: full acceleration stops there."""
    blind_time: float = 0.0
    """s, the ego's acceleration stays at its initial value (0) for this long: the oracle of a
    controller that sees the scene this much late.  0 is the physical limit; one control step
    (0.1 s) is the limit of a *reactive* controller in the cut-in cases, one that does not act
    before the cut-in moves: it starts its lateral motion from rest at t = 0, so that nothing
    shows it before the second sample.  (A causal controller may still act on the first step
    without knowing — brake for every slower car in the next lane; :mod:`mpc.causal_limit`
    gives what that can save.)"""
    lane_change_step: float = 0.1
    """s, grid of the lane change's start time."""
    lane_change_latest: float = 8.0
    """s, latest lane-change start considered (a later evasion no longer changes the outcome
    of a cut-in; the grid is 0, 0.2, …, 8 s)."""


@dataclass
class OracleResult:
    margin: F64
    """m, best achievable minimum longitudinal separation during lateral overlap."""
    option: NDArray[np.int16]
    """-1 no conflict, 0 keep the lane, 1 change lane."""
    lane_change_time: F64
    """s, start of the best lane change (NaN when keeping the lane is best)."""
    side: NDArray[np.int8]
    """Per scenario, bit i set: the best plan passes ahead of vehicle i."""
    keep_margin: F64
    """m, the best margin without a lane change (braking or passing in the lane)."""

    @property
    def avoidable(self) -> B:
        return np.asarray(self.margin >= 0)


@dataclass
class _Extremes:
    """Samples of the ego's two extremal longitudinal motions (braking, accelerating)."""

    lag_brake: list[F64] = field(default_factory=list)
    lag_accel: list[F64] = field(default_factory=list)


def _extremal_lags(v0: F64, plan: F64, n_steps: int, freq: float, p: OracleParams) -> _Extremes:
    """lag = v_plan·t − X_ego for full braking and for full acceleration from t = 0, with the
    simulator's exact kinematics (and the jerk bound, if any)."""
    dt = 1.0 / freq
    out = _Extremes()
    blind = round(p.blind_time * freq)
    for sign, extreme in ((-1.0, -p.max_decel), (+1.0, p.max_accel)):
        v = v0.copy()
        a = np.zeros_like(v0)
        lag = np.zeros_like(v0)
        lags = [lag.copy()]
        for k in range(n_steps):
            target = 0.0 if k < blind else extreme
            if k < blind:
                a = np.zeros_like(v0)
            elif p.max_jerk is None:
                a = np.full_like(v0, target)
            else:
                a = a + np.clip(target - a, -p.max_jerk * dt, p.max_jerk * dt)
            if sign > 0:
                a = np.minimum(a, np.maximum(p.max_speed - v, 0.0) / dt)
            moved = kinematics.displacement(NUMPY, v, a, dt)
            applied = kinematics.applied_accel(NUMPY, v, a, dt)
            v = kinematics.next_speed(NUMPY, v, a, dt)
            a = applied
            lag = lag + (plan * dt - moved)
            lags.append(lag.copy())
        if sign < 0:
            out.lag_brake = lags
        else:
            out.lag_accel = lags
    return out


def oracle(world: Any, p: OracleParams | None = None, use_lp: bool = True,
           enough: F64 | None = None) -> OracleResult:
    """The oracle for every scenario of a default-profile world (numeric backend).

    ``enough`` (m, per scenario): a caller that only needs to know whether the margin reaches
    a value skips a scenario's remaining LPs once a plan reaches it.  Where the returned margin
    is below ``enough`` it is exact, as without it; elsewhere it is the margin of a plan found,
    at least ``enough``, and ``option``, ``side``, ``lane_change_time`` are that plan's
    (``keep_margin`` likewise may be below the best in-lane margin).
    """
    p = p or OracleParams()
    freq, n_steps = world.freq, world.n_steps
    v0 = np.asarray(world.ego_speed0, dtype=np.float64)
    plan = np.broadcast_to(np.asarray(world.plan_speed, dtype=np.float64), v0.shape).copy()
    n = v0.shape[0]
    ext = _extremal_lags(v0, plan, n_steps, freq, p)
    shape_e = world.ego_shape
    others = world.others
    lanes = list(world.escape_lanes[:1])
    starts = [NEVER]
    if lanes:
        step = max(1, round(p.lane_change_step * freq))
        first = round(p.blind_time * freq)
        starts += list(range(first, int(p.lane_change_latest * freq) + 1, step))
    n_opt = len(starts)
    start_samples = np.array(starts, dtype=np.float64)
    inf = np.inf
    # Per option and vehicle: margins of "behind" (full braking) and "ahead" (full accel).
    behind = np.full((n_opt, len(others), n), inf)
    ahead = np.full((n_opt, len(others), n), inf)
    overlap_any = np.zeros((n_opt, len(others), n), dtype=bool)
    keep_paths = use_lp and len(others) > 1  # the LP of mixed choices needs the paths
    fronts: list[list[F64]] = []
    lats: list[list[F64]] = []
    for k in range(n_steps + 1):
        t = k / freq
        front_k = [np.broadcast_to(o.front(NUMPY, t), (n,)).astype(np.float64) for o in others]
        lat_k = [np.broadcast_to(o.lateral(NUMPY, t), (n,)).astype(np.float64) for o in others]
        if keep_paths:
            fronts.append(front_k)
            lats.append(lat_k)
        # The ego's lateral position per option, all options at once (axis 0; NEVER keeps
        # the lane: no progress, y = 0): one pass per sample and vehicle, not per option too.
        y_ego: Any = 0.0
        if lanes:
            y_ego = world.lateral_after(NUMPY, start_samples, k, lanes[0])[0][:, None]
        for i, o in enumerate(others):
            side = (shape_e.width + o.shape.width) / 2
            over = np.abs(lat_k[i] - y_ego) - side < 0
            if o.tested is not None:  # (contact with it does not count: no constraint)
                over = over & np.asarray(o.tested(NUMPY, t), dtype=bool)
            half = (shape_e.length + o.shape.length) / 2
            gap_b = front_k[i] + ext.lag_brake[k]
            gap_a = front_k[i] + ext.lag_accel[k]
            behind[:, i] = np.where(over, np.minimum(behind[:, i], gap_b), behind[:, i])
            ahead[:, i] = np.where(over, np.minimum(ahead[:, i], -gap_a - 2 * half),
                                   ahead[:, i])
            overlap_any[:, i] |= over
    # Uniform choices: behind every vehicle, or ahead of every vehicle.
    best = np.full(n, -inf)
    best_opt = np.full(n, -1, dtype=np.int16)
    best_start = np.full(n, NEVER)
    best_side = np.zeros(n, dtype=np.int8)
    conflict = overlap_any.any(axis=(0, 1))
    keep = np.full(n, -inf)
    for j, start in enumerate(starts):
        for side_bits, margins in ((0, behind[j].min(axis=0)),
                                   ((1 << len(others)) - 1, ahead[j].min(axis=0))):
            better = margins > best
            if start >= NEVER:
                keep = np.maximum(keep, margins)
            best = np.where(better, margins, best)
            best_opt = np.where(better, 0 if start >= NEVER else 1, best_opt)
            best_start = np.where(better, start, best_start)
            best_side = np.where(better, side_bits, best_side)
    if use_lp and len(others) > 1:
        for j, start in enumerate(starts):
            for bits in range(1, (1 << len(others)) - 1):
                sides = [(bits >> i) & 1 for i in range(len(others))]
                bound = np.min([np.where(s, ahead[j, i], behind[j, i])
                                for i, s in enumerate(sides)], axis=0)
                # (without a lane change, against the best in-lane margin: keep_margin is
                # exact too)
                todo = bound > (keep if start >= NEVER else best)
                if enough is not None:
                    todo &= best < enough
                todo = np.flatnonzero(todo)
                for s_idx in todo:
                    m = mixed_lp(world, int(s_idx), start, sides, fronts, lats, v0[s_idx],
                                 plan[s_idx], p)
                    if start >= NEVER:
                        keep[s_idx] = max(keep[s_idx], m)
                    if m > best[s_idx]:
                        best[s_idx] = m
                        best_opt[s_idx] = 0 if start >= NEVER else 1
                        best_start[s_idx] = start
                        best_side[s_idx] = bits
    best = np.where(conflict, best, inf)
    keep = np.where(overlap_any[0].any(axis=0), keep, inf)
    best_opt = np.where(conflict, best_opt, -1).astype(np.int16)
    lc_time = np.where((best_opt == 1) & conflict, best_start / freq, np.nan)
    return OracleResult(margin=best, option=best_opt, lane_change_time=lc_time,
                        side=best_side.astype(np.int8), keep_margin=keep)


def mixed_lp(world: Any, s_idx: int, start: float, sides: list[int], fronts: list[list[F64]],
             lats: list[list[F64]], v0: float, plan: float, p: OracleParams) -> float:
    """max m s.t. the ego stays behind (side 0) or ahead (side 1) of each vehicle by m on every
    sample where they overlap laterally; piecewise-constant accelerations, v >= 0."""
    freq = world.freq
    dt = 1.0 / freq
    shape_e = world.ego_shape
    lane = world.escape_lanes[0] if world.escape_lanes else 0
    rows: list[tuple[int, int, float]] = []  # (sample k, +1 upper / -1 lower, rhs)
    last = 0
    for k in range(len(fronts)):
        if start >= NEVER:
            y_ego = 0.0
        else:
            y_ego = float(world.lateral_after(NUMPY, np.float64(start), k, lane)[0])
        for i, o in enumerate(world.others):
            side = _of(s_idx, (shape_e.width + o.shape.width) / 2)
            if abs(lats[k][i][s_idx] - y_ego) - side >= 0:
                continue
            if o.tested is not None and not _of(s_idx, o.tested(NUMPY, k * dt)):
                continue
            half = _of(s_idx, (shape_e.length + o.shape.length) / 2)
            front = float(fronts[k][i][s_idx])
            # gap = front + lag, lag = plan·t − X (X: the ego's travelled distance).
            # behind: gap >= m  ⇔  X + m <= front + plan·t;
            # ahead: −gap − 2h >= m  ⇔  −X + m <= −front − 2 half − plan·t.
            offset = plan * k * dt
            if sides[i] == 0:
                rows.append((k, +1, front + offset))
            else:
                rows.append((k, -1, -front - 2 * half - offset))
            last = max(last, k)
    if not rows:
        return np.inf
    return _solve_lp(rows, max(last, 1), dt, v0, p, round(p.blind_time * freq))


def _of(s_idx: int, value: Any) -> float:
    """Scenario ``s_idx``'s value of a shape's number (per scenario in a recorded replay)."""
    return float(value if np.ndim(value) == 0 else np.asarray(value)[s_idx])


def _solve_lp(rows: list[tuple[int, int, float]], n_a: int, dt: float, v0: float,
              p: OracleParams, blind: int) -> float:
    """The LP of :func:`mixed_lp` in state form: variables a_0..a_{n-1}, then v_1..v_n,
    X_1..X_n (speed and travelled distance at the samples), then m.  Every row has at most
    four entries (a position is v0·t plus a dense sum of the accelerations: written in the
    accelerations alone the rows are dense, which HiGHS solves far more slowly than the sparse
    state form).
        v_{k+1} = v_k + a_k dt,   X_{k+1} = X_k + v_k dt + a_k dt²/2   (v_0 = v0, X_0 = 0),
    which is X_k = v0·k·dt + Σ_{j<k} dt² (k − j − 1/2) a_j, the simulator's piecewise-constant
    accelerations."""
    from scipy.optimize import linprog
    from scipy.sparse import coo_matrix

    n = n_a
    ia, iv, ix, im = 0, n, 2 * n, 3 * n  # column offsets (v_k at iv + k - 1, X_k at ix + k - 1)
    n_var = 3 * n + 1
    # Dynamics (equalities), row r for step k = r: v_{k+1} − v_k − a_k dt = 0 (v_0 = v0 moves
    # to the right-hand side), X_{k+1} − X_k − v_k dt − a_k dt²/2 = 0.
    er: list[int] = []
    ec: list[int] = []
    ev: list[float] = []
    b_eq = np.zeros(2 * n)
    for k in range(n):
        er += [k, k]
        ec += [iv + k, ia + k]
        ev += [1.0, -dt]
        r = n + k
        er += [r, r]
        ec += [ix + k, ia + k]
        ev += [1.0, -dt * dt / 2]
        if k == 0:
            b_eq[k] = v0
            b_eq[r] = v0 * dt
        else:
            er += [k, r, r]
            ec += [iv + k - 1, ix + k - 1, iv + k - 1]
            ev += [-1.0, -1.0, -dt]
    # Margin rows: sign·X_k + m <= rhs (X_0 = 0: a row at sample 0 bounds m alone).
    ur: list[int] = []
    uc: list[int] = []
    uv: list[float] = []
    b_ub: list[float] = []
    for r, (k, sign, rhs) in enumerate(rows):
        if k > 0:
            ur.append(r)
            uc.append(ix + k - 1)
            uv.append(float(sign))
        ur.append(r)
        uc.append(im)
        uv.append(1.0)
        b_ub.append(rhs)
    if p.max_jerk is not None:
        # |a_j − a_{j−1}| <= max_jerk·dt, a_{−1} = 0 (the ego starts unaccelerated).
        for direction in (+1.0, -1.0):
            for j in range(n):
                r = len(b_ub)
                ur.append(r)
                uc.append(ia + j)
                uv.append(direction)
                if j > 0:
                    ur.append(r)
                    uc.append(ia + j - 1)
                    uv.append(-direction)
                b_ub.append(p.max_jerk * dt)
    a_eq = coo_matrix((ev, (er, ec)), shape=(2 * n, n_var)).tocsr()
    a_ub = coo_matrix((uv, (ur, uc)), shape=(len(b_ub), n_var)).tocsr()
    cost = np.zeros(n_var)
    cost[im] = -1.0
    # Accelerations within [−b_max, a_max] (0 while blind), 0 <= v <= the speed cap.
    bounds = ([(0.0, 0.0)] * min(blind, n) + [(-p.max_decel, p.max_accel)] * (n - blind)
              + [(0.0, p.max_speed)] * n + [(None, None)] * n + [(None, None)])
    res = linprog(cost, A_ub=a_ub, b_ub=np.asarray(b_ub), A_eq=a_eq, b_eq=b_eq,
                  bounds=bounds, method="highs")
    if res.status == 2:  # infeasible: no control keeps both sides (margin unbounded below)
        return -np.inf
    if res.status != 0:
        raise RuntimeError(f"oracle LP failed: {res.message}")
    return float(res.x[-1])


def lp_margin(world: Any, index: int, p: OracleParams | None = None,
              start: float = NEVER, sides: list[int] | None = None) -> float:
    """The LP's margin for one scenario and one option (a cross-check of the fast path)."""
    p = p or OracleParams()
    fronts, lats = [], []
    n = np.asarray(world.ego_speed0).shape[0]
    for k in range(world.n_steps + 1):
        t = k / world.freq
        fronts.append([np.broadcast_to(o.front(NUMPY, t), (n,)) for o in world.others])
        lats.append([np.broadcast_to(o.lateral(NUMPY, t), (n,)) for o in world.others])
    v0 = float(np.asarray(world.ego_speed0)[index])
    plan = float(np.broadcast_to(np.asarray(world.plan_speed), (n,))[index])
    return mixed_lp(world, index, start, sides or [0] * len(world.others), fronts, lats, v0,
                    plan, p)
