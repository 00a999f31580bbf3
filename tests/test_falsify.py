"""Falsification (docs/falsification.md): a narrow failure region is found, seeds reproduce,
stop thresholds of 0 work, counterexamples replay bit for bit, the OpenSCENARIO export
validates, and the objectives mean what they say."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from cases import InputError
from verify.cli import main
from verify.falsify import counterexample as cx
from verify.falsify import falsify
from verify.falsify.objectives import objective_values
from verify.falsify.xosc import validate_xosc

# A synthetic logical scenario with a known narrow failure region: a ball of radius 0.02 (in
# box units) around a point in 5-D, 2.6e-8 of the volume — uniform sampling essentially never
# hits it; the value is the distance to the ball, informative everywhere.
CENTRE = np.array([0.71, 0.23, 0.52, 0.88, 0.37])
RADIUS = 0.02
BOX = {f"p{i}": (-1.0, 3.0) for i in range(5)}  # the ball lives in [−1, 3]^5


def _ball(x: np.ndarray) -> np.ndarray:
    u = (np.atleast_2d(x) + 1.0) / 4.0
    return np.linalg.norm(u - CENTRE, axis=1) - RADIUS


def test_a_narrow_failure_region_is_found_and_random_misses_it() -> None:
    calls: list[int] = []

    def counted(x: np.ndarray) -> np.ndarray:
        calls.append(len(x))
        return _ball(x)

    res = falsify("synthetic", "ball", BOX, budget=400, seed=3, method="auto",
                  simulator=counted)
    assert res.falsified and res.best_value < 0
    assert res.first_falsification is not None and res.first_falsification <= 400
    # The best point is inside the ball, by an independent computation.
    x = np.array([res.best_params[k] for k in BOX])
    assert np.linalg.norm((x + 1) / 4 - CENTRE) < RADIUS
    base = falsify("synthetic", "ball", BOX, budget=400, seed=3, method="random",
                   simulator=_ball)
    assert not base.falsified and base.best_value > 5 * RADIUS
    # Every point the simulator saw is one counted simulation, and nothing more.
    assert sum(calls) == res.simulations == len(res.history) <= 400


def test_seeds_reproduce_and_differ() -> None:
    a = falsify("cut_in", "RSS", None, budget=60, seed=5, method="auto", replay=False)
    b = falsify("cut_in", "RSS", None, budget=60, seed=5, method="auto", replay=False)
    c = falsify("cut_in", "RSS", None, budget=60, seed=6, method="auto", replay=False)
    assert a.history.values == b.history.values
    assert all(np.array_equal(p, q) for p, q in zip(a.history.params, b.history.params))
    assert a.history.values != c.history.values


@pytest.mark.parametrize("method", ["random", "sobol", "cmaes", "gradient", "auto"])
def test_a_smaller_budget_is_a_prefix_of_a_larger_one(method: str) -> None:
    """What bench falsify relies on to read budget 300 off the runs at 1,500 (auto: past its
    gradient stage into CMA-ES)."""
    small = falsify("cut_in", "FSM", None, budget=100, seed=2, method=method, replay=False)
    large = falsify("cut_in", "FSM", None, budget=160, seed=2, method=method, replay=False)
    assert small.history.values == large.history.values[:100]
    if method == "auto":
        assert small.history.stages[-1] == "cmaes"


def test_gradient_evaluations_are_counted_and_timed_as_simulations(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Every CasADi evaluation (value and gradient) is one counted simulation, and its time
    is simulation time."""
    import verify.falsify.gradient as fz

    real = fz.symbolic_robustness
    calls = [0]

    def counting(*args: object, **kwargs: object) -> object:
        sym = real(*args, **kwargs)  # type: ignore[arg-type]

        def value_and_grad(u: np.ndarray) -> object:
            calls[0] += 1
            return sym.value_and_grad(u)

        return fz._Symbolic(value_and_grad=value_and_grad)

    monkeypatch.setattr(fz, "symbolic_robustness", counting)
    res = falsify("cut_in", "RSS", None, budget=90, seed=4, method="gradient", replay=False)
    stages = res.history.stages
    assert calls[0] == stages.count("gradient") > 0
    assert res.simulations == len(stages) == 90
    assert set(stages) <= {"gradient", "replay"}
    assert res.sim_seconds > 0 and res.optimiser_seconds > 0


def test_stop_threshold_zero_stops_and_none_spends_the_budget() -> None:
    stopped = falsify("synthetic", "ball", BOX, budget=400, seed=3, method="auto",
                      simulator=_ball, stop_at=0.0)
    full = falsify("synthetic", "ball", BOX, budget=400, seed=3, method="auto",
                   simulator=_ball, stop_at=None)
    assert stopped.falsified
    assert stopped.simulations < full.simulations == 400
    # It stopped right after the first falsifying batch, and found the same first point.
    assert stopped.first_falsification == full.first_falsification
    assert stopped.simulations - stopped.first_falsification < 16


def test_threshold_zero_is_not_the_default() -> None:
    """``if threshold:`` would take 0.0 for "not given" (the ttc default is 1 s)."""
    default = falsify("cut_in", "IDM", None, "ttc", budget=20, seed=1, method="sobol",
                      replay=False)
    zero = falsify("cut_in", "IDM", None, "ttc", budget=20, seed=1, method="sobol",
                   threshold=0.0, replay=False)
    assert default.threshold == 1.0 and zero.threshold == 0.0
    assert default.history.values == zero.history.values


def test_objectives_against_the_measures() -> None:
    measures = {"robustness": np.array([2.0, -0.3, -0.5]),
                "contact": np.array([False, True, True]),
                "impact_speed": np.array([np.nan, 4.0, 9.0]),
                "min_ttc": np.array([np.inf, 0.0, 0.0])}
    margin = np.array([1.0, 3.0, 0.2])
    assert list(objective_values("robustness", measures)) == [2.0, -0.3, -0.5]
    # avoidable: negative only for the contact in a scenario avoidable by more than 0.5 m.
    assert list(objective_values("avoidable", measures, margin, 0.5)) == [2.0, -0.3, 0.3]
    assert list(objective_values("impact", measures)) == [2.0, -4.0, -9.0]
    assert list(objective_values("ttc", measures)) == [10.0, 0.0, 0.0]


def test_gradient_values_are_the_numeric_simulator_s() -> None:
    """The gradient method's recorded values come from the CasADi closed loop; the numeric
    simulator gives the same at the same points."""
    res = falsify("cut_in", "RSS", None, budget=40, seed=1, method="gradient", replay=True)
    assert "gradient" in res.history.stages
    from verify.api import simulate

    idx = [i for i, s in enumerate(res.history.stages) if s == "gradient"][:15]
    pts = np.array([res.history.params[i] for i in idx])
    num = simulate("cut_in", "RSS", {k: pts[:, j] for j, k in enumerate(res.box.names)})
    np.testing.assert_allclose(num.measures["robustness"],
                               [res.history.values[i] for i in idx], rtol=0, atol=1e-9)
    assert res.replayed_value == pytest.approx(res.best_value, abs=1e-9)


def test_gradient_is_refused_where_it_cannot_apply() -> None:
    with pytest.raises(InputError, match="numpy backend only"):
        falsify("cut_in", "MPC", None, budget=10, method="gradient")
    with pytest.raises(InputError, match="avoidable objective"):
        falsify("cut_in", "RSS", None, "avoidable", budget=10, method="gradient")
    with pytest.raises(InputError, match="black-box"):
        falsify("x", "y", BOX, budget=10, method="gradient", simulator=_ball)


def test_smoothing_changes_the_gradient_not_the_recorded_values() -> None:
    res = falsify("cut_in", "TTC_rule", None, budget=12, seed=1, method="gradient",
                  smooth=0.2, replay=False)
    from verify.api import simulate

    pts = np.array(res.history.params)
    num = simulate("cut_in", "TTC_rule", {k: pts[:, j] for j, k in enumerate(res.box.names)})
    np.testing.assert_allclose(num.measures["robustness"], res.history.values, atol=1e-9)


def test_avoidable_counterexample_is_a_preventable_collision() -> None:
    res = falsify("cut_in", "RSS", None, "avoidable", budget=40, seed=1)
    assert res.falsified
    from verify.api import oracle_columns
    from verify.registry import get_case, get_profile

    pts = {k: np.array([v]) for k, v in res.best_params.items()}
    margin = oracle_columns(get_case("cut_in"), "RSS", pts, get_profile("default"), 10.0,
                            None)["oracle_margin"][0]
    assert res.replay.measures["contact"][0] and margin > 0.5


def test_counterexample_replays_bit_identically_and_detects_tampering(tmp_path: Path
                                                                      ) -> None:
    res = falsify("cut_in_brake", "FSM", None, budget=30, seed=2)
    assert res.falsified
    path = tmp_path / "ce.json"
    cx.write(path, cx.document(res))
    doc = cx.load(path)
    _, check = cx.replay(doc)
    assert check["identical"] and check["contact"]
    # Exact floats: the file's parameters are the run's, bit for bit.
    assert cx.params_of(doc) == res.best_params
    # One ulp on one parameter changes the outcome somewhere in its recorded numbers.
    tampered = json.loads(path.read_text())
    v = float.fromhex(tampered["params"]["dx0"]["hex"])
    tampered["params"]["dx0"] = {"value": v, "hex": math.nextafter(v, 0).hex()}
    bad = tmp_path / "tampered.json"
    bad.write_text(json.dumps(tampered))
    assert main(["replay", str(bad)]) == 1
    assert main(["replay", str(path)]) == 0


@pytest.mark.parametrize("change, culprit", [
    ({"objective": 3}, "objective"),
    ({"objective": {"value": 1.0}}, "objective"),
    ({"dt": "abc"}, "dt"),
    ({"dt": 0}, "dt"),
    ({"steps": "x"}, "steps"),
    ({"model_params": [1]}, "model_params"),
    ({"measures": {}}, "measures"),
    ({"params": {"v_ego": "fast"}}, "params.v_ego"),
    ({}, "objective.margin"),
])
def test_malformed_counterexample_files_get_one_line_errors(
        change: dict[str, object], culprit: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    res = falsify("cut_in", "RSS", None, budget=5, seed=1)
    doc = {**cx.document(res), **change}
    if "margin" in culprit:
        doc["objective"]["margin"] = "x"  # type: ignore[index]
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    for argv in (["replay", str(path)], ["export-xosc", str(path)]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip()
        assert culprit in err and len(err.splitlines()) == 1
    assert not (tmp_path / "bad.xosc").exists()


def test_replay_refuses_changed_model_parameters(tmp_path: Path) -> None:
    res = falsify("cut_in", "RSS", None, budget=10, seed=1)
    doc = cx.document(res)
    doc["model_params"]["reaction_time"] = 0.1  # (RSS has a response_time)
    doc["model_params"]["max_accel"] = 2.5
    check = cx.replay(doc)[1]
    assert not check["identical"] and check["problems"] == [
        "model_params: 'reaction_time' is no parameter of model RSS",
        "model_params.max_accel: file 2.5, model 3.0"]
    del doc["model_params"]["response_time"]
    with pytest.raises(InputError, match="model_params: missing response_time"):
        cx.replay(doc)


def test_xosc_export_validates_against_the_shipped_schema(tmp_path: Path) -> None:
    res = falsify("cut_in_traffic", "RBA", None, budget=20, seed=1)
    path = tmp_path / "ce.json"
    cx.write(path, cx.document(res))
    target = tmp_path / "ce.xosc"
    assert main(["export-xosc", str(path), "--out", str(target)]) == 0
    valid, _ = validate_xosc(target)
    assert valid
    text = target.read_text()
    assert text.count("<ScenarioObject ") == 3
    # The validation is not vacuous: a file without its storyboard fails.
    broken = tmp_path / "broken.xosc"
    start, end = text.index("<Storyboard>"), text.index("</Storyboard>") + len("</Storyboard>")
    broken.write_text(text[:start] + text[end:])
    assert not validate_xosc(broken)[0]


def test_cli_falsify_writes_replayable_files(tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main(["falsify", "cut_in", "--model", "Reg157", "--budget", "40", "--seed", "3",
                 "--box", "v_ego=60:130,v_lat=0.5:1.7", "--out", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["falsified"] and data["box"]["v_ego"] == [60.0, 130.0]
    assert data["box"]["dx0"] == [1.0, 119.0]  # the rest: the case's named box
    for name in ("counterexample.json", "history.csv", "summary.json", "progress.png",
                 "best.png"):
        assert (out / name).exists()
    assert len((out / "history.csv").read_text().splitlines()) == 41
    assert main(["replay", str(out / "counterexample.json"), "--plot",
                 str(tmp_path / "r.png"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["identical"]


@pytest.mark.parametrize("argv, culprit", [
    (["falsify", "cut_in", "--model", "RSS", "--method", "newton"], "method"),
    (["falsify", "cut_in", "--model", "RSS", "--budget", "0"], "budget"),
    (["falsify", "cut_in", "--model", "RSS", "--objective", "fun"], "objective"),
    (["falsify", "cut_in", "--model", "RSS", "--box", "v_ego=10:300"], "v_ego"),
    (["falsify", "cut_in", "--model", "NOPE"], "NOPE"),
    (["replay", "missing.json"], "missing.json"),
])
def test_cli_bad_input(argv: list[str], culprit: str, tmp_path: Path,
                       capsys: pytest.CaptureFixture[str],
                       monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    try:  # argparse's own refusals (an option's type or bound) exit from inside main
        code = main([*argv, "--out", "x"] if argv[0] == "falsify" else argv)
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert culprit in err and len(err.splitlines()) == 1
    assert not (tmp_path / "x").exists() or not any((tmp_path / "x").iterdir())


def test_bench_falsify_rows(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["bench", "falsify", "--models", "TTC_rule", "--cases", "cut_in",
                 "--seeds", "2", "--budgets", "20,40", "--dense", "4096", "--processes", "1",
                 "--out", str(tmp_path), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)["rows"]
    # The best run's counterexample file replays.
    written = cx.load(tmp_path / "counterexamples" / "cut_in_TTC_rule_robustness.json")
    assert cx.replay(written)[1]["identical"]
    keys = {"model", "case", "objective", "method", "budget", "runs", "falsified",
            "median_sims", "mean_sims", "best", "dense_min"}
    assert len(rows) == 4 and all(keys <= set(r) for r in rows)
    by = {(r["method"], r["budget"]): r for r in rows}
    # The rows are the runs' figures, recomputed here from the runs themselves.
    for method in ("auto", "random"):
        runs = [falsify("cut_in", "TTC_rule", None, budget=40, seed=s, method=method,
                        replay=False) for s in (0, 1)]
        for budget in (20, 40):
            firsts = [r.first_falsification for r in runs
                      if r.first_falsification is not None and r.first_falsification <= budget]
            row = by[(method, budget)]
            assert row["falsified"] == len(firsts)
            assert row["median_sims"] == (float(np.median(firsts)) if firsts else None)
            assert row["best"] == min(min(r.history.values[:budget]) for r in runs)
    # The dense minimum is that of the 4,096 Sobol points, simulated independently.
    from verify.api import simulate
    from verify.box import case_box, sample_box
    from verify.registry import get_case

    box = case_box(get_case("cut_in"), None)
    pts = sample_box(dict(zip(box.names, zip(box.lo, box.hi))), 4096, seed=12345)
    dense = simulate("cut_in", "TTC_rule", pts).measures["robustness"]
    assert by[("auto", 40)]["dense_min"] == float(dense.min()) < 0


def test_bench_falsify_resumes_from_the_runs_it_saved(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    argv = ["bench", "falsify", "--models", "TTC_rule", "--cases", "cut_in", "--seeds", "2",
            "--budgets", "20,40", "--dense", "1024", "--processes", "1", "--json",
            "--out", str(tmp_path)]
    assert main(argv) == 0
    first = json.loads(capsys.readouterr().out)["rows"]
    runs = tmp_path / "runs"
    saved = sorted(runs.glob("run_*.json"))
    assert len(saved) == 4 and len(list(runs.glob("dense_*.json"))) == 1
    # One run is lost, one was made by other code, one is altered: a resumed bench computes
    # all three again (the altered one is noticed: tests/test_hostile_counterexamples.py has
    # every kind of alteration), each with a note naming its file.
    saved[0].unlink()
    stale = json.loads(saved[1].read_text())
    saved[1].write_text(json.dumps({**stale, "source_digest": "other code"}))
    altered = json.loads(saved[2].read_text())
    altered["values_hex"][5] = (-7.25).hex()
    saved[2].write_text(json.dumps(altered))
    assert main([*argv, "--resume"]) == 0
    out, err = capsys.readouterr()
    assert "1 of 4 reused" in err and "1 of 1 reused" in err
    assert f"{saved[1]}: not reused (made by other code" in err
    assert f"{saved[2]}: not reused (its content does not match its digest" in err
    resumed = {(r["method"], r["budget"]): r for r in json.loads(out)["rows"]}
    assert list(resumed.values()) == first
    # Once more without alteration: every figure is read back exactly.
    assert main([*argv, "--resume"]) == 0
    out, err = capsys.readouterr()
    assert "4 of 4 reused" in err
    assert json.loads(out)["rows"] == list(resumed.values())
    assert main(["bench", "falsify", "--models", "TTC_rule", "--resume"]) == 2
    assert "--resume: needs --out" in capsys.readouterr().err


def test_avoidable_objective_uses_the_sweeps_oracle_margin() -> None:
    from verify.api import oracle_columns
    from verify.box import case_box, sample_box
    from verify.falsify.simulator import CaseSimulator
    from verify.registry import get_case, get_profile

    case = get_case("cut_in_brake")
    box = case_box(case, None)
    pts = sample_box(dict(zip(box.names, zip(box.lo, box.hi))), 128, seed=5)
    x = np.stack([pts[k] for k in box.names], axis=1)
    mine = CaseSimulator(case, "IDM", "avoidable", box).oracle_margin(x)
    sweep = oracle_columns(case, "IDM", pts, get_profile("default"), 10.0, None)
    assert np.array_equal(mine, sweep["oracle_margin"])
    assert np.isfinite(mine).any() and (mine < 0.5).any() and (mine > 0.5).any()


def test_the_oracle_stops_where_the_avoidable_value_is_decided(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """The objective asks the oracle only whether its margin reaches m − robustness: the
    oracle skips LPs there, and the objective's values stay those of the exact margin."""
    from mpc import oracle as om
    from verify.box import case_box, sample_box
    from verify.falsify.simulator import CaseSimulator
    from verify.registry import get_case

    case = get_case("cut_in_traffic")
    box = case_box(case, None)
    pts = sample_box(dict(zip(box.names, zip(box.lo, box.hi))), 64, seed=2)
    x = np.stack([pts[k] for k in box.names], axis=1)
    sim = CaseSimulator(case, "RBA", "avoidable", box)
    world = sim.world(x)
    res = sim.measures(x)
    lp_calls: list[int] = []
    real_lp = om.mixed_lp

    def counted(*args: object) -> float:
        lp_calls.append(1)
        return real_lp(*args)  # type: ignore[arg-type]

    monkeypatch.setattr(om, "mixed_lp", counted)
    exact = om.oracle(world).margin
    n_exact = len(lp_calls)
    enough = sim.margin - res.measures["robustness"]
    lp_calls.clear()
    assert np.array_equal(sim.values_of(res, x),
                          objective_values("avoidable", res.measures, exact, sim.margin))
    assert n_exact > 0 and len(lp_calls) < n_exact
    # Exact below the value asked for, a plan's margin that reaches it elsewhere.
    for level in (enough, np.full(64, np.median(exact))):
        capped = om.oracle(world, enough=level).margin
        below = exact < level
        assert below.any() or level is enough
        assert np.array_equal(capped[below], exact[below])
        assert np.all((capped[~below] >= level[~below]) & (capped[~below] <= exact[~below]))


def test_mpc_runs_do_not_depend_on_earlier_runs_and_its_counterexample_replays(
        tmp_path: Path) -> None:
    """OSQP keeps its adaptive rho and last iterate between solves: the planner starts every
    run with fresh solvers, so a scenario replays the same whatever ran before it."""
    from verify.api import simulate
    from verify.registry import get_model

    mpc = get_model("MPC")
    point = {"v_ego": [118.9], "v_cut": [64.7], "dx0": [59.0], "v_lat": [1.29],
             "dx_adj": [23.0], "v_adj": [83.7], "a_brake": [7.25], "t_brake": [2.31]}
    first = simulate("cut_in_traffic", mpc, point).measures["robustness"][0]
    others = {k: np.linspace(0.9, 1.0, 4) * v[0] for k, v in point.items()}
    simulate("cut_in_traffic", mpc, others)
    assert simulate("cut_in_traffic", mpc, point).measures["robustness"][0] == first
    res = falsify("cut_in", "MPC", None, budget=12, seed=1)
    path = tmp_path / "mpc.json"
    cx.write(path, cx.document(res))
    assert cx.replay(cx.load(path))[1]["identical"]


def test_the_prior_of_a_lane_changing_model_ranks_by_its_immediate_escape() -> None:
    """A lane-changing model is ranked by the margin of keeping the lane or changing it at
    once.  The prior's third point on cut_in_traffic with seed 2 is a collision of the MPC: a
    cut-in at 16 km/h, 37 m ahead of the ego at 128 km/h, braking, and a slower car (48 km/h)
    32 m ahead in the escape lane.  Keeping the lane or changing it at once keeps 2.4 m; the
    oracle passes both and changes lane 0.9 s later, in front of that car, with 18.3 m, which
    the MPC does not plan (its lane changes go in behind the vehicles ahead in the target
    lane).  The first two points are of the same kind; the MPC avoids them since it also
    plans lane changes started later."""
    from mpc.oracle import OracleParams, oracle
    from verify.box import case_box
    from verify.falsify.simulator import CaseSimulator
    from verify.registry import get_case

    res = falsify("cut_in_traffic", "MPC", None, budget=4, seed=2)
    assert res.falsified and res.first_falsification == 3
    assert res.history.stages == ["prior"] * 4
    case = get_case("cut_in_traffic")
    sim = CaseSimulator(case, "MPC", "robustness", case_box(case, None))
    world = sim.world(res.history.params[2][None, :])
    later = oracle(world, use_lp=False).margin[0]
    now = oracle(world, OracleParams(lane_change_latest=0.0), use_lp=False).margin[0]
    assert later > now + 1.0
