"""The MPC's quadratic program for one option (keep the lane, pass, change lane), built once.

Decision vector z over N prediction steps of h_k seconds (k = 0..N; 0.1 s first, then 0.25 s):
positions x_k (m, from the ego's current position), speeds v_k (m/s), accelerations a_k
(m/s²), jerks u_k (m/s³, the input, k < N), one safety slack s (m) shared by every safety row
and one headway slack h (m) shared by the headway rows:

    minimise  Σ_k w_v (v_k − v_ref,k)² + w_a a_k² + Σ_k w_u u_k²
              + w_s s + w_s2 s² + w_h h + w_h2 h²
    s.t.      x_0 = 0, v_0 = v, a_0 = a                          (current state)
              a_{k+1} = a_k + h_k u_k,
              v_{k+1} = v_k + h_k a_{k+1},  x_{k+1} = x_k + h_k v_k + h_k²/2 a_{k+1}
              0 <= v_k <= v_max,  −b_max <= a_k <= a_max,  |u_k| <= j_max,  0 <= s <= s_max,
              h >= 0
              for each vehicle i predicted to overlap the ego's lane at step k, the rows
              (gap_ik = g_i + s_ik − x_k to a vehicle the ego stays behind, rear gap_ik =
              r_i + x_k − s_ik to one it stays ahead of; s_ik and v_i = v_ik are its
              predicted travel and speed at t_k, see mpc.prediction):
                behind it:  gap_ik >= d_min + T_ttc (v_k − v_i) − s             (row 0, TTC)
                            gap_ik >= d_min + T_ttc (v_k − v_i) + T_h v_k − h   (row 1, headway)
                            gap_ik >= d_min − s                                 (row 2)
                ahead of it:  rear gap_ik >= d_min + T_ttc (v_i − v_k) − s      (row 3, TTC)
                              rear gap_ik >= d_min − s                          (row 4)
              (the d_min rows keep an opening vehicle from licensing an overlap: the TTC row
              alone falls below d_min, even below 0, when the gap opens fast)

The dynamics are the simulator's: the acceleration a_{k+1} that the jerk reaches is held over
step k, as the world holds the planner's command over a control step (the planner applies
a_1).  A ramp within the step (constant jerk) would predict the first step's braking half a
step late: at a closing speed of 30 m/s that is more than a metre of predicted collision the
world never has, enough to give up an option that would have saved the scenario.

The rows' coefficients are fixed; a row is switched off by an infinite bound, so the matrix A
never changes: a decision only updates vectors (q, l, u) through OSQP's ``update`` and
warm-starts from the scenario's previous solution of the same option.

Two solves per option are available.  The **comfort QP** confines the safety slack to
[0, s_max] (s_max a tolerance: the rows are then hard) and trades the headway against comfort.
The **feasibility QP** minimises the safety slack itself (with the comfort terms faint, to
break ties): the least slack of an option whose rows bound the ego from both sides (behind one
vehicle, ahead of another).  When an option's rows bound the ego from one side only, its least
slack is known in closed form instead (:func:`extremal`, :func:`row_values`), so the planner
does not need a QP to learn that an option needs slack: a heavy penalty in one QP would make
ADMM crawl, which is what this split avoids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import osqp
import scipy.sparse as sp
from numpy.typing import NDArray

from mpc.params import MPCParams

F64 = NDArray[np.float64]

SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)

FEASIBILITY_WEIGHT = 1.0e-3
"""ε, weight of the comfort terms in the feasibility QP (min s + ε·comfort)."""

MARGIN_LIMIT = 50.0
"""m, the largest margin (negative slack) the feasibility QP looks for."""

ROWS = 5
"""Gap rows per vehicle slot and step (see the module docstring)."""
BEHIND_ROWS = (0, 2)
"""Safety rows that bound the ego's position from above (it stays behind a vehicle)."""
AHEAD_ROWS = (3, 4)
"""Safety rows that bound the ego's position from below (it stays ahead of a vehicle)."""
HEADWAY_ROW = 1


def row_coefficients(p: MPCParams) -> tuple[F64, F64]:
    """Coefficients of x_k and v_k in the five gap rows."""
    t, th = p.ttc, p.time_headway
    return (np.array([-1.0, -1.0, -1.0, 1.0, 1.0]),
            np.array([-t, -(t + th), 0.0, t, 0.0]))


@dataclass(frozen=True)
class Layout:
    """Indices of the decision vector and of the constraint rows."""

    steps: int
    vehicles: int

    @property
    def n(self) -> int:
        return 3 * (self.steps + 1) + self.steps + 2

    def x(self, k: int) -> int:
        return k

    def v(self, k: int) -> int:
        return self.steps + 1 + k

    def a(self, k: int) -> int:
        return 2 * (self.steps + 1) + k

    def u(self, k: int) -> int:
        return 3 * (self.steps + 1) + k

    @property
    def s(self) -> int:
        return 3 * (self.steps + 1) + self.steps

    @property
    def h(self) -> int:
        return self.s + 1

    @property
    def slack_row(self) -> int:
        # 3 initial, 3N dynamics, N speed, N acceleration, N jerk, then the two slack rows
        return 3 + 6 * self.steps

    @property
    def first_gap_row(self) -> int:
        return self.slack_row + 2

    def gap_row(self, i: int, k: int) -> int:
        """First row of vehicle slot i at step k (1..N)."""
        return self.first_gap_row + ROWS * (i * self.steps + (k - 1))

    @property
    def m(self) -> int:
        return self.first_gap_row + ROWS * self.vehicles * self.steps


def matrices(p: MPCParams, layout: Layout) -> tuple[Any, Any, F64, F64, F64]:
    """P, A (sparse), q, l, u with every gap row off and a zero state (updated per step)."""
    n, N = layout.n, layout.steps
    lengths = p.step_lengths()
    P = np.zeros(n)
    for k in range(1, N + 1):
        P[layout.v(k)] = 2 * p.w_speed
        P[layout.a(k)] = 2 * p.w_accel
    for k in range(N):
        P[layout.u(k)] = 2 * p.w_jerk
    P[layout.s] = 2 * p.w_slack_quadratic
    P[layout.h] = 2 * p.w_headway_quadratic
    q = np.zeros(n)
    q[layout.s] = p.w_slack
    q[layout.h] = p.w_headway
    rows: list[int] = []
    cols: list[int] = []
    vals: list[float] = []
    lo: list[float] = []
    hi: list[float] = []

    def row(entries: dict[int, float], low: float, high: float) -> None:
        r = len(lo)
        for c, val in entries.items():
            rows.append(r)
            cols.append(c)
            vals.append(val)
        lo.append(low)
        hi.append(high)

    row({layout.x(0): 1.0}, 0.0, 0.0)
    row({layout.v(0): 1.0}, 0.0, 0.0)
    row({layout.a(0): 1.0}, 0.0, 0.0)
    for k in range(N):
        h = lengths[k]
        # a_{k+1} = a_k + h·u_k held over the step (the simulator's semantics)
        row({layout.x(k + 1): 1.0, layout.x(k): -1.0, layout.v(k): -h, layout.a(k): -h * h / 2,
             layout.u(k): -h**3 / 2}, 0.0, 0.0)
        row({layout.v(k + 1): 1.0, layout.v(k): -1.0, layout.a(k): -h, layout.u(k): -h * h},
            0.0, 0.0)
        row({layout.a(k + 1): 1.0, layout.a(k): -1.0, layout.u(k): -h}, 0.0, 0.0)
    for k in range(1, N + 1):
        row({layout.v(k): 1.0}, 0.0, p.max_speed)
    for k in range(1, N + 1):
        row({layout.a(k): 1.0}, -p.max_decel, p.max_accel)
    for k in range(N):
        row({layout.u(k): 1.0}, -p.max_jerk, p.max_jerk)
    row({layout.s: 1.0}, 0.0, np.inf)
    row({layout.h: 1.0}, 0.0, np.inf)
    assert len(lo) == layout.first_gap_row
    cx, cv = row_coefficients(p)
    slack_of = [layout.s, layout.h, layout.s, layout.s, layout.s]
    for _ in range(layout.vehicles):
        for k in range(1, N + 1):
            for r in range(ROWS):
                entries = {layout.x(k): cx[r], slack_of[r]: 1.0}
                if cv[r] != 0:
                    entries[layout.v(k)] = cv[r]
                row(entries, -np.inf, np.inf)
    A = sp.csc_matrix((vals, (rows, cols)), shape=(len(lo), n))
    return sp.diags(P).tocsc(), A, q, np.array(lo), np.array(hi)


@dataclass
class Prediction:
    """What one option's QP needs at one decision: current state and the gap-row bounds."""

    speed: float
    accel: float
    speed_ref: float | F64
    """m/s, the speed reference v_ref (one value, or one per predicted step 1..N)."""
    lower: F64
    """Lower bounds of the gap rows (−inf: row off), in :class:`Layout` row order."""


class CachedQP:
    """The QP for a number of vehicle slots, set up once; each solve updates vectors and
    warm-starts."""

    def __init__(self, p: MPCParams, vehicles: int) -> None:
        self.p = p
        self.layout = Layout(p.steps, vehicles)
        P, A, q, lo, hi = matrices(p, self.layout)
        self.q0, self.l0, self.u0 = q, lo, hi
        # Two solvers, each factorised once: the comfort QP and the feasibility QP (whose
        # comfort terms, faint, keep P positive definite and break ties).
        settings = dict(verbose=False, warm_starting=True, polishing=p.polish,
                        eps_abs=p.eps, eps_rel=p.eps, max_iter=p.max_iter,
                        check_termination=p.check_termination)
        self.comfort = osqp.OSQP()
        self.comfort.setup(P, q, A, lo, hi, **settings)
        self.feasibility = osqp.OSQP()
        self.feasibility.setup((P * FEASIBILITY_WEIGHT).tocsc(), q, A, lo, hi, **settings)

    def vectors(self, pred: Prediction) -> tuple[F64, F64, F64]:
        lay = self.layout
        q = self.q0.copy()
        q[lay.v(1): lay.v(lay.steps) + 1] = -2 * self.p.w_speed * pred.speed_ref
        lo, hi = self.l0.copy(), self.u0.copy()
        lo[1] = hi[1] = pred.speed
        lo[2] = hi[2] = pred.accel
        lo[lay.first_gap_row:] = pred.lower
        return q, lo, hi

    def solve(self, pred: Prediction, warm: tuple[F64, F64] | None,
              slack_max: float = np.inf, feasibility: bool = False) -> Any:
        """One OSQP solve: the comfort QP with the safety slack at most ``slack_max``, or the
        feasibility QP (minimise the safety slack)."""
        q, lo, hi = self.vectors(pred)
        lay = self.layout
        hi[lay.slack_row] = slack_max
        if feasibility:
            # A negative slack is a margin: the feasibility QP maximises it (bounded, so that
            # an option whose rows are far from binding stays a bounded problem).
            lo[lay.slack_row] = -MARGIN_LIMIT
            # min s + ε·comfort: the comfort terms only break ties (all of them scaled, the
            # linear part of the speed term included, so that it still pulls toward v_ref).
            q = FEASIBILITY_WEIGHT * q
            q[lay.s] = 1.0
        solver = self.feasibility if feasibility else self.comfort
        solver.update(q=q, l=lo, u=hi)
        if warm is not None:
            solver.warm_start(x=warm[0], y=warm[1])
        result = solver.solve(raise_error=False)  # status checked by the caller
        return result


@dataclass
class Extremal:
    """The extremal longitudinal motion from the current state on the prediction grid:
    full braking (sign −1) or full acceleration (+1), jerk-limited, stopping at v = 0 and
    holding v_max.  Arrays (scenarios, N + 1)."""

    x: F64
    v: F64
    a: F64
    first_accel: F64
    """m/s², the acceleration it applies over the first control step."""


def extremal(p: MPCParams, speed: F64, accel: F64, sign: float, control_period: float
             ) -> Extremal:
    """Full braking minimises x_k and v_k at every k at once (full acceleration maximises
    them), so it is the least-slack plan of an option whose rows all bound the ego from one
    side.  Vectorised in closed form on the prediction grid: the acceleration moves toward
    its limit at the jerk bound, a_k = limit − d·max(D − j t_k, 0) (D = |limit − a_0|,
    d its direction), and a_{k+1} is held over step k (the QP's and the simulator's
    dynamics); a stop (or v_max) inside a step ends the motion there with the position it
    reaches (exact for a constant acceleration)."""
    limit = -p.max_decel if sign < 0 else p.max_accel
    h = np.asarray(p.step_lengths())
    t = np.concatenate([[0.0], np.cumsum(h)])
    distance = limit - accel[:, None]
    a = limit - np.sign(distance) * np.maximum(np.abs(distance) - p.max_jerk * t, 0.0)
    dv = h * a[:, 1:]
    v = np.concatenate([speed[:, None], speed[:, None] + np.cumsum(dv, axis=1)], axis=1)
    dx = h * v[:, :-1] + h * h * a[:, 1:] / 2
    x = np.concatenate([np.zeros((speed.shape[0], 1)), np.cumsum(dx, axis=1)], axis=1)
    if sign < 0:
        ended = v[:, 1:] < 0  # once below 0 it stays (the acceleration is then negative)
        end_v = 0.0
    else:
        ended = v[:, 1:] > p.max_speed
        end_v = p.max_speed
    if ended.any():
        rows = np.flatnonzero(ended.any(axis=1))
        first = np.argmax(ended[rows], axis=1)  # the step in which the speed reaches end_v
        v_before, v_after = v[rows, first], v[rows, first + 1]
        frac = np.clip((v_before - end_v) / np.where(v_before != v_after,
                                                     v_before - v_after, 1.0), 0.0, 1.0)
        x_end = x[rows, first] + h[first] * frac * (v_before + end_v) / 2
        later = np.arange(1, t.shape[0])[None, :] > first[:, None]
        # after the step: standing (or cruising at v_max) from the end of that step
        cruise = end_v * (t[None, 1:] - t[first + 1][:, None]) + x_end[:, None] \
            + end_v * h[first][:, None] * (1 - frac[:, None])
        x[rows, 1:] = np.where(later, cruise, x[rows, 1:])
        x[rows, first + 1] = x_end + end_v * h[first] * (1 - frac)
        v[rows, 1:] = np.where(later | (np.arange(1, t.shape[0])[None, :] == first[:, None]
                                        + 1), end_v, v[rows, 1:])
    if sign > 0:
        # From a strong braking at low speed the speed may touch 0 before the acceleration
        # turns: the vehicle waits at rest.  Approximated (positions never decrease), which
        # under-estimates how far it gets: cautious for an option that must get ahead.
        v = np.maximum(v, 0.0)
        x = np.maximum.accumulate(x, axis=1)
    step = np.clip(limit - accel, -p.max_jerk * control_period, p.max_jerk * control_period)
    return Extremal(x=x, v=v, a=a, first_accel=accel + step)


def row_values(p: MPCParams, ext: Extremal) -> F64:
    """The gap rows' left-hand sides (slack excluded) along an extremal motion:
    (scenarios, N, ROWS), samples 1..N."""
    cx, cv = row_coefficients(p)
    return ext.x[:, 1:, None] * cx + ext.v[:, 1:, None] * cv
