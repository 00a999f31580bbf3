"""The predictor's samples and their features, from the last second of a vehicle's track.

A sample is a vehicle C at a frame t0 (every ``STEP`` seconds of its track, from ``WINDOW``
seconds after its first frame) and a side, left or right, on which a follower F drives in the
adjacent lane (highD's ``leftFollowingId`` / ``rightFollowingId`` at t0): the question asked of
it is whether C cuts in ahead of F, and what the TTC of F to C will be.  A vehicle with
followers on both sides gives two samples.

Every feature is computed from C's rows from t0 − ``WINDOW`` to t0 and its neighbours' rows at
t0, never a later one: the predictor sees what a vehicle behind could have seen by then.  The
lateral values are signed toward the side (positive toward F's lane), so that one model serves
both sides.  A neighbour that does not exist (no vehicle ahead) is NaN, which the trees take as
its own branch; the baselines use only columns that always exist.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from cases.errors import InputError
from verify.highd.reader import Recording

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]
Array = npt.NDArray[Any]

STEP = 0.2
"""s between two samples of one vehicle (5 Hz: neighbouring samples are strongly correlated
already; every frame would multiply the data by 5 and add little)."""

WINDOW = 1.0
"""s of track history the features are computed from."""

RECENT = 0.2
"""s of the trailing average that gives the current lateral speed, acceleration and
longitudinal acceleration (recorded values are noisy; a trailing mean uses no future frame)."""

SIDES = {"left": 1, "right": -1}
"""The side of C on which F drives: +1 left (d grows toward it), -1 right."""

FEATURES = (
    "dist_marking",      # m, C's centre to the marking toward F's lane (negative: beyond it)
    "offset_centre",     # m, C's centre from its lane's centre, toward F's lane
    "offset_change",     # m, the offset's change over the window
    "v_toward",          # m/s, lateral speed toward F's lane (trailing RECENT mean)
    "v_toward_mean",     # m/s, its mean over the window
    "v_toward_max",      # m/s, its largest value over the window
    "v_toward_trend",    # m/s², least-squares slope of the lateral speed over the window
    "a_toward",          # m/s², lateral acceleration toward F's lane (trailing mean)
    "speed",             # m/s, C's speed along travel
    "accel",             # m/s², C's acceleration along travel (trailing mean)
    "gap_follower",      # m, C's rear minus F's front, along travel
    "rel_speed_follower",  # m/s, C's speed minus F's (negative: F closes in)
    "speed_follower",    # m/s, F's speed
    "gap_ahead",         # m, the vehicle ahead of C in its lane: its rear minus C's front
    "rel_speed_ahead",   # m/s, its speed minus C's
    "gap_target_ahead",  # m, the vehicle ahead in F's lane (C's adjacent preceding): its rear
                         # minus C's front
    "rel_speed_target_ahead",  # m/s, its speed minus C's
    "lane_index",        # C's lane, 0 the right-hand lane
    "lanes",             # lanes of C's carriageway
    "side",              # +1 F is on the left, -1 on the right
    "truck",             # 1 for a truck, 0 for a car
    "length",            # m
    "width",             # m
)
"""The feature names, the columns of :attr:`Samples.X` in this order."""

COLUMN = {name: i for i, name in enumerate(FEATURES)}


@dataclass(frozen=True)
class Samples:
    """Samples of one or more recordings, one row each."""

    recording: I64
    vehicle: I64
    """C's id."""
    follower: I64
    """F's id at t0."""
    side: I64
    """+1 left, -1 right."""
    frame: I64
    """t0, the recording's frame."""
    X: F64
    """(samples, len(FEATURES)), the features."""
    frame_rate: float
    """Hz (one rate for all; recordings of different rates are refused together)."""

    @property
    def size(self) -> int:
        return int(self.frame.shape[0])

    def column(self, name: str) -> F64:
        return np.asarray(self.X[:, COLUMN[name]])


def frames(seconds: float, frame_rate: float) -> int:
    """Whole frames in ``seconds`` at ``frame_rate`` Hz, at least 1."""
    return max(round(seconds * frame_rate), 1)


def vehicle_of_rows(rec: Recording) -> I64:
    """The vehicle index (into ``rec.vehicles``) of every track row."""
    counts = rec.vehicles["numFrames"].astype(np.int64)
    return np.repeat(np.arange(counts.size, dtype=np.int64), counts)


def row_of(rec: Recording, ids: I64, frame: I64) -> I64:
    """The track row of vehicle ``ids`` at ``frame``; -1 where it is absent then (no such id,
    0, or a frame outside its track)."""
    v = rec.vehicles
    idx = np.searchsorted(v["id"], ids)
    idx = np.minimum(idx, max(v["id"].size - 1, 0))
    found = (v["id"].size > 0) & (v["id"][idx] == ids) & (ids != 0)
    local = frame - v["initialFrame"][idx]
    found &= (local >= 0) & (local < v["numFrames"][idx])
    return np.where(found, v["row_start"][idx] + local, -1).astype(np.int64)


def sample_rows(rec: Recording) -> I64:
    """The rows at which a sample is taken: every ``STEP`` seconds of each track from
    ``WINDOW`` seconds after its first frame (so that the window lies inside the track)."""
    fr = rec.meta.frame_rate
    window, step = frames(WINDOW, fr), frames(STEP, fr)
    owner = vehicle_of_rows(rec)
    local = np.arange(rec.rows, dtype=np.int64) - rec.vehicles["row_start"][owner]
    keep = (local >= window) & ((local - window) % step == 0)
    return np.flatnonzero(keep).astype(np.int64)


def samples(rec: Recording) -> Samples:
    """Every sample of one recording with its features (module docstring)."""
    t, fr = rec.tracks, rec.meta.frame_rate
    rows = sample_rows(rec)
    chosen, sides = [], []
    for column, value in (("leftFollowingId", SIDES["left"]),
                          ("rightFollowingId", SIDES["right"])):
        on = rows[t[column][rows] != 0]
        chosen.append(on)
        sides.append(np.full(on.size, value, dtype=np.int64))
    r, side = np.concatenate(chosen), np.concatenate(sides)
    # ordered by vehicle, side, frame: the order the alarm episodes (metrics) are read in
    order = np.lexsort((t["frame"][r], -side, t["id"][r]))
    r, side = r[order], side[order]
    X = _features(rec, r, side, fr)
    n = r.size
    return Samples(np.full(n, rec.meta.id, dtype=np.int64), t["id"][r].astype(np.int64),
                   np.where(side > 0, t["leftFollowingId"][r],
                            t["rightFollowingId"][r]).astype(np.int64),
                   side, t["frame"][r].astype(np.int64), X, float(fr))


def concatenate(parts: list[Samples]) -> Samples:
    """The samples of several recordings in one; InputError if their frame rates differ."""
    if not parts:
        raise InputError("no samples: no recording was given")
    rates = {p.frame_rate for p in parts if p.size} or {parts[0].frame_rate}
    if len(rates) > 1:
        raise InputError(f"recordings of different frame rates ({sorted(rates)} Hz) cannot be "
                         "sampled together")
    def joined(name: str) -> I64:
        return np.concatenate([getattr(p, name) for p in parts])

    return Samples(joined("recording"), joined("vehicle"), joined("follower"), joined("side"),
                   joined("frame"), np.concatenate([p.X for p in parts]), rates.pop())


def _trailing_mean(values: F64, rows: I64, n: int) -> F64:
    """Mean of ``values`` over rows r − n + 1 … r (all of one vehicle: r − n + 1 is inside its
    window)."""
    c = np.concatenate([[0.0], np.cumsum(values)])
    return np.asarray((c[rows + 1] - c[rows + 1 - n]) / n)


def _window(values: F64, rows: I64, n: int) -> F64:
    """(samples, n + 1): ``values`` over rows r − n … r."""
    return np.asarray(values[rows[:, None] + np.arange(-n, 1)[None, :]])


def _lane_geometry(rec: Recording, rows: I64) -> tuple[F64, F64, F64, F64]:
    """(lane index from the right, lanes of the carriageway, right marking d, left marking d)
    of each row's laneId."""
    t = rec.tracks
    index = np.zeros(rows.size)
    count = np.zeros(rows.size)
    right = np.zeros(rows.size)
    left = np.zeros(rows.size)
    for direction, lanes in rec.lanes.items():
        for k, lane in enumerate(lanes.lane_ids):
            m = (t["direction"][rows] == direction) & (t["laneId"][rows] == lane)
            index[m], count[m] = k, len(lanes.lane_ids)
            right[m], left[m] = lanes.right[k], lanes.left[k]
    return index, count, right, left


def _features(rec: Recording, r: I64, side: I64, fr: float) -> F64:
    t, v = rec.tracks, rec.vehicles
    n = frames(WINDOW, fr)
    recent = frames(RECENT, fr)
    sgn = side.astype(np.float64)
    owners = vehicle_of_rows(rec)
    owner = owners[r]
    length, width = v["width"][owner], v["height"][owner]
    index, count, right, left = _lane_geometry(rec, r)
    marking = np.where(side > 0, left, right)
    d = t["d"][r]
    X = np.full((r.size, len(FEATURES)), np.nan)

    def put(name: str, value: Array) -> None:
        X[:, COLUMN[name]] = value

    put("dist_marking", (marking - d) * sgn)
    put("offset_centre", (d - 0.5 * (left + right)) * sgn)
    put("offset_change", (d - t["d"][r - n]) * sgn)
    vd = _window(t["vd"], r, n) * sgn[:, None]
    put("v_toward", _trailing_mean(t["vd"], r, recent) * sgn)
    put("v_toward_mean", vd.mean(axis=1))
    put("v_toward_max", vd.max(axis=1))
    tau = (np.arange(n + 1) - n / 2) / fr
    put("v_toward_trend", (vd - vd.mean(axis=1, keepdims=True)) @ tau / float(tau @ tau))
    put("a_toward", _trailing_mean(t["ad"], r, recent) * sgn)
    put("speed", t["vs"][r])
    put("accel", _trailing_mean(t["as"], r, recent))
    s_front, s_rear = t["s"][r] + length / 2, t["s"][r] - length / 2
    frame = t["frame"][r].astype(np.int64)
    follower = np.where(side > 0, t["leftFollowingId"][r], t["rightFollowingId"][r])
    fg, fv = _neighbour(rec, owners, follower, frame)
    put("gap_follower", s_rear - fg[1])
    put("rel_speed_follower", t["vs"][r] - fv)
    put("speed_follower", fv)
    ag, av = _neighbour(rec, owners, t["precedingId"][r], frame)
    put("gap_ahead", ag[0] - s_front)
    put("rel_speed_ahead", av - t["vs"][r])
    target = np.where(side > 0, t["leftPrecedingId"][r], t["rightPrecedingId"][r])
    tg, tv = _neighbour(rec, owners, target, frame)
    put("gap_target_ahead", tg[0] - s_front)
    put("rel_speed_target_ahead", tv - t["vs"][r])
    put("lane_index", index)
    put("lanes", count)
    put("side", sgn)
    put("truck", (v["class"][owner] == "Truck").astype(np.float64))
    put("length", length)
    put("width", width)
    return X


def _neighbour(rec: Recording, owners: I64, ids: Array, frame: I64
               ) -> tuple[tuple[F64, F64], F64]:
    """((rear s, front s), speed) of vehicles ``ids`` at ``frame``; NaN where there is none
    (``owners``: :func:`vehicle_of_rows`)."""
    t, v = rec.tracks, rec.vehicles
    row = row_of(rec, np.asarray(ids, dtype=np.int64), frame)
    has = row >= 0
    safe = np.where(has, row, 0)  # (a sample exists, so the recording has rows)
    length = v["width"][owners[safe]]
    s = t["s"][safe]
    rear = np.where(has, s - length / 2, np.nan)
    front = np.where(has, s + length / 2, np.nan)
    return (rear, front), np.where(has, t["vs"][safe], np.nan)
