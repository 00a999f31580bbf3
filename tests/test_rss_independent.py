"""RSS's safe longitudinal distance against an independent implementation: Intel's ad-rss
C++ library (the one CARLA uses), through its Python bindings: our closed-form d_lon must agree
with the published RSS formula as an independent implementation computes it."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from models.rss import RSSParams, longitudinal_safe_distance

with warnings.catch_warnings():
    warnings.simplefilter("ignore", RuntimeWarning)  # boost.python converter notices
    import ad_rss
    from ad_rss import physics

core, world, structured = ad_rss.rss.core, ad_rss.rss.world, ad_rss.rss.structured


def _vehicle(speed: float, p: RSSParams) -> object:
    o = core.RelativeObjectState()
    d = world.RssDynamics()
    d.alpha_lon.accel_max = physics.Acceleration(p.max_accel)
    d.alpha_lon.brake_max = physics.Acceleration(-p.max_brake_front)
    d.alpha_lon.brake_min = physics.Acceleration(-p.min_brake_rear)
    d.alpha_lon.brake_min_correct = physics.Acceleration(-p.min_brake_rear)
    d.alpha_lat.accel_max = physics.Acceleration(p.lateral_accel)
    d.alpha_lat.brake_min = physics.Acceleration(-p.lateral_accel)
    d.response_time = physics.Duration(p.response_time)
    d.max_speed_on_acceleration = physics.Speed(100.0)
    d.lateral_fluctuation_margin = physics.Distance(0.0)
    d.min_longitudinal_safety_distance = physics.Distance(0.0)
    us = d.unstructured_settings  # unused by the structured check, but validated
    us.pedestrian_turning_radius = physics.Distance(2.0)
    us.drive_away_max_angle = physics.Angle(2.4)
    us.vehicle_yaw_rate_change = physics.AngularAcceleration(0.3)
    us.vehicle_min_radius = physics.Distance(3.5)
    us.vehicle_trajectory_calculation_step = physics.Duration(0.2)
    o.dynamics = d
    u = o.unstructured_object_state
    u.yaw, u.yaw_rate, u.steering_angle = (physics.Angle(0.0), physics.AngularVelocity(0.0),
                                           physics.Angle(0.0))
    u.dimension.length, u.dimension.width = physics.Distance(4.3), physics.Distance(1.9)
    u.center_point.x, u.center_point.y = physics.Distance(0.0), physics.Distance(0.0)
    u.speed_range.minimum, u.speed_range.maximum = physics.Speed(0.0), physics.Speed(speed)
    velocity = world.Velocity()
    velocity.speed_lon_min = velocity.speed_lon_max = physics.Speed(speed)
    velocity.speed_lat_min = velocity.speed_lat_max = physics.Speed(0.0)
    s = o.structured_object_state
    s.velocity = velocity
    s.distance_to_enter_intersection = physics.Distance(1000.0)
    s.distance_to_leave_intersection = physics.Distance(1000.0)
    s.is_in_correct_lane = True
    o.object_type = world.ObjectType.OtherVehicle
    return o


def ad_rss_distance(v_rear: float, v_front: float, p: RSSParams) -> float:
    out = physics.Distance(0.0)
    ok = structured.calculateSafeLongitudinalDistanceSameDirection(
        _vehicle(v_front, p), _vehicle(v_rear, p), out)
    assert ok
    return float(out.mDistance)


@pytest.mark.parametrize("params", [RSSParams(),
                                    RSSParams(response_time=0.5, max_accel=2.0,
                                              min_brake_rear=4.0, max_brake_front=8.0)])
def test_longitudinal_safe_distance_equals_ad_rss(params: RSSParams) -> None:
    rng = np.random.default_rng(7)
    v_rear = rng.uniform(0.0, 60.0, 400)
    v_front = rng.uniform(0.0, 60.0, 400)
    ours = longitudinal_safe_distance(v_rear, v_front, params)
    theirs = np.array([ad_rss_distance(a, b, params) for a, b in zip(v_rear, v_front)])
    np.testing.assert_allclose(ours, theirs, rtol=1e-12, atol=1e-9)
    assert (theirs == 0).any() and (theirs > 50).any()  # both regimes are exercised
