"""``cutin bench mpc``: the MPC planner's decision time, and its results beside every model.

Two measurements in one run:

1. **Decision time.**  ``--timing`` scenarios (spread evenly over jrc-high, jrc-low and
   cut_in_traffic) are simulated one at a time (batch size 1, so a decision is the whole
   planner step: prediction, option bounds and every QP solve of every option).  Per control
   step: median, p95, p99 and max in ms; OSQP solves, iterations, failed solves, fallbacks.
2. **Comparison.**  Every model and the MPC on the same scenarios of each set – ``--sample``
   of them per set (seeded, without replacement) or the whole grids with ``--full`` – with the
   avoidability oracle's columns: crashes, crashes in avoidable scenarios (oracle margin >= 0
   and >= 0.5 m; and >= 0.5 m for a causal controller), harsh-braking share, maximum jerk,
   lane changes.  On cut_in_traffic also: scenarios where braking alone cannot avoid the
   collision but a lane change can, and what each model did there.

The simulations of the comparison are spread over ``--processes`` worker processes.
"""

from __future__ import annotations

import json
import multiprocessing
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cases import CASES, InputError
from models.profile import DEFAULT
from verify import run as api
from verify.inputs import name_list
from verify.io import check_writable, json_ready, staged, write_json

SETS: dict[str, tuple[str, tuple[str, ...]]] = {
    "jrc-high": ("cut_in", ("jrc-high",)),
    "jrc-low": ("cut_in", ("jrc-low",)),
    "cut_in_traffic": ("cut_in_traffic", ("free", "rear-approach")),
}
"""Scenario sets of the benchmark: (case, grids whose points are joined)."""

DEFAULT_TIMING = 240
DEFAULT_SAMPLE = 300
TASK_SIZE = 500
"""Scenarios per worker task (small enough to balance two cores, large enough to batch)."""


def set_points(name: str) -> dict[str, np.ndarray]:
    case_name, grids = SETS[name]
    case = CASES[case_name]
    parts = [case.grids[g].points() for g in grids]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _take(points: dict[str, np.ndarray], idx: np.ndarray) -> dict[str, np.ndarray]:
    return {k: v[idx] for k, v in points.items()}


@dataclass
class Timing:
    decision_ms: dict[str, float]
    decisions: int
    scenarios: int
    solves: int
    failed_solves: int
    fallbacks: int
    iterations: dict[str, float]


def time_decisions(count: int, sets: list[str] | None = None) -> Timing:
    """Closed-loop runs of ``count`` scenarios, one at a time, timing every decision (spread
    over ``sets``, default all)."""
    from mpc.planner import MPC

    names = sets or list(SETS)
    seconds: list[float] = []
    iterations: list[int] = []
    solves = failed = fallbacks = 0
    for j, name in enumerate(names):
        share = count // len(names) + (1 if j < count % len(names) else 0)
        if share == 0:
            continue
        pts = set_points(name)
        n = pts["v_ego"].shape[0]
        idx = np.unique(np.linspace(0, n - 1, share).round().astype(int))
        model = MPC()
        # chunk=1: every scenario its own world of batch size 1.
        api.simulate(SETS[name][0], model, _take(pts, idx), chunk=1)
        tel = model.telemetry
        seconds.extend(tel.decision_seconds)
        iterations.extend(tel.iterations)
        solves += tel.solves
        failed += tel.failed_solves
        fallbacks += tel.fallbacks
        print(f"  timing: {name}: {idx.size} scenarios, {len(tel.decision_seconds):,} decisions",
              file=sys.stderr, flush=True)
    ms = 1e3 * np.asarray(seconds)
    it = np.asarray(iterations) if iterations else np.zeros(1)
    return Timing(
        decision_ms={"median": float(np.median(ms)), "p95": float(np.percentile(ms, 95)),
                     "p99": float(np.percentile(ms, 99)), "max": float(ms.max())},
        decisions=int(ms.size), scenarios=count, solves=solves, failed_solves=failed,
        fallbacks=fallbacks,
        iterations={"median": float(np.median(it)), "p99": float(np.percentile(it, 99)),
                    "max": float(it.max()), "mean": float(it.mean())})


def _run_task(task: tuple[str, str, np.ndarray]) -> tuple[str, str, np.ndarray, dict[str, Any],
                                                             dict[str, int]]:
    set_name, model, idx = task
    pts = _take(set_points(set_name), idx)
    case = SETS[set_name][0]
    m = api.get_model(model)
    res = api.simulate(case, m, pts)
    tel = getattr(m, "telemetry", None)
    counts = ({"solves": tel.solves, "failed_solves": tel.failed_solves,
               "fallbacks": tel.fallbacks} if tel is not None else {})
    return set_name, model, idx, res.measures, counts


@dataclass
class Comparison:
    params: dict[str, dict[str, np.ndarray]]
    """Per set: the scenarios (display units)."""
    measures: dict[str, dict[str, dict[str, np.ndarray]]]
    """Per set and model: measure arrays with the oracle's columns."""
    summary: dict[str, dict[str, dict[str, Any]]]
    escape: dict[str, dict[str, dict[str, int]]]
    solver: dict[str, int]
    seconds: float
    indices: dict[str, np.ndarray]
    """Per set: the scenarios' indices into :func:`set_points` (to replay any row)."""


def compare(sample: int | None, seed: int, processes: int, models: list[str] | None = None,
            sets: list[str] | None = None) -> Comparison:
    """Every model (and the MPC) on the same scenarios of each set (``sets``, default all);
    ``sample`` None: all."""
    names = sets or list(SETS)
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    chosen: dict[str, np.ndarray] = {}
    tasks: list[tuple[str, str, np.ndarray]] = []
    set_models: dict[str, list[str]] = {}
    for name in names:
        n = set_points(name)["v_ego"].shape[0]
        idx = np.arange(n) if sample is None or sample >= n else np.sort(
            rng.choice(n, size=sample, replace=False))
        chosen[name] = idx
        case = CASES[SETS[name][0]]
        set_models[name] = [*(models or api.model_names("all", case)), "MPC"]
        for model in set_models[name]:
            size = TASK_SIZE if model == "MPC" else idx.size
            tasks.extend((name, model, idx[i:i + size]) for i in range(0, idx.size, size))
    # The MPC's tasks first: the long ones start early and the cores stay busy to the end.
    tasks.sort(key=lambda t: t[1] != "MPC")
    parts: dict[tuple[str, str], list[tuple[np.ndarray, dict[str, Any]]]] = {}
    solver = {"solves": 0, "failed_solves": 0, "fallbacks": 0}
    done = 0

    def collect(result: tuple[str, str, np.ndarray, dict[str, Any], dict[str, int]]) -> None:
        nonlocal done
        set_name, model, idx, measures, counts = result
        parts.setdefault((set_name, model), []).append((idx, measures))
        for k, v in counts.items():
            solver[k] += v
        done += 1
        print(f"  compare: {done}/{len(tasks)} tasks ({set_name}, {model}, {idx.size} "
              "scenarios)", file=sys.stderr, flush=True)

    if processes > 1:
        ctx = multiprocessing.get_context("fork")
        with ctx.Pool(processes) as pool:
            for result in pool.imap_unordered(_run_task, tasks, chunksize=1):
                collect(result)
    else:
        for t in tasks:
            collect(_run_task(t))

    params: dict[str, dict[str, np.ndarray]] = {}
    measures: dict[str, dict[str, dict[str, np.ndarray]]] = {}
    summary: dict[str, dict[str, dict[str, Any]]] = {}
    escape: dict[str, dict[str, dict[str, int]]] = {}
    for name in names:
        case = CASES[SETS[name][0]]
        pts = _take(set_points(name), chosen[name])
        params[name] = pts
        oracle = api.oracle_columns(case, "MPC", pts, DEFAULT, 10.0, None)
        measures[name], summary[name] = {}, {}
        for model in set_models[name]:
            pieces = sorted(parts[(name, model)], key=lambda p: int(p[0][0]))
            m = {k: np.concatenate([p[1][k] for p in pieces]) for k in pieces[0][1]}
            m.update(oracle)
            measures[name][model] = m
            summary[name][model] = api.summarize(m, DEFAULT)
        if "CC_human_driver" in measures[name]:
            api.add_cc_avoided(summary[name], measures[name],
                               measures[name]["CC_human_driver"]["contact"])
        if "MPC" in measures[name] and case.name == "cut_in":  # (its v_lat / dx0 family)
            mpc = summary[name]["MPC"]
            (mpc["causal_family_avoidable_crashes"],
             mpc["reactive_family_avoidable_crashes"]) = causal_family_crashes(
                case, pts, measures[name]["MPC"])
        if case.name == "cut_in_traffic":
            # Braking alone cannot avoid the collision, a lane change can (oracle).
            needs_change = (oracle["oracle_keep_margin"] < 0) & (oracle["oracle_margin"] >= 0)
            escape[name] = {
                model: {"braking_unavoidable": int(needs_change.sum()),
                        "changed_lane": int(np.sum(needs_change & m["lane_change"])),
                        "crashed": int(np.sum(needs_change & m["contact"])),
                        "lane_change_crashes": int(np.sum(m["lane_change_crash"]))}
                for model, m in measures[name].items()}
    return Comparison(params, measures, summary, escape, solver,
                      time.perf_counter() - started, chosen)


FAMILY_VALUES = np.round(np.arange(0.0, 1.7 + 1e-9, 0.1), 10)
"""m/s, the lateral speeds of a crash's same-start family (the jrc grids' v_lat values)."""


def causal_family_crashes(case: Any, pts: dict[str, np.ndarray], m: dict[str, np.ndarray]
                          ) -> tuple[int, int]:
    """Of the MPC's crashes in scenarios the oracle avoids with >= 0.5 m, how many one causal
    controller could avoid together with every other scenario of the same start (same initial
    gap and speeds, v_lat unknown in FAMILY_VALUES) that the oracle avoids with >= 0.5 m
    (:func:`mpc.causal_limit.family_limit`): crashes a better causal planner could remove
    without giving up another.  Second, the same for a *reactive* controller, one that does
    not act on the first control step, before the cut-in shows any lateral motion (the
    family: the scenarios both oracles avoid, with >= 0.5 m and with a one-step delay)."""
    from mpc.causal_limit import family_limit, same_start_family
    from mpc.oracle import OracleParams, oracle

    late = OracleParams(blind_time=0.1)
    causal = reactive = 0
    for i in np.flatnonzero(m["contact"] & (m["oracle_margin"] >= 0.5)):
        point = {k: float(v[i]) for k, v in pts.items()}
        world, values = same_start_family(case, point, "v_lat", FAMILY_VALUES, "dx0")
        avoidable = oracle(world).margin >= 0.5  # the crash's own scenario among them
        causal += family_limit(world.take(avoidable)).forced_collisions == 0
        members = avoidable & (oracle(world, late).margin >= 0)
        if members[values == point["v_lat"]][0]:
            reactive += family_limit(world.take(members), late).forced_collisions == 0
    return causal, reactive


CONTRACT_KEYS = ("n", "crashes", "avoidable_crashes", "avoidable_crashes_margin_0_5",
                 "harsh_braking_share", "max_jerk", "lane_changes")


def _case_rows(summary: dict[str, Any]) -> dict[str, Any]:
    extra = ("crash_pct", "causal_avoidable_crashes_margin_0_5",
             "causal_family_avoidable_crashes", "reactive_family_avoidable_crashes",
             "cc_avoided_crashes",
             "lane_change_crashes", "avoidable_scenarios")
    return {k: summary[k] for k in (*CONTRACT_KEYS, *extra) if k in summary}


def cmd_bench_mpc(args: Any) -> int:
    if args.timing < 1:
        raise InputError(f"--timing: {args.timing} must be at least 1 scenario")
    if args.sample is not None and args.sample < 1:
        raise InputError(f"--sample: {args.sample} must be at least 1 scenario per set")
    if args.processes < 1:
        raise InputError(f"--processes: {args.processes} must be at least 1")
    out_dir = None
    if args.out is not None:
        if not args.out.strip():
            raise InputError("--out: empty folder name")
        out_dir = Path(args.out)
        check_writable(out_dir, "--out")
    sets = None if args.sets is None else name_list(args.sets, SETS, "--sets", "set")
    timing = time_decisions(args.timing, sets)
    sample = None if args.full else (args.sample or DEFAULT_SAMPLE)
    comparison = compare(sample, args.seed, args.processes, sets=sets)
    payload: dict[str, Any] = {
        "decision_ms": timing.decision_ms,
        "decisions": timing.decisions,
        "timing_scenarios": timing.scenarios,
        "solves": timing.solves,
        "failed_solves": timing.failed_solves,
        "fallbacks": timing.fallbacks,
        "iterations": timing.iterations,
        "cases": {name: {model: _case_rows(s) for model, s in rows.items()}
                  for name, rows in comparison.summary.items()},
        "escape": comparison.escape,
        "comparison_solver": comparison.solver,
        "sample": sample,
        "sets": list(comparison.params),
        "seed": args.seed,
        "sample_indices": None if sample is None else
        {name: idx.tolist() for name, idx in comparison.indices.items()},
        "comparison_seconds": comparison.seconds,
    }
    if out_dir is not None:
        payload["files"] = write_bench(comparison, out_dir, payload)
    if args.json:
        print(json.dumps(json_ready(payload)))
        return 0
    print_bench(payload, comparison)
    return 0


def write_bench(comparison: Comparison, out_dir: Path, payload: dict[str, Any]
                ) -> dict[str, str]:
    """The rows of every set (one per model and scenario, with the oracle's columns, to replay
    any of them), the summary JSON, one closed-loop run of the MPC, and MPC-against-RBA crash
    maps."""
    from verify.cli import write_sweep
    from verify.plots import plot_avoidability_maps, plot_mpc_run

    files: dict[str, str] = {}
    with staged() as stage:
        for name in comparison.params:
            result = api.SweepResult(SETS[name][0], name, DEFAULT.name, comparison.params[name],
                                     comparison.measures[name], comparison.summary[name], {},
                                     {"bench": "mpc", "seed": payload["seed"]})
            rows = write_sweep(result, out_dir, "parquet", stage, plots=False,
                               tag=f"bench_mpc_{name}")
            files[f"rows_{name}"] = rows["rows"]
            files[f"summary_{name}"] = rows["summary"]
            png = out_dir / f"mpc_vs_rba_{name}.png"
            plot_avoidability_maps(CASES[SETS[name][0]], comparison.params[name],
                                   {m: comparison.measures[name][m] for m in ("MPC", "RBA")},
                                   f"{name}: crashes of MPC and RBA, oracle-unavoidable "
                                   "region shaded", stage.path(png))
            files[f"crash_maps_{name}"] = str(png)
        run_png = out_dir / "mpc_closed_loop.png"
        plot_mpc_run(stage.path(run_png))
        files["closed_loop"] = str(run_png)
        summary = out_dir / "bench_mpc.json"
        write_json(stage.path(summary), {**payload, "files": files})
        files["summary"] = str(summary)
    return files


def print_bench(payload: dict[str, Any], comparison: Comparison) -> None:
    d = payload["decision_ms"]
    print(f"MPC decision time per control step (all options), {payload['decisions']:,} decisions "
          f"in {payload['timing_scenarios']} scenarios, batch size 1:")
    print(f"  median {d['median']:.3f} ms, p95 {d['p95']:.3f} ms, p99 {d['p99']:.3f} ms, "
          f"max {d['max']:.3f} ms")
    it = payload["iterations"]
    print(f"  {payload['solves']:,} OSQP solves (median {it['median']:.0f} iterations, p99 "
          f"{it['p99']:.0f}, max {it['max']:.0f}), {payload['failed_solves']} not solved, "
          f"{payload['fallbacks']} fallbacks to maximum braking")
    what = "whole grids" if payload["sample"] is None else \
        f"{payload['sample']} scenarios per set (seed {payload['seed']})"
    print(f"Comparison on {what}, {comparison.seconds:.0f} s:")
    for name, rows in payload["cases"].items():
        print(f"  {name}")
        print(f"    {'model':<16} {'n':>6} {'crashes':>7} {'avoid.':>6} {'≥0.5 m':>6} "
              f"{'causal':>6} {'harsh %':>7} {'max jerk':>8} {'lane ch.':>8}")
        for model, s in rows.items():
            print(f"    {model:<16} {s['n']:>6,} {s['crashes']:>7,} {s['avoidable_crashes']:>6,} "
                  f"{s['avoidable_crashes_margin_0_5']:>6,} "
                  f"{s.get('causal_avoidable_crashes_margin_0_5', 0):>6,} "
                  f"{100 * s['harsh_braking_share']:>7.1f} {s['max_jerk']:>8.1f} "
                  f"{s['lane_changes']:>8,}")
    for name, rows in payload["escape"].items():
        mpc = rows["MPC"]
        print(f"  {name}: {mpc['braking_unavoidable']} scenarios where only a lane change "
              f"avoids the collision: MPC changed lane in {mpc['changed_lane']}, crashed in "
              f"{mpc['crashed']}; lane-change crashes {mpc['lane_change_crashes']} (RBA: "
              f"{rows['RBA']['changed_lane']} changes, {rows['RBA']['crashed']} crashes)")
    print("  avoid. = crashes in scenarios the oracle avoids (margin ≥ 0), ≥0.5 m = with margin "
          "≥ 0.5 m, causal = ≥ 0.5 m for a controller acting one step late")
    for name, rows in payload["cases"].items():
        if "causal_family_avoidable_crashes" in rows.get("MPC", {}):
            print(f"  {name}: of the MPC's {rows['MPC']['avoidable_crashes_margin_0_5']} crashes "
                  "in ≥0.5 m scenarios, one causal controller could avoid "
                  f"{rows['MPC']['causal_family_avoidable_crashes']} together with every "
                  "other ≥0.5 m scenario of the same start (v_lat unknown; "
                  "mpc.causal_limit), and one that does not act before the cut-in moves "
                  f"{rows['MPC']['reactive_family_avoidable_crashes']}")
    for f in payload.get("files", {}).values():
        print(f"  wrote {f}")
