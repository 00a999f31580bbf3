"""Certification: branch and bound over parameter boxes, with certificates a checker re-proves.

``certify(case, model, box, time_limit, min_width)`` partitions the box (display units) into
SAFE boxes (no contact at any sample of the simulation, for every parameter vector inside),
UNSAFE boxes (contact for every parameter vector inside) and UNDECIDED boxes.  Each round sends
a batch of pending boxes, largest first, to the proof kernel (:mod:`verify.prove`: one interval
simulation per batch, outward rounding, exits that are proofs); undecided boxes are bisected
along their widest side relative to the root box's ranges, down to ``min_width`` of each range.

The certificate (:func:`document`) lists every box with its exact float bounds (JSON numbers
round-trip exactly through Python's shortest repr) and its verdict, with the provenance needed
to re-prove it: package version, case, model and its parameters, profile, dt and horizon, and
the proof settings.  :func:`check` re-proves every SAFE and UNSAFE box by itself, one interval
simulation per box and no search, and rejects a certificate made for anything else.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cases import CASES
from cases.base import Case, InputError
from models import MODELS
from models.base import SafetyModel
from verify.falsify import Box, case_box
from verify.prove import SAFE, UNDECIDED, UNSAFE, ProofSettings, prove
from verify.run import model_params, package_version

FORMAT = "cutin-certificate/1"

INITIAL_BOXES = 256
"""The root box is bisected up front into this many boxes (the first rounds would otherwise
simulate a handful of boxes each, for the same fixed cost per step as thousands)."""

ROUND_SECONDS = (2.0, 8.0)
"""Target duration of one round, 1/15 of the time limit within these bounds (s): the batch
size adapts to the measured boxes per second.  Long rounds amortise the interval kernel's
fixed cost per step (about 4 ms of Python per step, whatever the batch size)."""

MIN_BATCH, MAX_BATCH = 256, 65536


@dataclass
class Certificate:
    case: str
    model: str
    model_params: dict[str, Any]
    names: tuple[str, ...]
    units: tuple[str, ...]
    root: Box
    settings: ProofSettings
    boxes: dict[str, np.ndarray]
    """verdict → array (n, 2, d) of [lo, hi] rows (display units)."""
    reasons: dict[str, np.ndarray]
    """verdict → reason code per box (see :data:`verify.prove.REASONS`)."""
    seconds: float
    evaluations: int
    """Box evaluations spent by the search (forked branches counted once per box)."""
    history: list[tuple[float, float, float, int, int, int]] = field(default_factory=list)
    """(seconds, safe volume, unsafe volume, safe boxes, unsafe boxes, undecided boxes incl.
    pending) after every round."""
    min_width: float = 1.0 / 256
    version: str = ""

    def volume(self, verdict: str) -> float:
        """Share of the root box's volume (sides of zero width count as 1)."""
        return float(box_volumes(self.boxes[verdict], self.root).sum())

    def count(self, verdict: str) -> int:
        return int(self.boxes[verdict].shape[0])

    def summary(self) -> dict[str, Any]:
        return {
            "case": self.case,
            "model": self.model,
            "volume": {v: self.volume(v) for v in ("safe", "unsafe", "undecided")},
            "boxes": {v: self.count(v) for v in ("safe", "unsafe", "undecided")},
            "seconds": self.seconds,
            "evaluations": self.evaluations,
        }


def box_volumes(rows: np.ndarray, root: Box) -> np.ndarray:
    span = root.hi - root.lo
    widths = np.where(span > 0, (rows[:, 1, :] - rows[:, 0, :]) / np.where(span > 0, span, 1),
                      1.0)
    return np.prod(widths, axis=1) if rows.shape[0] else np.zeros(0)


def certify_box(case: Case, box: dict[str, tuple[float, float]] | None) -> Box:
    """The box to certify: the case's ``certify`` box (else its first), entries replaced."""
    named = case.boxes.get("certify")
    if named is not None:
        merged = dict(named)
        merged.update(box or {})
        box = merged
    return case_box(case, box)


def make_model(name: str, params: dict[str, Any] | None = None) -> SafetyModel:
    if name not in MODELS:
        raise InputError(f"unknown model {name!r}; expected one of {', '.join(MODELS)}")
    model = MODELS[name]()
    if params:
        p = getattr(model, "params", None)
        if p is None or not dataclasses.is_dataclass(p):
            raise InputError(f"model {name} has no parameters to set")
        model = dataclasses.replace(model, params=dataclasses.replace(p, **params))  # type: ignore[type-var]
    return model


def settings_for(case: Case, dt: float = 0.1) -> ProofSettings:
    freq = 1.0 / dt
    from models.simulate import steps_for

    return ProofSettings(freq=freq, n_steps=steps_for(case.horizon, freq))


# --- workers ------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(case_name: str, model_name: str, params: dict[str, Any],
                 settings: ProofSettings) -> None:
    _WORKER.update(case=CASES[case_name], model=make_model(model_name, params),
                   settings=settings)


def _work(chunk: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    w = _WORKER
    with np.errstate(all="ignore"):
        return prove(w["case"], w["model"], chunk[0], chunk[1], w["settings"])


def _split(lo: np.ndarray, hi: np.ndarray, span: np.ndarray, weight: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Bisects every box along the side with the largest (width / span) × weight: the two
    children (lo, hi, lo, hi) and the axis of each split."""
    score = (hi - lo) / span * weight
    axis = score.argmax(axis=1)
    rows = np.arange(lo.shape[0])
    mid = 0.5 * (lo[rows, axis] + hi[rows, axis])
    lo2, hi1 = lo.copy(), hi.copy()
    hi1[rows, axis] = mid
    lo2[rows, axis] = mid
    return lo, hi1, lo2, hi, axis


def check_settings(time_limit: float, min_width: float, workers: int) -> None:
    if not (time_limit > 0 and np.isfinite(time_limit)):
        raise InputError(f"--time-limit: {time_limit:g} s must be a positive number")
    if not (0 < min_width <= 1):
        raise InputError(f"--min-width: {min_width:g} must be in (0, 1]")
    if workers < 1:
        raise InputError(f"--workers: {workers} must be at least 1")


def certify(
    case: Case,
    model_name: str,
    box: dict[str, tuple[float, float]] | None = None,
    *,
    time_limit: float = 60.0,
    min_width: float = 1.0 / 256,
    workers: int = 1,
    dt: float = 0.1,
    params: dict[str, Any] | None = None,
    progress: Callable[[Certificate, int], None] | None = None,
) -> Certificate:
    """Branch and bound until every box is decided, too small, or ``time_limit`` (s) is up."""
    check_settings(time_limit, min_width, workers)
    model = make_model(model_name, params)
    root = certify_box(case, box)
    settings = settings_for(case, dt)
    span = np.where(root.hi > root.lo, root.hi - root.lo, 1.0)
    varying = root.hi > root.lo
    t0 = time.perf_counter()
    # Which side to bisect: the widest relative to the root, weighted by how often splitting
    # that side has decided a child so far (Laplace-smoothed shares, measured as we go: some
    # parameters matter far more than others, e.g. RSS's speeds more than the lateral speed).
    split_tried = np.zeros(root.dim)
    split_decided = np.zeros(root.dim)
    flat = np.where(varying, span, np.inf)
    pending_lo, pending_hi = root.lo[None, :].copy(), root.hi[None, :].copy()
    pending_axis = np.full(1, -1)
    while pending_lo.shape[0] < INITIAL_BOXES and varying.any():
        a, b, c, d, axis = _split(pending_lo, pending_hi, flat, np.ones(root.dim))
        pending_lo, pending_hi = np.concatenate([a, c]), np.concatenate([b, d])
        pending_axis = np.concatenate([axis, axis])
    done: dict[int, list[np.ndarray]] = {SAFE: [], UNSAFE: [], UNDECIDED: []}
    why: dict[int, list[np.ndarray]] = {SAFE: [], UNSAFE: [], UNDECIDED: []}
    cert = Certificate(case.name, model.name, model_params(model), tuple(root.names),
                       tuple(case.space[k].unit for k in root.names), root, settings,
                       {}, {}, 0.0, 0, min_width=min_width, version=package_version())
    rate = 0.0
    evaluations = 0
    volume = {SAFE: 0.0, UNSAFE: 0.0}
    count = {SAFE: 0, UNSAFE: 0, UNDECIDED: 0}
    pool = None
    if workers > 1:
        ctx = multiprocessing.get_context("fork")
        pool = ctx.Pool(workers, initializer=_init_worker,
                        initargs=(case.name, model.name, params or {}, settings))
    else:
        _init_worker(case.name, model.name, params or {}, settings)
    try:
        while pending_lo.shape[0]:
            elapsed = time.perf_counter() - t0
            remaining = time_limit - elapsed
            if remaining <= 0:
                break
            target = min(float(np.clip(time_limit / 15, *ROUND_SECONDS)), max(remaining, 0.5))
            n = MIN_BATCH if rate == 0 else int(np.clip(rate * target, MIN_BATCH,
                                                        MAX_BATCH * workers))
            lo, hi, axis = pending_lo[:n], pending_hi[:n], pending_axis[:n]
            pending_lo, pending_hi, pending_axis = pending_lo[n:], pending_hi[n:], \
                pending_axis[n:]
            started = time.perf_counter()
            # One chunk per worker: the larger a chunk, the less the kernel's fixed cost per
            # step weighs (measured: 1.3 M box evaluations in 120 s against 0.93 M with three
            # chunks per worker).
            chunks = [(a, b) for a, b in zip(np.array_split(lo, workers),
                                            np.array_split(hi, workers)) if a.shape[0]]
            results = pool.map(_work, chunks) if pool is not None else [_work(c) for c in
                                                                           chunks]
            verdict = np.concatenate([r[0] for r in results])
            reason = np.concatenate([r[1] for r in results])
            rate = lo.shape[0] / max(time.perf_counter() - started, 1e-3)
            evaluations += lo.shape[0]
            for v in (SAFE, UNSAFE):
                sel = verdict == v
                done[v].append(np.stack([lo[sel], hi[sel]], axis=1))
                why[v].append(reason[sel])
            und = verdict == UNDECIDED
            split_tried += np.bincount(axis[axis >= 0], minlength=root.dim)
            split_decided += np.bincount(axis[(axis >= 0) & ~und], minlength=root.dim)
            weight = (split_decided + 1) / (split_tried + 2)
            u_lo, u_hi = lo[und], hi[und]
            small = ((u_hi - u_lo) / span)[:, varying].max(axis=1, initial=0.0) <= min_width
            done[UNDECIDED].append(np.stack([u_lo[small], u_hi[small]], axis=1))
            why[UNDECIDED].append(np.zeros(int(small.sum()), dtype=np.int8))
            if (~small).any():
                a, b, c, d, cut = _split(u_lo[~small], u_hi[~small], flat, weight)
                pending_lo = np.concatenate([pending_lo, a, c])
                pending_hi = np.concatenate([pending_hi, b, d])
                pending_axis = np.concatenate([pending_axis, cut, cut])
            # Running totals for the progress (the box lists are joined once, at the end).
            for v in (SAFE, UNSAFE):
                volume[v] += float(box_volumes(done[v][-1], root).sum())
                count[v] += done[v][-1].shape[0]
            count[UNDECIDED] += int(small.sum())
            cert.seconds, cert.evaluations = time.perf_counter() - t0, evaluations
            cert.history.append((cert.seconds, volume[SAFE], volume[UNSAFE], count[SAFE],
                                 count[UNSAFE], count[UNDECIDED] + pending_lo.shape[0]))
            if progress is not None:
                progress(cert, pending_lo.shape[0])
    finally:
        if pool is not None:
            pool.terminate()
    _fill(cert, done, why, pending_lo, pending_hi, time.perf_counter() - t0, evaluations)
    return cert


def _fill(cert: Certificate, done: dict[int, list[np.ndarray]],
          why: dict[int, list[np.ndarray]], pending_lo: np.ndarray, pending_hi: np.ndarray,
          seconds: float, evaluations: int) -> None:
    d = len(cert.names)
    for v, name in ((SAFE, "safe"), (UNSAFE, "unsafe"), (UNDECIDED, "undecided")):
        parts = [p for p in done[v] if p.shape[0]]
        reasons = [r for r in why[v] if r.shape[0]]
        if v == UNDECIDED and pending_lo.shape[0]:
            parts.append(np.stack([pending_lo, pending_hi], axis=1))
            reasons.append(np.zeros(pending_lo.shape[0], dtype=np.int8))
        cert.boxes[name] = np.concatenate(parts) if parts else np.zeros((0, 2, d))
        cert.reasons[name] = (np.concatenate(reasons) if reasons
                              else np.zeros(0, dtype=np.int8))
    cert.seconds = seconds
    cert.evaluations = evaluations


# --- the certificate file -----------------------------------------------------------------------


def document(cert: Certificate) -> dict[str, Any]:
    """The certificate as JSON-ready data: each box as [[lo...], [hi...]] (exact floats)."""
    from verify.prove import REASONS

    return {
        "format": FORMAT,
        "version": cert.version,
        "case": cert.case,
        "model": cert.model,
        "model_params": cert.model_params,
        "profile": "default",
        "dt": 1.0 / cert.settings.freq,
        "freq": cert.settings.freq,
        "steps": cert.settings.n_steps,
        "horizon": cert.settings.n_steps / cert.settings.freq,
        "settings": dataclasses.asdict(cert.settings),
        "min_width": cert.min_width,
        "parameters": [{"name": n, "unit": u} for n, u in zip(cert.names, cert.units)],
        "root": {"lo": cert.root.lo.tolist(), "hi": cert.root.hi.tolist()},
        "volume": {v: cert.volume(v) for v in ("safe", "unsafe", "undecided")},
        "seconds": cert.seconds,
        "evaluations": cert.evaluations,
        "reasons": list(REASONS),
        "boxes": {v: [[row[0].tolist(), row[1].tolist(), int(r)]
                      for row, r in zip(cert.boxes[v], cert.reasons[v])]
                  for v in ("safe", "unsafe", "undecided")},
    }


def write_certificate(target: Any, cert: Certificate) -> None:
    """The certificate as compact JSON (one box per line; Python's float repr round-trips)."""
    import json

    from verify.io import atomic_path, json_ready

    doc = json_ready(document(cert))
    boxes = doc.pop("boxes")
    head = json.dumps(doc, indent=1)[:-2]  # without the closing brace
    lines = [head + ',\n "boxes": {']
    for i, verdict in enumerate(("safe", "unsafe", "undecided")):
        rows = ",\n".join(json.dumps(r, separators=(",", ":")) for r in boxes[verdict])
        lines.append(f'  "{verdict}": [\n{rows}\n  ]' + ("," if i < 2 else ""))
    lines.append(" }\n}\n")
    with atomic_path(target) as tmp:
        tmp.write_text("\n".join(lines))


@dataclass
class CheckReport:
    ok: bool
    problems: list[str]
    """Why the certificate is rejected (empty when it is accepted)."""
    checked: dict[str, int]
    """Boxes re-proven per verdict."""
    failed: dict[str, list[int]]
    """Indices of the boxes of each verdict that could not be re-proven."""
    volume: dict[str, float]
    seconds: float

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _expect(doc: dict[str, Any], key: str, kind: type | tuple[type, ...]) -> Any:
    if key not in doc:
        raise InputError(f"certificate: missing field {key!r}")
    value = doc[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        raise InputError(f"certificate: field {key!r} has the wrong type")
    return value


def parse(doc: Any) -> tuple[Case, SafetyModel, Box, ProofSettings, dict[str, np.ndarray]]:
    """Validates the structure of a certificate document (malformed → InputError)."""
    if not isinstance(doc, dict):
        raise InputError("certificate: expected a JSON object")
    if doc.get("format") != FORMAT:
        raise InputError(f"certificate: format {doc.get('format')!r} is not {FORMAT!r}")
    case_name = _expect(doc, "case", str)
    if case_name not in CASES:
        raise InputError(f"certificate: unknown case {case_name!r}")
    case = CASES[case_name]
    model_name = _expect(doc, "model", str)
    if model_name not in MODELS:
        raise InputError(f"certificate: unknown model {model_name!r}")
    params = _expect(doc, "model_params", dict)
    try:
        model = make_model(model_name, params) if params else make_model(model_name)
    except TypeError as err:
        raise InputError(f"certificate: model_params: {err}") from None
    names = [p.get("name") if isinstance(p, dict) else None
             for p in _expect(doc, "parameters", list)]
    if names != case.space.names:
        raise InputError(f"certificate: parameters {names} are not case {case_name}'s "
                         f"{case.space.names}")
    root = _expect(doc, "root", dict)
    try:
        lo = np.array(root["lo"], dtype=np.float64)
        hi = np.array(root["hi"], dtype=np.float64)
        raw = _expect(doc, "settings", dict)
        settings = ProofSettings(**raw)  # validates every setting
    except (KeyError, TypeError, ValueError) as err:
        raise InputError(f"certificate: root/settings: {err}") from None
    if lo.shape != (len(names),) or hi.shape != lo.shape or not np.all(lo <= hi):
        raise InputError("certificate: root box malformed")
    for i, p in enumerate(case.space.parameters):
        # Outside the case's space the monotone closed forms (speeds ≥ 0, …) prove nothing.
        if not (p.low <= lo[i] and hi[i] <= p.high):
            raise InputError(f"certificate: root box {p.name}={lo[i]!r}:{hi[i]!r} is outside "
                             f"the case's bounds [{p.low:g}, {p.high:g}] {p.unit}")
    for key, want in (("freq", settings.freq), ("steps", settings.n_steps),
                      ("dt", 1.0 / settings.freq)):
        if doc.get(key) != want:
            raise InputError(f"certificate: {key} {doc.get(key)!r} disagrees with the proof "
                             f"settings ({want!r})")
    boxes_doc = _expect(doc, "boxes", dict)
    boxes: dict[str, np.ndarray] = {}
    for verdict in ("safe", "unsafe", "undecided"):
        rows = boxes_doc.get(verdict)
        if not isinstance(rows, list):
            raise InputError(f"certificate: boxes.{verdict} missing")
        try:
            arr = np.array([[r[0], r[1]] for r in rows], dtype=np.float64).reshape(
                len(rows), 2, len(names))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"certificate: boxes.{verdict}: malformed rows") from None
        if not np.all(np.isfinite(arr)):
            raise InputError(f"certificate: boxes.{verdict}: non-finite bound")
        boxes[verdict] = arr
    return case, model, Box(tuple(names), lo, hi), settings, boxes


def check(doc: dict[str, Any], *, batch: int = 4096) -> CheckReport:
    """Re-proves the certificate; never trusts its verdicts, volumes or reasons."""
    t0 = time.perf_counter()
    case, model, root, settings, boxes = parse(doc)
    problems: list[str] = []
    version = package_version()
    if doc.get("version") != version:
        problems.append(f"version {doc.get('version')!r} is not this package's {version!r}")
    if doc.get("profile") != "default":
        problems.append(f"profile {doc.get('profile')!r}: certificates are made on 'default'")
    current = model_params(MODELS[model.name]())
    for key in sorted(set(current) | set(doc["model_params"])):
        mine, theirs = current.get(key), doc["model_params"].get(key)
        if mine != theirs:
            problems.append(f"model parameter {key}: certificate {theirs!r}, "
                            f"this build {mine!r}")
    expected = settings_for(case, 1.0 / settings.freq)
    if settings.n_steps != expected.n_steps:
        problems.append(f"horizon: {settings.n_steps} steps, the case's is {expected.n_steps}")
    for verdict, arr in boxes.items():
        inside = np.all((arr[:, 0] >= root.lo) & (arr[:, 1] <= root.hi)
                        & (arr[:, 0] <= arr[:, 1]), axis=1)
        if not inside.all():
            problems.append(f"{int((~inside).sum())} {verdict} box(es) outside the root box "
                            f"or with LOW > HIGH")
    volume = {v: float(box_volumes(boxes[v], root).sum()) for v in boxes}
    total = sum(volume.values())
    if abs(total - 1.0) > 1e-9:
        problems.append(f"the boxes cover {total:.12f} of the root box's volume, not 1")
    stated = doc.get("volume", {})
    for v in volume:
        said = stated.get(v) if isinstance(stated, dict) else None
        if not isinstance(said, (int, float)) or abs(float(said) - volume[v]) > 1e-9:
            problems.append(f"stated {v} volume {said!r} is not the boxes' {volume[v]!r}")
    checked: dict[str, int] = {}
    failed: dict[str, list[int]] = {}
    want = {"safe": SAFE, "unsafe": UNSAFE}
    with np.errstate(all="ignore"):
        for verdict, code in want.items():
            arr = boxes[verdict]
            bad: list[int] = []
            for start in range(0, arr.shape[0], batch):
                part = arr[start:start + batch]
                got, _ = prove(case, model, part[:, 0], part[:, 1], settings)
                bad.extend((start + np.flatnonzero(got != code)).tolist())
            checked[verdict] = int(arr.shape[0])
            failed[verdict] = bad
            if bad:
                problems.append(f"{len(bad)} {verdict} box(es) not re-proven (first: "
                                f"#{bad[0]})")
    return CheckReport(ok=not problems, problems=problems, checked=checked, failed=failed,
                       volume=volume, seconds=time.perf_counter() - t0)


# --- soundness spot check -----------------------------------------------------------------------


def simulate_points(case: Case, model: SafetyModel, points: np.ndarray,
                    settings: ProofSettings, chunk: int = 200_000) -> np.ndarray:
    """Numeric contact flag of each parameter point (display units, one row each)."""
    from models.controller import Controller
    from models.ops import NUMPY
    from models.profile import DEFAULT
    from models.simulate import run_world

    out = np.zeros(points.shape[0], dtype=bool)
    for start in range(0, points.shape[0], chunk):
        part = points[start:start + chunk]
        display = {k: part[:, i] for i, k in enumerate(case.space.names)}
        world = case.build(NUMPY, DEFAULT, model, case.space.to_si(display), display,
                           settings.freq, settings.n_steps)
        measures, _ = run_world(world, Controller(model, DEFAULT, settings.freq), DEFAULT)
        out[start:start + chunk] = measures["contact"]
    return out


def sample_in(rows: np.ndarray, n: int, rng: np.random.Generator,
              faces: float = 0.25) -> np.ndarray:
    """``n`` points in the boxes ``rows`` (each box equally likely); a share ``faces`` of them
    on the boxes' faces and corners (each coordinate at LOW or HIGH with probability ½)."""
    pick = rng.integers(0, rows.shape[0], n)
    lo, hi = rows[pick, 0], rows[pick, 1]
    u = rng.uniform(0, 1, lo.shape)
    on_face = rng.uniform(0, 1, n) < faces
    snap = rng.uniform(0, 1, lo.shape) < 0.5
    u = np.where(on_face[:, None] & snap, np.round(u), u)
    return np.where(u >= 1.0, hi, np.where(u <= 0.0, lo, lo + u * (hi - lo)))


def spot_check(cert: Certificate, n_points: int, seed: int = 0,
               boundary_boxes: int = 5000) -> dict[str, Any]:
    """Simulates ``n_points`` numerically inside the SAFE and UNSAFE boxes (half of each
    verdict's share in its smallest ``boundary_boxes`` boxes, the ones along the decision
    boundary): no SAFE point may collide, every UNSAFE point must."""
    case = CASES[cert.case]
    model = make_model(cert.model, cert.model_params)
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"points": 0}
    for verdict, want in (("safe", False), ("unsafe", True)):
        rows = cert.boxes[verdict]
        if rows.shape[0] == 0:
            out[verdict] = {"points": 0, "violations": 0}
            continue
        n = n_points // 2
        size = box_volumes(rows, cert.root)
        small = rows[np.argsort(size, kind="stable")[:boundary_boxes]]
        pts = np.concatenate([sample_in(rows, n - n // 2, rng), sample_in(small, n // 2, rng)])
        contact = simulate_points(case, model, pts, cert.settings)
        bad = contact != want
        out[verdict] = {"points": int(pts.shape[0]), "violations": int(bad.sum()),
                        "first_violation": pts[bad][0].tolist() if bad.any() else None}
        out["points"] += int(pts.shape[0])
    out["sound"] = all(out[v]["violations"] == 0 for v in ("safe", "unsafe"))
    return out
