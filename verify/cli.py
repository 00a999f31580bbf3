"""The ``cutin`` command line.

Every command accepts ``--json`` and then prints exactly one JSON object to stdout (progress
goes to stderr).  The JSON keys are a contract: keys may be added, never renamed.
Bad input gets a one-line error naming the culprit and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from cases import CASES, InputError
from models import MODELS, PLANNERS, VARIANTS
from models.base import SafetyRule
from models.profile import PROFILES
from verify import run as api
from verify.inputs import grid_from_toml, parse_values, resolve_box, sample_box
from verify.io import Stage, check_writable, json_ready, staged, write_json, write_table

EXIT_BAD_INPUT = 2
DEFAULT_SAMPLES = 1000


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def _all_parameters() -> dict[str, str]:
    names: dict[str, str] = {}
    for case in CASES.values():
        for p in case.space.parameters:
            names.setdefault(p.name, f"{p.description} ({p.unit})")
    return names


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="cutin", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    sim = sub.add_parser("simulate", help="simulate one concrete scenario")
    sim.add_argument("case", help=f"one of {', '.join(CASES)}")
    sim.add_argument("--model", required=True, help=f"one of {', '.join(MODELS)}")
    sim.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
    for name, text in _all_parameters().items():
        sim.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, help=text)
    sim.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    sim.add_argument("--horizon", type=float, help="simulated time (s), default profile")
    sim.add_argument("--plot", help="write a PNG of trajectories, speeds, gaps and TTC")
    sim.add_argument("--json", action="store_true", help="print one JSON object")

    for name, text in (("sweep", "run a grid of scenarios for one or more models"),
                       ("compare", "compare models on a grid: safety, comfort, lane changes")):
        sw = sub.add_parser(name, help=text)
        sw.add_argument("case", help=f"one of {', '.join(CASES)}")
        src = sw.add_mutually_exclusive_group()
        src.add_argument("--grid", help="a named grid of the case")
        src.add_argument("--grid-file", help="a TOML file with a [grid] table")
        src.add_argument("--values", help='inline grid, e.g. "v_ego=70,90;dx0=1:59:2;..."')
        src.add_argument("--box", help="a named box or NAME=LOW:HIGH,... (with --samples)")
        sw.add_argument("--samples", type=int, help=f"Sobol points in --box "
                                                       f"(default {DEFAULT_SAMPLES})")
        sw.add_argument("--seed", type=int, default=1, help="seed of the Sobol points")
        sw.add_argument("--model", default="all", help="'all' or a comma-separated list")
        sw.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
        sw.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
        sw.add_argument("--out", help="folder for the rows, the summary and the plots")
        sw.add_argument("--format", choices=("parquet", "csv"), default="parquet")
        sw.add_argument("--no-plots", action="store_true", help="skip the plots")
        sw.add_argument("--json", action="store_true", help="print one JSON object")

    rn = sub.add_parser("run", help="the main job: the reference cut-in comparison")
    rn.add_argument("--out", default="results", help="output folder (default results/)")
    rn.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
    rn.add_argument("--json", action="store_true", help="print one JSON object")

    bench = sub.add_parser("bench", help="benchmarks, measured side by side in one run")
    bsub = bench.add_subparsers(dest="bench", required=True, parser_class=_Parser)
    bs = bsub.add_parser("sweep", help="the whole reference cut-in comparison (119,880 runs)")
    bs.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    bs.add_argument("--repeat", type=int, default=3, help="timed repetitions (best is kept)")
    bs.add_argument("--reference-cmd",
                    help="a command that runs the JRC reference and prints one JSON line "
                         '{"simulations": N, "seconds": S}; its rate is set beside ours')
    bs.add_argument("--json", action="store_true", help="print one JSON object")

    bm = bsub.add_parser("mpc", help="MPC decision time, and the MPC beside every model")
    bm.add_argument("--timing", type=int, default=240,
                    help="scenarios timed one at a time (default 240, over the three sets)")
    bm.add_argument("--sample", type=int,
                    help="scenarios per set in the comparison (default 300)")
    bm.add_argument("--full", action="store_true", help="compare on the whole grids")
    bm.add_argument("--sets", help="comma-separated scenario sets (default all: jrc-high, "
                                   "jrc-low, cut_in_traffic)")
    bm.add_argument("--seed", type=int, default=1, help="seed of the sample")
    bm.add_argument("--processes", type=int, default=2, help="worker processes (default 2)")
    bm.add_argument("--out", help="folder for the summary JSON and the plots")
    bm.add_argument("--json", action="store_true", help="print one JSON object")

    bf = bsub.add_parser("falsify", help="falsification rate and cost against random search")
    from verify import bench_falsify, cli_falsify

    bench_falsify.add_arguments(bf)
    cli_falsify.add_parsers(sub)
    bc = bsub.add_parser("certify", help="decided volume over time per rule-based model")
    from verify import bench_certify, cli_certify

    bench_certify.add_arguments(bc)
    cli_certify.add_parsers(sub)

    ls = sub.add_parser("list", help="cases, grids, boxes, models and profiles")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return _dispatch(args)
    except InputError as err:
        print(f"cutin: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("cutin: interrupted", file=sys.stderr)
        return 130


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "simulate":
        return cmd_simulate(args)
    if args.command == "sweep":
        return cmd_sweep(args)
    if args.command == "compare":
        return cmd_sweep(args, compare=True)
    if args.command == "run":
        return cmd_run(args)
    if args.command in ("falsify", "replay", "export-xosc"):
        from verify import cli_falsify

        return {"falsify": cli_falsify.cmd_falsify, "replay": cli_falsify.cmd_replay,
                "export-xosc": cli_falsify.cmd_export_xosc}[args.command](args)
    if args.command in ("certify", "check-certificate"):
        from verify import cli_certify

        return {"certify": cli_certify.cmd_certify,
                "check-certificate": cli_certify.cmd_check}[args.command](args)
    if args.command == "bench":
        if args.bench == "certify":
            from verify import bench_certify

            return bench_certify.cmd_bench_certify(args)
        if args.bench == "falsify":
            from verify import bench_falsify

            return bench_falsify.cmd_bench_falsify(args)
        if args.bench == "mpc":
            from verify import bench_mpc

            return bench_mpc.cmd_bench_mpc(args)
        from verify import bench

        return bench.cmd_bench_sweep(args)
    if args.command == "list":
        return cmd_list(args.json)
    raise InputError(f"unknown command {args.command!r}")


MIN_DT, MAX_DT = 0.001, 0.1
"""s.  Contact is tested at the samples: at 0.1 s and the cases' speed bounds (250 km/h) the
relative motion per step stays below 7 m, less than two vehicle lengths (8.6 m), so no contact
falls between two samples; below 1 ms the runs get needlessly long."""


def _freq(dt: float) -> float:
    if not (np.isfinite(dt) and MIN_DT <= dt <= MAX_DT):
        raise InputError(f"--dt: {dt!r} s must be between {MIN_DT:g} and {MAX_DT:g} s "
                         "(larger steps could jump over a contact)")
    return 1.0 / dt


def _out_path(path: str, what: str) -> Path:
    if not path.strip():
        raise InputError(f"{what}: empty folder name")
    p = Path(path)
    check_writable(p, what)
    return p


def _plot_path(path: str | None) -> Path | None:
    if path is None:
        return None
    if not path.strip() or Path(path).is_dir():
        raise InputError(f"--plot {path!r}: expected a PNG file name")
    target = Path(path)
    check_writable(target.parent if str(target.parent) else Path("."), "--plot")
    return target


def cmd_simulate(args: argparse.Namespace) -> int:
    case = api.get_case(args.case)
    profile = api.get_profile(args.profile)
    model = api.get_model(args.model, case, profile)
    freq = _freq(args.dt)
    given = {n: getattr(args, n) for n in _all_parameters() if getattr(args, n) is not None}
    foreign = [n for n in given if n not in case.space.names]
    if foreign:
        raise InputError(f"--{foreign[0].replace('_', '-')} is not a parameter of {case.name} "
                         f"(its parameters: {', '.join(case.space.names)})")
    missing = [n for n in case.space.names if n not in given and case.space[n].default is None]
    if missing:
        flags = ", ".join("--" + n.replace("_", "-") for n in missing)
        raise InputError(f"missing parameter(s) {flags} for case {case.name}")
    plot = _plot_path(args.plot)
    res = api.simulate(case, model, given, profile=profile, freq=freq, horizon=args.horizon,
                       trace=plot is not None)
    row = res.row(0)
    out = {
        "contact": bool(row["contact"]),
        "contact_time": row["contact_time"],
        "crash_type": int(row["crash_type"]),
        "impact_speed": row["impact_speed"],
        "min_gap": row["robustness"],
        "min_ttc": row["min_ttc"],
        "max_deceleration": row["max_deceleration"],
        "robustness": row["robustness"],
        "min_ttc_2d": row["min_ttc_2d"],
        "min_dhw": row["min_dhw"],
        "min_thw": row["min_thw"],
        "max_ittc": row["max_ittc"],
        "max_jerk": row["max_jerk"],
        "first_unsafe_time": row["first_unsafe_time"],
        "parameters": {k: float(v[0]) for k, v in res.params.items()},
        "provenance": res.provenance,
    }
    if isinstance(model, SafetyRule) and model.diagnostics:
        out["max_pfs"], out["max_cfs"] = row["max_pfs"], row["max_cfs"]
    if plot is not None:
        from verify.plots import plot_trace

        assert res.trace is not None
        title = (f"{case.name}, {model.name} ({profile.name}): "
                 + ", ".join(f"{k}={v[0]:g} {case.space[k].unit}"
                             for k, v in res.params.items()))
        end = row["contact_time"] if profile.stop_at_contact else None
        plot_trace(res.trace, row, title, plot, end_time=end)
        out["plot"] = str(plot)
    if args.json:
        print(json.dumps(json_ready(out)))
        return 0
    print(f"{case.name} / {model.name} / profile {profile.name}: "
          + ", ".join(f"{k}={v[0]:g} {case.space[k].unit}" for k, v in res.params.items()))
    if out["contact"]:
        kind = {1: "ego ahead of the other car's centre", 2: "ego behind (rear-end)"}
        print(f"  CONTACT at t = {out['contact_time']:.1f} s, type {out['crash_type']} "
              f"({kind.get(out['crash_type'], '?')}), impact speed "
              f"{out['impact_speed']:.2f} m/s ({out['impact_speed'] * 3.6:.1f} km/h)")
    else:
        print("  no contact")
    print(f"  minimum gap (robustness) {out['min_gap']:.3f} m, minimum TTC "
          f"{_num(out['min_ttc'])} s, minimum 2-D TTC {_num(out['min_ttc_2d'])} s")
    print(f"  maximum deceleration {out['max_deceleration']:.2f} m/s², maximum jerk "
          f"{out['max_jerk']:.1f} m/s³, first unsafe verdict at {_num(out['first_unsafe_time'])} s")
    if plot is not None:
        print(f"  plot: {plot}")
    return 0


def _num(x: Any) -> str:
    if x is None or not np.isfinite(x):
        return "inf" if x is not None and np.isposinf(x) else "-"
    return f"{x:.2f}"


def _points_for(args: argparse.Namespace, case: Any) -> tuple[str, dict[str, np.ndarray]]:
    if args.box is None and args.samples is not None:
        raise InputError("--samples: only with --box (a grid has its own points)")
    if args.grid_file is not None:
        grid = grid_from_toml(args.grid_file, case)
        return grid.name, grid.points()
    if args.values is not None:
        grid = parse_values(args.values, case.space)
        return grid.name, grid.points()
    if args.box is not None:
        samples = DEFAULT_SAMPLES if args.samples is None else args.samples
        box = resolve_box(args.box, case)
        return f"box:{args.box}:sobol{samples}:seed{args.seed}", sample_box(
            box, samples, args.seed)
    name = next(iter(case.grids)) if args.grid is None else args.grid
    if name not in case.grids:
        raise InputError(f"unknown grid {name!r} for case {case.name}; expected one of "
                         f"{', '.join(case.grids)}")
    return name, case.grids[name].points()


def _progress(name: str, done: int, total: int) -> None:
    print(f"  {name}: {done:,}/{total:,} scenarios", file=sys.stderr, flush=True)


def cmd_sweep(args: argparse.Namespace, compare: bool = False) -> int:
    case = api.get_case(args.case)
    profile = api.get_profile(args.profile)
    freq = _freq(args.dt)
    models = api.model_names(args.model, case, profile)
    out_dir = _out_path(args.out, "--out") if args.out else None
    grid_name, points = _points_for(args, case)
    case.space.validate(points, f"grid {grid_name}")
    result = api.sweep(case, points, models, grid_name=grid_name, profile=profile, freq=freq,
                       progress=_progress)
    files: dict[str, str] = {}
    if out_dir is not None:
        with staged() as stage:
            files = write_sweep(result, out_dir, args.format, stage, plots=not args.no_plots,
                                comparison=compare)
    payload = {
        "case": result.case,
        "grid": result.grid,
        "profile": result.profile,
        "models": result.summary,
        "seconds": result.seconds,
        "files": files,
        "provenance": result.provenance,
    }
    if args.json:
        print(json.dumps(json_ready(payload)))
        return 0
    print_comparison(result) if compare else print_summary(result)
    for f in files.values():
        print(f"  wrote {f}")
    return 0


def write_sweep(result: api.SweepResult, out_dir: Path, fmt: str, stage: Stage,
                plots: bool = True, tag: str | None = None,
                comparison: bool = False) -> dict[str, str]:
    """Rows (Parquet or CSV), summary JSON, one crash map per model (for grids, not for
    scattered samples) and, for a comparison, the models side by side against ego and cut-in
    speed.  Files go through ``stage``: they appear together once all are written."""
    case = api.get_case(result.case)
    profile = api.get_profile(result.profile)
    stem = tag or f"{result.case}_{_safe(result.grid)}_{result.profile}"
    files: dict[str, str] = {}
    columns: dict[str, np.ndarray] = {}
    n = next(iter(result.params.values())).shape[0]
    names = list(result.measures)
    columns["model"] = np.repeat(np.array(names), n)
    for p, v in result.params.items():
        columns[p] = np.tile(v, len(names))
    keys = list(next(iter(result.measures.values())))
    for k in keys:
        columns[k] = np.concatenate([result.measures[m][k] for m in names])
    table = out_dir / f"{stem}.{fmt}"
    write_table(stage.path(table), columns, fmt)
    files["rows"] = str(table)
    summary = out_dir / f"{stem}_summary.json"
    write_json(stage.path(summary), {"case": result.case, "grid": result.grid,
                                     "profile": result.profile, "models": result.summary,
                                     "seconds": result.seconds,
                                     "provenance": result.provenance})
    files["summary"] = str(summary)
    if plots:
        from verify.plots import crash_map_panels, plot_crash_maps, plot_model_comparison

        if crash_map_panels(case, result.params) is not None:
            for m in names:
                png = out_dir / f"{stem}_{m}_crash_map.png"
                s = result.summary[m]
                plot_crash_maps(case, result.params, result.measures[m],
                                api.headline_ttc(result.measures[m], profile),
                                f"{case.name} {result.grid}, {m} ({profile.name} profile): "
                                f"{s['crash_pct']:.2f}% crashes", stage.path(png))
                files[f"crash_map_{m}"] = str(png)
        if comparison:
            png = out_dir / f"{stem}_comparison.png"
            plot_model_comparison(
                case, result.params, result.measures,
                {m: api.headline_ttc(result.measures[m], profile) for m in names},
                f"{case.name} {result.grid} ({profile.name} profile): models side by side",
                stage.path(png))
            files["comparison"] = str(png)
    return files


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


AVOIDABLE_LEGEND = ("  avoid. = crashes in scenarios the avoidability oracle avoids "
                    "(margin ≥ 0); ≥0.5 m = margin ≥ 0.5 m")


def _avoidable_cells(result: api.SweepResult) -> tuple[str, Callable[[dict[str, Any]], str]]:
    """The avoidable-crash columns of a table (header, row), empty without the oracle."""
    if "avoidable_crashes" not in next(iter(result.summary.values())):
        return "", lambda s: ""
    return (f" {'avoid.':>7} {'≥0.5 m':>7}",
            lambda s: f" {s['avoidable_crashes']:>7,} {s['avoidable_crashes_margin_0_5']:>7,}")


def print_summary(result: api.SweepResult) -> None:
    print(f"{result.case} / grid {result.grid} / profile {result.profile}")
    head, cells = _avoidable_cells(result)
    print(f"  {'model':<16} {'n':>8} {'crashes':>8} {'crash %':>8} {'TTC mean':>9} "
          f"{'TTC std':>8} {'time (s)':>9}" + head)
    for m, s in result.summary.items():
        mean = "-" if s["min_ttc_mean"] is None else f"{s['min_ttc_mean']:.3f}"
        std = "-" if s["min_ttc_std"] is None else f"{s['min_ttc_std']:.3f}"
        print(f"  {m:<16} {s['n']:>8,} {s['crashes']:>8,} {s['crash_pct']:>8.2f} {mean:>9} "
              f"{std:>8} {result.seconds[m]:>9.2f}" + cells(s))
    if head:
        print(AVOIDABLE_LEGEND)


def print_comparison(result: api.SweepResult) -> None:
    print(f"{result.case} / grid {result.grid} / profile {result.profile}")
    head, cells = _avoidable_cells(result)
    print(f"  {'model':<16} {'n':>7} {'crash %':>8} {'TTC mean':>9} {'TTC std':>8} "
          f"{'harsh %':>8} {'max jerk':>9} {'lane ch.':>8} {'LC crash':>8}" + head)
    for m, s in result.summary.items():
        mean = "-" if s["min_ttc_mean"] is None else f"{s['min_ttc_mean']:.3f}"
        std = "-" if s["min_ttc_std"] is None else f"{s['min_ttc_std']:.3f}"
        print(f"  {m:<16} {s['n']:>7,} {s['crash_pct']:>8.2f} {mean:>9} {std:>8} "
              f"{100 * s['harsh_braking_share']:>8.1f} {s['max_jerk']:>9.1f} "
              f"{s['lane_changes']:>8,} {s['lane_change_crashes']:>8,}" + cells(s))
    if head:
        print(AVOIDABLE_LEGEND)


def cmd_run(args: argparse.Namespace) -> int:
    """Main job: the cut-in comparison on jrc-high and jrc-low, every model of the profile
    (seven in default: the reference's four and the seed paper's IDM, TTC rule and RBA), and
    in default the MPC beside them on an even sample of each grid (``MPC_RUN_SAMPLE``)."""
    out_dir = _out_path(args.out, "--out")
    profile = api.get_profile(args.profile)
    case = api.get_case("cut_in")
    started = time.perf_counter()
    summaries: dict[str, dict[str, Any]] = {}
    files: dict[str, dict[str, str]] = {}
    results = []
    for grid in ("jrc-high", "jrc-low"):
        result = api.sweep(case, case.grids[grid].points(),
                           api.model_names("all", case, profile),
                           grid_name=grid, profile=profile, progress=_progress)
        if not args.json:
            print_comparison(result)
        summaries[grid] = result.summary
        results.append(result)
    samples = [mpc_on_sample(result, profile) for result in results] \
        if profile.name == "default" else []
    for sample in samples:
        summaries[sample.grid] = sample.summary
        if not args.json:
            print_comparison(sample)
    certificate = run_certification(out_dir, args.json) if profile.name == "default" else None
    from verify.plots import plot_avoidability_maps, plot_comparison_bars, plot_mpc_run

    bars = out_dir / f"cut_in_crash_rates_{profile.name}.png"
    with staged() as stage:  # nothing is written unless every file is
        for result in results:
            files[result.grid] = write_sweep(result, out_dir, "parquet", stage,
                                             comparison=True)
        plot_comparison_bars({r.grid: r.summary for r in results}, stage.path(bars))
        for sample in samples:
            png = out_dir / f"mpc_vs_rba_{_safe(sample.grid)}.png"
            plot_avoidability_maps(case, sample.params,
                                   {m: sample.measures[m] for m in ("MPC", "RBA")},
                                   f"cut_in {sample.grid}: MPC and RBA, oracle-unavoidable "
                                   "region shaded", stage.path(png))
            files.setdefault("mpc", {})[f"crash_maps_{sample.grid}"] = str(png)
        if samples:
            png = out_dir / "mpc_closed_loop.png"
            plot_mpc_run(stage.path(png))
            files.setdefault("mpc", {})["closed_loop"] = str(png)
        elapsed = time.perf_counter() - started
        if certificate is not None:
            files["certification"] = certificate
        payload = {"case": "cut_in", "profile": profile.name, "grids": summaries,
                   "files": files, "crash_rate_plot": str(bars), "seconds": elapsed}
        write_json(stage.path(out_dir / f"cut_in_comparison_{profile.name}.json"), payload)
    if args.json:
        print(json.dumps(json_ready(payload)))
    else:
        print(f"wrote results and crash maps under {out_dir}/ in {elapsed:.1f} s")
    return 0


RUN_CERTIFY_BOX = {"v_ego": (90.0, 130.0), "v_cut": (10.0, 70.0), "dx0": (1.0, 60.0),
                   "v_lat": (0.1, 1.7)}
"""The short certification of ``cutin run``: a fast ego, a slow cut-in, short gaps."""
RUN_CERTIFY_SECONDS = 10.0


def run_certification(out_dir: Path, quiet: bool) -> dict[str, str]:
    """``cutin run``'s short certification of RSS (its certificate, map and progress plot)."""
    from verify import certify as ct
    from verify.cli_certify import write_outputs

    case = api.get_case("cut_in")
    cert = ct.certify(case, "RSS", RUN_CERTIFY_BOX, time_limit=RUN_CERTIFY_SECONDS, workers=2)
    summary = cert.summary()
    files = write_outputs(cert, out_dir / "certify_rss", summary)
    if not quiet:
        vol = summary["volume"]
        print("\ncertification, RSS on cut_in, " + ", ".join(
            f"{k}={a:g}:{b:g}" for k, (a, b) in RUN_CERTIFY_BOX.items())
            + f" ({cert.seconds:.0f} s): proven safe {vol['safe']:.1%}, proven unsafe "
            f"{vol['unsafe']:.1%}, undecided {vol['undecided']:.1%}; map {files['map']}")
    return files


MPC_RUN_SAMPLE = 400
"""Scenarios per grid on which ``cutin run`` sets the MPC beside the other models (evenly
spread over the grid; the whole grids are ``cutin bench mpc --full``)."""


def mpc_on_sample(result: api.SweepResult, profile: Any) -> api.SweepResult:
    """The MPC on an even sample of a sweep's grid, beside every model's rows there."""
    n = next(iter(result.params.values())).shape[0]
    idx = np.unique(np.linspace(0, n - 1, min(n, MPC_RUN_SAMPLE)).round().astype(int))
    params = {k: v[idx] for k, v in result.params.items()}
    measures = {m: {k: v[idx] for k, v in rows.items()} for m, rows in result.measures.items()}
    t0 = time.perf_counter()
    mpc = api.simulate(result.case, "MPC", params, profile=profile,
                       progress=lambda done, total: _progress("MPC", done, total))
    seconds = {**result.seconds, "MPC": time.perf_counter() - t0}
    # The oracle's columns are per scenario, the same in every model's rows.
    first = next(iter(measures.values()))
    measures["MPC"] = {**mpc.measures, **{k: v for k, v in first.items()
                                          if k.startswith("oracle_")}}
    summary = {m: api.summarize(rows, profile) for m, rows in measures.items()}
    grid = f"{result.grid}-sample{idx.size}"
    return api.SweepResult(result.case, grid, result.profile, params, measures, summary,
                           seconds, {**result.provenance, "grid": grid})


def cmd_list(as_json: bool = False) -> int:
    if as_json:
        print(json.dumps(json_ready({
            "cases": {c.name: {
                "description": c.description,
                "parameters": {p.name: {"unit": p.unit, "low": p.low, "high": p.high,
                                        "description": p.description, "default": p.default}
                               for p in c.space.parameters},
                "grids": {g.name: g.size for g in c.grids.values()},
                "boxes": c.boxes,
                "models": list(c.supported_models or MODELS),
            } for c in CASES.values()},
            "models": list(MODELS),
            "planners": list(PLANNERS),
            "variants": list(VARIANTS),
            "profiles": list(PROFILES),
        })))
        return 0
    for case in CASES.values():
        print(f"case {case.name}: {case.description}")
        for p in case.space.parameters:
            default = "" if p.default is None else f" (default {p.default:g})"
            print(f"  {p.name:<9} {p.unit:<5} [{p.low:g}, {p.high:g}]  {p.description}{default}")
        for g in case.grids.values():
            print(f"  grid {g.name}: {g.size:,} scenarios  {g.description}")
        for b in case.boxes:
            print(f"  box {b}: " + ", ".join(f"{k}={lo:g}:{hi:g}"
                                            for k, (lo, hi) in case.boxes[b].items()))
        if case.supported_models:
            print(f"  models: {', '.join(case.supported_models)}")
    print(f"models: {', '.join(MODELS)}; planners: {', '.join(PLANNERS)}; variants: "
          f"{', '.join(VARIANTS)}")
    print(f"profiles: {', '.join(PROFILES)}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
