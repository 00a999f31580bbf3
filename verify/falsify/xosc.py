"""A counterexample as OpenSCENARIO 1.2 (scenariogeneration), validated against the schema
that package ships."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cases import Case, InputError
from verify.falsify.counterexample import params_of, replay
from verify.report.falsify import export_refused, verdict
from verify.report.files import atomic_path


def export_xosc(doc: dict[str, Any], target: Path, plugin: str | None = None,
                where: str = "counterexample", bound: Case | None = None) -> dict[str, Any]:
    """Writes the counterexample as an OpenSCENARIO 1.2 file (scenariogeneration) and
    validates it against the schema that package ships.

    Every vehicle — the ego included — follows the trajectory the numeric replay gave (world
    coordinates, x along the road, y to the left, the ego starting at the origin; polyline
    vertices at every sample with their times), so a player reproduces the counterexample;
    to test another driving function, replace the ego's trajectory action by its controller.
    The straight road of the cases is described by the file's header (no road network file:
    the positions are world positions).  ``plugin``, ``where``, ``bound`` (the events of
    ``--events``): as :func:`replay`'s.

    What replay refuses is not exported: nothing is written, and the result says
    ``"replay_identical": false`` with the replay's problems."""
    from scenariogeneration import xosc

    from models.base import VehicleShape

    res, check = replay(doc, trace=True, plugin=plugin, where=where, bound=bound)
    if not check["identical"]:
        return export_refused(check)
    tr = res.trace
    assert tr is not None  # replayed with its trace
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
    with atomic_path(target) as tmp:
        scenario.write_xml(str(tmp))
        valid, error = validate_xosc(tmp)
        if not valid:
            raise InputError(f"export-xosc: the written file fails the OpenSCENARIO schema "
                             f"({error})")
    return {"file": str(target), "valid": True, "vehicles": len(names),
            "samples": len(times), "replay_identical": True, "verdict": verdict(check),
            "problems": []}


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
