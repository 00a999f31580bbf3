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

import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from cases import InputError
from models.profile import DEFAULT
from verify.api.oracle import oracle_columns
from verify.api.simulate import simulate
from verify.api.summary import add_cc_avoided, summarize
from verify.inputs import name_list
from verify.pools import process_pool
from verify.registry import MODELS, VARIANTS, get_case, get_model, model_names, with_plugins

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
    case = get_case(case_name)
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
        simulate(SETS[name][0], model, _take(pts, idx), chunk=1)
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
    m = get_model(model)
    res = simulate(case, m, pts)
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
        case = get_case(SETS[name][0])
        set_models[name] = [*(models or model_names("all", case)), "MPC"]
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
        with process_pool(processes) as pool:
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
        case = get_case(SETS[name][0])
        pts = _take(set_points(name), chosen[name])
        params[name] = pts
        oracle = oracle_columns(case, "MPC", pts, DEFAULT, 10.0, None)
        measures[name], summary[name] = {}, {}
        for model in set_models[name]:
            pieces = sorted(parts[(name, model)], key=lambda p: int(p[0][0]))
            m = {k: np.concatenate([p[1][k] for p in pieces]) for k in pieces[0][1]}
            m.update(oracle)
            measures[name][model] = m
            summary[name][model] = summarize(m, DEFAULT)
        if "CC_human_driver" in measures[name]:
            add_cc_avoided(summary[name], measures[name],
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


def check_options(timing_count: int, sample_size: int | None, processes: int) -> None:
    if timing_count < 1:
        raise InputError(f"--timing: {timing_count} must be at least 1 scenario")
    if sample_size is not None and sample_size < 1:
        raise InputError(f"--sample: {sample_size} must be at least 1 scenario per set")
    if processes < 1:
        raise InputError(f"--processes: {processes} must be at least 1")


def bench_mpc(timing_count: int, sample_size: int | None, full: bool, sets_spec: str | None,
              seed: int, processes: int, models_spec: str | None = None
              ) -> tuple[dict[str, Any], Comparison]:
    """Both measurements; the payload (a JSON contract) and the comparison's rows.
    ``models_spec``: the models beside the MPC (comma-separated, plug-ins too; None: all)."""
    check_options(timing_count, sample_size, processes)
    sets = None if sets_spec is None else name_list(sets_spec, SETS, "--sets", "set")
    models = None if models_spec is None else name_list(
        models_spec, with_plugins(models_spec, {**MODELS, **VARIANTS}), "--models", "model")
    timing = time_decisions(timing_count, sets)
    sample = None if full else (sample_size or DEFAULT_SAMPLE)
    comparison = compare(sample, seed, processes, models=models, sets=sets)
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
        "seed": seed,
        "sample_indices": None if sample is None else
        {name: idx.tolist() for name, idx in comparison.indices.items()},
        "comparison_seconds": comparison.seconds,
    }
    return payload, comparison
