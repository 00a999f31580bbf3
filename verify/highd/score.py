"""Extracted cut-ins scored against a generated recording's planted labels (docs/highd.md,
"Scoring").

A generated recording ``NN`` comes with ``NN_plantedEvents.csv``: one row per planted event,
columns ``kind`` (``KINDS``), ``vehicle_id``, ``follower_id``, ``frame`` (the reference
instant under ``verify.highd.instant``'s rule), ``v_ego``, ``v_cut`` (km/h), ``dx0`` (m) and
``v_lat`` (m/s): the noise-free truth, 0 for the kinds other than ``cut_in``.

An extracted event matches a planted cut-in when it names the same cut-in vehicle and follower
and its frame is within ``FRAME_TOLERANCE`` of the planted one; each planted cut-in matches at
most one event.  Precision is the share of extracted events that match, recall the share of
planted cut-ins that are matched (1 where there is nothing to share: no event, no cut-in);
parameter errors are the matched events' extracted minus planted values.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cases.errors import InputError
from cases.recorded import RecordedEvent
from verify.highd.reader import cell_float
from verify.inputs import read_bounded, shown
from verify.limits import MAX_SMALL_FILE_BYTES

KINDS = ("cut_in", "lane_change_empty", "cut_out", "flicker", "enter_mid", "leave_mid")
COLUMNS = ("kind", "vehicle_id", "follower_id", "frame", "v_ego", "v_cut", "dx0", "v_lat")
PARAMETERS = ("v_ego", "v_cut", "dx0", "v_lat")

FRAME_TOLERANCE = 1.0
"""s: how far an extracted event's reference instant may lie from the planted one.  Noise on
the lateral speed moves it by a frame or two in a brisk lane change and by up to half a second
in a slow one (a flat bell: 0.6 m/s peak over 12 s); the match is about identity, the
parameters' errors are reported apart, and the same pair's next cut-in is far more than a
second away (both lanes stable for MIN_STABLE around each)."""

TOLERANCES = {"v_ego": 1.0, "v_cut": 1.0, "dx0": 1.0, "v_lat": 0.05}
"""km/h, km/h, m, m/s: the issue's bounds on a matched event's parameter errors."""

MAX_ID = 2**31 - 1


@dataclass(frozen=True)
class Planted:
    kind: str
    vehicle_id: int
    follower_id: int
    """0 where the kind has none."""
    frame: int
    v_ego: float
    v_cut: float
    dx0: float
    v_lat: float


def labels_path(folder: str | Path, number: int) -> Path:
    return Path(folder) / f"{number:02d}_plantedEvents.csv"


def read_labels(path: str | Path) -> list[Planted]:
    """Reads and validates a labels file; an InputError names the file, row and column."""
    p = Path(path)
    data = read_bounded(p, MAX_SMALL_FILE_BYTES)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError:
        raise InputError(f"{shown(p)}: not a UTF-8 text file") from None
    rows = [r for r in csv.reader(io.StringIO(text)) if r]
    if not rows:
        raise InputError(f"{shown(p)}: empty, a header row is due")
    header = [h.strip() for h in rows[0]]
    for name in COLUMNS:
        if name not in header:
            raise InputError(f"{shown(p)}: column {name!r} missing")
    for name in header:
        if name not in COLUMNS:
            raise InputError(f"{shown(p)}: column {name!r} unexpected (a labels file has "
                             f"{', '.join(COLUMNS)})")
    if len(set(header)) != len(header):
        raise InputError(f"{shown(p)}: a column appears twice")
    where = {h: i for i, h in enumerate(header)}
    out = []
    seen: dict[tuple[str, int, int, int], int] = {}
    for n, r in enumerate(rows[1:], 1):
        if len(r) != len(header):
            raise InputError(f"{shown(p)}: row {n}: {len(r)} fields, the header has "
                             f"{len(header)}")
        label = _planted(p, n, {k: r[where[k]].strip() for k in COLUMNS})
        # a label twice would be read as one more planted event (recall's denominator)
        key = (label.kind, label.vehicle_id, label.follower_id, label.frame)
        if key in seen:
            raise InputError(f"{shown(p)}: row {n}, column 'frame': the same label (kind, "
                             f"vehicle_id, follower_id, frame) as row {seen[key]}")
        seen[key] = n
        out.append(label)
    return out


def check_labels(path: str | Path, labels: Sequence[Planted], vehicles: dict[str, Any]) -> None:
    """Checks ``labels`` (read from ``path``) against their recording's ``vehicles``
    (``Recording.vehicles``: ``id`` ascending, ``initialFrame``, ``finalFrame``): every id is a
    vehicle of the recording and every frame one of its vehicle's frames."""
    p = Path(path)
    where = {int(v): i for i, v in enumerate(vehicles["id"])}
    for n, label in enumerate(labels, 1):
        for column in ("vehicle_id", "follower_id"):
            vid = getattr(label, column)
            if vid and vid not in where:
                raise InputError(f"{shown(p)}: row {n}, column {column!r}: vehicle {vid} is "
                                 "not in the recording")
        # an enter_mid's manoeuvre starts before its vehicle is recorded (docs/highd.md);
        # a cut-in's follower is recorded at the reference instant too
        whose = [label.vehicle_id] + ([label.follower_id] if label.kind == "cut_in" else [])
        for vid in whose:
            i = where[vid]
            first = 0 if label.kind == "enter_mid" else int(vehicles["initialFrame"][i])
            last = int(vehicles["finalFrame"][i])
            if not first <= label.frame <= last:
                raise InputError(f"{shown(p)}: row {n}, column 'frame': {label.frame} outside "
                                 f"vehicle {vid}'s frames {first} .. {last}")


def _int(path: Path, row: int, column: str, text: str, low: int) -> int:
    if not text.isdigit() or not low <= int(text) <= MAX_ID:
        raise InputError(f"{shown(path)}: row {row}, column {column!r}: {text!r}, an integer "
                         f"from {low} to {MAX_ID:,} is due")
    return int(text)


def _planted(path: Path, row: int, cells: dict[str, str]) -> Planted:
    from cases.cut_in import SPACE

    kind = cells["kind"]
    if kind not in KINDS:
        raise InputError(f"{shown(path)}: row {row}, column 'kind': {kind!r}, one of "
                         f"{', '.join(KINDS)} is due")
    cut_in = kind == "cut_in"
    values = {k: cell_float(path, row, k, cells[k]) for k in PARAMETERS}
    if cut_in:
        for prm in SPACE.parameters:
            if not prm.low <= values[prm.name] <= prm.high:
                raise InputError(f"{shown(path)}: row {row}, column {prm.name!r}: "
                                 f"{values[prm.name]:g} outside the cut_in case's bounds "
                                 f"[{prm.low:g}, {prm.high:g}] {prm.unit}")
    follower = _int(path, row, "follower_id", cells["follower_id"], 1 if cut_in else 0)
    vehicle = _int(path, row, "vehicle_id", cells["vehicle_id"], 1)
    if follower == vehicle:
        raise InputError(f"{shown(path)}: row {row}, column 'follower_id': the vehicle itself")
    return Planted(kind, vehicle, follower, _int(path, row, "frame", cells["frame"], 0),
                   **values)


@dataclass(frozen=True)
class Score:
    planted: int
    """planted cut-ins."""
    extracted: int
    matched: int
    within: int
    """matched events whose every parameter is within ``TOLERANCES`` of the planted value."""
    precision: float
    recall: float
    errors: dict[str, dict[str, float]]
    """per parameter: ``max_abs`` and ``mean_abs`` of extracted minus planted (matched
    events; 0 when none matched)."""
    false_positives: list[dict[str, Any]]
    """unmatched events: ids, frame and the kind of a planted label of the same vehicle near
    that frame (``None``: no label)."""
    missed: list[dict[str, Any]]
    """unmatched planted cut-ins."""
    worst: dict[str, dict[str, Any]]
    """per parameter, the matched event of its largest error (ids, frame, both values)."""


def score(events: Sequence[RecordedEvent], labels: Sequence[Planted],
          frame_rate: float) -> Score:
    """``events`` of one recording against its ``labels`` (see the module's docstring)."""
    tol = max(1, round(FRAME_TOLERANCE * frame_rate))
    cut_ins = [p for p in labels if p.kind == "cut_in"]
    free = list(range(len(cut_ins)))
    pairs: list[tuple[RecordedEvent, Planted]] = []
    unmatched: list[RecordedEvent] = []
    for e in sorted(events, key=lambda e: e.frame):
        near = [i for i in free if cut_ins[i].vehicle_id == e.cut_in_id
                and cut_ins[i].follower_id == e.follower_id
                and abs(cut_ins[i].frame - e.frame) <= tol]
        if near:
            best = min(near, key=lambda i: abs(cut_ins[i].frame - e.frame))
            free.remove(best)
            pairs.append((e, cut_ins[best]))
        else:
            unmatched.append(e)
    errors, worst = _errors(pairs)
    n_ev, n_pl = len(events), len(cut_ins)
    return Score(
        planted=n_pl, extracted=n_ev, matched=len(pairs),
        within=sum(all(abs(getattr(e, k) - getattr(p, k)) <= tol for k, tol in TOLERANCES.items())
                   for e, p in pairs),
        precision=len(pairs) / n_ev if n_ev else 1.0,
        recall=len(pairs) / n_pl if n_pl else 1.0, errors=errors,
        false_positives=[{"cut_in_id": e.cut_in_id, "follower_id": e.follower_id,
                          "frame": e.frame, "label": _label_near(labels, e, 10 * tol)}
                         for e in unmatched],
        missed=[{"vehicle_id": cut_ins[i].vehicle_id, "follower_id": cut_ins[i].follower_id,
                 "frame": cut_ins[i].frame} for i in free],
        worst=worst)


def _errors(pairs: list[tuple[RecordedEvent, Planted]]
            ) -> tuple[dict[str, dict[str, float]], dict[str, dict[str, Any]]]:
    errors: dict[str, dict[str, float]] = {}
    worst: dict[str, dict[str, Any]] = {}
    for name in PARAMETERS:
        diffs = [getattr(e, name) - getattr(p, name) for e, p in pairs]
        absolute = [abs(d) for d in diffs]
        errors[name] = {"max_abs": max(absolute, default=0.0),
                        "mean_abs": sum(absolute) / len(absolute) if absolute else 0.0}
        if pairs:
            e, p = pairs[max(range(len(pairs)), key=lambda i: absolute[i])]
            worst[name] = {"cut_in_id": e.cut_in_id, "follower_id": e.follower_id,
                           "frame": e.frame, "planted_frame": p.frame,
                           "extracted": getattr(e, name), "planted": getattr(p, name)}
    return errors, worst


def _label_near(labels: Sequence[Planted], e: RecordedEvent, frames: int) -> str | None:
    for p in labels:
        if p.vehicle_id == e.cut_in_id and abs(p.frame - e.frame) <= frames:
            return p.kind
    return None
