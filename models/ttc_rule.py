"""TTC_rule, the "traditional TTC-based approach" the seed paper compares RBA with.

A plain threshold rule (spec/models.md, "TTC_rule"): unsafe iff the other vehicle is within a
lateral margin of the ego (overlapping, or close to) and ``TTC < TTC_thr`` (an overlapping gap
counts as TTC 0); reaction: after the reaction delay, maximum jerk-limited braking.  Written
multiplied out (``gap < TTC_thr · Δv``), so it runs under all three arithmetics.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from models.base import GRAVITY, Assessment, EgoObs, ReactionParams, SafetyModel, TargetObs
from models.ops import Ops
from models.profile import Profile


@dataclass(frozen=True)
class TTCRuleParams:
    ttc_threshold: float = 2.0
    """s, TTC_thr: the R157 competent-driver value (Annex 4 App. 3), as the spec suggests."""
    lateral_margin: float = 0.5
    """m, lateral gap within which the other vehicle counts (R157 §5.2.5.2's 0.5 m)."""
    reaction_time: float = 0.35
    """s, automated system's delay (R157 §5.2.5.2's 0.35 s, as Reg157)."""
    brake_jerk: float = 12.65
    """m/s³, R157 Annex 4 App. 3 (as RSS and CC)."""
    max_decel: float = 0.774 * GRAVITY
    """m/s², 0.774 g, the strongest braking the reference models use."""


@dataclass(frozen=True)
class TTCRule(SafetyModel):
    name = "TTC_rule"
    stays_safe_receding = True
    params: TTCRuleParams = field(default_factory=TTCRuleParams)

    @property
    def reaction(self) -> ReactionParams:
        p = self.params
        return ReactionParams(p.reaction_time, 0.0, p.brake_jerk, p.max_decel)

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        p = self.params
        closing = ego.speed - target.speed
        near = target.lat_gap <= p.lateral_margin
        below = ops.logical_or(
            target.gap <= 0,
            ops.logical_and(closing > 0, target.gap < p.ttc_threshold * closing),
        )
        unsafe = ops.logical_and(ops.logical_and(near, below),
                                 ops.logical_not(target.ego_ahead))
        return Assessment(unsafe=unsafe, demand=p.max_decel)
