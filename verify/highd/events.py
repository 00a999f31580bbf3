"""The cut-in events file: extracted events (``cases.recorded.RecordedEvent``) as Parquet, and
its validating reader (docs/highd.md, "The events file").

One row per event.  The scalar fields of ``RecordedEvent`` are columns of their own (``int64``
ids, frames, direction and lanes; ``float64`` frame rate and parameters), so that a table of the
parameters reads without the tracks.  The tracks are nested columns of one struct type,
``TRACK``: ``vehicle_id`` (int64), ``length``, ``width`` (float64, m) and ``t``, ``s``, ``d``,
``vs``, ``vd`` (``list<float64>``, one value per frame); ``follower`` and ``cut_in`` are one
such struct each, ``others`` a list of them.  Nested columns keep an event in one row, so a
reader never has to join tables by event number, and Parquet stores the samples as plain
float64 columns (no per-sample objects).

Any file read back is validated in full before anything is built from it (the developers'
guide): its size before opening it, its exact schema and row count from the footer before
reading the data, then every value.  The first problem is one line naming the file and the
column (and the event's row, 1 = the first).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from cases.errors import InputError
from cases.recorded import RecordedEvent, RecordedTrack
from verify.highd.instant import smooth
from verify.inputs import bounded_file, shown
from verify.limits import (
    MAX_EVENT_SAMPLES,
    MAX_EVENT_VEHICLES,
    MAX_EVENTS,
    MAX_EVENTS_BYTES,
    MAX_TRACK_DISTANCE,
    MAX_TRACK_LATERAL_SPEED,
    MAX_TRACK_LENGTH,
    MAX_TRACK_TIME,
    MAX_TRACK_WIDTH,
)

if TYPE_CHECKING:
    import pyarrow as pa

Array = npt.NDArray[Any]

INT_COLUMNS = ("recording", "cut_in_id", "follower_id", "frame", "direction", "lane_from",
               "lane_to")
FLOAT_COLUMNS = ("frame_rate", "v_ego", "v_cut", "dx0", "v_lat")
SCALAR_COLUMNS = INT_COLUMNS + FLOAT_COLUMNS
TRACK_COLUMNS = ("follower", "cut_in", "others")
SAMPLES = ("t", "s", "d", "vs", "vd")
"""The per-frame fields of a track, in ``RecordedTrack``'s order."""

MAX_ID = 2**31 - 1
"""The largest id, frame or lane read (the recordings' own bound)."""

GRID_TOLERANCE = 1e-6
"""Frames: how far ``t × frame_rate`` may lie from a whole number (float64 rounding of
``k / frame_rate`` is some 1e-12 frames)."""


KMH = 3.6
"""km/h per m/s."""

SPEED_TOLERANCE = (1e-6, 1e-9)
"""(relative, km/h): how far ``v_ego`` and ``v_cut`` may lie from 3.6 × the follower's and the
cut-in's ``vs`` at t = 0.  The extraction takes them from that very row, so only float64
rounding separates them."""

GAP_TOLERANCE = (1e-6, 1e-3)
"""(relative, m): how far ``dx0`` may lie from the cut-in's ``s`` at t = 0 minus half of each
track's length.  The extraction takes the lengths from the rows at the instant, the tracks
from tracksMeta; the reader lets the two differ by 1 mm (the files' rounding), half of each
enters."""

LATERAL_TOLERANCE = 0.05
"""m/s: the slack of the ``v_lat`` check (the stored track is smoothed near its own ends and the
extraction near the manoeuvre's, so the two smoothings can differ a little there)."""


def _track_type() -> pa.DataType:
    import pyarrow as pa

    return pa.struct([("vehicle_id", pa.int64()), ("length", pa.float64()),
                      ("width", pa.float64())]
                     + [(n, pa.list_(pa.float64())) for n in SAMPLES])


def schema() -> pa.Schema:
    """The events file's Arrow schema, column by column."""
    import pyarrow as pa

    track = _track_type()
    return pa.schema([(n, pa.int64()) for n in INT_COLUMNS]
                     + [(n, pa.float64()) for n in FLOAT_COLUMNS]
                     + [("follower", track), ("cut_in", track), ("others", pa.list_(track))])


# --- writing --------------------------------------------------------------------------------


def _track_dict(track: RecordedTrack) -> dict[str, Any]:
    out: dict[str, Any] = {"vehicle_id": int(track.vehicle_id), "length": float(track.length),
                           "width": float(track.width)}
    for n in SAMPLES:
        out[n] = np.asarray(getattr(track, n), dtype=np.float64)
    return out


def write_events(path: str | Path, events: Sequence[RecordedEvent]) -> None:
    """Writes ``events`` to the Parquet file ``path`` atomically (a temporary file renamed
    into place: an interrupted write leaves the old file whole)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from verify.report.files import atomic_path

    columns: dict[str, list[Any]] = {n: [getattr(e, n) for e in events] for n in SCALAR_COLUMNS}
    columns["follower"] = [_track_dict(e.follower) for e in events]
    columns["cut_in"] = [_track_dict(e.cut_in) for e in events]
    columns["others"] = [[_track_dict(o) for o in e.others] for e in events]
    table = pa.Table.from_pydict(columns, schema=schema())
    with atomic_path(Path(path)) as tmp:
        pq.write_table(table, tmp)


def events_table(events: Sequence[RecordedEvent]) -> dict[str, Array]:
    """The scalar columns of ``events`` (int64 and float64 arrays, one value per event)."""
    out: dict[str, Array] = {}
    for n in INT_COLUMNS:
        out[n] = np.array([getattr(e, n) for e in events], dtype=np.int64)
    for n in FLOAT_COLUMNS:
        out[n] = np.array([getattr(e, n) for e in events], dtype=np.float64)
    return out


# --- reading --------------------------------------------------------------------------------


def _shape(t: pa.DataType) -> str:
    """A type as text, list items' field names and nullability left out (pyarrow names a
    list's item "item", Parquet "element": the same column)."""
    import pyarrow as pa

    if pa.types.is_struct(t):
        return "struct<" + ", ".join(f"{t.field(i).name}: {_shape(t.field(i).type)}"
                                     for i in range(t.num_fields)) + ">"
    if pa.types.is_list(t):
        return f"list<{_shape(t.value_type)}>"
    return str(t)


def _check_schema(path: Path, found: pa.Schema) -> None:
    want = schema()
    names = found.names
    for n in want.names:
        if n not in names:
            raise InputError(f"{shown(path)}: column {n!r} missing")
    for n in names:
        if n not in want.names:
            raise InputError(f"{shown(path)}: column {n!r} unexpected (an events file has "
                             f"{', '.join(want.names)})")
    if len(set(names)) != len(names):
        raise InputError(f"{shown(path)}: a column appears twice")
    for n in want.names:
        got, due = _shape(found.field(n).type), _shape(want.field(n).type)
        if got != due:
            raise InputError(f"{shown(path)}: column {n!r}: type {got}, {due} is due")


def _leaf_values(meta: Any, suffix: str) -> int:
    """Values of the leaf columns whose path ends with ``suffix``, from the footer."""
    total = 0
    for g in range(meta.num_row_groups):
        group = meta.row_group(g)
        for c in range(group.num_columns):
            col = group.column(c)
            if col.path_in_schema.endswith(suffix):
                total += int(col.num_values)
    return total


def _open(path: Path) -> pa.Table:
    """The file's table, after its size, schema, row count and sample count were checked."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    bounded_file(path, MAX_EVENTS_BYTES)
    try:
        pf = pq.ParquetFile(path)
        _check_schema(path, pf.schema_arrow)
        rows = pf.metadata.num_rows
        if rows > MAX_EVENTS:
            raise InputError(f"{shown(path)}: {rows:,} events, the limit is {MAX_EVENTS:,}")
        # every track has one t per sample; the footer counts them before any data is read
        # (and counts an event's empty list of others as one more: a bound, checked exactly
        # once read)
        samples = _leaf_values(pf.metadata, ".t.list.element") + _leaf_values(
            pf.metadata, ".t.list.item")
        if samples > MAX_EVENT_SAMPLES + rows:
            _too_many_samples(path, samples)
        table = pf.read()
    except (pa.ArrowException, OSError, ValueError) as err:
        raise InputError(f"{shown(path)}: not a readable Parquet file ({_first_line(err)})"
                         ) from None
    return table


def _too_many_samples(path: Path, samples: int) -> None:
    raise InputError(f"{shown(path)}: {samples:,} track samples, the limit is "
                     f"{MAX_EVENT_SAMPLES:,}")


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _nulls(array: Any) -> bool:
    """Whether ``array`` or anything nested in it holds a null."""
    import pyarrow as pa

    if array.null_count:
        return True
    if pa.types.is_struct(array.type):
        return any(_nulls(array.field(i)) for i in range(array.type.num_fields))
    if pa.types.is_list(array.type):
        return _nulls(array.flatten())
    return False


@dataclass(frozen=True)
class _Tracks:
    """One track column flattened: per track its row (event), id, size and sample offsets."""

    event: Array
    vehicle_id: Array
    length: Array
    width: Array
    offsets: Array
    samples: dict[str, Array]


def _offsets(lists: Any) -> Array:
    o = np.asarray(lists.offsets, dtype=np.int64)
    return o - o[0]


def _tracks(path: Path, name: str, column: Any, rows: int) -> _Tracks:
    """Flattens a struct column (``follower``, ``cut_in``) or a list of them (``others``)."""
    if name == "others":
        per_event = np.diff(_offsets(column))
        if per_event.size and per_event.max() + 2 > MAX_EVENT_VEHICLES:
            r = int(np.argmax(per_event + 2 > MAX_EVENT_VEHICLES)) + 1
            raise InputError(f"{shown(path)}: row {r}, column 'others': "
                             f"{per_event[r - 1] + 2} tracks, the limit is {MAX_EVENT_VEHICLES}")
        event = np.repeat(np.arange(rows), per_event)
        column = column.flatten()
    else:
        event = np.arange(rows)
    samples: dict[str, Array] = {}
    # (a sliced list array's offsets need not start at 0; its flattened values do)
    offsets = _offsets(column.field("t"))
    for n in SAMPLES:
        lists = column.field(n)
        if not np.array_equal(_offsets(lists), offsets):
            bad = np.flatnonzero(np.diff(_offsets(lists)) != np.diff(offsets))
            r = int(event[bad[0]]) + 1
            raise InputError(f"{shown(path)}: row {r}, column {name!r}: {n!r} has not as many "
                             "samples as 't'")
        samples[n] = np.asarray(lists.flatten().to_numpy(zero_copy_only=False),
                                dtype=np.float64)
    return _Tracks(event, np.asarray(column.field("vehicle_id").to_numpy(zero_copy_only=False)),
                   np.asarray(column.field("length").to_numpy(zero_copy_only=False)),
                   np.asarray(column.field("width").to_numpy(zero_copy_only=False)),
                   offsets, samples)


def _fail(path: Path, bad: Array, rows_of: Array, column: str, why: str) -> None:
    if bad.any():
        r = int(rows_of[int(np.argmax(bad))]) + 1
        raise InputError(f"{shown(path)}: row {r}, column {column!r}: {why}")


def _check_scalars(path: Path, c: dict[str, Array]) -> None:
    from cases.cut_in import SPACE

    rows = np.arange(len(c["recording"]))
    for n in INT_COLUMNS:
        low = 0 if n in ("recording", "frame") else 1
        _fail(path, (c[n] < low) | (c[n] > MAX_ID), rows, n,
              f"{'non-negative' if low == 0 else 'positive'} and at most {MAX_ID:,} is due")
    for n in FLOAT_COLUMNS:
        _fail(path, ~np.isfinite(c[n]), rows, n, "not finite")
    _fail(path, ~(c["frame_rate"] > 0), rows, "frame_rate", "must be positive")
    _fail(path, ~np.isin(c["direction"], (1, 2)), rows, "direction", "must be 1 or 2")
    _fail(path, c["lane_from"] == c["lane_to"], rows, "lane_to", "the same as lane_from")
    _fail(path, c["cut_in_id"] == c["follower_id"], rows, "cut_in_id", "the follower's id")
    for p in SPACE.parameters:
        _fail(path, (c[p.name] < p.low) | (c[p.name] > p.high), rows, p.name,
              f"outside the cut_in case's bounds [{p.low:g}, {p.high:g}] {p.unit}")


def _check_tracks(path: Path, name: str, tr: _Tracks, rate: Array) -> None:
    ev = tr.event
    _fail(path, (tr.vehicle_id < 1) | (tr.vehicle_id > MAX_ID), ev, name,
          "vehicle_id: positive and at most 2,147,483,647 is due")
    for n, top in (("length", MAX_TRACK_LENGTH), ("width", MAX_TRACK_WIDTH)):
        size = getattr(tr, n)
        _fail(path, ~(np.isfinite(size) & (size > 0)), ev, name,
              f"{n}: must be positive and finite")
        _fail(path, size > top, ev, name, f"{n}: over the limit of {top:g} m")
    counts = np.diff(tr.offsets)
    _fail(path, counts < 1, ev, name, "a track without samples")
    owner = np.repeat(np.arange(counts.size), counts)
    for n in SAMPLES:
        finite = np.isfinite(tr.samples[n])
        if not finite.all():
            _fail(path, ~finite, ev[owner], name, f"{n}: not finite")
    for n, top, unit in _sample_bounds():
        _fail(path, np.abs(tr.samples[n]) > top, ev[owner], name,
              f"{n}: |value| over the limit of {top:g} {unit}")
    # t on the event's frame grid (t × rate whole), one frame apart within each track
    k = tr.samples["t"] * rate[ev[owner]]
    _fail(path, np.abs(k - np.round(k)) > GRID_TOLERANCE, ev[owner], name,
          "t: not on the frame grid (a multiple of 1/frame_rate)")
    _fail(path, np.abs(tr.samples["t"]) > MAX_TRACK_TIME, ev[owner], name,
          f"t: |value| over the limit of {MAX_TRACK_TIME:g} s")
    step = np.diff(np.round(k))
    same = owner[1:] == owner[:-1]
    _fail(path, same & (step != 1), ev[owner[1:]], name,
          "t: not increasing by 1/frame_rate from sample to sample")


def _sample_bounds() -> tuple[tuple[str, float, str], ...]:
    from cases.cut_in import SPACE

    # a speed along travel beyond the case's fastest (v_ego's and v_cut's bound) is no road's
    fastest = max(p.high for p in SPACE.parameters if p.name in ("v_ego", "v_cut")) / KMH
    return (("s", MAX_TRACK_DISTANCE, "m"), ("d", MAX_TRACK_DISTANCE, "m"),
            ("vs", fastest, "m/s"), ("vd", MAX_TRACK_LATERAL_SPEED, "m/s"))


def _check_events_tracks(path: Path, c: dict[str, Array], tracks: dict[str, _Tracks]) -> None:
    rows = np.arange(len(c["recording"]))
    _fail(path, tracks["follower"].vehicle_id != c["follower_id"], rows, "follower",
          "vehicle_id is not follower_id")
    _fail(path, tracks["cut_in"].vehicle_id != c["cut_in_id"], rows, "cut_in",
          "vehicle_id is not cut_in_id")
    for name in ("follower", "cut_in"):
        tr = tracks[name]
        k = np.round(tr.samples["t"] * c["frame_rate"][np.repeat(rows, np.diff(tr.offsets))])
        # the first sample at or after t = 0 must be t = 0: the reference instant is recorded
        has_zero = np.zeros(rows.size, dtype=bool)
        zero = np.flatnonzero(k == 0)
        owner = np.repeat(rows, np.diff(tr.offsets))
        has_zero[owner[zero]] = True
        _fail(path, ~has_zero, rows, name, "no sample at t = 0 (the reference instant)")
        if name == "follower":
            off = np.zeros(rows.size)
            off[owner[zero]] = tr.samples["s"][zero]
            _fail(path, np.abs(off) > 1e-6, rows, name,
                  "s is not 0 at t = 0 (the frame is the follower's centre at t = 0)")
    others = tracks["others"]
    if others.event.size:
        key = np.stack([others.event, others.vehicle_id], axis=1)
        _, first = np.unique(key, axis=0, return_index=True)
        dup = np.ones(others.event.size, dtype=bool)
        dup[first] = False
        _fail(path, dup, others.event, "others", "a vehicle_id appears twice")
        clash = ((others.vehicle_id == c["follower_id"][others.event])
                 | (others.vehicle_id == c["cut_in_id"][others.event]))
        _fail(path, clash, others.event, "others", "the follower or the cut-in again")


def read_events(path: str | Path) -> list[RecordedEvent]:
    """Reads and validates the events file ``path``; an InputError names the first problem
    (file, row, column) in one line."""
    p = Path(path)
    table = _open(p)
    rows = table.num_rows
    columns = {n: table.column(n).combine_chunks() for n in table.column_names}
    del table
    for n, col in columns.items():
        if _nulls(col):
            raise InputError(f"{shown(p)}: column {n!r}: null values (none are allowed)")
    scalars = {n: np.asarray(columns[n].to_numpy(zero_copy_only=False)) for n in SCALAR_COLUMNS}
    _check_scalars(p, scalars)
    tracks = {n: _tracks(p, n, columns[n], rows) for n in TRACK_COLUMNS}
    del columns
    samples = sum(int(tr.offsets[-1] - tr.offsets[0]) for tr in tracks.values())
    if samples > MAX_EVENT_SAMPLES:
        _too_many_samples(p, samples)
    for n, tr in tracks.items():
        _check_tracks(p, n, tr, scalars["frame_rate"])
    _check_events_tracks(p, scalars, tracks)
    _check_duplicates(p, scalars)
    _check_parameters(p, scalars, tracks)
    return _build(scalars, tracks)


def _check_duplicates(path: Path, c: dict[str, Array]) -> None:
    """The same event twice would count twice in a crash rate and narrow its interval."""
    rows = np.arange(len(c["recording"]))
    if not rows.size:
        return
    key = np.stack([c[n] for n in ("recording", "cut_in_id", "follower_id", "frame")], axis=1)
    _, first = np.unique(key, axis=0, return_index=True)
    dup = np.ones(rows.size, dtype=bool)
    dup[first] = False
    _fail(path, dup, rows, "frame", "the same event (recording, cut_in_id, follower_id, "
          "frame) as an earlier row")


def _at_zero(tr: _Tracks, c: dict[str, Array], n: str) -> Array:
    """Per event the track's sample ``n`` at t = 0 (each track has one, checked before)."""
    owner = np.repeat(np.arange(tr.offsets.size - 1), np.diff(tr.offsets))
    zero = np.flatnonzero(np.round(tr.samples["t"] * c["frame_rate"][owner]) == 0)
    out = np.zeros(tr.offsets.size - 1)
    out[owner[zero]] = tr.samples[n][zero]
    return out


def _near(found: Array, due: Array, tolerance: tuple[float, float]) -> Array:
    relative, absolute = tolerance
    return np.abs(found - due) <= relative * np.abs(due) + absolute


def _check_parameters(path: Path, c: dict[str, Array], tracks: dict[str, _Tracks]) -> None:
    """The four parameters against the tracks they were measured on (docs/highd.md)."""
    rows = np.arange(len(c["recording"]))
    f, ci = tracks["follower"], tracks["cut_in"]
    for n, tr in (("v_ego", f), ("v_cut", ci)):
        due = KMH * _at_zero(tr, c, "vs")
        _fail(path, ~_near(c[n], due, SPEED_TOLERANCE), rows, n,
              f"not 3.6 × the {'follower' if tr is f else 'cut-in'}'s vs at t = 0")
    gap = _at_zero(ci, c, "s") - 0.5 * ci.length - 0.5 * f.length
    _fail(path, ~_near(c["dx0"], gap, GAP_TOLERANCE), rows, "dx0",
          "not the cut-in's rear minus the follower's front at t = 0 (its tracks' s and "
          "lengths)")
    _fail(path, ~(c["v_lat"] > 0), rows, "v_lat", "must be positive (a cut-in moves toward "
          "the lane)")
    # v_lat is the peak of the whole manoeuvre, which the stored window (clipped to the
    # follower's track, perhaps ending right after t = 0) need not hold, and the cut-in may
    # move on into a further lane within it: so v_lat is not recomputed, only bounded from
    # below by the speed at t = 0, where the peak's rule puts 0.9 of it (docs/highd.md)
    _fail(path, _toward_at_zero(ci, c) > c["v_lat"] + LATERAL_TOLERANCE, rows, "v_lat",
          "below the cut-in's smoothed lateral speed toward the lane at t = 0 (v_lat is "
          "its peak)")


def _toward_at_zero(tr: _Tracks, c: dict[str, Array]) -> Array:
    """Per event the cut-in's lateral speed toward the follower's lane at t = 0, smoothed as
    ``instant.smooth`` does over the stored track (positive toward the lane: the cut-in comes
    from the side its d at t = 0 lies on, as ``RecordedEvent.side`` says)."""
    out = np.zeros(tr.offsets.size - 1)
    for i in range(out.size):
        lo, hi = int(tr.offsets[i]), int(tr.offsets[i + 1])
        rate = float(c["frame_rate"][i])
        k = np.round(tr.samples["t"][lo:hi] * rate)
        j = int(np.flatnonzero(k == 0)[0])
        side = 1.0 if tr.samples["d"][lo + j] > 0 else -1.0
        out[i] = smooth(-side * tr.samples["vd"][lo:hi], rate)[j]
    return out


def _track(tr: _Tracks, i: int) -> RecordedTrack:
    lo, hi = int(tr.offsets[i]), int(tr.offsets[i + 1])
    s = {n: tr.samples[n][lo:hi].copy() for n in SAMPLES}
    return RecordedTrack(int(tr.vehicle_id[i]), float(tr.length[i]), float(tr.width[i]),
                         s["t"], s["s"], s["d"], s["vs"], s["vd"])


def _build(c: dict[str, Array], tracks: dict[str, _Tracks]) -> list[RecordedEvent]:
    others = tracks["others"]
    # the others of event i are the consecutive tracks others.event == i
    first = np.searchsorted(others.event, np.arange(len(c["recording"]) + 1))
    out = []
    for i in range(len(c["recording"])):
        ints = {n: int(c[n][i]) for n in INT_COLUMNS}
        floats = {n: float(c[n][i]) for n in FLOAT_COLUMNS}
        scalars: dict[str, Any] = {**ints, **floats}
        out.append(RecordedEvent(
            **scalars, follower=_track(tracks["follower"], i),
            cut_in=_track(tracks["cut_in"], i),
            others=tuple(_track(others, j) for j in range(int(first[i]), int(first[i + 1])))))
    return out
