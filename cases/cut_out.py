"""cut_out: the leader changes lane and reveals a stopped car.

Parameters: ``v_ego`` (km/h, common initial speed of ego and leader), ``dx_front`` (m, bumper
gap between the leader and the stopped car at the start), ``v_lat`` (m/s, the leader's lateral
speed, toward the right lane).  The leader starts at the model's own following distance; if it
has not left the lane when it reaches the stopped car, it hits it and stays there.  The ego
perceives the stopped car once the leader has moved past R157's wandering zone (0.375 m) or hit
it.  Reg157 defines no following distance and is not run here (as in the reference).

``default``: the leader accelerates laterally at 1.5 m/s² up to v_lat (as the cut-in vehicle)
and keeps the right lane's centre, 3.5 m to the right; the ego's model runs from the start and
attends to every vehicle it perceives.
``jrc``: the reference's cut-out semantics (docs/profiles.md) — lateral profile
``int(40 // v_lat + 1)`` samples at v_lat from the lane centre to 4 m right, no control (the
ego on its plan) before the reveal, then the model attends to the stopped car, or to the leader
once that has crashed; the run ends once the ego's speed is 0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild, float_range, follower
from cases.cut_in import LATERAL_ACCEL, lateral_displacement
from cases.reference_profiles import constant_plan, reference_track
from models.base import LANE_WIDTH, SafetyModel, VehicleShape
from models.ops import Ops, Value
from models.profile import DEFAULT, JRC
from models.reference_world import NEVER, ReferenceWorld
from models.world import ExactWorld, ScriptedVehicle

WANDERING_ZONE = 0.375
"""m, R157 Annex 4 App. 3 lateral wandering; the stopped car is revealed beyond it."""

REFERENCE_ITERATIONS = 350

SPACE = ParameterSpace(
    (
        Parameter("v_ego", "km/h", 0.0, 250.0, "initial speed of ego and leader"),
        Parameter("dx_front", "m", 0.0, 300.0, "gap from the leader to the stopped car"),
        Parameter("v_lat", "m/s", 0.05, 4.0, "the leader's lateral speed out of the lane"),
    )
)

GRIDS = {
    "jrc": Grid(
        "jrc",
        (
            ("v_ego", float_range(10, 132, 10)),
            ("dx_front", float_range(2, 152, 5)),
            ("v_lat", float_range(0.1, 3.1, 0.2)),
        ),
        description="JRC cut-out comparison (5,850 scenarios)",
    ),
}


class CutOut(Case):
    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        v0, dx_front, v_lat = theta["v_ego"], theta["dx_front"], theta["v_lat"]
        half = VehicleShape().length  # (L_leader + L_stopped) / 2 with equal shapes
        side = VehicleShape().width  # (W + W) / 2
        gap_leader = follower(model, self.name).following_distance(v0, DEFAULT, ops)
        # The leader reaches the stopped car's rear at t_hit (first sample with overlap); it
        # crashes iff it still overlaps laterally then.
        dt = 1.0 / freq
        k_hit = ops.floor(dx_front / ops.maximum(v0 * dt, 1e-12)) + 1
        t_hit = k_hit * dt

        def shift(ops_: Ops, t: Value) -> Value:
            return ops_.minimum(lateral_displacement(ops_, v_lat, t), LANE_WIDTH)

        crashes = ops.logical_and(
            ops.abs(-shift(ops, t_hit)) - side < 0, v0 > 0
        )
        t_stop = ops.where(crashes, t_hit, 1e9)

        def lateral(ops_: Ops, t: float) -> Value:
            return -shift(ops_, ops_.minimum(t_stop, t))

        def lateral_speed(ops_: Ops, t: float) -> Value:
            moving = ops_.logical_and(shift(ops_, t) < LANE_WIDTH, t < t_stop)
            return ops_.where(moving, -ops_.minimum(LATERAL_ACCEL * t, v_lat), 0.0)

        leader = ScriptedVehicle(
            front=lambda ops_, t: gap_leader - v0 * ops_.maximum(t - t_stop, 0.0),
            speed=lambda ops_, t: ops_.where(t < t_stop, v0, 0.0),
            lateral=lateral,
            lateral_speed=lateral_speed,
            lateral_settled=lambda ops_, t: ops_.logical_or(t >= t_stop,
                                                            shift(ops_, t) >= LANE_WIDTH),
            hazard=lambda ops_, t: t >= t_stop,  # once it has crashed: stopped in the lane
            constant_speed=False,
            name="leader",
        )
        stopped = ScriptedVehicle(
            front=lambda ops_, t: gap_leader + half + dx_front - v0 * t,
            speed=lambda ops_, t: ops_.full(v0, 0.0),
            lateral=lambda ops_, t: ops_.full(v0, 0.0),
            lateral_speed=lambda ops_, t: ops_.full(v0, 0.0),
            visible=lambda ops_, t: ops_.logical_or(shift(ops_, ops_.minimum(t_stop, t))
                                                    > WANDERING_ZONE, t >= t_stop),
            hazard=lambda ops_, t: True,  # a stopped car in the lane
            lateral_settled=lambda ops_, t: True,
            name="stopped",
        )
        return ExactWorld(
            ego_speed0=v0, plan_speed=v0, others=[leader, stopped], n_steps=n_steps, freq=freq,
            rebuild=rebuild,
            extra={"leader_crash": np.asarray(crashes)} if ops.exact else {},
        )

    def build_reference(self, model: SafetyModel, theta: dict[str, Any],
                        display: dict[str, Any], freq: float) -> ReferenceWorld:
        f, iters = 10, REFERENCE_ITERATIONS
        shape = VehicleShape()
        v = np.asarray(display["v_ego"], dtype=np.float64) / 3.6
        dx_front = np.asarray(display["dx_front"], dtype=np.float64)
        lateral_speed = -np.asarray(display["v_lat"], dtype=np.float64)
        n = v.shape[0]
        x0 = follower(model, self.name).following_distance(v, JRC) + shape.length
        y0 = np.float64(4.0)
        # Lateral profile (create_profile_cutting_in), then shifted by -4 as the reference.
        duration = (np.abs(f * y0) // np.abs(lateral_speed) + 1).astype(np.int64)
        steps = np.arange(iters)[:, None]
        lat_speed = np.where(steps < duration[None, :], lateral_speed[None, :], 0.0)
        lat_pos = (lat_speed.cumsum(axis=0) / f + y0) - 4
        speed = np.broadcast_to(v, (iters, n)).copy()
        offsets = speed.cumsum(axis=0) / f
        x_leader = offsets + x0
        x_stopped = x0 + dx_front + shape.length
        # The reference never sets the stopped car's size: it keeps the vehicle class's
        # default, 5 m x 1.9 m (utility/vehicle.py), while its position uses 4.3 m.
        stopped_shape = VehicleShape(length=5.0, width=1.9)
        # The leader's own crash into the stopped car: first loop index with overlap.
        overlap = (
            (np.abs(0.0 - lat_pos) - stopped_shape.width / 2 - shape.width / 2 < 0)
            & (np.abs(x_stopped[None, :] - x_leader) - stopped_shape.length / 2
               - shape.length / 2 < 0)
        )
        overlap[iters - 1:] = False  # the loop runs over i < iterations - 1
        hits = overlap.any(axis=0)
        crash_step = np.where(hits, np.argmax(overlap, axis=0), NEVER)
        frozen = steps >= crash_step[None, :]
        at_crash = np.minimum(crash_step, iters - 1)
        cols = np.arange(n)
        offsets = np.where(frozen, offsets[at_crash, cols][None, :], offsets)
        lat_pos = np.where(frozen, lat_pos[at_crash, cols][None, :], lat_pos)
        speed = np.where(frozen, 0.0, speed)
        lat_speed = np.where(frozen, 0.0, lat_speed)
        revealed = (lat_pos < -WANDERING_ZONE) & ~frozen
        reveal_step = np.where(revealed.any(axis=0), np.argmax(revealed, axis=0), NEVER)
        # Attended only once it has crashed: then a stopped car in the lane like the other.
        leader = reference_track(offsets, x0, speed, lat_pos, lat_speed, shape,
                                 reference_cc_unsafe=True, visible_from=crash_step,
                                 constant_speed=False)
        zeros = np.zeros((iters, n))
        stopped = reference_track(zeros, x_stopped, zeros, zeros, zeros, stopped_shape,
                                  reference_cc_unsafe=True, visible_from=reveal_step,
                                  visible_until=crash_step)
        plan_rows, ego_x0 = constant_plan(v, iters, f)
        world = ReferenceWorld(
            ego_x0=ego_x0,
            plan_speed=v,
            plan_rows=plan_rows,
            plan_index=cols,
            others=[leader, stopped],
            last_sample=np.full(n, iters - 1, dtype=np.int64),
            freq=float(f),
            ego_shape=shape,
            end_at_rest=True,
            extra={"leader_crash_step": crash_step},
        )
        return world


CASE = CutOut(
    name="cut_out",
    description="the leader changes lane and reveals a stopped car",
    space=SPACE,
    grids=GRIDS,
    map_axes=("dx_front", "v_lat"),
    boxes={"jrc": {"v_ego": (10.0, 130.0), "dx_front": (2.0, 147.0), "v_lat": (0.1, 2.9)}},
    horizon=35.0,
    supported_models=("RSS", "FSM", "CC_human_driver"),
    start_depends_on_model=True,
)
