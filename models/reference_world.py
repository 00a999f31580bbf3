"""The ``jrc``-profile world: the JRC reference's absolute-coordinate arithmetic, vectorised.

As the reference: the other vehicles' positions are its precomputed profiles, evaluated
literally (``cumsum(profile) / freq + x0``); the ego integrates semi-implicitly, ``v[k+1]``
from its model, then ``x[k+1] = x[k] + v[k+1] / freq``; the model sees sample k; gaps are
formed in the reference's order of operations.  Numeric backend only: the sample counts of the
reference's profiles depend on the parameters, which neither a symbolic expression nor an
interval box can follow.

Profiles are stored as time-major tables shared by every scenario with the same ingredients
(e.g. one lateral table per lateral speed): a step gathers one row per table, so no
``time × scenarios`` array is ever built.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models.base import EgoObs, TargetObs, VehicleShape
from models.controller import Command, Controller, ControllerState
from models.measures.recorder import Recorder

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]
B = NDArray[np.bool_]


def settled_from(lat_gap_rows: F64, toward_rows: F64, last: int) -> I64:
    """Per column: first row from which the lateral gap is constant and nobody moves laterally."""
    rows = lat_gap_rows[: last + 1]
    moving = (toward_rows[: last + 1] != 0) | (rows != rows[-1])
    any_moving = moving.any(axis=0)
    last_moving = rows.shape[0] - 1 - np.argmax(moving[::-1], axis=0)
    return np.where(any_moving, last_moving + 1, 0).astype(np.int64)


NEVER = np.iinfo(np.int64).max // 4


@dataclass
class ReferenceTrack:
    """Precomputed motion of one other vehicle for a batch of scenarios."""

    x_rows: F64
    """(T, C): longitudinal offsets; x[k, s] = x_rows[k, x_index[s]] + x_offset[s]."""
    x_index: I64
    x_offset: F64
    speed_rows: F64
    """(T, C'): longitudinal speeds, indexed by ``speed_index``."""
    speed_index: I64
    lat_gap_rows: F64
    """(T, C''): lateral gap to the ego (ego at y = 0), reference order of operations."""
    toward_rows: F64
    """(T, C''): lateral speed toward the ego (the reference's ``-v_lat``)."""
    ttc_lat_rows: F64
    """(T, C''): the reference's capped lateral TTC (models/measures/ttc_2d.py)."""
    lat_index: I64
    settled_from: I64
    """Per scenario, the first sample from which the lateral motion is over for good."""
    shape: VehicleShape = field(default_factory=VehicleShape)
    reference_cc_unsafe: bool = False
    visible_from: I64 | None = None
    """Per scenario, the first sample at which the ego attends to this vehicle (None: 0)."""
    visible_until: I64 | None = None
    """Per scenario, the first sample at which it no longer does (None: never)."""
    constant_speed: bool = True

    def take(self, keep: B | I64) -> ReferenceTrack:
        def sub(a: I64 | None) -> I64 | None:
            return None if a is None else a[keep]

        return ReferenceTrack(
            self.x_rows, self.x_index[keep], self.x_offset[keep], self.speed_rows,
            self.speed_index[keep], self.lat_gap_rows, self.toward_rows, self.ttc_lat_rows,
            self.lat_index[keep], self.settled_from[keep], self.shape, self.reference_cc_unsafe,
            sub(self.visible_from), sub(self.visible_until), self.constant_speed,
        )

    def attended(self, k: int) -> B | bool:
        if self.visible_from is None and self.visible_until is None:
            return True
        seen = np.ones(self.x_index.shape[0], dtype=bool)
        if self.visible_from is not None:
            seen &= self.visible_from <= k
        if self.visible_until is not None:
            seen &= k < self.visible_until
        return seen


@dataclass
class ReferenceState:
    x: F64
    v: F64
    v_prev: F64
    """The ego's speed one sample earlier (the reference's ``speed[i-1]``, wrapping at 0)."""
    tail: B
    """The run stopped (reference CC "large TTC"); the ego is back on its plan from here."""


@dataclass
class ReferenceWorld:
    """The reference's world (a :class:`~models.world_interface.World` of
    :class:`ReferenceState`)."""

    ego_x0: F64
    plan_speed: F64
    plan_rows: F64
    """(T, C): the ego's pre-filled plan positions (used while not controlled)."""
    plan_index: I64
    others: list[ReferenceTrack]
    last_sample: I64
    """Per scenario, the index of the last sample (never tested for contact)."""
    freq: float
    ego_shape: VehicleShape = field(default_factory=VehicleShape)
    end_at_rest: bool = False
    """The run ends after a step whose sample has the ego at rest (cut-out, car-following)."""
    end_at_contact: bool = False
    """The run ends after the step of the first contact (car-following)."""
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-scenario outputs that the case computes up front (e.g. the leader's own crash)."""

    @property
    def n_steps(self) -> int:
        return int(self.last_sample.max())

    def initial(self, ops: Any = None) -> ReferenceState:
        n = self.ego_x0.shape[0]
        return ReferenceState(
            x=self.ego_x0.copy(),
            v=self.plan_speed.copy(),
            v_prev=self.plan_speed.copy(),
            tail=np.zeros(n, dtype=bool),
        )

    def observe(self, ops: Any, state: ReferenceState, k: int) -> tuple[EgoObs, list[TargetObs]]:
        accel = (state.v - state.v_prev) * self.freq
        ego = EgoObs(speed=state.v, accel=accel, speed_error=state.v - self.plan_speed,
                     shape=self.ego_shape, plan_speed=self.plan_speed)
        half_e = self.ego_shape.length / 2
        targets = []
        for tr in self.others:
            x = tr.x_rows[k].take(tr.x_index) + tr.x_offset
            centre = x - state.x
            half_o = tr.shape.length / 2
            seen = tr.attended(k)
            lat_gap = tr.lat_gap_rows[k].take(tr.lat_index)
            side = (self.ego_shape.width + tr.shape.width) / 2
            targets.append(
                TargetObs(
                    gap=(centre - half_e) - half_o,
                    centre_distance=centre,
                    lon_sep=(np.abs(centre) - half_e) - half_o,
                    lat_gap=lat_gap,
                    speed=tr.speed_rows[k].take(tr.speed_index),
                    lat_speed_toward=tr.toward_rows[k].take(tr.lat_index),
                    ttc_lat=tr.ttc_lat_rows[k].take(tr.lat_index),
                    ego_ahead=state.x > x,
                    lateral=lat_gap + side,  # unsigned: the reference cases keep the ego at 0
                    visible=seen,
                    shape=tr.shape,
                    reference_cc_unsafe=tr.reference_cc_unsafe,
                    # The reference tests contact only with the vehicle its model attends to.
                    tested=seen,
                )
            )
        return ego, targets

    def controlled(self, k: int) -> B | bool:
        """Whether the ego's model runs at step k (cut-out: not before the reveal)."""
        out: B | bool = False
        for tr in self.others:
            seen = tr.attended(k)
            if seen is True:
                return True
            out = out | seen
        return out

    def advance(self, ops: Any, state: ReferenceState, k: int, command: Command) -> ReferenceState:
        v = state.v + command.accel / self.freq
        # The reference clamps at 0 when braking, not during CC's release phase.
        v = np.where(command.holding, v, np.maximum(v, 0.0))
        x = state.x + v / self.freq
        # Not controlled (and after an early stop): the ego is on its pre-filled plan.
        on_plan = state.tail
        controlled = self.controlled(k)
        if controlled is not True:
            on_plan = on_plan | ~np.asarray(controlled)
        if on_plan.any():
            plan_x = self.plan_rows[k + 1].take(self.plan_index)
            x = np.where(on_plan, plan_x, x)
            v = np.where(on_plan, self.plan_speed, v)
        tail = state.tail
        if command.stop_run is not None:
            # The stop takes effect after sample k+1 has been written by this step.
            tail = tail | command.stop_run
        return ReferenceState(x=x, v=v, v_prev=state.v, tail=tail)

    def untested(self, state: ReferenceState, k: int) -> B:
        """The last sample, and every sample after the reference CC's stop."""
        return state.tail | self.ends_at(k)

    def ends_at(self, k: int) -> B:
        return self.last_sample == k

    def ended_after(self, state: ReferenceState, rec: Recorder) -> B | None:
        """Scenarios whose run ends after the step just taken (reference loop breaks)."""
        if not (self.end_at_rest or self.end_at_contact):
            return None
        ended = np.zeros(state.v.shape[0], dtype=bool)
        if self.end_at_rest:
            ended |= state.v_prev == 0  # the speed at the sample of that step
        if self.end_at_contact:
            ended |= rec.contact
        return ended

    def finished(self, state: ReferenceState, k: int, ego: EgoObs, targets: list[TargetObs],
                 controller: Controller, cstate: ControllerState, rec: Recorder) -> Any:
        """Scenarios whose every output is final at sample k (they can leave the batch).

        - contact: the generic measures froze at the contact, whose 2-D TTC is 0; FSM's maxima
          must be 1 already;
        - settled behind: reacted, delay over, holding a constant speed after a "safe" verdict
          (or at rest), strictly slower than every vehicle ahead, which are clear, at constant
          speed and done moving laterally: every gap grows, every later 2-D TTC is 4, and the
          model stays "safe" (``stays_safe_receding``); not for a model that can stop the run
          (the reference CC would then replay its plan);
        - passed: ego ahead of every vehicle by more than a length (2-D TTC 10), no slower,
          holding its speed (every check says "safe" when the ego is ahead);
        - after the reference CC's stop only the 2-D TTC counts: final at 0 or once passed.
        """
        if self.extra:
            # The case's extra outputs depend on where the run ends (cut-out: the leader's
            # crash counts only if it happens before the ego stops): run to the end.
            return np.zeros(state.v.shape[0], dtype=bool)
        min_ttc_2d = rec.running("min_ttc_2d")
        fuzzy_done = (rec.running("max_pfs") >= 1) & (rec.running("max_cfs") >= 1)
        done = rec.contact & (min_ttc_2d == 0) & (fuzzy_done | (not controller.diagnostics))
        steady = (state.v == state.v_prev) & ~state.tail
        behind = steady & cstate.latched & controller.hold_done(cstate, k) & ~cstate.unsafe
        behind &= min_ttc_2d <= 4
        simple = all(tr.visible_from is None and tr.visible_until is None and tr.constant_speed
                     for tr in self.others)
        if controller.stops_runs or not controller.stays_safe_receding or not simple:
            behind &= False
        passed = steady.copy()
        passed_tail = state.tail.copy()
        for tr, t in zip(self.others, targets):
            behind &= (~t.ego_ahead & (t.gap > 0) & (k >= tr.settled_from)
                       & (state.v < t.speed))
            far_ahead = t.ego_ahead & (t.gap < -(self.ego_shape.length + tr.shape.length))
            far_ahead &= state.v >= t.speed
            passed &= far_ahead & (t.lon_sep >= rec.robustness)
            passed_tail &= far_ahead
        if not simple:
            passed &= False
            passed_tail &= False
        return done | behind | passed | passed_tail | (state.tail & (min_ttc_2d == 0))

    def applied_accel(self, state: ReferenceState) -> F64:
        return (state.v - state.v_prev) * self.freq

    def positions(self, ops: Any, state: ReferenceState, k: int) -> dict[str, F64]:
        """Absolute positions for traces (the other car's y from its lateral gap, left side)."""
        out = {"ego_x": state.x, "ego_y": state.x * 0.0}
        for i, tr in enumerate(self.others):
            side = (self.ego_shape.width + tr.shape.width) / 2
            out[f"other{i}_x"] = tr.x_rows[k].take(tr.x_index) + tr.x_offset
            out[f"other{i}_y"] = tr.lat_gap_rows[k].take(tr.lat_index) + side
            out[f"other{i}_v"] = tr.speed_rows[k].take(tr.speed_index)
        return out

    def take(self, keep: B | I64) -> ReferenceWorld:
        return ReferenceWorld(
            self.ego_x0[keep], self.plan_speed[keep], self.plan_rows, self.plan_index[keep],
            [t.take(keep) for t in self.others], self.last_sample[keep], self.freq,
            self.ego_shape, self.end_at_rest, self.end_at_contact,
            {n: v[keep] for n, v in self.extra.items()},
        )

    @staticmethod
    def take_state(state: ReferenceState, keep: B | I64) -> ReferenceState:
        return ReferenceState(state.x[keep], state.v[keep], state.v_prev[keep], state.tail[keep])
