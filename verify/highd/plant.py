"""Planting the labelled events of a generated recording: what each group of vehicles does,
where it goes in time, and the room the background traffic leaves it (docs/highd.md,
"Generator").

A group is one manoeuvring vehicle and, for some kinds, a follower, planned at constant speeds
in the frame of its driving direction: each member's position at the group's time ``t0``, its
speed, its lane and its manoeuvre.  ``schedule`` places the groups in time (alternating the
directions, each as early as it keeps ``SEPARATION`` from the others) and ``fleet_of`` turns
them, with the background arrivals, into the simulation's fleet and the windows in which
background traffic keeps out of a group's lanes.  Whether a group came out as planned is
checked afterwards on the simulation (``verify.highd.generate``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from verify.highd import instant, rule, traffic
from verify.highd.traffic import LANE_WIDTH, LANES, STRETCH, Fleet

KINDS = ("cut_in", "lane_change_empty", "cut_out", "flicker", "enter_mid", "leave_mid")
"""The planted events' kinds; all but ``cut_in`` are no cut-in by the rule."""

NEGATIVES = KINDS[1:]

SEPARATION = 2.3 * rule.MAX_GAP
"""m kept between the vehicles of two planted groups while either matters (more than the
2·MAX_GAP a negative's empty lane promises)."""

STABLE = 2 * rule.MIN_STABLE
"""s: a cut-in's lanes are stable at least this long before and after the change."""

EDGE = 0.4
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


@dataclass
class Member:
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
class Group:
    kind: str
    direction: int
    members: list[Member]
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
    started: float = math.inf
    """s, when the simulated manoeuvre started (it starts where planned, at the mover's
    planned position then; inf: never)."""

    def lanes(self) -> set[int]:
        out = {m.lane for m in self.members}
        out |= {m.lane + m.side for m in self.members if m.kind != traffic.NO_MANOEUVRE}
        return out

    def position(self, i: int, t: float) -> float:
        m = self.members[i]
        return m.s + m.v * (t - self.t0)


def kmh(value: float) -> float:
    return value / 3.6


def _vehicle(rng: np.random.Generator, speed: float, truck_share: float) -> tuple[float, float,
                                                                                  bool]:
    """(length m, width m, truck) of a vehicle; trucks only at up to 95 km/h."""
    truck = speed <= kmh(95.0) and rng.random() < truck_share
    if truck:
        return round(float(rng.uniform(10.0, 18.0)), 2), 2.5, True
    return round(float(rng.uniform(4.0, 5.0)), 2), round(float(rng.uniform(1.8, 2.0)), 2), False


def _lanes_pair(rng: np.random.Generator) -> tuple[int, int]:
    """(the lane moved into, the side the mover comes from: +1 left, -1 right)."""
    target = int(rng.integers(0, LANES))
    sides = [s for s in (1, -1) if 0 <= target + s < LANES]
    return target, int(rng.choice(sides))


def _plan_cut_in(rng: np.random.Generator, share: tuple[float, float]) -> Group | None:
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
    v_f = kmh(float(rng.uniform(40.0, fastest)))
    v_c = v_f + kmh(float(rng.uniform(-25.0, 25.0)))
    dx0 = 5.0 + 55.0 * share[1]
    if not kmh(35.0) <= v_c <= kmh(140.0):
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
    follower = Member(target, s_f, v_f, len_f, wid_f, truck_f)
    mover = Member(target + side_from, s_c, v_c, len_c, wid_c, truck_c, traffic.LANE_CHANGE,
                    STABLE, duration, -side_from)
    return Group("cut_in", 0, [mover, follower], 0, 1, (0.0, span), -1)


def _plan_cut_out(rng: np.random.Generator) -> Group | None:
    v = kmh(float(rng.uniform(70.0, 120.0)))
    v_c = v + kmh(float(rng.uniform(0.0, 5.0)))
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
    follower = Member(lane, rear_f + len_f / 2, v, len_f, wid_f, truck_f)
    mover = Member(lane, rear_f + len_f + gap + len_c / 2, v_c, len_c, wid_c, truck_c,
                    traffic.LANE_CHANGE, STABLE, duration, side)
    return Group("cut_out", 0, [mover, follower], 0, 1, (0.0, span), lane + side)


def _plan_empty(rng: np.random.Generator) -> Group | None:
    v = kmh(float(rng.uniform(80.0, 130.0)))
    v_lat = float(rng.uniform(0.5, 2.0))
    duration = 2 * LANE_WIDTH / v_lat
    length, width, truck = _vehicle(rng, v, 0.15)
    span = duration + 2 * STABLE
    slack = STRETCH - 4.0 - length - v * span
    if slack < 0:
        return None
    target, side_from = _lanes_pair(rng)
    s = 2.0 + float(rng.uniform(0.0, slack)) + length / 2
    mover = Member(target + side_from, s, v, length, width, truck, traffic.LANE_CHANGE,
                    STABLE, duration, -side_from)
    return Group("lane_change_empty", 0, [mover], 0, -1, (0.0, span), target)


def _plan_flicker(rng: np.random.Generator) -> Group | None:
    v = kmh(float(rng.uniform(60.0, 90.0)))
    gap = float(rng.uniform(20.0, 40.0))
    length, width, truck = _vehicle(rng, v, 0.15)
    len_f, wid_f, truck_f = _vehicle(rng, v, 0.0)
    span = traffic.FLICKER_DURATION + 2 * STABLE
    slack = STRETCH - 4.0 - len_f - gap - length - v * span
    if slack < 0:
        return None
    other, side_from = _lanes_pair(rng)
    rear_f = 2.0 + float(rng.uniform(0.0, slack))
    follower = Member(other, rear_f + len_f / 2, v, len_f, wid_f, truck_f)
    mover = Member(other + side_from, rear_f + len_f + gap + length / 2, v, length, width,
                    truck, traffic.FLICKER, STABLE, traffic.FLICKER_DURATION, -side_from)
    return Group("flicker", 0, [mover, follower], 0, 1, (0.0, span), -1)


def _plan_enter_mid(rng: np.random.Generator) -> Group | None:
    """t0: the first instant the mover's box is wholly on the stretch."""
    v = kmh(float(rng.uniform(80.0, 120.0)))
    duration = 2 * LANE_WIDTH / float(rng.uniform(1.5, 2.2))
    length, width, truck = _vehicle(rng, v, 0.15)
    start = EDGE - duration / 2
    target, side_from = _lanes_pair(rng)
    mover = Member(target + side_from, length / 2, v, length, width, truck,
                    traffic.LANE_CHANGE, start, duration, -side_from)
    return Group("enter_mid", 0, [mover], 0, -1, (0.0, start + duration + STABLE), -1)


def _plan_leave_mid(rng: np.random.Generator) -> Group | None:
    """t0: the last instant the mover's box is wholly on the stretch."""
    v = kmh(float(rng.uniform(80.0, 120.0)))
    duration = 2 * LANE_WIDTH / float(rng.uniform(1.5, 2.2))
    gap = float(rng.uniform(15.0, 40.0))
    length, width, truck = _vehicle(rng, v, 0.15)
    len_f, wid_f, truck_f = _vehicle(rng, v, 0.2)
    start = -EDGE - duration / 2
    target, side_from = _lanes_pair(rng)
    s_c = STRETCH - length / 2
    mover = Member(target + side_from, s_c, v, length, width, truck, traffic.LANE_CHANGE,
                    start, duration, -side_from)
    follower = Member(target, s_c - length / 2 - gap - len_f / 2, v, len_f, wid_f, truck_f)
    return Group("leave_mid", 0, [mover, follower], 0, 1, (start - STABLE, 0.0), -1)


_PLANNERS: dict[str, Callable[[np.random.Generator], Group | None]] = {
    "cut_out": _plan_cut_out, "lane_change_empty": _plan_empty, "flicker": _plan_flicker,
    "enter_mid": _plan_enter_mid, "leave_mid": _plan_leave_mid}


def _draw(rng: np.random.Generator, kind: str, share: tuple[float, float]) -> Group:
    """A feasible group of ``kind``; a cut-in keeps its strata of v_lat and dx0 (``share``)
    and draws the rest again until it fits."""
    for _ in range(20_000):
        group = _plan_cut_in(rng, share) if kind == "cut_in" else _PLANNERS[kind](rng)
        if group is not None:
            return group
    raise RuntimeError(f"no feasible {kind} drawn")  # (the ranges above always allow some)


def kinds(cut_ins: int | None, rng: np.random.Generator
          ) -> Iterator[tuple[str, tuple[float, float]]]:
    """The planted kinds in order, with each cut-in's shares of the ranges of v_lat and dx0:
    stratified (a Latin hypercube) for a given number, so that a few cut-ins already spread
    over both ranges."""
    if cut_ins is not None:
        n = cut_ins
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


def _spawn_time(group: Group, t0: float) -> float:
    """Back from t0 at constant speeds to the instant every member is out of sight upstream
    and short of the place its manoeuvre starts."""
    lead = max((m.s + m.length / 2 + 20.0) / m.v for m in group.members)
    # (and every manoeuvre's starting place still ahead, 10 m at least)
    lead = max([lead, *((10.0 - m.start * m.v) / m.v for m in group.members
                        if m.kind != traffic.NO_MANOEUVRE)])
    return t0 - max(lead, 0.0)


def _fits(group: Group, others: list[Group]) -> bool:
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


def schedule(cut_ins: int | None, spacing: float, rng: np.random.Generator, start: float,
             end: float) -> list[Group]:
    """Place the planted groups in time from ``start`` to ``end`` (s), alternating directions,
    each as early as it fits: ``cut_ins`` cut-ins and one event of each other kind (a
    ValueError if they do not fit), or (None) as many groups as fit, ``spacing`` s apart at
    least per direction."""
    placed: dict[int, list[Group]] = {1: [], 2: []}
    earliest = {1: start, 2: start + 7.0}
    groups: list[Group] = []
    full = {1: False, 2: False}
    for i, (kind, share) in enumerate(kinds(cut_ins, rng)):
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
            if cut_ins is not None:
                raise ValueError(f"{cut_ins} cut-ins and one event of each other kind do not "
                                 f"fit ({len(groups)} did): give more minutes")
            full[direction] = True
            if all(full.values()):
                break
            continue
        placed[direction].append(group)
        groups.append(group)
        earliest[direction] = t0 + group.window[0] + (3.0 if cut_ins is not None else spacing)
    return groups


AHEAD = traffic.LOOK_AHEAD
"""m the last background vehicle before a group stays ahead of it however slow it drives:
beyond the car-following law's reach, so that the group keeps its planned speeds."""


def _room(group: Group, lane: int) -> tuple[float, float]:
    """(before, after) s around the group's spawn time in which no background vehicle enters
    ``lane``: the last one before stays AHEAD of the group however slow it drives; the first
    one after enters behind the group's vehicles, and behind a negative's empty lane it stays
    SEPARATION behind however fast it drives (another following closer is harmless: it
    follows)."""
    slow, fast = kmh(V_BACKGROUND[0]), kmh(V_BACKGROUND[1])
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
                    speed = kmh(float(rng.uniform(80.0, 90.0)))
                    length, width = round(float(rng.uniform(10.0, 18.0)), 2), 2.5
                else:
                    speed = kmh(float(rng.uniform(*CAR_SPEEDS[lane])))
                    length = round(float(rng.uniform(4.0, 5.0)), 2)
                    width = round(float(rng.uniform(1.8, 2.0)), 2)
                fleet.add(direction=direction, lane=lane, length=length, width=width,
                          truck=bool(truck), desired=speed, spawn_time=t)
                t += 1.0 + float(rng.exponential(max(mean - 1.0, 0.01)))


def fleet_of(groups: list[Group], rng: np.random.Generator, flow: float, end: float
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
                m_trigger=(g.position(i, g.t0 + m.start) if m.kind != traffic.NO_MANOEUVRE
                           else np.inf), m_duration=m.duration, m_side=float(m.side)))
        for lane in g.lanes():
            before, after = _room(g, lane)
            blocked.setdefault((g.direction, lane), []).append((g.spawn - before,
                                                                g.spawn + after))
    _background(fleet, rng, flow, end)
    return fleet, blocked
