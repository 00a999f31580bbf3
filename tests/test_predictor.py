"""The learned cut-in/TTC predictor (verify/highd/predictor, docs/predictor.md): metrics
against hand-worked cases, features that never look ahead, targets and baselines against a
synthetic recording whose every value is known, the model file against hostile edits, the
split by recording, and the CLI."""

from __future__ import annotations

import hashlib
import json
import math
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from scipy.special import ndtr

from cases import InputError
from tests.conftest import ROOT
from tests.predictor_scene import FRAME_RATE, LANE, write_scene
from verify.cli import main
from verify.highd.extract import extract
from verify.highd.predictor import baselines, data, features, labels, metrics, model
from verify.highd.predictor.evaluate import evaluate
from verify.highd.predictor.risk import predicted_ttc_risk
from verify.highd.reader import Recording, read_recording

SMALL = {"num_boost_round": 25, "min_data_in_leaf": 10}
"""Hyper-parameters small enough for the tests (the defaults are for full recordings)."""


@pytest.fixture(scope="module")
def scenes(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[int, Any]]:
    folder = tmp_path_factory.mktemp("scenes")
    return folder, {n: write_scene(folder, n, pairs=24, seed=n) for n in (1, 2, 3)}


@pytest.fixture(scope="module")
def rec1(scenes: tuple[Path, dict[int, Any]]) -> Recording:
    return read_recording(scenes[0], 1)


@pytest.fixture(scope="module")
def trained(scenes: tuple[Path, dict[int, Any]]) -> model.Predictor:
    found = data.dataset(scenes[0], [1, 2])
    return model.train(found.samples, found.targets, 3, {"recordings": found.recordings},
                       parameters=SMALL)


# -- metrics, against cases worked by hand ---------------------------------------------------

def test_roc_auc_and_average_precision_match_hand_worked_cases() -> None:
    y = np.array([True, False, True, False])
    score = np.array([0.9, 0.8, 0.7, 0.1])
    # positive-negative pairs ordered right: (0.9, 0.8), (0.9, 0.1), (0.7, 0.1) of 4
    assert metrics.roc_auc(y, score) == pytest.approx(0.75)
    # thresholds 0.9: P 1, R 1/2; 0.8: R stays; 0.7: P 2/3, R 1 -> 1/2 * 1 + 1/2 * 2/3
    assert metrics.average_precision(y, score) == pytest.approx(0.5 + 1 / 3)
    tie = np.array([0.5, 0.5])
    assert metrics.roc_auc(np.array([True, False]), tie) == pytest.approx(0.5)
    assert metrics.average_precision(np.array([True, False]), tie) == pytest.approx(0.5)
    assert math.isnan(metrics.roc_auc(np.array([True, True]), tie))


def test_brier_and_rmse_match_hand_worked_cases() -> None:
    assert metrics.brier(np.array([True, False]), np.array([0.9, 0.2])) == pytest.approx(0.025)
    assert metrics.rmse(np.array([1.0, 2.0]), np.array([2.0, 0.0])) == pytest.approx(
        math.sqrt(2.5))


def test_false_alarms_count_alarms_not_samples_and_lead_time_runs_to_the_crossing() -> None:
    # one vehicle and side, 8 samples 0.2 s apart (5 frames at 25 Hz); crossing 0.1 s after
    # sample 7; samples 5-7 positive
    n = 8
    rec, veh, side = np.ones(n, np.int64), np.ones(n, np.int64), np.ones(n, np.int64)
    frame = np.arange(n, dtype=np.int64) * 5
    seq = metrics.sample_order(rec, veh, side, frame, 5, 0.2)
    assert seq.hours == pytest.approx(8 * 0.2 / 3600)
    positive = np.array([0, 0, 0, 0, 0, 1, 1, 1], bool)
    alarm = np.array([1, 1, 0, 0, 1, 1, 1, 1], bool)  # a false alarm, then a true one
    assert metrics.false_alarm_rate(alarm, positive, seq) == pytest.approx(1 / seq.hours)
    ttx = (7 - np.arange(n)) * 0.2 + 0.1
    lead = metrics.lead_times(alarm, ttx, seq, frame, 25.0, 0.2)
    assert (lead.cut_ins, lead.detected) == (1, 1)
    assert lead.lead[0] == pytest.approx(3 * 0.2 + 0.1)  # from sample 4 to the crossing
    missed = metrics.lead_times(alarm & (np.arange(n) < 7), ttx, seq, frame, 25.0, 0.2)
    assert missed.detected == 0
    # with a second vehicle that never cuts in, scored 0.5 throughout: only a threshold
    # above 0.5 keeps the false alarms at 0, and 0.9 is the lowest such score
    two = metrics.sample_order(np.r_[rec, rec], np.r_[veh, veh + 1], np.r_[side, side],
                               np.r_[frame, frame], 5, 0.2)
    score = np.r_[0.5, 0.5, 0, 0, 0.9, 0.9, 0.9, 0.9, np.full(n, 0.5)]
    pos2 = np.r_[positive, np.zeros(n, bool)]
    assert metrics.threshold_at_rate(score, pos2, two, 0.0) == pytest.approx(0.9)
    # one false alarm allowed: at 0.5 there are two (the first vehicle's early one and the
    # second's), at 0 one (the first vehicle's alarms merge into one true alarm)
    assert metrics.false_alarm_rate(score >= 0.5, pos2, two) == pytest.approx(2 / two.hours)
    assert metrics.threshold_at_rate(score, pos2, two, 1.0 / two.hours) == 0.0


# -- features and targets on the synthetic recording -----------------------------------------

def test_features_use_only_the_past(rec1: Recording) -> None:
    s = features.samples(rec1)
    cut = 1_000  # every row after this frame is overwritten with nonsense
    t = dict(rec1.tracks)
    later = t["frame"] > cut
    for name in ("d", "vd", "ad", "vs", "as", "s"):
        t[name] = np.where(later, 1e3, t[name])
    changed = features.samples(replace(rec1, tracks=t))
    past = s.frame <= cut
    assert past.any() and (~past).any()
    keep = changed.frame <= cut
    np.testing.assert_array_equal(s.X[past], changed.X[keep])
    assert not np.allclose(s.X[~past], changed.X[~keep], equal_nan=True)


def test_features_are_the_scene_geometry(rec1: Recording) -> None:
    s = features.samples(rec1)
    # pair 0: C (id 1) toward +x in the right lane, F (id 2) on its left; C's first sample is
    # one second into its track, before its manoeuvre starts (at least 2 s in)
    i = int(np.flatnonzero(s.vehicle == 1)[0])
    assert (s.follower[i], s.side[i], s.frame[i]) == (2, 1, 1 + FRAME_RATE)
    assert s.column("dist_marking")[i] == pytest.approx(LANE / 2, abs=1e-3)
    assert s.column("offset_centre")[i] == pytest.approx(0.0, abs=1e-3)
    assert s.column("lane_index")[i] == 0 and s.column("lanes")[i] == 3
    rows = rec1.tracks
    c = (rows["id"] == 1) & (rows["frame"] == s.frame[i])
    f = (rows["id"] == 2) & (rows["frame"] == s.frame[i])
    gap = rows["s"][c][0] - 4.5 / 2 - (rows["s"][f][0] + rec1.vehicles["width"][1] / 2)
    assert s.column("gap_follower")[i] == pytest.approx(gap)
    assert s.column("rel_speed_follower")[i] == pytest.approx(rows["vs"][c][0] - rows["vs"][f][0])
    assert math.isnan(s.column("gap_ahead")[i])  # nobody ahead of C


def test_targets_come_from_the_events_and_their_lane_crossings(
        scenes: tuple[Path, dict[int, Any]], rec1: Recording) -> None:
    scene = scenes[1][1]
    found = labels.crossings(rec1, scene.events)
    assert {c.vehicle: c.frame for c in found} == scene.crossing_frames
    s = features.samples(rec1)
    y = labels.targets(rec1, s, scene.events)
    for i, h in enumerate(y.horizons):
        want = np.zeros(s.size, dtype=bool)
        for c in found:
            want |= ((s.vehicle == c.vehicle) & (s.side == c.side) & (s.frame < c.frame)
                     & (c.frame - s.frame <= round(h * FRAME_RATE)))
        np.testing.assert_array_equal(y.cut[:, i], want)
    # constant speeds in the scene: the TTC at h is the gap then over the closing speed
    gap, closing = s.column("gap_follower"), -s.column("rel_speed_follower")
    h = y.horizons[0]
    expected = labels.ttc_of(gap - closing * h, closing)
    known = ~np.isnan(y.ttc[:, 0])
    np.testing.assert_allclose(y.ttc[known, 0], expected[known], rtol=1e-3)
    # no event, no positive: the labels are the events'
    none = labels.targets(rec1, s, [])
    assert not none.cut.any()


def test_on_the_generated_recording_the_positives_are_the_planted_cut_ins() -> None:
    """The labels are the extractor's events: on the committed generated recording the
    vehicles with a positive sample are exactly the planted cut-ins, and no planted negative
    (a lane change into an empty lane, a cut-out, a flicker, a vehicle entering or leaving
    mid-manoeuvre) is one."""
    import csv

    folder = ROOT / "tests" / "data" / "highd-generated"
    rec = read_recording(folder, 1)
    s = features.samples(rec)
    y = labels.targets(rec, s, extract(rec).events)
    with (folder / "01_plantedEvents.csv").open() as fh:
        planted = list(csv.DictReader(fh))
    cut_ins = {int(p["vehicle_id"]) for p in planted if p["kind"] == "cut_in"}
    others = {int(p["vehicle_id"]) for p in planted if p["kind"] != "cut_in"}
    positive = set(s.vehicle[y.cut[:, -1]].tolist())
    assert positive == cut_ins and others and not positive & others


def test_baselines_on_hand_values() -> None:
    s = _samples_of({"dist_marking": [1.0, 1.0, -0.1, 1.0], "v_toward": [0.5, -0.2, 0.1, 0.0],
                     "gap_follower": [20.0, 20.0, 5.0, -1.0],
                     "rel_speed_follower": [-5.0, 1.0, -10.0, -5.0]})
    np.testing.assert_array_equal(baselines.ttlc(s), [2.0, np.inf, 0.0, np.inf])
    # TTC now 4 s, opening, 0.5 s, behind: at 1 s 3 s, inf, passed (inf), inf
    np.testing.assert_array_equal(baselines.constant_velocity_ttc(s, 1.0),
                                  [3.0, np.inf, np.inf, np.inf])


def _samples_of(columns: dict[str, list[float]]) -> features.Samples:
    n = len(next(iter(columns.values())))
    X = np.zeros((n, len(features.FEATURES)))
    for name, values in columns.items():
        X[:, features.COLUMN[name]] = values
    z = np.zeros(n, dtype=np.int64)
    return features.Samples(z, z, z, z + 1, z, X, FRAME_RATE)


# -- the Gaussian TTC risk of a prediction ---------------------------------------------------

def test_predicted_ttc_risk_is_the_exact_risk_of_the_closing_speed_normal() -> None:
    ttc, lo, hi = np.array([2.0, 4.0]), np.array([1.5, 3.0]), np.array([3.0, 6.0])
    got = predicted_ttc_risk(np.array([1.0, 0.5]), ttc, lo, hi, 3.0)
    # gap exact (1 m): P(V >= 1/t) with V ~ N(1/T, ((1/lo - 1/hi)/2)^2)
    mean, sd = 1 / ttc, (1 / lo - 1 / hi) / 2
    np.testing.assert_allclose(got, np.array([1.0, 0.5]) * ndtr((mean - 1 / 3.0) / sd))
    more = predicted_ttc_risk(np.array([1.0, 0.5]), ttc, lo, hi, 5.0)
    assert np.all(more > got)


# -- training, the file, the split -----------------------------------------------------------

def test_the_model_learns_the_scene_and_its_file_round_trips(
        trained: model.Predictor, scenes: tuple[Path, dict[int, Any]], tmp_path: Path) -> None:
    test = data.dataset(scenes[0], [3])
    pred = trained.predict(test.samples)
    assert np.all(pred.ttc_lo <= pred.ttc) and np.all(pred.ttc <= pred.ttc_hi)
    rows = {(r["method"], r["horizon"]): r for r in evaluate(test.samples, test.targets, pred)}
    assert rows[("learned", 1.0)]["roc_auc"] > 0.9
    assert rows[("constant velocity", 1.0)]["roc_auc"] is None
    assert rows[("ttlc", 1.0)]["ttc_rmse"] is None
    assert 0.3 < rows[("learned", 1.0)]["ttc_coverage"] <= 1.0
    assert rows[("constant velocity", 1.0)]["ttc_coverage"] is None
    path = tmp_path / "m.json"
    model.save(trained, path)
    again = model.load(path)
    np.testing.assert_array_equal(again.predict(test.samples).p_cut, pred.p_cut)
    assert again.training["recordings"] == trained.training["recordings"]
    assert len(again.training["data_sha256"]) == 64


def test_training_is_deterministic(scenes: tuple[Path, dict[int, Any]]) -> None:
    found = data.dataset(scenes[0], [1])
    texts = [model.to_json(model.train(found.samples, found.targets, 5,
                                       {"recordings": found.recordings},
                                       parameters={**SMALL, "num_boost_round": 5}))["models"]
             for _ in range(2)]
    assert texts[0] == texts[1]


def test_split_is_by_recording() -> None:
    numbers = list(range(1, 13))
    for seed in range(5):
        train, test = data.split(numbers, 4, seed)
        assert len(test) == 4 and not set(train) & set(test)
        assert sorted(train + test) == numbers
    with pytest.raises(InputError):
        data.split([1], 1, 0)


@pytest.fixture(scope="module")
def saved(trained: model.Predictor, tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("model") / "model.json"
    model.save(trained, path)
    return path


def _edit(saved: Path, tmp_path: Path, change: Any) -> Path:
    raw = json.loads(saved.read_text())
    change(raw)
    path = tmp_path / "edited.json"
    path.write_text(json.dumps(raw))
    return path


def _tamper_text(raw: dict[str, Any]) -> None:
    m = raw["models"]["cut_1"]
    m["text"] = m["text"].replace("leaf_value=", "leaf_value=9", 1)


def _replace_text(raw: dict[str, Any], text: str) -> None:
    """A new model text with its sha256 fixed to match (a deliberate, consistent edit)."""
    raw["models"]["cut_1"] = {"text": text, "sha256": hashlib.sha256(text.encode()).hexdigest()}


def _tamper_consistently(raw: dict[str, Any]) -> None:
    text = raw["models"]["cut_1"]["text"]
    _replace_text(raw, text.replace("feature_names=dist_marking", "feature_names=x", 1))


HOSTILE = {
    "an edited model text": (_tamper_text, "does not match its sha256"),
    "other features, digest fixed": (_tamper_consistently, "not a LightGBM text model"),
    "a missing model": (lambda r: r["models"].pop("ttc_hi_3"), "'models' must hold"),
    "an unknown key": (lambda r: r.update(extra=1), "unknown keys ['extra']"),
    "another feature list": (lambda r: r["features"].reverse(), "features are not"),
    "a bad digest": (lambda r: r["training"].update(data_sha256="xyz"), "64 hex digits"),
    "a bad recording": (lambda r: r["training"]["recordings"][0].update(recording=True),
                        "training.recordings"),
    "a text that is no model": (lambda r: _replace_text(r, "tree\nfeature_names=" + " ".join(
        features.FEATURES) + "\nnonsense"), "LightGBM refuses"),
}


@pytest.mark.parametrize("name", sorted(HOSTILE))
def test_a_hostile_model_file_is_one_line(name: str, saved: Path, tmp_path: Path) -> None:
    change, why = HOSTILE[name]
    with pytest.raises(InputError, match=re.escape(why)) as err:
        model.load(_edit(saved, tmp_path, change))
    assert "\n" not in str(err.value)


def test_a_truncated_or_oversized_model_file_exits_2(saved: Path, tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str],
                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    cut = tmp_path / "cut.json"
    cut.write_bytes(saved.read_bytes()[: saved.stat().st_size // 2])
    assert main(["predictor", "evaluate", str(cut), str(tmp_path)]) == 2
    line = capsys.readouterr().err
    assert line.count("\n") == 1 and "cut.json" in line
    monkeypatch.setattr(model, "MAX_PREDICTOR_BYTES", 1_000)
    with pytest.raises(InputError, match="larger than the limit"):
        model.load(saved)


# -- the command line ------------------------------------------------------------------------

def test_train_and_evaluate_from_the_command_line(scenes: tuple[Path, dict[int, Any]],
                                                  tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str],
                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    folder = scenes[0]
    monkeypatch.setattr(model, "PARAMETERS", {**model.PARAMETERS, **SMALL})
    out = tmp_path / "model.json"
    assert main(["predictor", "train", str(folder), "--recordings", "01,02", "--out", str(out),
                 "--json"]) == 0
    trained = json.loads(capsys.readouterr().out)
    events = sum(len(extract(read_recording(folder, n)).events) for n in (1, 2))
    assert trained["events"] == events and out.exists()
    assert main(["predictor", "evaluate", str(out), str(folder), "--recordings", "03",
                 "--json"]) == 0
    done = json.loads(capsys.readouterr().out)
    assert {r["method"] for r in done["rows"]} == {"learned", "ttlc", "constant velocity"}
    assert len(done["rows"]) == 9
    # a recording the model was trained on is refused, by its files' digest
    assert main(["predictor", "evaluate", str(out), str(folder), "--recordings", "03,02"]) == 2
    err = capsys.readouterr().err
    assert "recording 02" in err and "trained on" in err and err.count("\n") == 1
