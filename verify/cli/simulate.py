"""``cutin simulate``: one concrete scenario."""

from __future__ import annotations

import argparse
from typing import Any

from cases import InputError
from verify.api.simulate import simulate
from verify.cli.common import (
    PLUGIN_HELP,
    add_events_option,
    all_parameters,
    case_with_events,
    finish,
    freq_from_dt,
    given_parameters,
    plot_path,
    respond,
)
from verify.cli.options import real
from verify.cli.risk_flags import add_risk_arguments, risk_from_args
from verify.limits import MAX_HORIZON
from verify.registry import CASES, MODELS, PROFILES, get_model, get_profile
from verify.report.simulate import plot_simulation, print_simulation, simulation_record


def add_parsers(sub: Any) -> None:
    sim = sub.add_parser("simulate", help="simulate one concrete scenario")
    sim.add_argument("case", help=f"one of {', '.join(CASES)}")
    sim.add_argument("--model", required=True,
                     help=f"one of {', '.join(MODELS)}, or {PLUGIN_HELP}")
    sim.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
    for name, text in all_parameters().items():
        sim.add_argument(f"--{name.replace('_', '-')}", dest=name, type=float, help=text)
    sim.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    sim.add_argument("--horizon", type=real(0, MAX_HORIZON, " s", above=True),
                     help="simulated time (s), default profile")
    sim.add_argument("--plot", help="write a plot (.png, .pdf or .svg) of trajectories, "
                                     "speeds, gaps and TTC (and r(t) with --risk)")
    add_risk_arguments(sim)
    add_events_option(sim)
    finish(sim, cmd_simulate)


def cmd_simulate(args: argparse.Namespace) -> int:
    case = case_with_events(args)
    profile = get_profile(args.profile)
    model = get_model(args.model, case, profile)
    freq = freq_from_dt(args.dt)
    given = given_parameters(args, case)
    missing = [n for n in case.space.names if n not in given and case.space[n].default is None]
    if missing:
        flags = ", ".join("--" + n.replace("_", "-") for n in missing)
        raise InputError(f"missing parameter(s) {flags} for case {case.name}")
    risk = risk_from_args(args)
    plot = plot_path(args.plot)
    res = simulate(case, model, given, profile=profile, freq=freq, horizon=args.horizon,
                   trace=plot is not None, risk=risk or False)
    out = simulation_record(res, model)
    if plot is not None:
        plot_simulation(res, case, model, profile, plot)
        out["plot"] = str(plot)
    return respond(args.json, out,
                   lambda: print_simulation(out, res, case, model, profile, plot))
