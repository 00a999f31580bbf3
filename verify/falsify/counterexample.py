"""Counterexamples: written as JSON with exact floats, replayed bit for bit (exported as
OpenSCENARIO by :mod:`verify.falsify.xosc`).

A counterexample file holds what it takes to rerun the scenario and what the run gave: the
case, model (with its parameters), profile, dt and horizon, the parameter vector (each float
as its shortest round-tripping decimal *and* its hexadecimal form, so nothing is lost whatever
the reader), the objective with its value and threshold, the contact time and impact speed,
and the provenance (package version, seed, method, budget, simulations spent).  ``replay``
checks every field (:func:`check`: types, ranges and sizes, each decimal against its hex, dt
against the rate, the model's parameters in full), simulates it again with the numeric
simulator and compares every recorded number with ``==``.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cases import CASES, Case, InputError
from cases.recorded_cut_in import RecordedCutIn
from models.base import SafetyModel
from models.profile import PROFILES, Profile
from models.simulate import steps_for
from verify import plugins
from verify.api.provenance import model_params
from verify.api.simulate import SimResult
from verify.box import Box
from verify.falsify.methods import METHODS
from verify.falsify.objectives import OBJECTIVES
from verify.falsify.search import FalsifyResult
from verify.falsify.simulator import CaseSimulator
from verify.inputs import load_json_object, shown
from verify.limits import MAX_BUDGET, MAX_DT, MAX_EVENTS, MAX_HORIZON, MAX_STEPS, MIN_DT
from verify.registry import get_case, get_model, get_profile, model_for_file
from verify.report.files import json_ready, write_json

FORMAT = "cutin-counterexample/1"
MAX_MARGIN = 100.0
"""m: the largest oracle margin an ``avoidable`` objective may ask for (the cases' roads are
a few lanes wide; the default is 0.5 m)."""
FIELDS = ("format", "case", "model", "model_params", "profile", "dt", "freq", "steps", "params",
          "objective", "falsified", "contact", "measures", "provenance")
"""The top-level fields of a counterexample file (:func:`document` writes them all)."""
OPTIONAL_FIELDS = ("events",)
"""Top-level fields a file has only sometimes: ``events`` (``{"sha256", "count"}``), the events
file a ``recorded_cut_in`` run replayed with ``--events`` (none: the built-in events)."""
SHA256 = re.compile(r"[0-9a-f]{64}")
RECORDED = ("robustness", "contact_time", "impact_speed", "min_ttc", "max_deceleration")
"""The measures a replay must reproduce exactly (beside the objective's value)."""


def exact(x: float) -> dict[str, Any]:
    """A float as its shortest round-tripping decimal (null where not finite) and its hex."""
    x = float(x)
    return {"value": x if math.isfinite(x) else None, "hex": x.hex()}


def document(result: FalsifyResult, case: Case | None = None) -> dict[str, Any]:
    """The counterexample file of a falsification's result (its best point, already replayed
    by the numeric simulator); ``case``: the case searched, when it may have events bound
    from a file (their digest and number are recorded, for the replay to ask for the file)."""
    if result.replay is None:
        raise InputError("a black-box result has no numeric replay to write as a "
                         "counterexample")
    assert result.replayed_value is not None  # set with the replay
    row = result.replay.row(0)
    prov = result.provenance
    events = events_record(case)
    return {
        "format": FORMAT,
        "case": result.case,
        **({} if events is None else {"events": events}),
        "model": result.model,
        "model_params": prov.get("model_params", {}),
        "profile": prov.get("profile", "default"),
        "dt": prov.get("dt", 0.1),
        "freq": getattr(result, "freq", 1.0 / prov.get("dt", 0.1)),
        "steps": prov.get("steps"),
        "params": {k: exact(v) for k, v in result.best_params.items()},
        "objective": {"name": result.objective, "threshold": result.threshold,
                      "margin": prov.get("margin", 0.5),
                      **exact(result.replayed_value)},
        "falsified": bool(result.falsified),
        "contact": bool(row["contact"]),
        "measures": {k: exact(row[k]) for k in RECORDED},
        "provenance": {k: v for k, v in prov.items() if k not in ("model_params",)}
        | {"simulations": result.simulations,
           "first_falsification": result.first_falsification},
    }


def events_record(case: Case | None) -> dict[str, Any] | None:
    """``{"sha256", "count"}`` of the events file bound to ``case``; None for a case without
    one (the built-in events, or a case that replays no events)."""
    if not isinstance(case, RecordedCutIn) or case.events_sha256 is None:
        return None
    return {"sha256": case.events_sha256, "count": len(case.events)}


def write(path: Path, doc: dict[str, Any]) -> None:
    write_json(path, doc)


# Reading a file: two kinds of trouble, two exit codes (docs/falsification.md, "What replay
# checks").  A file that cannot be used -- a field missing, of the wrong type or out of its
# range, a size over its limit -- raises InputError naming the field (exit 2), before anything
# is allocated or simulated.  A well-formed file whose evidence does not verify -- a decimal
# that is not its hex, a dt that is not 1/freq, steps that do not make their horizon, model
# parameters that differ, a replay that differs -- gives a list of problems (exit 1).

PROVENANCE = ("package", "version", "case", "model", "profile", "dt", "steps", "python",
              "numpy", "backend", "seed", "method", "budget", "objective", "margin", "smooth",
              "box", "simulations", "first_falsification")
"""The provenance keys the writer always records (a plug-in's run adds ``plugin``)."""

INFORMATIONAL = ("version", "python", "numpy", "seed", "method", "budget",
                 "smooth", "simulations", "first_falsification")
"""Provenance keys that say how the counterexample was found, not what it is: their types
and ranges are checked, but no replay can tell a changed seed or budget (nor an added note,
such as the ``revalidated`` of the files kept as test data)."""


@dataclass
class Reading:
    """A counterexample file, checked: every number taken from its hexadecimal form."""

    case: Case
    profile: Profile
    dt: float
    freq: float
    steps: int | None
    params: dict[str, float]
    objective: str
    value: float
    threshold: float
    margin: float
    measures: dict[str, float]
    problems: list[str]
    """What does not verify without a simulation (decimal against hex, dt against freq...)."""


class FieldReader:
    """Reads the fields of one file: ``bad`` for exit 2, ``problems`` for exit 1 (the bench's
    saved runs are read with it too)."""

    def __init__(self, where: str) -> None:
        self.where = where
        self.problems: list[str] = []

    def bad(self, field: str, why: str) -> InputError:
        return InputError(f"{self.where}: {field}: {why}")

    def get(self, block: dict[str, Any], key: str, field: str) -> Any:
        if key not in block:
            raise self.bad(field, "missing")
        return block[key]

    def obj(self, block: dict[str, Any], key: str, field: str) -> dict[str, Any]:
        value = self.get(block, key, field)
        if not isinstance(value, dict):
            raise self.bad(field, "must be an object")
        return value

    def name(self, block: dict[str, Any], key: str, field: str) -> str:
        value = self.get(block, key, field)
        if not isinstance(value, str):
            raise self.bad(field, "must be a name (a string)")
        return value

    def flag(self, block: dict[str, Any], key: str, field: str) -> bool:
        value = self.get(block, key, field)
        if not isinstance(value, bool):
            raise self.bad(field, "must be true or false")
        return value

    def number(self, block: dict[str, Any], key: str, field: str,
               low: float = -math.inf, high: float = math.inf) -> float:
        return self.as_number(self.get(block, key, field), field, low, high)

    def as_number(self, value: Any, field: str, low: float = -math.inf,
                  high: float = math.inf) -> float:
        x = _finite(value)
        if x is None:
            raise self.bad(field, "must be a finite number")
        if not low <= x <= high:
            raise self.bad(field, f"{x!r} is outside [{low:g}, {high:g}]")
        return x

    def whole(self, block: dict[str, Any], key: str, field: str, low: int, high: int
              ) -> int:
        value = self.get(block, key, field)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.bad(field, "must be a whole number")
        if not low <= value <= high:
            raise self.bad(field, f"must be between {low:,} and {high:,}")
        return value

    def exact(self, entry: Any, field: str) -> float:
        """A recorded float ``{"value": decimal or null, "hex": ...}``: the hex is the number;
        a decimal that is not the hex's is a problem (null stands for a non-finite hex)."""
        if not isinstance(entry, dict):
            raise self.bad(field, 'expected {"value", "hex"}')
        text = self.get(entry, "hex", f"{field}.hex")
        if not isinstance(text, str) or len(text) > 40:
            raise self.bad(f"{field}.hex", "must be a hexadecimal float (a short string)")
        try:
            x = float.fromhex(text)
        except (ValueError, OverflowError):
            raise self.bad(f"{field}.hex", f"bad hexadecimal float {text!r}") from None
        value = self.get(entry, "value", f"{field}.value")
        if value is None:
            if math.isfinite(x):
                self.problems.append(f"{field}: value null, but its hex {x.hex()} is {x!r}")
            return x
        decimal = _finite(value)
        if decimal is None and not (isinstance(value, (int, float))
                                    and not isinstance(value, bool)):
            raise self.bad(f"{field}.value", "must be a number or null")
        if decimal is None or decimal != x:
            self.problems.append(f"{field}: value {short(value)} is not its hex {x.hex()} "
                                 f"({x!r})")
        return x


def _finite(value: Any) -> float | None:
    """A JSON number as a finite float, else None (booleans are not numbers here)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return None
    try:
        x = float(value)
    except OverflowError:  # a whole number beyond any float
        return None
    return x if math.isfinite(x) else None


def short(value: Any) -> str:
    """A value from a file, on one line and at most 60 characters."""
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


def check(doc: dict[str, Any], where: str = "counterexample", bound: Case | None = None
          ) -> Reading:
    """Every field replay reads, with its type and range (InputError naming the field, before
    anything is allocated), and what can be verified without a simulation (the problems).
    ``bound``: the case with the events of ``--events`` bound (:func:`bound_case`)."""
    r = FieldReader(where)
    if not isinstance(doc, dict):
        raise InputError(f"{where}: expected a JSON object")
    if doc.get("format") != FORMAT:
        raise r.bad("format", f"expected {FORMAT!r}")
    extra = sorted(set(doc) - set(FIELDS) - set(OPTIONAL_FIELDS))
    if extra:  # a field replay does not read is a field nobody checked
        raise r.bad(extra[0], "not a field of a counterexample file")
    case_name = r.name(doc, "case", "case")
    if case_name not in CASES:
        raise r.bad("case", f"unknown case {case_name!r}")
    case = bound_case(r, doc, get_case(case_name), bound)
    r.name(doc, "model", "model")  # resolved by replay (a plug-in's comes from --model)
    profile_name = r.name(doc, "profile", "profile")
    if profile_name not in PROFILES:
        raise r.bad("profile", f"unknown profile {profile_name!r}")
    dt, freq, steps = _timing(r, doc)
    params = _params(r, doc, case)
    objective = r.obj(doc, "objective", "objective")
    name = r.name(objective, "name", "objective.name")
    if name not in OBJECTIVES:
        raise r.bad("objective.name", f"{name!r} is none of {', '.join(OBJECTIVES)}")
    threshold = r.number(objective, "threshold", "objective.threshold")
    margin = r.number(objective, "margin", "objective.margin", 0.0, MAX_MARGIN)
    value = r.exact(objective, "objective")
    falsified = r.flag(doc, "falsified", "falsified")
    if falsified != (value < threshold):
        r.problems.append(f"falsified: {str(falsified).lower()}, but the objective "
                          f"{value!r} is {'not ' if falsified else ''}below the threshold "
                          f"{threshold!r}")
    r.flag(doc, "contact", "contact")  # compared with the replay's
    measures_block = r.obj(doc, "measures", "measures")
    measures = {k: r.exact(r.get(measures_block, k, f"measures.{k}"), f"measures.{k}")
                for k in RECORDED}
    r.obj(doc, "model_params", "model_params")  # compared in full with the model's by replay
    _provenance(r, doc, case, dt, steps, params, name, margin)
    return Reading(case, get_profile(profile_name), dt, freq, steps, params, name, value,
                   threshold, margin, measures, r.problems)


def bound_case(r: FieldReader, doc: dict[str, Any], case: Case, bound: Case | None) -> Case:
    """The case to replay: ``case`` itself for a file that records no events file (then
    ``--events`` is refused: the file was made with the built-in events), else ``bound`` (the
    case with ``--events`` bound), whose file must be the one the file records (its sha256
    digest and number of events): a counterexample's ``event`` is an index into that file."""
    if "events" not in doc:
        if bound is not None:
            raise InputError(f"--events: {r.where} was made with the case's built-in events "
                             "(it records no events file); leave --events out")
        return case
    block = r.obj(doc, "events", "events")
    extra = sorted(set(block) - {"sha256", "count"})
    if extra:
        raise r.bad(f"events.{extra[0]}", "not a field of events (sha256, count)")
    digest = r.name(block, "sha256", "events.sha256")
    if SHA256.fullmatch(digest) is None:
        raise r.bad("events.sha256", "must be 64 lowercase hexadecimal digits")
    count = r.whole(block, "count", "events.count", 1, MAX_EVENTS)
    if not isinstance(case, RecordedCutIn):
        raise r.bad("events", f"case {case.name} replays no events file")
    if bound is None:
        raise InputError(f"{r.where}: events: made with an events file (sha256 {digest[:16]}..., "
                         f"{count} events); give that file with --events")
    got = bound.events_sha256 if isinstance(bound, RecordedCutIn) else None
    if not isinstance(bound, RecordedCutIn) or got is None:
        raise InputError(f"--events: not an events file of case {case.name}")
    if got != digest:
        raise InputError(f"--events: the file's sha256 {got[:16]}... is not the "
                         f"counterexample's {digest[:16]}... (another events file)")
    if len(bound.events) != count:  # (the same bytes: the same events)
        raise InputError(f"--events: {len(bound.events)} events, the "
                         f"counterexample's file had {count}")
    return bound


def _timing(r: FieldReader, doc: dict[str, Any]) -> tuple[float, float, int | None]:
    """dt, the rate and the steps, bounded (a rate of 1e9 or 10**30 steps is refused before
    a step is simulated) and consistent: dt is 1/freq as the writer computes it, and the
    steps are those the replay's horizon (steps × dt) gives."""
    dt = r.number(doc, "dt", "dt", MIN_DT, MAX_DT)
    if "freq" in doc:
        freq = r.number(doc, "freq", "freq", 1.0 / MAX_DT, 1.0 / MIN_DT)
        if dt != 1.0 / freq:
            r.problems.append(f"dt: {dt!r} s is not 1/freq = {1.0 / freq!r} s "
                              f"(freq {freq!r} Hz)")
    else:  # files of the first writer: the rate is 1/dt
        freq = 1.0 / dt
    steps = r.get(doc, "steps", "steps")
    if steps is None:  # the case's own horizon (a reference-world profile records none)
        return dt, freq, None
    steps = r.whole(doc, "steps", "steps", 1, MAX_STEPS)
    if steps * dt > MAX_HORIZON:
        raise r.bad("steps", f"{steps:,} steps of {dt!r} s exceed the longest horizon, "
                             f"{MAX_HORIZON:g} s")
    if steps_for(steps * dt, freq) != steps:
        r.problems.append(f"steps: {steps} steps of dt = {dt!r} s replay as "
                          f"{steps_for(steps * dt, freq)} steps at {freq!r} Hz")
    return dt, freq, steps


def _params(r: FieldReader, doc: dict[str, Any], case: Case) -> dict[str, float]:
    """The scenario's parameters: exactly the case's, each inside the case's range."""
    block = r.obj(doc, "params", "params")
    unknown = [k for k in block if k not in case.space.names]
    if unknown:
        raise r.bad("params", f"unknown parameter {unknown[0]!r} of case {case.name} "
                              f"(expected {', '.join(case.space.names)})")
    params = {}
    for p in case.space.parameters:
        field = f"params.{p.name}"
        x = r.exact(r.get(block, p.name, field), field)
        params[p.name] = r.as_number(x, field, p.low, p.high)
    return params


def _provenance(r: FieldReader, doc: dict[str, Any], case: Case, dt: float,
                steps: int | None, params: dict[str, float], objective: str, margin: float
                ) -> None:
    """The provenance's types; where it repeats a field, it must agree, and the parameters
    must lie in the box it says was searched (itself inside the case's ranges)."""
    prov = r.obj(doc, "provenance", "provenance")
    for key in PROVENANCE:
        r.get(prov, key, f"provenance.{key}")
    for key in ("package", "version", "case", "model", "profile", "python", "numpy",
                "backend", "method", "objective"):
        r.name(prov, key, f"provenance.{key}")
    r.number(prov, "dt", "provenance.dt")
    r.number(prov, "margin", "provenance.margin")
    if prov["method"] not in METHODS:
        raise r.bad("provenance.method", f"{prov['method']!r} is none of "
                                         f"{', '.join(METHODS)}")
    r.whole(prov, "seed", "provenance.seed", 0, 2**64)
    budget = r.whole(prov, "budget", "provenance.budget", 1, MAX_BUDGET)
    simulations = r.whole(prov, "simulations", "provenance.simulations", 1, MAX_BUDGET)
    first = prov["first_falsification"]
    if first is not None:
        r.whole(prov, "first_falsification", "provenance.first_falsification", 1,
                simulations)
    if prov["smooth"] is not None:
        r.number(prov, "smooth", "provenance.smooth", 0.0)
    prov_steps = prov["steps"]
    if prov_steps is not None:
        r.whole(prov, "steps", "provenance.steps", 1, MAX_STEPS)
    repeated = {"case": doc["case"], "model": doc["model"], "profile": doc["profile"],
                "dt": dt, "steps": steps, "objective": objective, "margin": margin,
                "package": "cutin-verifier", "backend": "numpy"}
    for key, want in repeated.items():
        if not same_data(prov[key], want):
            r.problems.append(f"provenance.{key}: {short(prov[key])}, but the file's is "
                              f"{short(want)}")
    if simulations > budget:  # (the evaluator enforces the budget)
        r.problems.append(f"provenance.simulations: {simulations} exceed the budget "
                          f"{budget}")
    box = r.obj(prov, "box", "provenance.box")
    unknown = [k for k in box if k not in params]
    if unknown:
        raise r.bad("provenance.box", f"unknown parameter {unknown[0]!r}")
    for k, x in params.items():
        bounds = r.get(box, k, f"provenance.box.{k}")
        if not (isinstance(bounds, list) and len(bounds) == 2):
            raise r.bad(f"provenance.box.{k}", "must be [low, high]")
        p = case.space[k]
        low = r.as_number(bounds[0], f"provenance.box.{k}", p.low, p.high)
        high = r.as_number(bounds[1], f"provenance.box.{k}", low, p.high)
        if not low <= x <= high:
            r.problems.append(f"params.{k}: {x!r} is outside the searched box "
                              f"[{low!r}, {high!r}]")


def same_data(a: Any, b: Any) -> bool:
    """Equal as JSON data: a boolean is no number, one number written as 1 or 1.0 alike."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_data(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_data(a[k], b[k]) for k in a)
    return type(a) is type(b) and a == b


def load(path: str | Path, bound: Case | None = None) -> dict[str, Any]:
    """Reads and checks a counterexample file (bounded in size and depth, strict JSON, every
    field's type and range); one-line errors name the file and the field.  ``bound``: as
    :func:`check`'s."""
    p = Path(path)
    doc = load_json_object(p)
    if doc.get("format") != FORMAT:
        raise InputError(f"{shown(p)}: not a counterexample file (expected format "
                         f"{FORMAT!r})")
    check(doc, shown(p), bound)
    return doc


def params_of(doc: dict[str, Any]) -> dict[str, float]:
    """The scenario's parameters of a checked file (their hexadecimal forms)."""
    params = doc.get("params")
    if not isinstance(params, dict):
        raise InputError("counterexample: params: must be an object")
    return {k: FieldReader("counterexample").exact(v, f"params.{k}") for k, v in params.items()}


def model_param_problems(recorded: dict[str, Any], model: SafetyModel, where: str
                         ) -> list[str]:
    """The file's model parameters against the model's, in full: one missing (an empty set
    included) makes the file unusable; an extra or a changed one is a problem."""
    # As the writer has them: non-finite floats as null, tuples read back as lists.
    current = json.loads(json.dumps(json_ready(model_params(model))))
    missing = [k for k in current if k not in recorded]
    if missing:
        raise InputError(f"{where}: model_params: missing {', '.join(missing)} (a file "
                         f"records every parameter of model {model.name})")
    problems = [f"model_params: {k!r} is no parameter of model {model.name}"
                for k in recorded if k not in current]
    problems += [f"model_params.{k}: file {short(recorded[k])}, model {short(current[k])}"
                 for k in current if not same_data(recorded[k], current[k])]
    return problems


def replay(doc: dict[str, Any], trace: bool = False, plugin: str | None = None,
           where: str = "counterexample", bound: Case | None = None
           ) -> tuple[SimResult, dict[str, Any]]:
    """Checks the counterexample (:func:`check`), simulates it again (numeric backend) and
    compares bit for bit.  ``plugin``: the spec of the plug-in a file made with one records,
    from the command line (a file's plug-in is never taken from the file; its source digest
    is checked).  ``bound``: the case with the events of ``--events`` bound, for a file that
    records an events file (:func:`bound_case`).

    Returns the simulation result and ``{"identical": bool, "differences": {name: (recorded,
    replayed)}, "problems": [...], "objective": value, "contact": bool}``: ``identical`` is
    true iff nothing at all is wrong (no difference, no problem)."""
    if not isinstance(doc, dict):
        raise InputError(f"{where}: expected a JSON object")
    got = check(doc, where, bound)
    name = model_for_file(plugins.recorded(doc["provenance"]), plugin, doc["model"], where)
    model = get_model(name, got.case, got.profile)
    problems = got.problems + model_param_problems(doc["model_params"], model, where)
    horizon = None if got.steps is None else got.steps * got.dt
    box = Box.from_mapping({k: (v, v) for k, v in got.params.items()})
    sim = CaseSimulator(got.case, name, got.objective, box, profile=got.profile,
                        freq=got.freq, horizon=horizon, margin=got.margin)
    x = np.array([[got.params[k] for k in box.names]])
    res = sim.measures(x, trace=trace)
    value = float(sim.values_of(res, x)[0])
    row = res.row(0)
    differences: dict[str, tuple[float, float]] = {}
    if not _same(got.value, value):
        differences["objective"] = (got.value, value)
    for k in RECORDED:
        if not _same(got.measures[k], float(row[k])):
            differences[k] = (got.measures[k], float(row[k]))
    problems += [f"{k}: file {want!r}, replay {again!r}"
                 for k, (want, again) in differences.items()]
    contact = bool(row["contact"])
    if doc["contact"] != contact:
        problems.append(f"contact: file {str(doc['contact']).lower()}, replay "
                        f"{str(contact).lower()}")
    return res, {"identical": not problems, "differences": differences,
                 "problems": problems, "objective": value, "contact": contact}


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b
