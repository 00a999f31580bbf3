"""Read one highD recording (``NN_recordingMeta.csv``, ``NN_tracksMeta.csv``, ``NN_tracks.csv``),
validate it in full and normalise it to one frame per driving direction (docs/highd.md).

The tracks file is read by pyarrow's multi-threaded CSV reader straight into typed columns
(about 1.5 million rows in a real recording; Python's csv module would take a minute and
gigabytes of objects); the two meta files are small and read by the csv module, which names the
row of a bad value by itself.  When pyarrow refuses a value, the file is scanned again by the
csv module to name the row and the column in one line, so the fast path needs no error parsing.

Normalisation (per row, with ``xc = x + width/2`` and ``yc = y + height/2`` the box centre in
image coordinates, y down):

- direction 2 (toward +x, lower lanes): ``s = xc``, ``d = y_right - yc``, ``vs = xVelocity``,
  ``vd = -yVelocity`` (likewise the accelerations), with ``y_right`` the last lower marking;
- direction 1 (toward -x, upper lanes): ``s = -xc``, ``d = yc - y_right``, ``vs = -xVelocity``,
  ``vd = yVelocity``, with ``y_right`` the first upper marking.

So s grows along travel, d is the distance to the left of the carriageway's right-hand edge
marking, and (s, d) is a right-handed frame seen from above for both directions.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from cases.errors import InputError
from verify.highd import schema
from verify.inputs import bounded_file, read_bounded, shown
from verify.limits import MAX_HIGHD_TRACKS_BYTES, MAX_SMALL_FILE_BYTES

Array = npt.NDArray[Any]


@dataclass(frozen=True)
class LaneGeometry:
    """The lanes of one driving direction in its normalised frame.

    ``lane_ids`` are highD laneIds ordered from the right-hand lane to the left-hand lane;
    ``right``/``left`` their bounding markings' d (m); ``markings`` every marking's d, ascending.
    """

    direction: int
    lane_ids: tuple[int, ...]
    right: tuple[float, ...]
    left: tuple[float, ...]
    markings: tuple[float, ...]
    y_right: float
    """The image y (m) of the right-hand edge marking, d = 0."""


@dataclass(frozen=True)
class RecordingMeta:
    id: int
    frame_rate: float
    location_id: int
    speed_limit: float
    month: str
    week_day: str
    start_time: str
    duration: float
    total_driven_distance: float
    total_driven_time: float
    num_vehicles: int
    num_cars: int
    num_trucks: int
    upper_markings: tuple[float, ...]
    lower_markings: tuple[float, ...]


@dataclass(frozen=True)
class Recording:
    """One recording, columnar.

    ``tracks``: every column of ``NN_tracks.csv`` by its published name (rows ordered by id, then
    frame) plus the normalised ``s``, ``d`` (m), ``vs``, ``vd`` (m/s), ``as``, ``ad`` (m/s²),
    ``xc``, ``yc`` (m, the image-frame centre) and ``direction``.  ``vehicles``: every column of
    ``NN_tracksMeta.csv`` (ids ascending) plus ``row_start``, the vehicle's first row in ``tracks``.
    ``lanes``: the lane geometry by driving direction.
    """

    meta: RecordingMeta
    tracks: dict[str, Array]
    vehicles: dict[str, Array]
    lanes: dict[int, LaneGeometry]

    @property
    def rows(self) -> int:
        return int(self.tracks["frame"].shape[0])


def lane_numbering(upper: Sequence[float], lower: Sequence[float]) -> dict[int, tuple[int, ...]]:
    """The laneIds of the lanes of each driving direction.

    highD numbers the strips between consecutive markings from the top, 1 above the first upper
    marking: the upper carriageway's lanes are 2..nU (nU upper markings), nU+1 is the strip
    between the carriageways, the lower lanes are nU+2..nU+nL and nU+nL+1 lies below the last
    marking.  With 4 and 4 markings: upper 2, 3, 4; lower 6, 7, 8.
    """
    nu, nl = len(upper), len(lower)
    return {schema.TOWARD_MINUS_X: tuple(range(2, nu + 1)),
            schema.TOWARD_PLUS_X: tuple(range(nu + 2, nu + nl + 1))}


def lane_geometry(upper: Sequence[float], lower: Sequence[float]) -> dict[int, LaneGeometry]:
    ids = lane_numbering(upper, lower)
    # direction 1 drives toward -x: its right-hand side is the top (small y) of the image
    up_right = upper[0]
    up_d = [y - up_right for y in upper]
    up = LaneGeometry(schema.TOWARD_MINUS_X, ids[schema.TOWARD_MINUS_X], tuple(up_d[:-1]),
                      tuple(up_d[1:]), tuple(up_d), up_right)
    # direction 2 drives toward +x: its right-hand side is the bottom (large y); lanes from the
    # bottom up, so its laneIds run downward in the list
    low_right = lower[-1]
    low_d = [low_right - y for y in reversed(lower)]
    low = LaneGeometry(schema.TOWARD_PLUS_X, tuple(reversed(ids[schema.TOWARD_PLUS_X])),
                       tuple(low_d[:-1]), tuple(low_d[1:]), tuple(low_d), low_right)
    return {up.direction: up, low.direction: low}


def recording_paths(folder: str | Path, number: int) -> tuple[Path, Path, Path]:
    base = Path(folder)
    return (base / f"{number:02d}_recordingMeta.csv", base / f"{number:02d}_tracksMeta.csv",
            base / f"{number:02d}_tracks.csv")


def read_recording(folder: str | Path, number: int) -> Recording:
    """Read, validate and normalise recording ``number`` of ``folder``; an InputError names the
    file, the row (1 = the first row after the header) and the column of the first problem."""
    meta_path, vehicles_path, tracks_path = recording_paths(folder, number)
    meta = _read_recording_meta(meta_path, number)
    vehicles = _read_tracks_meta(vehicles_path, meta)
    tracks = _read_tracks(tracks_path)
    _check_tracks(tracks_path, tracks, vehicles, meta)
    lanes = lane_geometry(meta.upper_markings, meta.lower_markings)
    _normalise(tracks, vehicles, lanes)
    return Recording(meta, tracks, vehicles, lanes)


def recordings_in(folder: str | Path) -> list[int]:
    """The recording numbers of ``folder`` (those with an ``NN_recordingMeta.csv``)."""
    found = []
    for p in sorted(Path(folder).glob("*_recordingMeta.csv")):
        head = p.name.split("_", 1)[0]
        if head.isdigit():
            found.append(int(head))
    return found


# --- the meta files -------------------------------------------------------------------------


def _csv_rows(path: Path) -> tuple[list[str], list[list[str]]]:
    data = read_bounded(path, MAX_SMALL_FILE_BYTES)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{shown(path)}: not a UTF-8 text file") from None
    rows = list(csv.reader(io.StringIO(text)))
    if not rows:
        raise InputError(f"{shown(path)}: empty, a header row is due")
    header = [h.strip() for h in rows[0]]
    body = [r for r in rows[1:] if r]
    for i, r in enumerate(body, 1):
        if len(r) != len(header):
            raise InputError(f"{shown(path)}: row {i}: {len(r)} fields, the header has "
                             f"{len(header)}")
    return header, body


def _require(path: Path, header: Sequence[str], names: Sequence[str]) -> dict[str, int]:
    where = {h: i for i, h in enumerate(header)}
    for n in names:
        if n not in where:
            raise InputError(f"{shown(path)}: column {n!r} missing")
    return where


MAX_INT = 2**31 - 1
"""The largest id, frame or count read: 2.7 years of frames at 25 Hz; sums of a recording's
counts stay far from int64's overflow."""


def _cell_int(path: Path, row: int, column: str, text: str) -> int:
    try:
        # (Python's int takes "1_000"; the fast reader does not, and neither does this one)
        value = int(text.strip()) if "_" not in text else int("x")
    except ValueError:
        raise InputError(f"{shown(path)}: row {row}, column {column!r}: {text!r} is not an "
                         "integer") from None
    if abs(value) > MAX_INT:
        raise InputError(f"{shown(path)}: row {row}, column {column!r}: {text!r} is out of "
                         f"range (|value| <= {MAX_INT:,})")
    return value


def cell_float(path: Path, row: int, column: str, text: str) -> float:
    try:
        value = float(text.strip()) if "_" not in text else float("x")
    except ValueError:
        raise InputError(f"{shown(path)}: row {row}, column {column!r}: {text!r} is not a "
                         "number") from None
    if not math.isfinite(value):
        raise InputError(f"{shown(path)}: row {row}, column {column!r}: {text!r} is not finite")
    return value


def _markings(path: Path, column: str, text: str) -> tuple[float, ...]:
    values = tuple(cell_float(path, 1, column, t) for t in text.split(";") if t.strip())
    if len(values) < 2:
        raise InputError(f"{shown(path)}: row 1, column {column!r}: {len(values)} markings, "
                         "at least 2 (one lane) are due")
    if any(b <= a for a, b in pairwise(values)):
        raise InputError(f"{shown(path)}: row 1, column {column!r}: markings must increase")
    return values


def _read_recording_meta(path: Path, number: int) -> RecordingMeta:
    header, body = _csv_rows(path)
    where = _require(path, header, schema.RECORDING_META_INT + schema.RECORDING_META_FLOAT
                     + schema.RECORDING_META_STR + schema.RECORDING_META_MARKINGS)
    if len(body) != 1:
        raise InputError(f"{shown(path)}: {len(body)} rows, one is due")
    r = body[0]
    i = {k: _cell_int(path, 1, k, r[where[k]]) for k in schema.RECORDING_META_INT}
    f = {k: cell_float(path, 1, k, r[where[k]]) for k in schema.RECORDING_META_FLOAT}
    upper = _markings(path, "upperLaneMarkings", r[where["upperLaneMarkings"]])
    lower = _markings(path, "lowerLaneMarkings", r[where["lowerLaneMarkings"]])
    if upper[-1] >= lower[0]:
        raise InputError(f"{shown(path)}: row 1, column 'lowerLaneMarkings': the lower "
                         "markings must lie below (at larger y than) the upper ones")
    if i["id"] != number:
        raise InputError(f"{shown(path)}: row 1, column 'id': {i['id']}, the file name says "
                         f"{number}")
    if not f["frameRate"] > 0:
        raise InputError(f"{shown(path)}: row 1, column 'frameRate': must be positive")
    if i["numCars"] + i["numTrucks"] != i["numVehicles"]:
        raise InputError(f"{shown(path)}: row 1, column 'numVehicles': {i['numVehicles']}, "
                         f"not numCars + numTrucks = {i['numCars'] + i['numTrucks']}")
    return RecordingMeta(
        id=i["id"], frame_rate=f["frameRate"], location_id=i["locationId"],
        speed_limit=f["speedLimit"], month=r[where["month"]], week_day=r[where["weekDay"]],
        start_time=r[where["startTime"]], duration=f["duration"],
        total_driven_distance=f["totalDrivenDistance"], total_driven_time=f["totalDrivenTime"],
        num_vehicles=i["numVehicles"], num_cars=i["numCars"], num_trucks=i["numTrucks"],
        upper_markings=upper, lower_markings=lower)


def _read_tracks_meta(path: Path, meta: RecordingMeta) -> dict[str, Array]:
    header, body = _csv_rows(path)
    where = _require(path, header, schema.TRACKS_META_INT + schema.TRACKS_META_FLOAT
                     + schema.TRACKS_META_STR)
    out: dict[str, Array] = {}
    for k in schema.TRACKS_META_INT:
        out[k] = np.array([_cell_int(path, n, k, r[where[k]]) for n, r in enumerate(body, 1)],
                          dtype=np.int64)
    for k in schema.TRACKS_META_FLOAT:
        out[k] = np.array([cell_float(path, n, k, r[where[k]]) for n, r in enumerate(body, 1)],
                          dtype=np.float64)
    classes = [r[where["class"]].strip() for r in body]
    for n, c in enumerate(classes, 1):
        if c not in schema.CLASSES:
            raise InputError(f"{shown(path)}: row {n}, column 'class': {c!r}, one of "
                             f"{', '.join(schema.CLASSES)} is due")
    out["class"] = np.array(classes, dtype=str)
    _check_tracks_meta(path, out, meta)
    return out


def _first(bad: Array) -> int:
    """The 1-based row of the first True of ``bad``."""
    return int(np.flatnonzero(bad)[0]) + 1


def _check_tracks_meta(path: Path, v: dict[str, Array], meta: RecordingMeta) -> None:
    n = len(v["id"])
    if n != meta.num_vehicles:
        raise InputError(f"{shown(path)}: {n} vehicles, the recording's numVehicles says "
                         f"{meta.num_vehicles}")
    ids = v["id"]
    if n and (ids[0] < 1 or np.any(np.diff(ids) <= 0)):
        bad = np.concatenate([[ids[0] < 1], np.diff(ids) <= 0])
        raise InputError(f"{shown(path)}: row {_first(bad)}, column 'id': ids must be positive "
                         "and ascending")
    checks = (
        ("drivingDirection", ~np.isin(v["drivingDirection"], (1, 2)), "must be 1 or 2"),
        ("finalFrame", v["finalFrame"] < v["initialFrame"], "before initialFrame"),
        ("numFrames", v["numFrames"] != v["finalFrame"] - v["initialFrame"] + 1,
         "not finalFrame - initialFrame + 1"),
        ("width", ~(v["width"] > 0), "a vehicle's length must be positive"),
        ("height", ~(v["height"] > 0), "a vehicle's width must be positive"),
        ("initialFrame", v["initialFrame"] < 0, "negative"),
    )
    for column, bad, why in checks:
        if np.any(bad):
            raise InputError(f"{shown(path)}: row {_first(bad)}, column {column!r}: {why}")
    trucks = int(np.count_nonzero(v["class"] == "Truck"))
    if trucks != meta.num_trucks:
        raise InputError(f"{shown(path)}: {trucks} trucks, the recording's numTrucks says "
                         f"{meta.num_trucks}")


# --- the tracks file ------------------------------------------------------------------------


def _read_tracks(path: Path) -> dict[str, Array]:
    bounded_file(path, MAX_HIGHD_TRACKS_BYTES)
    import pyarrow as pa
    from pyarrow import csv as pacsv

    with path.open("rb") as fh:
        header_line = fh.readline().decode("utf-8-sig", "replace")
    header = [h.strip() for h in next(csv.reader([header_line]), [])]
    _require(path, header, schema.TRACK_INT + schema.TRACK_FLOAT)
    types = {k: pa.int64() for k in schema.TRACK_INT}
    types |= {k: pa.float64() for k in schema.TRACK_FLOAT}
    wanted = list(schema.TRACK_INT + schema.TRACK_FLOAT)
    # no null values: an empty cell is a wrong type, not a missing value
    convert = pacsv.ConvertOptions(column_types=types, include_columns=wanted, null_values=[],
                                   strings_can_be_null=False)
    try:
        table = pacsv.read_csv(path, convert_options=convert)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        _locate_bad_cell(path, header)
        raise InputError(f"{shown(path)}: not a readable CSV file") from None
    except OSError as err:
        raise InputError(f"{shown(path)}: cannot read ({err.strerror or err})") from None
    out: dict[str, Array] = {}
    for k in wanted:
        # (the threaded reader gives each column in chunks: to_numpy joins them in one copy)
        out[k] = table.column(k).to_numpy()
    del table
    for k in schema.TRACK_FLOAT:
        finite = np.isfinite(out[k])
        if not finite.all():
            raise InputError(f"{shown(path)}: row {_first(~finite)}, column {k!r}: not finite")
    return out


def _locate_bad_cell(path: Path, header: list[str]) -> None:
    """Scan the file slowly to name the first cell pyarrow refused; only on the error path."""
    ints = {header.index(k): k for k in schema.TRACK_INT}
    floats = {header.index(k): k for k in schema.TRACK_FLOAT}
    with path.open(newline="", encoding="utf-8-sig", errors="replace") as fh:
        reader = csv.reader(fh)
        next(reader, None)
        for n, row in enumerate(reader, 1):
            if len(row) != len(header):
                raise InputError(f"{shown(path)}: row {n}: {len(row)} fields, the header has "
                                 f"{len(header)}")
            for i, k in ints.items():
                _cell_int(path, n, k, row[i])
            for i, k in floats.items():
                cell_float(path, n, k, row[i])


def _check_tracks(path: Path, t: dict[str, Array], v: dict[str, Array],
                  meta: RecordingMeta) -> None:
    """Every row belongs to its vehicle's consecutive frames, every neighbour is in the frame,
    every lane is one of the vehicle's carriageway, each row agrees with the vehicle's meta."""
    rows = len(t["frame"])
    counts = v["numFrames"]
    total = int(counts.sum())
    starts = np.cumsum(counts) - counts
    v["row_start"] = starts
    n = min(rows, total)
    # each vehicle's rows clipped to the file's: a meta promising more rows than the file has
    # costs no memory beyond the file's
    clipped = np.minimum(starts + counts, rows) - np.minimum(starts, rows)
    owner = np.repeat(np.arange(len(counts)), clipped)
    expected_id = v["id"][owner]
    expected_frame = v["initialFrame"][owner] + (np.arange(n) - starts[owner])
    bad_id = t["id"][:n] != expected_id
    bad_frame = t["frame"][:n] != expected_frame
    if bad_id.any() or bad_frame.any():
        row = _first(bad_id | bad_frame)
        if bad_id[row - 1]:
            raise InputError(
                f"{shown(path)}: row {row}, column 'id': {t['id'][row - 1]}, vehicle "
                f"{expected_id[row - 1]} is due (rows ordered by id and frame, numFrames each)")
        raise InputError(
            f"{shown(path)}: row {row}, column 'frame': frame gap, {t['frame'][row - 1]} where "
            f"{expected_frame[row - 1]} is due for vehicle {expected_id[row - 1]}")
    if rows != total:
        raise InputError(f"{shown(path)}: {rows} rows, the tracksMeta's numFrames add up to "
                         f"{total}")
    owner = np.repeat(np.arange(len(counts)), counts)
    _check_rows_against_meta(path, t, v, owner, meta)
    _check_neighbours(path, t)


def _check_rows_against_meta(path: Path, t: dict[str, Array], v: dict[str, Array],
                             owner: Array, meta: RecordingMeta) -> None:
    direction = v["drivingDirection"][owner]
    lanes = lane_numbering(meta.upper_markings, meta.lower_markings)
    upper = np.isin(t["laneId"], lanes[schema.TOWARD_MINUS_X])
    lower = np.isin(t["laneId"], lanes[schema.TOWARD_PLUS_X])
    toward_minus = direction == schema.TOWARD_MINUS_X
    bad_lane = np.where(toward_minus, ~upper, ~lower)
    if bad_lane.any():
        r = _first(bad_lane)
        ids = lanes[int(direction[r - 1])]
        raise InputError(f"{shown(path)}: row {r}, column 'laneId': {t['laneId'][r - 1]} is not "
                         f"a lane of driving direction {direction[r - 1]} of vehicle "
                         f"{t['id'][r - 1]} (lanes {ids[0]}.."
                         f"{ids[-1]} between its markings)")
    # a vehicle on the upper carriageway moves toward -x; 0 is allowed (standing traffic)
    bad_sign = np.where(toward_minus, t["xVelocity"] > 0, t["xVelocity"] < 0)
    if bad_sign.any():
        r = _first(bad_sign)
        raise InputError(f"{shown(path)}: row {r}, column 'xVelocity': {t['xVelocity'][r - 1]} "
                         f"against drivingDirection {direction[r - 1]} of vehicle "
                         f"{t['id'][r - 1]}")
    # the box's size is the vehicle's, constant over its track (1 mm: the files' rounding)
    for column in ("width", "height"):
        bad = np.abs(t[column] - v[column][owner]) > 1e-3
        if bad.any():
            r = _first(bad)
            raise InputError(f"{shown(path)}: row {r}, column {column!r}: {t[column][r - 1]}, "
                             f"the tracksMeta says {v[column][owner[r - 1]]}")


def _check_neighbours(path: Path, t: dict[str, Array]) -> None:
    # rows are ordered by (id, frame) (checked above), so these keys are sorted
    span = int(t["frame"].max(initial=0)) + 2
    keys = t["id"] * span + t["frame"]
    top = int(t["id"].max(initial=0))
    for column in schema.NEIGHBOURS:
        named = t[column]
        mask = named != 0
        if not mask.any():
            continue
        # an id beyond the largest is absent; clipped first so that the key cannot overflow
        out_of_range = (named[mask] < 1) | (named[mask] > top)
        wanted = np.clip(named[mask], 0, top) * span + t["frame"][mask]
        pos = np.minimum(np.searchsorted(keys, wanted), len(keys) - 1)
        missing = (keys[pos] != wanted) | out_of_range
        if missing.any():
            r = int(np.flatnonzero(mask)[np.flatnonzero(missing)[0]]) + 1
            raise InputError(f"{shown(path)}: row {r}, column {column!r}: vehicle "
                             f"{named[r - 1]} is not in frame {t['frame'][r - 1]}")
        del wanted, pos, missing


def _normalise(t: dict[str, Array], v: dict[str, Array],
               lanes: dict[int, LaneGeometry]) -> None:
    owner = np.repeat(np.arange(len(v["id"])), v["numFrames"])
    direction = v["drivingDirection"][owner].astype(np.int8)
    del owner
    plus = direction == schema.TOWARD_PLUS_X
    sign = np.where(plus, 1.0, -1.0)
    y_right = np.where(plus, lanes[schema.TOWARD_PLUS_X].y_right,
                       lanes[schema.TOWARD_MINUS_X].y_right)
    xc = t["x"] + 0.5 * t["width"]
    yc = t["y"] + 0.5 * t["height"]
    t["xc"], t["yc"], t["direction"] = xc, yc, direction
    t["s"] = sign * xc
    # d = y_right - yc toward +x, yc - y_right toward -x: -sign * (yc - y_right)
    t["d"] = -sign * (yc - y_right)
    t["vs"] = sign * t["xVelocity"]
    t["vd"] = -sign * t["yVelocity"]
    t["as"] = sign * t["xAcceleration"]
    t["ad"] = -sign * t["yAcceleration"]
