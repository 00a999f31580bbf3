"""Generated highD-format recordings with planted, labelled events (docs/highd.md, "Generator").

Background traffic (cars and trucks, each lane its own speeds) drives through the recorded
stretch by the car-following law of ``verify.highd.traffic`` and never changes lanes.  Between
it the generator plants groups of vehicles, each with one scripted lateral manoeuvre whose
outcome is known (``KINDS``):

- ``cut_in``: C changes into the lane of a follower F and becomes its preceding vehicle, with
  both lanes stable for at least 2·MIN_STABLE before and after the change and the gap well
  inside (0, MAX_GAP) (``verify.highd.rule``): a cut-in by the rule, unambiguously;
- ``lane_change_empty``: a lane change into a lane where nobody follows within 2·MAX_GAP;
- ``cut_out``: C leaves the lane ahead of F into a lane where nobody follows within 2·MAX_GAP;
- ``flicker``: a vehicle rides the marking, its centre (and laneId) crossing it for half a
  second at a time, never MIN_STABLE in the other lane; a vehicle follows in that lane;
- ``enter_mid``, ``leave_mid``: a lane change whose laneId switches 0.2 s after the vehicle
  enters the recording or 0.2 s before it leaves (a follower behind): no stable lane before or
  after within the recording.

Each group gets room: the planted vehicles are placed so that nobody of another group comes
within ``SEPARATION`` of them while they matter, and no background vehicle enters their lanes
for a while before and after (so none is ahead or behind within reach).  The room is planned
with constant speeds; the noise-free simulation is then checked against the rule for every
planted group (``check``), and a group that does not come out as planned (a background vehicle
too near, a follower that braked its gap away) loses its manoeuvre and the traffic is simulated
again, so every lane change of a recording is a planted, checked event.

The labels (``PlantedEvent``) come from the noise-free simulation: for a cut-in the reference
instant of ``verify.highd.instant`` applied to C's lateral speed toward F's lane over the
manoeuvre, and F's speed, C's speed and the bumper gap at that frame.  Measurement noise
(``Noise``) is added to what is written only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from verify.highd import instant, rule, schema, traffic, writer
from verify.highd.traffic import DT, FRAME_RATE, LANE_WIDTH, LANES, STRETCH, Fleet
from verify.highd.writer import Rows

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

KINDS = ("cut_in", "lane_change_empty", "cut_out", "flicker", "enter_mid", "leave_mid")
"""The planted events' kinds; all but ``cut_in`` are no cut-in by the rule."""

NEGATIVES = KINDS[1:]

EVENTS_FILE = "plantedEvents"
"""``NN_plantedEvents.csv``: the labels, our own file beside the recording (not highD's)."""

EVENT_COLUMNS = ("kind", "vehicle_id", "follower_id", "frame", "v_ego", "v_cut", "dx0", "v_lat")

WARM_UP = 40.0
"""s simulated before the first frame, so that the stretch is full of traffic at frame 1."""

SEPARATION = 2.3 * rule.MAX_GAP
"""m kept between the vehicles of two planted groups while either matters (more than the
2·MAX_GAP a negative's empty lane promises)."""

STABLE = 2 * rule.MIN_STABLE
"""s: a cut-in's lanes are stable at least this long before and after the change."""

EDGE = 0.2
"""s between entering (leaving) the recording and the laneId's switch of enter_mid
(leave_mid): well under MIN_STABLE."""

V_BACKGROUND = (80.0, 140.0)
"""km/h, the slowest and fastest desired speed of background traffic."""

TRUCK_SHARE = (0.3, 0.1, 0.0)
"""Share of trucks among background vehicles by lane (right, middle, left)."""

CAR_SPEEDS = ((90.0, 110.0), (105.0, 125.0), (120.0, 140.0))
"""km/h, background cars' desired speeds by lane; trucks drive 80-90 km/h."""

_U_REF = math.acos(1 - 2 * instant.PLATEAU_SHARE) / (2 * math.pi)
"""The share of a raised-cosine lane change at which its speed reaches the reference share of
its peak (0.40): where the labels' reference instant falls, for planning the gaps."""


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the measurement noise added to the written values (independent
    per row, Gaussian); highD's own values come from smoothed tracks, so keep them modest."""

    position: float = 0.05
    """m, on x and y."""
    velocity: float = 0.05
    """m/s, on xVelocity and yVelocity."""
    acceleration: float = 0.05
    """m/s², on xAcceleration and yAcceleration."""


NO_NOISE = Noise(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Settings:
    minutes: float = 17.0
    """min recorded (highD's recordings last about 17)."""
    seed: int = 0
    noise: Noise = field(default_factory=Noise)
    flow: float = 2_200.0
    """vehicles/h per lane of background traffic (arrivals; fewer enter where planted
    manoeuvres keep their lanes free)."""
    cut_ins: int | None = None
    """planted cut-ins, with one event of each negative kind, as close in time as they fit;
    None: plant events (two cut-ins to one negative) every ``spacing`` s per direction until
    the recording is full."""
    spacing: float = 45.0
    """s, the least time between two planted groups of one direction when filling (their room
    keeps background traffic out of two lanes for a while)."""


@dataclass(frozen=True)
class PlantedEvent:
    """One planted event.  For ``cut_in``: ``frame`` the reference instant and v_ego, v_cut
    (km/h), dx0 (m), v_lat (m/s) the true values there; for the other kinds ``frame`` is the
    frame the manoeuvre starts (before the vehicle's first frame for enter_mid) and the four
    numbers are 0."""

    kind: str
    vehicle_id: int
    follower_id: int
    """0 where there is none."""
    frame: int
    v_ego: float = 0.0
    v_cut: float = 0.0
    dx0: float = 0.0
    v_lat: float = 0.0


@dataclass(frozen=True)
class Generated:
    """A generated recording: its labels and the noise-free rows behind them."""

    number: int
    events: tuple[PlantedEvent, ...]
    truth: Rows
    """noise-free rows, ordered by id then frame (as written, before noise and rounding)."""
    columns: dict[str, np.ndarray]
    """the tracks' columns as written."""
    vehicles: dict[str, np.ndarray]
    """the tracksMeta's columns as written."""
    frames: int
    manoeuvres: dict[int, tuple[int, int]]
    """vehicle id -> (first, last) frame of its scripted manoeuvre (may lie outside its
    track)."""
    dropped: int
    """planted groups that did not come out as planned and lost their manoeuvre."""
    seconds: float
    """s the generation took (simulation and columns, not the writing)."""

    @property
    def rows(self) -> int:
        return int(self.truth.id.size)


# --- planning ---------------------------------------------------------------------------------


@dataclass
class _Member:
    lane: int
    s: float
    """m, centre at the group's time t0."""
    v: float
    """m/s, desired and initial speed."""
    length: float
    width: float
    truck: bool
    kind: int = traffic.NO_MANOEUVRE
    start: float = 0.0
    """s after t0 that the manoeuvre starts."""
    duration: float = 1.0
    side: int = 1


@dataclass
class _Group:
    kind: str
    direction: int
    members: list[_Member]
    mover: int
    """index in members of the vehicle that manoeuvres."""
    follower: int
    """index in members of the follower, -1 where none."""
    window: tuple[float, float]
    """s relative to t0 over which the group's vehicles matter (in the recording)."""
    empty_lane: int
    """the lane a negative moves into, kept free of background traffic SEPARATION behind the
    group (-1: none)."""
    t0: float = 0.0
    fleet_index: list[int] = field(default_factory=list)
    spawn: float = 0.0

    def lanes(self) -> set[int]:
        out = {m.lane for m in self.members}
        out |= {m.lane + m.side for m in self.members if m.kind != traffic.NO_MANOEUVRE}
        return out

    def position(self, i: int, t: float) -> float:
        m = self.members[i]
        return m.s + m.v * (t - self.t0)


def _kmh(value: float) -> float:
    return value / 3.6


def _vehicle(rng: np.random.Generator, speed: float, truck_share: float) -> tuple[float, float,
                                                                                  bool]:
    """(length m, width m, truck) of a vehicle; trucks only at up to 95 km/h."""
    truck = speed <= _kmh(95.0) and rng.random() < truck_share
    if truck:
        return round(float(rng.uniform(10.0, 18.0)), 2), 2.5, True
    return round(float(rng.uniform(4.0, 5.0)), 2), round(float(rng.uniform(1.8, 2.0)), 2), False


def _lanes_pair(rng: np.random.Generator) -> tuple[int, int]:
    """(the lane moved into, the side the mover comes from: +1 left, -1 right)."""
    target = int(rng.integers(0, LANES))
    sides = [s for s in (1, -1) if 0 <= target + s < LANES]
    return target, int(rng.choice(sides))


def _plan_cut_in(rng: np.random.Generator, share: tuple[float, float]) -> _Group | None:
    """A cut-in of C from lane B into lane A ahead of F, or None if the draw is infeasible.

    t0 is 2·MIN_STABLE before the manoeuvre starts; both must be in the recording from t0 to
    2·MIN_STABLE after it ends, so the whole bell and the stable lanes are recorded.
    """
    v_lat = 0.3 + 2.2 * share[0]
    duration = 2 * LANE_WIDTH / v_lat
    # a slow lane change takes long: only a slow pair stays on the stretch throughout
    fastest = min(130.0, 3.6 * (STRETCH - 50.0) / (duration + 2 * STABLE))
    if fastest < 40.0:
        return None
    v_f = _kmh(float(rng.uniform(40.0, fastest)))
    v_c = v_f + _kmh(float(rng.uniform(-25.0, 25.0)))
    dx0 = 5.0 + 55.0 * share[1]
    if not _kmh(35.0) <= v_c <= _kmh(140.0):
        return None
    dv = v_c - v_f
    tau_ref = _U_REF * duration
    gap_start = dx0 - dv * tau_ref
    gap_cross = dx0 + dv * (0.5 - _U_REF) * duration
    gap_t0 = gap_start - dv * STABLE
    # C ahead of F throughout, the crossing gap well inside (0, MAX_GAP), and F able to keep
    # clear of a slower C with 4 m/s² of its 8
    if min(gap_start, gap_t0) < 2.0 or not 3.0 <= gap_cross <= 0.7 * rule.MAX_GAP:
        return None
    if dv < 0 and dx0 - 3.0 < dv**2 / (2 * 4.0):
        return None
    len_f, wid_f, truck_f = _vehicle(rng, v_f, 0.2)
    len_c, wid_c, truck_c = _vehicle(rng, v_c, 0.15)
    span = duration + 2 * STABLE
    slack = STRETCH - 4.0 - len_f - gap_t0 - len_c - max(v_c, v_f) * span
    if slack < 0:
        return None
    target, side_from = _lanes_pair(rng)
    rear_f = 2.0 + float(rng.uniform(0.0, slack))
    s_f = rear_f + len_f / 2
    s_c = rear_f + len_f + gap_t0 + len_c / 2
    follower = _Member(target, s_f, v_f, len_f, wid_f, truck_f)
    mover = _Member(target + side_from, s_c, v_c, len_c, wid_c, truck_c, traffic.LANE_CHANGE,
                    STABLE, duration, -side_from)
    return _Group("cut_in", 0, [mover, follower], 0, 1, (0.0, span), -1)


def _plan_cut_out(rng: np.random.Generator) -> _Group | None:
    v = _kmh(float(rng.uniform(70.0, 120.0)))
    v_c = v + _kmh(float(rng.uniform(0.0, 5.0)))
    gap = v * float(rng.uniform(1.4, 2.2))
    v_lat = float(rng.uniform(0.8, 2.0))
    duration = 2 * LANE_WIDTH / v_lat
    len_f, wid_f, truck_f = _vehicle(rng, v, 0.2)
    len_c, wid_c, truck_c = _vehicle(rng, v_c, 0.15)
    span = duration + 2 * STABLE
    slack = STRETCH - 4.0 - len_f - gap - len_c - v_c * span - (v_c - v) * span
    if slack < 0:
        return None
    lane, side = _lanes_pair(rng)
    rear_f = 2.0 + float(rng.uniform(0.0, slack))
    follower = _Member(lane, rear_f + len_f / 2, v, len_f, wid_f, truck_f)
    mover = _Member(lane, rear_f + len_f + gap + len_c / 2, v_c, len_c, wid_c, truck_c,
                    traffic.LANE_CHANGE, STABLE, duration, side)
    return _Group("cut_out", 0, [mover, follower], 0, 1, (0.0, span), lane + side)


def _plan_empty(rng: np.random.Generator) -> _Group | None:
    v = _kmh(float(rng.uniform(80.0, 130.0)))
    v_lat = float(rng.uniform(0.5, 2.0))
    duration = 2 * LANE_WIDTH / v_lat
    length, width, truck = _vehicle(rng, v, 0.15)
    span = duration + 2 * STABLE
    slack = STRETCH - 4.0 - length - v * span
    if slack < 0:
        return None
    target, side_from = _lanes_pair(rng)
    s = 2.0 + float(rng.uniform(0.0, slack)) + length / 2
    mover = _Member(target + side_from, s, v, length, width, truck, traffic.LANE_CHANGE,
                    STABLE, duration, -side_from)
    return _Group("lane_change_empty", 0, [mover], 0, -1, (0.0, span), target)


def _plan_flicker(rng: np.random.Generator) -> _Group | None:
    v = _kmh(float(rng.uniform(60.0, 90.0)))
    gap = float(rng.uniform(20.0, 40.0))
    length, width, truck = _vehicle(rng, v, 0.15)
    len_f, wid_f, truck_f = _vehicle(rng, v, 0.0)
    span = traffic.FLICKER_DURATION + 2 * STABLE
    slack = STRETCH - 4.0 - len_f - gap - length - v * span
    if slack < 0:
        return None
    other, side_from = _lanes_pair(rng)
    rear_f = 2.0 + float(rng.uniform(0.0, slack))
    follower = _Member(other, rear_f + len_f / 2, v, len_f, wid_f, truck_f)
    mover = _Member(other + side_from, rear_f + len_f + gap + length / 2, v, length, width,
                    truck, traffic.FLICKER, STABLE, traffic.FLICKER_DURATION, -side_from)
    return _Group("flicker", 0, [mover, follower], 0, 1, (0.0, span), -1)


def _plan_enter_mid(rng: np.random.Generator) -> _Group | None:
    """t0: the first instant the mover's box is wholly on the stretch."""
    v = _kmh(float(rng.uniform(80.0, 120.0)))
    duration = 2 * LANE_WIDTH / float(rng.uniform(1.5, 2.2))
    length, width, truck = _vehicle(rng, v, 0.15)
    start = EDGE - duration / 2
    target, side_from = _lanes_pair(rng)
    mover = _Member(target + side_from, length / 2, v, length, width, truck,
                    traffic.LANE_CHANGE, start, duration, -side_from)
    return _Group("enter_mid", 0, [mover], 0, -1, (0.0, start + duration + STABLE), -1)


def _plan_leave_mid(rng: np.random.Generator) -> _Group | None:
    """t0: the last instant the mover's box is wholly on the stretch."""
    v = _kmh(float(rng.uniform(80.0, 120.0)))
    duration = 2 * LANE_WIDTH / float(rng.uniform(1.5, 2.2))
    gap = float(rng.uniform(15.0, 40.0))
    length, width, truck = _vehicle(rng, v, 0.15)
    len_f, wid_f, truck_f = _vehicle(rng, v, 0.2)
    start = -EDGE - duration / 2
    target, side_from = _lanes_pair(rng)
    s_c = STRETCH - length / 2
    mover = _Member(target + side_from, s_c, v, length, width, truck, traffic.LANE_CHANGE,
                    start, duration, -side_from)
    follower = _Member(target, s_c - length / 2 - gap - len_f / 2, v, len_f, wid_f, truck_f)
    return _Group("leave_mid", 0, [mover, follower], 0, 1, (start - STABLE, 0.0), -1)


_PLANNERS: dict[str, Callable[[np.random.Generator], _Group | None]] = {
    "cut_out": _plan_cut_out, "lane_change_empty": _plan_empty, "flicker": _plan_flicker,
    "enter_mid": _plan_enter_mid, "leave_mid": _plan_leave_mid}


def _draw(rng: np.random.Generator, kind: str, share: tuple[float, float]) -> _Group:
    """A feasible group of ``kind``; a cut-in keeps its strata of v_lat and dx0 (``share``)
    and draws the rest again until it fits."""
    for _ in range(20_000):
        group = _plan_cut_in(rng, share) if kind == "cut_in" else _PLANNERS[kind](rng)
        if group is not None:
            return group
    raise RuntimeError(f"no feasible {kind} drawn")  # (the ranges above always allow some)


def _kinds(settings: Settings, rng: np.random.Generator
           ) -> Iterator[tuple[str, tuple[float, float]]]:
    """The planted kinds in order, with each cut-in's shares of the ranges of v_lat and dx0:
    stratified (a Latin hypercube) for a given number, so that a few cut-ins already spread
    over both ranges."""
    if settings.cut_ins is not None:
        n = settings.cut_ins
        a = (rng.permutation(n) + rng.random(n)) / max(n, 1)
        b = (rng.permutation(n) + rng.random(n)) / max(n, 1)
        kinds = [("cut_in", (float(x), float(y))) for x, y in zip(a, b, strict=True)]
        # the negatives spread among the cut-ins
        for j, kind in enumerate(NEGATIVES):
            kinds.insert(min(len(kinds), round((j + 0.5) * (n + j) / len(NEGATIVES))),
                         (kind, (0.0, 0.0)))
        yield from kinds
        return
    k = 0
    while True:
        for _ in range(2):
            yield ("cut_in", (float(rng.random()), float(rng.random())))
        yield (NEGATIVES[k % len(NEGATIVES)], (0.0, 0.0))
        k += 1


def _spawn_time(group: _Group, t0: float) -> float:
    """Back from t0 at constant speeds to the instant every member is out of sight upstream."""
    lead = max((m.s + m.length / 2 + 20.0) / m.v for m in group.members)
    return t0 - max(lead, 0.0)


def _fits(group: _Group, others: list[_Group]) -> bool:
    """Whether the group's vehicles stay SEPARATION from those of earlier groups of their
    direction while either group matters (the vehicles on the road; constant speeds)."""
    end_self = group.t0 + group.window[1]
    for other in others:
        gone = max(other.t0 + (STRETCH + traffic.EXIT + m.length / 2 - m.s) / m.v
                   for m in other.members)
        if gone < group.spawn:
            continue  # (its vehicles have left the road)
        end = max(end_self, other.t0 + other.window[1])
        for t in np.linspace(group.spawn, end, 16):
            for j, p in enumerate(other.members):
                sp = other.position(j, t)
                if t < other.spawn or sp - p.length / 2 > STRETCH + traffic.EXIT:
                    continue
                for i, q in enumerate(group.members):
                    sq = group.position(i, t)
                    if abs(sp - sq) - (p.length + q.length) / 2 < SEPARATION:
                        return False
    return True


def _schedule(settings: Settings, rng: np.random.Generator, start: float, end: float
              ) -> list[_Group]:
    """Place the planted groups in time, alternating directions, each as early as it fits."""
    placed: dict[int, list[_Group]] = {1: [], 2: []}
    earliest = {1: start, 2: start + 7.0}
    groups: list[_Group] = []
    full = {1: False, 2: False}
    for i, (kind, share) in enumerate(_kinds(settings, rng)):
        direction = 1 + i % 2
        if full[direction]:
            direction = 3 - direction
            if full[direction]:
                break
        group = _draw(rng, kind, share)
        group.direction = direction
        t0 = earliest[direction] - group.window[0]
        while True:
            group.t0 = t0
            group.spawn = _spawn_time(group, t0)
            if t0 + group.window[1] > end:
                break
            if group.spawn >= 0 and _fits(group, placed[direction]):
                break
            t0 += 1.0
        if t0 + group.window[1] > end:
            if settings.cut_ins is not None:
                raise ValueError(
                    f"{settings.cut_ins} cut-ins and one event of each other kind do not fit "
                    f"in {settings.minutes:g} minutes ({len(groups)} did): give more minutes")
            full[direction] = True
            if all(full.values()):
                break
            continue
        placed[direction].append(group)
        groups.append(group)
        earliest[direction] = t0 + group.window[0] + (
            3.0 if settings.cut_ins is not None else settings.spacing)
    return groups


AHEAD = traffic.LOOK_AHEAD
"""m the last background vehicle before a group stays ahead of it however slow it drives:
beyond the car-following law's reach, so that the group keeps its planned speeds."""


def _room(group: _Group, lane: int) -> tuple[float, float]:
    """(before, after) s around the group's spawn time in which no background vehicle enters
    ``lane``: the last one before stays AHEAD of the group however slow it drives; the first
    one after enters behind the group's vehicles, and behind a negative's empty lane it stays
    SEPARATION behind however fast it drives (another following closer is harmless: it
    follows)."""
    slow, fast = _kmh(V_BACKGROUND[0]), _kmh(V_BACKGROUND[1])
    before = 0.0
    after = max((-traffic.ENTRY + 50.0 - group.position(i, group.spawn) + m.length / 2) / m.v
                for i, m in enumerate(group.members))
    for t in np.linspace(group.spawn, group.t0 + group.window[1], 24):
        front = max(group.position(i, t) + m.length / 2 for i, m in enumerate(group.members))
        rear = min(group.position(i, t) - m.length / 2 for i, m in enumerate(group.members))
        dt = t - group.spawn
        before = max(before, (AHEAD + front + traffic.ENTRY) / slow - dt)
        if lane == group.empty_lane:
            after = max(after, dt - (rear + traffic.ENTRY - SEPARATION) / fast)
    return before + 1.0, max(after, 0.0) + 1.0


def _background(fleet: Fleet, rng: np.random.Generator, flow: float, end: float) -> None:
    """Arrivals at the entry, per lane a Poisson stream of ``flow`` vehicles/h with at least a
    second between two."""
    if flow <= 0:
        return
    mean = 3600.0 / flow
    for direction in (1, 2):
        for lane in range(LANES):
            t = float(rng.uniform(0.0, mean))
            while t < end:
                truck = rng.random() < TRUCK_SHARE[lane]
                if truck:
                    speed = _kmh(float(rng.uniform(80.0, 90.0)))
                    length, width = round(float(rng.uniform(10.0, 18.0)), 2), 2.5
                else:
                    speed = _kmh(float(rng.uniform(*CAR_SPEEDS[lane])))
                    length = round(float(rng.uniform(4.0, 5.0)), 2)
                    width = round(float(rng.uniform(1.8, 2.0)), 2)
                fleet.add(direction=direction, lane=lane, length=length, width=width,
                          truck=bool(truck), desired=speed, spawn_time=t)
                t += 1.0 + float(rng.exponential(max(mean - 1.0, 0.01)))


def _fleet(groups: list[_Group], rng: np.random.Generator, flow: float, end: float
           ) -> tuple[Fleet, dict[tuple[int, int], list[tuple[float, float]]]]:
    fleet = Fleet()
    blocked: dict[tuple[int, int], list[tuple[float, float]]] = {}
    for g in groups:
        g.fleet_index = []
        for i, m in enumerate(g.members):
            g.fleet_index.append(fleet.add(
                direction=g.direction, lane=m.lane, length=m.length, width=m.width,
                truck=m.truck, desired=m.v, spawn_time=g.spawn,
                spawn_s=g.position(i, g.spawn), background=False, kind=m.kind,
                m_start=g.t0 + m.start, m_duration=m.duration, m_side=float(m.side)))
        for lane in g.lanes():
            before, after = _room(g, lane)
            blocked.setdefault((g.direction, lane), []).append((g.spawn - before,
                                                                g.spawn + after))
    _background(fleet, rng, flow, end)
    return fleet, blocked


# --- the simulated rows -------------------------------------------------------------------


def _rows(sim: traffic.Simulated, fleet: Fleet, record_from: int) -> tuple[Rows, I64, np.ndarray]:
    """The recorded rows ordered by id then frame, ids by first frame; and the id of each
    fleet vehicle (0 if never recorded) and each row's truck flag."""
    f = fleet.arrays()
    n = f["lane"].size
    first = np.full(n, np.iinfo(np.int64).max)
    np.minimum.at(first, sim.vehicle, sim.step)
    seen = np.flatnonzero(first < np.iinfo(np.int64).max)
    order = seen[np.lexsort((seen, first[seen]))]
    ids = np.zeros(n, dtype=np.int64)
    ids[order] = np.arange(1, order.size + 1)
    row_id = ids[sim.vehicle]
    sort = np.lexsort((sim.step, row_id))
    veh = sim.vehicle[sort]
    direction = f["direction"][veh].astype(np.int64)
    rows = Rows(id=row_id[sort], frame=sim.step[sort] - record_from + 1, direction=direction,
                lane=traffic.lane_of(sim.d[sort]), s=sim.s[sort], d=sim.d[sort],
                vs=sim.vs[sort], vd=sim.vd[sort], a_s=sim.a_s[sort], a_d=sim.a_d[sort],
                length=f["length"][veh].astype(np.float64),
                width=f["width"][veh].astype(np.float64))
    return rows, ids, f["truck"][veh].astype(bool)


def overlaps(rows: Rows) -> list[tuple[int, int, int]]:
    """(id, id, frame) of every pair of boxes of one carriageway that overlap in a frame."""
    key = (rows.frame * 2 + rows.direction) * 1e4 + rows.s
    order = np.argsort(key, kind="stable")
    fr, di, s = rows.frame[order], rows.direction[order], rows.s[order]
    d, ln, wd = rows.d[order], rows.length[order], rows.width[order]
    found: list[tuple[int, int, int]] = []
    longest = float(rows.length.max(initial=0.0))
    for k in range(1, order.size):
        a, b = slice(0, order.size - k), slice(k, order.size)
        same = (fr[a] == fr[b]) & (di[a] == di[b])
        reach = same & (s[b] - s[a] < longest)
        if not reach.any():
            break
        hit = reach & (s[b] - s[a] < 0.5 * (ln[a] + ln[b])) \
            & (np.abs(d[b] - d[a]) < 0.5 * (wd[a] + wd[b]))
        for i in np.flatnonzero(hit):
            found.append((int(rows.id[order][i]), int(rows.id[order][i + k]), int(fr[i])))
    return found


@dataclass(frozen=True)
class _View:
    """Per-vehicle access to the noise-free rows and their neighbours."""

    rows: Rows
    near: dict[str, I64]
    start: dict[int, int]
    count: dict[int, int]

    @classmethod
    def of(cls, rows: Rows) -> _View:
        ids, start, count = np.unique(rows.id, return_index=True, return_counts=True)
        near = writer.neighbours(rows, rows.s)
        return cls(rows, near, dict(zip(ids.tolist(), start.tolist(), strict=True)),
                   dict(zip(ids.tolist(), count.tolist(), strict=True)))

    def span(self, vid: int) -> slice:
        return slice(self.start[vid], self.start[vid] + self.count[vid])

    def at(self, vid: int, frame: int) -> int:
        """Row index of vehicle vid at frame, -1 if not in the recording then."""
        if vid not in self.start:
            return -1
        k = frame - int(self.rows.frame[self.start[vid]])
        return self.start[vid] + k if 0 <= k < self.count[vid] else -1

    def id_at(self, column: str, row: int) -> int:
        j = int(self.near[column][row])
        return int(self.rows.id[j]) if j >= 0 else 0


def segments(lanes: I64) -> list[tuple[int, int, int]]:
    """(lane, first index, length) of each run of one lane."""
    if lanes.size == 0:
        return []
    cut = np.flatnonzero(np.diff(lanes) != 0) + 1
    starts = np.concatenate([[0], cut])
    ends = np.concatenate([cut, [lanes.size]])
    return [(int(lanes[a]), int(a), int(b - a)) for a, b in zip(starts, ends, strict=True)]


def _free_behind(view: _View, vid: int, lane: int, first: int, last: int) -> bool:
    """Nobody in ``lane`` within 2·MAX_GAP behind vehicle vid's rear in frames first..last."""
    rows = view.rows
    me = view.span(vid)
    frames = rows.frame[me]
    pick = (frames >= first) & (frames <= last)
    rear = (rows.s[me] - rows.length[me] / 2)[pick]
    mine_frames = frames[pick]
    sel = ((rows.frame >= first) & (rows.frame <= last) & (rows.lane == lane)
           & (rows.direction == rows.direction[me.start]) & (rows.id != vid))
    if not sel.any():
        return True
    k = rows.frame[sel] - mine_frames[0]
    ok = (k >= 0) & (k < rear.size)
    front = rows.s[sel] + rows.length[sel] / 2
    behind = front[ok] <= rear[k[ok]] + 1e-9
    gap = rear[k[ok]] - front[ok]
    return not np.any(behind & (gap < 2 * rule.MAX_GAP))


def _check(group: _Group, ids: I64, view: _View, frame_of: Callable[[float], int]) -> str:
    """Why the group did not come out as planned, by the rule's own terms (noise-free); ""
    if it did."""
    fps = FRAME_RATE
    stable = round(STABLE * fps)
    vid = int(ids[group.fleet_index[group.mover]])
    fid = int(ids[group.fleet_index[group.follower]]) if group.follower >= 0 else 0
    if vid == 0 or (group.follower >= 0 and fid == 0):
        return "a vehicle never recorded"
    rows = view.rows
    me = view.span(vid)
    seg = segments(rows.lane[me])
    first_frame = int(rows.frame[me.start])
    kind = group.kind
    if kind == "flicker":
        own = seg[0][0]
        if len(seg) < 3 or seg[0][2] < stable or seg[-1][0] != own:
            return "no flicker between stable stretches of its lane"
        if any(n >= 0.8 * rule.MIN_STABLE * fps for lane, _, n in seg if lane != own):
            return "too long in the other lane"
        return ""
    if len(seg) != 2:
        return f"{len(seg)} lane segments"
    (_, _, n_before), (new_lane, at, n_after) = seg
    change = first_frame + at
    edge = 0.5 * rule.MIN_STABLE * fps
    if kind == "enter_mid":
        return "" if 1 <= n_before <= edge and n_after >= stable else "not mid-manoeuvre"
    if kind == "leave_mid":
        if n_before < stable or not 1 <= n_after <= edge:
            return "not mid-manoeuvre"
        return "" if view.at(fid, change) >= 0 else "follower not recorded at the change"
    if n_before < stable or n_after < stable:
        return "lane not stable"
    m = group.members[group.mover]
    start, end = frame_of(group.t0 + m.start), frame_of(group.t0 + m.start + m.duration)
    if view.at(vid, start - stable) < 0 or view.at(vid, end + stable) < 0:
        return "manoeuvre not wholly recorded"
    if kind in ("lane_change_empty", "cut_out"):
        if not _free_behind(view, vid, new_lane, change, change + stable):
            return "someone follows in the new lane"
        if kind == "cut_out":
            before = view.at(fid, change - 1)
            if before < 0 or view.id_at("precedingId", before) != vid:
                return "not the follower's preceding vehicle before"
        return ""
    # cut_in: the follower in its lane throughout, mutual neighbours at the change, the gap
    # well inside (0, MAX_GAP)
    fr = view.span(fid)
    f_first, f_count = int(rows.frame[fr.start]), view.count[fid]
    if f_first > change - stable or f_first + f_count - 1 < change + stable:
        return "follower not recorded around the change"
    if np.any(rows.lane[fr] != new_lane):
        return "follower not in the lane"
    rf, rc = view.at(fid, change), view.at(vid, change)
    if view.id_at("precedingId", rf) != vid or view.id_at("followingId", rc) != fid:
        return "not mutual neighbours"
    gap = (rows.s[rc] - rows.length[rc] / 2) - (rows.s[rf] + rows.length[rf] / 2)
    return "" if 2.0 <= gap <= 0.8 * rule.MAX_GAP else f"gap {gap:.1f} m"


def _label(group: _Group, ids: I64, view: _View, frame_of: Callable[[float], int]
           ) -> PlantedEvent:
    vid = int(ids[group.fleet_index[group.mover]])
    fid = int(ids[group.fleet_index[group.follower]]) if group.follower >= 0 else 0
    m = group.members[group.mover]
    start = frame_of(group.t0 + m.start)
    if group.kind != "cut_in":
        return PlantedEvent(group.kind, vid, fid, start)
    end = frame_of(group.t0 + m.start + m.duration)
    rows = view.rows
    lo, hi = view.at(vid, start), view.at(vid, end)
    toward = m.side * rows.vd[lo:hi + 1]
    k, v_lat = instant.reference_index(toward, FRAME_RATE)
    frame = start + k
    rc, rf = view.at(vid, frame), view.at(fid, frame)
    dx0 = (rows.s[rc] - rows.length[rc] / 2) - (rows.s[rf] + rows.length[rf] / 2)
    return PlantedEvent("cut_in", vid, fid, frame, float(rows.vs[rf] * 3.6),
                        float(rows.vs[rc] * 3.6), float(dx0), float(v_lat))


def _noisy(rows: Rows, noise: Noise, rng: np.random.Generator) -> Rows:
    n = rows.id.size

    def jitter(values: F64, sd: float) -> F64:
        return values + rng.normal(0.0, sd, n) if sd > 0 else values

    return replace(rows, s=jitter(rows.s, noise.position), d=jitter(rows.d, noise.position),
                   vs=np.maximum(jitter(rows.vs, noise.velocity), 0.0),
                   vd=jitter(rows.vd, noise.velocity), a_s=jitter(rows.a_s, noise.acceleration),
                   a_d=jitter(rows.a_d, noise.acceleration))


def generate(settings: Settings, number: int = 1,
             progress: Callable[[str], None] | None = None) -> Generated:
    """Simulate recording ``number`` and label its planted events (nothing is written).

    The recording's traffic depends on (seed, number) only; the noise on them too, drawn from
    its own stream, so a recording with and without noise has the same traffic.
    """
    clock = time.perf_counter()
    plan_seq, noise_seq = np.random.SeedSequence([settings.seed, number]).spawn(2)
    rng = np.random.default_rng(plan_seq)
    record_from = round(WARM_UP / DT)
    frames = round(settings.minutes * 60.0 * FRAME_RATE)
    steps = record_from + frames
    start, end = record_from * DT, (steps - 1) * DT
    groups = _schedule(settings, rng, start + 1.0, end - 1.0)
    background_rng = np.random.default_rng(rng.integers(2**63))
    fleet, blocked = _fleet(groups, background_rng, settings.flow, end)

    def frame_of(t: float) -> int:
        return round(t / DT) - record_from + 1

    live = list(groups)
    dropped = 0
    for round_ in range(6):
        sim = traffic.simulate(fleet, steps, record_from, blocked)
        rows, ids, truck = _rows(sim, fleet, record_from)
        view = _View.of(rows)
        bad_ids = {i for pair in overlaps(rows) for i in pair[:2]}
        why = {id(g): _check(g, ids, view, frame_of)
               or ("overlap" if any(int(ids[j]) in bad_ids for j in g.fleet_index) else "")
               for g in live}
        failed = [g for g in live if why[id(g)]]
        if progress:
            reasons = "; ".join(f"{g.kind}: {why[id(g)]}" for g in failed)
            progress(f"simulated recording {number:02d} (round {round_ + 1}): "
                     f"{rows.id.size:,} rows, {len(live) - len(failed)} of {len(live)} "
                     "planted events as planned" + (f" (dropped {reasons})" if failed else ""))
        if not failed:
            if bad_ids:
                raise RuntimeError(f"vehicles overlap: {sorted(bad_ids)[:6]}")
            break
        for g in failed:
            for j in g.fleet_index:
                fleet.kind[j] = traffic.NO_MANOEUVRE
            live.remove(g)
            dropped += 1
    else:
        raise RuntimeError("planted events still failing after 6 rounds")
    events = tuple(sorted((_label(g, ids, view, frame_of) for g in live),
                          key=lambda e: (e.frame, e.vehicle_id)))
    manoeuvres = {}
    for g in live:
        m = g.members[g.mover]
        manoeuvres[int(ids[g.fleet_index[g.mover]])] = (
            frame_of(g.t0 + m.start), frame_of(g.t0 + m.start + m.duration))
    noisy = _noisy(rows, settings.noise, np.random.default_rng(noise_seq))
    columns = writer.track_columns(rows, noisy, view.near)
    vehicles = writer.vehicle_table(columns, rows.direction, truck)
    return Generated(number, events, rows, columns, vehicles, frames, manoeuvres, dropped,
                     time.perf_counter() - clock)


def write(folder: Path, generated: Generated) -> None:
    """Write the recording's three highD files and ``NN_plantedEvents.csv`` into ``folder``."""
    n = generated.number
    writer.write_tracks(folder / f"{n:02d}_tracks.csv", generated.columns)
    writer.write_tracks_meta(folder / f"{n:02d}_tracksMeta.csv", generated.vehicles)
    writer.write_recording_meta(folder / f"{n:02d}_recordingMeta.csv", n, generated.frames,
                                generated.vehicles, generated.rows, FRAME_RATE)
    write_events(folder / f"{n:02d}_{EVENTS_FILE}.csv", generated.events)


def write_events(path: Path, events: tuple[PlantedEvent, ...]) -> None:
    lines = [",".join(EVENT_COLUMNS)]
    for e in events:
        lines.append(f"{e.kind},{e.vehicle_id},{e.follower_id},{e.frame},{e.v_ego:.6f},"
                     f"{e.v_cut:.6f},{e.dx0:.6f},{e.v_lat:.6f}")
    path.write_text("\n".join(lines) + "\n")


def read_events(path: Path) -> list[PlantedEvent]:
    """The planted events of a ``NN_plantedEvents.csv`` (for tests and scoring; our own file)."""
    import csv

    with path.open(newline="") as fh:
        reader = csv.DictReader(fh)
        return [PlantedEvent(r["kind"], int(r["vehicle_id"]), int(r["follower_id"]),
                             int(r["frame"]), float(r["v_ego"]), float(r["v_cut"]),
                             float(r["dx0"]), float(r["v_lat"])) for r in reader]


__all__ = ["KINDS", "NEGATIVES", "NO_NOISE", "Generated", "Noise", "PlantedEvent", "Settings",
           "generate", "overlaps", "read_events", "schema", "segments", "write"]
