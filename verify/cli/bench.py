"""The benchmark commands: ``cutin bench sweep``, ``mpc``, ``falsify`` and ``certify`` (what
they measure is in :mod:`verify.bench`)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import Any

from cases import InputError
from verify.bench import certify as certify_bench
from verify.bench import counterexamples as counterexamples_bench
from verify.bench import falsify as falsify_bench
from verify.bench import mpc as mpc_bench
from verify.bench import risk as risk_bench
from verify.bench import sensitivity as sensitivity_bench
from verify.bench.hard import suite as hard_suite
from verify.bench.hard.anchors import taliro as taliro_anchor
from verify.bench.sweep import bench_sweep
from verify.box import box_option
from verify.certify.search import certifiable_model
from verify.cli import bench_highd, bench_highd_models
from verify.cli.common import PLUGIN_HELP, Parser, finish, optional_out, out_path, respond
from verify.cli.options import SEED, WORKERS, count
from verify.cli.risk_flags import add_risk_arguments, risk_from_args
from verify.highd import bench as highd_bench
from verify.limits import (
    MAX_BUDGET,
    MAX_DENSE,
    MAX_HIGHD_BENCH_VEHICLES,
    MAX_REPEAT,
    MAX_SEEDS,
    MAX_TIME_LIMIT,
    MAX_TIMING,
)
from verify.registry import get_case
from verify.report import bench as report
from verify.report.results import check_results_file, update_results

RESULTS_HELP = ("a results file (docs/results.md) whose marked section(s) this bench replaces "
                "with its tables, the command and the machine (checked before measuring)")


def add_parsers(sub: Any) -> None:
    bench = sub.add_parser("bench", help="benchmarks, measured side by side in one run")
    bsub = bench.add_subparsers(dest="bench", required=True, parser_class=Parser)
    bs = bsub.add_parser("sweep", help="the whole reference cut-in comparison (119,880 runs)")
    bs.add_argument("--processes", type=WORKERS, default=2, help="worker processes (default 2)")
    bs.add_argument("--repeat", type=count(1, MAX_REPEAT), default=3,
                    help="timed repetitions (best is kept)")
    bs.add_argument("--reference-cmd",
                    help="a command that runs the JRC reference and prints one JSON line "
                         '{"simulations": N, "seconds": S}; its rate is set beside ours')
    bs.add_argument("--results", help=RESULTS_HELP)
    add_risk_arguments(bs)

    bm = bsub.add_parser("mpc", help="MPC decision time, and the MPC beside every model")
    bm.add_argument("--timing", type=count(1, MAX_TIMING, " scenarios"), default=240,
                    help="scenarios timed one at a time (default 240, over the three sets)")
    bm.add_argument("--sample", type=count(1, MAX_DENSE, " scenarios"),
                    help="scenarios per set in the comparison (default 300)")
    bm.add_argument("--full", action="store_true", help="compare on the whole grids")
    bm.add_argument("--sets", help="comma-separated scenario sets (default all: jrc-high, "
                                   "jrc-low, cut_in_traffic)")
    bm.add_argument("--seed", type=SEED, default=1, help="seed of the sample")
    bm.add_argument("--models", help=f"comma-separated models beside the MPC (default: every "
                                     f"model; each a model or {PLUGIN_HELP})")
    bm.add_argument("--processes", type=WORKERS, default=2, help="worker processes (default 2)")
    bm.add_argument("--out", help="folder for the summary JSON and the plots")
    bm.add_argument("--results", help=RESULTS_HELP + "; the grids' section only with --full")

    bf = bsub.add_parser("falsify", help="falsification rate and cost against random search")
    _falsify_arguments(bf)
    bc = bsub.add_parser("certify", help="decided volume over time per rule-based model")
    _certify_arguments(bc)
    bx = bsub.add_parser("counterexamples",
                         help="the worst case per model and case, from counterexample files")
    bx.add_argument("--dir", default=str(counterexamples_bench.DIRECTORY),
                    help="folder of counterexample files (default "
                         f"{counterexamples_bench.DIRECTORY})")
    bx.add_argument("--objective", default="avoidable",
                    help="the objective whose files are tabled (default avoidable)")
    bx.add_argument("--results", help=RESULTS_HELP)
    br = bsub.add_parser("risk", help="exact Gaussian TTC risk evaluations per second, one "
                                      "core, beside the full form, the delta method and "
                                      "Owen's T")
    br.add_argument("--repeat", type=count(1, MAX_REPEAT), default=5,
                    help="timed passes over the mix (best is kept; default 5)")
    br.add_argument("--results", help=RESULTS_HELP)
    finish(br, cmd_bench_risk)
    bh = bsub.add_parser("highd-read", help="read time and peak memory of a synthetic "
                                            "full-size highD recording")
    bh.add_argument("--vehicles", type=count(1, MAX_HIGHD_BENCH_VEHICLES), default=2_000,
                    help="vehicles of 750 frames each (default 2000: 1.5 million rows; at most "
                         f"{MAX_HIGHD_BENCH_VEHICLES})")
    finish(bh, cmd_bench_highd_read)
    _predictor_arguments(bsub)
    bench_highd.add_parser(bsub, RESULTS_HELP)
    bench_highd_models.add_parser(bsub, RESULTS_HELP)
    finish(bs, cmd_bench_sweep)
    finish(bm, cmd_bench_mpc)
    finish(bf, cmd_bench_falsify)
    finish(bc, cmd_bench_certify)
    finish(bx, cmd_bench_counterexamples)
    _sensitivity_arguments(bsub)


def _predictor_arguments(bsub: Any) -> None:
    from verify.cli.options import real
    from verify.cli.predictor import MAX_FALSE_ALARMS
    from verify.highd.predictor.evaluate import FALSE_ALARMS_PER_HOUR
    from verify.limits import MAX_HIGHD_MINUTES, MAX_HIGHD_RECORDINGS

    bp = bsub.add_parser("predictor", help="the learned cut-in/TTC predictor beside its "
                                           "baselines on generated recordings "
                                           "(docs/predictor.md)")
    bp.add_argument("--recordings", type=count(2, MAX_HIGHD_RECORDINGS, " recordings"),
                    default=6, help="recordings to generate (default 6)")
    bp.add_argument("--minutes", type=real(0.0, MAX_HIGHD_MINUTES, " min", above=True),
                    default=10.0, help="minutes of each (default 10)")
    bp.add_argument("--test", type=count(1, MAX_HIGHD_RECORDINGS - 1, " recordings"),
                    default=2, help="recordings evaluated on, drawn at random; the others "
                                    "are trained on (default 2)")
    bp.add_argument("--seed", type=SEED, default=0,
                    help="seed of the traffic, the split and the training (default 0)")
    bp.add_argument("--false-alarms", type=real(0.0, MAX_FALSE_ALARMS, " per hour", above=True),
                    default=FALSE_ALARMS_PER_HOUR,
                    help="false alarms per hour of driving at which the lead time is "
                         f"measured (default {FALSE_ALARMS_PER_HOUR:g})")
    bp.add_argument("--out", help="folder for the recordings and the model (default: a "
                                  "temporary one)")
    bp.add_argument("--results", help=RESULTS_HELP)
    finish(bp, cmd_bench_predictor)


def cmd_bench_predictor(args: argparse.Namespace) -> int:
    from verify.bench import predictor as predictor_bench
    from verify.cli.predictor import print_table

    if args.test >= args.recordings:
        raise InputError(f"--test {args.test}: fewer than --recordings ({args.recordings}), "
                         "so that some are left to train on")
    out = optional_out(args.out)
    results = _results(args, ["predictor"])
    found = predictor_bench.bench_predictor(args.recordings, args.minutes, args.test,
                                            args.seed, args.false_alarms, out)
    _write_results(results, args, predictor_bench.results_section(found))
    return respond(args.json, found, lambda: print_table(found["rows"], args.false_alarms))


def _falsify_arguments(bf: argparse.ArgumentParser) -> None:
    bf.add_argument("--models", default="all",
                    help=f"'all' (every model and the MPC) or a comma-separated list (each a "
                         f"model or {PLUGIN_HELP})")
    bf.add_argument("--cases", default=",".join(falsify_bench.CASES), help="comma-separated cases")
    bf.add_argument("--objectives", default="robustness",
                    help="comma-separated objectives (robustness, avoidable, impact, ttc)")
    bf.add_argument("--seeds", type=count(1, MAX_SEEDS, " runs"), default=20,
                    help="runs per method (default 20)")
    bf.add_argument("--budgets", default="300,1500", help="budgets (default 300,1500)")
    bf.add_argument("--dense", type=count(1, MAX_DENSE, " points"), default=falsify_bench.DENSE,
                    help=f"points of the dense reference (default {falsify_bench.DENSE:,})")
    bf.add_argument("--mpc-seeds", type=count(1, MAX_SEEDS, " runs"),
                    default=falsify_bench.MPC_SEEDS,
                    help=f"runs per method for the MPC (default {falsify_bench.MPC_SEEDS})")
    bf.add_argument("--mpc-dense", type=count(1, MAX_DENSE, " points"),
                    default=falsify_bench.MPC_DENSE,
                    help=f"dense points for the MPC (default {falsify_bench.MPC_DENSE:,})")
    bf.add_argument("--processes", type=WORKERS, default=2, help="worker processes (default 2)")
    bf.add_argument("--out", help="folder for the rows, the counterexamples and a plot; "
                                  "each run is saved there as it finishes (DIR/runs/)")
    bf.add_argument("--resume", action="store_true",
                    help="reuse the runs saved in --out by the same code; compute the rest")
    bf.add_argument("--results", help=RESULTS_HELP + " (robustness and avoidable objectives; "
                                                     "with --suite hard, its own section)")
    hard = bf.add_argument_group(
        "the hard suite (--suite hard: black boxes and narrow case boxes where failures are "
        "rare, ARCH-COMP protocol, anchors side by side; it uses --seeds, --dense, "
        "--processes, --out, --resume and --results, not --models, --cases, --objectives, "
        "--budgets or --mpc-*)")
    hard.add_argument("--suite", choices=("hard",),
                      help="run the hard suite instead of the per-model bench")
    hard.add_argument("--problems", help="comma-separated problems (default all: "
                                         + ", ".join(hard_suite.PROBLEMS) + ")")
    hard.add_argument("--methods",
                      help="comma-separated methods: ours, the anchors, auto's ablation "
                           "variants (default " + ",".join(hard_suite.DEFAULT_METHODS) + ")")
    hard.add_argument("--ablation", action="store_true",
                      help="add every ablation variant of auto the verifier offers")
    hard.add_argument("--section", choices=("falsify-hard", "falsify-hard-ablation"),
                      default="falsify-hard",
                      help="the section of the --results file to write (default "
                           "falsify-hard; the ablation table is falsify-hard-ablation)")
    hard.add_argument("--budget", type=count(1, MAX_BUDGET, " simulations"),
                      help=f"simulations per run (default {hard_suite.BUDGET:,})")
    hard.add_argument("--anchor-python",
                      help="the Python of psy-taliro's environment (default "
                           f"{taliro_anchor.DEFAULT_PYTHON}, made by `make anchors`, here or "
                           "in the checkout the verifier runs from)")


def _certify_arguments(bc: argparse.ArgumentParser) -> None:
    bc.add_argument("--models", default=",".join(certify_bench.DEFAULT_MODELS),
                    help="comma-separated models (default: the rule-based ones but IDM, "
                         "whose feedback law the interval backend cannot enclose tightly)")
    bc.add_argument("--case", default="cut_in", help="the case (default cut_in)")
    bc.add_argument("--box", help="NAME=LOW:HIGH,... (default: the case's 'certify' box)")
    bc.add_argument("--seconds", default="10,30,60,120",
                    help="checkpoints in seconds (default 10,30,60,120)")
    bc.add_argument("--workers", type=WORKERS, default=2, help="worker processes (default 2)")
    bc.add_argument("--spot", type=count(1, MAX_DENSE, " points"), default=100_000,
                    help="points of each run's numeric spot check (default 100,000)")
    bc.add_argument("--out", help="folder for the certificates, rows and plots")
    bc.add_argument("--results", help=RESULTS_HELP)


def _sensitivity_arguments(bsub: Any) -> None:
    from verify.sensitivity.sobol import MAX_BASE_SAMPLES

    bg = bsub.add_parser("sensitivity", help="Sobol indices and PAWN of every model on the "
                                             "cut_in JRC box (docs/global-sensitivity.md)")
    base = count(1, MAX_BASE_SAMPLES, " base points")
    bg.add_argument("--samples", type=base, default=2 ** 17,
                    help="base sample N of the rule-based models (default 2^17)")
    bg.add_argument("--mpc-samples", type=base, default=2 ** 10,
                    help="base sample N of the MPC (default 2^10: about 13 min at 8/s)")
    bg.add_argument("--params-samples", type=base, default=2 ** 13,
                    help="base sample N with the model parameters (default 2^13)")
    bg.add_argument("--seed", type=SEED, default=0, help="seed of the designs")
    bg.add_argument("--models", help="comma-separated models (default: all, the MPC too)")
    bg.add_argument("--out", help="folder for the documents (written as each study ends)")
    bg.add_argument("--results", help=RESULTS_HELP)
    finish(bg, cmd_bench_sensitivity)


def cmd_bench_sensitivity(args: argparse.Namespace) -> int:
    from verify.registry import KNOWN_MODELS
    from verify.report.sensitivity_global import (
        print_bench_sensitivity,
        results_bench_sensitivity,
    )
    from verify.sensitivity.sobol import check_samples

    models = (sensitivity_bench.default_models() if args.models is None
              else [m.strip() for m in args.models.split(",") if m.strip()])
    for m in models:
        if m not in KNOWN_MODELS:
            raise InputError(f"--models: unknown model {m!r}")
    for n, what in ((args.samples, 4), (args.mpc_samples, 4), (args.params_samples, 10)):
        check_samples(n, what, False)
    out = optional_out(args.out)
    results = _results(args, ["sensitivity-crash", "sensitivity-model-params"])
    found = sensitivity_bench.bench_sensitivity(args.samples, args.mpc_samples,
                                                args.params_samples, args.seed, models, out)
    _write_results(results, args, results_bench_sensitivity(found))
    return respond(args.json, found, lambda: print_bench_sensitivity(found))


def _results(args: argparse.Namespace, names: list[str]) -> Path | None:
    """``--results``, checked before any measuring: readable, with exactly one section of
    each of ``names``."""
    if args.results is None:
        return None
    path = Path(args.results)
    check_results_file(path, names)
    return path


def _write_results(path: Path | None, args: argparse.Namespace, sections: dict[str, str],
                   measured: bool = True) -> None:
    if path is not None:
        update_results(path, sections, getattr(args, "argv", None), measured)


def cmd_bench_sweep(args: argparse.Namespace) -> int:
    results = _results(args, ["bench-sweep", *(["bench-sweep-reference"]
                                               if args.reference_cmd else [])])
    risk = risk_from_args(args)
    out = bench_sweep(args.processes, args.repeat, args.reference_cmd, risk)
    _write_results(results, args, report.results_bench_sweep(out))
    return respond(args.json, out, lambda: report.print_bench_sweep(out))


def cmd_bench_risk(args: argparse.Namespace) -> int:
    results = _results(args, ["bench-risk"])
    out = risk_bench.bench_risk(args.repeat)
    _write_results(results, args, report.results_bench_risk(out))
    return respond(args.json, out, lambda: report.print_bench_risk(out))


def cmd_bench_highd_read(args: argparse.Namespace) -> int:
    print(f"writing {args.vehicles * 750:,} track rows, then reading them ...", file=sys.stderr)
    out = highd_bench.bench_read(args.vehicles)

    def show() -> None:
        print(f"highD read: {out['rows']:,} rows ({out['tracks_bytes'] / 2**20:.0f} MiB) in "
              f"{out['seconds']:.2f} s, {out['rows_per_second']:,.0f} rows/s, peak memory "
              f"{out['peak_rss_mb']:.0f} MB (the reading process)")

    return respond(args.json, out, show)


def cmd_bench_mpc(args: argparse.Namespace) -> int:
    mpc_bench.check_options(args.timing, args.sample, args.processes)
    out_dir = out_path(args.out) if args.out is not None else None
    results = _results(args, ["mpc-decisions", *(["mpc-grids"] if args.full else [])])
    payload, comparison = mpc_bench.bench_mpc(args.timing, args.sample, args.full, args.sets,
                                              args.seed, args.processes, args.models)
    _write_results(results, args, report.results_bench_mpc(payload))
    if out_dir is not None:
        payload["files"] = report.write_bench_mpc(comparison, out_dir, payload)
    return respond(args.json, payload, lambda: report.print_bench_mpc(payload, comparison))


def cmd_bench_falsify(args: argparse.Namespace) -> int:
    if args.suite == "hard":
        return cmd_bench_falsify_hard(args)
    for name in ("problems", "methods", "budget", "anchor_python"):
        if getattr(args, name) is not None:
            raise InputError(f"--{name.replace('_', '-')}: only with --suite hard")
    if args.ablation:
        raise InputError("--ablation: only with --suite hard")
    models = falsify_bench.model_list(args.models)
    cases = [s.strip() for s in args.cases.split(",") if s.strip()]
    objectives = [s.strip() for s in args.objectives.split(",") if s.strip()]
    budgets = falsify_bench.positive_ints(args.budgets, "--budgets")
    if budgets[-1] > MAX_BUDGET:
        raise InputError(f"--budgets: {budgets[-1]:,} is more than the limit of "
                         f"{MAX_BUDGET:,} simulations")
    for name, v in (("--seeds", args.seeds), ("--dense", args.dense),
                    ("--mpc-seeds", args.mpc_seeds), ("--mpc-dense", args.mpc_dense),
                    ("--processes", args.processes)):
        if v < 1:
            raise InputError(f"{name}: {v} must be at least 1")
    out = optional_out(args.out)
    if args.resume and out is None:
        raise InputError("--resume: needs --out (the folder whose runs/ it reuses)")
    names = report.falsify_sections(objectives)
    if args.results is not None and not names:
        raise InputError("--results: only the robustness and avoidable objectives have a "
                         "results section")
    results = _results(args, names)
    store = (falsify_bench.RunStore(out / "runs", falsify_bench.source_digest())
             if out is not None else None)
    result = falsify_bench.bench(models, cases, objectives, args.seeds, budgets, args.dense,
                                 args.mpc_seeds, args.mpc_dense,
                                 min(args.processes, os.cpu_count() or 1), store, args.resume)
    summary = falsify_bench.summary(result, args.seeds, args.mpc_seeds, budgets)
    if out is not None:
        summary["files"] = report.write_bench_falsify(out, result, budgets)
    _write_results(results, args, report.results_bench_falsify(
        [r for r in result["rows"] if f"falsify-{r['objective']}" in names]))

    def show() -> None:
        report.print_bench_falsify(result["rows"])
        print(f"  {result['seconds']:.0f} s")

    return respond(args.json, summary, show)


def _anchor_python() -> Path:
    """``--anchor-python``'s default: .venv-anchors/bin/python here, else in the checkout the
    verifier runs from (where `make anchors` made it); the first if neither exists (the
    bench then says it is missing)."""
    here = taliro_anchor.DEFAULT_PYTHON
    checkout = Path(__file__).resolve().parents[2] / here
    return here if here.exists() or not checkout.exists() else checkout


def cmd_bench_falsify_hard(args: argparse.Namespace) -> int:
    names = hard_suite.problem_list(args.problems)
    methods = hard_suite.method_list(args.methods, args.ablation)
    budget = hard_suite.BUDGET if args.budget is None else args.budget
    python = (Path(args.anchor_python) if args.anchor_python is not None
              else _anchor_python())
    out = optional_out(args.out)
    if args.resume and out is None:
        raise InputError("--resume: needs --out (the folder whose runs/ it reuses)")
    results = _results(args, [args.section])
    result = hard_suite.bench(names, methods, args.seeds, budget, args.dense,
                              min(args.processes, os.cpu_count() or 1), python, out,
                              args.resume)
    if out is not None:
        result["files"] = report.write_bench_falsify_hard(out, result)
    _write_results(results, args, {args.section: report.results_bench_falsify_hard(
        result)["falsify-hard"]})

    def show() -> None:
        report.print_bench_falsify_hard(result)
        print(f"  {result['seconds']:.0f} s")

    return respond(args.json, result, show)


def cmd_bench_certify(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    models = [certifiable_model(m.strip(), "--models") for m in args.models.split(",")
              if m.strip()]
    checkpoints = certify_bench.checkpoints(args.seconds)
    if checkpoints[-1] > MAX_TIME_LIMIT:
        raise InputError(f"--seconds: {checkpoints[-1]:g} s is more than the limit of "
                         f"{MAX_TIME_LIMIT:g} s")
    box = box_option(args.box, case)
    out = optional_out(args.out)
    results = _results(args, ["certify"])
    rows, certs, files = certify_bench.bench_certify(case, models, checkpoints, box,
                                                     args.workers, args.spot, out)
    if out is not None:
        report.write_bench_certify(out, rows, certs, files)
    _write_results(results, args, report.results_bench_certify(rows))
    return respond(args.json, {"rows": rows, "certificates": files},
                   lambda: report.print_bench_certify(case, rows, certs, out),
                   # (with --json the rows say it: the exit code is 0)
                   0 if args.json or all(r["sound"] for r in rows) else 1)


def cmd_bench_counterexamples(args: argparse.Namespace) -> int:
    results = _results(args, ["counterexamples"])
    rows = counterexamples_bench.rows(Path(args.dir), args.objective)
    sections = report.results_counterexamples(rows)
    # Read from files, not measured: the section names no machine, so it is the same wherever
    # it is regenerated (a test compares it with the committed one).
    _write_results(results, args, sections, measured=False)
    return respond(args.json, {"rows": rows},
                   lambda: print(sections["counterexamples"]))
