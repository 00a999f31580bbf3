"""The falsification commands: ``cutin falsify``, ``cutin replay``, ``cutin export-xosc``
(``cutin bench falsify`` is in :mod:`verify.cli.bench`)."""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from cases import InputError
from verify.box import box_option, case_box
from verify.cli.common import (
    FILE_PLUGIN_HELP,
    PLUGIN_HELP,
    add_events_option,
    case_with_events,
    events_case,
    file_name,
    finish,
    freq_from_dt,
    optional_out,
    plot_path,
    respond,
)
from verify.cli.options import SEED, count, real
from verify.falsify import counterexample as cx
from verify.falsify.arguments import start_point
from verify.falsify.methods import METHODS
from verify.falsify.objectives import OBJECTIVES
from verify.falsify.search import falsify
from verify.falsify.xosc import export_xosc
from verify.inputs import shown
from verify.limits import MAX_BUDGET
from verify.report.falsify import (
    plot_replay,
    print_export,
    print_export_refused,
    print_falsification,
    print_replay,
    replay_record,
    write_falsification,
)
from verify.report.files import check_file_target
from verify.report.progress import Progress


def add_parsers(sub: Any) -> None:
    fz = sub.add_parser("falsify", help="search a box for the model's worst case")
    fz.add_argument("case", help="a case (cutin list)")
    fz.add_argument("--model", required=True,
                    help=f"the model under test (MPC included), or {PLUGIN_HELP}")
    fz.add_argument("--objective", default="robustness",
                    help=f"one of {', '.join(OBJECTIVES)} (default robustness)")
    fz.add_argument("--method", default="auto", help=f"one of {', '.join(METHODS)}")
    fz.add_argument("--budget", type=count(1, MAX_BUDGET, " simulations"), default=300,
                    help="simulations (default 300)")
    fz.add_argument("--seed", type=SEED, default=1, help="seed (default 1)")
    fz.add_argument("--box", help="a named box of the case or NAME=LOW:HIGH,... "
                                  "(other parameters: the case's first named box)")
    fz.add_argument("--threshold", type=float,
                    help="falsified iff objective < threshold (objective's default)")
    fz.add_argument("--stop-at", type=float,
                    help="stop as soon as a value below this is found (0 works)")
    fz.add_argument("--start", type=point,
                    help="NAME=VALUE,...: a point of the box simulated first (every searched "
                         "parameter; auto and cmaes may start their local search there)")
    fz.add_argument("--scale", type=real(0.0, 1.0, above=True),
                    help="the local search's initial step, a fraction of each box side "
                         "(0 to 1; default: the method's)")
    fz.add_argument("--margin", type=float, default=0.5,
                    help="avoidable: the oracle margin (m) a scenario must exceed")
    fz.add_argument("--smooth", type=float, help="gradient: sigmoid scale of where()")
    fz.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    fz.add_argument("--out", help="folder for the counterexample, history and plots")
    add_events_option(fz)
    finish(fz, cmd_falsify)

    rp = sub.add_parser("replay", help="replay a counterexample file bit for bit")
    rp.add_argument("file", help="a counterexample JSON written by cutin falsify")
    rp.add_argument("--plot", help="write a plot (.png, .pdf or .svg) of the replayed run")
    rp.add_argument("--model", help=FILE_PLUGIN_HELP)
    rp.add_argument("--events", help=REPLAY_EVENTS_HELP)
    finish(rp, cmd_replay)

    xo = sub.add_parser("export-xosc", help="write a counterexample as OpenSCENARIO 1.2")
    xo.add_argument("file", help="a counterexample JSON written by cutin falsify")
    xo.add_argument("--out", help="the .xosc file (default: FILE with .xosc)")
    xo.add_argument("--model", help=FILE_PLUGIN_HELP)
    xo.add_argument("--events", help=REPLAY_EVENTS_HELP)
    finish(xo, cmd_export_xosc)


REPLAY_EVENTS_HELP = ("recorded_cut_in: the events file the counterexample was found with "
                      "(required when it records one; its sha256 must match)")


def cmd_falsify(args: argparse.Namespace) -> int:
    case = case_with_events(args)
    freq = freq_from_dt(args.dt)
    box = box_option(args.box, case)
    if args.start is not None:  # here, so that the error names the option
        start_point(args.start, case_box(case, box), "--start")
    out = optional_out(args.out)
    bar = Progress(f"{args.model} on {case.name}")
    result = falsify(case, args.model, box, args.objective, args.budget, args.seed,
                     args.method, threshold=args.threshold, stop_at=args.stop_at,
                     start=args.start, scale=args.scale,
                     margin=args.margin, smooth=args.smooth, freq=freq, progress=bar,
                     replay=out is not None)
    summary = result.summary()
    doc = cx.document(result, case)
    files = write_falsification(result, doc, summary, out) if out is not None else {}
    summary["files"] = files
    return respond(args.json, summary,
                   lambda: print_falsification(result, summary, case, files))


def point(text: str) -> dict[str, float]:
    """``NAME=VALUE,...``: a point of the box (its names and ranges are checked against the
    box by :func:`~verify.falsify.arguments.start_point`)."""
    found: dict[str, float] = {}
    for item in text.split(","):
        name, eq, value = (part.strip() for part in item.partition("="))
        if not (name and eq):
            raise argparse.ArgumentTypeError(f"{item.strip()!r} is not NAME=VALUE")
        if name in found:
            raise argparse.ArgumentTypeError(f"{name} is given twice")
        try:
            found[name] = float(value)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name}={value}: not a number") from None
        if not math.isfinite(found[name]):
            raise argparse.ArgumentTypeError(f"{name}={value}: not a finite number")
    return found


point.__name__ = "NAME=VALUE list"


def cmd_replay(args: argparse.Namespace) -> int:
    bound = _bound(args)
    doc = cx.load(args.file, bound)
    plot = plot_path(args.plot)
    res, check = cx.replay(doc, trace=plot is not None, plugin=args.model,
                           where=shown(Path(args.file)), bound=bound)
    if plot is not None:
        plot_replay(res, doc, plot)
    return respond(args.json, replay_record(res, check, plot),
                   lambda: print_replay(doc, check, plot), 0 if check["identical"] else 1)


def cmd_export_xosc(args: argparse.Namespace) -> int:
    source = Path(args.file)
    bound = _bound(args)
    doc = cx.load(source, bound)
    target = (file_name(args.out, "--out") if args.out is not None
              else source.with_suffix(".xosc"))
    if target.suffix != ".xosc":
        raise InputError(f"--out {shown(target)!r}: expected a .xosc file name")
    _not_the_input(source, target)
    check_file_target(target, "--out")
    info = export_xosc(doc, target, plugin=args.model, where=shown(source), bound=bound)
    if not info["replay_identical"]:
        return respond(args.json, info, lambda: print_export_refused(doc, info, target), 1)
    return respond(args.json, info, lambda: print_export(target, info))


def _bound(args: argparse.Namespace) -> Any:
    """The ``recorded_cut_in`` case with ``--events`` bound (None without the option): the
    counterexample's check decides whether it is required or refused."""
    return None if args.events is None else events_case(args.events)


def _not_the_input(source: Path, target: Path) -> None:
    """The export never replaces its input: not by the same name, a symbolic link or a hard
    link (``cutin export-xosc ce.xosc`` would otherwise overwrite ce.xosc by default)."""
    try:
        same = os.path.samefile(source, target)
    except OSError:  # (no such target, or unreadable: the writing fails with its own message)
        same = False
    if same:
        raise InputError(f"--out {shown(target)}: is the input file itself; name another "
                         ".xosc file with --out")
