"""Builders for the ``jrc`` profile's precomputed profiles (JRC-FSM utility/movement.py)."""

from __future__ import annotations

import numpy as np

from models.base import VehicleShape
from models.measures.ttc_2d import reference_lateral_ttc
from models.reference_world import F64, I64, ReferenceTrack, settled_from


def pad_rows(table: F64, spare: int = 1) -> F64:
    """Repeats the last row ``spare`` times (reads one step past an end stay in bounds)."""
    return np.concatenate([table, np.repeat(table[-1:], spare, axis=0)], axis=0)


def constant_plan(speed: F64, iterations: int, freq: int) -> tuple[F64, F64]:
    """The ego's pre-filled constant-speed plan ``cumsum([v] * n) / freq`` per scenario.

    Returns the (T, N) position table and the first sample (the ego starts one step in).
    """
    rows = np.broadcast_to(speed, (iterations, speed.shape[0])).cumsum(axis=0) / freq
    rows = pad_rows(rows)
    return rows, rows[0].copy()


def reference_track(
    offsets: F64,
    x_offset: F64,
    speed_rows: F64,
    lateral_position: F64,
    lateral_speed: F64,
    shape: VehicleShape,
    *,
    reference_cc_unsafe: bool = False,
    visible_from: I64 | None = None,
    visible_until: I64 | None = None,
    constant_speed: bool = True,
    ego_shape: VehicleShape | None = None,
) -> ReferenceTrack:
    """A track with one column per scenario; the ego is at y = 0 as in every reference case."""
    n = offsets.shape[1]
    ego_half_w = (ego_shape or VehicleShape()).width / 2
    # Reference order: abs(y_ego - y_other) + -W_ego/2 - W_other/2 with y_ego = 0.
    lat_gap = pad_rows(np.abs(0.0 - lateral_position) + -ego_half_w - shape.width / 2)
    toward = pad_rows(-lateral_speed)
    index = np.arange(n)
    return ReferenceTrack(
        x_rows=pad_rows(offsets),
        x_index=index,
        x_offset=np.asarray(x_offset, dtype=np.float64),
        speed_rows=pad_rows(speed_rows),
        speed_index=index,
        lat_gap_rows=lat_gap,
        toward_rows=toward,
        ttc_lat_rows=reference_lateral_ttc(lat_gap, toward),
        lat_index=index,
        settled_from=settled_from(lat_gap, toward, lat_gap.shape[0] - 1),
        shape=shape,
        reference_cc_unsafe=reference_cc_unsafe,
        visible_from=visible_from,
        visible_until=visible_until,
        constant_speed=constant_speed,
    )
