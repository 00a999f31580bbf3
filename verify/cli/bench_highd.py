"""``cutin bench highd``: the whole ``cutin highd extract`` command's time and peak memory on a
full-size generated recording (docs/highd.md, "Speed and memory of the extraction")."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from verify.cli.common import finish, respond
from verify.cli.options import SEED, real
from verify.highd.extract_bench import WHOLE_SIZE_ROWS, bench_generated
from verify.limits import MAX_HIGHD_FLOW, MAX_HIGHD_MINUTES
from verify.report.results import check_results_file, markdown_table, update_results

SECTION = "bench-highd"

TARGET_SECONDS, TARGET_MB = 10.0, 1500.0
"""The issue's bound on the whole command for a full-size recording."""


def add_parser(bsub: Any, results_help: str) -> None:
    b = bsub.add_parser("highd", help="read + extract time and peak memory of the whole "
                                      "`highd extract` command on a generated full-size "
                                      "recording")
    b.add_argument("--minutes", type=real(0.0, MAX_HIGHD_MINUTES, " min", above=True),
                   default=21.0, help="recorded minutes (default 21)")
    b.add_argument("--flow", type=real(0.0, MAX_HIGHD_FLOW, " vehicles/h"), default=2_600.0,
                   help="background traffic per lane (default 2600: about 1.5 million rows "
                        "in 21 minutes)")
    b.add_argument("--seed", type=SEED, default=0, help="the generator's seed (default 0)")
    b.add_argument("--results", help=results_help)
    finish(b, cmd_bench_highd)


def cmd_bench_highd(args: argparse.Namespace) -> int:
    results = None
    if args.results is not None:
        results = Path(args.results)
        check_results_file(results, [SECTION])
    print(f"generating {args.minutes:g} minutes of traffic, then extracting its cut-ins ...",
          file=sys.stderr)
    out = bench_generated(args.minutes, args.flow, args.seed)
    out["meets_target"] = (out["command_seconds"] < TARGET_SECONDS
                           and out["command_peak_rss_mb"] < TARGET_MB)
    if results is not None:
        update_results(results, {SECTION: results_section(out)}, getattr(args, "argv", None))
    return respond(args.json, out, lambda: print(summary(out)))


def summary(out: dict[str, Any]) -> str:
    s = out.get("score", {})
    return (f"highD extract: {out['rows']:,} rows ({out['tracks_bytes'] / 2**20:.0f} MiB) in "
            f"{out['command_seconds']:.2f} s ({out['command_cpu_seconds']:.2f} s CPU), "
            f"{out['rows_per_second']:,.0f} rows/s, peak memory "
            f"{out['command_peak_rss_mb']:.0f} MB (the whole command; read "
            f"{out['read_seconds']:.2f} s, extract {out['extract_seconds']:.2f} s); "
            f"{out['events']} cut-ins, {s.get('matched', 0)} of {s.get('planted', 0)} planted "
            f"found, precision {s.get('precision', 0):.1%}, recall {s.get('recall', 0):.1%}")


def results_section(out: dict[str, Any]) -> str:
    s = out["score"]
    err = s["max_errors"]
    rows = [(f"{out['rows']:,}", f"{out['tracks_bytes'] / 2**20:.0f} MiB",
             f"{out['command_seconds']:.2f} s", f"{out['command_cpu_seconds']:.2f} s",
             f"{out['rows_per_second']:,.0f}", f"{out['command_peak_rss_mb']:.0f} MB",
             f"{out['read_seconds']:.2f} s", f"{out['extract_seconds']:.2f} s")]
    table = markdown_table(("rows", "tracks file", "whole command", "its CPU time", "rows/s",
                            "peak memory", "read", "extract"), rows)
    scale = "" if out["rows"] >= 0.9 * WHOLE_SIZE_ROWS else " (smaller than full size)"
    return (table + f"\n\nA generated recording{scale} of {out['minutes']:g} minutes (flow "
            f"{out['flow']:g} vehicles/h per lane, seed {out['seed']}, the default measurement "
            f"noise): {out['events']} cut-ins extracted, {s['matched']} of {s['planted']} "
            f"planted found (precision {s['precision']:.1%}, recall {s['recall']:.1%}), "
            f"{s['within']} within 1 km/h, 1 m and 0.05 m/s; largest errors v_ego "
            f"{err['v_ego']:.2f} km/h, v_cut {err['v_cut']:.2f} km/h, dx0 {err['dx0']:.2f} m, "
            f"v_lat {err['v_lat']:.3f} m/s. The target: the whole command under "
            f"{TARGET_SECONDS:g} s and {TARGET_MB / 1000:g} GB for about 1.5 million rows; "
            "the times are the machine's under its load at the time (read and extract: "
            "measured apart in a second process).")
