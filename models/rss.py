"""RSS, Responsibility-Sensitive Safety.

Shalev-Shwartz, Shammah, Shashua, "On a Formal Model of Safe and Scalable Self-driving Cars",
arXiv:1708.06374 (2017), Definition 1 (safe longitudinal distance) and Definition 6 (safe
lateral distance); parameters and the lateral simplification as in the JRC-FSM reference
(spec/models.md, "RSS").

Check: unsafe iff ``gap < d_lon(v_ego, v_other)`` and ``lat_gap < d_lat(v_lat)`` where

    d_lon = [v_r ρ + ½ a_acc ρ² + (v_r + ρ a_acc)² / (2 b_min) − v_f² / (2 b_max)]₊
    d_lat = μ + (2 v_l + ρ a_lat) ρ / 2 + (v_l + ρ a_lat)² / (2 a_lat)

(v_l: the other vehicle's lateral speed toward the ego; the reference uses only this one).
Reaction: hold the speed during ρ, then brake with jerk 12.65 m/s³ up to 0.774 g.
The ``jrc`` profile uses d_lon raw (not clamped at 0) and |v_l|, as the reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from models.base import GRAVITY, Assessment, EgoObs, ReactionParams, SafetyModel, TargetObs
from models.ops import NUMPY, Ops, Value
from models.profile import DEFAULT, Profile


@dataclass(frozen=True)
class RSSParams:
    response_time: float = 0.75
    """s, ρ (JRC-FSM reference; RSS paper §3, "response time")."""
    max_accel: float = 3.0
    """m/s², a_max,accel of the rear car during ρ (reference vehicle.max_a)."""
    min_brake_rear: float = 6.0
    """m/s², b_min,brake of the rear car (reference vehicle.max_d)."""
    max_brake_front: float = 6.0
    """m/s², b_max,brake of the front car (reference vehicle.max_d of the other car)."""
    lateral_margin: float = 0.3
    """m, μ (reference RSS_mu)."""
    lateral_accel: float = 1.0
    """m/s², a_lat of the other car during ρ (reference vehicle.max_a_lat)."""
    brake_jerk: float = 12.65
    """m/s³, jerk of the braking response (reference RSS_min_jerk; R157 Annex 4 App. 3)."""
    max_decel: float = 0.774 * GRAVITY
    """m/s², strongest braking (0.774 g, R157 Annex 4 App. 3 / reference RSS_max_deceleration)."""


def longitudinal_safe_distance(
    v_rear: Value,
    v_front: Value,
    params: RSSParams | None = None,
    *,
    ops: Ops = NUMPY,
    clamp: bool = True,
) -> Value:
    """RSS minimum safe longitudinal distance (m) for rear/front speeds (m/s), arrays in and out.

    Evaluated in the reference's order of operations, so the ``jrc`` profile is bit-identical;
    ``clamp=False`` returns the raw value, which can be negative (the reference's use).
    """
    p = params or RSSParams()
    rho = p.response_time
    u = v_rear + rho * p.max_accel
    d = (
        v_rear * rho
        + p.max_accel * (rho * rho) / 2
        + (u * u) / (2 * p.min_brake_rear)
        + -(v_front * v_front) / (2 * p.max_brake_front)
    )
    return ops.maximum(d, 0.0) if clamp else d


def lateral_safe_distance(lat_speed: Value, params: RSSParams | None = None, *,
                          ops: Ops = NUMPY) -> Value:
    """RSS lateral safe distance (m) for the other car's lateral speed toward the ego (m/s)."""
    p = params or RSSParams()
    rho = p.response_time
    a = p.lateral_accel
    w = lat_speed + a * rho
    return p.lateral_margin + ops.abs((2 * lat_speed + a * rho) * rho / 2) + (w * w) / (2 * a)


@dataclass(frozen=True)
class RSS(SafetyModel):
    name = "RSS"
    stays_safe_receding = True
    params: RSSParams = field(default_factory=RSSParams)

    @property
    def reaction(self) -> ReactionParams:
        p = self.params
        return ReactionParams(p.response_time, 0.0, p.brake_jerk, p.max_decel)

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        d_lon = longitudinal_safe_distance(
            ego.speed, target.speed, self.params, ops=ops, clamp=profile.rss_clamp_distance
        )
        if profile.reference_divisions:
            lat_speed = ops.abs(target.lat_speed_toward)
        else:
            lat_speed = ops.maximum(target.lat_speed_toward, 0.0)
        d_lat = lateral_safe_distance(lat_speed, self.params, ops=ops)
        unsafe = ops.logical_and(
            ops.logical_and(target.gap < d_lon, target.lat_gap < d_lat),
            ops.logical_not(target.ego_ahead),
        )
        return Assessment(unsafe=unsafe, demand=self.params.max_decel)

    def following_distance(self, speed: Value, profile: Profile = DEFAULT,
                           ops: Ops | None = None) -> Value:
        """m: default d_lon(v, v); jrc the reference's RSS_distance (leader braking during ρ)."""
        p = self.params
        if profile.world == "reference":
            rho, a, b = p.response_time, p.max_accel, p.min_brake_rear
            slowed = np.maximum(speed - rho * b, 0)
            return (
                speed * rho
                + a * (rho * rho) / 2
                + (speed + rho * a) * (speed + rho * a) / (2 * b)
                + -(slowed * slowed) / (2 * b)
                + 1 / 2 * b * (rho * rho)
            )
        return longitudinal_safe_distance(speed, speed, p, ops=ops or NUMPY)
