"""Write simulated traffic as a highD recording: the three files with every derived column
(docs/highd.md, "Generator").

The input is a table of rows in the frame of each driving direction (``s`` along travel, ``d``
to the left of the right-hand edge marking, the reader's normalisation) with their lane index;
this module turns it into image coordinates and fills in what the reader passes through:

- neighbours (``precedingId`` … ``rightFollowingId``), per frame from the lanes and positions:
  in the same lane the nearest vehicle ahead and behind; in the lane to the left or right the
  vehicle whose box overlaps along travel (``Alongside``, the one with the nearest centre if
  several) and the nearest one wholly ahead and wholly behind;
- ``dhw`` the preceding vehicle's rear minus one's front, ``thw = dhw / speed``, ``ttc =
  dhw / closing speed`` only while closing (0 otherwise and where there is no preceding
  vehicle), ``precedingXVelocity`` the preceding vehicle's ``xVelocity`` as written (signed);
- sight distances to the ends of the stretch; the tracksMeta's statistics (speeds as speeds,
  minima -1 where none, ``numLaneChanges`` the laneId's changes) and the recordingMeta's counts.

The neighbours and lanes come from the noise-free positions the caller gives (``lane``), as
highD derives them from smoothed tracks; the headways and sight distances from the values as
written (rounded, noise included), so that each file agrees with itself.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from verify.highd import schema
from verify.highd.bench import LOWER, TRACK_ORDER, TRACKS_META_ORDER, UPPER
from verify.highd.traffic import STRETCH

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

DECIMALS = 2
"""Decimals of the written positions (m), speeds (m/s) and accelerations (m/s²): highD's
precision, and what keeps a full-size recording near 150 bytes a row."""

SCAN = 6
"""Vehicles looked at on each side in a neighbouring lane: enough for an 18 m truck alongside
short cars."""


@dataclass(frozen=True)
class Rows:
    """The rows of a recording ordered by id then frame, normalised (one array per column)."""

    id: I64
    frame: I64
    direction: I64
    """highD drivingDirection of the row's vehicle."""
    lane: I64
    """lane index from the right-hand lane (0), from the noise-free centre."""
    s: F64
    d: F64
    vs: F64
    vd: F64
    a_s: F64
    a_d: F64
    length: F64
    width: F64


def lane_ids(direction: I64, lane: I64) -> I64:
    """highD laneIds of lane indices (0 the right-hand lane) with the markings UPPER, LOWER:
    toward -x lanes 2, 3, 4 from the top (the right-hand one), toward +x 8, 7, 6 from the
    bottom."""
    n_upper = len(UPPER)
    lower_right = n_upper + len(LOWER)
    return np.where(direction == schema.TOWARD_MINUS_X, 2 + lane, lower_right - lane)


def neighbours(rows: Rows, s: F64) -> dict[str, I64]:
    """Row index (-1 none) of each neighbour column's vehicle, per row, from the lanes and the
    along-travel positions ``s``."""
    n = rows.id.size
    lanes = 4  # (room for the lane indices -1 and 3 of the queries beyond the edges)
    code = (rows.frame * 2 + (rows.direction - 1)) * lanes + rows.lane + 1
    span = 4 * float(np.max(np.abs(s), initial=1.0)) + 100.0
    key = code * span + s
    order = np.argsort(key, kind="stable")
    sk = key[order]
    scode = code[order]
    out: dict[str, I64] = {}
    # the same lane: the next and the previous in sorted order, when in the same group
    rank = np.empty(n, dtype=np.int64)
    rank[order] = np.arange(n)
    nxt = np.minimum(rank + 1, n - 1)
    prv = np.maximum(rank - 1, 0)
    out["precedingId"] = np.where((rank + 1 < n) & (scode[nxt] == code), order[nxt], -1)
    out["followingId"] = np.where((rank > 0) & (scode[prv] == code), order[prv], -1)
    for side, step in (("left", 1), ("right", -1)):
        other = code + step
        valid_lane = (rows.lane + step >= 0) & (rows.lane + step < 3)
        pos = np.searchsorted(sk, other * span + s)
        pre, along, fol = _side(rows, s, order, scode, other, pos)
        for name, found in (("Preceding", pre), ("Alongside", along), ("Following", fol)):
            out[side + name + "Id"] = np.where(valid_lane, found, -1)
    return out


def _side(rows: Rows, s: F64, order: I64, scode: I64, other: I64, pos: I64
          ) -> tuple[I64, I64, I64]:
    """In the neighbouring lane (group ``other``; ``pos`` the first sorted entry at or ahead of
    each row): the nearest wholly ahead, the nearest overlapping, the nearest wholly behind."""
    n = rows.id.size
    pre = np.full(n, -1)
    fol = np.full(n, -1)
    along = np.full(n, -1)
    best = np.full(n, np.inf)
    for direction in (1, -1):
        found = np.zeros(n, dtype=bool)
        for k in range(SCAN):
            j = pos + k if direction == 1 else pos - 1 - k
            ok = (j >= 0) & (j < n)
            jj = np.clip(j, 0, n - 1)
            ok &= scode[jj] == other
            r = order[jj]
            ds = s[r] - s
            overlap = np.abs(ds) < 0.5 * (rows.length[r] + rows.length)
            near = ok & overlap & (np.abs(ds) < best)
            along = np.where(near, r, along)
            best = np.where(near, np.abs(ds), best)
            first = ok & ~overlap & ~found
            if direction == 1:
                pre = np.where(first, r, pre)
            else:
                fol = np.where(first, r, fol)
            found |= first
    return pre, along, fol


def track_columns(rows: Rows, noisy: Rows, near: dict[str, I64]) -> dict[str, np.ndarray]:
    """Every column of ``NN_tracks.csv``: positions and motion from ``noisy`` (rounded to
    ``DECIMALS``), lanes and neighbours from ``rows`` (via ``near``)."""
    r = DECIMALS
    plus = rows.direction == schema.TOWARD_PLUS_X
    sign = np.where(plus, 1.0, -1.0)
    # image x: toward +x the stretch runs 0 -> STRETCH, toward -x it runs STRETCH -> 0
    xc = np.where(plus, noisy.s, STRETCH - noisy.s)
    yc = np.where(plus, LOWER[-1] - noisy.d, UPPER[0] + noisy.d)
    length = np.round(rows.length, r)
    width = np.round(rows.width, r)
    x = np.round(xc - 0.5 * length, r)
    y = np.round(yc - 0.5 * width, r)
    xv = np.round(sign * noisy.vs, r)
    cols: dict[str, np.ndarray] = {
        "frame": rows.frame, "id": rows.id, "x": x, "y": y, "width": length, "height": width,
        "xVelocity": xv, "yVelocity": np.round(-sign * noisy.vd, r) + 0.0,
        "xAcceleration": np.round(sign * noisy.a_s, r) + 0.0,
        "yAcceleration": np.round(-sign * noisy.a_d, r) + 0.0,
        "laneId": lane_ids(rows.direction, rows.lane)}
    # (+ 0.0 turns -0.0 into 0.0, which the files would show as "-0")
    front = np.where(plus, STRETCH - (x + length), x)
    back = np.where(plus, x, STRETCH - (x + length))
    cols["frontSightDistance"] = np.round(front, r) + 0.0
    cols["backSightDistance"] = np.round(back, r) + 0.0
    pre = near["precedingId"]
    has = pre >= 0
    p = np.maximum(pre, 0)
    # along travel: the preceding vehicle's rear minus one's front
    gap = np.where(plus, x[p] - (x + length), x - (x[p] + length[p]))
    speed = np.abs(xv)
    closing = speed - np.abs(xv[p])
    dhw = np.where(has, np.round(gap, r), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        thw = np.where(has & (speed > 0), np.round(dhw / speed, 3), 0.0)
        ttc = np.where(has & (closing > 0), np.round(dhw / closing, 3), 0.0)
    cols["dhw"], cols["thw"], cols["ttc"] = dhw + 0.0, thw + 0.0, ttc + 0.0
    cols["precedingXVelocity"] = np.where(has, xv[p], 0.0) + 0.0
    for name in schema.NEIGHBOURS:
        idx = near[name]
        cols[name] = np.where(idx >= 0, rows.id[np.maximum(idx, 0)], 0)
    return cols


def write_tracks(path: Path, cols: dict[str, np.ndarray]) -> None:
    """``NN_tracks.csv`` in the published column order, an unquoted header as highD's."""
    import pyarrow as pa
    from pyarrow import csv as pacsv

    table = pa.table({name: cols[name] for name in TRACK_ORDER})
    with path.open("wb") as fh:
        fh.write((",".join(TRACK_ORDER) + "\n").encode())
        pacsv.write_csv(table, fh, pacsv.WriteOptions(include_header=False,
                                                      quoting_style="none"))


def vehicle_table(cols: dict[str, np.ndarray], direction: I64, truck: np.ndarray
                  ) -> dict[str, np.ndarray]:
    """The tracksMeta's columns (one entry per vehicle, ids ascending) from the written tracks
    (rows ordered by id then frame); ``direction`` and ``truck`` per row."""
    ids, start, count = np.unique(cols["id"], return_index=True, return_counts=True)
    last = start + count - 1
    speed = np.abs(cols["xVelocity"])
    xc = cols["x"] + 0.5 * cols["width"]

    owner = np.repeat(np.arange(ids.size), count)

    def smallest(values: F64, valid: np.ndarray) -> F64:
        """Per vehicle the smallest of the valid values, -1 where none."""
        best = np.full(ids.size, np.inf)
        np.minimum.at(best, owner, np.where(valid, values, np.inf))
        return np.where(np.isfinite(best), best, -1.0)

    vmin = np.full(ids.size, np.inf)
    vmax = np.full(ids.size, -np.inf)
    np.minimum.at(vmin, owner, speed)
    np.maximum.at(vmax, owner, speed)
    vmean = np.bincount(owner, weights=speed) / count
    lane = cols["laneId"]
    changes = np.bincount(owner[1:], weights=(lane[1:] != lane[:-1]) & (owner[1:] == owner[:-1]),
                          minlength=ids.size)
    return {
        "id": ids, "width": cols["width"][start], "height": cols["height"][start],
        "initialFrame": cols["frame"][start], "finalFrame": cols["frame"][last],
        "numFrames": count, "class": np.where(truck[start], "Truck", "Car"),
        "drivingDirection": direction[start],
        "traveledDistance": np.round(np.abs(xc[last] - xc[start]), DECIMALS),
        "minXVelocity": vmin, "maxXVelocity": vmax, "meanXVelocity": np.round(vmean, DECIMALS),
        "minDHW": smallest(cols["dhw"], cols["dhw"] > 0),
        "minTHW": smallest(cols["thw"], cols["thw"] > 0),
        "minTTC": smallest(cols["ttc"], cols["ttc"] > 0),
        "numLaneChanges": changes.astype(np.int64)}


def write_tracks_meta(path: Path, v: dict[str, np.ndarray]) -> None:
    lines = [",".join(TRACKS_META_ORDER)]
    for i in range(v["id"].size):
        lines.append(",".join(_cell(v[name][i]) for name in TRACKS_META_ORDER))
    path.write_text("\n".join(lines) + "\n")


def _cell(value: object) -> str:
    if isinstance(value, (float, np.floating)):
        return repr(float(value)) if value != -1 else "-1"
    return str(value)


def write_recording_meta(path: Path, number: int, frames: int, v: dict[str, np.ndarray],
                         rows: int, frame_rate: float) -> None:
    """``NN_recordingMeta.csv``: a generated recording's place, date and time are placeholders
    (locationId 0, month 01.2000, Sat, 00:00) and it has no speed limit (-1)."""
    trucks = int(np.count_nonzero(v["class"] == "Truck"))
    total = int(v["id"].size)
    distance = float(np.sum(v["traveledDistance"]))
    meta = ("id,frameRate,locationId,speedLimit,month,weekDay,startTime,duration,"
            "totalDrivenDistance,totalDrivenTime,numVehicles,numCars,numTrucks,"
            "upperLaneMarkings,lowerLaneMarkings\n"
            f"{number},{frame_rate:g},0,-1,01.2000,Sat,00:00,{frames / frame_rate:.2f},"
            f"{distance:.2f},{rows / frame_rate:.2f},{total},{total - trucks},{trucks},"
            f"{';'.join(map(str, UPPER))},{';'.join(map(str, LOWER))}\n")
    path.write_text(meta)
