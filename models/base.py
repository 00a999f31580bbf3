"""What a safety model sees and says, and the protocols every model and controller fills in.

Geometry: a straight road, lanes 3.5 m wide, vehicles axis-aligned rectangles (no heading:
every manoeuvre of the cases is a lateral translation, and the gaps stay closed forms).
``gap`` is the signed bumper-to-bumper longitudinal gap to a vehicle ahead
(``x_other - x_ego - (L_ego + L_other)/2``, negative = longitudinal overlap); ``lat_gap`` is the
signed side-to-side gap.  SI units inside: m, s, m/s, m/s².

The protocols.  A model is a :class:`SafetyRule` (a check plus a reaction that the common
controller executes) or a :class:`DirectController` (it sets the acceleration itself); a rule
may add the :class:`~models.invariants.CertificationLemmas` certification rests on, and either
a :class:`FollowingDistance`.  They are the public interface for plug-in models and
controllers, so they are kept small on purpose: each asks only for what the simulator, the
falsifier or the prover reads, and every member a model may leave out has a default, which a
class inherits by subclassing the protocol (recommended; a class that does not must define
every member itself).  A new capability gets a new small protocol rather than a wider one.

Conventions of every member: SI units; values are batches, batch axis first (one scenario, or
one parameter box, per row), of whichever backend ``ops`` is (numpy float64 arrays, CasADi
expressions or :class:`~models.interval.Interval` enclosures; :mod:`models.ops`), or plain
Python numbers that broadcast; a model branches on a value with ``ops.where``, never with a
Python ``if``, so that one definition runs under every backend.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

from models.ops import Bool, Ops, Value
from models.profile import Profile

LANE_WIDTH = 3.5
"""m, lane width (the reference's, and a common motorway lane)."""

GRAVITY = 9.81
"""m/s², the reference's value of g (JRC-FSM global_parameters)."""


@dataclass(frozen=True)
class VehicleShape:
    length: float = 4.3
    """m, bumper to bumper (the reference's passenger car, 4.3 m x 1.9 m)."""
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
    """The check's verdict: the situation with this target is unsafe."""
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
    """How the common controller (:mod:`models.controller`) executes a rule's reaction."""

    reaction_time: float
    """s, delay between the first unsafe verdict and braking."""
    hold_decel: float
    """m/s², deceleration applied during the reaction delay (0 = hold speed)."""
    brake_jerk: float
    """m/s³, rate at which the deceleration builds up (inf = at once)."""
    max_decel: float
    """m/s², cap of the deceleration."""


# --- the protocols ------------------------------------------------------------------------------


class ModelInfo(Protocol):
    """What the tool reads of every model and controller before it runs one."""

    @property
    def name(self) -> str:
        """The model's name in commands, outputs and evidence (unique among the models)."""
        ...

    @property
    def profiles(self) -> tuple[str, ...]:
        """Profiles the model runs in.  Only the reference's four models add "jrc": that
        profile reproduces the reference implementation, which knows no other model."""
        return ("default",)

    @property
    def direct(self) -> bool:
        """True for a :class:`DirectController`, False for a :class:`SafetyRule`."""
        ...

    @property
    def numeric_only(self) -> bool:
        """The model cannot be written with ``ops`` (the MPC solves QPs): it runs with the
        numpy backend only (no symbolic gradients, no certification)."""
        return False

    @property
    def changes_lanes(self) -> bool:
        """The model may start the ego's evasive lane change (in cases with an escape lane)."""
        return False


@runtime_checkable
class SafetyRule(ModelInfo, Protocol):
    """A rule with a reaction: a check of each other vehicle, executed by the common
    controller (latch at the first unsafe verdict, reaction delay, jerk-limited braking up to
    the demand; :mod:`models.controller`).  Required: ``name``, ``reaction``, ``assess``."""

    @property
    def direct(self) -> bool:
        return False

    @property
    def reaction(self) -> ReactionParams:
        """How the common controller executes the reaction (delay, hold, jerk, cap)."""
        ...

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        """The check of one other vehicle at one sample: unsafe flags and the deceleration the
        reaction asks for (m/s², ≥ 0), batch-shaped (or plain Python values that broadcast).
        ``profile`` holds the few flags by which the jrc profile differs (models/profile.py)."""
        ...

    @property
    def diagnostics(self) -> tuple[str, ...]:
        """Names of the extra per-step outputs ``assess`` fills in ("pfs", "cfs": FSM); their
        maxima become measures."""
        return ()

    @property
    def stays_safe_receding(self) -> bool:
        """Claim used to retire finished scenarios early (numeric backend): with the ego behind
        every vehicle, strictly slower, all speeds constant and lateral positions fixed, a
        "safe" verdict stays "safe" as the gaps grow.  False makes such runs go to the end."""
        return False

    def stops_runs(self, profile: Profile) -> bool:
        """The check can end a run early through ``Assessment.stop_run`` (the reference CC's
        "large TTC" stop, jrc profile only)."""
        return False

    def lane_change_request(self, ops: Ops, profile: Profile, ego: EgoObs,
                            targets: list[TargetObs], assessments: list[Assessment],
                            lane: int) -> Bool:
        """Models that change lanes (``changes_lanes``): start the lane change to ``lane``
        (−1 right, +1 left) at this sample; ``assessments`` are this sample's checks of
        ``targets``, in order.  Batch-shaped flags; the controller waits for the reaction
        delay and starts at most one lane change."""
        return False


@runtime_checkable
class DirectController(ModelInfo, Protocol):
    """A controller that sets the ego's acceleration itself at every step (IDM, the MPC): no
    latch and no reaction delay.  Required: ``name``, ``decide``."""

    @property
    def direct(self) -> bool:
        return True

    def decide(self, ops: Ops, profile: Profile, ego: EgoObs, targets: list[TargetObs],
               memory: dict[str, Any] | None) -> tuple[Value, Bool, Bool | None,
                                                       dict[str, Any] | None]:
        """One control step: (acceleration m/s² over the next step, "interacting" flags
        (reported as the unsafe verdict; the first one is ``first_unsafe_time``), a request to
        start the lane change to ``ego.escape_lanes[0]`` or None, the memory for the next
        step).  ``memory`` is per-scenario data the controller carries from step to step (a
        dict of arrays, batch axis first; None at the first step of a run); the simulator
        keeps it aligned when finished scenarios leave the batch."""
        ...


SafetyModel = SafetyRule | DirectController
"""Any model the simulator runs (``isinstance(x, SafetyModel)`` works at run time)."""


@runtime_checkable
class FollowingDistance(Protocol):
    """Models whose own safe following distance places the leader at the start of a case
    (car_following, cut_out)."""

    def following_distance(self, speed: Value, profile: Profile, ops: Ops | None = None
                           ) -> Value:
        """m, the safe following distance behind a leader at the ego's ``speed`` (m/s, equal
        speeds); ``ops`` None: numpy."""
        ...
