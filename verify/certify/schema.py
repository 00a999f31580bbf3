"""What a certificate file must hold, field by field, and its content digest.

:func:`parse` reads a certificate document (parsed JSON) and checks the type of every value
before using it, so that a file that cannot be used is refused with one line naming the field
(:class:`cases.InputError`), never a traceback.  It checks what makes a file usable (format,
case, model, types, sizes, consistency of the time step, steps and horizon); whether the
certificate *verifies* (cover, volumes, re-proof, provenance) is
:func:`verify.certify.certificate.check`'s.

Types are checked in Python before numpy converts anything: ``np.array`` turns ``"1.5"`` and
``True`` into numbers without complaint.  The box rows (millions of them) are checked with sets
of types over the flattened rows, and the culprit is looked for only when a set is wrong.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cases.base import Case, InputError
from models.base import SafetyModel
from verify import plugins
from verify.api.provenance import model_params
from verify.box import Box
from verify.certify.kernel import REASONS, ProofSettings
from verify.limits import MAX_CERTIFICATE_BOXES, MAX_EVALUATIONS, MAX_STEPS
from verify.registry import get_case, make_model, model_for_file
from verify.report.files import json_ready

FORMAT = "cutin-certificate/2"
"""/2 added the content digest (``sha256``); a /1 file (no digest) is refused: it was written
before the checker verified the cover, so it is made again rather than trusted."""

VERDICTS = ("safe", "unsafe", "undecided")

FIELDS = ("format", "version", "case", "model", "model_params", "plugin", "profile", "dt",
          "freq", "steps", "horizon", "settings", "min_width", "parameters", "root", "volume",
          "seconds", "evaluations", "reasons", "max_evaluations", "sha256", "boxes")
"""Every field a certificate may hold (``plugin`` and ``max_evaluations`` only when they
apply); any other is refused: a field the checker does not know is a field it does not check."""

OPTIONAL = ("plugin", "max_evaluations")

PLUGIN_FIELDS = {"spec": (str,), "module": (str,), "version": (str, type(None)),
                 "source_sha256": (str,)}

NUMBER = (int, float)


@dataclass
class Parsed:
    """A certificate document, read and typed."""

    case: Case
    model: SafetyModel
    """Made with this build's parameters (the file's are compared with them by the checker)."""
    root: Box
    settings: ProofSettings
    boxes: dict[str, np.ndarray]
    """verdict → float64 array (n, 2, d) of [lo, hi] rows (display units)."""
    reasons: dict[str, np.ndarray]
    """verdict → int64 reason code per box."""
    params: dict[str, Any]
    """The file's model parameters (same keys and types as this build's)."""
    current_params: dict[str, Any]
    """This build's parameters of the model, as plain JSON data."""


# --- typed fields -------------------------------------------------------------------------------


def _kind(value: Any) -> str:
    return {bool: "a boolean", int: "an integer", float: "a number", str: "a string",
            list: "a list", dict: "an object", type(None): "null"}.get(type(value),
                                                                      type(value).__name__)


def field_of(doc: dict[str, Any], key: str, where: str = "") -> Any:
    if key not in doc:
        raise InputError(f"certificate: missing field {where + key!r}")
    return doc[key]


def typed(doc: dict[str, Any], key: str, kinds: tuple[type, ...], what: str,
          where: str = "") -> Any:
    """``doc[key]`` if its type is exactly one of ``kinds`` (a bool is no number)."""
    value = field_of(doc, key, where)
    if type(value) not in kinds:
        raise InputError(f"certificate: field {where + key!r} must be {what}, not "
                         f"{_kind(value)}")
    return value


def number(doc: dict[str, Any], key: str, low: float = -math.inf, high: float = math.inf,
           where: str = "") -> float:
    """A finite number in [low, high]."""
    value = typed(doc, key, NUMBER, "a number", where)
    try:
        x = float(value)
    except OverflowError:
        x = math.inf
    if not (math.isfinite(x) and low <= x <= high):
        raise InputError(f"certificate: field {where + key!r} is {value!r}, expected a finite "
                         f"number from {low:g} to {high:g}")
    return x


def integer(doc: dict[str, Any], key: str, low: int, high: int, where: str = "") -> int:
    value: int = typed(doc, key, (int,), "an integer", where)
    if not low <= value <= high:
        raise InputError(f"certificate: field {where + key!r} is {value!r}, expected an "
                         f"integer from {low:,} to {high:,}")
    return value


def exact_keys(block: dict[str, Any], keys: Iterable[str], where: str,
               optional: Iterable[str] = ()) -> None:
    """Every key of ``keys`` (but the optional ones) present and no other."""
    allowed = list(keys)
    unknown = [k for k in block if k not in allowed]
    if unknown:
        raise InputError(f"certificate: unknown field {where + unknown[0]!r} (a field the "
                         "checker does not know is not checked: it is refused)")
    for key in allowed:
        if key not in optional:
            field_of(block, key, where)


def obj(doc: dict[str, Any], key: str, where: str = "") -> dict[str, Any]:
    value: dict[str, Any] = typed(doc, key, (dict,), "an object", where)
    return value


def numbers(doc: dict[str, Any], key: str, d: int, where: str = "") -> np.ndarray:
    """A list of ``d`` finite numbers."""
    value = typed(doc, key, (list,), f"a list of {d} numbers", where)
    if len(value) != d or {type(x) for x in value} - set(NUMBER):
        raise InputError(f"certificate: field {where + key!r} must be a list of {d} numbers")
    try:
        arr = np.array(value, dtype=np.float64)
    except OverflowError:
        arr = np.full(d, np.inf)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"certificate: field {where + key!r} holds a number too large")
    return arr


def same_shape(value: Any, reference: Any, where: str) -> None:
    """``value`` has the JSON type of ``reference`` (an int counts as a float, not as a bool),
    recursively: objects with the same keys, lists of the same length."""
    if isinstance(reference, bool) or reference is None or isinstance(reference, str):
        ok = type(value) is type(reference)
    elif isinstance(reference, int):
        ok = type(value) is int
    elif isinstance(reference, float):
        ok = ((type(value) is float and math.isfinite(value))
              or (type(value) is int and abs(value) < 2**1023))
    elif isinstance(reference, dict):
        ok = type(value) is dict
        if ok:
            exact_keys(value, reference, where + ".")
            for key in reference:
                same_shape(value[key], reference[key], f"{where}.{key}")
    elif isinstance(reference, list):
        ok = type(value) is list and len(value) == len(reference)
        if ok:
            for i, (a, b) in enumerate(zip(value, reference)):
                same_shape(a, b, f"{where}[{i}]")
    else:  # pragma: no cover - parameters are plain data
        ok = False
    if not ok:
        raise InputError(f"certificate: field {where!r} must be {_kind(reference)}"
                         f"{' of the same shape' if isinstance(reference, (list, dict)) else ''}"
                         f", not {_kind(value)}")


# --- the content digest ---------------------------------------------------------------------------


def content_digest(header: dict[str, Any], boxes: dict[str, np.ndarray],
                   reasons: dict[str, np.ndarray]) -> str:
    """SHA-256 of a canonical form of a certificate: its header (every field but ``boxes`` and
    ``sha256``) as canonical JSON (sorted keys, no blanks, ASCII), then per verdict the number
    of boxes, their bounds as little-endian float64 and their reason codes as int64.  Two
    documents that read as the same numbers have the same digest (1 and 1.0 as a bound)."""
    h = hashlib.sha256(FORMAT.encode() + b"\0")
    head = {k: v for k, v in header.items() if k not in ("boxes", "sha256")}
    h.update(json.dumps(json_ready(head), sort_keys=True, separators=(",", ":"),
                        ensure_ascii=True, allow_nan=False).encode())
    for verdict in VERDICTS:
        rows = np.ascontiguousarray(boxes[verdict], dtype="<f8")
        h.update(b"\0" + verdict.encode() + rows.shape[0].to_bytes(8, "little"))
        h.update(rows.tobytes())
        h.update(np.ascontiguousarray(reasons[verdict], dtype="<i8").tobytes())
    return h.hexdigest()


# --- the boxes ---------------------------------------------------------------------------------


def _culprit(rows: list[Any], where: str, d: int) -> InputError:
    """The first malformed row, named (the slow path: only once a type set was wrong)."""
    for i, row in enumerate(rows):
        at = f"{where}[{i}]"
        if type(row) is not list or len(row) != 3:
            return InputError(f"certificate: {at} must be [[low...], [high...], reason]")
        for j in (0, 1):
            side = row[j]
            if type(side) is not list or len(side) != d:
                return InputError(f"certificate: {at}[{j}] must be a list of {d} numbers")
            for k, x in enumerate(side):
                if type(x) not in NUMBER:
                    return InputError(f"certificate: {at}[{j}][{k}] must be a number, not "
                                      f"{_kind(x)}")
                if type(x) is int and abs(x) >= 2**1023:
                    return InputError(f"certificate: {at}[{j}][{k}] is too large")
        if type(row[2]) is not int or not 0 <= row[2] < len(REASONS):
            return InputError(f"certificate: {at}[2] must be a reason code from 0 to "
                              f"{len(REASONS) - 1}, not {row[2]!r}")
    return InputError(f"certificate: {where}: malformed rows")  # pragma: no cover


def box_rows(rows: Any, where: str, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``[[lo × d], [hi × d], reason]`` as float64 (n, 2, d) bounds and int64 codes."""
    if type(rows) is not list:
        raise InputError(f"certificate: field {where!r} must be a list of boxes, not "
                         f"{_kind(rows)}")
    if not rows:
        return np.zeros((0, 2, d)), np.zeros(0, dtype=np.int64)
    if {type(r) for r in rows} != {list} or {len(r) for r in rows} != {3}:
        raise _culprit(rows, where, d)
    sides = [r[0] for r in rows] + [r[1] for r in rows]
    codes = [r[2] for r in rows]
    if {type(s) for s in sides} != {list} or {len(s) for s in sides} != {d}:
        raise _culprit(rows, where, d)
    if ({type(x) for x in itertools.chain.from_iterable(sides)} - set(NUMBER)
            or {type(c) for c in codes} != {int} or min(codes) < 0
            or max(codes) >= len(REASONS)):
        raise _culprit(rows, where, d)
    try:
        flat = np.array(sides, dtype=np.float64)
    except OverflowError:  # an integer beyond the largest float
        raise _culprit(rows, where, d) from None
    if not np.all(np.isfinite(flat)):
        raise InputError(f"certificate: {where}: a bound is not finite")
    n = len(rows)
    return np.stack([flat[:n], flat[n:]], axis=1), np.array(codes, dtype=np.int64)


# --- the document ------------------------------------------------------------------------------


def parse(doc: Any, plugin: str | None = None) -> Parsed:
    """Reads a certificate document; InputError (one line, naming the field) if it cannot be
    used.  ``plugin``: the spec of the plug-in a certificate made with one records, from the
    command line (never taken from the file; its source digest is checked)."""
    if not isinstance(doc, dict):
        raise InputError("certificate: expected a JSON object")
    fmt = doc.get("format")
    if fmt != FORMAT:
        old = " (written before the content digest and the cover check: certify again)" \
            if fmt == "cutin-certificate/1" else ""
        raise InputError(f"certificate: field 'format' is {fmt!r}, not {FORMAT!r}{old}")
    exact_keys(doc, FIELDS, "", OPTIONAL)
    typed(doc, "version", (str,), "a string")
    typed(doc, "profile", (str,), "a string")
    typed(doc, "sha256", (str,), "a string")
    case = _case(doc)
    model, params, current = _model(doc, plugin)
    settings = _settings(doc, case)
    root = _root(doc, case)
    number(doc, "min_width", 0.0, 1.0)
    if not doc["min_width"] > 0:
        raise InputError("certificate: field 'min_width' must be above 0")
    number(doc, "seconds", 0.0)
    _budget(doc)
    volume = obj(doc, "volume")
    exact_keys(volume, VERDICTS, "volume.")
    for v in VERDICTS:
        number(volume, v, where="volume.")
    reasons = typed(doc, "reasons", (list,), "a list of strings")
    if reasons != list(REASONS):
        raise InputError(f"certificate: field 'reasons' is not this build's {list(REASONS)}")
    boxes_doc = obj(doc, "boxes")
    exact_keys(boxes_doc, VERDICTS, "boxes.")
    total = sum(len(r) if isinstance(r, list) else 0 for r in boxes_doc.values())
    if total > MAX_CERTIFICATE_BOXES:
        raise InputError(f"certificate: field 'boxes' holds {total:,} boxes, more than the "
                         f"limit of {MAX_CERTIFICATE_BOXES:,}")
    boxes, codes = {}, {}
    for v in VERDICTS:
        boxes[v], codes[v] = box_rows(boxes_doc[v], f"boxes.{v}", root.dim)
    return Parsed(case, model, root, settings, boxes, codes, params, current)


def _case(doc: dict[str, Any]) -> Case:
    name = typed(doc, "case", (str,), "a string")
    try:
        case = get_case(name)
    except InputError:
        raise InputError(f"certificate: field 'case': unknown case {name!r}") from None
    params = typed(doc, "parameters", (list,), "a list of {name, unit}")
    want = [{"name": p.name, "unit": p.unit} for p in case.space.parameters]
    if params != want:
        raise InputError(f"certificate: field 'parameters' is not case {name}'s "
                         f"{', '.join(f'{p.name} ({p.unit})' for p in case.space.parameters)}")
    return case


def _model(doc: dict[str, Any], plugin: str | None
           ) -> tuple[SafetyModel, dict[str, Any], dict[str, Any]]:
    """This build's model of the file (a plug-in's record checked), the file's parameters
    (every key and type of this build's, else InputError) and this build's."""
    name = typed(doc, "model", (str,), "a string")
    if "plugin" in doc:
        record = obj(doc, "plugin")
        exact_keys(record, PLUGIN_FIELDS, "plugin.")
        for key, kinds in PLUGIN_FIELDS.items():
            typed(record, key, kinds, "a string", "plugin.")
    spec = model_for_file(plugins.recorded(doc), plugin, name, "certificate")
    try:
        model = make_model(spec)
    except InputError:  # pragma: no cover - model_for_file knows the name
        raise InputError(f"certificate: field 'model': unknown model {name!r}") from None
    current = json_ready(model_params(model))
    params = obj(doc, "model_params")
    same_shape(params, current, "model_params")
    return model, params, current


def _settings(doc: dict[str, Any], case: Case) -> ProofSettings:
    raw = obj(doc, "settings")
    exact_keys(raw, ("freq", "n_steps", "fork", "latch_block"), "settings.")
    freq = number(raw, "freq", 10.0, 1000.0, "settings.")
    steps = integer(raw, "n_steps", 1, MAX_STEPS, "settings.")
    fork = typed(raw, "fork", (bool,), "a boolean", "settings.")
    block = integer(raw, "latch_block", 1, MAX_STEPS, "settings.")
    settings = ProofSettings(freq=freq, n_steps=steps, fork=fork, latch_block=block)
    # The header restates them as the file's reader sees them; each must be what the proof
    # used, exactly (the certificate writes these very expressions).
    for key, want in (("freq", settings.freq), ("dt", 1.0 / settings.freq),
                      ("steps", settings.n_steps),
                      ("horizon", settings.n_steps / settings.freq)):
        given = typed(doc, key, (int,) if key == "steps" else NUMBER,
                      "an integer" if key == "steps" else "a number")
        if given != want:
            raise InputError(f"certificate: field {key!r} is {given!r}, which disagrees with "
                             f"the proof settings ({want!r})")
    return settings


def _root(doc: dict[str, Any], case: Case) -> Box:
    root = obj(doc, "root")
    exact_keys(root, ("lo", "hi"), "root.")
    d = len(case.space.names)
    lo, hi = numbers(root, "lo", d, "root."), numbers(root, "hi", d, "root.")
    for i, p in enumerate(case.space.parameters):
        # Outside the case's space the monotone closed forms (speeds ≥ 0, …) prove nothing.
        if lo[i] > hi[i]:
            raise InputError(f"certificate: field 'root': {p.name}={lo[i]!r}:{hi[i]!r} is no "
                             "range (low > high)")
        if not (p.low <= lo[i] and hi[i] <= p.high):
            raise InputError(f"certificate: field 'root': {p.name}={lo[i]!r}:{hi[i]!r} is "
                             f"outside the case's bounds [{p.low:g}, {p.high:g}] {p.unit}")
    return Box(tuple(case.space.names), lo, hi)


def _budget(doc: dict[str, Any]) -> None:
    spent = integer(doc, "evaluations", 0, MAX_EVALUATIONS)
    if "max_evaluations" in doc:
        budget = integer(doc, "max_evaluations", 1, MAX_EVALUATIONS)
        if spent > budget:
            raise InputError(f"certificate: field 'evaluations': {spent!r} exceed "
                             f"max_evaluations {budget!r}")
