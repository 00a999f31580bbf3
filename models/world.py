"""The default-profile world: the ego and scripted other vehicles in relative coordinates.

The other vehicles' motion is given by closed forms in time, built by a case from its
parameters: for each, ``front(t)``, the bumper gap it would have to an ego that follows its
plan (its planned speed from t = 0), so the gap is ``front(t) + lag`` where ``lag`` is how far
the ego has fallen behind its plan.  The state carried and rounded from step to step is only the
ego's: speed, last acceleration, speed error, lag and the start step of its lane change.  While
the ego cruises on its plan the lag stays exactly 0, so the gap is the case's closed form (for
the cut-in ``dx0 − (v_ego − v_cut)(t − t0)``, each speed once): interval enclosures stay tight
and a vehicle started exactly at a model's safe distance stays exactly there.  The ego
integrates exactly (:mod:`models.kinematics`); its lane change is the minimum-jerk profile of
:mod:`models.lane_change`, a closed form of the time since its start, which is an integer step
index (exact under interval arithmetic).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from models import kinematics, lane_change
from models.base import EgoObs, TargetObs, VehicleShape
from models.controller import NEVER, Command, Controller, ControllerState
from models.lane_change import LaneChangeParams
from models.measures.recorder import Recorder
from models.ops import NUMPY, Bool, Ops, Value

TimeFn = Callable[[Ops, float], Value]


@dataclass
class ScriptedVehicle:
    """Another vehicle whose motion does not depend on the ego (closed forms of time t, s)."""

    front: TimeFn
    """m, signed bumper gap at time t to an ego that follows its plan (positive = ahead); the
    gap to the ego is front(t) + lag(t)."""
    speed: TimeFn
    """m/s, longitudinal speed at time t."""
    lateral: TimeFn
    """m, lateral position of the centre at time t (ego lane centre y = 0, left positive)."""
    lateral_speed: TimeFn
    """m/s, lateral speed at time t (left positive)."""
    shape: VehicleShape = field(default_factory=VehicleShape)
    visible: Callable[[Ops, float], Bool] | None = None
    """Whether the ego perceives the vehicle at time t (None: always)."""
    tested: Callable[[Ops, float], Bool] | None = None
    """Whether contact with it counts at time t (None: always; a recorded replay's vehicles
    that started behind the ego cannot react to it, see cases/recorded_cut_in.py)."""
    hazard: Callable[[Ops, float], Bool] | None = None
    """Whether the vehicle is a hazard a driver reacts to at sight at time t (braking leader,
    stopped car); None: never."""
    lateral_settled: Callable[[Ops, float], Bool] | None = None
    """True once the vehicle's lateral motion is over for good (used to retire scenarios)."""
    never_accelerates: bool = True
    """The scripted longitudinal speed is non-increasing (used to retire scenarios)."""
    constant_speed: bool = True
    """The scripted longitudinal speed is constant."""
    lateral_monotone: bool = False
    """Its lateral gap to an ego that keeps its lane never increases (a cut-in: it moves toward
    the ego lane's centre and stays there); used by certification's terminal invariants."""
    approach_monotone: bool = False
    """While it moves toward the ego lane's centre its lateral speed toward the ego never
    decreases, and it stops there (lateral gap −(w_ego + w_other)/2): with
    ``lateral_monotone``, every later lateral gap is ≤ the current one at a lateral speed
    toward the ego ≥ the current one, or the vehicle sits at the centre (certification)."""
    name: str = "other"


@dataclass
class ExactState:
    ego_speed: Value
    ego_accel: Value
    speed_error: Value
    """m/s, ego speed minus planned speed, integrated alongside the speed."""
    lag: Value
    """m, how far the ego is behind its plan: v_plan·t − X_ego (0 while it cruises)."""
    lane_change_start: Value
    """Sample index at which the ego's lane change started (NEVER: none)."""


@dataclass
class ExactWorld:
    """Ego + scripted vehicles with exact kinematics (a :class:`~models.world_interface.World`
    of :class:`ExactState`)."""

    ego_speed0: Value
    plan_speed: Value
    others: list[ScriptedVehicle]
    n_steps: int
    freq: float
    ego_shape: VehicleShape = field(default_factory=VehicleShape)
    escape_lanes: tuple[int, ...] = ()
    """Lanes the ego may change to (-1 right, +1 left); the first one is used."""
    maneuver: LaneChangeParams = field(default_factory=LaneChangeParams)
    rebuild: Callable[[Any], ExactWorld] | None = None
    """The same world for a subset of the scenarios (batch compaction; numeric and interval
    backends): the case builds it again from the subset's parameters, as the other vehicles'
    closed forms are closures over them."""
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    """Per-scenario outputs the case computes up front (numeric backend)."""

    @property
    def dt(self) -> float:
        return 1.0 / self.freq

    def initial(self, ops: Ops) -> ExactState:
        return ExactState(
            ego_speed=self.ego_speed0,
            ego_accel=ops.full(self.ego_speed0, 0.0),
            speed_error=self.ego_speed0 - self.plan_speed
            if self.ego_speed0 is not self.plan_speed
            else ops.full(self.ego_speed0, 0.0),
            lag=ops.full(self.ego_speed0, 0.0),
            lane_change_start=ops.full(self.ego_speed0, NEVER),
        )

    def ego_lateral(self, ops: Ops, state: ExactState, k: int) -> tuple[Value, Value, Bool]:
        """Lateral position and speed of the ego at sample k, and whether it changes lane."""
        if not self.escape_lanes:
            return 0.0, 0.0, False
        return self.lateral_after(ops, state.lane_change_start, k, self.escape_lanes[0])

    def lateral_after(self, ops: Ops, start: Value, k: int, lane: int
                      ) -> tuple[Value, Value, Bool]:
        """Ego lateral position, speed and "changing" flag at sample k for a lane change to
        ``lane`` started at sample index ``start`` (NEVER: none)."""
        m = self.maneuver
        duration = m.duration
        # Normalised time since the start, non-increasing in the (integer) start index.
        s = ops.monotone(lambda st: (k - st) / (self.freq * duration), (start,), (-1,))
        y = lane * m.lateral_distance * lane_change.progress(ops, s)
        vy = lane * m.lateral_distance / duration * lane_change.progress_rate(ops, s)
        return y, vy, start <= k

    def observe(self, ops: Ops, state: ExactState, k: int) -> tuple[EgoObs, list[TargetObs]]:
        t = k * self.dt
        y_ego, vy_ego, changing = self.ego_lateral(ops, state, k)
        elapsed = None
        if self.escape_lanes and ops.exact:
            elapsed = np.where(changing, (k - state.lane_change_start) / self.freq, -1.0)
        ego = EgoObs(speed=state.ego_speed, accel=state.ego_accel,
                     speed_error=state.speed_error, shape=self.ego_shape,
                     plan_speed=self.plan_speed, lateral=y_ego, lateral_speed=vy_ego,
                     escape_lanes=self.escape_lanes, changing_lane=changing,
                     lane_change_elapsed=elapsed)
        targets = []
        for other in self.others:
            half = (self.ego_shape.length + other.shape.length) / 2
            gap = other.front(ops, t) + state.lag
            y = other.lateral(ops, t)
            vy = other.lateral_speed(ops, t)
            side = (self.ego_shape.width + other.shape.width) / 2
            if self.escape_lanes:
                offset = y - y_ego
                lat_gap = ops.abs(offset) - side
                toward = ops.where(offset > 0, vy_ego - vy, vy - vy_ego)
            else:  # the ego keeps y = 0: |y| alone keeps the enclosure tight
                lat_gap = ops.abs(y) - side
                toward = ops.where(y > 0, -vy, vy)
            centre = gap + half
            visible = True if other.visible is None else other.visible(ops, t)
            targets.append(
                TargetObs(
                    gap=gap,
                    centre_distance=centre,
                    # |centre| - half, written so that the gap appears once (tight intervals).
                    lon_sep=ops.maximum(gap, -gap - 2 * half),
                    lat_gap=lat_gap,
                    speed=other.speed(ops, t),
                    lat_speed_toward=toward,
                    ego_ahead=centre < 0,
                    lateral=y,
                    lateral_speed=vy,
                    visible=visible,
                    shape=other.shape,
                    hazard=False if other.hazard is None else other.hazard(ops, t),
                    tested=True if other.tested is None else other.tested(ops, t),
                )
            )
        return ego, targets

    def advance(self, ops: Ops, state: ExactState, k: int, command: Command) -> ExactState:
        accel = command.accel
        dt = self.dt
        v = state.ego_speed
        # The lag grows by plan·dt − displacement = −speed_error·dt − extra: written with the
        # speed error (its own state, exactly 0 while cruising) so that the plan speed and the
        # ego's speed, both as wide as the box's v_ego, do not meet in an interval difference.
        extra = kinematics.extra_displacement(ops, v, accel, dt)
        applied = kinematics.applied_accel(ops, v, accel, dt)
        start = state.lane_change_start
        if self.escape_lanes and command.lane_change is not None:
            # One lane change at most: the first request latches its start index.
            start = ops.where(start < NEVER, start, ops.where(command.lane_change, float(k),
                                                              NEVER))
        return ExactState(
            ego_speed=kinematics.next_speed(ops, v, accel, dt),
            ego_accel=applied,
            speed_error=state.speed_error + applied * dt,
            lag=state.lag - (state.speed_error * dt + extra),
            lane_change_start=start,
        )

    def finished(self, state: ExactState, k: int, ego: EgoObs, targets: list[TargetObs],
                 controller: Controller, cstate: ControllerState, rec: Recorder) -> Any:
        """Numeric: scenarios whose every measure is final at sample k.

        - contact: the run ends there (default profile);
        - settled behind: reacted, delay over, holding a constant speed after a "safe" verdict,
          strictly slower than every vehicle ahead (clear, constant speed, done moving
          laterally), or at rest behind vehicles that never speed up: every gap grows and the
          model stays "safe" (``stays_safe_receding``);
        - passed: ego ahead of every vehicle, clear by at least the robustness so far, no
          slower than any, not accelerating (every check says "safe" when the ego is ahead).
        """
        t = k * self.dt
        latched = cstate.latched
        hold_done = controller.hold_done(cstate, k)
        quiet = (state.ego_accel == 0) & ((latched & hold_done)
                                         | (~latched & (state.speed_error == 0)))
        if self.escape_lanes:
            # The ego's own lateral motion must be over (or never start: a model that changes
            # lanes could still start one, so only finished lane changes count as settled).
            done_by = state.lane_change_start + self.maneuver.duration * self.freq
            settled_ego = done_by <= k
            if not controller.changes_lanes:
                settled_ego |= state.lane_change_start >= NEVER
            quiet &= settled_ego
        at_rest = (state.ego_speed == 0) & quiet & latched
        cruising = quiet & latched & ~cstate.unsafe
        if not controller.stays_safe_receding:
            cruising &= False
        passed = quiet.copy()
        for other, tgt in zip(self.others, targets):
            settled = (other.lateral_settled(NUMPY, t) if other.lateral_settled is not None
                       else False)
            clear = ~tgt.ego_ahead & (tgt.gap > 0) & settled
            at_rest &= clear & other.never_accelerates
            cruising &= clear & other.constant_speed & (ego.speed < tgt.speed)
            passed &= (tgt.ego_ahead & (tgt.lon_sep > 0) & (tgt.lon_sep >= rec.robustness)
                       & (ego.speed >= tgt.speed) & other.never_accelerates)
        return rec.closed | at_rest | cruising | passed

    def untested(self, state: ExactState, k: int) -> None:
        """Every sample is tested (the run ends at the horizon or at the first contact)."""
        return None

    def ends_at(self, k: int) -> None:
        return None

    def ended_after(self, state: ExactState, rec: Recorder) -> None:
        return None

    def take(self, keep: Any) -> ExactWorld:
        if self.rebuild is None:
            raise ValueError("this world cannot be compacted (build it with Case.build)")
        return self.rebuild(keep)

    @staticmethod
    def take_state(state: ExactState, keep: Any) -> ExactState:
        return ExactState(
            ego_speed=state.ego_speed[keep],
            ego_accel=state.ego_accel[keep],
            speed_error=state.speed_error[keep],
            lag=state.lag[keep],
            lane_change_start=state.lane_change_start[keep],
        )

    def applied_accel(self, state: ExactState) -> Value:
        return state.ego_accel

    def positions(self, ops: Ops, state: ExactState, k: int) -> dict[str, Value]:
        """Absolute positions for traces: ego at x = travelled distance, y = 0."""
        t = k * self.dt
        y_ego, _, _ = self.ego_lateral(ops, state, k)
        ego_x = self.plan_speed * t - state.lag
        out: dict[str, Value] = {"ego_x": ego_x, "ego_y": ego_x * 0.0 + y_ego}
        for i, other in enumerate(self.others):
            half = (self.ego_shape.length + other.shape.length) / 2
            out[f"other{i}_x"] = self.plan_speed * t + other.front(ops, t) + half
            out[f"other{i}_y"] = other.lateral(ops, t)
            out[f"other{i}_v"] = other.speed(ops, t)
        return out
