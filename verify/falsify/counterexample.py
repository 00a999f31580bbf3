"""Counterexamples: written as JSON with exact floats, replayed bit for bit (exported as
OpenSCENARIO by :mod:`verify.falsify.xosc`).

A counterexample file holds what it takes to rerun the scenario and what the run gave: the
case, model (with its parameters), profile, dt and horizon, the parameter vector (each float
as its shortest round-tripping decimal *and* its hexadecimal form, so nothing is lost whatever
the reader), the objective with its value and threshold, the contact time and impact speed,
and the provenance (package version, seed, method, budget, simulations spent).  ``replay``
simulates it again with the numeric simulator and compares every recorded number with ``==``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify import plugins
from verify.api.provenance import provenance
from verify.api.simulate import SimResult
from verify.box import Box
from verify.falsify.objectives import OBJECTIVES
from verify.falsify.search import FalsifyResult
from verify.falsify.simulator import CaseSimulator
from verify.inputs import load_json_object
from verify.registry import get_case, get_model, get_profile, model_for_file
from verify.report.files import write_json

FORMAT = "cutin-counterexample/1"
RECORDED = ("robustness", "contact_time", "impact_speed", "min_ttc", "max_deceleration")
"""The measures a replay must reproduce exactly (beside the objective's value)."""


def _exact(x: float) -> dict[str, Any]:
    x = float(x)
    return {"value": x if math.isfinite(x) else None, "hex": x.hex()}


def _from_exact(entry: Any, what: str) -> float:
    if isinstance(entry, dict) and isinstance(entry.get("hex"), str):
        try:
            return float.fromhex(entry["hex"])
        except ValueError:
            raise InputError(f"{what}: bad hexadecimal float {entry['hex']!r}") from None
    if isinstance(entry, (int, float)) and not isinstance(entry, bool):
        return float(entry)
    raise InputError(f"{what}: expected a number or {{\"value\", \"hex\"}}")


def document(result: FalsifyResult) -> dict[str, Any]:
    """The counterexample file of a falsification's result (its best point, already replayed
    by the numeric simulator)."""
    if result.replay is None:
        raise InputError("a black-box result has no numeric replay to write as a "
                         "counterexample")
    assert result.replayed_value is not None  # set with the replay
    row = result.replay.row(0)
    prov = result.provenance
    return {
        "format": FORMAT,
        "case": result.case,
        "model": result.model,
        "model_params": prov.get("model_params", {}),
        "profile": prov.get("profile", "default"),
        "dt": prov.get("dt", 0.1),
        "freq": getattr(result, "freq", 1.0 / prov.get("dt", 0.1)),
        "steps": prov.get("steps"),
        "params": {k: _exact(v) for k, v in result.best_params.items()},
        "objective": {"name": result.objective, "threshold": result.threshold,
                      "margin": prov.get("margin", 0.5),
                      **_exact(result.replayed_value)},
        "falsified": bool(result.falsified),
        "contact": bool(row["contact"]),
        "measures": {k: _exact(row[k]) for k in RECORDED},
        "provenance": {k: v for k, v in prov.items() if k not in ("model_params",)}
        | {"simulations": result.simulations,
           "first_falsification": result.first_falsification},
    }


def write(path: Path, doc: dict[str, Any]) -> None:
    write_json(path, doc)


def load(path: str | Path) -> dict[str, Any]:
    """Reads and checks a counterexample file; one-line errors name the culprit."""
    p = Path(path)
    doc = load_json_object(p)
    if doc.get("format") != FORMAT:
        raise InputError(f"{p}: not a counterexample file (expected format {FORMAT!r})")
    _check_document(doc, str(p))
    return doc


def _check_document(doc: dict[str, Any], where: str) -> None:
    """Types and ranges of every field replay reads; one-line errors name the field."""
    for key in ("case", "model", "profile", "dt", "params", "objective", "measures"):
        if key not in doc:
            raise InputError(f"{where}: missing {key!r}")
    for key in ("case", "model", "profile"):
        if not isinstance(doc[key], str):
            raise InputError(f"{where}: {key!r} must be a name")
    dt = doc["dt"]
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not 0.001 <= dt <= 0.1:
        raise InputError(f"{where}: 'dt' must be a time step in [0.001, 0.1] s")
    steps = doc.get("steps")
    if steps is not None and (isinstance(steps, bool) or not isinstance(steps, int)
                              or steps < 1):
        raise InputError(f"{where}: 'steps' must be a positive whole number")
    if not isinstance(doc.get("model_params", {}), dict):
        raise InputError(f"{where}: 'model_params' must be an object")
    if not isinstance(doc["params"], dict) or not doc["params"]:
        raise InputError(f"{where}: 'params' must be an object of parameter values")
    for k, v in doc["params"].items():
        _from_exact(v, f"{where}: params.{k}")
    obj = doc["objective"]
    if not isinstance(obj, dict) or obj.get("name") not in OBJECTIVES:
        raise InputError(f"{where}: 'objective' must be an object whose name is one of "
                         f"{', '.join(OBJECTIVES)}")
    _from_exact(obj, f"{where}: objective")
    margin = obj.get("margin", 0.5)
    if isinstance(margin, bool) or not isinstance(margin, (int, float)) or margin < 0:
        raise InputError(f"{where}: objective.margin must be a number >= 0")
    measures = doc["measures"]
    if not isinstance(measures, dict) or set(RECORDED) - set(measures):
        raise InputError(f"{where}: 'measures' must record {', '.join(RECORDED)}")
    for k in RECORDED:
        _from_exact(measures[k], f"{where}: measures.{k}")


def params_of(doc: dict[str, Any]) -> dict[str, float]:
    return {k: _from_exact(v, f"params.{k}") for k, v in doc["params"].items()}


def replay(doc: dict[str, Any], trace: bool = False, plugin: str | None = None
           ) -> tuple[SimResult, dict[str, Any]]:
    """Simulates the counterexample again (numeric backend) and compares bit for bit.
    ``plugin``: the spec of the plug-in a file made with one records, from the command line
    (a file's plug-in is never taken from the file; its source digest is checked).

    Returns the simulation result and ``{"identical": bool, "differences": {name: (recorded,
    replayed)}, "objective": value}``."""
    case = get_case(doc["case"])
    profile = get_profile(doc["profile"])
    name = model_for_file(plugins.recorded(doc.get("provenance")), plugin, doc["model"],
                          "counterexample")
    model = get_model(name, case, profile)
    recorded_params = doc.get("model_params") or {}
    # (as JSON has them: tuples read back as lists)
    current = json.loads(json.dumps(provenance(case, model, profile, 10.0, None)
                                    ["model_params"]))
    if recorded_params and current != recorded_params:
        changed = sorted(k for k in set(current) | set(recorded_params)
                         if current.get(k) != recorded_params.get(k))
        raise InputError(f"model {model.name}: its parameters differ from the file's "
                         f"({', '.join(changed) or 'structure'}); cannot replay")
    dt = float(doc["dt"])
    # The rate the run used (dt = 1/freq may not invert exactly for every rate).
    freq = float(doc["freq"]) if isinstance(doc.get("freq"), (int, float)) else 1.0 / dt
    params = params_of(doc)
    steps = doc.get("steps")
    horizon = None if steps is None else int(steps) * dt
    box = Box.from_mapping({k: (v, v) for k, v in params.items()})
    obj = doc["objective"]
    sim = CaseSimulator(case, name, obj["name"], box, profile=profile, freq=freq,
                        horizon=horizon, margin=float(obj.get("margin", 0.5)))
    x = np.array([[params[k] for k in box.names]])
    res = sim.measures(x, trace=trace)
    value = float(sim.values_of(res, x)[0])
    row = res.row(0)
    differences: dict[str, tuple[float, float]] = {}
    want = _from_exact(obj, "objective")
    if not _same(want, value):
        differences["objective"] = (want, value)
    for k in RECORDED:
        w = _from_exact(doc["measures"][k], f"measures.{k}")
        if not _same(w, float(row[k])):
            differences[k] = (w, float(row[k]))
    return res, {"identical": not differences, "differences": differences,
                 "objective": value, "contact": bool(row["contact"])}


def _same(a: float, b: float) -> bool:
    return (math.isnan(a) and math.isnan(b)) or a == b
