"""The certification commands: ``cutin certify`` and ``cutin check-certificate``
(``cutin bench certify`` is in :mod:`verify.bench_certify`)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from models import MODELS
from verify import certify as ct
from verify.io import check_writable, json_ready, staged, write_json


def add_parsers(sub: Any) -> None:
    ce = sub.add_parser("certify", help="prove regions of a box collision-free or colliding")
    ce.add_argument("case", help="a case (cutin list)")
    ce.add_argument("--model", required=True, help="a rule-based model (IDM too; not the MPC)")
    ce.add_argument("--box", help="a named box of the case or NAME=LOW:HIGH,... (the others: "
                                  "the case's 'certify' box, else its first)")
    ce.add_argument("--time-limit", type=float, default=120.0,
                    help="seconds of search (default 120)")
    ce.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    ce.add_argument("--min-width", type=float, default=1 / 256,
                    help="smallest box side, as a fraction of the box's range (default 1/256)")
    ce.add_argument("--dt", type=float, default=0.1, help="time step (s), default 0.1")
    ce.add_argument("--out", help="folder for certificate.json, summary.json and the plots")
    ce.add_argument("--json", action="store_true", help="print one JSON object")

    ck = sub.add_parser("check-certificate",
                        help="re-prove every SAFE and UNSAFE box of a certificate")
    ck.add_argument("file", help="a certificate JSON written by cutin certify")
    ck.add_argument("--json", action="store_true", help="print one JSON object")


class VolumeProgress:
    """A one-line progress report on stderr: decided volume over time."""

    def __init__(self, label: str) -> None:
        self.label = label
        self.tty = sys.stderr.isatty()
        self.last = -10.0

    def __call__(self, cert: ct.Certificate, pending: int) -> None:
        if not self.tty and cert.seconds - self.last < 10.0:
            return
        self.last = cert.seconds
        _, safe, unsafe = cert.history[-1][:3]
        text = (f"  {self.label}: {cert.seconds:5.1f} s, decided {safe + unsafe:6.1%} "
                f"(safe {safe:.1%}, unsafe {unsafe:.1%}), {cert.evaluations:,} boxes "
                f"evaluated, {pending:,} pending")
        if self.tty:
            print("\r" + text, end="", file=sys.stderr, flush=True)
        else:
            print(text, file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.tty:
            print(file=sys.stderr)


def certifiable_model(name: str, flag: str) -> str:
    """``name`` if certification can run it (a rule-based model, or IDM), else InputError."""
    if name not in MODELS:
        raise InputError(f"{flag}: unknown model {name!r}; expected one of {', '.join(MODELS)}")
    if MODELS[name]().direct and name != "IDM":
        raise InputError(f"{flag} {name}: its planner cannot run under interval arithmetic; "
                         "certification covers the rule-based models")
    return name


def slice_crashes(cert: ct.Certificate, slices: list[tuple[float, float]],
                  n: tuple[int, int] = (80, 40)) -> list[np.ndarray]:
    """The sweep of each map slice: a grid over the last two parameters at the slice's first
    two values, simulated numerically; the crash points of each slice."""
    case = ct.CASES[cert.case]
    model = ct.make_model(cert.model, cert.model_params)
    g2 = np.linspace(cert.root.lo[2], cert.root.hi[2], n[0])
    g3 = np.linspace(cert.root.lo[3], cert.root.hi[3], n[1])
    m2, m3 = np.meshgrid(g2, g3, indexing="ij")
    per = m2.size
    pts = np.zeros((per * len(slices), len(cert.names)))
    for i, (a, b) in enumerate(slices):
        block = pts[i * per:(i + 1) * per]
        block[:, 0], block[:, 1] = a, b
        block[:, 2], block[:, 3] = m2.ravel(), m3.ravel()
        if len(cert.names) > 4:  # further parameters: the box's centre
            block[:, 4:] = 0.5 * (cert.root.lo[4:] + cert.root.hi[4:])
    contact = ct.simulate_points(case, model, pts, cert.settings)
    return [pts[i * per:(i + 1) * per][contact[i * per:(i + 1) * per]][:, 2:4]
            for i in range(len(slices))]


def write_outputs(cert: ct.Certificate, out: Path, summary: dict[str, Any]) -> dict[str, str]:
    """certificate.json, summary.json, map.png and progress.png in ``out`` (all or none)."""
    from verify.plots import certificate_slices, plot_certificate_map, plot_certify_progress

    slices = certificate_slices(cert)
    crashes = slice_crashes(cert, slices)
    with staged() as stage:
        ct.write_certificate(stage.path(out / "certificate.json"), cert)
        write_json(stage.path(out / "summary.json"), summary)
        plot_certificate_map(cert, stage.path(out / "map.png"), crashes, slices)
        plot_certify_progress([cert], stage.path(out / "progress.png"))
    return {"certificate": str(out / "certificate.json"), "summary": str(out / "summary.json"),
            "map": str(out / "map.png"), "progress_plot": str(out / "progress.png")}


def cmd_certify(args: argparse.Namespace) -> int:
    from verify import run as api
    from verify.cli import _freq, _out_path
    from verify.cli_falsify import falsify_box

    case = api.get_case(args.case)
    _freq(args.dt)
    certifiable_model(args.model, "--model")
    ct.check_settings(args.time_limit, args.min_width, args.workers)
    box = falsify_box(args.box, case)
    ct.certify_box(case, box)  # a bad range fails here, before any folder is made
    out = _out_path(args.out, "--out") if args.out else None
    if out is not None:
        check_writable(out, "--out")
    bar = VolumeProgress(f"certify {args.model} on {case.name}")
    cert = ct.certify(case, args.model, box, time_limit=args.time_limit,
                      min_width=args.min_width, workers=args.workers, dt=args.dt,
                      progress=bar)
    bar.close()
    summary = cert.summary()
    summary["box"] = cert.root.as_dict()
    files = write_outputs(cert, out, summary) if out is not None else {}
    summary["certificate"] = files.get("certificate")
    summary["files"] = files
    if args.json:
        print(json.dumps(json_ready(summary)))
        return 0
    vol, cnt = summary["volume"], summary["boxes"]
    print(f"{case.name} / {cert.model}: {vol['safe'] + vol['unsafe']:.2%} of the box decided "
          f"in {cert.seconds:.1f} s ({cert.evaluations:,} box evaluations)")
    for v in ("safe", "unsafe", "undecided"):
        print(f"  {v:9s} {vol[v]:8.3%} of the volume, {cnt[v]:,} boxes")
    print("  box: " + ", ".join(f"{k}={a:g}:{b:g} {case.space[k].unit}"
                                for k, (a, b) in cert.root.as_dict().items()))
    for k, v in files.items():
        print(f"  {k}: {v}")
    return 0


def cmd_check(args: argparse.Namespace) -> int:
    from verify.inputs import load_json_object

    doc = load_json_object(args.file)
    t0 = time.perf_counter()
    report = ct.check(doc)
    out = report.as_dict() | {"file": args.file, "seconds": time.perf_counter() - t0}
    code = 0 if report.ok else 1
    if args.json:
        print(json.dumps(json_ready(out)))
        return code
    n_safe, n_unsafe = report.checked.get("safe", 0), report.checked.get("unsafe", 0)
    if report.ok:
        print(f"{args.file}: accepted: {n_safe:,} safe and {n_unsafe:,} unsafe boxes "
              f"re-proven ({report.volume['safe']:.3%} safe, {report.volume['unsafe']:.3%} "
              f"unsafe of the volume), {out['seconds']:.1f} s")
    else:
        print(f"{args.file}: REJECTED")
        for problem in report.problems:
            print(f"  {problem}")
    return code
