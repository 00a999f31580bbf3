"""``cutin bench certify``: decided volume over time for every rule-based model on one box.

Per model one certification run of ``max(seconds)``; the figures at 10, 30, 60 and 120 s are
read from that run's progress (the state after the last round finished by then).  Each run's
certificate is re-proven by the checker (``check``: every SAFE and UNSAFE box, by itself) and
spot-checked numerically (``spot``: points inside SAFE and UNSAFE boxes, half of them in the
smallest boxes, along the decision boundary): no SAFE point may collide, every UNSAFE point
must.
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from cases import InputError
from verify import certify as ct
from verify.io import check_writable, json_ready, staged, write_json

RULE_BASED = ("RSS", "FSM", "CC_human_driver", "Reg157", "IDM", "TTC_rule", "RBA")


def add_arguments(bc: argparse.ArgumentParser) -> None:
    bc.add_argument("--models", default=",".join(m for m in RULE_BASED if m != "IDM"),
                    help="comma-separated models (default: the rule-based ones but IDM, "
                         "whose feedback law the interval backend cannot enclose tightly)")
    bc.add_argument("--case", default="cut_in", help="the case (default cut_in)")
    bc.add_argument("--box", help="NAME=LOW:HIGH,... (default: the case's 'certify' box)")
    bc.add_argument("--seconds", default="10,30,60,120",
                    help="checkpoints in seconds (default 10,30,60,120)")
    bc.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    bc.add_argument("--spot", type=int, default=100_000,
                    help="points of each run's numeric spot check (default 100,000)")
    bc.add_argument("--out", help="folder for the certificates, rows and plots")
    bc.add_argument("--json", action="store_true", help="print one JSON object")


def _checkpoints(text: str) -> list[float]:
    try:
        values = sorted({float(x) for x in text.split(",") if x.strip()})
    except ValueError:
        raise InputError(f"--seconds {text!r}: expected comma-separated numbers") from None
    if not values or values[0] <= 0:
        raise InputError(f"--seconds {text!r}: expected positive numbers")
    return values


def at(cert: ct.Certificate, seconds: float) -> tuple[float, float, float, int, int, int]:
    """The run's state after the last round finished by ``seconds`` (zeros before any)."""
    last: tuple[float, float, float, int, int, int] = (0.0, 0.0, 0.0, 0, 0, 0)
    for entry in cert.history:
        if entry[0] <= seconds:
            last = entry
    return last


def cmd_bench_certify(args: argparse.Namespace) -> int:
    from verify import run as api
    from verify.cli import _out_path
    from verify.cli_certify import VolumeProgress, certifiable_model, write_outputs
    from verify.cli_falsify import falsify_box
    from verify.plots import plot_certify_progress

    case = api.get_case(args.case)
    models = [certifiable_model(m.strip(), "--models") for m in args.models.split(",")
              if m.strip()]
    checkpoints = _checkpoints(args.seconds)
    box = falsify_box(args.box, case)
    out = _out_path(args.out, "--out") if args.out else None
    if out is not None:
        check_writable(out, "--out")
    rows: list[dict[str, Any]] = []
    certs = []
    files: dict[str, str] = {}
    for model in models:
        bar = VolumeProgress(f"{model}")
        cert = ct.certify(case, model, box, time_limit=checkpoints[-1], workers=args.workers,
                          progress=bar)
        bar.close()
        certs.append(cert)
        report = ct.check(ct.document(cert))
        spot = ct.spot_check(cert, args.spot, seed=1)
        print(f"  {model}: decided {1 - cert.volume('undecided'):.1%}; checker "
              f"{'accepts' if report.ok else 'REJECTS'}; spot check {spot['points']:,} "
              f"points, {spot['safe']['violations'] + spot['unsafe']['violations']} "
              "violations", file=sys.stderr, flush=True)
        for s in checkpoints:
            _, safe, unsafe, n_safe, n_unsafe, n_und = at(cert, s)
            rows.append({"model": model, "seconds": s, "safe": safe, "unsafe": unsafe,
                         "undecided": 1.0 - safe - unsafe,
                         "boxes": {"safe": n_safe, "unsafe": n_unsafe, "undecided": n_und},
                         "sound": bool(spot["sound"] and report.ok),
                         "spot_points": spot["points"],
                         "spot_violations": spot["safe"]["violations"]
                         + spot["unsafe"]["violations"],
                         "checker": report.ok, "evaluations": cert.evaluations})
        if out is not None:
            sub = out / model
            files[model] = write_outputs(cert, sub, cert.summary())["certificate"]
    if out is not None:
        with staged() as stage:
            write_json(stage.path(out / "rows.json"), {"rows": rows, "certificates": files})
            plot_certify_progress(certs, stage.path(out / "progress.png"))
    if args.json:
        print(json.dumps(json_ready({"rows": rows, "certificates": files})))
        return 0
    print(f"certification of {case.name} on " + ", ".join(
        f"{k}={a:g}:{b:g}" for k, (a, b) in certs[0].root.as_dict().items()))
    print(f"{'model':16s} {'s':>5s} {'safe':>8s} {'unsafe':>8s} {'undecided':>9s} "
          f"{'boxes':>9s} sound")
    for r in rows:
        n = sum(r["boxes"].values())
        print(f"{r['model']:16s} {r['seconds']:5.0f} {r['safe']:8.2%} {r['unsafe']:8.2%} "
              f"{r['undecided']:9.2%} {n:9,d} {'yes' if r['sound'] else 'NO'}")
    if out is not None:
        print(f"  rows: {out / 'rows.json'}; plot: {out / 'progress.png'}")
    return 0 if all(r["sound"] for r in rows) else 1
