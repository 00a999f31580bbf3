"""``cutin highd extract`` and ``cutin highd score``: the cut-ins of highD-format recordings,
and their score against a generated recording's planted labels (docs/highd.md)."""

from __future__ import annotations

import argparse
import sys
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict
from typing import Any

from cases import InputError
from cases.recorded import RecordedEvent
from verify.cli.common import file_name, finish, respond
from verify.highd.extract import REASONS, Extraction, extract
from verify.highd.reader import Recording, read_recording, recordings_in
from verify.report.files import check_file_target


def add_parsers(hsub: Any, recording_list: Any) -> None:
    e = hsub.add_parser("extract", help="find the cut-ins of recordings and their cut_in "
                                        "parameters")
    e.add_argument("dir", help="folder holding the recordings' NN_*.csv files")
    e.add_argument("--recordings", type=recording_list,
                   help="recording numbers, e.g. 01,02 (default every one in DIR)")
    e.add_argument("--out", help="write the events with their tracks to this Parquet file")
    finish(e, cmd_highd_extract)
    s = hsub.add_parser("score", help="extracted cut-ins against the planted labels "
                                      "(NN_plantedEvents.csv) of generated recordings")
    s.add_argument("dir", help="folder holding the recordings and their labels")
    s.add_argument("--recordings", type=recording_list,
                   help="recording numbers (default every one in DIR with a labels file)")
    finish(s, cmd_highd_score)


def _numbers(folder: str, given: list[int] | None) -> list[int]:
    numbers = given if given is not None else recordings_in(folder)
    if not numbers:
        raise InputError(f"{folder}: no NN_recordingMeta.csv in the folder")
    return numbers


def event_row(e: RecordedEvent) -> dict[str, Any]:
    """An event's scalar fields and the extent of its tracks, for JSON."""
    return {"recording": e.recording, "cut_in_id": e.cut_in_id, "follower_id": e.follower_id,
            "frame": e.frame, "v_ego": e.v_ego, "v_cut": e.v_cut, "dx0": e.dx0,
            "v_lat": e.v_lat, "frame_rate": e.frame_rate, "direction": e.direction,
            "lane_from": e.lane_from, "lane_to": e.lane_to, "side": e.side,
            "vehicles": 2 + len(e.others), "t_first": float(e.follower.t[0]),
            "t_last": float(e.follower.t[-1])}


def _n(count: int, what: str) -> str:
    return f"{count:,} {what}{'' if count == 1 else 's'}"


def _summary(number: int, rows: int, x: Extraction) -> dict[str, Any]:
    why = Counter(r.reason for r in x.rejected)
    return {"recording": number, "rows": rows, "lane_changes": x.lane_changes,
            "events": len(x.events), "rejected": {r: why[r] for r in REASONS if why[r]}}


def _extract_all(folder: str, numbers: list[int],
                 check: Callable[[int, Recording], None] | None = None
                 ) -> list[tuple[int, int, float, Extraction]]:
    """Each recording read and extracted (``check``: called with each recording first)."""
    out = []
    for i, n in enumerate(numbers, 1):
        rec = read_recording(folder, n)
        if check is not None:
            check(n, rec)
        x = extract(rec)
        out.append((n, rec.rows, rec.meta.frame_rate, x))
        del rec
        if len(numbers) > 1:
            print(f"extracted recording {n:02d} ({i}/{len(numbers)}): "
                  f"{_n(len(x.events), 'cut-in')}", file=sys.stderr)
    return out


def cmd_highd_extract(args: argparse.Namespace) -> int:
    target = None
    if args.out is not None:
        target = file_name(args.out, "--out")
        check_file_target(target, "--out")
    done = _extract_all(args.dir, _numbers(args.dir, args.recordings))
    events = [e for _, _, _, x in done for e in x.events]
    if target is not None:
        from verify.highd.events import write_events

        write_events(target, events)
    payload: dict[str, Any] = {"recordings": [_summary(n, rows, x) for n, rows, _, x in done],
               "events": [event_row(e) for e in events],
               "out": None if target is None else str(target)}

    def show() -> None:
        for s in payload["recordings"]:
            why = "; ".join(f"{v} {k}" for k, v in s["rejected"].items())
            print(f"recording {s['recording']:02d}: {_n(s['lane_changes'], 'lane change')}, "
                  f"{_n(s['events'], 'cut-in')}" + (f" (not cut-ins: {why})" if why else ""))
        if events:
            print("rec  cut-in follower  frame   v_ego   v_cut    dx0  v_lat")
        for e in events:
            print(f"{e.recording:3d} {e.cut_in_id:7d} {e.follower_id:8d} {e.frame:6d} "
                  f"{e.v_ego:7.1f} {e.v_cut:7.1f} {e.dx0:6.1f} {e.v_lat:6.2f}")
        if target is not None:
            print(f"wrote {len(events)} events to {target}")

    return respond(args.json, payload, show)


def cmd_highd_score(args: argparse.Namespace) -> int:
    from verify.highd.score import check_labels, labels_path, read_labels, score

    folder = args.dir
    if args.recordings is None:
        numbers = [n for n in _numbers(folder, None) if labels_path(folder, n).is_file()]
        if not numbers:
            raise InputError(f"{folder}: no NN_plantedEvents.csv in the folder")
    else:
        numbers = args.recordings
    labels = {n: read_labels(labels_path(folder, n)) for n in numbers}
    out = []

    def check(n: int, rec: Recording) -> None:
        check_labels(labels_path(folder, n), labels[n], rec.vehicles)

    for n, _, rate, x in _extract_all(folder, numbers, check):
        found = asdict(score(x.events, labels[n], rate))
        for m in found["missed"]:  # why the extractor passed it over
            m["reason"] = next((r.reason for r in x.rejected if r.vehicle_id == m["vehicle_id"]
                                and abs(r.frame - m["frame"]) <= 10 * rate), None)
        out.append({"recording": n, **found})
    total = _total(out)

    def show() -> None:
        for s in [*out, {"recording": None, **total}] if len(out) > 1 else out:
            name = "all" if s["recording"] is None else f"{s['recording']:02d}"
            err = s["errors"]
            print(f"recording {name}: {s['matched']} of {s['planted']} planted cut-ins found, "
                  f"{s['extracted']} extracted: precision {s['precision']:.1%}, recall "
                  f"{s['recall']:.1%}; {s['within']} within 1 km/h, 1 m, 0.05 m/s; "
                  f"largest errors v_ego {err['v_ego']['max_abs']:.2f} "
                  f"km/h, v_cut {err['v_cut']['max_abs']:.2f} km/h, dx0 "
                  f"{err['dx0']['max_abs']:.2f} m, v_lat {err['v_lat']['max_abs']:.3f} m/s")

    return respond(args.json, {"recordings": out, "total": total}, show)


def _total(scores: list[dict[str, Any]]) -> dict[str, Any]:
    planted = sum(s["planted"] for s in scores)
    extracted = sum(s["extracted"] for s in scores)
    matched = sum(s["matched"] for s in scores)
    within = sum(s["within"] for s in scores)
    names = ("v_ego", "v_cut", "dx0", "v_lat")
    errors = {}
    for k in names:
        weight = sum(s["matched"] for s in scores)
        mean = (sum(s["errors"][k]["mean_abs"] * s["matched"] for s in scores) / weight
                if weight else 0.0)
        errors[k] = {"max_abs": max((s["errors"][k]["max_abs"] for s in scores), default=0.0),
                     "mean_abs": mean}
    return {"planted": planted, "extracted": extracted, "matched": matched, "within": within,
            "precision": matched / extracted if extracted else 1.0,
            "recall": matched / planted if planted else 1.0, "errors": errors}
