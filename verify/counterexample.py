"""Counterexamples: written as JSON with exact floats, replayed bit for bit, exported as
OpenSCENARIO.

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


def document(result: Any) -> dict[str, Any]:
    """The counterexample file of a :class:`verify.falsify.FalsifyResult` (its best point,
    already replayed by the numeric simulator)."""
    if result.replay is None:
        raise InputError("a black-box result has no numeric replay to write as a "
                         "counterexample")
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
    from verify.io import write_json

    write_json(path, doc)


def load(path: str | Path) -> dict[str, Any]:
    """Reads and checks a counterexample file; one-line errors name the culprit."""
    from verify.inputs import load_json_object

    p = Path(path)
    doc = load_json_object(p)
    if doc.get("format") != FORMAT:
        raise InputError(f"{p}: not a counterexample file (expected format {FORMAT!r})")
    _check_document(doc, str(p))
    return doc


def _check_document(doc: dict[str, Any], where: str) -> None:
    """Types and ranges of every field replay reads; one-line errors name the field."""
    from verify.falsify import OBJECTIVES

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


def replay(doc: dict[str, Any], trace: bool = False) -> tuple[Any, dict[str, Any]]:
    """Simulates the counterexample again (numeric backend) and compares bit for bit.

    Returns the simulation result and ``{"identical": bool, "differences": {name: (recorded,
    replayed)}, "objective": value}``."""
    from verify import run as api
    from verify.falsify import Box, CaseSimulator

    case = api.get_case(doc["case"])
    profile = api.get_profile(doc["profile"])
    model = api.get_model(doc["model"], case, profile)
    recorded_params = doc.get("model_params") or {}
    # (as JSON has them: tuples read back as lists)
    current = json.loads(json.dumps(api.provenance(case, model, profile, 10.0, None)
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
    sim = CaseSimulator(case, model.name, obj["name"], box, profile=profile, freq=freq,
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


# --- OpenSCENARIO --------------------------------------------------------------------------------


def export_xosc(doc: dict[str, Any], target: Path) -> dict[str, Any]:
    """Writes the counterexample as an OpenSCENARIO 1.2 file (scenariogeneration) and
    validates it against the schema that package ships.

    Every vehicle — the ego included — follows the trajectory the numeric replay gave (world
    coordinates, x along the road, y to the left, the ego starting at the origin; polyline
    vertices at every sample with their times), so a player reproduces the counterexample;
    to test another driving function, replace the ego's trajectory action by its controller.
    The straight road of the cases is described by the file's header (no road network file:
    the positions are world positions)."""
    from scenariogeneration import xosc

    from models.base import VehicleShape

    res, check = replay(doc, trace=True)
    tr = res.trace
    row = res.row(0)
    end = len(tr.time) if not row["contact"] else round(row["contact_time"] / doc["dt"]) + 1
    times = [float(t) for t in tr.time[:end]]
    shape = VehicleShape()
    names = ["Ego"] + [f"Other{i}" for i in range(_n_others(tr))]
    entities = xosc.Entities()
    catalog = xosc.Catalog()
    bbox = xosc.BoundingBox(shape.width, shape.length, 1.5, 0.0, 0.0, 0.75)
    axle = xosc.Axle(0.5, 0.6, 1.8, 3.1, 0.3)
    for name in names:
        car = xosc.Vehicle(name.lower(), xosc.VehicleCategory.car, bbox, axle, axle,
                           70.0, 10.0, 10.0)
        entities.add_scenario_object(name, car)
    init = xosc.Init()
    story_acts = xosc.Story("cut_in_counterexample")
    act = xosc.Act("replay", xosc.ValueTrigger(
        "start", 0, xosc.ConditionEdge.none,
        xosc.SimulationTimeCondition(0, xosc.Rule.greaterThan)))
    for name, prefix in zip(names, ["ego"] + [f"other{i}" for i in range(len(names) - 1)]):
        x = tr[f"{prefix}_x"][0, :end]
        y = tr[f"{prefix}_y"][0, :end]
        v = tr["ego_v" if prefix == "ego" else f"{prefix}_v"][0, :end]
        init.add_init_action(name, xosc.TeleportAction(xosc.WorldPosition(
            float(x[0]), float(y[0]), 0.0, 0.0, 0.0, 0.0)))
        init.add_init_action(name, xosc.AbsoluteSpeedAction(
            float(v[0]), xosc.TransitionDynamics(xosc.DynamicsShapes.step,
                                                 xosc.DynamicsDimension.time, 0.0)))
        positions = [xosc.WorldPosition(float(xi), float(yi), 0.0, 0.0, 0.0, 0.0)
                     for xi, yi in zip(x, y)]  # straight road: heading 0
        trajectory = xosc.Trajectory(f"{prefix}_trajectory", False)
        trajectory.add_shape(xosc.Polyline(times, positions))
        follow = xosc.FollowTrajectoryAction(
            trajectory, xosc.FollowingMode.position, xosc.ReferenceContext.absolute, 1, 0)
        event = xosc.Event(f"{prefix}_follow", xosc.Priority.override)
        event.add_action(f"{prefix}_follow", follow)
        event.add_trigger(xosc.ValueTrigger(
            f"{prefix}_start", 0, xosc.ConditionEdge.none,
            xosc.SimulationTimeCondition(0, xosc.Rule.greaterThan)))
        maneuver = xosc.Maneuver(f"{prefix}_maneuver")
        maneuver.add_event(event)
        group = xosc.ManeuverGroup(f"{prefix}_group")
        group.add_actor(name)
        group.add_maneuver(maneuver)
        act.add_maneuver_group(group)
    story_acts.add_act(act)
    storyboard = xosc.StoryBoard(init, xosc.ValueTrigger(
        "stop", 0, xosc.ConditionEdge.rising,
        xosc.SimulationTimeCondition(times[-1] + 1.0, xosc.Rule.greaterThan), "stop"))
    storyboard.add_story(story_acts)
    params = params_of(doc)
    description = (f"cutin-verifier counterexample: {doc['case']}, {doc['model']} "
                   f"({doc['profile']}); " + ", ".join(f"{k}={v!r}" for k, v in params.items())
                   + f"; {doc['objective']['name']} = {check['objective']!r}")
    road = xosc.RoadNetwork(roadfile="", scenegraph="")
    scenario = xosc.Scenario(description, "cutin-verifier", xosc.ParameterDeclarations(),
                             entities, storyboard, road, catalog, osc_minor_version=2)
    from verify.io import atomic_path

    with atomic_path(target) as tmp:
        scenario.write_xml(str(tmp))
        valid, error = validate_xosc(tmp)
        if not valid:
            raise InputError(f"export-xosc: the written file fails the OpenSCENARIO schema "
                             f"({error})")
    return {"file": str(target), "valid": True, "vehicles": len(names),
            "samples": len(times), "replay_identical": check["identical"]}


def _n_others(trace: Any) -> int:
    n = 0
    while f"other{n}_x" in trace.series:
        n += 1
    return n


def schema_path(minor: int = 2) -> Path:
    """The OpenSCENARIO 1.x schema shipped with scenariogeneration (its ``schemas``
    folder, installed beside the package)."""
    import scenariogeneration

    return Path(scenariogeneration.__file__).parent.parent / "schemas" / \
        f"OpenSCENARIO_1_{minor}.xsd"


def validate_xosc(path: Path) -> tuple[bool, str]:
    import xmlschema

    schema = xmlschema.XMLSchema(str(schema_path()))
    try:
        schema.validate(str(path))
    except xmlschema.XMLSchemaValidationError as err:
        return False, str(err.reason)
    return True, ""
