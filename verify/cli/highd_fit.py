"""``cutin highd fit EVENTS``: the distribution of the recorded cut-ins and each model's crash
probability under it (docs/highd-fit.md)."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify.box import resolve_box
from verify.cli.common import PLUGIN_HELP, finish, once, plot_path, respond
from verify.cli.options import SEED, count
from verify.highd.crash_rate import CASE, crash_estimates, crash_flags, events_in_box
from verify.highd.fit import PARAMETERS, Fit, fit
from verify.limits import MAX_FIT_MPC_SAMPLES, MAX_FIT_SAMPLES
from verify.registry import PLANNERS, get_case, model_names
from verify.report.progress import sweep_progress

DEFAULT_SAMPLES = 10_000
"""Monte Carlo scenarios per model: a crash probability of 1% to about ±0.2 percentage
points (95%), about 1 s per rule-based model here."""

DEFAULT_MPC_SAMPLES = 20
"""Scenarios of the MPC (seconds each in closed loop): the first ones of the same draws and
of the events, so the MPC's estimate is coarse and says so in its interval."""

MAP_GRIDS = ("jrc-high", "jrc-low")
"""The grids of the crash maps the events are drawn over (``--plot``)."""


def add_parser(hsub: Any) -> None:
    f = hsub.add_parser("fit", help="fit the distribution of recorded cut-ins, and each "
                                    "model's crash probability under it (Monte Carlo)")
    f.add_argument("events", help="an events file (cutin highd extract --out)")
    f.add_argument("--model", default="all",
                   help="'all' (the rule-based models and IDM), MPC, or a comma-separated "
                        f"list (each a model, or {PLUGIN_HELP})")
    f.add_argument("--method", choices=("copula", "kde"), default="copula",
                   help="Gaussian copula with kernel-density marginals (default) or one 4-D "
                        "kernel density")
    f.add_argument("--box", help="truncate the fit to a named box of cut_in or "
                                 "NAME=LOW:HIGH,... (default: the case's bounds)")
    add_sample_options(f)
    f.add_argument("--seed", type=SEED, default=1, help="seed of the samples (default 1)")
    f.add_argument("--plot", help="PNG, PDF or SVG: the events over a model's crash maps of "
                                  "the JRC grids")
    f.add_argument("--plot-model", help="the model of --plot's crash maps (default the first "
                                        "of --model)")
    finish(f, cmd_highd_fit)


def add_sample_options(p: argparse.ArgumentParser) -> None:
    """``--samples`` and ``--mpc-samples`` (also ``bench highd-models``'s)."""
    p.add_argument("--samples", type=count(1, MAX_FIT_SAMPLES, " scenarios"),
                   default=DEFAULT_SAMPLES,
                   help=f"Monte Carlo scenarios per model (default {DEFAULT_SAMPLES:,})")
    p.add_argument("--mpc-samples", type=count(1, MAX_FIT_MPC_SAMPLES, " scenarios"),
                   default=DEFAULT_MPC_SAMPLES,
                   help=f"scenarios of the MPC, and events it replays (default "
                        f"{DEFAULT_MPC_SAMPLES})")


def fit_models(spec: str) -> list[str]:
    """``--model``: ``all`` is the seven models of the comparison (the MPC only when named)."""
    case = get_case(CASE)
    names: list[str] = []
    for part in spec.split(","):
        part = part.strip()
        names += model_names("all" if part == "all" else part, case)
    return once(names, spec)


def event_columns(path: str) -> dict[str, np.ndarray]:
    """The events' four parameters, checked against the case's bounds."""
    from verify.highd.events import read_events

    events = read_events(path)
    columns = {p: np.array([getattr(e, p) for e in events], dtype=np.float64)
               for p in PARAMETERS}
    get_case(CASE).space.validate(columns, path)
    return columns


def cmd_highd_fit(args: argparse.Namespace) -> int:
    case = get_case(CASE)
    models = fit_models(args.model)
    plot_model = args.plot_model or models[0]
    if args.plot is not None and plot_model in PLANNERS:
        raise InputError(f"--plot-model {plot_model}: a crash map of the JRC grids is 30,000 "
                         "closed loops; choose a rule-based model")
    if args.plot_model is not None:
        model_names(plot_model, case)
    target = plot_path(args.plot)
    box = resolve_box(args.box, case) if args.box is not None else dict(
        zip(case.space.names, case.space.bounds()))
    columns = event_columns(args.events)
    fitted = fit(columns, box, args.method, seed=args.seed)
    print(f"fit: {fitted.sampler.method} of {fitted.events} events, "
          f"{100 * fitted.acceptance:.1f}% of it in the box", file=sys.stderr, flush=True)
    mc, own, own_flags = crash_estimates(fitted, columns, models, args.samples,
                                         args.mpc_samples, args.seed, sweep_progress)
    files = {}
    if target is not None:
        files["plot"] = str(plot_events(case, plot_model, events_in_box(fitted, columns),
                                        own_flags.get(plot_model), target))
    payload = {"events_file": args.events, "seed": args.seed, "fit": fitted.summary(),
               "models": mc, "at_events": own, "files": files}
    return respond(args.json, payload, functools.partial(show, fitted, mc, own, files))


def map_grid(case: Any) -> dict[str, np.ndarray]:
    """The points of ``MAP_GRIDS``, one after the other (29,970 scenarios)."""
    points = [case.grids[g].points() for g in MAP_GRIDS]
    return {p: np.concatenate([pt[p] for pt in points]) for p in PARAMETERS}


def plot_events(case: Any, model: str, at: dict[str, np.ndarray], flags: np.ndarray | None,
                target: Path) -> Path:
    """The events in the box over ``model``'s crash maps of ``MAP_GRIDS`` (default profile)."""
    from verify.api.simulate import simulate
    from verify.api.summary import headline_ttc
    from verify.registry import get_profile
    from verify.report.plots.highd_fit import plot_events_on_crash_maps

    grid = map_grid(case)
    res = simulate(case, model, grid, profile="default",
                   progress=functools.partial(sweep_progress, f"{model} (crash map)"))
    if flags is None:
        flags = crash_flags(model, at)
    n = flags.size  # (the MPC replays only its first events; a plot model is never the MPC)
    plot_events_on_crash_maps(
        case, grid, np.asarray(res.measures["contact"], dtype=bool),
        headline_ttc(res.measures, get_profile("default")), {p: v[:n] for p, v in at.items()},
        flags, f"{n} recorded cut-ins over {model}'s crash maps ({', '.join(MAP_GRIDS)}, "
        "default profile); each event in the panel of its nearest (v_ego, v_cut)", target)
    return target


def show(fitted: Fit, mc: dict[str, Any], own: dict[str, Any], files: dict[str, str]) -> None:
    print(f"fit: {fitted.sampler.description}")
    print(f"  {fitted.events} events ({fitted.events_in_box} in the box), "
          f"acceptance {100 * fitted.acceptance:.1f}%")
    print("  KS statistic (events in the box vs the fit): "
          + ", ".join(f"{p} {v:.3f}" for p, v in fitted.ks.items()))
    print("crash probability, 95% intervals Clopper-Pearson (exact binomial):")
    print(f"{'model':<16} {'under the fit (Monte Carlo)':<40} at the events in the box")
    for name, r in mc.items():
        print(f"{name:<16} {_rate(r):<40} {_rate(own[name])}")
    for f in files.values():
        print(f"  wrote {f}")


def _rate(r: dict[str, Any]) -> str:
    """``crashes/samples = p [lo, hi]``."""
    if r["probability"] is None:
        return "no scenario"
    lo, hi = r["ci95"]
    return f"{r['crashes']:,}/{r['samples']:,} = {r['probability']:.4f} [{lo:.4f}, {hi:.4f}]"
