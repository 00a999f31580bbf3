"""What a safety model sees and says, and the shape every model module fills in.

Geometry (DESIGN.md §4): straight road, lanes 3.5 m wide, vehicles axis-aligned rectangles.
``gap`` is the signed bumper-to-bumper longitudinal gap to a vehicle ahead
(``x_other - x_ego - (L_ego + L_other)/2``, negative = longitudinal overlap); ``lat_gap`` is the
signed side-to-side gap.  SI units inside: m, s, m/s, m/s².
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, ClassVar

from models.ops import Bool, Ops, Value
from models.profile import Profile

LANE_WIDTH = 3.5
"""m, lane width (spec/models.md, Notation)."""

GRAVITY = 9.81
"""m/s², the reference's value of g (JRC-FSM global_parameters)."""


@dataclass(frozen=True)
class VehicleShape:
    length: float = 4.3
    """m, bumper to bumper (spec/models.md: both default vehicles 4.3 m x 1.9 m)."""
    width: float = 1.9
    """m, side to side."""


@dataclass
class EgoObs:
    """The ego's own state at sample k."""

    speed: Value
    """m/s, longitudinal speed."""
    accel: Value
    """m/s², longitudinal acceleration over the last step (0 at the first sample)."""
    speed_error: Value
    """m/s, speed minus planned speed (kept as its own state by the default world, so that
    tracking the plan adds no interval dependency between speed and plan)."""
    shape: VehicleShape
    plan_speed: Value = 0.0
    """m/s, the planned (desired) speed."""
    lateral: Value = 0.0
    """m, lateral position of the ego's centre (its start lane's centre is y = 0)."""
    lateral_speed: Value = 0.0
    """m/s, lateral speed (left positive)."""
    escape_lanes: tuple[int, ...] = ()
    """Case-level fact: lanes the ego may change to (-1 right, +1 left); empty: none."""
    changing_lane: Bool = False
    """The ego has started its (single) lane change."""
    lane_change_elapsed: Value | None = None
    """s since the lane change started (negative: none); worlds with escape lanes."""


@dataclass
class TargetObs:
    """One other vehicle as seen from the ego at sample k."""

    gap: Value
    """m, signed bumper gap, positive when the other vehicle is ahead and clear."""
    centre_distance: Value
    """m, x_other - x_ego (centre to centre, signed)."""
    lon_sep: Value
    """m, signed longitudinal separation whichever vehicle is ahead (negative = overlap)."""
    lat_gap: Value
    """m, signed side-to-side gap (negative = lateral overlap)."""
    speed: Value
    """m/s, the other vehicle's longitudinal speed."""
    lat_speed_toward: Value
    """m/s, the other vehicle's lateral speed toward the ego (positive = approaching)."""
    ego_ahead: Bool
    """The ego's centre is ahead of the other vehicle's centre."""
    lateral: Value
    """m, lateral position of the other vehicle's centre (start lane of the ego: y = 0)."""
    visible: Bool
    """The ego perceives this vehicle (e.g. the stopped car of cut-out once revealed)."""
    shape: VehicleShape
    lateral_speed: Value = 0.0
    """m/s, its lateral speed (left positive)."""
    tested: Bool = True
    """Contact with this vehicle counts (default: always; the reference tests only the
    vehicle its model attends to)."""
    ttc_lat: Value | None = None
    """s, the reference's capped lateral TTC when the world has it precomputed (jrc)."""
    hazard: Bool = False
    """The vehicle is a hazard as soon as it is seen: a leader that brakes (its brake lights
    are on) or a stopped car in the lane.  The human-driver model reacts to it at once."""
    reference_cc_unsafe: bool = False
    """Case-level fact of the jrc profile: the reference's CC check for the following cases
    (CC_check_safety), which answers "unsafe" at every step."""


@dataclass
class Assessment:
    """A model's check of one target (and what its reaction would ask for)."""

    unsafe: Bool
    demand: Value
    """m/s², the deceleration the reaction asks for once the reaction delay is over."""
    stop_run: Bool | None = None
    """Reference CC only: the run ends after this step ("large TTC")."""
    pfs: Value | None = None
    """FSM only: proactive fuzzy surrogate safety metric in [0, 1]."""
    cfs: Value | None = None
    """FSM only: critical fuzzy surrogate safety metric in [0, 1]."""


@dataclass(frozen=True)
class ReactionParams:
    """How the common controller executes a model's reaction (spec/models.md, Safety models)."""

    reaction_time: float
    """s, delay between the first unsafe verdict and braking."""
    hold_decel: float
    """m/s², deceleration applied during the reaction delay (0 = hold speed)."""
    brake_jerk: float
    """m/s³, rate at which the deceleration builds up (inf = at once)."""
    max_decel: float
    """m/s², cap of the deceleration."""


class SafetyModel:
    """A check (is the situation safe?) plus a reaction (how hard to brake).

    Subclasses implement :meth:`assess` with ops-generic code only (no Python ``if`` on
    scenario values) and give their :class:`ReactionParams`.
    """

    name: ClassVar[str]
    diagnostics: ClassVar[tuple[str, ...]] = ()
    """Extra per-step outputs of the check (FSM: "pfs", "cfs")."""
    stays_safe_receding: ClassVar[bool] = False
    """Claim used to retire finished scenarios: if the ego is behind every vehicle, strictly
    slower, all speeds constant and lateral positions fixed, a "safe" verdict stays "safe" as
    the gaps grow.  True for RSS (d_lon fixed), FSM (PFS falls with the gap, CFS is 0 when not
    closing), CC (no closing, no overlap) and Reg157 (TTC infinite or growing)."""

    safe_when_ahead: ClassVar[bool] = False
    """Claim used by certification's ``passed`` exit: a target certainly behind the ego
    (``ego_ahead``, its centre behind the ego's) is judged safe, whatever else is observed of
    it.  True for every rule-based model: each masks its verdict with "not ego_ahead" (its
    ``assess`` is tested under intervals on a wide observation box)."""

    @property
    def reaction(self) -> ReactionParams:
        raise NotImplementedError

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        raise NotImplementedError

    direct: ClassVar[bool] = False
    """The model sets the acceleration itself every step (IDM) instead of check + reaction."""
    profiles: ClassVar[tuple[str, ...]] = ("default",)
    """Profiles the model runs in; only the reference's four models add "jrc" (the jrc profile
    reproduces the reference, which knows no other model)."""

    @property
    def changes_lanes(self) -> bool:
        """The model may start an evasive lane change (see :meth:`lane_change_request`)."""
        return False

    numeric_only: ClassVar[bool] = False
    """The model cannot be written with ops (the MPC solves QPs): numpy backend only."""

    def acceleration(self, ops: Ops, profile: Profile, ego: EgoObs,
                     targets: list[TargetObs]) -> tuple[Value, Bool]:
        """Direct models: (acceleration m/s², "interacting" flag) for this sample."""
        raise NotImplementedError

    def decide(self, ops: Ops, profile: Profile, ego: EgoObs, targets: list[TargetObs],
               memory: dict[str, Any] | None) -> tuple[Value, Bool, Bool | None,
                                                       dict[str, Any] | None]:
        """Direct models: (acceleration, interacting, lane-change request, memory).  Memory is
        per-scenario data the model carries from step to step (arrays, batch axis first)."""
        accel, interacting = self.acceleration(ops, profile, ego, targets)
        return accel, interacting, None, memory

    def lane_change_request(self, ops: Ops, profile: Profile, ego: EgoObs,
                            targets: list[TargetObs], assessments: list[Assessment],
                            lane: int) -> Bool:
        """Models that change lanes: start a lane change to ``lane`` at this sample."""
        return False

    def stops_runs(self, profile: Profile) -> bool:
        """The model can end a run early (the reference CC's "large TTC" stop)."""
        return False

    def following_distance(self, speed: Value, profile: Profile, ops: Ops | None = None
                           ) -> Value:
        """m, the model's own safe following distance at equal speeds (car-following, cut-out)."""
        raise NotImplementedError(f"{self.name} defines no following distance")

    # -- certification (interval backend; see models/invariants.py) ---------------------------
    def lateral_holds(self, lat_gap_high: Any, toward_low: Any = None) -> Any:
        """Rows whose check's lateral condition holds at every lateral gap ≤ ``lat_gap_high``
        (m), at every lateral speed toward the ego ≥ ``toward_low`` (m/s; None: any speed ≥ 0),
        and at the ego lane's centre; None: the model has no invariant."""
        return None

    def reacted_invariant(self, gap: Any, closing_speed: Any, decel_low: Any, dt: float,
                          hold_left: Any) -> Any:
        """Rows certainly in a forward-invariant set without contact (latched ego, one vehicle
        ahead at constant speed, the lateral condition holding for good)."""
        return None

    def cruise_invariant(self, ego_speed: Any, leader_speed: Any, dt: float,
                         hold_steps: int) -> Any:
        """Rows of a not-yet-latched, cruising ego that enter that set when they latch."""
        return None

    def brake(self, ops: Ops, decel: Value, demand: Value, freq: float) -> Value:
        """Next deceleration after the delay: jerk-limited build-up, capped, at most the demand.

        Evaluated as the reference does: ``min(min(decel + jerk / freq, max_decel), demand)``.
        """
        r = self.reaction
        return ops.minimum(ops.minimum(decel + r.brake_jerk / freq, r.max_decel), demand)
