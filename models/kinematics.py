"""Exact constant-acceleration kinematics with the speed clamped at 0 (default profile).

Over a step of length dt with constant commanded acceleration a from speed v >= 0, a vehicle
moves ``v·dt + a·dt²/2`` unless it comes to rest within the step, in which case it moves the
exact stopping distance ``v²/(2|a|)`` and stays at rest: no negative speed, no creep
(docs/profiles.md, integration).  For v >= 0 (the only speeds the simulator produces)
both the displacement and the new speed are non-decreasing in v and in a, and the displacement
beyond v·dt is non-increasing in v and non-decreasing in a, which the interval backend uses
(``ops.monotone``).
"""

from __future__ import annotations

from models.ops import Ops, Value


def displacement(ops: Ops, speed: Value, accel: Value, dt: float) -> Value:
    """m, exact displacement over one step, non-decreasing in speed and accel."""

    def closed_form(v: Value, a: Value) -> Value:
        stops = v + a * dt < 0  # only possible with a < 0
        braking = ops.where(a < 0, -a, 1.0)
        return ops.where(stops, (v * v) / (2 * braking), v * dt + a * (dt * dt) / 2)

    return ops.monotone(closed_form, (speed, accel), (+1, +1))


def extra_displacement(ops: Ops, speed: Value, accel: Value, dt: float) -> Value:
    """m, the displacement beyond ``speed·dt``: ``a·dt²/2``, or ``v²/(2|a|) − v·dt`` for a
    vehicle that stops within the step.

    Non-increasing in v (∂/∂v is 0 outside a stop, ``−(v + a·dt)/a < 0`` inside) and
    non-decreasing in a (``a·dt²/2``, or ``v²/(2a²)`` inside a stop), and continuous where
    the vehicle just stops (both forms give ``a·dt²/2``).  The
    default world advances the ego's lag behind its plan with it, as ``−speed_error·dt −
    extra``: for an ego that cruises that is exactly 0, where ``plan·dt − displacement``
    would carry the interval width of both speeds into the lag at every step.
    """

    def closed_form(v: Value, a: Value) -> Value:
        stops = v + a * dt < 0  # only possible with a < 0
        braking = ops.where(a < 0, -a, 1.0)
        return ops.where(stops, (v * v) / (2 * braking) - v * dt, a * (dt * dt) / 2)

    return ops.monotone(closed_form, (speed, accel), (-1, +1))


def next_speed(ops: Ops, speed: Value, accel: Value, dt: float) -> Value:
    """m/s, speed after one step, clamped at 0."""
    return ops.maximum(speed + accel * dt, 0.0)


def applied_accel(ops: Ops, speed: Value, accel: Value, dt: float) -> Value:
    """m/s², the mean acceleration actually achieved over the step (−v/dt when stopping)."""
    return ops.maximum(accel, -speed / dt)


def distance_to_stop(speed: Value, decel: float) -> Value:
    """m, braking distance at constant deceleration ``decel`` > 0."""
    return speed * speed / (2 * decel)
