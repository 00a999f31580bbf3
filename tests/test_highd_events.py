"""The cut-in events file: a round trip, and every validation of its reader on hostile files."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from cases.errors import InputError
from cases.recorded import RecordedEvent, RecordedTrack
from verify.highd import events as ev


def _track(vid: int, n: int, start: int, rate: float, s0: float, d0: float, vs: float = 30.0,
           vd: float = 0.1) -> RecordedTrack:
    t = (start + np.arange(n)) / rate
    return RecordedTrack(vid, _length(vid), 1.8, t, s0 + vs * t, d0 + vd * t,
                         np.full(n, vs), np.full(n, vd))


def _length(vid: int) -> float:
    return 4.5 + vid / 10


def _event(i: int, others: int = 2) -> RecordedEvent:
    # parameters consistent with the tracks, as the reader checks: the follower at 30 m/s
    # (108 km/h), the cut-in 20 m ahead from the left (d > 0) moving right at 0.8 m/s
    rate = 25.0
    dx0 = 20.0 - 0.5 * _length(10 + i) - 0.5 * _length(20 + i)
    return RecordedEvent(
        recording=1, cut_in_id=10 + i, follower_id=20 + i, frame=100 + i, frame_rate=rate,
        direction=2, lane_from=7, lane_to=8, v_ego=108.0, v_cut=90.0 + i, dx0=dx0, v_lat=0.8,
        follower=_track(20 + i, 50, -10, rate, 0.0, 0.0),
        cut_in=_track(10 + i, 40, -5, rate, 20.0, 3.0, vs=(90.0 + i) / 3.6, vd=-0.8),
        others=tuple(_track(100 + j, 30 + j, -20 + j, rate, 50.0 * j, -3.5)
                     for j in range(others)))


EVENTS = [_event(0), _event(1, others=0), _event(2, others=3)]


def _same(a: RecordedTrack, b: RecordedTrack) -> bool:
    return (a.vehicle_id == b.vehicle_id and a.length == b.length and a.width == b.width
            and all(np.array_equal(getattr(a, n), getattr(b, n)) for n in ev.SAMPLES))


def test_round_trip_keeps_every_field(tmp_path: Path) -> None:
    path = tmp_path / "events.parquet"
    ev.write_events(path, EVENTS)
    back = ev.read_events(path)
    assert len(back) == len(EVENTS)
    for a, b in zip(EVENTS, back, strict=True):
        for n in ev.SCALAR_COLUMNS:
            assert getattr(a, n) == getattr(b, n), n
        assert _same(a.follower, b.follower) and _same(a.cut_in, b.cut_in)
        assert len(a.others) == len(b.others)
        assert all(_same(x, y) for x, y in zip(a.others, b.others, strict=True))
    table = ev.events_table(back)
    assert table["v_cut"].tolist() == [90.0, 91.0, 92.0]
    assert table["cut_in_id"].dtype == np.int64


def test_empty_file_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "none.parquet"
    ev.write_events(path, [])
    assert ev.read_events(path) == []


def _table() -> pa.Table:
    path_less = {n: [getattr(e, n) for e in EVENTS] for n in ev.SCALAR_COLUMNS}
    path_less["follower"] = [ev._track_dict(e.follower) for e in EVENTS]
    path_less["cut_in"] = [ev._track_dict(e.cut_in) for e in EVENTS]
    path_less["others"] = [[ev._track_dict(o) for o in e.others] for e in EVENTS]
    return pa.Table.from_pydict(path_less, schema=ev.schema())


def _refused(tmp_path: Path, table: pa.Table, *words: str) -> str:
    path = tmp_path / "bad.parquet"
    pq.write_table(table, path)
    with pytest.raises(InputError) as err:
        ev.read_events(path)
    msg = str(err.value)
    assert "\n" not in msg and "bad.parquet" in msg
    for w in words:
        assert w in msg, msg
    return msg


def _replace(table: pa.Table, name: str, values: list[object], type_: pa.DataType) -> pa.Table:
    i = table.schema.get_field_index(name)
    return table.set_column(i, pa.field(name, type_), pa.array(values, type=type_))


def test_truncated_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "events.parquet"
    ev.write_events(path, EVENTS)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(InputError, match="not a readable Parquet file"):
        ev.read_events(path)


def test_missing_extra_and_mistyped_columns_name_the_column(tmp_path: Path) -> None:
    t = _table()
    _refused(tmp_path, t.drop_columns(["dx0"]), "'dx0'", "missing")
    _refused(tmp_path, t.append_column("colour", pa.array(["red"] * 3)), "'colour'",
             "unexpected")
    _refused(tmp_path, _replace(t, "frame", [1.0, 2.0, 3.0], pa.float64()), "'frame'",
             "double", "int64 is due")
    # a nested field's type: vehicle_id as float inside the follower struct
    bad = t.column("follower").combine_chunks()
    fields = [bad.field(i) for i in range(bad.type.num_fields)]
    fields[0] = pa.array(np.asarray(fields[0]).astype(float))
    names = [bad.type.field(i).name for i in range(bad.type.num_fields)]
    mistyped = pa.StructArray.from_arrays(fields, names=names)
    i = t.schema.get_field_index("follower")
    _refused(tmp_path, t.set_column(i, "follower", mistyped), "'follower'", "vehicle_id: double")


def test_non_finite_and_out_of_bounds_values_are_refused(tmp_path: Path) -> None:
    t = _table()
    _refused(tmp_path, _replace(t, "v_lat", [0.8, float("nan"), 0.8], pa.float64()),
             "row 2", "'v_lat'", "not finite")
    _refused(tmp_path, _replace(t, "v_lat", [0.8, 0.8, 3.5], pa.float64()), "row 3", "'v_lat'",
             "bounds")
    _refused(tmp_path, _replace(t, "dx0", [-1.0, 1.0, 1.0], pa.float64()), "row 1", "'dx0'")
    _refused(tmp_path, _replace(t, "v_ego", [1.0, 251.0, 1.0], pa.float64()), "'v_ego'")
    _refused(tmp_path, _replace(t, "follower_id", [20, 0, 22], pa.int64()), "'follower_id'",
             "positive")
    _refused(tmp_path, _replace(t, "direction", [2, 3, 2], pa.int64()), "'direction'")
    _refused(tmp_path, _replace(t, "v_ego", [1.0, None, 1.0], pa.float64()), "'v_ego'", "null")


def _with_track(table: pa.Table, name: str, event: int, **change: object) -> pa.Table:
    rows = table.column(name).to_pylist()
    rows[event] = {**rows[event], **change}
    i = table.schema.get_field_index(name)
    field = table.schema.field(name)
    return table.set_column(i, field, pa.array(rows, type=field.type))


def test_track_samples_are_checked(tmp_path: Path) -> None:
    t = _table()
    f = t.column("follower").to_pylist()[1]
    s = list(f["s"])
    s[3] = float("inf")
    _refused(tmp_path, _with_track(t, "follower", 1, s=s), "row 2", "'follower'", "s: not finite")
    _refused(tmp_path, _with_track(t, "cut_in", 0, vd=[0.1] * 3), "row 1", "'cut_in'",
             "as many samples")
    times = list(f["t"])
    times[5] = times[5] + 0.01
    _refused(tmp_path, _with_track(t, "follower", 1, t=times), "row 2", "frame grid")
    skipped = list(f["t"])[:4] + [x + 0.04 for x in list(f["t"])[4:]]
    _refused(tmp_path, _with_track(t, "follower", 1, t=skipped), "row 2", "increasing")
    _refused(tmp_path, _with_track(t, "cut_in", 2, length=0.0), "row 3", "length")
    _refused(tmp_path, _with_track(t, "cut_in", 2, vehicle_id=99), "row 3", "cut_in_id")
    moved = [x + 1.0 for x in f["s"]]
    _refused(tmp_path, _with_track(t, "follower", 1, s=moved), "row 2", "s is not 0 at t = 0")


def test_others_are_checked(tmp_path: Path) -> None:
    t = _table()
    others = t.column("others").to_pylist()
    others[2][1] = {**others[2][1], "vehicle_id": others[2][0]["vehicle_id"]}
    i = t.schema.get_field_index("others")
    twice = t.set_column(i, t.schema.field("others"),
                         pa.array(others, type=t.schema.field("others").type))
    _refused(tmp_path, twice, "row 3", "'others'", "twice")


def test_sizes_are_bounded_before_reading(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                          ) -> None:
    path = tmp_path / "events.parquet"
    ev.write_events(path, EVENTS)
    monkeypatch.setattr(ev, "MAX_EVENTS_BYTES", 100)
    with pytest.raises(InputError, match="larger than the limit"):
        ev.read_events(path)
    monkeypatch.setattr(ev, "MAX_EVENTS_BYTES", 2**30)
    monkeypatch.setattr(ev, "MAX_EVENTS", 2)
    with pytest.raises(InputError, match="3 events, the limit is 2"):
        ev.read_events(path)
    monkeypatch.setattr(ev, "MAX_EVENTS", 10)
    total = sum(e.follower.t.size + e.cut_in.t.size + sum(o.t.size for o in e.others)
                for e in EVENTS)
    monkeypatch.setattr(ev, "MAX_EVENT_SAMPLES", total - 1)
    with pytest.raises(InputError, match=f"{total} track samples, the limit is {total - 1}"):
        ev.read_events(path)
    monkeypatch.setattr(ev, "MAX_EVENT_SAMPLES", total)
    assert len(ev.read_events(path)) == 3
    with pytest.raises(InputError, match="no such file"):
        ev.read_events(tmp_path / "absent.parquet")
    with pytest.raises(InputError, match="not a regular file"):
        ev.read_events(tmp_path)


def test_parameters_must_agree_with_their_tracks(tmp_path: Path) -> None:
    """A tampered parameter, or a track moved under it, is refused: the parameters are the
    tracks' values at t = 0 (docs/highd.md, "The events file")."""
    t = _table()
    assert len(ev.read_events(_write(tmp_path, t))) == 3  # the untampered table reads
    v_ego = [e.v_ego for e in EVENTS]
    v_ego[1] = 200.0  # in the case's bounds, but not the follower's 108 km/h
    _refused(tmp_path, _replace(t, "v_ego", v_ego, pa.float64()), "row 2", "'v_ego'",
             "follower's vs")
    v_cut = [e.v_cut for e in EVENTS]
    v_cut[0] += 0.01
    _refused(tmp_path, _replace(t, "v_cut", v_cut, pa.float64()), "row 1", "'v_cut'")
    c = t.column("cut_in").to_pylist()[2]
    _refused(tmp_path, _with_track(t, "cut_in", 2, s=[x - 200.0 for x in c["s"]]), "row 3",
             "'dx0'", "rear minus the follower's front")
    v_lat = [e.v_lat for e in EVENTS]
    v_lat[1] = 0.5  # the cut-in moves at 0.8 m/s toward the lane at t = 0: the peak is more
    _refused(tmp_path, _replace(t, "v_lat", v_lat, pa.float64()), "row 2", "'v_lat'")
    # the same event twice would count twice in a crash rate
    twice = pa.concat_tables([t, t.slice(1, 1)])
    _refused(tmp_path, twice, "row 4", "the same event")


def _write(tmp_path: Path, table: pa.Table) -> Path:
    path = tmp_path / "good.parquet"
    pq.write_table(table, path)
    return path


def test_implausible_sizes_are_refused(tmp_path: Path) -> None:
    t = _table()
    _refused(tmp_path, _with_track(t, "follower", 1, length=31.0), "row 2", "length", "limit")
    _refused(tmp_path, _with_track(t, "cut_in", 0, width=1e300), "row 1", "width", "limit")
    f = t.column("follower").to_pylist()[0]
    for n, value in (("vs", 1e308), ("vs", -80.0), ("s", 1e308), ("d", -6000.0), ("vd", 11.0)):
        values = list(f[n])
        values[-1] = value
        _refused(tmp_path, _with_track(t, "follower", 0, **{n: values}), "row 1", f"{n}:",
                 "limit")
    # a neighbour's track (no t = 0 due) a minute and more after the instant
    others = t.column("others").to_pylist()
    others[0][1] = {**others[0][1], "t": [x + 100.0 for x in others[0][1]["t"]]}
    i = t.schema.get_field_index("others")
    field = t.schema.field("others")
    late = t.set_column(i, field, pa.array(others, type=field.type))
    _refused(tmp_path, late, "row 1", "'others'", "t: |value| over the limit of 60 s")
