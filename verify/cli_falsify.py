"""The falsification commands: ``cutin falsify``, ``cutin replay``, ``cutin export-xosc``
(``cutin bench falsify`` is in :mod:`verify.bench_falsify`)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify import counterexample as cx
from verify.falsify import METHODS, OBJECTIVES, falsify
from verify.inputs import resolve_box
from verify.io import check_writable, json_ready, staged, write_json, write_table


def add_parsers(sub: Any) -> None:
    fz = sub.add_parser("falsify", help="search a box for the model's worst case")
    fz.add_argument("case", help="a case (cutin list)")
    fz.add_argument("--model", required=True, help="the model under test (MPC included)")
    fz.add_argument("--objective", default="robustness",
                    help=f"one of {', '.join(OBJECTIVES)} (default robustness)")
    fz.add_argument("--method", default="auto", help=f"one of {', '.join(METHODS)}")
    fz.add_argument("--budget", type=int, default=300, help="simulations (default 300)")
    fz.add_argument("--seed", type=int, default=1, help="seed (default 1)")
    fz.add_argument("--box", help="a named box of the case or NAME=LOW:HIGH,... "
                                  "(other parameters: the case's first named box)")
    fz.add_argument("--threshold", type=float,
                    help="falsified iff objective < threshold (objective's default)")
    fz.add_argument("--stop-at", type=float,
                    help="stop as soon as a value below this is found (0 works)")
    fz.add_argument("--margin", type=float, default=0.5,
                    help="avoidable: the oracle margin (m) a scenario must exceed")
    fz.add_argument("--smooth", type=float, help="gradient: sigmoid scale of where()")
    fz.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    fz.add_argument("--out", help="folder for the counterexample, history and plots")
    fz.add_argument("--json", action="store_true", help="print one JSON object")

    rp = sub.add_parser("replay", help="replay a counterexample file bit for bit")
    rp.add_argument("file", help="a counterexample JSON written by cutin falsify")
    rp.add_argument("--plot", help="write a PNG of the replayed run")
    rp.add_argument("--json", action="store_true", help="print one JSON object")

    xo = sub.add_parser("export-xosc", help="write a counterexample as OpenSCENARIO 1.2")
    xo.add_argument("file", help="a counterexample JSON written by cutin falsify")
    xo.add_argument("--out", help="the .xosc file (default: FILE with .xosc)")
    xo.add_argument("--json", action="store_true", help="print one JSON object")


def falsify_box(spec: str | None, case: Any) -> dict[str, tuple[float, float]] | None:
    """A named box, or the entries of ``NAME=LOW:HIGH,...`` (the others: the default box)."""
    if spec is None:
        return None
    box = resolve_box(spec, case)  # a named box, or every parameter (the rest: its bounds)
    if spec in case.boxes:
        return box
    given = {item.partition("=")[0].strip() for item in spec.split(",") if item.strip()}
    return {k: v for k, v in box.items() if k in given}


class Progress:
    """A one-line progress bar on stderr (a line per tenth when stderr is not a terminal)."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.last = -1
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int, best: float) -> None:
        step = max(1, total // 10)
        if not self.tty and done // step == self.last and done < total:
            return
        self.last = done // step
        width = 30
        filled = int(width * done / max(total, 1))
        bar = "#" * filled + "." * (width - filled)
        text = (f"  {self.label} [{bar}] {done}/{total} simulations, best {best:.4g}, "
                f"{time.perf_counter() - self.t0:.1f} s")
        if self.tty:
            print("\r" + text, end="\n" if done >= total else "", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)


def cmd_falsify(args: argparse.Namespace) -> int:
    from verify import run as api
    from verify.cli import _freq, _out_path

    case = api.get_case(args.case)
    freq = _freq(args.dt)
    box = falsify_box(args.box, case)
    out = _out_path(args.out, "--out") if args.out else None
    if out is not None:
        check_writable(out, "--out")
    bar = Progress(f"{args.model} on {case.name}")
    result = falsify(case, args.model, box, args.objective, args.budget, args.seed,
                     args.method, threshold=args.threshold, stop_at=args.stop_at,
                     margin=args.margin, smooth=args.smooth, freq=freq, progress=bar,
                     replay=out is not None)
    summary = result.summary()
    doc = cx.document(result)
    files: dict[str, str] = {}
    if out is not None:
        name = "counterexample.json" if result.falsified else "best.json"
        with staged() as stage:
            cx.write(stage.path(out / name), doc)
            hist = np.array(result.history.params)
            columns: dict[str, np.ndarray] = {
                "simulation": np.arange(1, len(result.history) + 1),
                "stage": np.array(result.history.stages),
                **{k: hist[:, i] for i, k in enumerate(result.box.names)},
                "value": np.array(result.history.values)}
            write_table(stage.path(out / "history.csv"), columns, "csv")
            write_json(stage.path(out / "summary.json"), summary)
            from verify.plots import plot_falsification, plot_trace

            plot_falsification(result, stage.path(out / "progress.png"))
            row = result.replay.row(0)
            end = row["contact_time"] if row["contact"] else None
            plot_trace(result.replay.trace, row, _title(doc), stage.path(out / "best.png"),
                       end_time=end)
        files = {"counterexample" if result.falsified else "best": str(out / name),
                 "history": str(out / "history.csv"), "summary": str(out / "summary.json"),
                 "progress_plot": str(out / "progress.png"),
                 "best_plot": str(out / "best.png")}
    summary["files"] = files
    if args.json:
        print(json.dumps(json_ready(summary)))
        return 0
    verdict = "FALSIFIED" if result.falsified else "not falsified"
    first = (f"first falsification after {result.first_falsification} simulations"
             if result.first_falsification else "no falsification")
    print(f"{case.name} / {result.model} / {result.objective} / {result.method}: {verdict} "
          f"({result.simulations} simulations, {first})")
    print("  best: " + ", ".join(f"{k}={v:.6g} {case.space[k].unit}"
                                 for k, v in result.best_params.items()))
    print(f"  {result.objective} = {result.best_value:.6g} (threshold {result.threshold:g}); "
          f"replayed: {result.replayed_value:.6g}")
    if summary.get("contact"):
        print(f"  contact at t = {summary['contact_time']:.1f} s, impact speed "
              f"{summary['impact_speed']:.2f} m/s")
    print(f"  time: simulation {result.sim_seconds:.2f} s, optimiser "
          f"{result.optimiser_seconds:.2f} s")
    for k, v in files.items():
        print(f"  {k}: {v}")
    return 0


def _title(doc: dict[str, Any]) -> str:
    params = cx.params_of(doc)
    return (f"{doc['case']}, {doc['model']}: "
            + ", ".join(f"{k}={v:.4g}" for k, v in params.items()))


def cmd_replay(args: argparse.Namespace) -> int:
    from verify.cli import _plot_path

    doc = cx.load(args.file)
    plot = _plot_path(args.plot)
    res, check = cx.replay(doc, trace=plot is not None)
    row = res.row(0)
    if plot is not None:
        from verify.plots import plot_trace

        plot_trace(res.trace, row, _title(doc), plot,
                   end_time=row["contact_time"] if row["contact"] else None)
    out = {"identical": check["identical"],
           "differences": {k: list(v) for k, v in check["differences"].items()},
           "objective": check["objective"], "contact": check["contact"],
           "contact_time": row["contact_time"], "impact_speed": row["impact_speed"],
           "robustness": row["robustness"], "plot": str(plot) if plot else None}
    code = 0 if check["identical"] else 1
    if args.json:
        print(json.dumps(json_ready(out)))
        return code
    state = "bit-identical" if check["identical"] else "DIFFERS"
    print(f"{doc['case']} / {doc['model']}: replay {state}; {doc['objective']['name']} = "
          f"{check['objective']!r}, contact {check['contact']}")
    for k, (want, got) in check["differences"].items():
        print(f"  {k}: file {want!r}, replay {got!r}")
    if plot is not None:
        print(f"  plot: {plot}")
    return code


def cmd_export_xosc(args: argparse.Namespace) -> int:
    doc = cx.load(args.file)
    target = Path(args.out) if args.out else Path(args.file).with_suffix(".xosc")
    if target.suffix != ".xosc":
        raise InputError(f"--out {str(target)!r}: expected a .xosc file name")
    check_writable(target.parent if str(target.parent) else Path("."), "--out")
    info = cx.export_xosc(doc, target)
    if args.json:
        print(json.dumps(json_ready(info)))
        return 0
    print(f"{target}: OpenSCENARIO 1.2, {info['vehicles']} vehicles, {info['samples']} "
          "samples; valid against the schema scenariogeneration ships")
    return 0
