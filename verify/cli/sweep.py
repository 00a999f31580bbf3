"""``cutin sweep`` and ``cutin compare``: a grid (or a box's samples) for one or more models."""

from __future__ import annotations

import argparse
import functools
from typing import Any

import numpy as np

from cases import Case, InputError
from cases.base import MAX_SCENARIOS
from verify.api.sweep import sweep
from verify.box import resolve_box, sample_box
from verify.cli.common import (
    PLUGIN_HELP,
    add_events_option,
    case_with_events,
    finish,
    freq_from_dt,
    optional_out,
    respond,
)
from verify.cli.options import SEED, count
from verify.cli.risk_flags import add_risk_arguments, risk_from_args
from verify.inputs import grid_from_toml, parse_values
from verify.registry import CASES, PROFILES, get_profile, model_names
from verify.report.files import staged
from verify.report.progress import sweep_progress
from verify.report.sweep import (
    print_comparison,
    print_risk,
    print_summary,
    sweep_document,
    write_sweep,
)

DEFAULT_SAMPLES = 1000


def add_parsers(sub: Any) -> None:
    for name, text in (("sweep", "run a grid of scenarios for one or more models"),
                       ("compare", "compare models on a grid: safety, comfort, lane changes")):
        sw = sub.add_parser(name, help=text)
        sw.add_argument("case", help=f"one of {', '.join(CASES)}")
        src = sw.add_mutually_exclusive_group()
        src.add_argument("--grid", help="a named grid of the case")
        src.add_argument("--grid-file", help="a TOML file with a [grid] table")
        src.add_argument("--values", help='inline grid, e.g. "v_ego=70,90;dx0=1:59:2;..."')
        src.add_argument("--box", help="a named box or NAME=LOW:HIGH,... (with --samples)")
        sw.add_argument("--samples", type=count(1, MAX_SCENARIOS, " scenarios"),
                        help=f"Sobol points in --box "
                                                       f"(default {DEFAULT_SAMPLES})")
        sw.add_argument("--seed", type=SEED, default=1, help="seed of the Sobol points")
        sw.add_argument("--model", default="all",
                        help=f"'all' or a comma-separated list (each a model, or {PLUGIN_HELP})")
        sw.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
        sw.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
        sw.add_argument("--out", help="folder for the rows, the summary and the plots")
        sw.add_argument("--format", choices=("parquet", "csv"), default="parquet")
        sw.add_argument("--no-plots", action="store_true", help="skip the plots")
        add_risk_arguments(sw)
        add_events_option(sw)
        finish(sw, functools.partial(cmd_sweep, compare=name == "compare"))


def points_for(args: argparse.Namespace, case: Case) -> tuple[str, dict[str, np.ndarray]]:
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


def cmd_sweep(args: argparse.Namespace, compare: bool = False) -> int:
    case = case_with_events(args)
    profile = get_profile(args.profile)
    freq = freq_from_dt(args.dt)
    models = model_names(args.model, case, profile)
    risk = risk_from_args(args)
    out_dir = optional_out(args.out)
    grid_name, points = points_for(args, case)
    case.space.validate(points, f"grid {grid_name}")
    result = sweep(case, points, models, grid_name=grid_name, profile=profile, freq=freq,
                   progress=sweep_progress, risk=risk or False)
    files: dict[str, str] = {}
    if out_dir is not None:
        with staged() as stage:
            files = write_sweep(result, out_dir, args.format, stage, plots=not args.no_plots,
                                comparison=compare)

    def show() -> None:
        print_comparison(result) if compare else print_summary(result)
        if result.risk is not None:
            print_risk(result)
        for f in files.values():
            print(f"  wrote {f}")

    return respond(args.json, sweep_document(result, files=files), show)
