"""Cut-in events of a highD recording (docs/highd.md, "Extraction").

The rule is ``verify.highd.rule``'s: a lane change of a vehicle C from lane A into lane B is a
cut-in when, at the first frame C is in B (the crossing frame),

1. C was in A for the ``STABLE`` frames before and stays in B for the ``STABLE`` frames from
   it (``STABLE = round(MIN_STABLE × frameRate)``, at least 1): a vehicle riding a marking,
   its laneId flickering, makes no event;
2. C's ``followingId`` is a vehicle F and F's ``precedingId`` is C (the mutual rule), F in B;
3. F was in B from ``STABLE`` frames before the crossing to ``STABLE`` frames after it;
4. C's rear is at most ``MAX_GAP`` ahead of F's front.

Its parameters are the ``cut_in`` case's, at the reference instant of ``verify.highd.instant``
applied to C's lateral speed toward B over *the manoeuvre*: the frames around the crossing in
which C's lateral speed toward B, smoothed as ``instant.smooth`` does, is at least
``MOVING`` — from the last frame below it before the crossing to the first frame below it after
(both included).  The manoeuvre is looked for within C's stays in A and in B (between its
lane changes): when it runs into another lane change it is cut there, but when it runs into the
start or end of C's track the manoeuvre was not recorded whole (a vehicle that enters or leaves
the recording mid-manoeuvre) and there is no event, because its peak and instant are unknown.
At the instant: ``v_ego`` F's speed and ``v_cut`` C's (km/h), ``dx0`` C's rear minus F's front
(m), and ``v_lat`` the smoothed peak (m/s).  F must be recorded at the instant, and the
parameters must lie in the ``cut_in`` case's bounds (``dx0 >= 0``: C ahead of F), or there is
no event; every lane change that is no event is kept with the reason (``Extraction.rejected``).

Each event carries the tracks of F, C and every other vehicle of the carriageway that is at any
frame of the event's window between ``BEHIND`` behind and ``AHEAD`` ahead of F's centre, in F's
frame (``cases.recorded``), over the window from ``BEFORE`` before the instant to ``AFTER``
after it, clipped to F's track.

Vectorised over rows: lane changes are where the laneId differs from the row before of the
same vehicle, stays are runs of equal laneId (their lengths give the stable times), a vehicle's
row at a frame is its first row plus the frame offset, and the vehicles near an event are found
by binary search in the rows sorted by frame.  Only the events (tens to hundreds a recording)
are looped over, to cut their tracks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from cases.recorded import RecordedEvent, RecordedTrack
from verify.highd.instant import reference_index, smooth
from verify.highd.reader import Recording
from verify.highd.rule import MAX_GAP, MIN_STABLE

Array = npt.NDArray[Any]

MOVING = 0.1
"""m/s, the smoothed lateral speed toward the target lane above which a vehicle is moving
into it (a lane change's bell peaks at about 0.7-2.5 m/s; highD's lateral speed noise, smoothed,
stays well below 0.1 m/s)."""

BEFORE = 3.0
"""s of the event's tracks before the reference instant."""
AFTER = 12.0
"""s of the event's tracks after the reference instant (a replay's horizon)."""
BEHIND = 40.0
"""m behind the follower's centre within which another vehicle is kept in the event."""
AHEAD = 150.0
"""m ahead of the follower's centre within which another vehicle is kept in the event."""

KMH = 3.6
"""km/h per m/s."""

REASONS = ("lane not stable before or after", "no follower", "not mutual",
           "follower's lane not stable", "gap over MAX_GAP", "manoeuvre not recorded whole",
           "follower not recorded at the instant", "outside the cut_in case's bounds")
"""Why a lane change is no event, in the order the rule checks."""


@dataclass(frozen=True)
class Rejection:
    """A lane change that is no event, and why (one of ``REASONS``)."""

    vehicle_id: int
    follower_id: int
    """0 where there is none."""
    frame: int
    """The crossing frame (the first frame in the new lane)."""
    reason: str


@dataclass(frozen=True)
class Extraction:
    events: list[RecordedEvent]
    rejected: list[Rejection]
    lane_changes: int


def stable_frames(frame_rate: float) -> int:
    """Frames a lane must hold before and after a lane change: ``MIN_STABLE`` s, at least 1."""
    return max(1, round(MIN_STABLE * frame_rate))


@dataclass(frozen=True)
class _Rows:
    """Per-row helpers over a recording's tracks."""

    run_start: Array
    """the first row of the row's stay (run of equal laneId of one vehicle)."""
    run_end: Array
    """one past the last row of the row's stay."""
    track_start: Array
    """the first row of the row's vehicle."""
    track_end: Array
    """one past the last row of the row's vehicle."""


def _rows(rec: Recording) -> _Rows:
    ids, lane = rec.tracks["id"], rec.tracks["laneId"]
    n = ids.size
    new_track = np.ones(n, dtype=bool)
    new_track[1:] = ids[1:] != ids[:-1]
    new_run = new_track.copy()
    new_run[1:] |= lane[1:] != lane[:-1]
    return _Rows(*_spans(new_run), *_spans(new_track))


def _spans(new: Array) -> tuple[Array, Array]:
    """Per row the first row and one past the last row of its span (``new`` marks starts)."""
    starts = np.flatnonzero(new)
    ends = np.append(starts[1:], new.size)
    which = np.cumsum(new) - 1
    return starts[which], ends[which]


def _row_at(rec: Recording, vehicle: Array, frame: Array) -> Array:
    """The row of each ``vehicle`` id at ``frame`` (-1 where it is not in that frame)."""
    v = rec.vehicles
    idx = np.clip(np.searchsorted(v["id"], vehicle), 0, max(v["id"].size - 1, 0))
    known = (v["id"].size > 0) & (v["id"][idx] == vehicle)
    inside = known & (frame >= v["initialFrame"][idx]) & (frame <= v["finalFrame"][idx])
    return np.where(inside, v["row_start"][idx] + frame - v["initialFrame"][idx], -1)


def _lane_order(rec: Recording) -> tuple[Array, Array]:
    """Per laneId its index from the right-hand lane of its carriageway and its centre's d."""
    top = max(max(g.lane_ids) for g in rec.lanes.values()) + 1
    index = np.full(top, -1)
    centre = np.zeros(top)
    for g in rec.lanes.values():
        for j, lane in enumerate(g.lane_ids):
            index[lane] = j
            centre[lane] = 0.5 * (g.right[j] + g.left[j])
    return index, centre


def extract(rec: Recording) -> Extraction:
    """Every cut-in of ``rec`` and every lane change that is none, with the reason."""
    ids, lane, frame = rec.tracks["id"], rec.tracks["laneId"], rec.tracks["frame"]
    rows = _rows(rec)
    cross = np.flatnonzero((ids[1:] == ids[:-1]) & (lane[1:] != lane[:-1])) + 1
    reason, follower, f_row = _rule(rec, rows, cross)
    rejected = [Rejection(int(ids[c]), int(follower[i]), int(frame[c]), REASONS[reason[i]])
                for i, c in enumerate(cross) if reason[i] >= 0]
    events = []
    order = np.argsort(frame, kind="stable")
    by_frame = (order, frame[order])
    lanes = _lane_order(rec)
    for i in np.flatnonzero(reason < 0):
        made = _event(rec, rows, lanes, by_frame, int(cross[i]), int(f_row[i]))
        if isinstance(made, str):
            rejected.append(Rejection(int(ids[cross[i]]), int(follower[i]),
                                      int(frame[cross[i]]), made))
        else:
            events.append(made)
    rejected.sort(key=lambda r: (r.frame, r.vehicle_id))
    return Extraction(events, rejected, int(cross.size))


def _rule(rec: Recording, rows: _Rows, cross: Array) -> tuple[Array, Array, Array]:
    """Per lane change (its crossing row in ``cross``): the index in ``REASONS`` of the first
    part of the rule it fails (-1: none), the follower's id and the follower's row at the
    crossing frame."""
    t = rec.tracks
    n_stable = stable_frames(rec.meta.frame_rate)
    ids, lane = t["id"], t["laneId"]
    reason = np.full(cross.size, -1)

    def reject(code: int, bad: Array) -> None:
        reason[(reason < 0) & bad] = code

    reject(0, (cross - rows.run_start[cross - 1] < n_stable)
           | (rows.run_end[cross] - cross < n_stable))
    follower = t["followingId"][cross]
    reject(1, follower == 0)
    f_row = _row_at(rec, follower, t["frame"][cross])
    safe = np.maximum(f_row, 0)  # (rows of absent followers are rejected already)
    reject(2, (f_row < 0) | (t["precedingId"][safe] != ids[cross]) | (lane[safe] != lane[cross]))
    reject(3, (safe - rows.run_start[safe] < n_stable) | (rows.run_end[safe] - safe < n_stable))
    gap = ((t["s"][cross] - 0.5 * t["width"][cross])
           - (t["s"][safe] + 0.5 * t["width"][safe]))
    reject(4, gap > MAX_GAP)
    return reason, follower, safe


def manoeuvre(toward: Array, crossing: int, frame_rate: float, cut_start: bool,
              cut_end: bool) -> tuple[int, int] | None:
    """(first, last) index of the manoeuvre in ``toward`` (lateral speeds toward the target
    lane over the vehicle's stays before and after the crossing at index ``crossing``), or None
    when it runs into an end of the track (``cut_start``/``cut_end``: that end of ``toward`` is
    another lane change, where it is cut instead)."""
    below = smooth(toward, frame_rate) < MOVING
    before = np.flatnonzero(below[:crossing])
    after = np.flatnonzero(below[crossing:])
    if before.size:
        first = int(before[-1])
    elif cut_start:
        first = 0
    else:
        return None
    if after.size:
        last = crossing + int(after[0])
    elif cut_end:
        last = toward.size - 1
    else:
        return None
    return first, last


def _event(rec: Recording, rows: _Rows, lanes: tuple[Array, Array],
           by_frame: tuple[Array, Array], c: int, f_cross: int) -> RecordedEvent | str:
    """The event of the lane change whose crossing row is ``c`` (its follower's row there
    ``f_cross``), or the reason there is none."""
    t = rec.tracks
    rate = rec.meta.frame_rate
    lane_index, lane_centre = lanes
    lane_from, lane_to = int(t["laneId"][c - 1]), int(t["laneId"][c])
    side = 1.0 if lane_index[lane_to] > lane_index[lane_from] else -1.0
    lo, hi = int(rows.run_start[c - 1]), int(rows.run_end[c])
    window = manoeuvre(side * t["vd"][lo:hi], c - lo, rate,
                       cut_start=lo > rows.track_start[c], cut_end=hi < rows.track_end[c])
    if window is None:
        return REASONS[5]
    first, last = window
    k, v_lat = reference_index(side * t["vd"][lo + first:lo + last + 1], rate)
    r = lo + first + k
    fi = int(t["frame"][r])
    follower_id = int(t["id"][f_cross])
    rf = int(_row_at(rec, np.array([follower_id]), np.array([fi]))[0])
    if rf < 0:
        return REASONS[6]
    rear, front = t["s"][r] - 0.5 * t["width"][r], t["s"][rf] + 0.5 * t["width"][rf]
    params = {"v_ego": KMH * float(t["vs"][rf]), "v_cut": KMH * float(t["vs"][r]),
              "dx0": float(rear - front), "v_lat": float(v_lat)}
    if not _in_space(params):
        return REASONS[7]
    f0, f1 = _window(rec, follower_id, fi)
    s0, d0 = float(t["s"][rf]), float(lane_centre[lane_to])
    cut_in_id = int(t["id"][c])

    def track(vid: int) -> RecordedTrack:
        return _track(rec, vid, f0, f1, fi, s0, d0)

    others = _neighbours(rec, by_frame, follower_id, cut_in_id, f0, f1)
    return RecordedEvent(
        recording=rec.meta.id, cut_in_id=cut_in_id, follower_id=follower_id, frame=fi,
        frame_rate=rate, direction=int(t["direction"][c]), lane_from=lane_from,
        lane_to=lane_to, **params, follower=track(follower_id), cut_in=track(cut_in_id),
        others=tuple(track(int(v)) for v in others))


def _in_space(params: dict[str, float]) -> bool:
    from cases.cut_in import SPACE

    # v_lat = 0 is the case's "no cut-in": an event moves toward the lane
    return params["v_lat"] > 0 and all(p.low <= params[p.name] <= p.high
                                       for p in SPACE.parameters)


def _window(rec: Recording, follower_id: int, fi: int) -> tuple[int, int]:
    """The event's first and last frame: ``BEFORE`` to ``AFTER`` s around the instant,
    clipped to the follower's track."""
    v = rec.vehicles
    i = int(np.searchsorted(v["id"], follower_id))
    rate = rec.meta.frame_rate
    return (max(fi - round(BEFORE * rate), int(v["initialFrame"][i])),
            min(fi + round(AFTER * rate), int(v["finalFrame"][i])))


def _neighbours(rec: Recording, by_frame: tuple[Array, Array], follower_id: int,
                cut_in_id: int, f0: int, f1: int) -> Array:
    """Ids of the other vehicles of the follower's carriageway that are within ``BEHIND`` ..
    ``AHEAD`` of the follower's centre at some frame of ``f0 .. f1`` (``by_frame``: the rows
    sorted by frame, and their frames)."""
    t = rec.tracks
    order, frames = by_frame
    sel = order[np.searchsorted(frames, f0):np.searchsorted(frames, f1, side="right")]
    f_rows = _row_at(rec, np.full(f1 - f0 + 1, follower_id), np.arange(f0, f1 + 1))
    direction = t["direction"][f_rows[0]]
    sel = sel[t["direction"][sel] == direction]
    rel = t["s"][sel] - t["s"][f_rows[t["frame"][sel] - f0]]
    near = sel[(rel >= -BEHIND) & (rel <= AHEAD)]
    found = np.unique(t["id"][near])
    return found[(found != follower_id) & (found != cut_in_id)]


def _track(rec: Recording, vid: int, f0: int, f1: int, fi: int, s0: float,
           d0: float) -> RecordedTrack:
    """Vehicle ``vid``'s rows in frames ``f0 .. f1``, in the follower's frame at ``fi``."""
    t, v = rec.tracks, rec.vehicles
    i = int(np.searchsorted(v["id"], vid))
    a = max(f0, int(v["initialFrame"][i]))
    b = min(f1, int(v["finalFrame"][i]))
    start = int(v["row_start"][i]) + a - int(v["initialFrame"][i])
    sl = slice(start, start + b - a + 1)
    rate = rec.meta.frame_rate
    return RecordedTrack(
        vehicle_id=vid, length=float(v["width"][i]), width=float(v["height"][i]),
        t=(t["frame"][sl] - fi) / rate, s=t["s"][sl] - s0, d=t["d"][sl] - d0,
        vs=t["vs"][sl].copy(), vd=t["vd"][sl].copy())
