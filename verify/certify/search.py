"""``certify()``: branch and bound over parameter boxes.

Each round sends a batch of pending boxes, largest first, to the proof kernel
(:mod:`verify.certify.kernel`: one interval simulation per batch, outward rounding, exits that
are proofs), spread over worker processes; undecided boxes are bisected along their widest side
relative to the root box's ranges, down to ``min_width`` of each range.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from cases.base import Case, InputError
from verify import plugins
from verify.api.provenance import model_params, package_version
from verify.box import certify_box
from verify.certify.certificate import MAX_EVALUATIONS, Certificate, box_volumes
from verify.certify.kernel import SAFE, UNDECIDED, UNSAFE, ProofSettings, prove, settings_for
from verify.limits import MAX_CERTIFICATE_BOXES
from verify.pools import start_pool
from verify.registry import get_case, make_model

INITIAL_BOXES = 256
"""The root box is bisected up front into this many boxes (the first rounds would otherwise
simulate a handful of boxes each, for the same fixed cost per step as thousands)."""

ROUND_SECONDS = (2.0, 8.0)
"""Target duration of one round, 1/15 of the time limit within these bounds (s): the batch
size adapts to the measured boxes per second.  Long rounds amortise the interval kernel's
fixed cost per step (the Python overhead of a step, paid whatever the batch size)."""

MIN_BATCH, MAX_BATCH = 256, 65536

BUDGET_GROWTH = 2
"""Under an evaluation budget, round ``k`` sends ``MIN_BATCH · BUDGET_GROWTH**k`` boxes, at
most ``MAX_BATCH``, at most the evaluations left.  The sizes follow from the budget alone, not
from the measured rate or the number of workers, so two runs with the same budget make the
same rounds, hence (a box's verdict depends on the box alone) the same certificate.  Doubling
reaches long rounds, which amortise the kernel's fixed cost per step, within eight rounds."""


def certifiable_model(name: str, flag: str) -> str:
    """``name`` if certification can run it (a rule-based model, or IDM; a plug-in that is a
    rule written with ``ops``), else InputError."""
    try:
        model = make_model(name)
    except InputError as err:
        raise InputError(f"{flag}: {err}") from None
    if plugins.spec_of(model) is not None and (model.direct or model.numeric_only):
        # Certification runs the model under interval arithmetic and its proofs' exits rest
        # on the common reaction: a controller's feedback law has neither.
        raise InputError(f"{flag} {name}: certification needs a rule (models.base.SafetyRule) "
                         "written with ops; this plug-in is "
                         + ("a direct controller" if model.direct else "numeric_only"))
    if model.direct and name != "IDM":
        raise InputError(f"{flag} {name}: its planner cannot run under interval arithmetic; "
                         "certification covers the rule-based models")
    return name


# --- workers ------------------------------------------------------------------------------------

_WORKER: dict[str, Any] = {}


def _init_worker(case_name: str, model_name: str, params: dict[str, Any],
                 settings: ProofSettings) -> None:
    _WORKER.update(case=get_case(case_name), model=make_model(model_name, params),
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


def check_settings(time_limit: float | None, min_width: float, workers: int,
                   max_evaluations: int | None = None) -> None:
    if time_limit is not None and not (time_limit > 0 and np.isfinite(time_limit)):
        raise InputError(f"--time-limit: {time_limit:g} s must be a positive number")
    if max_evaluations is not None and (
            isinstance(max_evaluations, bool) or not isinstance(max_evaluations, int)
            or not 1 <= max_evaluations <= MAX_EVALUATIONS):
        raise InputError(f"--max-evaluations: {max_evaluations!r} must be an integer from 1 "
                         f"to {MAX_EVALUATIONS:,}")
    if not (0 < min_width <= 1):
        raise InputError(f"--min-width: {min_width:g} must be in (0, 1]")
    if workers < 1:
        raise InputError(f"--workers: {workers} must be at least 1")


def certify(
    case: Case,
    model_name: str,
    box: dict[str, tuple[float, float]] | None = None,
    *,
    time_limit: float | None = None,
    max_evaluations: int | None = None,
    min_width: float = 1.0 / 256,
    workers: int = 1,
    dt: float = 0.1,
    params: dict[str, Any] | None = None,
    progress: Callable[[Certificate, int], None] | None = None,
) -> Certificate:
    """Branch and bound until every box is decided, too small, ``time_limit`` (s) is up or
    ``max_evaluations`` box evaluations are spent, whichever comes first.

    Without either limit the time limit is 60 s.  Under ``max_evaluations`` the rounds follow
    a fixed schedule (:data:`BUDGET_GROWTH`) and the run is deterministic whenever the budget
    (not a time limit given with it) ends it: the same boxes, verdicts and counts for any
    number of workers.  Without it the rounds adapt to the measured rate.
    """
    if time_limit is None and max_evaluations is None:
        time_limit = 60.0
    check_settings(time_limit, min_width, workers, max_evaluations)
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
                       {}, {}, 0.0, 0, min_width=min_width, version=package_version(),
                       plugin=plugins.evidence(model).get("plugin"),
                       max_evaluations=max_evaluations)
    rate = 0.0
    evaluations = 0
    volume = {SAFE: 0.0, UNSAFE: 0.0}
    count = {SAFE: 0, UNSAFE: 0, UNDECIDED: 0}
    pool = None
    if workers > 1:
        pool = start_pool(workers, _init_worker,
                          (case.name, cert.model_spec, params or {}, settings))
    else:
        _init_worker(case.name, cert.model_spec, params or {}, settings)
    rounds = 0
    try:
        while pending_lo.shape[0]:
            if max_evaluations is not None and evaluations >= max_evaluations:
                break
            remaining = math.inf
            if time_limit is not None:
                remaining = time_limit - (time.perf_counter() - t0)
                if remaining <= 0:
                    break
            if max_evaluations is not None:
                n = min(MIN_BATCH * BUDGET_GROWTH ** min(rounds, 16), MAX_BATCH,
                        max_evaluations - evaluations)
            else:
                assert time_limit is not None
                target = min(float(np.clip(time_limit / 15, *ROUND_SECONDS)),
                             max(remaining, 0.5))
                n = MIN_BATCH if rate == 0 else int(np.clip(rate * target, MIN_BATCH,
                                                            MAX_BATCH * workers))
            # A round of n boxes adds at most n (each splits in two): the certificate stays
            # within what check-certificate reads.
            n = min(n, MAX_CERTIFICATE_BOXES - sum(count.values()) - pending_lo.shape[0])
            if n <= 0:
                break
            rounds += 1
            lo, hi, axis = pending_lo[:n], pending_hi[:n], pending_axis[:n]
            pending_lo, pending_hi, pending_axis = pending_lo[n:], pending_hi[n:], \
                pending_axis[n:]
            started = time.perf_counter()
            # One chunk per worker: the kernel's fixed cost per step is paid once per chunk,
            # so it weighs less in larger chunks than in several small ones per worker.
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
