"""The certificate of a certification run, its file, and the checker that re-proves it.

A certification partitions a box (display units) into SAFE boxes (no contact at any sample of
the simulation, for every parameter vector inside), UNSAFE boxes (contact for every parameter
vector inside) and UNDECIDED boxes.  The certificate (:func:`document`) lists every box with
its exact float bounds (JSON numbers round-trip exactly through Python's shortest repr) and its
verdict, with the provenance needed to re-prove it: package version, case, model and its
parameters, profile, dt and horizon, and the proof settings.  :func:`check` re-proves every
SAFE and UNSAFE box by itself, one interval simulation per box and no search, and rejects a
certificate made for anything else.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from cases.base import Case, InputError
from models.base import SafetyModel
from verify import plugins
from verify.api.provenance import model_params, package_version
from verify.box import Box
from verify.certify.kernel import REASONS, SAFE, UNSAFE, ProofSettings, prove, settings_for
from verify.registry import get_case, make_model, model_for_file
from verify.report.files import atomic_path, json_ready

FORMAT = "cutin-certificate/1"

MAX_EVALUATIONS = 10**9
"""The largest evaluation budget a search accepts (``verify.certify.search`` imports it)."""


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
    """The certificate as JSON-ready data: each box as [[lo...], [hi...]] (exact floats).

    ``max_evaluations`` is there only when the search ran under a budget, so a certificate
    made without one keeps exactly the fields it always had."""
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
        "volume": {v: cert.volume(v) for v in ("safe", "unsafe", "undecided")},
        "seconds": cert.seconds,
        "evaluations": cert.evaluations,
        "reasons": list(REASONS),
        "boxes": {v: [[row[0].tolist(), row[1].tolist(), int(r)]
                      for row, r in zip(cert.boxes[v], cert.reasons[v])]
                  for v in ("safe", "unsafe", "undecided")},
    }
    if cert.max_evaluations is not None:
        doc["max_evaluations"] = cert.max_evaluations
    return doc


def write_certificate(target: Path, cert: Certificate) -> None:
    """The certificate as compact JSON (one box per line; Python's float repr round-trips)."""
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


def parse(doc: Any, plugin: str | None = None
          ) -> tuple[Case, SafetyModel, Box, ProofSettings, dict[str, np.ndarray]]:
    """Validates the structure of a certificate document (malformed → InputError).
    ``plugin``: the spec of the plug-in a certificate made with one records, from the command
    line (never taken from the file; its source digest is checked)."""
    if not isinstance(doc, dict):
        raise InputError("certificate: expected a JSON object")
    if doc.get("format") != FORMAT:
        raise InputError(f"certificate: format {doc.get('format')!r} is not {FORMAT!r}")
    case_name = _expect(doc, "case", str)
    try:
        case = get_case(case_name)
    except InputError:
        raise InputError(f"certificate: unknown case {case_name!r}") from None
    model_name = model_for_file(plugins.recorded(doc), plugin, _expect(doc, "model", str),
                                "certificate")
    try:
        make_model(model_name)
    except InputError:
        raise InputError(f"certificate: unknown model {model_name!r}") from None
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
    if "max_evaluations" in doc:
        budget = _expect(doc, "max_evaluations", int)
        if not 1 <= budget <= MAX_EVALUATIONS:
            raise InputError(f"certificate: max_evaluations {budget!r} is not from 1 to "
                             f"{MAX_EVALUATIONS:,}")
        spent = _expect(doc, "evaluations", int)
        if not 0 <= spent <= budget:
            raise InputError(f"certificate: evaluations {spent!r} exceed max_evaluations "
                             f"{budget!r}")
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


def check(doc: dict[str, Any], *, batch: int = 4096, plugin: str | None = None
          ) -> CheckReport:
    """Re-proves the certificate; never trusts its verdicts, volumes or reasons.
    ``plugin``: as :func:`parse`'s."""
    t0 = time.perf_counter()
    case, model, root, settings, boxes = parse(doc, plugin)
    problems: list[str] = []
    version = package_version()
    if doc.get("version") != version:
        problems.append(f"version {doc.get('version')!r} is not this package's {version!r}")
    if doc.get("profile") != "default":
        problems.append(f"profile {doc.get('profile')!r}: certificates are made on 'default'")
    current = model_params(make_model(plugins.spec_of(model) or model.name))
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
