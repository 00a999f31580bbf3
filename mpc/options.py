"""The MPC's options, their safety rows and their least safety slack.

An option is a way through the traffic that one QP (:mod:`mpc.qp`) plans: keep the lane behind
the vehicles ahead (KEEP); keep it passing ahead of the vehicles ahead that are not yet in it or
that the ego is already alongside (PASS); change lane (CHANGE, where the case has an escape lane
and no lane change has started); and LATER, the same lane change started 0 to 2 s later, behind
the faster vehicles approaching from behind in the target lane, and either behind the vehicles
ahead or ahead of the slower ones not in the ego's lane, passed first.  Each option has the
TTC/distance rows and a time-headway row for every vehicle predicted to occupy the ego's
(predicted) lane, and rows that keep vehicles behind the ego (those approaching from behind in
the target lane) behind it: :func:`option_bounds` gives their lower bounds.

An option's least safety slack s* (its d_min and TTC rows; the headway is only a cost) is known
in closed form where its rows bound the ego from one side (behind everything, or ahead of
everything): full braking (or full acceleration) minimises every row's violation at once
(:func:`least_slack`).  Where they bound it from both sides, the planner asks a feasibility QP.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from models.base import LANE_WIDTH, EgoObs, TargetObs
from mpc.params import MPCParams
from mpc.prediction import Predicted, ego_lateral, predict
from mpc.qp import AHEAD_ROWS, BEHIND_ROWS, ROWS

F64 = NDArray[np.float64]
B = NDArray[np.bool_]


class Option(IntEnum):
    """What a decision of the planner follows.  An int (its code in the planner's per-scenario
    memory and in recorded plans); :attr:`label` names it for people."""

    KEEP = 0
    """Keep the lane, behind the vehicles ahead."""
    PASS = 1
    """Keep the lane, passing ahead of the vehicles ahead not yet in it or already alongside."""
    CHANGE = 2
    """Change lane now."""
    LATER = 3
    """Change lane after a delay (``MPCParams.later_lane_changes``; 0 s: now, behind the
    vehicles it lets pass)."""
    FALLBACK = -2
    """No option's plan is left (a solve failed): maximum braking."""

    @property
    def label(self) -> str:
        return _LABELS[self]


_LABELS = {Option.KEEP: "keep", Option.PASS: "pass", Option.CHANGE: "change",
           Option.LATER: "change later", Option.FALLBACK: "fallback (max. braking)"}

NOW_OPTIONS: tuple[Option, ...] = (Option.KEEP, Option.PASS, Option.CHANGE)
"""The options built at every step (LATER is built per delay, when needed)."""
PLANNED_OPTIONS: tuple[Option, ...] = (*NOW_OPTIONS, Option.LATER)
"""Every option that a QP plans."""


@dataclass
class OptionBounds:
    """Gap-row bounds of every option, (scenarios, vehicles, N, ROWS), and which exist."""

    lower: dict[Option, F64]
    """With the margins (d_min, TTC, lateral margin)."""
    bare: dict[Option, F64]
    """The collision rows alone (d_min = 0, no TTC, no lateral margin), as the oracle
    judges."""
    available: dict[Option, B]
    active: B
    """Scenarios with any row of KEEP on."""
    lead_speed: dict[Option, F64]
    """m/s, (scenarios, N): the cap of the option's speed reference at each predicted step,
    the lowest follow speed (speed plus ``close_up_rate`` times the gap beyond the headway)
    of the vehicles it keeps the ego behind (+inf: none)."""
    overtaking: B
    """(scenarios, vehicles): the faster vehicles approaching from behind in the target lane,
    which a later lane change started now lets pass."""

    def as_later(self) -> OptionBounds:
        """These bounds' lane change (built with a ``change_delay``) as option LATER alone."""
        change, later = Option.CHANGE, Option.LATER
        return OptionBounds(lower={later: self.lower[change]}, bare={later: self.bare[change]},
                            available={later: self.available[change]}, active=self.active,
                            lead_speed={later: self.lead_speed[change]},
                            overtaking=self.overtaking)


class LeastSlack(NamedTuple):
    """An option's least signed safety slack per scenario (:func:`least_slack`)."""

    value: F64
    """m, s* (negative: the margin every row can keep; −inf: no row)."""
    exact: B
    """Whether ``value`` is exact (else an upper bound: the rows bound the ego from both
    sides and ``value`` does not prove the option feasible)."""
    brake: B
    """Whether full braking attains it (else full acceleration)."""


Slacks = dict[Option, LeastSlack]


@dataclass(frozen=True)
class AssessedOptions:
    """Option bounds with every option's least slack, with its margins and without."""

    bounds: OptionBounds
    slack: Slacks
    """From the rows with margins (``bounds.lower``)."""
    bare_slack: Slacks
    """From the collision rows (``bounds.bare``)."""

    def merged(self, other: AssessedOptions) -> AssessedOptions:
        """These options and ``other``'s (a later lane change) side by side."""
        b, o = self.bounds, other.bounds
        bounds = OptionBounds(lower={**b.lower, **o.lower}, bare={**b.bare, **o.bare},
                              available={**b.available, **o.available}, active=b.active,
                              lead_speed={**b.lead_speed, **o.lead_speed},
                              overtaking=b.overtaking)
        return AssessedOptions(bounds, {**self.slack, **other.slack},
                               {**self.bare_slack, **other.bare_slack})


LaterRungs = Callable[[int], AssessedOptions]
"""Index into ``MPCParams.later_lane_changes`` → that later lane change as option LATER, with
its slacks (:func:`later_rungs`)."""


def option_bounds(p: MPCParams, times: F64, ego: EgoObs, targets: list[TargetObs], n: int,
                  lane: int, lateral_accel: F64, braking: F64, lateral_cap: float | None = None,
                  change_delay: float | None = None, let_pass: B | None = None,
                  predicted: list[Predicted] | None = None, pass_slower: bool = False,
                  pass_between_samples: bool = False) -> OptionBounds:
    """Every option's gap-row bounds for every scenario (vectorised); ``lateral_accel`` and
    ``braking`` (scenarios, vehicles) are the observed rates (m/s²), ``lateral_cap`` the
    prediction's (:func:`mpc.prediction.predict`).  With a ``change_delay`` (s), CHANGE is the
    lane change started that much later (0: now) behind the faster vehicles approaching from
    behind in the target lane (it lets them pass), and the other options are left out (no
    rows); with ``pass_slower``, it goes in ahead of the vehicles ahead that are slower than
    the ego and not in its lane (it passes them first), else behind them.  ``let_pass``
    (scenarios, vehicles): the vehicles the lane change under way went in behind (it let them
    pass), which KEEP and PASS let pass too.  ``predicted``: the prediction for these
    arguments, if at hand.  With ``pass_between_samples``, PASS's rows hold at the samples on
    either side of an overlap too, as CHANGE's always do."""
    if predicted is None:
        predicted = predict(p, times, ego, targets, n, lateral_accel, braking, lateral_cap)
    N = p.steps
    V = len(targets)
    y_now = np.broadcast_to(np.asarray(ego.lateral, dtype=np.float64), (n,))
    y_keep = ego_lateral(p, times, ego, n, lane, change=False)
    later = change_delay is not None
    y_change = (ego_lateral(p, times, ego, n, lane, change=True, delay=change_delay or 0.0)
                if lane else y_keep)
    target_y = lane * p.maneuver.lateral_distance
    let_pass = np.zeros((n, V), dtype=bool) if let_pass is None else let_pass
    overtaking_all = np.zeros((n, V), dtype=bool)
    ego_speed = np.broadcast_to(np.asarray(ego.speed, dtype=np.float64), (n,))[:, None]
    changing = np.broadcast_to(np.asarray(ego.changing_lane, dtype=bool), (n,))
    lower = {o: np.full((n, V, N, ROWS), -np.inf) for o in NOW_OPTIONS}
    bare = {o: np.full((n, V, N, ROWS), -np.inf) for o in NOW_OPTIONS}
    passable = np.zeros(n, dtype=bool)
    lead = {o: np.full((n, N), np.inf) for o in NOW_OPTIONS}
    for i, pr in enumerate(predicted):
        visible, g, v_now, moved, v_i, path = (pr.visible, pr.gap, pr.speed, pr.moved, pr.v,
                                               pr.path)
        side, half, ahead = pr.side, pr.half, pr.ahead
        in_lane_now = np.abs(pr.lateral - y_now)[:, None] < side + p.lateral_margin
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
        # ego overlaps it until it has left its lane, and rows to be ahead of it then would
        # block every such lane change.
        passed = (ahead & ~in_lane_now & (v_now < ego_speed) if pass_slower
                  else np.zeros_like(ahead))
        kinds = ((Option.KEEP, lateral_keep, ~ahead & ~behind_it),
                 (Option.PASS, lateral_keep, (~ahead & ~behind_it) | passable_i),
                 (Option.CHANGE, lateral_change,
                  (~ahead & ~(overtaking if later else behind_it)) | passed))
        # (CHANGE has no rows without a lane to change to: it is not available there.)
        for opt, lat, be_ahead in (kinds[2:] if later else (kinds if lane else kinds[:2])):
            for rows, d_min, margin, with_ttc in ((lower[opt], p.d_min, p.lateral_margin,
                                                   True),
                                                  (bare[opt], 0.0, 0.0, False)):
                over = (lat < side + margin) & visible[:, None]
                if opt == Option.CHANGE or (pass_between_samples and opt == Option.PASS):
                    # The ego enters (and leaves) the other lane between two samples: the
                    # rows hold at the samples on either side too.  (A car passing the ego
                    # can be clear of it at the samples, 0.25 s apart, while the ego is
                    # already beside it in between: a side impact.)  PASS too where it
                    # competes with a lane change: a cut-in moves in between two samples
                    # as well.
                    sampled = over
                    over = sampled.copy()
                    over[:, :-1] |= sampled[:, 1:]
                    over[:, 1:] |= sampled[:, :-1]
                behind_on = over & ~be_ahead
                ahead_on = over & be_ahead
                blk = rows[:, i]
                if with_ttc:
                    # From now until the last step it is predicted in the path, not only
                    # from its entry: else the optimum keeps full speed until a drifting car
                    # enters, and brakes hard then.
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
    available = {Option.KEEP: np.ones(n, dtype=bool), Option.PASS: passable,
                 Option.CHANGE: (~changing if lane else np.zeros(n, dtype=bool))}
    active = np.isfinite(lower[Option.KEEP]).any(axis=(1, 2, 3))
    return OptionBounds(lower=lower, bare=bare, available=available, active=active,
                        lead_speed=lead, overtaking=overtaking_all)


def least_slack(lower: F64, brake_rows: F64, accel_rows: F64, tolerance: float) -> LeastSlack:
    """An option's least *signed* safety slack per scenario from its rows' lower bounds
    ``lower`` and the rows' values along full braking and full acceleration
    (:func:`mpc.qp.row_values`).  Exact where its rows bound the ego from one side (from above:
    full braking attains it; else full acceleration); where they bound it from both sides, the
    better extremal motion's value, an upper bound (``exact`` then only says whether it proves
    the option feasible)."""
    behind = np.isfinite(lower[..., list(BEHIND_ROWS)]).any(axis=(1, 2, 3))
    ahead = np.isfinite(lower[..., list(AHEAD_ROWS)]).any(axis=(1, 2, 3))
    safety = list(BEHIND_ROWS + AHEAD_ROWS)
    # (−inf − finite = −inf: switched-off rows never bind)
    need_b = np.max((lower - brake_rows[:, None])[..., safety], axis=(1, 2, 3))
    need_a = np.max((lower - accel_rows[:, None])[..., safety], axis=(1, 2, 3))
    brake = ~ahead | (behind & (need_b <= need_a))
    slack = np.where(~ahead, need_b, np.where(~behind, need_a, np.minimum(need_b, need_a)))
    exact = ~(behind & ahead) | (slack <= tolerance)
    return LeastSlack(slack, exact, brake)


def assess(bounds: OptionBounds, brake_rows: F64, accel_rows: F64, tolerance: float
           ) -> AssessedOptions:
    """Every option's least slack with its margins (``lower``) and without (``bare``)."""
    return AssessedOptions(
        bounds,
        {o: least_slack(rows, brake_rows, accel_rows, tolerance)
         for o, rows in bounds.lower.items()},
        {o: least_slack(rows, brake_rows, accel_rows, tolerance)
         for o, rows in bounds.bare.items()})


def sides(lower: F64) -> tuple[bool, bool]:
    """Whether an option's rows (one scenario) bound the ego from above / from below."""
    return (bool(np.isfinite(lower[..., list(BEHIND_ROWS)]).any()),
            bool(np.isfinite(lower[..., list(AHEAD_ROWS)]).any()))


def least_slack_choice(scored: list[tuple[float, Option]], previous: int,
                       switch_margin: float) -> Option | None:
    """The option with the least collision slack among ``scored`` ((slack, option) pairs), the
    last chosen option (code ``previous``) kept unless another keeps a margin larger by
    ``switch_margin``: no dithering between braking and passing.  None where no slack is
    finite."""
    if not scored or np.isnan(min(scored)[0]) or min(scored)[0] == np.inf:
        return None
    best_least, opt = min(scored)
    for least, o in scored:
        if o == previous and least <= best_least + switch_margin:
            opt = o
    return opt


def later_rungs(p: MPCParams, times: F64, ego: EgoObs, targets: list[TargetObs], lane: int,
                lateral_accel: F64, braking: F64, brake_rows: F64, accel_rows: F64,
                predicted: list[Predicted]) -> LaterRungs:
    """The later lane changes of this step (``later_lane_changes``), as option LATER: each
    with its least slacks, computed once per step and delay, vectorised, when first needed."""
    n = brake_rows.shape[0]
    cache: dict[int, AssessedOptions] = {}

    def rung(k: int) -> AssessedOptions:
        if k not in cache:
            delay, pass_slower = p.later_lane_changes[k]
            bounds = option_bounds(p, times, ego, targets, n, lane, lateral_accel, braking,
                                   change_delay=delay, predicted=predicted,
                                   pass_slower=pass_slower)
            cache[k] = assess(bounds.as_later(), brake_rows, accel_rows, p.slack_tolerance)
        return cache[k]

    return rung


def with_later(options: AssessedOptions, later: LaterRungs, rungs: list[tuple[float, bool]],
               s: int) -> tuple[AssessedOptions, float]:
    """``options`` with LATER added for scenario s: the later lane change with the least
    collision slack (closed form; the planner takes a lane change only if it is predicted
    collision-free), and its delay (s)."""
    best = min(range(len(rungs)),
               key=lambda k: float(later(k).bare_slack[Option.LATER].value[s]))
    return options.merged(later(best)), rungs[best][0]
