"""Recorded cut-in events as data: what a replay of a recording needs (docs/highd.md).

An event is a cut-in found in a recording (``verify.highd.extract``): the follower, whose place
the ego takes in a replay, the vehicle that cuts in ahead of it, and the other recorded vehicles
around.  Every track is in the follower's frame at the event's reference instant: ``t`` in s
from that instant, ``s`` (m) the centre's position along travel minus the follower's centre
position at t = 0, ``d`` (m) the centre's lateral position to the left of the centre of the
follower's lane (the lane the cut-in moves into).  This is the frame of the ``cut_in`` case, in
which the ego lane's centre is d = 0 and left is positive; the cut-in may come from either side.

This module is data only, so that a case can replay events without importing the reader.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class RecordedTrack:
    """One vehicle's recorded motion around an event, sampled at the recording's frame rate."""

    vehicle_id: int
    length: float
    """m, the vehicle's length (highD ``width``)."""
    width: float
    """m, the vehicle's width (highD ``height``)."""
    t: F64
    """s from the event's reference instant, ascending, one sample per frame."""
    s: F64
    """m, centre along travel, relative to the follower's centre at t = 0."""
    d: F64
    """m, centre to the left of the follower's lane centre."""
    vs: F64
    """m/s, speed along travel."""
    vd: F64
    """m/s, lateral speed, left positive."""


@dataclass(frozen=True)
class RecordedEvent:
    """A cut-in event and the ``cut_in`` case's parameters it gives (display units)."""

    recording: int
    cut_in_id: int
    follower_id: int
    frame: int
    """The recording's frame at the reference instant (t = 0)."""
    frame_rate: float
    """Hz."""
    direction: int
    """highD drivingDirection (1 toward -x, 2 toward +x)."""
    lane_from: int
    """highD laneId the cut-in vehicle comes from."""
    lane_to: int
    """highD laneId it moves into: the follower's lane."""
    v_ego: float
    """km/h, the follower's speed at the reference instant."""
    v_cut: float
    """km/h, the cut-in vehicle's speed along travel at the reference instant."""
    dx0: float
    """m, bumper-to-bumper longitudinal gap at the reference instant (cut-in's rear minus the
    follower's front)."""
    v_lat: float
    """m/s, the cut-in's largest lateral speed toward the follower's lane (the plateau)."""
    follower: RecordedTrack
    cut_in: RecordedTrack
    others: tuple[RecordedTrack, ...] = ()
    """Every other recorded vehicle of the follower's carriageway near the event."""

    @property
    def side(self) -> int:
        """+1 if the cut-in comes from the left of the follower's lane, -1 from the right."""
        return 1 if float(np.interp(0.0, self.cut_in.t, self.cut_in.d)) > 0 else -1
