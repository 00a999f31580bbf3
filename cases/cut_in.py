"""cut_in: a vehicle from the left lane cuts in ahead of the ego.

Parameters: ``v_ego`` and ``v_cut`` (km/h at the edges), ``dx0`` (m, bumper gap at the
reference instant, when the lateral motion reaches full lateral speed), ``v_lat`` (m/s, lateral
speed toward the ego lane, 0 = no cut-in).  Longitudinal speeds are constant until the ego's
model intervenes.

``default``: the cut-in vehicle starts 3.5 m to the side, accelerates laterally at
a_lat = 1.5 m/s² up to v_lat (the run starts v_lat/a_lat before the reference instant), moves at
v_lat until its centre reaches the ego lane centre, then keeps the lane; closed forms in time.
``jrc``: the reference's discrete profiles (a ramp to v_lat, then constant lateral speed until
the lane centre, in steps of 1/freq; see :func:`reference_cut_in_world`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild, float_range
from models.base import LANE_WIDTH, SafetyModel, VehicleShape
from models.measures.ttc_2d import reference_lateral_ttc
from models.ops import Ops, Value
from models.reference_world import ReferenceTrack, ReferenceWorld, settled_from
from models.world import ExactWorld, ScriptedVehicle

LATERAL_ACCEL = 1.5
"""m/s², lateral acceleration of the cut-in vehicle up to v_lat (reference lat_accel)."""

REFERENCE_ITERATIONS = 350
"""Main horizon of the reference in samples (JRC-FSM global_parameters.iterations)."""

REFERENCE_FREQ = 10
"""Hz, the reference's sample rate (global_parameters.freq)."""

SPACE = ParameterSpace(
    (
        Parameter("v_ego", "km/h", 0.0, 250.0, "ego speed"),
        Parameter("v_cut", "km/h", 0.0, 250.0, "cut-in vehicle's longitudinal speed"),
        Parameter("dx0", "m", 0.0, 300.0, "bumper gap at the reference instant"),
        Parameter("v_lat", "m/s", 0.0, 3.0, "lateral speed toward the ego lane (0: no cut-in)"),
    )
)

JRC_LAT_SPEEDS = float_range(0.0, 1.8, 0.1)  # numpy.arange(0., 1.8, 0.1): binary values


def slower_cut_in(point: dict[str, np.ndarray]) -> np.ndarray:
    """Grid filter: the cut-in vehicle is slower than the ego (the reference's grids)."""
    return point["v_cut"] < point["v_ego"]


GRIDS = {
    "jrc-high": Grid(
        "jrc-high",
        (
            ("v_ego", (70.0, 90.0, 110.0, 130.0)),
            ("v_cut", (10.0, 40.0, 70.0, 100.0)),
            ("dx0", float_range(1, 120, 2)),
            ("v_lat", JRC_LAT_SPEEDS),
        ),
        keep=slower_cut_in,
        description="JRC high-speed cut-in comparison (14,040 scenarios)",
    ),
    "jrc-low": Grid(
        "jrc-low",
        (
            ("v_ego", (20.0, 30.0, 40.0, 50.0, 60.0)),
            ("v_cut", (10.0, 20.0, 30.0, 40.0, 50.0)),
            ("dx0", float_range(1, 60, 1)),
            ("v_lat", JRC_LAT_SPEEDS),
        ),
        keep=slower_cut_in,
        description="JRC low-speed cut-in comparison (15,930 scenarios)",
    ),
}


def lateral_displacement(ops: Ops, v_lat: Value, t: float) -> Value:
    """m, lateral distance covered toward the ego lane by time t (before the lane centre).

    a t²/2 during the ramp (t < v_lat/a), then v_lat t − v_lat²/(2a): non-decreasing in v_lat.
    """
    a = LATERAL_ACCEL
    ramp_end = v_lat / a
    return ops.where(t < ramp_end, 0.5 * a * t * t, v_lat * t - (v_lat * v_lat) / (2 * a))


def arrival_time(ops: Ops, v_lat: Value) -> Value:
    """s, when the cut-in vehicle's centre reaches the ego lane's centre (1e9 for v_lat = 0):
    v_lat/(2a) + 3.5/v_lat, non-increasing in v_lat on the case's range (v_lat < √(7a))."""
    moving = v_lat > 0
    safe = ops.where(moving, v_lat, 1.0)
    return ops.where(moving, safe / (2 * LATERAL_ACCEL) + LANE_WIDTH / safe, 1e9)


def cut_in_vehicle(ops: Ops, theta: dict[str, Any], braking: tuple[Value, Value] | None = None
                   ) -> ScriptedVehicle:
    """The cut-in vehicle of the module docstring in closed form; ``braking`` = (a_brake m/s²,
    t_brake s): once its centre is in the ego lane it brakes at a_brake for t_brake
    (cut_in_brake)."""
    v_ego, v_cut, dx0, v_lat = theta["v_ego"], theta["v_cut"], theta["dx0"], theta["v_lat"]
    y0 = LANE_WIDTH
    a = LATERAL_ACCEL

    def lateral(ops_: Ops, t: float) -> Value:
        return ops_.monotone(
            lambda v: y0 - ops_.minimum(lateral_displacement(ops_, v, t), y0), (v_lat,), (-1,)
        )

    def lateral_speed(ops_: Ops, t: float) -> Value:
        moving = lateral_displacement(ops_, v_lat, t) < y0
        return -ops_.where(moving, ops_.minimum(a * t, v_lat), 0.0)

    settled = lambda ops_, t: ops_.logical_not(  # noqa: E731
        lateral_displacement(ops_, v_lat, t) < y0)
    if braking is None:
        return ScriptedVehicle(
            # Both cars keep their planned speed until the reference instant t0 = v_lat/a, when
            # the gap is dx0: to a plan-following ego the gap is dx0 − (v_ego − v_cut)(t − t0).
            front=lambda ops_, t: dx0 - (v_ego - v_cut) * (t - v_lat / a),
            speed=lambda ops_, t: v_cut,
            lateral=lateral,
            lateral_speed=lateral_speed,
            lateral_settled=settled,
            lateral_monotone=True,
            approach_monotone=True,  # min(a·t, v_lat), then 0 at the centre
            name="cut_in",
        )
    a_brake, t_brake = braking

    def braked(ops_: Ops, t: float, v: Value, b: Value, tb: Value, vl: Value) -> tuple[
            Value, Value]:
        """(distance lost to the braking by time t, speed) with braking b for tb from the
        arrival on."""
        arrive = arrival_time(ops_, vl)
        stop_after = ops_.minimum(tb, v / ops_.maximum(b, 1e-9))
        u = ops_.clip(t - arrive, 0.0, stop_after)  # time spent braking so far
        w = ops_.maximum(t - arrive - stop_after, 0.0)  # time since the braking ended
        return b * (0.5 * u * u + u * w), ops_.maximum(v - b * u, 0.0)

    # The loss is non-decreasing in v_cut (it brakes longer before rest), a_brake, t_brake and
    # v_lat (an earlier arrival brakes earlier); the speed non-decreasing in v_cut and
    # non-increasing in the others.
    args = (v_cut, a_brake, t_brake, v_lat)
    return ScriptedVehicle(
        front=lambda ops_, t: dx0 - (v_ego - v_cut) * (t - v_lat / a) - ops_.monotone(
            lambda *x: braked(ops_, t, *x)[0], args, (+1, +1, +1, +1)),
        speed=lambda ops_, t: ops_.monotone(lambda *x: braked(ops_, t, *x)[1], args,
                                            (+1, -1, -1, -1)),
        lateral=lateral,
        lateral_speed=lateral_speed,
        lateral_settled=settled,
        lateral_monotone=True,
        approach_monotone=True,
        constant_speed=False,
        name="cut_in",
    )


class CutIn(Case):
    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        v_ego = theta["v_ego"]
        return ExactWorld(ego_speed0=v_ego, plan_speed=v_ego, others=[cut_in_vehicle(ops, theta)],
                          n_steps=n_steps, freq=freq, rebuild=rebuild)

    def build_reference(self, model: SafetyModel, theta: dict[str, Any],
                        display: dict[str, Any], freq: float) -> ReferenceWorld:
        return reference_cut_in_world(display, freq)


def _reference_lateral(v_lat: float, iterations: int,
                       freq: int) -> tuple[np.ndarray, np.ndarray, int]:
    """Reference lateral profile (ramp, junction, main) for one lateral speed value."""
    y0 = np.float64(1.6 + 1.9)  # init_pos_c[1] = 1.6 + width
    lateral_speed = -v_lat
    ramp = np.arange(0, lateral_speed, -LATERAL_ACCEL / freq)
    ramp_pos = np.append(np.cumsum(-ramp[::-1] / freq)[::-1] + y0, y0)
    if lateral_speed != 0:
        duration = int(np.abs(freq * y0) // np.abs(np.float64(lateral_speed)) + 1)
        main = np.array([lateral_speed] * duration + [0] * (iterations - duration),
                        dtype=np.float64)[:iterations]
    else:
        main = np.zeros(iterations)
    main_pos = main.cumsum() / freq + y0
    y = np.concatenate([ramp_pos, main_pos])
    vy = np.concatenate([ramp, [lateral_speed], main])
    return y, vy, int(ramp.shape[0])


def _reference_offsets(speed: float, n_ramp: int, iterations: int, freq: int) -> np.ndarray:
    """Offsets o[k] with x[k] = o[k] + x0 for a constant-speed reference profile."""
    ramp = np.array([speed] * n_ramp, dtype=np.float64)
    ramp_off = np.cumsum(-ramp[::-1] / freq)[::-1]
    main_off = np.array([speed] * iterations, dtype=np.float64).cumsum() / freq
    return np.concatenate([ramp_off, [0.0], main_off])


def reference_cut_in_world(display: dict[str, Any], freq: float) -> ReferenceWorld:
    """The reference comparison's cut-in (utility/comparison_cut_in.py semantics)."""
    iterations, f = REFERENCE_ITERATIONS, REFERENCE_FREQ
    shape = VehicleShape()
    ego_kmh = np.asarray(display["v_ego"], dtype=np.float64)
    cut_kmh = np.asarray(display["v_cut"], dtype=np.float64)
    dx0 = np.asarray(display["dx0"], dtype=np.float64)
    v_lat = np.asarray(display["v_lat"], dtype=np.float64)
    v_ego = ego_kmh / 3.6
    v_cut = cut_kmh / 3.6

    # One lateral table per distinct lateral speed.
    lat_values, lat_index = np.unique(v_lat, return_inverse=True)
    lateral = [_reference_lateral(float(v), iterations, f) for v in lat_values]
    n_ramp_per_lat = np.array([r[2] for r in lateral], dtype=np.int64)
    n_ramp = n_ramp_per_lat[lat_index]
    rows = iterations + 1 + int(n_ramp_per_lat.max()) + 1  # one spare row past every end

    def pad(col: np.ndarray) -> np.ndarray:
        out = np.full(rows, col[-1])
        out[: col.shape[0]] = col
        return out

    lat_gap_rows = np.empty((rows, lat_values.shape[0]))
    toward_rows = np.empty_like(lat_gap_rows)
    half_w = shape.width / 2
    for j, (y, vy, _) in enumerate(lateral):
        # Reference order: abs(y_ego - y_cut) + -W/2 - W/2 with y_ego = 0.
        lat_gap_rows[:, j] = pad(np.abs(0.0 - y) + -half_w - half_w)
        toward_rows[:, j] = pad(-vy)

    def offset_table(speeds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, speed_idx = np.unique(speeds, return_inverse=True)
        keys = speed_idx.ravel() * (int(n_ramp.max()) + 1) + n_ramp
        uniq, index = np.unique(keys, return_inverse=True)
        table = np.empty((rows, uniq.shape[0]))
        for j, key in enumerate(uniq):
            speed, ramp = values[key // (int(n_ramp.max()) + 1)], key % (int(n_ramp.max()) + 1)
            table[:, j] = pad(_reference_offsets(float(speed), int(ramp), iterations, f))
        return table, index.ravel()

    cut_rows, cut_index = offset_table(v_cut)
    plan_rows, plan_index = offset_table(v_ego)
    speed_values, speed_index = np.unique(v_cut, return_inverse=True)
    speed_rows = np.broadcast_to(speed_values, (rows, speed_values.shape[0]))
    settle = settled_from(lat_gap_rows, toward_rows, rows - 1)
    track = ReferenceTrack(
        x_rows=cut_rows,
        x_index=cut_index,
        x_offset=dx0 + shape.length,  # init_pos_c[0] = long_dist + length
        speed_rows=np.ascontiguousarray(speed_rows),
        speed_index=speed_index.ravel(),
        lat_gap_rows=lat_gap_rows,
        toward_rows=toward_rows,
        ttc_lat_rows=reference_lateral_ttc(lat_gap_rows, toward_rows),
        lat_index=lat_index.ravel(),
        settled_from=settle[lat_index.ravel()],
        shape=shape,
    )
    ego_x0 = plan_rows[0].take(plan_index) + 0  # pre-filled ramp start (init_pos_ego[0] = 0)
    return ReferenceWorld(
        ego_x0=ego_x0,
        plan_speed=v_ego,
        plan_rows=plan_rows,
        plan_index=plan_index,
        others=[track],
        last_sample=iterations + n_ramp,
        freq=float(f),
        ego_shape=shape,
    )


CASE = CutIn(
    name="cut_in",
    description="a vehicle from the left lane cuts in ahead of the ego",
    space=SPACE,
    grids=GRIDS,
    map_axes=("dx0", "v_lat"),
    # The hull of the two reference grids: the logical scenario of the JRC comparison.
    boxes={"jrc": {"v_ego": (20.0, 130.0), "v_cut": (10.0, 100.0), "dx0": (1.0, 119.0),
                   "v_lat": (0.0, 1.7)},
           # The box certification works on by default: v_lat > 0, a cut-in (v_lat = 0 is none).
           "certify": {"v_ego": (60.0, 130.0), "v_cut": (10.0, 130.0), "dx0": (1.0, 120.0),
                       "v_lat": (0.1, 1.7)}},
    horizon=36.0,
)

__all__ = ["CASE", "GRIDS", "SPACE", "CutIn", "lateral_displacement", "reference_cut_in_world"]
