"""MPC: the optimal counterpart to RBA, choosing between braking and a lane change.

At every control step, for each option — keep the lane behind the vehicles ahead (KEEP), keep
it passing ahead of the vehicles ahead that are not yet in it or that the ego is already
alongside (PASS), and change lane (CHANGE, where the case has an escape lane and no lane
change has started; LATER, the same started 0 to 2 s later, behind the faster vehicles
approaching from behind in the target lane, and either behind the vehicles ahead or ahead
of the slower ones not in the ego's lane, passed first) — one QP (:mod:`mpc.qp`) plans jerk over a
5 s horizon under speed, acceleration and jerk bounds, the TTC/distance rows and a
time-headway row for every vehicle predicted to occupy the ego's (predicted) lane, and
rows that keep vehicles behind the ego (those approaching from behind in the target lane)
behind it.

Choice (``decide``):

1. Every option's least safety slack s* (d_min and TTC rows; the headway is only a cost).
   For an option whose rows bound the ego from one side (behind everything, or ahead of
   everything) s* is known in closed form: full braking (or full acceleration) minimises
   every row's violation at once.  Otherwise a feasibility QP gives it.
2. If some option has s* = 0 (below the tolerance), each such option's comfort QP is solved
   with the safety rows hard, and the cheapest plan is taken (lane-change cost, and a cost
   for switching away from the last option, added).  Each plan tracks the plan speed capped
   by the speed of the vehicle it follows (plus ``close_up_rate`` times its gap beyond the
   headway: ACC's constant-time-gap law), from now until that vehicle leaves the ego's
   predicted path, and reached at ``comfort_decel``, so that it settles at the headway
   behind a slower car and slows early, gently, for a car drifting in; the options are
   compared on their speed against the plan speed itself (what a lane change gains).
   Where passing is the cheapest and a lane change keeps its margins too, the pass must
   also keep them with its rows held at the samples around every overlap, as the lane
   change's always are, or it yields (``pass_held_between_samples``).
   2b. If none has, and a lane change can be started: the earliest LATER lane change whose
   s* is 0 (delays 0, 0.1, …, 2 s; a delay of 0 starts it now, behind the vehicles it lets
   pass, which the rest of that lane change then keeps to): first those that stay behind the
   vehicles ahead in the target lane, then those that pass the slower ones first and move
   over in front of them (``lane_change_ahead``).
3. Otherwise every option violates the margins: the planner picks the option with the least
   *collision* slack (the same rows with d_min = 0, no TTC, no lateral margin — as the
   oracle judges; a lane change only if it is predicted collision-free) and follows that
   option's least-slack plan (full braking behind, full acceleration ahead, the feasibility
   QP's plan when mixed): when margins are violated, it recovers them as fast as it can.
   The LATER lane change with the least collision slack competes where a lane change can
   be started.
4. Hedge: if every option collides under the cautious prediction below and no lane change
   can be started (none in the case, or one under way), the lateral prediction is redone
   with lower lateral-speed caps (``hedge_lateral_speeds``), the futures from the worst to
   the mildest, and the first under which an option avoids the collision is acted on as
   in 3.  Where under that cap no vehicle comes into a saving option's path at all, any
   action is safe in that future: the planner acts for the mildest future that still has a
   collision (the cap before), as in 3 — neither a comfort plan nor a full-braking default
   that would give away the futures that can be saved.  While a cut-in's lateral speed
   builds up its final value cannot be known; planning only for the future in which the
   collision is certain gives away those in which it can be avoided.

The planner applies the acceleration its plan reaches after one control step.

Prediction (documented choice, beside the issue's constant velocity): other vehicles keep
their longitudinal speed, except that a deceleration observed over the last step continues
until standstill (a braking car predicted at constant speed is seen to stop ever later, and
the braking comes too late); laterally, a lateral acceleration observed over the last step is
predicted to continue up to a lateral speed of ``other_lateral_speed`` (2 m/s), then constant
lateral speed, until the vehicle reaches the lane centre it is heading to.  A lateral
manoeuvre that has just begun would otherwise be taken for a slow drift and the cut-in seen
a second late; capping at a fixed lateral speed keeps the prediction consistent from step to
step (the cautious case does not keep getting worse while the vehicle speeds up).  The ego's own
lateral motion is its minimum-jerk lane change (the world's, continued when under way).

Every solve's status is checked: options whose solve did not finish ("solved") are dropped;
if none is left and a solve failed where the margins were satisfiable (or the least-slack QP
failed), the planner falls back to maximum braking ("fallback"), counted in
:attr:`MPC.telemetry`.  Numeric backend only (a QP is not an ops expression): the MPC is
verified as a black box (falsification yes, interval certification no).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np
from numpy.typing import NDArray

from models.base import LANE_WIDTH, DirectController, EgoObs, ReactionParams, TargetObs
from models.lane_change import progress
from models.ops import NUMPY, Bool, Ops, Value
from models.profile import Profile
from mpc.params import MPCParams
from mpc.qp import (
    AHEAD_ROWS,
    BEHIND_ROWS,
    ROWS,
    SOLVED,
    CachedQP,
    Extremal,
    Prediction,
    extremal,
    row_values,
)

F64 = NDArray[np.float64]
B = NDArray[np.bool_]
KEEP, PASS, CHANGE, LATER = 0, 1, 2, 3
OPTION_NAMES = ("keep", "pass", "change", "change later")
FALLBACK = -2
"""Telemetry's option code of a fallback decision (maximum braking)."""


@dataclass
class PlanRecord:
    """One decision of scenario 0 (recorded on request, for plots)."""

    step: int
    option: int
    times: F64
    positions: F64
    """m, planned positions relative to the ego's position at the decision."""
    speeds: F64


@dataclass
class Telemetry:
    """Per-decision timings and solver counts (instrumentation; no effect on decisions)."""

    decision_seconds: list[float] = field(default_factory=list)
    """Per scenario and control step: the QP solves of that scenario plus its share of the
    vectorised prediction (batch size 1: the whole decision)."""
    iterations: list[int] = field(default_factory=list)
    solves: int = 0
    failed_solves: int = 0
    fallbacks: int = 0
    skipped: int = 0
    """Decisions taken without a QP: nothing predicted in the ego's lane and the ego on its
    plan (the QP's optimum is then known: keep cruising)."""
    hedged: int = 0
    """Decisions taken on a lower lateral-speed cap (``MPCParams.hedge_lateral_speeds``)."""
    delayed: int = 0
    """Decisions for option LATER (``MPCParams.later_lane_changes``): waiting for a later
    lane change, or starting one now behind the vehicles it lets pass."""
    closed_form: int = 0
    """Decisions whose plan is the closed-form least-slack plan (margins violated)."""
    record: bool = False
    """Record scenario 0's plans (:attr:`plans`)."""
    plans: list[PlanRecord] = field(default_factory=list)
    steps: int = 0


@dataclass
class _Options:
    """Gap-row bounds of every option, (scenarios, vehicles, N, ROWS), and which exist."""

    lower: dict[int, F64]
    bare: dict[int, F64]
    available: dict[int, B]
    active: B
    """Scenarios with any row of KEEP on."""
    lead_speed: dict[int, F64]
    """m/s, (scenarios, N): the cap of the option's speed reference at each predicted step,
    the lowest follow speed (speed plus ``close_up_rate`` times the gap beyond the headway)
    of the vehicles it keeps the ego behind (+inf: none)."""
    overtaking: B
    """(scenarios, vehicles): the faster vehicles approaching from behind in the target lane,
    which a later lane change started now lets pass."""


@dataclass
class _Predicted:
    """One other vehicle's observation and predicted motion, per scenario ((scenarios, 1) or
    (scenarios, N) over the samples 1..N)."""

    visible: B
    gap: F64
    """m, bumper gap now (negative: alongside or behind)."""
    ahead: B
    """Its centre ahead of the ego's."""
    speed: F64
    """m/s, now."""
    lateral: F64
    """m, lateral position now (scenarios,)."""
    moved: F64
    """m, its travel from now to t_k."""
    v: F64
    """m/s, its speed at t_k."""
    path: F64
    """m, its lateral position at t_k."""
    side: float
    """m, the lateral distance below which it and the ego overlap."""
    half: float
    """m, half the sum of the two lengths."""


Slacks = dict[int, tuple[F64, B, B]]
"""Per option: its least slack, whether exact, whether full braking attains it (least_slack)."""
LaterRungs = Callable[[int], tuple[_Options, Slacks, Slacks]]
"""Index into ``later_lane_changes`` → that later lane change (option LATER), its slacks with
margins and without (MPC._later)."""


@dataclass
class MPC(DirectController):
    name: ClassVar[str] = "MPC"
    direct: ClassVar[bool] = True
    numeric_only: ClassVar[bool] = True
    profiles: ClassVar[tuple[str, ...]] = ("default",)
    params: MPCParams = field(default_factory=MPCParams)
    control_period: float = 0.1
    """s, the simulator's step (set by the controller): the planner applies the acceleration
    its plan reaches after one step."""
    telemetry: Telemetry = field(default_factory=Telemetry)
    _qps: dict[int, CachedQP] = field(default_factory=dict, repr=False)
    _t: F64 = field(init=False, repr=False)
    """s, the prediction's sample times 1..N (the parameters are frozen)."""

    def __post_init__(self) -> None:
        self._t = np.asarray(self.params.times())

    @property
    def reaction(self) -> ReactionParams:
        p = self.params
        return ReactionParams(0.0, 0.0, p.max_jerk, p.max_decel)

    @property
    def changes_lanes(self) -> bool:
        return True

    def qp(self, vehicles: int) -> CachedQP:
        """The QP for ``vehicles`` other vehicles; every option only changes its vectors."""
        if vehicles not in self._qps:
            self._qps[vehicles] = CachedQP(self.params, vehicles)
        return self._qps[vehicles]

    # -- prediction ---------------------------------------------------------------------------
    def _times(self) -> F64:
        return self._t

    def other_lateral(self, y: F64, vy: F64, ay: F64, cap_speed: float | None = None) -> F64:
        """Predicted lateral positions (scenarios, N): the observed lateral acceleration ay
        while it speeds the vehicle up sideways, until ``other_lateral_speed`` (or the
        current lateral speed, if faster), then constant lateral speed, until the lane centre
        the vehicle is heading to."""
        t = self._times()[None, :]
        y, vy, ay = y[:, None], vy[:, None], ay[:, None]
        direction = np.where(vy != 0, vy, ay)
        speeding_up = ay * direction > 0
        ay = np.where(speeding_up, ay, 0.0)
        cap = np.maximum(np.abs(vy), self.params.other_lateral_speed if cap_speed is None
                         else cap_speed)
        duration = np.where(speeding_up, (cap - np.abs(vy)) / np.maximum(np.abs(ay), 1e-9), 0.0)
        tau = np.minimum(t, duration)
        path = y + vy * t + ay * tau * (t - tau / 2)
        nearest = y / LANE_WIDTH
        target = np.where(direction < 0, np.floor(nearest + 1e-9), np.ceil(nearest - 1e-9))
        target = np.where(np.abs(target - nearest) < 1e-9, target + np.sign(direction), target)
        target_y = target * LANE_WIDTH
        path = np.clip(path, np.minimum(y, target_y), np.maximum(y, target_y))
        return np.where(direction == 0, y, path)

    def ego_lateral(self, ego: EgoObs, n: int, lane: int, change: bool, delay: float = 0.0
                    ) -> F64:
        """Predicted ego lateral positions (scenarios, N): its lane change (started in
        ``delay`` s when ``change``, else the one under way), or its current lateral
        position."""
        t = self._times()[None, :]
        m = self.params.maneuver
        y_now = np.broadcast_to(np.asarray(ego.lateral, dtype=np.float64), (n,))[:, None]
        if not lane:
            return np.broadcast_to(y_now, (n, t.shape[1]))
        if change:
            return np.broadcast_to(lane * m.lateral_distance
                                   * progress(NUMPY, (t - delay) / m.duration), (n, t.shape[1]))
        elapsed = ego.lane_change_elapsed
        if elapsed is None:
            return np.broadcast_to(y_now, (n, t.shape[1]))
        e = np.broadcast_to(np.asarray(elapsed, dtype=np.float64), (n,))[:, None]
        under_way = lane * m.lateral_distance * progress(NUMPY, (e + t) / m.duration)
        return np.where(e >= 0, under_way, y_now)

    def predict(self, ego: EgoObs, targets: list[TargetObs], n: int, lateral_accel: F64,
                braking: F64, lateral_cap: float | None = None) -> list[_Predicted]:
        """Every other vehicle's predicted motion (vectorised over scenarios); the observed
        rates ``lateral_accel`` and ``braking`` (scenarios, vehicles), m/s²."""
        t = self._times()[None, :]

        def arr(x: Any) -> F64:
            return np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))

        out = []
        for i, tg in enumerate(targets):
            g, cd, v_now = arr(tg.gap)[:, None], arr(tg.centre_distance), arr(tg.speed)[:, None]
            # Longitudinally: an observed deceleration continues until standstill, else the
            # speed is held.  (With constant speed only, a car braking at 9 m/s² was seen
            # to stop ever later, the planner built up its braking over 1.3 s and hit it
            # from 12 m; with its braking predicted, it brakes at once and stops d_min behind it.)
            b_i = braking[:, i:i + 1]
            t_stop = np.where(b_i > 0, v_now / np.maximum(b_i, 1e-9), np.inf)
            tau = np.minimum(t, t_stop)
            out.append(_Predicted(
                visible=np.broadcast_to(np.asarray(tg.visible, dtype=bool), (n,)),
                gap=g, ahead=(cd > 0)[:, None], speed=v_now, lateral=arr(tg.lateral),
                moved=v_now * tau - b_i * tau * tau / 2,
                v=np.maximum(v_now - b_i * t, 0.0),
                path=self.other_lateral(arr(tg.lateral), arr(tg.lateral_speed),
                                        lateral_accel[:, i], lateral_cap),
                side=(ego.shape.width + tg.shape.width) / 2,
                half=(ego.shape.length + tg.shape.length) / 2))
        return out

    def options(self, ego: EgoObs, targets: list[TargetObs], n: int, lane: int,
                lateral_accel: F64, braking: F64, lateral_cap: float | None = None,
                change_delay: float | None = None, let_pass: B | None = None,
                predicted: list[_Predicted] | None = None, pass_slower: bool = False,
                pass_between_samples: bool = False) -> _Options:
        """Every option's gap-row bounds for every scenario (vectorised); ``lateral_accel``
        and ``braking`` (scenarios, vehicles) are the observed rates (m/s²).  With a
        ``change_delay`` (s), CHANGE is the lane change started that much later (0: now)
        behind the faster vehicles approaching from behind in the target lane (it lets them
        pass), and the other options are left out (no rows); with ``pass_slower``, it goes in
        ahead of the vehicles ahead that are slower than the ego and not in its lane (it
        passes them first), else behind them.  ``let_pass`` (scenarios, vehicles): the
        vehicles the lane change under way went in behind (it let them pass), which KEEP and
        PASS let pass too.  ``predicted``: :meth:`predict`'s result for these arguments, if at
        hand.  With ``pass_between_samples``, PASS's rows hold at the samples on either side
        of an overlap too, as CHANGE's always do (see :meth:`_feasible`)."""
        p = self.params
        if predicted is None:
            predicted = self.predict(ego, targets, n, lateral_accel, braking, lateral_cap)
        N = p.steps
        V = len(targets)
        y_now = np.broadcast_to(np.asarray(ego.lateral, dtype=np.float64), (n,))
        y_keep = self.ego_lateral(ego, n, lane, change=False)
        later = change_delay is not None
        y_change = (self.ego_lateral(ego, n, lane, change=True, delay=change_delay or 0.0)
                    if lane else y_keep)
        target_y = lane * p.maneuver.lateral_distance
        let_pass = np.zeros((n, V), dtype=bool) if let_pass is None else let_pass
        overtaking_all = np.zeros((n, V), dtype=bool)
        ego_speed = np.broadcast_to(np.asarray(ego.speed, dtype=np.float64), (n,))[:, None]
        changing = np.broadcast_to(np.asarray(ego.changing_lane, dtype=bool), (n,))
        lower = {o: np.full((n, V, N, ROWS), -np.inf) for o in (KEEP, PASS, CHANGE)}
        bare = {o: np.full((n, V, N, ROWS), -np.inf) for o in (KEEP, PASS, CHANGE)}
        passable = np.zeros(n, dtype=bool)
        lead = {o: np.full((n, N), np.inf) for o in (KEEP, PASS, CHANGE)}
        for i, pr in enumerate(predicted):
            visible, g, v_now, moved, v_i, path = (pr.visible, pr.gap, pr.speed, pr.moved, pr.v,
                                                   pr.path)
            side, half, ahead = pr.side, pr.half, pr.ahead
            in_lane_now = (np.abs(pr.lateral - y_now) < side + p.lateral_margin)[:, None]
            lateral_keep = np.abs(path - y_keep)
            lateral_change = np.abs(path - y_change)
            over_keep = (lateral_keep < side + p.lateral_margin) & visible[:, None]
            # Passable: ahead and not yet in the lane — or already alongside (the ego's front
            # past its rear), where passing is the only way on that does not brake into it.
            passable_i = ahead & (~in_lane_now | (g < 0)) & over_keep.any(axis=1, keepdims=True)
            passable |= passable_i[:, 0]
            # Stay behind it: gap = g + moved − x;  stay ahead: rear gap = rear + x − moved.
            rear = -g - 2 * half
            # The speed it is followed at (ACC's constant-time-gap law: its speed plus a share
            # of the gap beyond the headway, so that a far vehicle is still closed up on).
            follow = v_i + p.close_up_rate * np.maximum(g - p.d_min - p.time_headway * v_i, 0.0)
            # A later lane change goes in behind a faster vehicle approaching from behind in
            # the target lane.
            from_behind = (~ahead & visible[:, None]
                           & (np.abs(pr.lateral - target_y) < LANE_WIDTH / 2)[:, None])
            overtaking = from_behind & (v_now > ego_speed)
            overtaking_all[:, i] = overtaking[:, 0]
            # (under way: those it let pass when it started, whatever the speeds now — the ego
            # may have slowed to its speed — and no other: a slower car it passed first
            # stays behind it)
            behind_it = from_behind & let_pass[:, i:i + 1]
            # A later lane change that passes the slower vehicles ahead first goes in ahead
            # of them: those not in the ego's lane now (a slow car in the target lane, a slow
            # cut-in still moving in).  A slower car ahead in the ego's lane stays ahead: the
            # ego overlaps it until it has left its lane, and rows to be ahead of it then
            # blocked every such lane change.
            passed = (ahead & ~in_lane_now & (v_now < ego_speed) if pass_slower
                      else np.zeros_like(ahead))
            kinds = ((KEEP, lateral_keep, ~ahead & ~behind_it),
                     (PASS, lateral_keep, (~ahead & ~behind_it) | passable_i),
                     (CHANGE, lateral_change,
                      (~ahead & ~(overtaking if later else behind_it)) | passed))
            # (CHANGE has no rows without a lane to change to: it is not available there.)
            for opt, lat, be_ahead in (kinds[2:] if later else (kinds if lane else kinds[:2])):
                for rows, d_min, margin, with_ttc in ((lower[opt], p.d_min, p.lateral_margin,
                                                       True),
                                                      (bare[opt], 0.0, 0.0, False)):
                    over = (lat < side + margin) & visible[:, None]
                    if opt == CHANGE or (pass_between_samples and opt == PASS):
                        # The ego enters (and leaves) the other lane between two samples:
                        # the rows hold at the samples on either side too.  (A car passing
                        # the ego was clear of it at the samples, 0.25 s apart, while the
                        # ego was already beside it in between: a side impact.)  PASS
                        # too where it competes with a lane change: a cut-in moves in
                        # between two samples as well (see _feasible).
                        sampled = over
                        over = sampled.copy()
                        over[:, :-1] |= sampled[:, 1:]
                        over[:, 1:] |= sampled[:, :-1]
                    behind_on = over & ~be_ahead
                    ahead_on = over & be_ahead
                    blk = rows[:, i]
                    if with_ttc:
                        # From now until the last step it is predicted in the path (not
                        # only from its entry: planning for full speed until a drifting car
                        # enters and braking hard then was the optimum, 7 m/s² spikes).
                        until_out = np.flip(np.logical_or.accumulate(np.flip(behind_on, axis=1),
                                                                     axis=1), axis=1)
                        lead[opt] = np.minimum(lead[opt], np.where(until_out, follow, np.inf))
                        blk[..., 0] = np.where(behind_on, d_min - g - moved - p.ttc * v_i,
                                               -np.inf)
                        blk[..., 1] = blk[..., 0]
                        blk[..., 3] = np.where(ahead_on, d_min + p.ttc * v_i - rear + moved,
                                               -np.inf)
                    blk[..., 2] = np.where(behind_on, d_min - g - moved, -np.inf)
                    blk[..., 4] = np.where(ahead_on, d_min - rear + moved, -np.inf)
        available = {KEEP: np.ones(n, dtype=bool), PASS: passable,
                     CHANGE: (~changing if lane else np.zeros(n, dtype=bool))}
        active = np.isfinite(lower[KEEP]).any(axis=(1, 2, 3))
        return _Options(lower=lower, bare=bare, available=available, active=active,
                        lead_speed=lead, overtaking=overtaking_all)

    # -- decision -----------------------------------------------------------------------------
    @staticmethod
    def least_slack(lower: F64, brake_rows: F64, accel_rows: F64, tolerance: float
                    ) -> tuple[F64, B, B]:
        """(s*, exact, brake): an option's least *signed* safety slack per scenario (negative:
        the margin every row can keep; −inf: no row).  Exact where its rows bound the ego from
        one side (``brake``: from above, so full braking attains it; else full acceleration);
        where they bound it from both sides, the better extremal motion's value, an upper
        bound (``exact`` then only says whether it proves the option feasible)."""
        behind = np.isfinite(lower[..., list(BEHIND_ROWS)]).any(axis=(1, 2, 3))
        ahead = np.isfinite(lower[..., list(AHEAD_ROWS)]).any(axis=(1, 2, 3))
        safety = list(BEHIND_ROWS + AHEAD_ROWS)
        # (−inf − finite = −inf: switched-off rows never bind)
        need_b = np.max((lower - brake_rows[:, None])[..., safety], axis=(1, 2, 3))
        need_a = np.max((lower - accel_rows[:, None])[..., safety], axis=(1, 2, 3))
        brake = ~ahead | (behind & (need_b <= need_a))
        slack = np.where(~ahead, need_b, np.where(~behind, need_a, np.minimum(need_b, need_a)))
        exact = ~(behind & ahead) | (slack <= tolerance)
        return slack, exact, brake

    def _slacks(self, opts: _Options, brake_rows: F64, accel_rows: F64
                ) -> tuple[Slacks, Slacks]:
        """Every option's least slack with its margins (``lower``) and without (``bare``)."""
        tol = self.params.slack_tolerance
        return ({o: self.least_slack(rows, brake_rows, accel_rows, tol)
                 for o, rows in opts.lower.items()},
                {o: self.least_slack(rows, brake_rows, accel_rows, tol)
                 for o, rows in opts.bare.items()})

    def decide(self, ops: Ops, profile: Profile, ego: EgoObs, targets: list[TargetObs],
               memory: dict[str, Any] | None) -> tuple[Value, Bool, Bool | None,
                                                       dict[str, Any] | None]:
        if not ops.exact:
            raise TypeError("the MPC runs with the numeric backend only")
        if memory is None:
            # A new run: fresh solvers, so that a run's results do not depend on the runs
            # before it (OSQP keeps its adaptive rho and its last iterate between solves;
            # a counterexample must replay bit for bit in a fresh process).
            self._qps.clear()
        qp = self.qp(len(targets))  # set up once per run (not part of a decision's time)
        started = time.perf_counter()
        p = self.params
        tel = self.telemetry
        speed = np.asarray(ego.speed, dtype=np.float64)
        n = speed.shape[0]
        accel_now = np.broadcast_to(np.asarray(ego.accel, dtype=np.float64), (n,)).copy()
        plan = np.broadcast_to(np.asarray(ego.plan_speed, dtype=np.float64), (n,))
        lane = ego.escape_lanes[0] if ego.escape_lanes else 0
        memory = memory if memory is not None else {}
        lay = qp.layout
        for opt in (KEEP, PASS, CHANGE, LATER):
            for kind in ("c", "f"):  # warm starts of the comfort and the feasibility QP
                if f"x{kind}{opt}" not in memory:
                    memory[f"x{kind}{opt}"] = np.zeros((n, lay.n))
                    memory[f"y{kind}{opt}"] = np.zeros((n, lay.m))
                    memory[f"warm{kind}{opt}"] = np.zeros(n, dtype=bool)
        # Every vehicle's lateral acceleration and longitudinal deceleration over the last
        # step (0 at the first), bounded against measurement jumps.
        lateral_accel = np.clip(self._observed_rate(memory, "vy_prev", targets, "lateral_speed",
                                                    n),
                                -p.other_lateral_accel, p.other_lateral_accel)
        braking = np.clip(-self._observed_rate(memory, "vx_prev", targets, "speed", n),
                          0.0, p.other_max_decel)
        chosen = memory.setdefault("option", np.full(n, -1, dtype=np.int64))
        # The vehicles approaching from behind that the lane change under way went in behind
        # (``changing_lane`` stays set once the lane change has started: until it ends).
        elapsed = (np.full(n, -1.0) if ego.lane_change_elapsed is None else
                   np.broadcast_to(np.asarray(ego.lane_change_elapsed, dtype=np.float64), (n,)))
        under_way = (np.broadcast_to(np.asarray(ego.changing_lane, dtype=bool), (n,))
                     & (elapsed < p.maneuver.duration))
        behind = memory.setdefault("behind", np.zeros((n, len(targets)), dtype=bool))
        behind &= under_way[:, None]

        # Predicted once: shared by the options and the later lane changes (same cap).
        predicted = self.predict(ego, targets, n, lateral_accel, braking)
        opts = self.options(ego, targets, n, lane, lateral_accel, braking, let_pass=behind,
                            predicted=predicted)
        brake = extremal(p, speed, accel_now, -1.0, self.control_period)
        accel_ext = extremal(p, speed, accel_now, +1.0, self.control_period)
        brake_rows, accel_rows = row_values(p, brake), row_values(p, accel_ext)
        slack, bare_slack = self._slacks(opts, brake_rows, accel_rows)
        shared = (time.perf_counter() - started) / max(n, 1)

        accel = np.zeros(n)
        interacting = opts.active | (opts.available[CHANGE]
                                     & np.isfinite(opts.lower[CHANGE]).any(axis=(1, 2, 3)))
        request = np.zeros(n, dtype=bool)
        record = tel.record
        ladder: dict[int, tuple[_Options, Slacks, Slacks]] = {}
        later = self._later(ego, targets, lane, lateral_accel, braking, brake_rows, accel_rows,
                            predicted)
        held: list[_Options] = []

        def held_pass() -> _Options:
            # PASS held at the neighbouring samples too (step 2), once per step when needed.
            # (Row s of ``behind`` changes only after scenario s's decision: as for opts.)
            if not held:
                held.append(self.options(ego, targets, n, lane, lateral_accel, braking,
                                         let_pass=behind, predicted=predicted,
                                         pass_between_samples=True))
            return held[0]

        for s in range(n):
            t0 = time.perf_counter()
            if (not opts.active[s] and abs(speed[s] - plan[s]) < 1e-9
                    and abs(accel_now[s]) < 1e-9):
                tel.skipped += 1
                chosen[s] = KEEP
                tel.decision_seconds.append(shared + time.perf_counter() - t0)
                if record and s == 0:
                    self._record(KEEP, None, None, speed[s])
                continue
            state = (float(speed[s]), float(accel_now[s]), float(plan[s]))
            available = [o for o in (KEEP, PASS, CHANGE) if opts.available[o][s]]
            decision, failed = self._feasible(qp, opts, slack, available, state, memory, s,
                                              int(chosen[s]),
                                              held_pass if lane and p.pass_held_between_samples
                                              else None)
            delay = 0.0  # s, the chosen later lane change's delay (LATER)
            if decision is None and not failed and CHANGE in available:
                decision, failed, delay = self._change_later(later, qp, state, memory, s,
                                                             int(chosen[s]))
            # Only where no lane change can come: a lane change away from a cut-in is the
            # answer that holds whatever its final lateral speed (and it is ranked above).
            # Not where one is blocked for now (by a vehicle approaching from behind): an
            # in-lane plan for a milder future then gave away the lane change that becomes
            # free a second later (11 crashes more on cut_in_traffic).
            hopeless = CHANGE not in available and all(
                float(bare_slack[o][0][s]) > p.slack_tolerance for o in available)
            milder = (opts, slack, bare_slack)  # the mildest future seen with a collision
            for rung, cap in enumerate(p.hedge_lateral_speeds if hopeless and not failed
                                       else ()):
                if rung not in ladder:  # once per step and rung, vectorised, when needed
                    o = self.options(ego, targets, n, lane, lateral_accel, braking, cap,
                                     let_pass=behind)
                    ladder[rung] = (o, *self._slacks(o, brake_rows, accel_rows))
                o, o_slack, o_bare = ladder[rung]
                saving = [k for k in available if float(o_bare[k][0][s]) <= p.slack_tolerance]
                if any(float(o_bare[k][0][s]) == -np.inf for k in saving):
                    # In this future the saving options have nothing in their path: whatever
                    # the ego does is safe in it, so act for the mildest future that still
                    # has a collision (its least-slack option and plan, as in step 3).
                    decision = self._least_slack_plan(qp, milder[0], milder[2], available,
                                                      state, memory, s, int(chosen[s]),
                                                      brake, accel_ext, milder[1])
                    if decision is None:  # (only if a solve failed) plan for comfort there
                        decision = self._feasible(qp, o, o_slack, saving, state, memory, s,
                                                  int(chosen[s]))[0]
                milder = (o, o_slack, o_bare)
                if saving and decision is None:
                    decision = self._least_slack_plan(qp, o, o_bare, saving, state, memory, s,
                                                      int(chosen[s]), brake, accel_ext, o_slack)
                if decision is not None:
                    tel.hedged += 1
                    break
            if decision is None and not failed:
                o3, slack3, bare3, available3 = opts, slack, bare_slack, available
                if CHANGE in available:  # a later lane change competes (if collision-free)
                    o3, slack3, bare3, delay = self._with_later(
                        later, p.later_lane_changes, opts, slack, bare_slack, s)
                    available3 = [*available, LATER]
                decision = self._least_slack_plan(qp, o3, bare3, available3, state,
                                                  memory, s, int(chosen[s]), brake,
                                                  accel_ext, slack3)
            if decision is None:
                tel.fallbacks += 1
                accel[s] = float(brake.first_accel[s])
                interacting[s] = True
                opt, plan_x, plan_v = FALLBACK, brake.x[s], brake.v[s]
            else:
                opt, accel[s], plan_x, plan_v = decision
                # A later lane change due now is started (behind the vehicles it lets pass).
                request[s] = opt == CHANGE or (opt == LATER and delay == 0.0)
                if opt == LATER and delay == 0.0:
                    behind[s] |= opts.overtaking[s]
                tel.delayed += opt == LATER
                chosen[s] = opt
            if record and s == 0:
                self._record(opt, plan_x, plan_v, speed[s])
            tel.decision_seconds.append(shared + time.perf_counter() - t0)
        tel.steps += 1
        return accel, interacting, (request if lane else None), memory

    def _later(self, ego: EgoObs, targets: list[TargetObs], lane: int, lateral_accel: F64,
               braking: F64, brake_rows: F64, accel_rows: F64, predicted: list[_Predicted]
               ) -> LaterRungs:
        """The later lane changes of this step (``later_lane_changes``), as option LATER:
        rung → (options, least slacks with margins, without), computed once per step and
        delay, vectorised, when first needed."""
        p = self.params
        n = brake_rows.shape[0]
        cache: dict[int, tuple[_Options, Slacks, Slacks]] = {}

        def rung(k: int) -> tuple[_Options, Slacks, Slacks]:
            if k not in cache:
                delay, pass_slower = p.later_lane_changes[k]
                o = self.options(ego, targets, n, lane, lateral_accel, braking,
                                 change_delay=delay, predicted=predicted,
                                 pass_slower=pass_slower)
                o = _Options(lower={LATER: o.lower[CHANGE]}, bare={LATER: o.bare[CHANGE]},
                             available={LATER: o.available[CHANGE]}, active=o.active,
                             lead_speed={LATER: o.lead_speed[CHANGE]},
                             overtaking=o.overtaking)
                cache[k] = (o, *self._slacks(o, brake_rows, accel_rows))
            return cache[k]

        return rung

    def _change_later(self, later: LaterRungs, qp: CachedQP,
                      state: tuple[float, float, float], memory: dict[str, Any], s: int,
                      previous: int) -> tuple[tuple[int, float, F64, F64] | None, bool, float]:
        """Step 2b: where no option keeps the margins now, the first later lane change in
        ``later_lane_changes`` order that keeps them (the earliest behind the vehicles ahead
        in the target lane, else the earliest passing the slower ones first), if any, whether
        a solve failed, and its delay (s).

        Its first step keeps the lane; the decision is renewed at every step, and the lane
        change is requested once the chosen delay is 0 (or CHANGE is chosen).  Without
        it a lane change blocked for now by a faster vehicle approaching from behind was given
        up: the 14 crashes of cut_in_traffic's grid all had one, and the oracle avoids them
        by letting it pass (its lane change starts 1.1-1.5 s later in 13 of them).  A solve
        that fails at one delay does not end the search."""
        failed = False
        for k, (delay, _) in enumerate(self.params.later_lane_changes):
            o, o_slack, _ = later(k)
            decision, failed_k = self._feasible(qp, o, o_slack, [LATER], state, memory, s,
                                                previous)
            failed |= failed_k
            if decision is not None:
                return decision, False, delay
        return None, failed, 0.0

    @staticmethod
    def _with_later(later: LaterRungs, rungs: list[tuple[float, bool]], opts: _Options,
                    slack: Slacks, bare_slack: Slacks, s: int
                    ) -> tuple[_Options, Slacks, Slacks, float]:
        """Step 3's options with LATER added: the later lane change with the least collision
        slack (closed form; a lane change is only taken if predicted collision-free), and
        its delay (s)."""
        best = min(range(len(rungs)), key=lambda k: float(later(k)[2][LATER][0][s]))
        o, o_slack, o_bare = later(best)
        merged = _Options(lower={**opts.lower, **o.lower}, bare={**opts.bare, **o.bare},
                          available={**opts.available, **o.available}, active=opts.active,
                          lead_speed={**opts.lead_speed, **o.lead_speed},
                          overtaking=opts.overtaking)
        return merged, {**slack, **o_slack}, {**bare_slack, **o_bare}, rungs[best][0]

    def _record(self, opt: int, x: F64 | None, v: F64 | None, speed: float) -> None:
        times = np.concatenate([[0.0], self._times()])
        if x is None or v is None:  # cruising: the plan is the current speed
            v = np.full(times.shape, speed)
            x = speed * times
        self.telemetry.plans.append(PlanRecord(self.telemetry.steps, opt, times,
                                               np.asarray(x), np.asarray(v)))

    def _observed_rate(self, memory: dict[str, Any], key: str, targets: list[TargetObs],
                       attr: str, n: int) -> F64:
        """(scenarios, vehicles): the change of every vehicle's ``attr`` over the last
        control step per second (0 at the first), its value kept in ``memory[key]``."""
        now = (np.stack([np.broadcast_to(np.asarray(getattr(t, attr), dtype=np.float64), (n,))
                         for t in targets], axis=1) if targets else np.zeros((n, 0)))
        prev = memory.get(key, now)
        memory[key] = now.copy()
        return np.asarray((now - prev) / self.control_period)

    def _speed_ref(self, opts: _Options, opt: int, s: int, state: tuple[float, float, float]
                   ) -> F64:
        """m/s, option ``opt``'s speed reference per predicted step (see :meth:`_solve`)."""
        speed, _, plan = state
        # Down to the follow speed at a comfortable deceleration, not at once: a reference
        # that jumps is tracked by braking hard.
        ramp = speed - self.params.comfort_decel * self._times()
        return np.minimum(plan, np.maximum(opts.lead_speed[opt][s], ramp))

    def _solve(self, qp: CachedQP, opts: _Options, state: tuple[float, float, float],
               memory: dict[str, Any], s: int, opt: int, feasibility: bool,
               slack_max: float = np.inf, bare: bool = False) -> Any:
        """One solve of option ``opt`` for scenario s (its margin rows, or its ``bare``
        collision rows), warm-started; None if not solved.

        The speed reference is the plan speed, capped at every predicted step by the lowest
        follow speed of the vehicles the option keeps the ego behind (ACC practice; the
        close-up term uses the current gap, so it still allows a little speed toward a car
        predicted to stop — the hard rows bound the gap there) and reached at
        ``comfort_decel`` (:meth:`_speed_ref`): against the plan speed alone, the cost of
        every metre of headway was a speed deficit, and the planner closed up to d_min = 2 m
        behind a slower car (0.14 s at 55 km/h) and could not stop when it braked hard."""
        tel = self.telemetry
        lower = (opts.bare if bare else opts.lower)[opt][s]
        pred = Prediction(speed=state[0], accel=state[1],
                          speed_ref=self._speed_ref(opts, opt, s, state),
                          lower=lower.reshape(-1))
        kind = "f" if feasibility else "c"
        warm = ((memory[f"x{kind}{opt}"][s], memory[f"y{kind}{opt}"][s])
                if memory[f"warm{kind}{opt}"][s] else None)
        res = qp.solve(pred, warm, slack_max=slack_max, feasibility=feasibility)
        tel.solves += 1
        tel.iterations.append(int(res.info.iter))
        if res.info.status_val != SOLVED:
            tel.failed_solves += 1
            memory[f"warm{kind}{opt}"][s] = False
            return None
        memory[f"x{kind}{opt}"][s] = res.x
        memory[f"y{kind}{opt}"][s] = res.y
        memory[f"warm{kind}{opt}"][s] = True
        return res

    def _plan_of(self, qp: CachedQP, res: Any, accel_now: float) -> tuple[float, F64, F64]:
        p = self.params
        lay = qp.layout
        jerk = float(res.x[lay.u(0)])
        accel = float(np.clip(accel_now + jerk * self.control_period, -p.max_decel,
                              p.max_accel))
        return accel, res.x[lay.x(0): lay.x(lay.steps) + 1], res.x[lay.v(0): lay.v(lay.steps) + 1]

    def _feasible(self, qp: CachedQP, opts: _Options, slack: Slacks,
                  available: list[int], state: tuple[float, float, float],
                  memory: dict[str, Any], s: int, previous: int,
                  held_pass: Callable[[], _Options] | None = None
                  ) -> tuple[tuple[int, float, F64, F64] | None, bool]:
        """Step 2: the cheapest plan among the options with zero least slack (None if none),
        and whether a solve failed on the way; a failure with no plan left is a fallback, not
        a reason to treat the margins as violated.

        ``held_pass``: the options with PASS's rows held at the neighbouring samples too
        (``pass_between_samples``).  Where passing the cut-in is the cheapest plan and a
        lane change keeps its margins as well, PASS must keep them under those rows, as the
        lane change does under its own, or yield to it: the sampled rows alone let a pass
        through whose overlap began between two 0.25 s samples (the avoidable cut_in_traffic
        counterexample: a 12 km/h cut-in 2.3 m ahead of an ego at 129 km/h, passed rather
        than escaped by a lane change; a graze at 1.5 s, where a controller one step late
        keeps 8 m)."""
        p = self.params
        plans: dict[int, tuple[float, Any]] = {}
        failed = False
        for opt in available:
            least, exact, _ = (a[s] for a in slack[opt])
            if least > p.slack_tolerance:
                if exact:
                    continue
                res = self._solve(qp, opts, state, memory, s, opt,
                                  feasibility=True)
                # The feasibility QP's faint comfort terms bias its slack upward (a few per
                # cent of it): near 0 the comfort QP with hard rows decides.
                failed |= res is None
                if res is None or float(res.x[qp.layout.s]) > p.feasibility_bias_band:
                    continue
            res = self._solve(qp, opts, state, memory, s, opt,
                              feasibility=False, slack_max=p.slack_tolerance)
            if res is None:
                # Hard rows after a feasibility QP's bias band may be infeasible: a failure
                # only counts where the margins were known to be satisfiable.
                failed |= least <= p.slack_tolerance
                continue
            plans[opt] = (self._plan_cost(qp, opts, opt, res, state, s, previous), res)
        if (held_pass is not None and CHANGE in plans and PASS in plans
                and min(plans, key=lambda o: plans[o][0]) == PASS):
            held = held_pass()
            res = self._solve(qp, held, state, memory, s, PASS, feasibility=False,
                              slack_max=p.slack_tolerance)
            if res is None:  # (infeasible there, or not solved: another plan keeps the margins)
                del plans[PASS]
            else:
                plans[PASS] = (self._plan_cost(qp, held, PASS, res, state, s, previous), res)
        if not plans:
            return None, failed
        best = min(plans, key=lambda o: plans[o][0])
        return (best, *self._plan_of(qp, plans[best][1], state[1])), failed

    def _plan_cost(self, qp: CachedQP, opts: _Options, opt: int, res: Any,
                   state: tuple[float, float, float], s: int, previous: int) -> float:
        """The cost step 2 compares options on (comfort QP optimum ``res`` of ``opt``)."""
        p = self.params
        # Options are compared on their speed against the plan speed, not against their
        # own capped reference: a lane change is worth what it saves in progress (with
        # the cap, keeping the lane behind a slower car looked costly wherever the ego
        # was faster, and the ego changed lane to pass it on the right).
        speeds = res.x[qp.layout.v(1): qp.layout.v(qp.layout.steps) + 1]
        cost = (float(res.info.obj_val) - 2 * p.w_speed * float(
                    speeds @ (state[2] - self._speed_ref(opts, opt, s, state)))
                + (p.lane_change_cost if opt == CHANGE else 0.0))
        if opt != previous and previous >= 0:
            cost += p.switch_cost  # commit: no dithering between behind and ahead
        return cost

    @staticmethod
    def _sides(lower: F64) -> tuple[bool, bool]:
        """Whether an option's rows (one scenario) bound the ego from above / from below."""
        return (bool(np.isfinite(lower[..., list(BEHIND_ROWS)]).any()),
                bool(np.isfinite(lower[..., list(AHEAD_ROWS)]).any()))

    def _least_slack_plan(self, qp: CachedQP, opts: _Options,
                          bare_slack: Slacks, available: list[int],
                          state: tuple[float, float, float], memory: dict[str, Any], s: int,
                          previous: int, brake: Extremal, accel_ext: Extremal,
                          slack: Slacks) -> tuple[int, float, F64, F64] | None:
        """Step 3: the option with the least collision slack, and its least-slack plan."""
        p = self.params
        scored: list[tuple[float, int]] = []
        for opt in available:
            least = float(bare_slack[opt][0][s])
            behind, ahead = self._sides(opts.bare[opt][s])
            if behind and ahead:  # bounded from both sides: the feasibility QP's margin
                res = self._solve(qp, opts, state, memory, s, opt, feasibility=True,
                                  bare=True)
                least = np.inf if res is None else float(res.x[qp.layout.s])
            if opt in (CHANGE, LATER) and least > p.slack_tolerance:
                continue  # never change lane into a predicted collision (the ego's fault)
            scored.append((least, opt))
        if not scored or np.isnan(min(scored)[0]) or min(scored)[0] == np.inf:
            return None
        best_least, opt = min(scored)
        # Keep the last option unless another keeps a clearly larger margin (no dithering).
        for least, o in scored:
            if o == previous and least <= best_least + p.switch_margin:
                opt = o
        use_brake = bool(slack[opt][2][s])
        behind, ahead = self._sides(opts.lower[opt][s])
        if not (behind and ahead):
            self.telemetry.closed_form += 1
            ext = brake if use_brake else accel_ext
            return opt, float(ext.first_accel[s]), ext.x[s], ext.v[s]
        res = self._solve(qp, opts, state, memory, s, opt, feasibility=True)
        if res is None:
            return None
        return (opt, *self._plan_of(qp, res, state[1]))
