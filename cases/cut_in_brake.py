"""cut_in_brake: the cut-in vehicle cuts in and then brakes abruptly (the seed paper's case).

cut_in's parameters plus ``a_brake`` (m/s², the cut-in vehicle's deceleration) and ``t_brake``
(s, how long it brakes, from the moment its centre reaches the ego lane's centre; it does not
reverse: braking ends at rest).  ``default`` profile only (the reference has no such case).
"""

from __future__ import annotations

from typing import Any

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild, float_range
from cases.cut_in import SPACE as CUT_IN_SPACE
from cases.cut_in import cut_in_vehicle, slower_cut_in
from models.base import SafetyModel
from models.ops import Ops
from models.world import ExactWorld

SPACE = ParameterSpace(
    (
        *CUT_IN_SPACE.parameters,
        Parameter("a_brake", "m/s²", 0.0, 10.0, "the cut-in vehicle's deceleration once in lane"),
        Parameter("t_brake", "s", 0.0, 10.0, "how long it brakes"),
    )
)


GRIDS = {
    "default": Grid(
        "default",
        (
            ("v_ego", (70.0, 90.0, 110.0, 130.0)),
            ("v_cut", (40.0, 70.0, 100.0)),
            ("dx0", float_range(1, 80, 6)),
            ("v_lat", (0.5, 1.0, 1.5)),
            ("a_brake", (3.0, 6.0, 9.0)),
            ("t_brake", (1.0, 3.0)),
        ),
        keep=slower_cut_in,
        description="cut-in then brake: 4 ego × 3 cut-in speeds (slower), 14 gaps, 3 lateral "
                    "speeds, 3 decelerations, 2 durations",
    ),
}


class CutInBrake(Case):
    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        vehicle = cut_in_vehicle(ops, theta, braking=(theta["a_brake"], theta["t_brake"]))
        return ExactWorld(ego_speed0=theta["v_ego"], plan_speed=theta["v_ego"],
                          others=[vehicle], n_steps=n_steps, freq=freq, rebuild=rebuild)


CASE = CutInBrake(
    name="cut_in_brake",
    description="a vehicle cuts in and then brakes abruptly",
    space=SPACE,
    grids=GRIDS,
    horizon=36.0,
    map_axes=("dx0", "v_lat"),
    boxes={"default": {"v_ego": (40.0, 130.0), "v_cut": (10.0, 100.0), "dx0": (1.0, 80.0),
                       "v_lat": (0.2, 2.0), "a_brake": (0.0, 9.0), "t_brake": (0.0, 5.0)}},
)
