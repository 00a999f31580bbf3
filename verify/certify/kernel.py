"""The proof kernel of certification: one interval simulation decides a batch of boxes.

For each parameter box (display units, one row of ``lo``/``hi``) the model's own code runs
under the interval backend (:mod:`models.interval`, outward rounding) and the box is

- ``SAFE`` when no sample up to the horizon can have contact: at every sample the enclosure of
  ``max(lon_sep, lat_gap)`` is certainly ≥ 0, until the horizon or until an exit that is itself
  a proof that no later sample has contact (below);
- ``UNSAFE`` when every point of the box has contact at some sample: the contact condition is
  certainly true at a sample, or the crossing certificate below holds;
- ``UNDECIDED`` otherwise.

Exits for SAFE (each proves "no contact at any later sample" for every point):

- ``receding`` (every model with the common reaction logic): every other vehicle is certainly
  ahead (gap > 0), keeps a constant speed, and the ego is certainly no faster and can never
  accelerate again: it has latched (the reaction's accelerations are −brake, −hold or 0, with
  a demand ≥ 0, tested for every model), or its speed error to the plan is ≥ 0 (tracking then
  never accelerates, see :mod:`models.controller`).  The gap can then never shrink.
- ``passed``: every other vehicle is certainly behind the ego by more than both lengths (no
  longitudinal overlap), at a constant speed no higher than the lowest speed the ego can still
  reach.  The model judges a vehicle behind the ego safe (``safe_when_ahead``, tested for every
  rule-based model under intervals), so the ego never brakes again: a latched one holds its
  speed (or releases at ``hold_decel`` for what is left of the delay), an unlatched one tracks
  its plan, monotone toward the planned speed.  The gap can then never grow back toward 0.
- ``invariant``: the forward-invariant set of the common reaction (:mod:`models.invariants`)
  with the model's own lemma that a safe verdict keeps it (RSS, TTC_rule, Reg157, next to
  their equations), for a reacted ego, or for a cruising one that enters it when it reacts
  (RSS, TTC_rule).  The other models have none: FSM's braking target can drop at once, the CC
  human driver's and RBA's checks do not bound the gap from below where braking is needed, and
  IDM is a feedback law.

The crossing certificate for UNSAFE: once the other vehicle is certainly overlapping laterally
and certainly not past the ego (gap > −(L_ego + L_other)), and it stays certainly overlapping,
a later sample where it is certainly behind the ego's front (gap < 0) proves contact for every
point.  A point with gap < 0 at the first sample is in contact there; for one with gap ≥ 0:
between two samples the gap changes by at most dt·max(v_ego, v_other) (both speeds are ≥ 0 and
monotone within a step), and while that is below L_ego + L_other (checked at every sample) the
first later sample with a negative gap has −(L_ego + L_other) < gap < 0: the bodies overlap.

Forking: a box whose first unsafe verdict is undecided at a step is followed as two branches
(the verdict forced true, forced false), each exact in its discrete state, instead of their hull.
Each point of the box follows exactly one branch, so the box is SAFE (UNSAFE) iff every
branch is; an empty branch is dropped.

Decided boxes leave the batch as soon as they are decided.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass
from typing import Any

import numpy as np

from cases.base import Case
from models import interval as iv
from models.base import EgoObs, ReactionParams, SafetyModel, SafetyRule, TargetObs
from models.controller import Controller, ControllerState
from models.invariants import CertificationLemmas
from models.ops import INTERVAL
from models.profile import DEFAULT
from models.simulate import steps_for
from models.world import ExactState, ExactWorld

UNDECIDED, SAFE, UNSAFE = 0, 1, 2
VERDICTS = {SAFE: "safe", UNSAFE: "unsafe", UNDECIDED: "undecided"}

REASONS = ("none", "clear", "receding", "invariant", "contact", "crossing", "passed")
"""Why a box got its verdict (index = reason code): SAFE by ``clear`` (no contact up to the
horizon), ``receding``, ``invariant`` or ``passed``; UNSAFE by ``contact`` or ``crossing``."""
_R = {name: i for i, name in enumerate(REASONS)}

GIVE_UP, GIVE_UP_HIT = 10, 20
"""A possibly-hit row stops (UNDECIDED) after GIVE_UP samples without possible contact, or
GIVE_UP_HIT samples after the first possible one: an UNSAFE proof rarely comes later."""

RETIRE_SHARE = 0.25
"""Rows leave the batch once this share of it is finished (or every 16 steps)."""


@dataclass(frozen=True)
class ProofSettings:
    """How a box is simulated; part of every certificate (the checker uses the same)."""

    freq: float = 10.0
    """Hz, the control and sample rate (the simulator's default, dt = 0.1 s)."""
    n_steps: int = 360
    """Samples after t = 0: the case's horizon (36 s for the cut-in cases) at ``freq``."""
    fork: bool = True
    """Follow the first unsafe verdict's two branches (latched now / not yet) apart."""
    latch_block: int = 1000
    """Latched branches whose first unsafe steps fall in one block of this many steps are
    merged into one (their hull); 1 keeps every latch step apart (exact reaction timing)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.freq, (int, float)) and 10.0 <= self.freq <= 1000.0):
            raise ValueError(f"freq {self.freq!r}: expected 10 to 1000 Hz (dt 0.001 to 0.1 s)")
        if not (isinstance(self.n_steps, int) and self.n_steps >= 1):
            raise ValueError(f"n_steps {self.n_steps!r}: expected a positive integer")
        if not (isinstance(self.latch_block, int) and self.latch_block >= 1):
            raise ValueError(f"latch_block {self.latch_block!r}: expected an integer ≥ 1")
        if not isinstance(self.fork, bool):
            raise ValueError(f"fork {self.fork!r}: expected a boolean")


def settings_for(case: Case, dt: float = 0.1) -> ProofSettings:
    """The proof settings of ``case`` at time step ``dt`` (s), over the case's horizon."""
    freq = 1.0 / dt
    return ProofSettings(freq=freq, n_steps=steps_for(case.horizon, freq))


def si_box(case: Case, lo: np.ndarray, hi: np.ndarray) -> dict[str, iv.Interval]:
    """Display-unit boxes → SI intervals that contain every converted point (a km/h division
    or g multiplication is rounded: those bounds are widened by one ulp)."""
    theta = {}
    for i, name in enumerate(case.space.names):
        p = case.space[name]
        a, b = p.to_si(lo[:, i]), p.to_si(hi[:, i])
        if p.unit in ("km/h", "g"):
            a, b = np.nextafter(a, -np.inf), np.nextafter(b, np.inf)
        theta[name] = iv.Interval(a, b)
    return theta


def prove(case: Case, model: SafetyModel, lo: np.ndarray, hi: np.ndarray,
          settings: ProofSettings = ProofSettings()) -> tuple[np.ndarray, np.ndarray]:
    """Verdict (SAFE/UNSAFE/UNDECIDED) and reason code of every box ``lo[i] ≤ θ ≤ hi[i]``."""
    n_boxes = lo.shape[0]
    verdict = np.full(n_boxes, UNDECIDED, dtype=np.int8)
    reason = np.zeros(n_boxes, dtype=np.int8)
    if n_boxes == 0:
        return verdict, reason
    run = _Run(case, model, lo, hi, settings)
    run.simulate()
    # Box verdicts from their branches: all SAFE → SAFE, all UNSAFE → UNSAFE.
    has = run.has
    safe = has[:, SAFE] & ~has[:, UNSAFE] & ~has[:, UNDECIDED]
    unsafe = has[:, UNSAFE] & ~has[:, SAFE] & ~has[:, UNDECIDED]
    verdict[safe] = SAFE
    verdict[unsafe] = UNSAFE
    reason[safe | unsafe] = run.reason[safe | unsafe]
    return verdict, reason


class _Run:
    """One interval simulation of a batch of boxes, rows = branches of boxes."""

    def __init__(self, case: Case, model: SafetyModel, lo: np.ndarray, hi: np.ndarray,
                 settings: ProofSettings) -> None:
        self.case, self.model, self.settings = case, model, settings
        self.freq = settings.freq
        self.dt = 1.0 / settings.freq
        theta = si_box(case, lo, hi)
        world = case.build(INTERVAL, DEFAULT, model, theta, None, settings.freq,
                           settings.n_steps)
        if not isinstance(world, ExactWorld):
            raise ValueError(f"case {case.name}: certification needs the default-profile world")
        self.world = world
        self.controller = Controller(model, DEFAULT, settings.freq)
        n = lo.shape[0]
        self.n_boxes = n
        self.has = np.zeros((n, 3), dtype=bool)  # per box: a branch ended UNDECIDED/SAFE/UNSAFE
        self.reason = np.zeros(n, dtype=np.int8)
        self.direct = model.direct
        # The invariants of models/invariants.py: common reaction, holding at deceleration 0.
        reaction, lemmas = self.reaction, self.lemmas
        self.invariants = (reaction is not None and reaction.hold_decel == 0
                           and lemmas is not None
                           and lemmas.lateral_holds(np.zeros(1)) is not None)

    @functools.cached_property
    def reaction(self) -> ReactionParams | None:
        """The reaction of a rule (None: a direct controller)."""
        return self.model.reaction if isinstance(self.model, SafetyRule) else None

    @functools.cached_property
    def lemmas(self) -> CertificationLemmas | None:
        """The model's certification lemmas (None: it declares none)."""
        return self.model if isinstance(self.model, CertificationLemmas) else None

    def _end(self, rows: np.ndarray, outcome: int, why: str) -> None:
        boxes = self.origin[rows]
        self.has[boxes, outcome] = True
        if outcome != UNDECIDED:
            self.reason[boxes] = _R[why]
        self.done[rows] = True

    def simulate(self) -> None:
        ops = INTERVAL
        world = self.world
        like = world.plan_speed
        state = world.initial(ops)
        cstate = self.controller.initial_state(ops, like)
        n_others = len(world.others)
        self.origin = np.arange(self.n_boxes)
        self.done = np.zeros(self.n_boxes, dtype=bool)
        maybe_hit = np.zeros(self.n_boxes, dtype=bool)
        quiet = np.zeros(self.n_boxes, dtype=np.int64)  # samples since contact was possible
        since = np.zeros(self.n_boxes, dtype=np.int64)  # samples since it first was
        # The first other vehicle's lateral gap (upper bound) and lateral speed toward the ego
        # (lower bound) at the previous sample, for the cruise argument (none before k = 0).
        before = np.stack([np.full(self.n_boxes, np.inf), np.full(self.n_boxes, -np.inf)])
        armed = np.zeros((n_others, self.n_boxes), dtype=bool)
        halves = [(world.ego_shape.length + o.shape.length) / 2 for o in world.others]
        constant = all(o.constant_speed for o in world.others)
        hold_steps = self.controller.hold_steps
        n_steps = self.settings.n_steps
        since_retire = 0
        for k in range(n_steps + 1):
            ego, targets = world.observe(ops, state, k)
            # -- contact at sample k, and the crossing certificate -------------------------------
            hit = np.zeros(self.origin.shape[0], dtype=bool)
            crossed = np.zeros_like(hit)
            possible = np.zeros_like(hit)
            speed_hi = iv.as_interval(ego.speed).hi
            for i, tgt in enumerate(targets):
                sep = iv.maximum(tgt.lon_sep, tgt.lat_gap)
                c = iv.as_bool_interval(sep < 0.0)
                # A NaN bound compares false both ways: count it as possible contact.
                unknown = np.isnan(sep.lo) | np.isnan(sep.hi)
                hit |= c.certainly_true & ~unknown
                possible |= c.can_true | unknown
                gap = iv.as_interval(tgt.gap)
                overlap = iv.as_interval(tgt.lat_gap).hi < 0.0
                slow = self.dt * np.maximum(speed_hi, iv.as_interval(tgt.speed).hi) \
                    < 2 * halves[i]
                crossed |= armed[i] & overlap & slow & (gap.hi < 0.0)
                # Armed: overlapping laterally, and not yet past (gap > −(L_ego + L_other)):
                # a point with gap < 0 is in contact now, one with gap ≥ 0 must cross later.
                armed[i] = (armed[i] | (gap.lo > -2 * halves[i])) & overlap & slow
            live = ~self.done
            self._end(np.flatnonzero(live & hit), UNSAFE, "contact")
            self._end(np.flatnonzero(live & ~hit & crossed), UNSAFE, "crossing")
            maybe_hit |= possible
            # Possibly hit, and no contact possible for GIVE_UP steps since: only an UNSAFE
            # proof could still come, and it would need a later certain contact; stop trying
            # (an UNDECIDED verdict is always sound).
            quiet = np.where(possible, 0, quiet + 1)
            since = np.where(maybe_hit, since + 1, 0)
            self._end(np.flatnonzero(~self.done & maybe_hit & ((quiet >= GIVE_UP)
                                                              | (since > GIVE_UP_HIT))),
                      UNDECIDED, "none")
            live = ~self.done
            if k == n_steps:
                self._end(np.flatnonzero(live & ~maybe_hit), SAFE, "clear")
                self._end(np.flatnonzero(live & maybe_hit), UNDECIDED, "none")
                break
            # -- exits that prove no later contact ------------------------------------------
            if not self.direct and constant:
                receding, invariant, passed = self._forever(world, state, cstate, ego,
                                                            targets, k, hold_steps, before)
                forever = receding | invariant | passed
                self._end(np.flatnonzero(live & receding & ~maybe_hit), SAFE, "receding")
                self._end(np.flatnonzero(live & passed & ~receding & ~maybe_hit), SAFE,
                          "passed")
                self._end(np.flatnonzero(live & invariant & ~receding & ~passed & ~maybe_hit),
                          SAFE, "invariant")
                # Possibly hit already, never again: neither verdict can be proven any more.
                self._end(np.flatnonzero(live & forever & maybe_hit), UNDECIDED, "none")
            # A box with branches of different outcomes is undecided: stop its other rows.
            mixed = self.has[:, UNDECIDED] | (self.has[:, SAFE] & self.has[:, UNSAFE])
            self.done |= mixed[self.origin]
            if targets:
                before = np.stack([iv.as_interval(targets[0].lat_gap).hi
                                   + np.zeros(self.origin.shape[0]),
                                   iv.as_interval(targets[0].lat_speed_toward).lo
                                   + np.zeros(self.origin.shape[0])])
            since_retire += 1
            if self.done.all():
                return
            if self.done.mean() >= RETIRE_SHARE or (since_retire >= 16 and self.done.any()):
                keep = np.flatnonzero(~self.done)
                world, state, cstate = self._take(world, state, cstate, keep)
                maybe_hit, armed, quiet, since = (maybe_hit[keep], armed[:, keep], quiet[keep],
                                                   since[keep])
                before = before[:, keep]
                ego, targets = world.observe(ops, state, k)
                since_retire = 0
            # -- control, with the first verdict split into its two branches -----------------
            command, new_cstate = self.controller.step(ops, k, ego, targets, cstate)
            split = np.zeros(self.origin.shape[0], dtype=bool)
            if self.settings.fork and not self.direct:
                fresh = iv.as_bool_interval(cstate.latched).certainly_false
                split = fresh & iv.as_bool_interval(new_cstate.unsafe).undecided & ~self.done
            if not split.any():
                cstate = new_cstate
                state = world.advance(ops, state, k, command)
                continue
            # The points that turn unsafe now (latched from here on) and those that do not
            # (still tracking): each branch exact in its discrete state.
            rows = np.flatnonzero(split)
            m = rows.shape[0]
            twice = np.concatenate([rows, rows])
            sub_world = world.take(twice)
            sub_state = world.take_state(state, twice)
            sub_c = Controller.take_state(cstate, twice)
            sub_ego, sub_targets = sub_world.observe(ops, sub_state, k)
            may_true = np.arange(2 * m) < m
            sub_command, sub_c = self.controller.step(ops, k, sub_ego, sub_targets, sub_c,
                                                      allow=(may_true, ~may_true))
            sub_state = sub_world.advance(ops, sub_state, k, sub_command)
            state = world.advance(ops, state, k, command)
            # Rows `rows` continue as the "not yet" branch; the "now" branch joins the box's
            # latched row (hull), or becomes it.
            later = np.arange(m, 2 * m)
            state = _assign(state, rows, sub_state, later)
            cstate = _assign(new_cstate, rows, sub_c, later)
            now = np.arange(m)
            state = _concat(state, sub_world.take_state(sub_state, now))
            cstate = _concat(cstate, Controller.take_state(sub_c, now))
            index = np.concatenate([np.arange(self.origin.shape[0]), rows])
            self.origin, self.done = self.origin[index], self.done[index]
            maybe_hit, armed, quiet, since = (maybe_hit[index], armed[:, index], quiet[index],
                                               since[index])
            before = before[:, index]
            world = world.take(index)
            # Merge the latched rows of each box that branched now into one (hull of their
            # enclosures); only those boxes, so that a box's verdict does not depend on the
            # other boxes of its batch.
            branched = np.zeros(self.n_boxes, dtype=bool)
            branched[self.origin[rows]] = True
            latched_rows = (iv.as_bool_interval(cstate.latched).certainly_true & ~self.done
                            & branched[self.origin])
            order = np.flatnonzero(latched_rows)
            # Rows of a box whose first unsafe steps fall in the same block of latch_block
            # steps merge: fewer rows, wider ones.
            block = np.floor(iv.as_interval(cstate.clock).lo[order] / self.settings.latch_block)
            boxes_of = self.origin[order]
            by = np.lexsort((block, boxes_of))  # by box, then by block: never across boxes
            order, boxes_of, block = order[by], boxes_of[by], block[by]
            first = np.ones(order.shape[0], dtype=bool)
            first[1:] = (boxes_of[1:] != boxes_of[:-1]) | (block[1:] != block[:-1])
            if first.all():
                continue
            starts = np.flatnonzero(first)
            keep = np.concatenate([np.flatnonzero(~latched_rows), order[starts]])
            state = _merge(state, order, starts, keep)
            cstate = _merge(cstate, order, starts, keep)
            hit_m = np.logical_or.reduceat(maybe_hit[order], starts)
            armed_m = np.logical_and.reduceat(armed[:, order], starts, axis=1)
            n_other = keep.shape[0] - starts.shape[0]
            maybe_hit = np.concatenate([maybe_hit[keep[:n_other]], hit_m])
            quiet = np.concatenate([quiet[keep[:n_other]],
                                    np.minimum.reduceat(quiet[order], starts)])
            since = np.concatenate([since[keep[:n_other]],
                                    np.maximum.reduceat(since[order], starts)])
            armed = np.concatenate([armed[:, keep[:n_other]], armed_m], axis=1)
            before = np.concatenate([before[:, keep[:n_other]], np.stack([
                np.maximum.reduceat(before[0, order], starts),
                np.minimum.reduceat(before[1, order], starts)])], axis=1)
            self.origin, self.done = self.origin[keep], self.done[keep]
            world = world.take(keep)

    def _forever(self, world: ExactWorld, state: ExactState, cstate: ControllerState,
                 ego: EgoObs, targets: list[TargetObs], k: int, hold_steps: int,
                 before: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows where no later sample can have contact: by the receding argument, by the
        model's terminal invariant, and by the passed argument."""
        speed = iv.as_interval(ego.speed)
        latch = iv.as_bool_interval(cstate.latched)
        latched = latch.certainly_true
        never_faster = latched | (iv.as_interval(state.speed_error).lo >= 0.0)
        receding = never_faster.copy()
        for tgt in targets:
            receding &= (iv.as_interval(tgt.gap).lo > 0.0) & (
                speed.hi <= iv.as_interval(tgt.speed).lo)
        # Steps of reaction delay left at most (the delay releases at hold_decel).
        hold_left = np.maximum(iv.as_interval(cstate.clock).hi + hold_steps - k, 0.0)
        passed = self._passed(world, ego, targets, latch, hold_left)
        none = np.zeros_like(receding)
        lemmas = self.lemmas
        if not self.invariants or lemmas is None or len(targets) != 1:
            return receding, none, passed
        tgt = targets[0]
        other = world.others[0]
        # The model's lateral condition holds at every later sample: the lateral gap never
        # grows again (ego in its lane) and already satisfies it, and the lateral speed toward
        # the ego (where the condition depends on it) can only grow until the vehicle stops
        # at the lane's centre.
        monotone = other.lateral_monotone and not world.escape_lanes
        approach = other.approach_monotone and not world.escape_lanes
        settled = monotone & _rows(lemmas.lateral_holds(
            iv.as_interval(tgt.lat_gap).hi,
            iv.as_interval(tgt.lat_speed_toward).lo if approach else None))
        ahead = settled & (iv.as_interval(tgt.speed).lo >= 0.0)
        closing = speed - tgt.speed
        inv = ahead & latched & _rows(lemmas.reacted_invariant(
            tgt.gap, closing, iv.as_interval(cstate.decel).lo, self.dt,
            np.where(latched, hold_left, 0.0)))
        cruising = (iv.as_bool_interval(cstate.latched).certainly_false
                    & (iv.as_interval(state.speed_error).lo == 0.0)
                    & (iv.as_interval(state.speed_error).hi == 0.0))
        if cruising.any() and k > 0:
            # The cruise argument uses the verdict of the step before the first unsafe one,
            # which may be this one: the lateral condition must already have held at k − 1.
            was_settled = monotone & _rows(lemmas.lateral_holds(
                before[0], before[1] if approach else None))
            # ... and the ego was not ahead then (a safe verdict with the ego ahead bounds no
            # gap): cruising, the gap at k − 1 is gap_k + w·dt > −half (the other's centre
            # ahead).  Later, the ego cannot get ahead unlatched: with w⁺·dt < half the gap
            # passes through (−half, 0], where the verdict is unsafe, before it could.
            closing_now = iv.as_interval(closing)
            half = (world.ego_shape.length + other.shape.length) / 2
            was_ahead = ((iv.as_interval(tgt.gap).lo + np.minimum(closing_now.lo, 0.0)
                          * self.dt > -half)
                         & (np.maximum(closing_now.hi, 0.0) * self.dt < half))
            enters = lemmas.cruise_invariant(speed, tgt.speed, self.dt, hold_steps)
            if enters is not None:
                inv |= ahead & was_settled & was_ahead & cruising & enters
        return receding, inv, passed

    def _passed(self, world: ExactWorld, ego: EgoObs, targets: list[TargetObs],
                latch: iv.BoolInterval, hold_left: np.ndarray) -> np.ndarray:
        """Rows with every other vehicle certainly behind the ego's rear (gap < −(L_ego +
        L_other)) at a constant speed no higher than the ego's lowest reachable speed.

        Every later verdict is safe (``safe_when_ahead``) while that holds, and it holds by
        induction: the ego never brakes, so its speed stays ≥ that bound ≥ the other's, and the
        gap never grows.  Latched: acceleration 0, or −hold_decel for at most ``hold_left``
        more steps.  Not latched: it never latches; tracking moves the speed monotonically
        toward the plan (the rate limit never overshoots), so it stays ≥ min(speed, plan).
        """
        lemmas, reaction = self.lemmas, self.reaction
        if lemmas is None or not lemmas.safe_when_ahead or reaction is None:
            return np.zeros(latch.can_true.shape[0], dtype=bool)
        speed = iv.as_interval(ego.speed)
        hold_decel = reaction.hold_decel
        # (the release per step rounded outward, like every other product of the kernel)
        lowest_latched = (speed - iv.Interval(hold_left) * (iv.Interval(hold_decel) * self.dt)
                          ).lo if hold_decel > 0 else speed.lo
        lowest_free = np.minimum(speed.lo, iv.as_interval(world.plan_speed).lo)
        lowest = np.minimum(np.where(latch.can_true, lowest_latched, np.inf),
                            np.where(latch.can_false, lowest_free, np.inf))
        passed = np.ones(speed.lo.shape[0], dtype=bool)
        for tgt, other in zip(targets, world.others):
            half = (world.ego_shape.length + other.shape.length) / 2
            passed &= (iv.as_interval(tgt.gap).hi < -2 * half) & (
                iv.as_interval(tgt.speed).hi <= lowest)
        return passed

    def _take(self, world: ExactWorld, state: ExactState, cstate: ControllerState,
              index: np.ndarray) -> tuple[ExactWorld, ExactState, ControllerState]:
        self.origin = self.origin[index]
        self.done = self.done[index]
        return (world.take(index), world.take_state(state, index),
                Controller.take_state(cstate, index))


def _rows(flags: np.ndarray | None) -> np.ndarray | bool:
    """A lemma's rows; None (the model has no such lemma) proves none."""
    return False if flags is None else flags


# --- row operations on the interval states (dataclasses of Interval / BoolInterval fields) --------


def _fields(state: Any) -> list[str]:
    return [f.name for f in dataclasses.fields(state) if f.name != "memory"]


Bounds = tuple[np.ndarray, np.ndarray]
"""An Interval's (lo, hi) or a BoolInterval's (can_true, can_false)."""


def _fieldwise(fn: Any, state: Any, *others: Any) -> Any:
    """``state`` with every interval field replaced by ``fn(bounds, other_bounds, boolean)``:
    its bounds, the same field's bounds in each of ``others``, and whether it is boolean."""
    out: dict[str, Any] = {}
    for name in _fields(state):
        v = getattr(state, name)
        if not isinstance(v, (iv.Interval, iv.BoolInterval)):
            raise TypeError(f"state field {name}: {type(v).__name__} is not an interval")
        boolean = isinstance(v, iv.BoolInterval)
        a, b = fn(_bounds(v), [_bounds(getattr(o, name)) for o in others], boolean)
        out[name] = iv.BoolInterval(a, b) if boolean else iv.Interval(a, b)
    return dataclasses.replace(state, **out)


def _bounds(x: Any) -> Bounds:
    return (x.can_true, x.can_false) if isinstance(x, iv.BoolInterval) else (x.lo, x.hi)


def _assign(state: Any, rows: np.ndarray, source: Any, source_rows: np.ndarray) -> Any:
    """``state`` with its rows ``rows`` replaced by ``source``'s rows ``source_rows``."""

    def fn(mine: Bounds, theirs: list[Bounds], boolean: bool) -> Bounds:
        a, b = np.array(np.broadcast_to(mine[0], mine[0].shape)), mine[1].copy()
        a[rows], b[rows] = theirs[0][0][source_rows], theirs[0][1][source_rows]
        return a, b

    return _fieldwise(fn, state, source)


def _concat(state: Any, more: Any) -> Any:
    def fn(mine: Bounds, theirs: list[Bounds], boolean: bool) -> Bounds:
        return (np.concatenate([mine[0], theirs[0][0]]),
                np.concatenate([mine[1], theirs[0][1]]))

    return _fieldwise(fn, state, more)


def _merge(state: Any, order: np.ndarray, starts: np.ndarray, keep: np.ndarray) -> Any:
    """Rows ``keep[:-len(starts)]`` as they are, then one hull per group of ``order``."""
    n_other = keep.shape[0] - starts.shape[0]

    def fn(mine: Bounds, theirs: list[Bounds], boolean: bool) -> Bounds:
        a, b = mine
        if boolean:  # can_true, can_false: either is possible if it is in any branch
            ga = np.logical_or.reduceat(a[order], starts)
            gb = np.logical_or.reduceat(b[order], starts)
        else:
            ga = np.minimum.reduceat(a[order], starts)
            gb = np.maximum.reduceat(b[order], starts)
        return (np.concatenate([a[keep[:n_other]], ga]),
                np.concatenate([b[keep[:n_other]], gb]))

    return _fieldwise(fn, state)
