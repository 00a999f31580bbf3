"""The MPC's prediction: the other vehicles' motion and the ego's lateral path over the horizon.

Beside the constant-velocity prediction that is usual for such planners, this one continues
what was observed over the last control step.  Longitudinally, other vehicles keep their speed,
except that a deceleration continues until standstill: a braking car predicted at constant
speed is seen to stop ever later from step to step, and the ego's braking comes too late.
Laterally, a lateral acceleration continues up to a lateral speed of ``other_lateral_speed``
(2 m/s), then the lateral speed is held, until the vehicle reaches the lane centre it is
heading to.  A lateral manoeuvre that has just begun would otherwise be taken for a slow drift
and the cut-in seen a second late; capping at a fixed lateral speed keeps the prediction
consistent from step to step (the cautious case does not keep getting worse while the vehicle
speeds up).  The ego's own lateral motion is its minimum-jerk lane change (the world's,
continued when under way).

Every function is vectorised over the scenarios of a batch; ``times`` are the prediction's
sample times 1..N (``MPCParams.times``), computed once by the planner.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from models.base import LANE_WIDTH, EgoObs, TargetObs
from models.lane_change import progress
from models.ops import NUMPY
from mpc.params import MPCParams

F64 = NDArray[np.float64]
B = NDArray[np.bool_]


@dataclass
class Predicted:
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
    side: float | F64
    """m, the lateral distance below which it and the ego overlap (a number, or (scenarios, 1)
    where the batch's vehicles differ in shape: a recorded replay)."""
    half: float | F64
    """m, half the sum of the two lengths (likewise)."""


def _observed_rate(memory: dict[str, Any], key: str, targets: list[TargetObs], attr: str,
                   n: int, control_period: float) -> F64:
    """(scenarios, vehicles): the change of every vehicle's ``attr`` over the last control step
    per second (0 at the first), its value kept in ``memory[key]``."""
    now = (np.stack([np.broadcast_to(np.asarray(getattr(t, attr), dtype=np.float64), (n,))
                     for t in targets], axis=1) if targets else np.zeros((n, 0)))
    prev = memory.get(key, now)
    memory[key] = now.copy()
    return np.asarray((now - prev) / control_period)


def observed_rates(p: MPCParams, memory: dict[str, Any], targets: list[TargetObs], n: int,
                   control_period: float) -> tuple[F64, F64]:
    """(lateral acceleration, deceleration), m/s², (scenarios, vehicles): every vehicle's rates
    over the last control step (0 at the first), bounded against measurement jumps; the last
    speeds are kept in ``memory``."""
    lateral_accel = np.clip(_observed_rate(memory, "vy_prev", targets, "lateral_speed", n,
                                           control_period),
                            -p.other_lateral_accel, p.other_lateral_accel)
    braking = np.clip(-_observed_rate(memory, "vx_prev", targets, "speed", n, control_period),
                      0.0, p.other_max_decel)
    return lateral_accel, braking


def other_lateral(p: MPCParams, times: F64, y: F64, vy: F64, ay: F64,
                  cap_speed: float | None = None) -> F64:
    """Predicted lateral positions (scenarios, N): the observed lateral acceleration ay while
    it speeds the vehicle up sideways, until ``other_lateral_speed`` (or ``cap_speed``; or the
    current lateral speed, if faster), then constant lateral speed, until the lane centre the
    vehicle is heading to."""
    t = times[None, :]
    y, vy, ay = y[:, None], vy[:, None], ay[:, None]
    direction = np.where(vy != 0, vy, ay)
    speeding_up = ay * direction > 0
    ay = np.where(speeding_up, ay, 0.0)
    cap = np.maximum(np.abs(vy), p.other_lateral_speed if cap_speed is None else cap_speed)
    duration = np.where(speeding_up, (cap - np.abs(vy)) / np.maximum(np.abs(ay), 1e-9), 0.0)
    tau = np.minimum(t, duration)
    path = y + vy * t + ay * tau * (t - tau / 2)
    nearest = y / LANE_WIDTH
    target = np.where(direction < 0, np.floor(nearest + 1e-9), np.ceil(nearest - 1e-9))
    target = np.where(np.abs(target - nearest) < 1e-9, target + np.sign(direction), target)
    target_y = target * LANE_WIDTH
    path = np.clip(path, np.minimum(y, target_y), np.maximum(y, target_y))
    return np.where(direction == 0, y, path)


def ego_lateral(p: MPCParams, times: F64, ego: EgoObs, n: int, lane: int, change: bool,
                delay: float = 0.0) -> F64:
    """Predicted ego lateral positions (scenarios, N): its lane change to ``lane`` (started in
    ``delay`` s when ``change``, else the one under way), or its current lateral position."""
    t = times[None, :]
    m = p.maneuver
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


def predict(p: MPCParams, times: F64, ego: EgoObs, targets: list[TargetObs], n: int,
            lateral_accel: F64, braking: F64, lateral_cap: float | None = None
            ) -> list[Predicted]:
    """Every other vehicle's predicted motion (vectorised over scenarios); the observed rates
    ``lateral_accel`` and ``braking`` (scenarios, vehicles), m/s², as :func:`observed_rates`
    gives them; ``lateral_cap`` (m/s) replaces ``other_lateral_speed``."""
    t = times[None, :]

    def arr(x: Any) -> F64:
        return np.broadcast_to(np.asarray(x, dtype=np.float64), (n,))

    out = []
    for i, tg in enumerate(targets):
        g, cd, v_now = arr(tg.gap)[:, None], arr(tg.centre_distance), arr(tg.speed)[:, None]
        # Longitudinally: an observed deceleration continues until standstill, else the speed
        # is held (a braking car held at its speed is braked for too late, see above).
        b_i = braking[:, i:i + 1]
        t_stop = np.where(b_i > 0, v_now / np.maximum(b_i, 1e-9), np.inf)
        tau = np.minimum(t, t_stop)
        out.append(Predicted(
            visible=np.broadcast_to(np.asarray(tg.visible, dtype=bool), (n,)),
            gap=g, ahead=(cd > 0)[:, None], speed=v_now, lateral=arr(tg.lateral),
            moved=v_now * tau - b_i * tau * tau / 2,
            v=np.maximum(v_now - b_i * t, 0.0),
            path=other_lateral(p, times, arr(tg.lateral), arr(tg.lateral_speed),
                               lateral_accel[:, i], lateral_cap),
            side=_per_scenario((ego.shape.width + tg.shape.width) / 2),
            half=_per_scenario((ego.shape.length + tg.shape.length) / 2)))
    return out


def _per_scenario(value: Any) -> float | F64:
    """A shape's number as is, or its per-scenario values as a column, so that it meets the
    (scenarios, N) predictions row by row."""
    return value if np.ndim(value) == 0 else np.asarray(value, dtype=np.float64)[:, None]
