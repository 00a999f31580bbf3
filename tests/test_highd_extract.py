"""Cut-in extraction and scoring, on the hand-written recordings of tests/data/highd (every
expected value is worked out in its README.md) and on edits of them that break one part of the
rule each."""

from __future__ import annotations

import csv
import io
import json
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from cases.errors import InputError
from verify.cli import main
from verify.highd import extract as ex
from verify.highd.events import read_events, write_events
from verify.highd.instant import smooth
from verify.highd.reader import read_recording
from verify.highd.score import read_labels, score

DATA = Path(__file__).parent / "data" / "highd"

Row = dict[str, str]


def rewrite(folder: Path, name: str, keep: Callable[[Row], bool] = lambda r: True,
            change: Callable[[Row], None] = lambda r: None) -> None:
    """Rewrites a CSV file of ``folder``: the rows ``keep`` keeps, each passed to ``change``."""
    path = folder / name
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    header = list(rows[0])
    out = io.StringIO()
    w = csv.DictWriter(out, header, lineterminator="\n")
    w.writeheader()
    for r in rows:
        if keep(r):
            change(r)
            w.writerow(r)
    path.write_text(out.getvalue())


def copy(tmp_path: Path) -> Path:
    folder = tmp_path / "rec"
    shutil.copytree(DATA, folder)
    return folder


def test_recording_02_cut_in_as_worked_out() -> None:
    x = ex.extract(read_recording(DATA, 2))
    assert x.lane_changes == 4 and len(x.events) == 1
    e = x.events[0]
    assert (e.recording, e.cut_in_id, e.follower_id, e.frame) == (2, 2, 1, 6)
    assert (e.direction, e.lane_from, e.lane_to, e.frame_rate) == (2, 5, 6, 2.0)
    assert e.v_ego == pytest.approx(72.0) and e.v_cut == pytest.approx(64.8)
    assert e.dx0 == pytest.approx(20.0) and e.v_lat == pytest.approx(1.5)
    assert e.side == 1  # from lane 5, the left lane toward +x
    np.testing.assert_allclose(e.follower.t, np.arange(-2.5, 4.01, 0.5))
    np.testing.assert_allclose(e.follower.s, np.arange(-50.0, 80.1, 10.0))
    np.testing.assert_allclose(e.follower.d, 0.0, atol=1e-12)
    np.testing.assert_allclose(e.cut_in.t, e.follower.t)
    np.testing.assert_allclose(e.cut_in.s, np.arange(-20.5, 96.6, 9.0))
    np.testing.assert_allclose(e.cut_in.d, [3.5, 3.5, 3.5, 3.375, 3.0, 2.375, 1.625, 0.875,
                                            0.25, 0, 0, 0, 0, 0], atol=1e-12)
    np.testing.assert_allclose(e.cut_in.vs, 18.0)
    assert (e.follower.length, e.follower.width, e.cut_in.length, e.cut_in.width) == (
        5.0, 2.0, 4.0, 1.8)
    assert e.others == ()


def test_recording_02_non_events_and_their_reasons() -> None:
    x = ex.extract(read_recording(DATA, 2))
    got = [(r.vehicle_id, r.follower_id, r.frame, r.reason) for r in x.rejected]
    assert got == [(4, 3, 3, "lane not stable before or after"),
                   (4, 0, 4, "lane not stable before or after"),
                   (3, 0, 7, "no follower")]


def test_recording_01_lane_change_is_too_short_to_be_stable() -> None:
    # 25 Hz: MIN_STABLE is 25 frames; vehicle 3 is in lane 5 for 2 frames, in 6 for 1
    assert ex.stable_frames(25.0) == 25 and ex.stable_frames(2.0) == 2
    x = ex.extract(read_recording(DATA, 1))
    assert x.events == [] and [(r.vehicle_id, r.frame) for r in x.rejected] == [(3, 4)]


def _only_02(folder: Path) -> None:
    for p in folder.glob("01_*"):
        p.unlink()


def _one_reason(folder: Path) -> str:
    x = ex.extract(read_recording(folder, 2))
    reasons = {(r.vehicle_id, r.frame): r.reason for r in x.rejected}
    assert x.events == []
    return reasons[(2, 7)]


def test_not_mutual(tmp_path: Path) -> None:
    folder = copy(tmp_path)

    def no_preceding(r: Row) -> None:
        if r["id"] == "1" and r["frame"] == "7":
            r["precedingId"] = "0"

    rewrite(folder, "02_tracks.csv", change=no_preceding)
    assert _one_reason(folder) == "not mutual"


def test_gap_over_max_gap(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # the gap at the crossing frame 7 is 19 m (README)
    monkeypatch.setattr(ex, "MAX_GAP", 18.9)
    assert _one_reason(DATA) == "gap over MAX_GAP"
    monkeypatch.setattr(ex, "MAX_GAP", 19.1)
    assert len(ex.extract(read_recording(DATA, 2)).events) == 1


def test_follower_unstable_and_not_at_the_instant(tmp_path: Path) -> None:
    # F recorded from frame 6 only: 1 frame in its lane before the crossing frame 7
    folder = copy(tmp_path)
    _drop_follower_before(folder, 6)
    assert _one_reason(folder) == "follower's lane not stable"
    # F from frame 5 (2 frames before the crossing) and C's lateral speed at its plateau from
    # frame 4: the instant (frame 4) is before F's first frame
    folder = copy(tmp_path / "b")
    _drop_follower_before(folder, 5)

    def quick(r: Row) -> None:
        if r["id"] == "2" and r["frame"] in ("4", "5"):
            r["yVelocity"] = "1.5"

    rewrite(folder, "02_tracks.csv", change=quick)
    assert _one_reason(folder) == "follower not recorded at the instant"


def _drop_follower_before(folder: Path, first: int) -> None:
    def keep(r: Row) -> bool:
        return not (r["id"] == "1" and int(r["frame"]) < first)

    def unname(r: Row) -> None:
        if r["id"] == "2" and int(r["frame"]) < first:
            r["rightFollowingId"] = "0"

    rewrite(folder, "02_tracks.csv", keep, unname)

    def meta(r: Row) -> None:
        if r["id"] == "1":
            r["initialFrame"], r["numFrames"] = str(first), str(15 - first)

    rewrite(folder, "02_tracksMeta.csv", change=meta)


def test_manoeuvre_not_recorded_whole(tmp_path: Path) -> None:
    # C enters at frame 4, already moving sideways (0.5 m/s): its manoeuvre's start is not
    # recorded, though it is 3 frames in lane 5 before the crossing
    folder = copy(tmp_path)

    def keep(r: Row) -> bool:
        return not (r["id"] == "2" and int(r["frame"]) < 4)

    def unname(r: Row) -> None:
        if r["id"] == "1" and int(r["frame"]) < 4:
            r["leftPrecedingId"] = "0"

    rewrite(folder, "02_tracks.csv", keep, unname)

    def meta(r: Row) -> None:
        if r["id"] == "2":
            r["initialFrame"], r["numFrames"] = "4", "11"

    rewrite(folder, "02_tracksMeta.csv", change=meta)
    assert _one_reason(folder) == "manoeuvre not recorded whole"


def test_manoeuvre_window() -> None:
    v = np.array([0.0, 0.0, 0.5, 1.0, 1.5, 1.0, 0.5, 0.0, 0.0])
    assert ex.manoeuvre(v, 4, 2.0, False, False) == (1, 7)
    # running into the track's start: not recorded whole; into a lane change: cut there
    assert ex.manoeuvre(v[2:], 2, 2.0, False, False) is None
    assert ex.manoeuvre(v[2:], 2, 2.0, True, False) == (0, 5)
    assert ex.manoeuvre(v[:6], 4, 2.0, False, True) == (1, 5)
    assert ex.manoeuvre(v[:6], 4, 2.0, False, False) is None
    # at 25 Hz the window is found on the smoothed speed (11 frames): a single noisy frame
    # below the threshold inside the bell does not end it
    bell = np.concatenate([np.zeros(20), np.full(30, 1.0), np.zeros(20)])
    bell[30] = 0.0
    assert smooth(bell, 25.0)[30] > ex.MOVING
    assert ex.manoeuvre(bell, 35, 25.0, False, False)[0] < 20


def test_scoring_recording_02_and_its_labels() -> None:
    rec = read_recording(DATA, 2)
    labels = read_labels(DATA / "02_plantedEvents.csv")
    s = score(ex.extract(rec).events, labels, rec.meta.frame_rate)
    assert (s.planted, s.extracted, s.matched, s.precision, s.recall) == (1, 1, 1, 1.0, 1.0)
    assert s.errors["dx0"]["max_abs"] == pytest.approx(0.0, abs=1e-9)
    # a planted cut-in the extractor missed, and an event nobody planted
    wrong = [labels[0].__class__(**{**labels[0].__dict__, "follower_id": 3})]
    s = score(ex.extract(rec).events, wrong, rec.meta.frame_rate)
    assert (s.matched, s.precision, s.recall) == (0, 0.0, 0.0)
    assert s.missed == [{"vehicle_id": 2, "follower_id": 3, "frame": 6}]
    assert s.false_positives[0]["label"] == "cut_in"


@pytest.mark.parametrize(("line", "culprit"), [
    ("cut_in,2,1,6,72.0,64.8,20.0", "row 1: 7 fields"),
    ("cutin,2,1,6,72.0,64.8,20.0,1.5", "row 1, column 'kind'"),
    ("cut_in,2,1,6,72.0,64.8,nan,1.5", "row 1, column 'dx0': 'nan' is not finite"),
    ("cut_in,2,1,6,72.0,64.8,20.0,3.5", "row 1, column 'v_lat'"),
    ("cut_in,2,0,6,72.0,64.8,20.0,1.5", "row 1, column 'follower_id'"),
    ("cut_in,-2,1,6,72.0,64.8,20.0,1.5", "row 1, column 'vehicle_id'"),
    ("cut_in,2,1,6.5,72.0,64.8,20.0,1.5", "row 1, column 'frame'"),
])
def test_labels_reader_refuses_bad_rows(tmp_path: Path, line: str, culprit: str) -> None:
    path = tmp_path / "02_plantedEvents.csv"
    path.write_text("kind,vehicle_id,follower_id,frame,v_ego,v_cut,dx0,v_lat\n" + line + "\n")
    with pytest.raises(InputError) as err:
        read_labels(path)
    assert culprit in str(err.value) and "02_plantedEvents.csv" in str(err.value)


def test_labels_reader_needs_every_column(tmp_path: Path) -> None:
    path = tmp_path / "x.csv"
    path.write_text("kind,vehicle_id,follower_id,frame,v_ego,v_cut,dx0\n")
    with pytest.raises(InputError, match="column 'v_lat' missing"):
        read_labels(path)


def test_cli_extract_json_and_events_file(tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "events.parquet"
    assert main(["highd", "extract", str(DATA), "--recordings", "02", "--out", str(out),
                 "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [r["recording"] for r in payload["recordings"]] == [2]
    (e,) = payload["events"]
    assert {k: e[k] for k in ("recording", "cut_in_id", "follower_id", "frame")} == {
        "recording": 2, "cut_in_id": 2, "follower_id": 1, "frame": 6}
    assert e["dx0"] == pytest.approx(20.0) and e["vehicles"] == 2
    (back,) = read_events(out)
    assert (back.cut_in_id, back.frame, back.v_cut) == (2, 6, pytest.approx(64.8))


def test_cli_score_and_bad_labels(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["highd", "score", str(DATA), "--json"]) == 0
    payload = json.loads(capsys.readouterr().out)
    assert [r["recording"] for r in payload["recordings"]] == [1, 2]
    assert payload["total"]["precision"] == payload["total"]["recall"] == 1.0
    assert payload["total"]["matched"] == 1
    folder = copy(tmp_path)
    (folder / "02_plantedEvents.csv").write_text("kind\ncut_in\n")
    assert main(["highd", "score", str(folder)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "02_plantedEvents.csv" in err[0], err


HEADER = "kind,vehicle_id,follower_id,frame,v_ego,v_cut,dx0,v_lat\n"
CUT_IN = "cut_in,2,1,6,72.0,64.8,20.0,1.5\n"


@pytest.mark.parametrize(("text", "culprit"), [
    (HEADER + CUT_IN + CUT_IN, "row 2, column 'frame': the same label"),
    (HEADER.replace("\n", ",colour\n") + CUT_IN.replace("\n", ",red\n"),
     "column 'colour' unexpected"),
])
def test_labels_reader_refuses_duplicates_and_unknown_columns(tmp_path: Path, text: str,
                                                              culprit: str) -> None:
    path = tmp_path / "02_plantedEvents.csv"
    path.write_text(text)
    with pytest.raises(InputError) as err:
        read_labels(path)
    assert culprit in str(err.value) and "02_plantedEvents.csv" in str(err.value)


@pytest.mark.parametrize(("line", "culprit"), [
    ("cut_in,99,1,6,72.0,64.8,20.0,1.5", "row 2, column 'vehicle_id': vehicle 99 is not in"),
    ("cut_in,2,98,6,72.0,64.8,20.0,1.5", "row 2, column 'follower_id': vehicle 98 is not in"),
    ("cut_in,2,1,99999,72.0,64.8,20.0,1.5", "row 2, column 'frame': 99999 outside vehicle 2"),
])
def test_cli_score_refuses_labels_not_in_the_recording(
        tmp_path: Path, line: str, culprit: str, capsys: pytest.CaptureFixture[str]) -> None:
    folder = copy(tmp_path)
    (folder / "02_plantedEvents.csv").write_text(HEADER + CUT_IN + line + "\n")
    assert main(["highd", "score", str(folder), "--recordings", "02"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "02_plantedEvents.csv" in err[0] and culprit in err[0], err


DOCS = Path(__file__).parent.parent / "docs" / "highd.md"


@pytest.mark.parametrize(("command", "folder"), [("extract", "highd"), ("score", "highd"),
                                               ("score", "highd-generated")])
def test_docs_output_is_the_commands(command: str, folder: str,
                                     capsys: pytest.CaptureFixture[str]) -> None:
    """docs/highd.md shows what `cutin highd extract|score tests/data/...` print."""
    text = DOCS.read_text()
    head = f"$ cutin highd {command} tests/data/{folder}\n"
    shown = text[text.index(head) + len(head):]
    shown = shown[:shown.index("```")]
    assert main(["highd", command, str(DATA.parent / folder)]) == 0
    assert capsys.readouterr().out == shown


GENERATED = Path(__file__).parent / "data" / "highd-generated"


def test_generated_recording_every_planted_cut_in_found_within_bounds(tmp_path: Path) -> None:
    """The issue's bar on the committed generated recording (measurement noise included):
    precision = recall = 100%, every cut-in's parameters within 1 km/h, 1 m, 0.05 m/s."""
    rec = read_recording(GENERATED, 1)
    x = ex.extract(rec)
    labels = read_labels(GENERATED / "01_plantedEvents.csv")
    s = score(x.events, labels, rec.meta.frame_rate)
    assert s.planted == 10 and s.precision == s.recall == 1.0
    assert s.errors["v_ego"]["max_abs"] <= 1.0 and s.errors["v_cut"]["max_abs"] <= 1.0
    assert s.errors["dx0"]["max_abs"] <= 1.0 and s.errors["v_lat"]["max_abs"] <= 0.05
    # every planted negative's vehicle makes no event
    negatives = {p.vehicle_id for p in labels if p.kind != "cut_in"}
    assert negatives and not negatives & {e.cut_in_id for e in x.events}
    # the tracks: in the follower's frame, the follower's centre at s = 0 at t = 0; the cut-in
    # in the follower's lane (|d| < half a lane) by the end of the window
    for e in x.events:
        i = int(np.flatnonzero(e.follower.t == 0)[0])
        assert e.follower.s[i] == 0.0 and abs(e.follower.d[i]) < 0.5
        j = int(np.flatnonzero(e.cut_in.t == 0)[0])
        rear, front = e.cut_in.s[j] - e.cut_in.length / 2, e.follower.length / 2
        assert rear - front == pytest.approx(e.dx0)
        assert abs(e.cut_in.d[-1]) < 1.0 and e.follower.t[0] >= -ex.BEFORE
        assert e.follower.t[-1] <= ex.AFTER
    # the events file keeps them whole, others included
    path = tmp_path / "events.parquet"
    write_events(path, x.events)
    back = read_events(path)
    assert [(e.cut_in_id, e.frame, len(e.others)) for e in back] == [
        (e.cut_in_id, e.frame, len(e.others)) for e in x.events]


def test_neighbours_are_those_within_reach(tmp_path: Path) -> None:
    rec = read_recording(GENERATED, 1)
    t = rec.tracks
    seen = [0, 0]
    for e in ex.extract(rec).events:
        f0 = e.frame + round(e.follower.t[0] * e.frame_rate)
        f1 = e.frame + round(e.follower.t[-1] * e.frame_rate)
        inside = (t["frame"] >= f0) & (t["frame"] <= f1) & (t["direction"] == e.direction)
        ids = set(np.unique(t["id"][inside]).tolist()) - {e.follower_id, e.cut_in_id}
        kept = {o.vehicle_id for o in e.others}
        assert kept <= ids
        seen[0] += len(kept)
        seen[1] += len(ids - kept)
        for vid in ids - kept:  # never within 40 m behind .. 150 m ahead of the follower
            mine = inside & (t["id"] == vid)
            rows_f = [int(np.flatnonzero((t["id"] == e.follower_id) & (t["frame"] == f))[0])
                      for f in t["frame"][mine]]
            rel = t["s"][mine] - t["s"][rows_f]
            assert np.all((rel < -ex.BEHIND) | (rel > ex.AHEAD))
    assert seen[0] > 0 and seen[1] > 0, seen  # (both cases occur)


def test_bench_parts_on_the_generated_recording() -> None:
    from verify.highd.extract_bench import time_parts

    out = time_parts(GENERATED)
    planted = sum(p.kind == "cut_in" for p in read_labels(GENERATED / "01_plantedEvents.csv"))
    assert out["rows"] == read_recording(GENERATED, 1).rows
    assert out["events"] == planted and out["lane_changes"] > planted
    assert out["score"]["planted"] == out["score"]["matched"] == out["score"]["within"] == planted
    assert out["read_seconds"] > 0 and out["extract_seconds"] > 0
