"""A small synthetic highD-format recording for the predictor's tests: pairs of vehicles, each
pair alone in its own 10-second stretch of frames, a vehicle C in the right-hand lane and a
follower F behind it in the lane to its left; in half of the pairs C cuts in ahead of F with a
bell-shaped lateral speed, in the others it weaves inside its lane.  Written as the three CSV
files (so the reader validates it) with the cut-in events beside it, as the extractor would
give them.  Every value is known: C's lateral profile, both speeds, the crossing frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from verify.highd import schema
from verify.highd.bench import LOWER, TRACK_ORDER, TRACKS_META_ORDER, UPPER
from verify.highd.instant import reference_index

FRAME_RATE = 25.0
LANE = 3.75
PAIR_FRAMES = 250
"""Frames of one pair's stretch (10 s)."""


@dataclass(frozen=True)
class Event:
    """The fields of cases.recorded.RecordedEvent the predictor's labels read."""

    recording: int
    cut_in_id: int
    follower_id: int
    frame: int
    direction: int
    lane_from: int
    lane_to: int


@dataclass(frozen=True)
class Scene:
    events: list[Event]
    crossing_frames: dict[int, int]
    """C's id → the first frame it is in F's lane (cut-in pairs)."""


def lane_ids(direction: int) -> tuple[int, ...]:
    """Right to left (docs/highd.md): (8, 7, 6) toward +x, (2, 3, 4) toward -x."""
    return (8, 7, 6) if direction == schema.TOWARD_PLUS_X else (2, 3, 4)


def write_scene(folder: Path, number: int = 1, pairs: int = 24, seed: int = 0,
                noise: float = 0.05) -> Scene:
    rng = np.random.default_rng(seed)
    folder.mkdir(parents=True, exist_ok=True)
    n = PAIR_FRAMES
    k = np.arange(n)
    tt = k / FRAME_RATE
    rows: list[dict[str, np.ndarray]] = []
    meta: list[tuple[int, float, float, int, int, str, int]] = []
    events, crossing = [], {}
    for p in range(pairs):
        direction = schema.TOWARD_PLUS_X if p % 2 == 0 else schema.TOWARD_MINUS_X
        cut = p % 4 < 2
        c_id, f_id = 2 * p + 1, 2 * p + 2
        first = p * n + 1
        vc = rng.uniform(20, 30)
        vf = vc + rng.uniform(-2, 6)
        gap0 = rng.uniform(15, 40)
        c_len, f_len = 4.5, (14.0 if p % 5 == 0 else 4.5)
        s_c = 100.0 + vc * tt
        s_f = 100.0 - gap0 - (c_len + f_len) / 2 + vf * tt
        vd = np.zeros(n)
        if cut:
            start, dur = rng.uniform(2.0, 4.0), rng.uniform(2.5, 4.0)
            peak = 2 * LANE / dur  # a raised cosine of this peak moves one lane in dur
            u = (tt - start) / dur
            inside = (u >= 0) & (u <= 1)
            vd[inside] = peak * 0.5 * (1 - np.cos(2 * np.pi * u[inside]))
        else:
            vd = 0.3 * 2 * np.pi / 4.0 * np.cos(2 * np.pi * tt / 4.0 + rng.uniform(0, 6))
        d_c = 0.5 * LANE + np.cumsum(vd) / FRAME_RATE
        d_f = np.full(n, 1.5 * LANE)
        ids = lane_ids(direction)
        lane_c = np.array(ids)[np.clip((d_c // LANE).astype(int), 0, 2)]
        lane_f = np.full(n, ids[1])
        frame = first + k
        same = lane_c == lane_f
        c_ahead = s_c > s_f
        zero = np.zeros(n, dtype=np.int64)
        c_cols = {"precedingId": np.where(same & ~c_ahead, f_id, 0),
                  "followingId": np.where(same & c_ahead, f_id, 0),
                  "leftPrecedingId": np.where(~same & ~c_ahead, f_id, 0),
                  "leftFollowingId": np.where(~same & c_ahead, f_id, 0),
                  "rightPrecedingId": zero, "rightFollowingId": zero}
        f_cols = {"precedingId": np.where(same & c_ahead, c_id, 0),
                  "followingId": np.where(same & ~c_ahead, c_id, 0),
                  "rightPrecedingId": np.where(~same & c_ahead, c_id, 0),
                  "rightFollowingId": np.where(~same & ~c_ahead, c_id, 0),
                  "leftPrecedingId": zero, "leftFollowingId": zero}
        for vid, s, d, v, lat, lane, cols, length in (
                (c_id, s_c, d_c, vc, vd + rng.normal(0, noise, n), lane_c, c_cols, c_len),
                (f_id, s_f, d_f, vf, rng.normal(0, noise, n), lane_f, f_cols, f_len)):
            rows.append(_rows(vid, frame, s, d, v, lat, lane, cols, length, direction))
            meta.append((vid, length, 1.9 if length < 10 else 2.5, first, n,
                         "Car" if length < 10 else "Truck", direction))
        if cut:
            changes = np.flatnonzero(lane_c[1:] != lane_c[:-1]) + 1
            crossing[c_id] = int(frame[changes[0]])
            ref, _ = reference_index(vd, FRAME_RATE)
            events.append(Event(number, c_id, f_id, int(frame[ref]), direction, ids[0], ids[1]))
    _write(folder, number, rows, meta)
    return Scene(events, crossing)


def _rows(vid: int, frame: np.ndarray, s: np.ndarray, d: np.ndarray, v: float,
          vd: np.ndarray, lane: np.ndarray, cols: dict[str, np.ndarray], length: float,
          direction: int) -> dict[str, np.ndarray]:
    n = frame.size
    width = 1.9 if length < 10 else 2.5
    plus = direction == schema.TOWARD_PLUS_X
    xc = s if plus else -s
    yc = LOWER[-1] - d if plus else UPPER[0] + d
    out: dict[str, np.ndarray] = {c: np.zeros(n) for c in TRACK_ORDER}
    out.update(frame=frame, id=np.full(n, vid), x=xc - length / 2, y=yc - width / 2,
               width=np.full(n, length), height=np.full(n, width),
               xVelocity=np.full(n, v if plus else -v), yVelocity=-vd if plus else vd,
               laneId=lane, **cols)
    return out


def _write(folder: Path, number: int, rows: list[dict[str, np.ndarray]],
           meta: list[tuple[int, float, float, int, int, str, int]]) -> None:
    lines = [",".join(TRACK_ORDER)]
    ints = set(schema.TRACK_INT)
    for r in rows:
        cols = [r[c].astype(np.int64).astype(str) if c in ints else np.char.mod("%.4f", r[c])
                for c in TRACK_ORDER]
        lines += [",".join(x) for x in zip(*cols)]
    (folder / f"{number:02d}_tracks.csv").write_text("\n".join(lines) + "\n")
    head = [",".join(TRACKS_META_ORDER)]
    for vid, length, width, first, n, cls, direction in meta:
        head.append(f"{vid},{length},{width},{first},{first + n - 1},{n},{cls},{direction},"
                    "0,0,0,0,-1,-1,-1,0")
    (folder / f"{number:02d}_tracksMeta.csv").write_text("\n".join(head) + "\n")
    trucks = sum(m[5] == "Truck" for m in meta)
    frames = max(m[3] + m[4] - 1 for m in meta)
    (folder / f"{number:02d}_recordingMeta.csv").write_text(
        "id,frameRate,locationId,speedLimit,month,weekDay,startTime,duration,"
        "totalDrivenDistance,totalDrivenTime,numVehicles,numCars,numTrucks,"
        "upperLaneMarkings,lowerLaneMarkings\n"
        f"{number},{FRAME_RATE:g},1,-1,09.2017,Tue,08:38,{frames / FRAME_RATE:.2f},0,0,"
        f"{len(meta)},{len(meta) - trucks},{trucks},{';'.join(map(str, UPPER))},"
        f"{';'.join(map(str, LOWER))}\n")
