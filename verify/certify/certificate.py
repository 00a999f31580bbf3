"""The certificate of a certification run, its file, and the checker that re-proves it.

A certification partitions a box (display units) into SAFE boxes (no contact at any sample of
the simulation, for every parameter vector inside), UNSAFE boxes (contact for every parameter
vector inside) and UNDECIDED boxes.  The certificate (:func:`document`) lists every box with
its exact float bounds (JSON numbers round-trip exactly through Python's shortest repr) and its
verdict, with the provenance needed to re-prove it: package version, case, model and its
parameters, profile, dt and horizon, and the proof settings, and a digest of its content.
:func:`check` trusts none of it: it reads every field with its type
(:mod:`verify.certify.schema`), verifies that the boxes tile the root box exactly
(:mod:`verify.certify.tiling`), computes every volume, re-proves every SAFE and UNSAFE box by
itself (one interval simulation per box, no search) and rejects a certificate made for anything
else.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from verify.api.provenance import package_version
from verify.box import Box
from verify.certify.kernel import REASONS, SAFE, UNSAFE, ProofSettings, prove, settings_for
from verify.certify.schema import FORMAT, VERDICTS, Parsed, content_digest, parse
from verify.certify.tiling import Tiling, check_tiling
from verify.limits import MAX_EVALUATIONS
from verify.report.files import atomic_path, json_ready

__all__ = ["FORMAT", "MAX_EVALUATIONS", "Certificate", "CheckReport", "box_volumes", "check",
           "document", "parse", "write_certificate"]

VOLUME_TOLERANCE = 1e-12
"""Absolute tolerance between a stated volume share and the one the checker computes.  Both
sum per-box shares (products of d quotients, each within (2d + 1)·2⁻⁵³ relative of the exact
share): the checker with ``math.fsum``, the writer with numpy's pairwise sum, whose error is
below log2(n)·2⁻⁵³ of the total (about 2.5e-15 for 10⁷ boxes).  1e-12 is far above both, and
far below the share of any box a search makes (1/256⁴ ≈ 2.3e-10 at the default minimum width
in 4 dimensions), so a stated volume that leaves out, or adds, a single box is caught.  The
cover itself is checked exactly (:mod:`verify.certify.tiling`), not through the volumes."""

SAFE_REASONS = frozenset({"clear", "receding", "invariant", "passed"})
UNSAFE_REASONS = frozenset({"contact", "crossing"})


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
    """verdict → reason code per box (see :data:`verify.certify.kernel.REASONS`)."""
    seconds: float
    evaluations: int
    """Box evaluations spent by the search (forked branches counted once per box)."""
    history: list[tuple[float, float, float, int, int, int]] = field(default_factory=list)
    """(seconds, safe volume, unsafe volume, safe boxes, unsafe boxes, undecided boxes incl.
    pending) after every round."""
    min_width: float = 1.0 / 256
    version: str = ""
    max_evaluations: int | None = None
    """The search's evaluation budget, if it ran under one (the document then records it)."""
    plugin: dict[str, Any] | None = None
    """The plug-in's record (:func:`verify.plugins.record`); None for a built-in model."""

    @property
    def model_spec(self) -> str:
        """What makes the model again: a plug-in's spec, else the built-in model's name."""
        return self.model if self.plugin is None else str(self.plugin["spec"])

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


def document(cert: Certificate) -> dict[str, Any]:
    """The certificate as JSON-ready data: each box as [[lo...], [hi...], reason] (exact
    floats), with the digest of its content (:func:`verify.certify.schema.content_digest`).

    ``max_evaluations`` is there only when the search ran under a budget."""
    doc: dict[str, Any] = {
        "format": FORMAT,
        "version": cert.version,
        "case": cert.case,
        "model": cert.model,
        "model_params": cert.model_params,
        **({"plugin": cert.plugin} if cert.plugin is not None else {}),
        "profile": "default",
        "dt": 1.0 / cert.settings.freq,
        "freq": cert.settings.freq,
        "steps": cert.settings.n_steps,
        "horizon": cert.settings.n_steps / cert.settings.freq,
        "settings": dataclasses.asdict(cert.settings),
        "min_width": cert.min_width,
        "parameters": [{"name": n, "unit": u} for n, u in zip(cert.names, cert.units)],
        "root": {"lo": cert.root.lo.tolist(), "hi": cert.root.hi.tolist()},
        "volume": {v: cert.volume(v) for v in VERDICTS},
        "seconds": cert.seconds,
        "evaluations": cert.evaluations,
        "reasons": list(REASONS),
    }
    if cert.max_evaluations is not None:
        doc["max_evaluations"] = cert.max_evaluations
    doc = json_ready(doc)
    doc["sha256"] = content_digest(doc, cert.boxes, cert.reasons)
    doc["boxes"] = {v: [[row[0].tolist(), row[1].tolist(), int(r)]
                        for row, r in zip(cert.boxes[v], cert.reasons[v])]
                    for v in VERDICTS}
    return doc


def write_certificate(target: Path, cert: Certificate) -> None:
    """The certificate as compact JSON (one box per line; Python's float repr round-trips)."""
    doc = document(cert)
    boxes = doc.pop("boxes")
    head = json.dumps(doc, indent=1)[:-2]  # without the closing brace
    lines = [head + ',\n "boxes": {']
    for i, verdict in enumerate(VERDICTS):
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
    """Each verdict's share of the root box's volume, computed from the boxes (fsum)."""
    seconds: float
    tiling: bool = False
    """The boxes tile the root box exactly."""
    sha256: str = ""
    """The digest of the content as read (the file's own, when they match)."""

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def check(doc: Any, *, batch: int = 4096, plugin: str | None = None) -> CheckReport:
    """Re-proves the certificate; trusts none of its verdicts, volumes, reasons or digest.
    A document that cannot be used raises InputError (:func:`verify.certify.schema.parse`);
    one that does not verify gives a report with every problem found.
    ``plugin``: as :func:`parse`'s."""
    t0 = time.perf_counter()
    cert = parse(doc, plugin)
    problems, blocked = _provenance_problems(doc, cert)
    digest = content_digest(doc, cert.boxes, cert.reasons)
    if digest != doc["sha256"]:
        problems.append("the content does not match its digest (edited since it was written): "
                        f"sha256 {digest[:16]}..., the file states {str(doc['sha256'])[:16]}...")
    tiling, labels = _tiling(cert)
    problems += _cover_problems(cert, tiling, labels)
    volume = {v: math.fsum(box_volumes(cert.boxes[v], cert.root).tolist()) for v in VERDICTS}
    for v in VERDICTS:
        said = doc["volume"][v]
        if abs(said - volume[v]) > VOLUME_TOLERANCE:
            problems.append(f"stated {v} volume {said!r} is not the boxes' {volume[v]!r} "
                            f"(tolerance {VOLUME_TOLERANCE:g})")
    problems += _reason_problems(cert)
    decided = cert.boxes["safe"].shape[0] + cert.boxes["unsafe"].shape[0]
    if doc["evaluations"] < decided:
        problems.append(f"evaluations {doc['evaluations']:,} are fewer than the {decided:,} "
                        "decided boxes (each was evaluated)")
    checked: dict[str, int] = {"safe": 0, "unsafe": 0}
    failed: dict[str, list[int]] = {"safe": [], "unsafe": []}
    if blocked:
        problems.append("SAFE and UNSAFE boxes not re-proven: the certificate is for another "
                        "model or horizon (above)")
    else:
        invalid = set(np.concatenate([tiling.outside, tiling.flat]).tolist())
        checked, failed, unproven = _reprove(cert, labels, invalid, batch)
        problems += unproven
    return CheckReport(ok=not problems, problems=problems, checked=checked, failed=failed,
                       volume=volume, seconds=time.perf_counter() - t0, tiling=tiling.exact,
                       sha256=digest)


def _provenance_problems(doc: dict[str, Any], cert: Parsed) -> tuple[list[str], bool]:
    """What the certificate was made for, where it is not what this build checks; and whether
    its boxes were proven for another model or horizon (then they are not re-proven: the
    verdict is known, and another horizon can mean a far longer simulation)."""
    problems: list[str] = []
    version = package_version()
    if doc["version"] != version:
        problems.append(f"version {doc['version']!r} is not this package's {version!r}")
    if doc["profile"] != "default":
        problems.append(f"profile {doc['profile']!r}: certificates are made on 'default'")
    for key in cert.current_params:
        mine, theirs = cert.current_params[key], cert.params[key]
        if mine != theirs:
            problems.append(f"model parameter {key}: certificate {theirs!r}, "
                            f"this build {mine!r}")
    expected = settings_for(cert.case, 1.0 / cert.settings.freq)
    if cert.settings.n_steps != expected.n_steps:
        problems.append(f"horizon: {cert.settings.n_steps} steps, the case's is "
                        f"{expected.n_steps}")
    blocked = any(p.startswith(("model parameter", "horizon")) for p in problems)
    return problems, blocked


class _Labels:
    """A box's name (``safe #3``) by its row among every verdict's boxes, in VERDICTS order."""

    def __init__(self, cert: Parsed) -> None:
        self.ends = np.cumsum([cert.boxes[v].shape[0] for v in VERDICTS])

    def __getitem__(self, row: int) -> str:
        k = int(np.searchsorted(self.ends, row, side="right"))
        return f"{VERDICTS[k]} #{row - (int(self.ends[k - 1]) if k else 0)}"


def _tiling(cert: Parsed) -> tuple[Tiling, _Labels]:
    """The tiling check over every box, and the boxes' names."""
    rows = np.concatenate([cert.boxes[v] for v in VERDICTS])
    return check_tiling(rows[:, 0], rows[:, 1], cert.root.lo, cert.root.hi), _Labels(cert)


def _cover_problems(cert: Parsed, tiling: Tiling, labels: _Labels) -> list[str]:
    rows = np.concatenate([cert.boxes[v] for v in VERDICTS])
    names = cert.root.names
    units = [cert.case.space[n].unit for n in names]

    def box(i: int) -> str:
        return f"{labels[i]} " + ", ".join(
            f"{n}={a!r}:{b!r}" for n, a, b in zip(names, rows[i, 0].tolist(),
                                                  rows[i, 1].tolist()))

    problems = []
    for found, what in ((tiling.outside, "not inside the root box"),
                        (tiling.flat, "of zero width in a parameter the root box spans "
                                      "(zero volume proves nothing)")):
        if found.size:
            problems.append(f"{found.size:,} box(es) {what} (first: {box(int(found[0]))})")
    if tiling.duplicates.size:
        first, again = tiling.duplicates[0]
        problems.append(f"{tiling.duplicates.shape[0]:,} duplicated box(es) (first: "
                        f"{labels[int(again)]} is {labels[int(first)]} again)")
    if tiling.corner is not None:
        valid = np.setdiff1d(np.arange(rows.shape[0]),
                             np.concatenate([tiling.outside, tiling.flat]))
        covered = math.fsum(box_volumes(rows[valid], cert.root).tolist())
        how = ("overlap" if covered > 1 + VOLUME_TOLERANCE else
               "leave a gap" if covered < 1 - VOLUME_TOLERANCE else
               "overlap in places and leave gaps in others")
        problems.append(f"the boxes do not tile the root box: they {how} (the boxes inside it "
                        f"cover {covered!r} of its volume, not 1)")
        at = ", ".join(f"{n}={x:.10g} {u}" for n, x, u in zip(names, tiling.corner, units))
        meet = ", ".join(labels[int(i)] for i in tiling.at_corner[:4])
        more = ", ..." if tiling.at_corner.size > 4 else ""
        problems.append(f"first corner where the boxes' corners do not cancel: {at} (net "
                        f"{tiling.weight:+d}; boxes with that corner: {meet or 'none'}{more})")
    return problems


def _reason_problems(cert: Parsed) -> list[str]:
    problems = []
    for verdict, allowed in (("safe", SAFE_REASONS), ("unsafe", UNSAFE_REASONS),
                             ("undecided", frozenset({"none"}))):
        codes = cert.reasons[verdict]
        wrong = np.flatnonzero(~np.isin(codes, [REASONS.index(r) for r in allowed]))
        if wrong.size:
            problems.append(f"{wrong.size:,} {verdict} box(es) with a reason that is no "
                            f"{verdict.upper()} one's (first: #{wrong[0]}, "
                            f"{REASONS[codes[wrong[0]]]!r})")
    return problems


def _reprove(cert: Parsed, labels: _Labels, invalid: set[int], batch: int
             ) -> tuple[dict[str, int], dict[str, list[int]], list[str]]:
    """Re-proves every SAFE and UNSAFE box that lies in the root box (the others are
    problems already, and outside the root box a proof may not even be sound)."""
    checked: dict[str, int] = {}
    failed: dict[str, list[int]] = {}
    problems = []
    offset = {"safe": 0, "unsafe": cert.boxes["safe"].shape[0]}
    with np.errstate(all="ignore"):
        for verdict, code in (("safe", SAFE), ("unsafe", UNSAFE)):
            arr = cert.boxes[verdict]
            mine = np.array(sorted(i - offset[verdict] for i in invalid
                                   if 0 <= i - offset[verdict] < arr.shape[0]), dtype=np.int64)
            rows = np.setdiff1d(np.arange(arr.shape[0]), mine)
            bad: list[int] = []
            for start in range(0, rows.shape[0], batch):
                part = arr[rows[start:start + batch]]
                got, _ = prove(cert.case, cert.model, part[:, 0], part[:, 1], cert.settings)
                bad.extend(rows[start + np.flatnonzero(got != code)].tolist())
            checked[verdict] = int(rows.shape[0])
            failed[verdict] = bad
            if bad:
                problems.append(f"{len(bad):,} {verdict} box(es) not re-proven (first: "
                                f"{labels[offset[verdict] + bad[0]]})")
    return checked, failed, problems
