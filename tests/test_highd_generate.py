"""The highD generator: its recordings read, its labels agree with the tracks and with the rule,
the traffic is physical (no overlap, bounded accelerations), the derived columns agree with the
positions, it is deterministic, and ``cutin highd generate`` fails in one line and writes
atomically."""

from __future__ import annotations

import filecmp
import json
from pathlib import Path

import numpy as np
import pytest

from verify.cli import main
from verify.highd import generate as gen
from verify.highd import instant, rule, traffic
from verify.highd.reader import Recording, read_recording

DATA = Path(__file__).parent / "data" / "highd-generated"
COMMAND = ["--minutes", "3", "--seed", "4", "--flow", "15", "--cut-ins", "10"]
"""The committed recording's command (its README)."""
FPS = traffic.FRAME_RATE


@pytest.fixture(scope="module")
def rec() -> Recording:
    return read_recording(DATA, 1)


@pytest.fixture(scope="module")
def events() -> list[gen.PlantedEvent]:
    return gen.read_events(DATA / "01_plantedEvents.csv")


@pytest.fixture(scope="module")
def clean() -> gen.Generated:
    """The committed recording's traffic without noise, in memory."""
    return gen.generate(gen.Settings(minutes=3, seed=4, flow=15, cut_ins=10,
                                     noise=gen.NO_NOISE))


def track(rec: Recording, vid: int) -> dict[str, np.ndarray]:
    rows = rec.tracks["id"] == vid
    return {k: v[rows] for k, v in rec.tracks.items()}


def row_at(rec: Recording, vid: int, frame: int) -> int:
    hit = np.flatnonzero((rec.tracks["id"] == vid) & (rec.tracks["frame"] == frame))
    assert hit.size == 1, (vid, frame)
    return int(hit[0])


# --- the committed recording ----------------------------------------------------------------


def test_committed_recording_is_its_commands_output(tmp_path: Path) -> None:
    # deterministic for a seed, and the README's command is the one that made the files
    assert main(["highd", "generate", "--out", str(tmp_path), *COMMAND]) == 0
    names = ["01_recordingMeta.csv", "01_tracksMeta.csv", "01_tracks.csv",
             "01_plantedEvents.csv"]
    match, mismatch, errors = filecmp.cmpfiles(DATA, tmp_path, names, shallow=False)
    assert match == names, (mismatch, errors)
    assert sum((DATA / n).stat().st_size for n in names) < 1.5 * 2**20


def test_committed_recording_plants_every_kind(rec: Recording,
                                               events: list[gen.PlantedEvent]) -> None:
    kinds = [e.kind for e in events]
    assert kinds.count("cut_in") == 10
    assert all(kinds.count(k) == 1 for k in gen.NEGATIVES)
    cuts = [e for e in events if e.kind == "cut_in"]
    # a spread of speeds, gaps and lateral speeds, cut-ins slower and faster, both sides
    v_ego = [e.v_ego for e in cuts]
    assert min(v_ego) < 60 and max(v_ego) > 110
    assert min(e.dx0 for e in cuts) < 12 and max(e.dx0 for e in cuts) > 50
    assert min(e.v_lat for e in cuts) < 0.6 and max(e.v_lat for e in cuts) > 2.0
    assert any(e.v_cut < e.v_ego for e in cuts) and any(e.v_cut > e.v_ego for e in cuts)
    # (d grows to the left: a cut-in from the right moves left)
    sides = {float(np.sign(np.diff(track(rec, e.vehicle_id)["d"][[0, -1]])[0])) for e in cuts}
    assert sides == {-1.0, 1.0}


def test_every_lane_change_is_planted(rec: Recording, events: list[gen.PlantedEvent]) -> None:
    lane, vid = rec.tracks["laneId"], rec.tracks["id"]
    changed = set(vid[1:][(lane[1:] != lane[:-1]) & (vid[1:] == vid[:-1])].tolist())
    assert changed == {e.vehicle_id for e in events}
    counted = rec.vehicles["numLaneChanges"]
    assert set(rec.vehicles["id"][counted > 0].tolist()) == changed


def _lane_runs(rec: Recording, vid: int) -> list[tuple[int, int, int]]:
    t = track(rec, vid)
    return [(lane, int(t["frame"][0]) + at, n) for lane, at, n in gen.segments(t["laneId"])]


def test_cut_in_labels_agree_with_the_tracks(rec: Recording,
                                             events: list[gen.PlantedEvent]) -> None:
    stable = 2 * rule.MIN_STABLE * FPS
    for e in (e for e in events if e.kind == "cut_in"):
        runs = _lane_runs(rec, e.vehicle_id)
        assert len(runs) == 2 and runs[0][2] >= stable and runs[1][2] >= stable
        new_lane, change = runs[1][0], runs[1][1]
        f = track(rec, e.follower_id)
        assert np.all(f["laneId"] == new_lane)  # the follower never changes lanes
        assert f["frame"][0] <= change - stable and f["frame"][-1] >= change + stable
        # the mutual preceding/following rule, with the gap inside (0, MAX_GAP)
        rf, rc = row_at(rec, e.follower_id, change), row_at(rec, e.vehicle_id, change)
        assert rec.tracks["precedingId"][rf] == e.vehicle_id
        assert rec.tracks["followingId"][rc] == e.follower_id
        assert 0 < rec.tracks["dhw"][rf] < 0.8 * rule.MAX_GAP
        # the labels' frame lies in the manoeuvre, before the change
        assert runs[0][1] < e.frame < change
        # the written values at the label's frame are the labels up to noise
        rf, rc = row_at(rec, e.follower_id, e.frame), row_at(rec, e.vehicle_id, e.frame)
        t = rec.tracks
        assert abs(t["vs"][rf] * 3.6 - e.v_ego) < 1.0
        assert abs(t["vs"][rc] * 3.6 - e.v_cut) < 1.0
        gap = (t["s"][rc] - t["width"][rc] / 2) - (t["s"][rf] + t["width"][rf] / 2)
        assert abs(gap - e.dx0) < 0.5


def test_negatives_are_no_cut_ins(rec: Recording, events: list[gen.PlantedEvent]) -> None:
    short = rule.MIN_STABLE * FPS
    for e in events:
        runs = _lane_runs(rec, e.vehicle_id)
        if e.kind == "flicker":
            own = runs[0][0]
            assert len(runs) >= 3 and runs[-1][0] == own
            assert all(n < short for lane, _, n in runs if lane != own)
        elif e.kind == "enter_mid":
            assert len(runs) == 2 and runs[0][2] <= 0.8 * short
            assert track(rec, e.vehicle_id)["frame"][0] > e.frame  # it started off the stretch
        elif e.kind == "leave_mid":
            assert len(runs) == 2 and runs[1][2] <= 0.8 * short
        elif e.kind in ("lane_change_empty", "cut_out"):
            assert len(runs) == 2
            new_lane, change = runs[1][0], runs[1][1]
            rc = row_at(rec, e.vehicle_id, change)
            assert rec.tracks["followingId"][rc] == 0
            t = rec.tracks
            same = (t["frame"] == change) & (t["laneId"] == new_lane) & (t["s"] < t["s"][rc])
            gaps = (t["s"][rc] - t["width"][rc] / 2) - (t["s"][same] + t["width"][same] / 2)
            assert np.all(gaps > 2 * rule.MAX_GAP)
            if e.kind == "cut_out":
                before = row_at(rec, e.follower_id, change - 1)
                assert t["precedingId"][before] == e.vehicle_id
                assert t["precedingId"][row_at(rec, e.follower_id, change)] != e.vehicle_id


# --- physics and the derived columns -------------------------------------------------------


def test_no_overlap_and_physical_motion(clean: gen.Generated, rec: Recording) -> None:
    assert gen.overlaps(clean.truth) == []
    # an overlap would be found: shift one vehicle onto another
    t = clean.truth
    first = np.flatnonzero(t.id == 2)[0]
    other = np.flatnonzero((t.frame == t.frame[first]) & (t.direction == t.direction[first])
                           & (t.id != 2))[0]
    s, d = t.s.copy(), t.d.copy()
    s[first], d[first] = s[other], d[other]
    from dataclasses import replace
    assert gen.overlaps(replace(t, s=s, d=d))
    assert np.all(t.vs >= 0) and np.all(rec.tracks["vs"] >= 0)
    assert np.all((t.a_s >= -traffic.MAX_DECEL) & (t.a_s <= traffic.IDM_ACCEL))
    assert np.all(np.abs(t.vd) <= 2.5 + 1e-9)
    # speeds and positions agree with the accelerations (one Euler step a frame)
    same = (t.id[1:] == t.id[:-1])
    dv = (t.vs[1:] - t.vs[:-1])[same]
    assert np.allclose(dv, (t.a_s[:-1] * traffic.DT)[same], atol=1e-9)
    # a box's size is a car's or a truck's
    trucks = rec.vehicles["class"] == "Truck"
    assert np.all((rec.vehicles["width"][trucks] >= 10) & (rec.vehicles["width"][trucks] <= 18))
    assert np.all((rec.vehicles["width"][~trucks] >= 4) & (rec.vehicles["width"][~trucks] <= 5))


def test_lateral_speed_peak_is_the_label(clean: gen.Generated) -> None:
    t = clean.truth
    for e in (e for e in clean.events if e.kind == "cut_in"):
        first, last = clean.manoeuvres[e.vehicle_id]
        rows = np.flatnonzero((t.id == e.vehicle_id) & (t.frame >= first) & (t.frame <= last))
        toward = np.sign(t.d[rows[-1]] - t.d[rows[0]]) * t.vd[rows]
        k, v_lat = instant.reference_index(toward, FPS)
        assert abs(v_lat - e.v_lat) < 1e-9 and first + k == e.frame
        # the bell's smoothed peak is a little under the scripted one, 2 W / T
        scripted = 2 * traffic.LANE_WIDTH / ((last - first) / FPS)
        assert 0.97 * scripted < e.v_lat <= scripted * 1.01
        # the noise-free file gives it to its rounding
        # (vd = yVelocity toward -x, -yVelocity toward +x)
        vd = clean.columns["yVelocity"][rows] * (1.0 if t.direction[rows[0]] == 1 else -1.0)
        _, v_file = instant.reference_index(np.sign(t.d[rows[-1]] - t.d[rows[0]]) * vd, FPS)
        assert abs(v_file - e.v_lat) < 0.006


def test_noise_is_modest_and_traffic_the_same(clean: gen.Generated, rec: Recording) -> None:
    noisy = rec.tracks
    assert np.array_equal(noisy["id"], clean.columns["id"])
    dx = noisy["x"] - clean.columns["x"]
    dv = noisy["xVelocity"] - clean.columns["xVelocity"]
    noise = gen.Noise()
    assert abs(np.std(dx) / noise.position - 1) < 0.2
    assert abs(np.std(dv) / noise.velocity - 1) < 0.3  # (rounded to 0.01 m/s)
    assert not np.array_equal(noisy["x"], clean.columns["x"])


def test_derived_columns_agree_with_the_positions(rec: Recording) -> None:
    t = rec.tracks
    row = {(int(i), int(f)): k for k, (i, f) in enumerate(zip(t["id"], t["frame"],
                                                               strict=True))}
    has = np.flatnonzero(t["precedingId"] > 0)
    p = np.array([row[(int(t["precedingId"][k]), int(t["frame"][k]))] for k in has])
    gap = (t["s"][p] - t["width"][p] / 2) - (t["s"][has] + t["width"][has] / 2)
    assert np.allclose(t["dhw"][has], gap, atol=0.011)
    speed, closing = t["vs"][has], t["vs"][has] - t["vs"][p]
    assert np.allclose(t["thw"][has], t["dhw"][has] / speed, atol=1e-3)
    assert np.all((t["ttc"][has] > 0) == (closing > 0))
    ok = closing > 0
    assert np.allclose(t["ttc"][has][ok], t["dhw"][has][ok] / closing[ok], rtol=1e-3,
                       atol=2e-3)
    assert np.array_equal(t["precedingXVelocity"][has], t["xVelocity"][p])
    none = t["precedingId"] == 0
    assert np.all(t["dhw"][none] == 0) and np.all(t["ttc"][none] == 0)
    # the preceding vehicle is the nearest ahead in the lane, the following the nearest behind
    frames = np.unique(t["frame"])[::97]
    for f in frames:
        here = np.flatnonzero(t["frame"] == f)
        for k in here:
            mine = here[(t["laneId"][here] == t["laneId"][k]) & (t["s"][here] > t["s"][k])]
            want = t["id"][mine[np.argmin(t["s"][mine])]] if mine.size else 0
            assert t["precedingId"][k] == want
    # sight distances: to the ends of the stretch
    v = rec.vehicles
    assert np.allclose(t["frontSightDistance"] + t["backSightDistance"] + t["width"],
                       traffic.STRETCH, atol=0.011)
    for i, vid in enumerate(v["id"]):
        mine = t["id"] == vid
        dhw = t["dhw"][mine]
        assert v["minDHW"][i] == (dhw[dhw > 0].min() if (dhw > 0).any() else -1)
        assert v["maxXVelocity"][i] == np.abs(t["xVelocity"][mine]).max()
    m = rec.meta
    assert m.num_vehicles == v["id"].size and m.duration == 180.0
    assert abs(m.total_driven_time - rec.rows / FPS) < 0.01


def test_seed_changes_the_traffic() -> None:
    a = gen.generate(gen.Settings(minutes=0.3, seed=5, flow=300))
    b = gen.generate(gen.Settings(minutes=0.3, seed=5, flow=300))
    c = gen.generate(gen.Settings(minutes=0.3, seed=6, flow=300))
    assert all(np.array_equal(a.columns[k], b.columns[k]) for k in a.columns)
    assert a.events == b.events
    assert a.rows != c.rows or not np.array_equal(a.columns["x"], c.columns["x"])


def test_too_many_cut_ins_for_the_minutes() -> None:
    with pytest.raises(ValueError, match="do not fit"):
        gen.generate(gen.Settings(minutes=0.5, cut_ins=20))


# --- the command ----------------------------------------------------------------------------


@pytest.mark.parametrize("args, culprit", [
    (["--minutes", "0"], "--minutes"),
    (["--minutes", "31"], "--minutes"),
    (["--recordings", "100"], "--recordings"),
    (["--noise", "1,2"], "--noise"),
    (["--noise", "0.1,0.1,11"], "--noise"),
    (["--flow", "-1"], "--flow"),
    (["--cut-ins", "501"], "--cut-ins"),
    (["--minutes", "0.5", "--cut-ins", "40"], "--minutes"),
    (["--minutes", "0.1", "--cut-ins", "0"], "do not fit"),
    (["--minutes", "0.1", "--flow", "0"], "no vehicles to simulate"),
    (["--minutes", "0.01", "--flow", "1"], "no vehicles to simulate"),
])
def test_cli_errors_exit_2(tmp_path: Path, args: list[str], culprit: str,
                           capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as info:
        raise SystemExit(main(["highd", "generate", "--out", str(tmp_path / "o" / "p"),
                               *args]))
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and culprit in err[0], err
    # no partial output: not even the (empty) folders the run created
    assert not (tmp_path / "o").exists()


def test_cli_failed_keeps_a_folder_it_did_not_create(tmp_path: Path) -> None:
    (tmp_path / "o").mkdir()
    assert main(["highd", "generate", "--out", str(tmp_path / "o"), "--minutes", "0.1",
                 "--flow", "0"]) == 2
    assert (tmp_path / "o").is_dir() and not any((tmp_path / "o").iterdir())


def test_cli_writes_reads_and_never_overwrites(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "rec"
    args = ["highd", "generate", "--out", str(out), "--minutes", "0.5", "--flow", "300",
            "--recordings", "2", "--noise", "0", "--json"]
    assert main(args) == 0
    captured = capsys.readouterr()
    payload = json.loads(captured.out)
    assert [r["recording"] for r in payload["recordings"]] == [1, 2]
    assert "generated recording 02 (2/2)" in captured.err
    for n in (1, 2):
        assert read_recording(out, n).rows == payload["recordings"][n - 1]["rows"]
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "01_recordingMeta.csv exists" in err[0]
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_cli_interrupted_leaves_no_partial_recording(tmp_path: Path,
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    out = tmp_path / "rec"
    calls = []
    real = gen.generate

    def second_fails(*a: object, **k: object) -> gen.Generated:
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(*a, **k)  # type: ignore[arg-type]

    import verify.cli.highd_generate as cli
    monkeypatch.setattr(cli, "generate", second_fails)
    code = main(["highd", "generate", "--out", str(out), "--minutes", "0.3", "--flow", "100",
                 "--recordings", "2"])
    assert code != 0 and len(calls) == 2
    # recording 01 was complete, but nothing is moved into place until all are
    assert not out.exists()


def test_an_empty_fleet_keeps_its_dtypes() -> None:
    """An empty fleet's flags stay bool (``~`` on them failed on empty float arrays)."""
    arrays = traffic.Fleet().arrays()
    assert arrays["background"].dtype == np.bool_ and (~arrays["background"]).size == 0
    assert arrays["kind"].dtype == np.int64 and arrays["spawn_time"].dtype == np.float64
