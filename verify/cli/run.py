"""``cutin run``: the main job (:mod:`verify.job`)."""

from __future__ import annotations

import argparse
from typing import Any

from verify import job
from verify.cli.common import finish, out_path, respond
from verify.registry import PROFILES, get_profile


def add_parsers(sub: Any) -> None:
    rn = sub.add_parser("run", help="the main job: the reference cut-in comparison")
    rn.add_argument("--out", default="results", help="output folder (default results/)")
    rn.add_argument("--profile", default="default", help=f"one of {', '.join(PROFILES)}")
    finish(rn, cmd_run)


def cmd_run(args: argparse.Namespace) -> int:
    out_dir = out_path(args.out)
    payload = job.run(out_dir, get_profile(args.profile), quiet=args.json)
    return respond(args.json, payload, lambda: print(
        f"wrote results and crash maps under {out_dir}/ in {payload['seconds']:.1f} s"))
