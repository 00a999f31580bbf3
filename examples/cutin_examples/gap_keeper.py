"""A gap-keeping controller that sets the ego's acceleration itself
(``models.base.DirectController``).

Against the most constraining vehicle in the ego's path (ahead, its near side inside the
ego's lane), a proportional law on the spacing error and the relative speed, the classical
constant-time-gap ACC controller (Rajamani, "Vehicle Dynamics and Control", 2nd ed.,
Springer 2012, ch. 7):

    a_gap = k_gap · (gap − d0 − T · v_ego) + k_speed · (v_other − v_ego)

and with no vehicle in its path a proportional return to the planned speed,
``a_free = −k_plan · (v_ego − v_plan)``; the smaller of the two, clipped to
``[−max_decel, max_accel]``.  Every branch is ``ops.where`` / ``ops.minimum``, so the law
runs under numpy, CasADi and interval arithmetic.  It never changes lanes and carries no
memory from step to step.

Usage: ``cutin sweep cut_in --model GapKeeper,RSS --values "v_ego=100;v_cut=60;dx0=10:40:10"``
(the other parameters at their defaults).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from models.base import GRAVITY, LANE_WIDTH, DirectController, EgoObs, TargetObs
from models.ops import Bool, Ops, Value, minimum_of
from models.profile import Profile


@dataclass(frozen=True)
class GapKeeperParams:
    time_gap: float = 1.5
    """s, T (ISO 15622:2018: at least one selectable time gap in [1.5, 2.2] s)."""
    standstill_gap: float = 2.0
    """m, d0 (Treiber et al., Phys. Rev. E 62:1805 (2000), Table 1: s0 = 2 m)."""
    k_gap: float = 0.23
    """1/s², gain on the spacing error.  Chosen here: behind a leader at constant speed the
    spacing error e obeys e'' + (k_speed + k_gap·T) e' + k_gap e = 0, overdamped (no
    overshoot toward the leader) when (k_speed + k_gap·T)² > 4 k_gap: 1.81 > 0.92."""
    k_speed: float = 1.0
    """1/s, gain on the relative speed."""
    k_plan: float = 0.5
    """1/s, gain of the return to the planned speed on a free road."""
    max_accel: float = 1.5
    """m/s², strongest acceleration (IDM's a_max of models/idm.py, a comfortable value)."""
    max_decel: float = 0.774 * GRAVITY
    """m/s², strongest braking (0.774 g, UN R157 Annex 4 Appendix 3)."""
    lane_margin: float = (LANE_WIDTH - 1.9) / 2
    """m, lateral gap below which a vehicle's near side is in the ego's lane (as IDM's)."""


@dataclass(frozen=True)
class GapKeeper(DirectController):
    """Proportional gap and speed control toward the vehicle in the ego's path."""

    name = "GapKeeper"
    params: GapKeeperParams = field(default_factory=GapKeeperParams)

    def decide(self, ops: Ops, profile: Profile, ego: EgoObs, targets: list[TargetObs],
               memory: dict[str, Any] | None) -> tuple[Value, Bool, Bool | None,
                                                       dict[str, Any] | None]:
        p = self.params
        free = -p.k_plan * ego.speed_error
        laws = [free]
        for t in targets:
            in_path = ops.logical_and(
                ops.logical_and(t.lat_gap < p.lane_margin, ops.logical_not(t.ego_ahead)),
                t.visible)
            spacing = t.gap - p.standstill_gap - p.time_gap * ego.speed
            follow = p.k_gap * spacing + p.k_speed * (t.speed - ego.speed)
            laws.append(ops.where(in_path, follow, free))
        accel = ops.clip(minimum_of(ops, laws), -p.max_decel, p.max_accel)
        # "Interacting" (reported as the unsafe verdict): a vehicle holds the ego below the
        # law of the free road.  No lane change; no memory.
        return accel, accel < free, None, memory
