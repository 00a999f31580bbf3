"""The predictor's targets: cut-ins from extracted events, TTCs from the recording.

**Cut-in within h.**  The cut-ins are the extractor's events (``verify.highd.extract``; on a
real recording nothing else says which lane changes are cut-ins).  Each event is timed by its
**lane crossing**: the first frame, nearest the event's reference frame, at which the cut-in
vehicle's laneId is the follower's lane after being the lane it came from.  The reference
instant of the ``cut_in`` case (the lateral speed reaching its plateau) is a property of the
lateral profile and lies a variable time before the crossing; the crossing is what a follower
sees (the vehicle is in its lane from then on) and what the time-to-lane-crossing baseline
predicts.  A sample (C, side, t0) is positive at horizon h when C crosses into the lane on that
side in an event within (t0, t0 + h].

**TTC at h.**  The TTC of the follower F named at t0 to C at frame t0 + h: the gap (C's rear
minus F's front, along travel) over the closing speed (F's speed minus C's), whatever their
lanes then.  It is **finite** when the gap and the closing speed are positive and the ratio is
at most ``TTC_CAP``; otherwise infinite (opening, F already past C, or so slow a closing that
it is no conflict).  Unknown (NaN) where C or F has left the recording by then.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np
import numpy.typing as npt

from verify.highd.predictor.features import Samples, frames, row_of
from verify.highd.reader import Recording

F64 = npt.NDArray[np.float64]
I64 = npt.NDArray[np.int64]

HORIZONS = (1.0, 2.0, 3.0)
"""s: the horizons the predictor answers for."""

TTC_CAP = 10.0
"""s: the largest TTC counted as finite.  Risk thresholds are 1.5-4 s; beyond 10 s a TTC says
only that the closing speed is near zero, and an RMSE over unbounded TTCs would measure those
near-zero speeds' noise."""


class CutInEvent(Protocol):
    """What the labels need of an event (``cases.recorded.RecordedEvent`` has it), read-only."""

    @property
    def recording(self) -> int: ...
    @property
    def cut_in_id(self) -> int: ...
    @property
    def frame(self) -> int: ...
    @property
    def direction(self) -> int: ...
    @property
    def lane_from(self) -> int: ...
    @property
    def lane_to(self) -> int: ...


@dataclass(frozen=True)
class Crossing:
    """A cut-in's lane crossing: vehicle ``vehicle`` enters the lane on ``side`` (+1 left,
    -1 right) at ``frame``."""

    recording: int
    vehicle: int
    side: int
    frame: int


@dataclass(frozen=True)
class Targets:
    """The targets of each sample, by horizon (index i is ``horizons[i]``)."""

    horizons: tuple[float, ...]
    time_to_crossing: F64
    """s from t0 to C's next cut-in crossing on the sample's side; inf if none."""
    cut: npt.NDArray[np.bool_]
    """(samples, horizons): a cut-in within the horizon."""
    ttc: F64
    """(samples, horizons): s, finite, inf, or NaN where unknown (module docstring)."""


def crossings(rec: Recording, events: Iterable[CutInEvent]) -> list[Crossing]:
    """The lane crossing of each event of ``rec`` (module docstring); an event whose vehicle
    never changes from ``lane_from`` to ``lane_to`` keeps its reference frame."""
    t, v = rec.tracks, rec.vehicles
    out = []
    for e in events:
        if e.recording != rec.meta.id:
            continue
        i = int(np.searchsorted(v["id"], e.cut_in_id))
        lanes = rec.lanes[e.direction].lane_ids
        side = 1 if lanes.index(e.lane_to) > lanes.index(e.lane_from) else -1
        start, n = int(v["row_start"][i]), int(v["numFrames"][i])
        lane = t["laneId"][start:start + n]
        changes = np.flatnonzero((lane[1:] == e.lane_to) & (lane[:-1] == e.lane_from)) + 1
        frame = int(e.frame)
        if changes.size:
            at = t["frame"][start + changes]
            frame = int(at[np.argmin(np.abs(at - e.frame))])
        out.append(Crossing(rec.meta.id, int(e.cut_in_id), side, frame))
    return out


def targets(rec: Recording, s: Samples, events: Sequence[CutInEvent],
            horizons: tuple[float, ...] = HORIZONS) -> Targets:
    """The targets of the samples ``s`` of recording ``rec`` (module docstring)."""
    fr = rec.meta.frame_rate
    ttx = time_to_crossing(s, crossings(rec, events))
    cut = np.stack([ttx <= h for h in horizons], axis=1)
    ttc = np.stack([ttc_at(rec, s, frames(h, fr)) for h in horizons], axis=1)
    return Targets(horizons, ttx, cut, ttc)


def concatenate(parts: list[Targets]) -> Targets:
    return Targets(parts[0].horizons,
                   np.concatenate([p.time_to_crossing for p in parts]),
                   np.concatenate([p.cut for p in parts]), np.concatenate([p.ttc for p in parts]))


def time_to_crossing(s: Samples, found: Sequence[Crossing]) -> F64:
    """s from each sample to the next crossing of its vehicle on its side (inf if none)."""
    out = np.full(s.size, np.inf)
    if not found or not s.size:
        return out
    span = int(max(s.frame.max(), max(c.frame for c in found))) + 2
    group = s.vehicle * 2 + (s.side > 0)
    key = group * span + s.frame
    c_group = np.array([c.vehicle * 2 + (c.side > 0) for c in found], dtype=np.int64)
    c_key = np.sort(c_group * span + np.array([c.frame for c in found], dtype=np.int64))
    # the first crossing strictly after t0 (a crossing at t0 is past: C is in the lane)
    pos = np.searchsorted(c_key, key, side="right")
    has = pos < c_key.size
    nxt = c_key[np.minimum(pos, c_key.size - 1)]
    same = has & (nxt // span == group)
    out[same] = (nxt[same] - key[same]) / s.frame_rate
    return out


def ttc_at(rec: Recording, s: Samples, ahead: int) -> F64:
    """The TTC of each sample's follower to its vehicle ``ahead`` frames after t0 (module
    docstring): finite, inf, or NaN where either is gone by then."""
    t, v = rec.tracks, rec.vehicles
    frame = s.frame + ahead
    rc, rf = row_of(rec, s.vehicle, frame), row_of(rec, s.follower, frame)
    known = (rc >= 0) & (rf >= 0)
    rc, rf = np.where(known, rc, 0), np.where(known, rf, 0)
    length = {who: v["width"][np.searchsorted(v["id"], ids)]
              for who, ids in (("c", s.vehicle), ("f", s.follower))}
    gap = (t["s"][rc] - length["c"] / 2) - (t["s"][rf] + length["f"] / 2)
    closing = t["vs"][rf] - t["vs"][rc]
    return ttc_of(gap, closing, known)


def ttc_of(gap: F64, closing: F64, known: npt.NDArray[np.bool_] | None = None) -> F64:
    """gap / closing where both are positive and the ratio is at most TTC_CAP, else inf; NaN
    where not ``known``."""
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.where((gap > 0) & (closing > 0), gap / closing, np.inf)
    ttc = np.where(ttc <= TTC_CAP, ttc, np.inf)
    return ttc if known is None else np.where(known, ttc, np.nan)
