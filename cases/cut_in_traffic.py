"""cut_in_traffic: the cut-in, plus a vehicle in the escape lane (adjacent traffic).

cut_in's parameters (the cut-in comes from the left lane) plus ``dx_adj`` (m) and ``v_adj``
(km/h): a vehicle at constant speed in the right lane, the lane the ego may escape to; and
cut_in_brake's ``a_brake`` (m/s²) and ``t_brake`` (s), 0 by default (the cut-in keeps its
speed), so that the case spans the whole logical scenario.
``dx_adj >= 0``: it is ahead, ``dx_adj`` from the ego's front bumper to its rear bumper;
``dx_adj < 0``: it is behind, ``|dx_adj|`` from its front bumper to the ego's rear bumper (a
vehicle approaching from behind when it is faster).  The left lane, where the cut-in came from,
is not an escape (its traffic is unknown).  ``default`` profile only.
"""

from __future__ import annotations

from typing import Any

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild, float_range
from cases.cut_in import SPACE as CUT_IN_SPACE
from cases.cut_in import cut_in_vehicle, slower_cut_in
from models.base import LANE_WIDTH, SafetyModel, VehicleShape
from models.ops import Ops
from models.world import ExactWorld, ScriptedVehicle

ESCAPE_LANE = -1
"""The right lane."""

SPACE = ParameterSpace(
    (
        *CUT_IN_SPACE.parameters,
        Parameter("dx_adj", "m", -300.0, 300.0,
                  "escape-lane vehicle: gap ahead (>= 0) or behind (< 0) the ego"),
        Parameter("v_adj", "km/h", 0.0, 250.0, "escape-lane vehicle's speed"),
        # cut_in_brake's braking, so that the escape-lane case spans the whole logical
        # scenario (8 parameters; 0 by default: the cut-in keeps its speed).
        Parameter("a_brake", "m/s²", 0.0, 10.0, "the cut-in vehicle's deceleration once in lane",
                  default=0.0),
        Parameter("t_brake", "s", 0.0, 10.0, "how long it brakes", default=0.0),
    )
)


def _grid(name: str, adjacent: tuple[tuple[float, ...], tuple[float, ...]], text: str) -> Grid:
    return Grid(
        name,
        (
            ("v_ego", (70.0, 90.0, 110.0, 130.0)),
            ("v_cut", (10.0, 40.0, 70.0, 100.0)),
            ("dx0", float_range(1, 60, 4)),
            ("v_lat", (0.5, 1.0, 1.5)),
            ("dx_adj", adjacent[0]),
            ("v_adj", adjacent[1]),
            ("a_brake", (0.0,)),
            ("t_brake", (0.0,)),
        ),
        keep=slower_cut_in,
        description=text,
    )


GRIDS = {
    "free": _grid("free", ((-250.0,), (60.0,)),
                  "escape lane free (its only vehicle 250 m behind, at 60 km/h)"),
    "rear-approach": _grid("rear-approach", ((-10.0, -40.0), (150.0, 160.0)),
                           "a vehicle 10 m or 40 m behind in the escape lane, at 150 or "
                           "160 km/h"),
    "default": _grid("default", ((-250.0, -40.0, -10.0, 40.0), (60.0, 160.0)),
                     "escape-lane vehicle ahead, behind or approaching from behind"),
}


class CutInTraffic(Case):
    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        shape = VehicleShape()
        dx, v_adj = theta["dx_adj"], theta["v_adj"]
        # Signed bumper gap convention of the simulator (x_other − x_ego − L): behind means
        # dx_adj − 2 L (its front |dx_adj| behind the ego's rear).
        gap0 = ops.where(dx >= 0, dx, dx - 2 * shape.length)
        adjacent = ScriptedVehicle(
            front=lambda ops_, t: gap0 + (v_adj - theta["v_ego"]) * t,
            speed=lambda ops_, t: v_adj,
            lateral=lambda ops_, t: ops_.full(v_adj, ESCAPE_LANE * LANE_WIDTH),
            lateral_speed=lambda ops_, t: ops_.full(v_adj, 0.0),
            lateral_settled=lambda ops_, t: True,
            name="adjacent",
        )
        cut_in = cut_in_vehicle(ops, theta, braking=(theta["a_brake"], theta["t_brake"]))
        return ExactWorld(ego_speed0=theta["v_ego"], plan_speed=theta["v_ego"],
                          others=[cut_in, adjacent], n_steps=n_steps,
                          freq=freq, escape_lanes=(ESCAPE_LANE,), rebuild=rebuild)


CASE = CutInTraffic(
    name="cut_in_traffic",
    description="a cut-in with a vehicle in the escape lane (ahead or approaching from behind)",
    space=SPACE,
    grids=GRIDS,
    horizon=36.0,
    map_axes=("dx0", "v_lat"),
    boxes={"default": {"v_ego": (40.0, 130.0), "v_cut": (10.0, 100.0), "dx0": (1.0, 60.0),
                       "v_lat": (0.2, 2.0), "dx_adj": (-100.0, 100.0),
                       "v_adj": (40.0, 160.0), "a_brake": (0.0, 9.0),
                       "t_brake": (0.0, 5.0)}},
)
