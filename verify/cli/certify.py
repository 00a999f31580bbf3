"""The certification commands: ``cutin certify`` and ``cutin check-certificate``
(``cutin bench certify`` is in :mod:`verify.cli.bench`)."""

from __future__ import annotations

import argparse
import time
from typing import Any

from verify.box import box_option, certify_box
from verify.certify.certificate import check
from verify.certify.search import certifiable_model, certify, check_settings
from verify.cli.common import (
    FILE_PLUGIN_HELP,
    PLUGIN_HELP,
    finish,
    freq_from_dt,
    optional_out,
    respond,
)
from verify.cli.options import WORKERS, count, real
from verify.inputs import load_json_object
from verify.limits import MAX_CERTIFICATE_BYTES, MAX_EVALUATIONS, MAX_TIME_LIMIT, MIN_WIDTH
from verify.registry import get_case
from verify.report.certify import print_certification, print_check, write_outputs
from verify.report.progress import VolumeProgress

DEFAULT_TIME_LIMIT = 120.0
"""s, when neither ``--time-limit`` nor ``--max-evaluations`` is given."""


def add_parsers(sub: Any) -> None:
    ce = sub.add_parser("certify", help="prove regions of a box collision-free or colliding")
    ce.add_argument("case", help="a case (cutin list)")
    ce.add_argument("--model", required=True,
                    help=f"a rule-based model (IDM too; not the MPC), or {PLUGIN_HELP} that is "
                         "a rule")
    ce.add_argument("--box", help="a named box of the case or NAME=LOW:HIGH,... (the others: "
                                  "the case's 'certify' box, else its first)")
    ce.add_argument("--time-limit", type=real(0, MAX_TIME_LIMIT, " s", above=True),
                    help="seconds of search (default 120, none with --max-evaluations)")
    ce.add_argument("--max-evaluations", type=count(1, MAX_EVALUATIONS), metavar="N",
                    help="stop after N box evaluations: a deterministic run (with "
                         "--time-limit too, whichever comes first)")
    ce.add_argument("--workers", type=WORKERS, default=2, help="worker processes (default 2)")
    ce.add_argument("--min-width", type=real(MIN_WIDTH, 1.0), default=1 / 256,
                    help="smallest box side, as a fraction of the box's range (default 1/256)")
    ce.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    ce.add_argument("--out", help="folder for certificate.json, summary.json and the plots")
    finish(ce, cmd_certify)

    ck = sub.add_parser("check-certificate",
                        help="re-prove every SAFE and UNSAFE box of a certificate")
    ck.add_argument("file", help="a certificate JSON written by cutin certify")
    ck.add_argument("--model", help=FILE_PLUGIN_HELP)
    finish(ck, cmd_check)


def cmd_certify(args: argparse.Namespace) -> int:
    case = get_case(args.case)
    freq_from_dt(args.dt)
    certifiable_model(args.model, "--model")
    time_limit = args.time_limit
    if time_limit is None and args.max_evaluations is None:
        time_limit = DEFAULT_TIME_LIMIT
    check_settings(time_limit, args.min_width, args.workers, args.max_evaluations)
    box = box_option(args.box, case)
    certify_box(case, box)  # a bad range fails here, before any folder is made
    out = optional_out(args.out)
    bar = VolumeProgress(f"certify {args.model} on {case.name}")
    cert = certify(case, args.model, box, time_limit=time_limit,
                   max_evaluations=args.max_evaluations, min_width=args.min_width,
                   workers=args.workers, dt=args.dt, progress=bar)
    bar.close()
    summary = cert.summary()
    summary["box"] = cert.root.as_dict()
    files = write_outputs(cert, out, summary) if out is not None else {}
    summary["certificate"] = files.get("certificate")
    summary["files"] = files
    return respond(args.json, summary, lambda: print_certification(cert, summary, case, files))


def cmd_check(args: argparse.Namespace) -> int:
    # (an RSS certificate of the default box is about 150 MB: not a small file)
    doc = load_json_object(args.file, MAX_CERTIFICATE_BYTES)
    t0 = time.perf_counter()
    report = check(doc, plugin=args.model)
    out = report.as_dict() | {"file": args.file, "seconds": time.perf_counter() - t0}
    return respond(args.json, out, lambda: print_check(args.file, report, out["seconds"]),
                   0 if report.ok else 1)
