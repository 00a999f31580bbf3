"""The benchmarks' tables and files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cases import Case
from models.profile import DEFAULT
from verify.api.sweep import SweepResult
from verify.bench.mpc import SETS, Comparison
from verify.certify.certificate import Certificate
from verify.falsify.counterexample import write as write_counterexample
from verify.registry import get_case
from verify.report.files import staged, write_json
from verify.report.sweep import write_sweep

# --- bench sweep ---------------------------------------------------------------------------------


def print_bench_sweep(out: dict[str, Any]) -> None:
    print(f"JRC cut-in comparison: {out['simulations']:,} simulations (4 models × 29,970 "
          "scenarios, jrc)")
    print(f"  one process:      {out['single_process_seconds']:.3f} s  "
          f"{out['single_process_simulations_per_second']:,.0f} simulations/s")
    if "parallel_seconds" in out:
        print(f"  {out['processes']} processes:      {out['parallel_seconds']:.3f} s  "
              f"{out['parallel_simulations_per_second']:,.0f} simulations/s")
    print(f"  peak RSS {out['peak_rss_mb']:.0f} MB")
    if "speedup" in out:
        print(f"  reference:        {out['reference_simulations_per_second']:,.0f} "
              f"simulations/s → speed-up {out['speedup']:.0f}× "
              f"({out['speedup_single_process']:.0f}× in one process)")


# --- bench mpc -----------------------------------------------------------------------------------


def write_bench_mpc(comparison: Comparison, out_dir: Path, payload: dict[str, Any]
                ) -> dict[str, str]:
    """The rows of every set (one per model and scenario, with the oracle's columns, to replay
    any of them), the summary JSON, one closed-loop run of the MPC, and MPC-against-RBA crash
    maps."""
    from verify.report.plots.maps import plot_avoidability_maps
    from verify.report.plots.mpc import plot_mpc_run

    files: dict[str, str] = {}
    with staged() as stage:
        for name in comparison.params:
            result = SweepResult(SETS[name][0], name, DEFAULT.name, comparison.params[name],
                                     comparison.measures[name], comparison.summary[name], {},
                                     {"bench": "mpc", "seed": payload["seed"]})
            rows = write_sweep(result, out_dir, "parquet", stage, plots=False,
                               tag=f"bench_mpc_{name}")
            files[f"rows_{name}"] = rows["rows"]
            files[f"summary_{name}"] = rows["summary"]
            png = out_dir / f"mpc_vs_rba_{name}.png"
            plot_avoidability_maps(get_case(SETS[name][0]), comparison.params[name],
                                   {m: comparison.measures[name][m] for m in ("MPC", "RBA")
                                    if m in comparison.measures[name]},  # (--models)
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


def print_bench_mpc(payload: dict[str, Any], comparison: Comparison) -> None:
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
        mpc, rba = rows["MPC"], rows.get("RBA")  # (--models may leave RBA out)
        print(f"  {name}: {mpc['braking_unavoidable']} scenarios where only a lane change "
              f"avoids the collision: MPC changed lane in {mpc['changed_lane']}, crashed in "
              f"{mpc['crashed']}; lane-change crashes {mpc['lane_change_crashes']}"
              + ("" if rba is None else
                 f" (RBA: {rba['changed_lane']} changes, {rba['crashed']} crashes)"))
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


# --- bench falsify -------------------------------------------------------------------------------


def write_bench_falsify(out: Path, result: dict[str, Any], budgets: list[int]) -> dict[str, str]:
    """Rows (JSON), and per (model, case, objective) the best point over all runs (as its run
    replayed it) as a counterexample file; a plot of the simulations to first falsification."""
    from verify.report.plots.falsify import plot_falsify_bench

    best: dict[tuple[str, str, str], dict[str, Any]] = {}
    for r in result["runs"]:
        key = tuple(r["task"][:3])  # (case, model, objective)
        if key not in best or r["values"].min() < best[key]["values"].min():
            best[key] = r
    files: dict[str, str] = {}
    with staged() as stage:
        write_json(stage.path(out / "bench_falsify.json"),
                   {"rows": result["rows"], "seconds": result["seconds"],
                    "dense": {"/".join(k): v for k, v in result["dense"].items()}})
        files["rows"] = str(out / "bench_falsify.json")
        for (case, model, objective), r in sorted(best.items()):
            target = out / "counterexamples" / f"{case}_{model}_{objective}.json"
            target.parent.mkdir(parents=True, exist_ok=True)
            write_counterexample(stage.path(target), r["counterexample"])
            files[f"{case}/{model}/{objective}"] = str(target)
        plot_falsify_bench(result["rows"], max(budgets), stage.path(out / "bench_falsify.png"))
        files["plot"] = str(out / "bench_falsify.png")
    return files


def print_bench_falsify(rows: list[dict[str, Any]]) -> None:
    def f(x: Any, fmt: str) -> str:
        return "-" if x is None else format(x, fmt)

    print(f"{'model':16} {'case':15} {'objective':10} {'method':7} {'budget':>6} "
          f"{'falsified':>9} {'median':>7} {'mean':>7} {'ratio':>6} {'best':>8} "
          f"{'dense min':>9} {'dense %':>7}")
    for r in rows:
        frac = r["dense_failure_fraction"]
        print(f"{r['model']:16} {r['case']:15} {r['objective']:10} {r['method']:7} "
              f"{r['budget']:>6} {r['falsified']:>4}/{r['runs']:<4} "
              f"{f(r['median_sims'], '7.1f')} {f(r['mean_sims'], '7.1f')} "
              f"{f(r.get('median_sims_ratio_vs_random'), '6.2f')} {f(r['best'], '8.3f')} "
              f"{f(r['dense_min'], '9.3f')} {f(None if frac is None else 100 * frac, '7.3f')}")


# --- bench certify -------------------------------------------------------------------------------


def write_bench_certify(out: Path, rows: list[dict[str, Any]], certs: list[Certificate],
                        files: dict[str, str]) -> None:
    """rows.json (the rows and each model's certificate) and the progress plot of all runs."""
    from verify.report.plots.certify import plot_certify_progress

    with staged() as stage:
        write_json(stage.path(out / "rows.json"), {"rows": rows, "certificates": files})
        plot_certify_progress(certs, stage.path(out / "progress.png"))


def print_bench_certify(case: Case, rows: list[dict[str, Any]], certs: list[Certificate],
                        out: Path | None) -> None:
    print(f"certification of {case.name} on " + ", ".join(
        f"{k}={a:g}:{b:g}" for k, (a, b) in certs[0].root.as_dict().items()))
    print(f"{'model':16s} {'s':>5s} {'safe':>8s} {'unsafe':>8s} {'undecided':>9s} "
          f"{'boxes':>9s} sound")
    for r in rows:
        n = sum(r["boxes"].values())
        print(f"{r['model']:16s} {r['seconds']:5.0f} {r['safe']:8.2%} {r['unsafe']:8.2%} "
              f"{r['undecided']:9.2%} {n:9,d} {'yes' if r['sound'] else 'NO'}")
    if out is not None:
        print(f"  rows: {out / 'rows.json'}; plot: {out / 'progress.png'}")
