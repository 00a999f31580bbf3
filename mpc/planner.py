"""MPC: the optimal counterpart to RBA, choosing between braking and a lane change.

At every control step the planner predicts the other vehicles (:mod:`mpc.prediction`), bounds
every option's safety rows and learns its least safety slack (:mod:`mpc.options`), and plans
jerk over a 5 s horizon with one QP per option (:mod:`mpc.qp`) under speed, acceleration and
jerk bounds.

Choice (``decide``), one :class:`Decision` per scenario:

1. Every option's least safety slack s* (d_min and TTC rows; the headway is only a cost): in
   closed form where its rows bound the ego from one side, else from a feasibility QP.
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
4. Hedge: if every option collides under the cautious prediction and no lane change can be
   started (none in the case, or one under way), the lateral prediction is redone with lower
   lateral-speed caps (``hedge_lateral_speeds``), the futures from the worst to the mildest,
   and the first under which an option avoids the collision is acted on as in 3.  Where
   under that cap no vehicle comes into a saving option's path at all, any action is safe in
   that future: the planner acts for the mildest future that still has a collision (the cap
   before), as in 3 — neither a comfort plan nor a full-braking default that would give away
   the futures that can be saved.  While a cut-in's lateral speed builds up its final value
   cannot be known; planning only for the future in which the collision is certain gives
   away those in which it can be avoided.

The planner applies the acceleration its plan reaches after one control step.

Every solve's status is checked: options whose solve did not finish ("solved") are dropped;
if none is left and a solve failed where the margins were satisfiable (or the least-slack QP
failed), the planner falls back to maximum braking (:attr:`Option.FALLBACK`), counted in
:attr:`MPC.telemetry`.  Numeric backend only (a QP is not an ops expression): the MPC is
verified as a black box (falsification yes, interval certification no).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, ClassVar, NamedTuple

import numpy as np
from numpy.typing import NDArray

from models.base import DirectController, EgoObs, ReactionParams, TargetObs
from models.ops import Bool, Ops, Value
from models.profile import Profile
from mpc.options import (
    NOW_OPTIONS,
    PLANNED_OPTIONS,
    AssessedOptions,
    LaterRungs,
    Option,
    OptionBounds,
    assess,
    later_rungs,
    least_slack_choice,
    option_bounds,
    sides,
    with_later,
)
from mpc.params import MPCParams
from mpc.prediction import observed_rates, predict
from mpc.qp import SOLVED, CachedQP, Extremal, Prediction, extremal, row_values

F64 = NDArray[np.float64]

OPTION_NAMES = tuple(o.label for o in PLANNED_OPTIONS)
"""The labels of the planned options by code (``Option(code).label``, for callers that index
labels by the recorded code)."""


@dataclass(frozen=True)
class Decision:
    """What the planner does in one scenario at one control step."""

    option: Option
    accel: float
    """m/s², the acceleration its plan reaches after one control step (applied)."""
    positions: F64
    """m, the plan's positions at the samples 0..N, relative to the ego's position now."""
    speeds: F64
    """m/s, the plan's speeds at the samples 0..N."""
    slack: float
    """m, the plan's safety slack on its option's rows with margins (at most
    ``slack_tolerance`` where it keeps them); NaN for the fallback."""
    delay: float = 0.0
    """s, for option LATER, the delay of its lane change (0: it starts now); else 0."""

    @property
    def starts_lane_change(self) -> bool:
        """The lane change is requested now (CHANGE, or LATER due now)."""
        return self.option == Option.CHANGE or (self.option == Option.LATER
                                                 and self.delay == 0.0)


class EgoState(NamedTuple):
    """One scenario's ego state at a decision."""

    speed: float
    """m/s."""
    accel: float
    """m/s²."""
    plan: float
    """m/s, the plan speed."""


@dataclass
class PlanRecord:
    """One decision of scenario 0 (recorded on request, for plots)."""

    step: int
    option: Option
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
class _Step:
    """What every scenario's decision at one control step shares."""

    qp: CachedQP
    memory: dict[str, Any]
    """The run's per-scenario memory (warm starts, last option, observed speeds)."""
    now: AssessedOptions
    """The options of this step under the cautious prediction."""
    later: LaterRungs
    hedge: Callable[[int], AssessedOptions]
    """Index into ``hedge_lateral_speeds`` → the options under that lateral-speed cap."""
    held_pass: Callable[[], OptionBounds] | None
    """The options with PASS's rows held at the neighbouring samples too (None: not
    checked)."""
    brake: Extremal
    accel: Extremal


def _warm_keys(kind: str, opt: Option) -> tuple[str, str, str]:
    """Memory keys of option ``opt``'s warm start of the comfort ("c") or the feasibility ("f")
    QP: primal and dual solution, and whether there is one, per scenario."""
    code = int(opt)
    return f"x{kind}{code}", f"y{kind}{code}", f"warm{kind}{code}"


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
        t = self._t
        tel = self.telemetry
        speed = np.asarray(ego.speed, dtype=np.float64)
        n = speed.shape[0]
        accel_now = np.broadcast_to(np.asarray(ego.accel, dtype=np.float64), (n,)).copy()
        plan = np.broadcast_to(np.asarray(ego.plan_speed, dtype=np.float64), (n,))
        lane = ego.escape_lanes[0] if ego.escape_lanes else 0
        memory = memory if memory is not None else {}
        lay = qp.layout
        for opt in PLANNED_OPTIONS:
            for kind in ("c", "f"):  # warm starts of the comfort and the feasibility QP
                x_key, y_key, warm_key = _warm_keys(kind, opt)
                if x_key not in memory:
                    memory[x_key] = np.zeros((n, lay.n))
                    memory[y_key] = np.zeros((n, lay.m))
                    memory[warm_key] = np.zeros(n, dtype=bool)
        lateral_accel, braking = observed_rates(p, memory, targets, n, self.control_period)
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
        predicted = predict(p, t, ego, targets, n, lateral_accel, braking)
        opts = option_bounds(p, t, ego, targets, n, lane, lateral_accel, braking,
                             let_pass=behind, predicted=predicted)
        brake = extremal(p, speed, accel_now, -1.0, self.control_period)
        accel_ext = extremal(p, speed, accel_now, +1.0, self.control_period)
        brake_rows, accel_rows = row_values(p, brake), row_values(p, accel_ext)
        now = assess(opts, brake_rows, accel_rows, p.slack_tolerance)
        shared = (time.perf_counter() - started) / max(n, 1)

        accel = np.zeros(n)
        change = Option.CHANGE
        interacting = opts.active | (opts.available[change]
                                     & np.isfinite(opts.lower[change]).any(axis=(1, 2, 3)))
        request = np.zeros(n, dtype=bool)
        record = tel.record
        ladder: dict[int, AssessedOptions] = {}
        held: list[OptionBounds] = []

        def hedge(rung: int) -> AssessedOptions:
            # Once per step and rung, vectorised, when needed.
            if rung not in ladder:
                bounds = option_bounds(p, t, ego, targets, n, lane, lateral_accel, braking,
                                       p.hedge_lateral_speeds[rung], let_pass=behind)
                ladder[rung] = assess(bounds, brake_rows, accel_rows, p.slack_tolerance)
            return ladder[rung]

        def held_pass() -> OptionBounds:
            # PASS held at the neighbouring samples too (step 2), once per step when needed.
            # (Row s of ``behind`` changes only after scenario s's decision: as for opts.)
            if not held:
                held.append(option_bounds(p, t, ego, targets, n, lane, lateral_accel, braking,
                                          let_pass=behind, predicted=predicted,
                                          pass_between_samples=True))
            return held[0]

        step = _Step(qp=qp, memory=memory, now=now,
                     later=later_rungs(p, t, ego, targets, lane, lateral_accel, braking,
                                       brake_rows, accel_rows, predicted),
                     hedge=hedge,
                     held_pass=held_pass if lane and p.pass_held_between_samples else None,
                     brake=brake, accel=accel_ext)
        for s in range(n):
            t0 = time.perf_counter()
            if (not opts.active[s] and abs(speed[s] - plan[s]) < 1e-9
                    and abs(accel_now[s]) < 1e-9):
                tel.skipped += 1
                chosen[s] = Option.KEEP
                tel.decision_seconds.append(shared + time.perf_counter() - t0)
                if record and s == 0:
                    self._record(None, speed[s])
                continue
            state = EgoState(float(speed[s]), float(accel_now[s]), float(plan[s]))
            decision = self._choose(step, s, state, int(chosen[s]))
            if decision is None:
                tel.fallbacks += 1
                interacting[s] = True
                decision = Decision(Option.FALLBACK, float(brake.first_accel[s]), brake.x[s],
                                    brake.v[s], slack=np.nan)
            else:
                # A later lane change due now is started (behind the vehicles it lets pass).
                request[s] = decision.starts_lane_change
                if decision.option == Option.LATER and decision.delay == 0.0:
                    behind[s] |= opts.overtaking[s]
                tel.delayed += decision.option == Option.LATER
                chosen[s] = decision.option
            accel[s] = decision.accel
            if record and s == 0:
                self._record(decision, speed[s])
            tel.decision_seconds.append(shared + time.perf_counter() - t0)
        tel.steps += 1
        return accel, interacting, (request if lane else None), memory

    def _choose(self, step: _Step, s: int, state: EgoState, previous: int) -> Decision | None:
        """Steps 2 to 4 (see the module docstring) for scenario s, whose last chosen option
        has the code ``previous`` (−1: none yet); None: no plan is left (fall back)."""
        p = self.params
        now = step.now
        available = [o for o in NOW_OPTIONS if now.bounds.available[o][s]]
        decision, failed = self._feasible(step, now, available, state, s, previous,
                                          step.held_pass)
        if decision is None and not failed and Option.CHANGE in available:
            decision, failed = self._change_later(step, state, s, previous)
        # Only where no lane change can come: a lane change away from a cut-in is the
        # answer that holds whatever its final lateral speed (and it is ranked above).
        # Not where one is blocked for now (by a vehicle approaching from behind): an
        # in-lane plan for a milder future would give away the lane change that becomes
        # free a second later.
        hopeless = Option.CHANGE not in available and all(
            float(now.bare_slack[o].value[s]) > p.slack_tolerance for o in available)
        milder = now  # the mildest future seen with a collision
        for rung in range(len(p.hedge_lateral_speeds) if hopeless and not failed else 0):
            o = step.hedge(rung)
            saving = [k for k in available
                      if float(o.bare_slack[k].value[s]) <= p.slack_tolerance]
            if any(float(o.bare_slack[k].value[s]) == -np.inf for k in saving):
                # In this future the saving options have nothing in their path: whatever the
                # ego does is safe in it, so act for the mildest future that still has a
                # collision (its least-slack option and plan, as in step 3).
                decision = self._least_slack_plan(step, milder, available, state, s, previous)
                if decision is None:  # (only if a solve failed) plan for comfort there
                    decision = self._feasible(step, o, saving, state, s, previous)[0]
            milder = o
            if saving and decision is None:
                decision = self._least_slack_plan(step, o, saving, state, s, previous)
            if decision is not None:
                self.telemetry.hedged += 1
                break
        if decision is None and not failed:
            options, candidates, delay = now, available, 0.0
            if Option.CHANGE in available:  # a later lane change competes (if collision-free)
                options, delay = with_later(now, step.later, p.later_lane_changes, s)
                candidates = [*available, Option.LATER]
            decision = self._least_slack_plan(step, options, candidates, state, s, previous,
                                              delay)
        return decision

    def _change_later(self, step: _Step, state: EgoState, s: int, previous: int
                      ) -> tuple[Decision | None, bool]:
        """Step 2b: where no option keeps the margins now, the first later lane change in
        ``later_lane_changes`` order that keeps them (the earliest behind the vehicles ahead
        in the target lane, else the earliest passing the slower ones first), if any, and
        whether a solve failed.

        Its first step keeps the lane; the decision is renewed at every step, and the lane
        change is requested once the chosen delay is 0 (or CHANGE is chosen).  Without it, a
        lane change blocked for now by a faster vehicle approaching from behind in the target
        lane would be given up, where letting that vehicle pass and changing lane behind it
        a second or so later avoids the collision.  A solve that fails at one delay does not
        end the search."""
        failed = False
        for k, (delay, _) in enumerate(self.params.later_lane_changes):
            decision, failed_k = self._feasible(step, step.later(k), [Option.LATER], state, s,
                                                previous, delay=delay)
            failed |= failed_k
            if decision is not None:
                return decision, False
        return None, failed

    def _record(self, decision: Decision | None, speed: float) -> None:
        """Scenario 0's plan (``decision`` None: cruising, the plan is the current speed)."""
        times = np.concatenate([[0.0], self._t])
        if decision is None:
            option, v, x = Option.KEEP, np.full(times.shape, speed), speed * times
        else:
            option, v, x = decision.option, decision.speeds, decision.positions
        self.telemetry.plans.append(PlanRecord(self.telemetry.steps, option, times,
                                               np.asarray(x), np.asarray(v)))

    def _speed_ref(self, opts: OptionBounds, opt: Option, s: int, state: EgoState) -> F64:
        """m/s, option ``opt``'s speed reference per predicted step (see :meth:`_solve`)."""
        # Down to the follow speed at a comfortable deceleration, not at once: a reference
        # that jumps is tracked by braking hard.
        ramp = state.speed - self.params.comfort_decel * self._t
        return np.minimum(state.plan, np.maximum(opts.lead_speed[opt][s], ramp))

    def _solve(self, step: _Step, opts: OptionBounds, state: EgoState, s: int, opt: Option,
               feasibility: bool, slack_max: float = np.inf, bare: bool = False) -> Any:
        """One solve of option ``opt`` for scenario s (its margin rows, or its ``bare``
        collision rows), warm-started; None if not solved.

        The speed reference is the plan speed, capped at every predicted step by the lowest
        follow speed of the vehicles the option keeps the ego behind (ACC practice; the
        close-up term uses the current gap, so it still allows a little speed toward a car
        predicted to stop — the hard rows bound the gap there) and reached at
        ``comfort_decel`` (:meth:`_speed_ref`): against the plan speed alone, every metre of
        headway costs a speed deficit, so the optimum closes up to d_min behind a slower car,
        too close to stop behind it when it brakes hard."""
        tel = self.telemetry
        memory = step.memory
        lower = (opts.bare if bare else opts.lower)[opt][s]
        pred = Prediction(speed=state.speed, accel=state.accel,
                          speed_ref=self._speed_ref(opts, opt, s, state),
                          lower=lower.reshape(-1))
        x_key, y_key, warm_key = _warm_keys("f" if feasibility else "c", opt)
        warm = (memory[x_key][s], memory[y_key][s]) if memory[warm_key][s] else None
        res = step.qp.solve(pred, warm, slack_max=slack_max, feasibility=feasibility)
        tel.solves += 1
        tel.iterations.append(int(res.info.iter))
        if res.info.status_val != SOLVED:
            tel.failed_solves += 1
            memory[warm_key][s] = False
            return None
        memory[x_key][s] = res.x
        memory[y_key][s] = res.y
        memory[warm_key][s] = True
        return res

    def _decision(self, qp: CachedQP, opt: Option, res: Any, accel_now: float,
                  delay: float = 0.0) -> Decision:
        """The decision to follow the plan ``res`` of option ``opt``."""
        p = self.params
        lay = qp.layout
        jerk = float(res.x[lay.u(0)])
        accel = float(np.clip(accel_now + jerk * self.control_period, -p.max_decel,
                              p.max_accel))
        return Decision(opt, accel, res.x[lay.x(0): lay.x(lay.steps) + 1],
                        res.x[lay.v(0): lay.v(lay.steps) + 1], slack=float(res.x[lay.s]),
                        delay=delay)

    def _feasible(self, step: _Step, options: AssessedOptions, available: list[Option],
                  state: EgoState, s: int, previous: int,
                  held_pass: Callable[[], OptionBounds] | None = None, delay: float = 0.0
                  ) -> tuple[Decision | None, bool]:
        """Step 2: the cheapest plan among the options with zero least slack (None if none),
        and whether a solve failed on the way; a failure with no plan left is a fallback, not
        a reason to treat the margins as violated.  ``delay``: option LATER's (s).

        ``held_pass``: the options with PASS's rows held at the neighbouring samples too
        (``pass_between_samples``).  Where passing the cut-in is the cheapest plan and a
        lane change keeps its margins as well, PASS must keep them under those rows, as the
        lane change does under its own, or yield to it: the sampled rows alone let a pass
        through whose overlap begins between two 0.25 s samples, a graze where the lane
        change would have kept its margins."""
        p = self.params
        qp = step.qp
        opts = options.bounds
        plans: dict[Option, tuple[float, Any]] = {}
        failed = False
        for opt in available:
            slack = options.slack[opt]
            least, exact = slack.value[s], slack.exact[s]
            if least > p.slack_tolerance:
                if exact:
                    continue
                res = self._solve(step, opts, state, s, opt, feasibility=True)
                # The feasibility QP's faint comfort terms bias its slack upward (a few per
                # cent of it): near 0 the comfort QP with hard rows decides.
                failed |= res is None
                if res is None or float(res.x[qp.layout.s]) > p.feasibility_bias_band:
                    continue
            res = self._solve(step, opts, state, s, opt, feasibility=False,
                              slack_max=p.slack_tolerance)
            if res is None:
                # Hard rows after a feasibility QP's bias band may be infeasible: a failure
                # only counts where the margins were known to be satisfiable.
                failed |= least <= p.slack_tolerance
                continue
            plans[opt] = (self._plan_cost(qp, opts, opt, res, state, s, previous), res)
        if (held_pass is not None and Option.CHANGE in plans and Option.PASS in plans
                and min(plans, key=lambda o: plans[o][0]) == Option.PASS):
            held = held_pass()
            res = self._solve(step, held, state, s, Option.PASS, feasibility=False,
                              slack_max=p.slack_tolerance)
            if res is None:  # (infeasible there, or not solved: another plan keeps the margins)
                del plans[Option.PASS]
            else:
                plans[Option.PASS] = (self._plan_cost(qp, held, Option.PASS, res, state, s,
                                                      previous), res)
        if not plans:
            return None, failed
        best = min(plans, key=lambda o: plans[o][0])
        return self._decision(qp, best, plans[best][1], state.accel, delay), failed

    def _plan_cost(self, qp: CachedQP, opts: OptionBounds, opt: Option, res: Any,
                   state: EgoState, s: int, previous: int) -> float:
        """The cost step 2 compares options on (comfort QP optimum ``res`` of ``opt``)."""
        p = self.params
        # Options are compared on their speed against the plan speed, not against their
        # own capped reference: a lane change is worth what it saves in progress (against
        # the cap, keeping the lane behind a slower car would look costly wherever the ego
        # is faster, and the ego would change lane to pass it on the right).
        speeds = res.x[qp.layout.v(1): qp.layout.v(qp.layout.steps) + 1]
        cost = (float(res.info.obj_val) - 2 * p.w_speed * float(
                    speeds @ (state.plan - self._speed_ref(opts, opt, s, state)))
                + (p.lane_change_cost if opt == Option.CHANGE else 0.0))
        if opt != previous and previous >= 0:
            cost += p.switch_cost  # commit: no dithering between behind and ahead
        return cost

    def _least_slack_plan(self, step: _Step, options: AssessedOptions,
                          available: list[Option], state: EgoState, s: int, previous: int,
                          delay: float = 0.0) -> Decision | None:
        """Step 3: the option with the least collision slack, and its least-slack plan
        (``delay``: option LATER's, s)."""
        p = self.params
        opts = options.bounds
        scored: list[tuple[float, Option]] = []
        for opt in available:
            least = float(options.bare_slack[opt].value[s])
            behind, ahead = sides(opts.bare[opt][s])
            if behind and ahead:  # bounded from both sides: the feasibility QP's margin
                res = self._solve(step, opts, state, s, opt, feasibility=True, bare=True)
                least = np.inf if res is None else float(res.x[step.qp.layout.s])
            if opt in (Option.CHANGE, Option.LATER) and least > p.slack_tolerance:
                continue  # never change lane into a predicted collision (the ego's fault)
            scored.append((least, opt))
        choice = least_slack_choice(scored, previous, p.switch_margin)
        if choice is None:
            return None
        delay = delay if choice == Option.LATER else 0.0
        slack = options.slack[choice]
        behind, ahead = sides(opts.lower[choice][s])
        if not (behind and ahead):
            self.telemetry.closed_form += 1
            ext = step.brake if bool(slack.brake[s]) else step.accel
            return Decision(choice, float(ext.first_accel[s]), ext.x[s], ext.v[s],
                            slack=float(slack.value[s]), delay=delay)
        res = self._solve(step, opts, state, s, choice, feasibility=True)
        if res is None:
            return None
        return self._decision(step.qp, choice, res, state.accel, delay)
