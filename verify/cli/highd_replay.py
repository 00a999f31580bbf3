"""``cutin highd replay``: every event of an events file through every model (docs/replay.md)."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from cases import InputError
from verify.api.replay import ReplayResult, replay_events
from verify.cli.common import finish, freq_from_dt, once, optional_out, respond
from verify.cli.options import real
from verify.highd.events import read_events
from verify.limits import MAX_HORIZON
from verify.registry import MODELS, PLANNERS, model_factory
from verify.report.files import staged, write_json, write_table

ALL = (*MODELS, *PLANNERS)
"""``--model all``: the seven models and the MPC."""


def add_parser(hsub: Any) -> None:
    rp = hsub.add_parser("replay", help="replay every event of an events file through models")
    rp.add_argument("events", help="an events file (cutin highd extract --out)")
    rp.add_argument("--model", default="all",
                    help=f"'all' ({', '.join(ALL)}) or a comma-separated list")
    rp.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    rp.add_argument("--horizon", type=real(0, MAX_HORIZON, " s", above=True),
                    help="simulated time (s), default the case's (20 s)")
    rp.add_argument("--out", help="folder for the per-event, per-model table and the summary")
    rp.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    finish(rp, cmd_highd_replay)


def models_of(spec: str) -> list[str]:
    """``all`` or a comma-separated list of model names, each known, each once."""
    if spec == "all":
        return list(ALL)
    names = [s.strip() for s in spec.split(",")]
    if not all(names):
        raise InputError(f"--model {spec!r}: empty model name in the list")
    for n in names:
        model_factory(n)
    return once(names, spec)


def _progress(name: str, done: int, total: int) -> None:
    print(f"  {name}: {done:,}/{total:,} events", file=sys.stderr, flush=True)


def cmd_highd_replay(args: argparse.Namespace) -> int:
    models = models_of(args.model)
    freq = freq_from_dt(args.dt)
    out_dir = optional_out(args.out)
    events = read_events(args.events)
    if not events:
        raise InputError(f"{args.events}: no events to replay")
    result = replay_events(events, models, freq=freq, horizon=args.horizon, progress=_progress)
    doc = result.document()
    files: dict[str, str] = {}
    if out_dir is not None:
        table = out_dir / f"replay.{args.format}"
        summary = out_dir / "replay.json"
        with staged() as stage:
            write_table(stage.path(table), result.rows(), args.format)
            write_json(stage.path(summary), {k: v for k, v in doc.items()
                                             if k != "per_event"})
        files = {"table": str(table), "summary": str(summary)}
    doc["files"] = files
    return respond(args.json, doc, lambda: show(result, files))


def show(result: ReplayResult, files: dict[str, str]) -> None:
    n = len(result.events)
    print(f"{n} event{'' if n == 1 else 's'} replayed (recorded motion; figures on generated "
          "recordings are no claim about real traffic)")
    print(f"  {'model':<16} {'crashes':>8} {'rate %':>7}  95% interval (Clopper-Pearson)")
    for m in result.models:
        s = result.summary(m)
        lo, hi = s["ci95"]
        print(f"  {m:<16} {s['crashes']:>8} {100 * s['rate']:>7.1f}  "
              f"[{100 * lo:.1f}, {100 * hi:.1f}] %")
    print("  per event (x = crash):")
    for i, e in enumerate(result.events):
        marks = " ".join(f"{m}={'x' if result.measures[m]['contact'][i] else '-'}"
                         for m in result.models)
        print(f"  {i:>4} recording {e.recording:02d} frame {e.frame}, {e.cut_in_id} cuts in "
              f"ahead of {e.follower_id}: v_ego {e.v_ego:.0f} km/h, v_cut "
              f"{e.v_cut:.0f} km/h, dx0 {e.dx0:.1f} m, v_lat {e.v_lat:.2f} m/s  {marks}")
    for f in files.values():
        print(f"  wrote {f}")
