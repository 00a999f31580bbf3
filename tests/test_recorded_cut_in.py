"""The recorded_cut_in case and ``cutin highd replay`` (docs/replay.md)."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from cases import CASES, InputError
from cases.recorded import RecordedEvent, RecordedTrack
from cases.recorded_cut_in import (
    CASE,
    MASK_LATERAL,
    closed_form_event,
    event_table,
    sample,
)
from models.base import VehicleShape
from models.ops import CASADI, INTERVAL, NUMPY
from models.profile import DEFAULT
from models.rss import RSS
from verify.api.simulate import simulate
from verify.bench.hard.protocol import clopper_pearson
from verify.cli import main
from verify.highd.events import write_events

POINTS = [  # (v_ego km/h, v_cut km/h, dx0 m, v_lat m/s): crashes and near misses
    (100.0, 60.0, 10.0, 1.0), (120.0, 80.0, 30.0, 1.5), (80.0, 70.0, 5.0, 0.8),
    (130.0, 60.0, 40.0, 1.2), (60.0, 30.0, 3.0, 0.5), (110.0, 95.0, 12.0, 0.3),
]
HORIZON = 20.0
TRUCK = VehicleShape(length=12.0, width=2.5)


def _world(case: object, events: list[float], **perturb: float) -> object:
    c = CASES["recorded_cut_in"] if case is None else case
    display = c.space.validate({"event": events, **perturb})  # type: ignore[attr-defined]
    return c.build(NUMPY, DEFAULT, RSS(), c.space.to_si(display), display,  # type: ignore
                   10.0, 200)


@pytest.mark.parametrize("model", ["RSS", "IDM", "FSM", "CC_human_driver"])
def test_a_sampled_closed_form_replays_as_the_cut_in_case(model: str) -> None:
    """The truth: the cut_in case's own closed form sampled at 25 Hz and replayed as recorded
    gives the case's outcome: the same crashes, the minimum gap and TTC up to the linear
    interpolation of the lateral ramp (a·h²/8 = 0.3 mm at 25 Hz)."""
    case = CASE.with_events([closed_form_event(*p, after=HORIZON + 1) for p in POINTS])
    names = ("v_ego", "v_cut", "dx0", "v_lat")
    truth = simulate("cut_in", model, {k: [p[i] for p in POINTS] for i, k in enumerate(names)},
                     horizon=HORIZON).measures
    replay = simulate(case, model, {"event": np.arange(len(POINTS))}, horizon=HORIZON).measures
    np.testing.assert_array_equal(replay["contact"], truth["contact"])
    assert truth["contact"].any() and not truth["contact"].all()
    np.testing.assert_allclose(replay["robustness"], truth["robustness"], atol=0.02)
    finite = np.isfinite(truth["min_ttc"])
    np.testing.assert_array_equal(np.isfinite(replay["min_ttc"]), finite)
    np.testing.assert_allclose(replay["min_ttc"][finite], truth["min_ttc"][finite], atol=0.02)


def test_vehicles_keep_their_recorded_shapes_and_a_batch_masks_missing_ones() -> None:
    car = closed_form_event(100.0, 70.0, 15.0, 1.0)
    truck = closed_form_event(100.0, 70.0, 15.0, 1.0, cut_in_shape=TRUCK,
                              others=(dataclasses.replace(car.cut_in, vehicle_id=7, d=car.cut_in.d
                                                          * 0 - 3.5, vd=car.cut_in.vd * 0),))
    case = CASE.with_events([car, truck])
    world = _world(case, [0.0, 1.0])
    cut, _extra = world.others  # type: ignore[attr-defined]
    np.testing.assert_array_equal(cut.shape.length, [4.3, 12.0])
    np.testing.assert_array_equal(cut.shape.width, [1.9, 2.5])
    _, targets = world.observe(NUMPY, world.initial(NUMPY), 0)  # type: ignore[attr-defined]
    t0 = targets[0]
    # The bumper gap is the recorded one whatever the length (the truck's rear where the
    # car's is), the centre distance and lateral gap follow the recorded shapes.
    np.testing.assert_allclose(t0.gap[0], t0.gap[1])
    np.testing.assert_allclose(t0.centre_distance - t0.gap, [4.3, (4.3 + 12.0) / 2])
    np.testing.assert_allclose(t0.lat_gap, np.abs(t0.lateral) - [1.9, (1.9 + 2.5) / 2])
    # The car event has no second vehicle: its slot is invisible and far to the side.
    t1 = targets[1]
    assert list(np.asarray(t1.visible)) == [False, True]
    assert t1.lateral[0] == MASK_LATERAL and t1.lateral[1] == pytest.approx(-3.5)
    # Alone, the car event has its one vehicle only.
    assert len(_world(case, [0.0]).others) == 1  # type: ignore[attr-defined]
    # One batch gives every event what it gives alone (numeric models are row-wise).
    both = simulate(case, "IDM", {"event": [0, 1]}).measures
    for i in (0, 1):
        alone = simulate(case, "IDM", {"event": [i]}).measures
        for key in ("contact", "robustness", "min_ttc", "min_ttc_2d"):
            np.testing.assert_array_equal(both[key][i], alone[key][0], err_msg=key)


def test_a_track_that_ends_continues_at_its_last_speed_in_its_last_lane() -> None:
    full = closed_form_event(100.0, 80.0, 20.0, 1.0)
    keep = full.cut_in.t <= 1.0  # the recording ends 1 s after the reference instant
    short = RecordedTrack(2, 4.3, 1.9, *(np.asarray(getattr(full.cut_in, c))[keep]
                                         for c in ("t", "s", "d", "vs", "vd")))
    event = dataclasses.replace(full, cut_in=short)
    table = event_table([event])
    later = np.array([1.0, 3.0, 6.0])
    got = sample(table.tracks, np.array([1, 1, 1]), later)
    s_end, d_end, v_end = short.s[-1], short.d[-1], short.vs[-1]
    np.testing.assert_allclose(got.s, s_end + v_end * (later - short.t[-1]))
    np.testing.assert_allclose(got.d, d_end)
    np.testing.assert_array_equal(got.vd[1:], 0.0)
    assert list(got.ended) == [False, True, True]
    # Still moving sideways when the track ends: the replay holds it where it was.
    assert short.vd[-1] < -0.5 and d_end > 0.5
    world = _world(CASE.with_events([event]), [0.0])
    other = world.others[0]  # type: ignore[attr-defined]
    start = -1.0 / 1.5
    assert other.lateral(NUMPY, 6.0 - start)[0] == pytest.approx(d_end)
    assert other.lateral_settled(NUMPY, 6.0 - start)[0]
    assert not other.lateral_settled(NUMPY, 0.5 - start)[0]


def test_the_perturbations_do_what_they_say() -> None:
    case = CASE.with_events([closed_form_event(100.0, 80.0, 20.0, 1.0, after=10.0)])
    base = _world(case, [0.0, 0.0, 0.0], lat_scale=[1.0, 2.0, 1.0], dx_shift=[0.0, 0.0, 7.5],
                  dv_ego=[0.0, 0.0, -18.0])
    cut = base.others[0]  # type: ignore[attr-defined]
    t = np.arange(0, 80) * 0.1
    front = np.array([cut.front(NUMPY, k) for k in t])
    vy = np.array([cut.lateral_speed(NUMPY, k) for k in t])
    # dx_shift moves the gap (to the plan-following ego) by itself at every instant.
    np.testing.assert_allclose(front[:, 2] - front[:, 0],
                               7.5 + 18.0 / 3.6 * t, atol=1e-9)  # (and the slower ego)
    # lat_scale multiplies the peak lateral speed.
    assert np.abs(vy[:, 1]).max() == pytest.approx(2 * np.abs(vy[:, 0]).max(), rel=1e-3)
    assert np.abs(vy[:, 0]).max() == pytest.approx(1.0, abs=1e-3)
    # dv_ego changes the ego's initial and planned speed.
    np.testing.assert_allclose(base.ego_speed0, [100 / 3.6, 100 / 3.6, 82 / 3.6])  # type: ignore
    # The flags claim nothing recorded motion does not guarantee.
    assert not (cut.never_accelerates or cut.constant_speed or cut.lateral_monotone
                or cut.approach_monotone)


def test_other_backends_and_bad_events_are_refused_in_one_line() -> None:
    theta = CASE.space.to_si(CASE.space.validate({"event": [0.0]}))
    for ops in (INTERVAL, CASADI):
        with pytest.raises(InputError, match="numpy backend only"):
            CASE.build(ops, DEFAULT, RSS(), theta, None, 10.0, 10)
    event = closed_form_event(100.0, 80.0, 20.0, 1.0)
    t = event.cut_in.t.copy()
    t[5] += 0.01
    bad = dataclasses.replace(event, cut_in=dataclasses.replace(event.cut_in, t=t))
    with pytest.raises(InputError, match=r"event 1, vehicle 2: samples must be one frame"):
        CASE.with_events([event, bad])
    with pytest.raises(InputError, match="outside the case's bounds"):
        CASE.with_events([event]).space.validate({"event": [1.0]})


def _events_file(tmp_path: Path, events: list[RecordedEvent]) -> str:
    path = tmp_path / "events.parquet"
    write_events(path, events)
    return str(path)


def test_highd_replay_counts_crashes_per_model_with_intervals(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    events = [closed_form_event(*p) for p in POINTS[:4]]
    path = _events_file(tmp_path, events)
    code = main(["highd", "replay", path, "--model", "RSS,IDM,MPC", "--horizon", "6",
                 "--out", str(tmp_path / "out"), "--format", "csv", "--json"])
    out, err = capsys.readouterr()
    assert code == 0 and "MPC: 4/4 events" in err
    doc = json.loads(out)
    assert doc["events"] == 4 and set(doc["models"]) == {"RSS", "IDM", "MPC"}
    truth = simulate(CASE.with_events(events), "RSS", {"event": np.arange(4)},
                     horizon=6).measures["contact"]
    rss = doc["models"]["RSS"]
    assert rss["crashes"] == int(truth.sum()) and rss["rate"] == truth.mean()
    assert rss["ci95"] == pytest.approx(list(clopper_pearson(rss["crashes"], 4)))
    assert [e["contact"]["RSS"] for e in doc["per_event"]] == list(truth)
    rows = (tmp_path / "out" / "replay.csv").read_text().splitlines()
    assert len(rows) == 1 + 4 * 3 and rows[0].startswith("event,model,recording")


def test_highd_replay_refuses_a_model_named_twice(tmp_path: Path,
                                                  capsys: pytest.CaptureFixture[str]) -> None:
    path = _events_file(tmp_path, [closed_form_event(*POINTS[0])])
    assert main(["highd", "replay", path, "--model", "IDM,RSS,IDM"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "IDM is in the list twice" in err[0], err


def test_sweep_and_simulate_take_an_events_file(tmp_path: Path,
                                                capsys: pytest.CaptureFixture[str]) -> None:
    events = [closed_form_event(*p) for p in POINTS]
    path = _events_file(tmp_path, events)
    out_dir = tmp_path / "sweep"
    code = main(["sweep", "recorded_cut_in", "--events", path, "--model", "FSM",
                 "--out", str(out_dir), "--no-plots", "--json"])
    capsys.readouterr()
    assert code == 0
    table = pq.read_table(next(out_dir.glob("*.parquet"))).to_pydict()
    assert sorted(table["event"]) == list(range(len(POINTS)))  # every event, as recorded
    code = main(["simulate", "recorded_cut_in", "--events", path, "--event", "5",
                 "--model", "RSS", "--json"])
    assert code == 0 and json.loads(capsys.readouterr().out)["contact"] is False
    assert main(["simulate", "cut_in", "--events", path, "--model", "RSS", "--v-ego", "90",
                 "--v-cut", "40", "--dx0", "21", "--v-lat", "1"]) == 2
    assert "replays no events" in capsys.readouterr().err


def _in_lane(event: RecordedEvent, gap: float, speed_kmh: float) -> RecordedTrack:
    """A car in the follower's lane, ``gap`` m from the follower's front to its rear at the
    event's first sample (negative: behind, its front −gap m behind the follower's rear)."""
    f = event.follower
    length = VehicleShape().length
    offset = gap + length if gap >= 0 else gap - length
    t = f.t
    s = f.s[0] + offset + speed_kmh / 3.6 * (t - t[0])
    return RecordedTrack(9, length, 1.9, t, s, np.zeros_like(t), np.full_like(t, speed_kmh / 3.6),
                         np.zeros_like(t))


def test_a_recorded_vehicle_from_behind_is_no_crash_of_the_model_one_ahead_is() -> None:
    """A recorded vehicle cannot react: one that starts behind and drives through the ego is
    not the model's crash; one that starts ahead and that the ego runs into is."""
    base = closed_form_event(100.0, 110.0, 30.0, 1.0, after=10.0)  # the cut-in pulls away
    behind = dataclasses.replace(base, others=(_in_lane(base, -30.0, 140.0),))
    ahead = dataclasses.replace(base, others=(_in_lane(base, 25.0, 40.0),))
    case = CASE.with_events([behind, ahead])
    res = simulate(case, "RSS", {"event": [0, 1]}, horizon=6.0).measures
    world = _world(case, [0.0, 1.0])
    rear = world.others[1]  # type: ignore[attr-defined]
    front = np.array([rear.front(NUMPY, k * 0.1)[0] for k in range(60)])
    assert front[0] < -2 * 4.3 and front[-1] > 0  # it drives through the ego's place
    assert list(res["contact"]) == [False, True] and res["contact_vehicle"][1] == 1
    # The avoidability oracle leaves it out too: with it the margin is the cut-in's alone
    # (the scenario without it); the car ahead is too close to avoid at all.
    from mpc.oracle import oracle

    margin = oracle(world).margin  # type: ignore[arg-type]
    alone = oracle(_world(CASE.with_events([base]), [0.0])).margin  # type: ignore[arg-type]
    assert margin[0] == alone[0] > 0 and margin[1] < 0
