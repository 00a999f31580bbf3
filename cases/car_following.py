"""car_following: the leader, at the model's own safe distance, brakes hard.

Parameters: ``v_ego`` (km/h, the common initial speed of ego and leader) and ``decel`` (g, the
leader's constant deceleration until it stops).  The leader starts at the model's own
following distance (:class:`~models.base.FollowingDistance`).  The leader's braking
is a hazard the ego perceives at once (its brake lights): the reference's CC reacts from the
first step.  Reg157 defines no following distance and is not run here (as in the reference).

``jrc``: the reference's car-following semantics (docs/profiles.md) — the leader's speed
profile ``v − k·decel/freq`` clamped at 0, 349 steps, the run ends after the first contact or
once the ego's speed is 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild, float_range, follower
from cases.reference_profiles import constant_plan, reference_track
from models.base import SafetyModel, VehicleShape
from models.ops import Ops, Value
from models.profile import DEFAULT, JRC
from models.reference_world import ReferenceWorld
from models.world import ExactWorld, ScriptedVehicle

REFERENCE_ITERATIONS = 350

SPACE = ParameterSpace(
    (
        Parameter("v_ego", "km/h", 0.0, 250.0, "initial speed of ego and leader"),
        Parameter("decel", "g", 0.0, 1.2, "the leader's constant deceleration"),
    )
)

GRIDS = {
    "jrc": Grid(
        "jrc",
        (("decel", float_range(0.05, 1, 0.05)), ("v_ego", float_range(12, 130, 2))),
        description="JRC car-following comparison (1,121 scenarios)",
    ),
}


class CarFollowing(Case):
    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        v0, decel = theta["v_ego"], theta["decel"]

        def speed(ops_: Ops, t: float) -> Value:
            return ops_.maximum(v0 - decel * t, 0.0)

        gap0 = follower(model, self.name).following_distance(v0, DEFAULT, ops)

        def lost(ops_: Ops, t: float) -> Value:
            """m the leader lags behind constant speed v0 at t: b t²/2 while it moves, then
            v0 t − v0²/(2b); non-decreasing in v0 and in b."""
            def closed(v: Value, b: Value) -> Value:
                moving = t * b < v
                stopped_at = (v * v) / (2 * ops_.maximum(b, 1e-12))
                return ops_.where(moving, 0.5 * b * t * t, v * t - stopped_at)

            return ops_.monotone(closed, (v0, decel), (+1, +1))

        leader = ScriptedVehicle(
            front=lambda ops_, t: gap0 - lost(ops_, t),
            speed=speed,
            lateral=lambda ops_, t: ops_.full(v0, 0.0),
            lateral_speed=lambda ops_, t: ops_.full(v0, 0.0),
            # Its brake lights are on from t = 0 whenever it brakes.
            hazard=lambda ops_, t: decel > 0,
            lateral_settled=lambda ops_, t: True,
            constant_speed=False,
            name="leader",
        )
        return ExactWorld(
            ego_speed0=v0, plan_speed=v0, others=[leader], n_steps=n_steps, freq=freq,
            rebuild=rebuild,
        )

    def build_reference(self, model: SafetyModel, theta: dict[str, Any],
                        display: dict[str, Any], freq: float) -> ReferenceWorld:
        f = 10
        shape = VehicleShape()
        v = np.asarray(display["v_ego"], dtype=np.float64) / 3.6
        decel = np.asarray(theta["decel"], dtype=np.float64)  # 9.81 * g, as gp.g * max_dec
        x0 = follower(model, self.name).following_distance(v, JRC) + shape.length
        steps = np.arange(0, REFERENCE_ITERATIONS, 1)[:, None]
        leader_speed = np.array(v[None, :] - steps * decel[None, :] / f)
        leader_speed[leader_speed < 0] = 0
        offsets = leader_speed.cumsum(axis=0) / f
        zeros = np.zeros_like(offsets)
        track = reference_track(offsets, x0, leader_speed, zeros, zeros, shape,
                                reference_cc_unsafe=True, constant_speed=False)
        plan_rows, ego_x0 = constant_plan(v, REFERENCE_ITERATIONS, f)
        return ReferenceWorld(
            ego_x0=ego_x0,
            plan_speed=v,
            plan_rows=plan_rows,
            plan_index=np.arange(v.shape[0]),
            others=[track],
            last_sample=np.full(v.shape[0], REFERENCE_ITERATIONS - 1, dtype=np.int64),
            freq=float(f),
            ego_shape=shape,
            end_at_rest=True,
            end_at_contact=True,
        )


CASE = CarFollowing(
    name="car_following",
    description="the leader at the model's safe distance brakes at a constant deceleration",
    space=SPACE,
    grids=GRIDS,
    map_axes=("v_ego", "decel"),
    boxes={"jrc": {"v_ego": (12.0, 128.0), "decel": (0.05, 0.95)}},
    horizon=35.0,
    supported_models=("RSS", "FSM", "CC_human_driver"),
    start_depends_on_model=True,
)
