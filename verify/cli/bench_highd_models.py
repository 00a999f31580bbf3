"""``cutin bench highd-models``: every model on the cut-ins of generated recordings, replayed as
recorded and under the fitted distribution of their parameters (docs/replay.md,
docs/highd-fit.md).

One command from nothing to the table: the traffic generator writes ``--recordings``
recordings, the extractor finds their cut-ins, ``highd replay``'s code replays each event
through every model and the MPC, and ``highd fit``'s code fits the copula to the events and
estimates each model's crash probability under it.  The events are the extractor's, never the
generator's planted labels, as they would be on real data; the figures are generated traffic's
and no claim about real traffic.
"""

from __future__ import annotations

import argparse
import functools
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from cases.recorded import RecordedEvent
from verify.api.replay import replay_events
from verify.cli.common import finish, respond
from verify.cli.highd_fit import add_sample_options
from verify.cli.highd_replay import ALL
from verify.cli.options import SEED, count, real
from verify.highd.crash_rate import crash_estimates
from verify.highd.extract import extract
from verify.highd.fit import PARAMETERS, fit
from verify.highd.generate import Settings, generate, write
from verify.highd.reader import read_recording
from verify.limits import (
    MAX_HIGHD_MINUTES,
    MAX_HIGHD_RECORDINGS,
)
from verify.registry import get_case
from verify.report.progress import sweep_progress
from verify.report.results import check_results_file, markdown_table, update_results

SECTION = "highd-models"


def add_parser(bsub: Any, results_help: str) -> None:
    b = bsub.add_parser("highd-models", help="every model on the cut-ins of generated "
                                             "recordings: replayed, and under their fitted "
                                             "distribution")
    b.add_argument("--recordings", type=count(1, MAX_HIGHD_RECORDINGS, " recordings"),
                   default=2, help="generated recordings (default 2)")
    b.add_argument("--minutes", type=real(0.0, MAX_HIGHD_MINUTES, " min", above=True),
                   default=17.0, help="minutes each (default 17, as highD)")
    b.add_argument("--seed", type=SEED, default=1,
                   help="the generator's and the Monte Carlo's seed (default 1)")
    add_sample_options(b)
    b.add_argument("--results", help=results_help)
    finish(b, cmd_bench_highd_models)


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def generated_events(recordings: int, minutes: float, seed: int) -> tuple[list[RecordedEvent],
                                                                          int]:
    """The extracted cut-ins of ``recordings`` generated recordings, and their track rows."""
    events: list[RecordedEvent] = []
    rows = 0
    with tempfile.TemporaryDirectory(prefix="cutin-bench-highd-models-") as tmp:
        for n in range(1, recordings + 1):
            _say(f"generating recording {n:02d} of {recordings} ({minutes:g} min)")
            write(Path(tmp), generate(Settings(minutes=minutes, seed=seed), n))
            rec = read_recording(tmp, n)
            rows += rec.rows
            events += extract(rec).events
    return events, rows


def bench(recordings: int, minutes: float, seed: int, samples: int,
          mpc_samples: int) -> dict[str, Any]:
    clock = time.perf_counter()
    events, rows = generated_events(recordings, minutes, seed)
    generated = time.perf_counter() - clock
    _say(f"{len(events)} cut-ins extracted from {rows:,} rows; replaying them")
    models = list(ALL)
    replayed = replay_events(events, models,
                             progress=lambda m, d, t: _say(f"  {m}: {d:,}/{t:,} events"))
    case = get_case("cut_in")
    columns = {p: np.array([getattr(e, p) for e in events], dtype=np.float64)
               for p in PARAMETERS}
    box = dict(zip(case.space.names, case.space.bounds()))
    fitted = fit(columns, box, "copula", seed=seed)
    mc, own, _ = crash_estimates(fitted, columns, models, samples, mpc_samples, seed,
                                 sweep_progress)
    return {"recordings": recordings, "minutes": minutes, "seed": seed, "rows": rows,
            "events": len(events), "generate_extract_seconds": generated,
            "replay": {m: replayed.summary(m) for m in models},
            "fit": fitted.summary(), "models": mc, "at_events": own,
            "seconds": time.perf_counter() - clock}


def _interval(r: dict[str, Any]) -> str:
    low, high = r["ci95"]
    return f"{100 * r['rate' if 'rate' in r else 'probability']:.1f}% [{100 * low:.1f}, " \
           f"{100 * high:.1f}]"


def results_section(out: dict[str, Any]) -> str:
    rows = []
    for m, rep in out["replay"].items():
        mc, own = out["models"][m], out["at_events"][m]
        rows.append((m, f"{rep['crashes']}/{out['events']}", _interval(rep),
                     f"{own['crashes']}/{own['samples']}", f"{mc['crashes']}/{mc['samples']}",
                     _interval(mc)))
    table = markdown_table(("model", "replayed: crashes", "rate [95% CI]",
                            "cut_in at the events", "under the fit", "probability [95% CI]"),
                           rows)
    ks = ", ".join(f"{p} {v:.3f}" for p, v in out["fit"]["ks"].items())
    return (table + f"\n\n{out['events']} cut-ins extracted from {out['recordings']} generated "
            f"recordings of {out['minutes']:g} min (seed {out['seed']}, {out['rows']:,} rows). "
            "*Replayed*: each event as recorded (`recorded_cut_in`, the ego in the follower's "
            "place); *cut_in at the events*: the `cut_in` case at each event's own (v_ego, "
            "v_cut, dx0, v_lat); *under the fit*: Monte Carlo draws of the Gaussian copula "
            f"fitted to the events ({100 * out['fit']['acceptance']:.1f}% of it inside the "
            f"case's bounds; KS statistics {ks}), the MPC on the first of them. Intervals: "
            "Clopper-Pearson. Generated traffic: no claim about real traffic.")


def cmd_bench_highd_models(args: argparse.Namespace) -> int:
    results = None
    if args.results is not None:
        results = Path(args.results)
        check_results_file(results, [SECTION])
    out = bench(args.recordings, args.minutes, args.seed, args.samples, args.mpc_samples)
    if results is not None:
        update_results(results, {SECTION: results_section(out)}, getattr(args, "argv", None))
    return respond(args.json, out, functools.partial(print, results_section(out)))
