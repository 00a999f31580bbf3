"""``cutin highd generate``: highD-format recordings of simulated traffic with planted,
labelled events (docs/highd.md, "Generator")."""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from cases import InputError
from verify.cli.common import finish, respond
from verify.cli.options import SEED, count, real
from verify.highd.generate import EVENTS_FILE, KINDS, Noise, Settings, generate, write
from verify.highd.reader import recording_paths
from verify.inputs import shown
from verify.limits import (
    MAX_HIGHD_CUT_INS,
    MAX_HIGHD_FLOW,
    MAX_HIGHD_MINUTES,
    MAX_HIGHD_NOISE,
    MAX_HIGHD_RECORDINGS,
)
from verify.report.files import check_writable, staged

_SD = real(0.0, MAX_HIGHD_NOISE)


def noise(text: str) -> Noise:
    """``--noise``: ``0`` (none) or ``POSITION,VELOCITY,ACCELERATION`` standard deviations
    (m, m/s, m/s²)."""
    parts = [p.strip() for p in text.split(",")]
    if parts == ["0"]:
        return Noise(0.0, 0.0, 0.0)
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(
            f"{text!r}: 0 or three standard deviations POSITION,VELOCITY,ACCELERATION "
            "(m, m/s, m/s²) are due")
    return Noise(*(_SD(p) for p in parts))


def add_parser(hsub: Any) -> None:
    d = Noise()
    g = hsub.add_parser("generate", help="write highD-format recordings of simulated traffic "
                                         "with planted, labelled cut-ins (not real data)")
    g.add_argument("--out", required=True,
                   help="folder to write NN_recordingMeta.csv, NN_tracksMeta.csv, "
                        f"NN_tracks.csv and NN_{EVENTS_FILE}.csv into (never overwritten)")
    g.add_argument("--minutes", type=real(0.0, MAX_HIGHD_MINUTES, " min", above=True),
                   default=17.0, help="recorded minutes per recording (default 17, as highD)")
    g.add_argument("--seed", type=SEED, default=0, help="random seed (default 0)")
    g.add_argument("--recordings", type=count(1, MAX_HIGHD_RECORDINGS), default=1,
                   help="recordings 01, 02, ... to write (default 1)")
    g.add_argument("--noise", type=noise, default=d,
                   help="measurement noise: POSITION,VELOCITY,ACCELERATION standard "
                        f"deviations (m, m/s, m/s²; default {d.position:g},{d.velocity:g},"
                        f"{d.acceleration:g}) or 0")
    g.add_argument("--flow", type=real(0.0, MAX_HIGHD_FLOW, " vehicles/h"),
                   default=Settings.flow,
                   help=f"background traffic, vehicles/h per lane (default {Settings.flow:g})")
    g.add_argument("--cut-ins", type=count(0, MAX_HIGHD_CUT_INS), default=None,
                   help="plant this many cut-ins and one event of each other kind, as early "
                        "as they fit (default: fill the recording, two cut-ins to one other)")
    finish(g, cmd_highd_generate)


def _targets(out: Path, number: int) -> list[Path]:
    return [*recording_paths(out, number), out / f"{number:02d}_{EVENTS_FILE}.csv"]


def cmd_highd_generate(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if not args.out.strip():
        raise InputError("--out: empty folder name")
    numbers = list(range(1, args.recordings + 1))
    for n in numbers:
        for path in _targets(out, n):
            if os.path.lexists(path):
                raise InputError(f"--out {shown(out)}: {path.name} exists; highd generate "
                                 "never overwrites a recording (move it away or choose "
                                 "another folder)")
    created = _missing_folders(out)
    try:
        return _generate(args, out, numbers)
    finally:
        # docs/highd.md promises no partial output: a failed run (or one interrupted) removes
        # the folders it created, left empty (check_writable and the staging make them)
        # (a successful run's folder holds its files, which rmdir leaves alone)
        for folder in created:
            _remove_if_empty(folder)


def _missing_folders(out: Path) -> list[Path]:
    """``out`` and its parents that do not exist yet, innermost first."""
    missing = []
    folder = out.absolute()
    while not os.path.lexists(folder) and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    return missing


def _remove_if_empty(folder: Path) -> None:
    with contextlib.suppress(OSError):
        folder.rmdir()  # (only an empty folder: never anything a run or a user put there)


def _generate(args: argparse.Namespace, out: Path, numbers: list[int]) -> int:
    check_writable(out, "--out")
    settings = Settings(minutes=args.minutes, seed=args.seed, noise=args.noise,
                        flow=args.flow, cut_ins=args.cut_ins)
    summaries: list[dict[str, Any]] = []
    # every file goes to a temporary folder beside its target and all are renamed into place
    # at the end: an interrupted or failed run leaves no partial recording
    with staged() as stage:
        for i, n in enumerate(numbers, 1):
            try:
                rec = generate(settings, n, progress=_progress)
            except ValueError as err:  # (the planted events do not fit)
                raise InputError(f"--minutes: {err}") from None
            tmp = stage.path(_targets(out, n)[0]).parent
            write(tmp, rec)
            for target in _targets(out, n)[1:]:
                stage.path(target)  # (registered for the rename; written above)
            kinds = Counter(e.kind for e in rec.events)
            summaries.append({"recording": n, "rows": rec.rows,
                              "vehicles": int(rec.vehicles["id"].size), "frames": rec.frames,
                              "events": {k: kinds.get(k, 0) for k in KINDS},
                              "dropped": rec.dropped, "seconds": round(rec.seconds, 2)})
            print(f"generated recording {n:02d} ({i}/{len(numbers)}): {rec.rows:,} rows in "
                  f"{rec.seconds:.1f} s", file=sys.stderr)

    def show() -> None:
        for s in summaries:
            events = ", ".join(f"{v} {k}" for k, v in s["events"].items() if v)
            print(f"recording {s['recording']:02d}: {s['vehicles']} vehicles, {s['rows']:,} "
                  f"rows, {s['frames']:,} frames; planted {events or 'nothing'}")
        print(f"written to {shown(out)} (generated traffic, not real data)")

    return respond(args.json, {"out": str(out), "recordings": summaries}, show)


def _progress(message: str) -> None:
    print(message, file=sys.stderr)
