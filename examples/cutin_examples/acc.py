"""A constant-time-gap ACC as a safety rule with a reaction (``models.base.SafetyRule``).

Check: a vehicle is in the ego's path when it is ahead (its centre ahead of the ego's) and
its near side is inside the ego's lane (lateral gap below ``lane_margin``); the situation is
unsafe when the bumper gap to such a vehicle is below the ACC's desired distance

    d = d0 + T · v_ego

(the constant-time-gap spacing policy of adaptive cruise control: Rajamani, "Vehicle Dynamics
and Control", 2nd ed., Springer 2012, ch. 7; ISO 15622:2018 defines ACC's time gap as the gap
over the ego's speed).
Reaction: after ``reaction_time`` the common controller brakes, jerk-limited, up to
``max_decel``, while the verdict stays unsafe, and holds its speed once it is safe again.

Certification: the one claim of ``models.invariants.CertificationLemmas`` the check makes is
``safe_when_ahead`` (its verdict is masked with "not ego_ahead"); it offers no invariant, so
its other lemmas keep their defaults (None: they prove nothing).

Usage: ``cutin simulate cut_in --model ACC --v-ego 100 --v-cut 60 --dx0 20 --v-lat 1``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from models.base import (
    GRAVITY,
    LANE_WIDTH,
    Assessment,
    EgoObs,
    ReactionParams,
    SafetyRule,
    TargetObs,
)
from models.invariants import CertificationLemmas
from models.ops import Ops
from models.profile import Profile


@dataclass(frozen=True)
class ACCParams:
    time_gap: float = 1.5
    """s, T: ISO 15622:2018 requires at least one selectable time gap in [1.5, 2.2] s; the
    shortest of that range."""
    standstill_gap: float = 2.0
    """m, d0, the gap kept at standstill (Treiber, Hennecke, Helbing, Phys. Rev. E 62:1805
    (2000), Table 1: minimum gap s0 = 2 m)."""
    lane_margin: float = (LANE_WIDTH - 1.9) / 2
    """m, lateral gap below which a vehicle's near side is in the ego's lane (0.8 m for
    1.9 m wide vehicles and 3.5 m lanes, the ego centred; as models/idm.py)."""
    reaction_time: float = 0.35
    """s, delay from the first unsafe verdict to braking (UN R157 §5.2.5.2's 0.35 s for an
    automated system, as models/reg157.py)."""
    brake_jerk: float = 12.65
    """m/s³, build-up of the braking (UN R157 Annex 4 Appendix 3)."""
    max_decel: float = 0.774 * GRAVITY
    """m/s², strongest braking (0.774 g, UN R157 Annex 4 Appendix 3)."""


@dataclass(frozen=True)
class ACC(SafetyRule, CertificationLemmas):
    """Unsafe when a vehicle in the ego's path is closer than d0 + T·v_ego; then brake."""

    name = "ACC"
    profiles = ("default",)
    stays_safe_receding = True
    """A receding vehicle (ego behind and slower, speeds constant) only widens its gap while
    the desired distance stays fixed: a safe verdict stays safe."""
    safe_when_ahead = True
    """The check is masked with "not ego_ahead"."""
    params: ACCParams = field(default_factory=ACCParams)

    @property
    def reaction(self) -> ReactionParams:
        p = self.params
        return ReactionParams(p.reaction_time, 0.0, p.brake_jerk, p.max_decel)

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        p = self.params
        in_path = ops.logical_and(target.lat_gap < p.lane_margin,
                                  ops.logical_not(target.ego_ahead))
        too_close = target.gap < p.standstill_gap + p.time_gap * ego.speed
        return Assessment(unsafe=ops.logical_and(in_path, too_close), demand=p.max_decel)
