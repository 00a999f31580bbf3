"""A small multi-lane motorway simulation for generated highD-format recordings (docs/highd.md).

Two carriageways of three lanes each, cars and trucks entering upstream of the recorded
stretch and leaving downstream of it, longitudinal motion by an IDM-like car-following law
integrated at highD's 25 Hz, vectorised over the vehicles on the road.  Nobody changes lanes on
its own: every lateral motion is a scripted manoeuvre (``Manoeuvre``) planted by the generator,
so every lane change of a recording is labelled.  The simulation works in the frame of each
driving direction (``s`` along travel, ``d`` to the left of the right-hand edge marking, as the
reader normalises); the writer turns it into image coordinates.

The lateral motion is a function of time alone (it does not react to traffic): a lane change
is a raised-cosine lateral speed of peak ``2 W / T`` over ``T`` seconds, a flicker a drift to
the marking, a few oscillations across it and a drift back.  The longitudinal motion reacts to
it: a vehicle follows the nearest vehicle ahead whose centre is in its lane, and a vehicle
changing lanes also keeps its distance to the one ahead in the lane it moves into, so a
follower brakes for a cut-in once the cut-in's centre has crossed the marking.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

FRAME_RATE = 25.0
"""Hz: highD's frame rate, and the simulation's (one step a frame)."""

DT = 1.0 / FRAME_RATE
"""s, the time step."""

LANES = 3
"""Lanes per driving direction, index 0 the right-hand lane."""

LANE_WIDTH = 3.75
"""m, as the markings of ``verify.highd.bench`` (UPPER, LOWER)."""

STRETCH = 400.0
"""m, the recorded stretch: a vehicle is in the recording while its whole box is on it."""

ENTRY = 150.0
"""m upstream of the stretch where background vehicles enter the road (out of sight)."""

EXIT = 100.0
"""m downstream of the stretch where vehicles leave the road."""

# IDM-like car-following; a hard floor on the deceleration stands for an emergency brake
IDM_ACCEL = 1.2
"""m/s², the largest acceleration."""
IDM_DECEL = 2.0
"""m/s², the comfortable deceleration."""
IDM_HEADWAY = 1.0
"""s, the desired time headway."""
IDM_GAP = 2.0
"""m, the standstill gap."""
MAX_DECEL = 8.0
"""m/s², the hardest braking (the floor of the acceleration)."""
LOOK_AHEAD = 200.0
"""m: a vehicle further ahead is no leader (the law's pull from it is below 0.06 m/s², and a
planted group's vehicles keep their planned speeds between groups)."""

NO_MANOEUVRE, LANE_CHANGE, FLICKER = 0, 1, 2
"""``Manoeuvre.kind``."""

FLICKER_RAMP = 3.0
"""s, the drift from the lane centre to the marking (and back)."""
FLICKER_AMPLITUDE = 0.4
"""m, the centre's largest excursion across the marking."""
FLICKER_PERIOD = 1.2
"""s: each excursion to the other side lasts half of it, well under rule.MIN_STABLE."""
FLICKER_CYCLES = 4
"""Oscillations across the marking."""
FLICKER_DURATION = 2 * FLICKER_RAMP + FLICKER_CYCLES * FLICKER_PERIOD
"""s, the whole flicker manoeuvre."""


@dataclass
class Fleet:
    """Every vehicle the simulation will put on the road, one entry per vehicle.

    ``spawn_time`` (s) is when it enters: a background vehicle (``background``) enters at
    ``-ENTRY`` when there is room, a planted one exactly at ``spawn_s`` with ``spawn_v``.
    """

    direction: list[int] = field(default_factory=list)
    lane: list[int] = field(default_factory=list)
    """index of the lane it enters in (0 the right-hand lane)."""
    length: list[float] = field(default_factory=list)
    width: list[float] = field(default_factory=list)
    truck: list[bool] = field(default_factory=list)
    desired: list[float] = field(default_factory=list)
    """m/s, the car-following law's desired speed."""
    spawn_time: list[float] = field(default_factory=list)
    spawn_s: list[float] = field(default_factory=list)
    spawn_v: list[float] = field(default_factory=list)
    background: list[bool] = field(default_factory=list)
    kind: list[int] = field(default_factory=list)
    """the manoeuvre: NO_MANOEUVRE, LANE_CHANGE or FLICKER."""
    m_trigger: list[float] = field(default_factory=list)
    """m: the manoeuvre starts at the first step the vehicle's centre is at or past this s
    (a place, not a time: a vehicle slowed by traffic still manoeuvres where planned)."""
    m_duration: list[float] = field(default_factory=list)
    """s, a lane change's duration T."""
    m_side: list[float] = field(default_factory=list)
    """+1 toward the left, -1 toward the right."""

    def add(self, *, direction: int, lane: int, length: float, width: float, truck: bool,
            desired: float, spawn_time: float, spawn_s: float = -ENTRY,
            spawn_v: float | None = None, background: bool = True, kind: int = NO_MANOEUVRE,
            m_trigger: float = np.inf, m_duration: float = 1.0, m_side: float = 1.0) -> int:
        """Add a vehicle, return its index."""
        self.direction.append(direction)
        self.lane.append(lane)
        self.length.append(length)
        self.width.append(width)
        self.truck.append(truck)
        self.desired.append(desired)
        self.spawn_time.append(spawn_time)
        self.spawn_s.append(spawn_s)
        self.spawn_v.append(desired if spawn_v is None else spawn_v)
        self.background.append(background)
        self.kind.append(kind)
        self.m_trigger.append(m_trigger)
        self.m_duration.append(m_duration)
        self.m_side.append(m_side)
        return len(self.lane) - 1

    def arrays(self) -> dict[str, np.ndarray]:
        # explicit dtypes: an empty list would otherwise become a float64 array, on which
        # the flags' ``~`` fails
        return {name: np.asarray(getattr(self, name), dtype=dtype)
                for name, dtype in _FLEET_DTYPES.items()}


_FLEET_DTYPES: dict[str, type] = {
    "direction": np.int64, "lane": np.int64, "length": np.float64, "width": np.float64,
    "truck": np.bool_, "desired": np.float64, "spawn_time": np.float64, "spawn_s": np.float64,
    "spawn_v": np.float64, "background": np.bool_, "kind": np.int64, "m_trigger": np.float64,
    "m_duration": np.float64, "m_side": np.float64}
"""The dtype of each of ``Fleet.arrays``' columns."""


def lateral(kind: np.ndarray, tau: F64, duration: F64, side: F64) -> tuple[F64, F64, F64]:
    """(offset m, lateral speed m/s, lateral acceleration m/s²) of each vehicle's scripted
    manoeuvre, ``tau`` s after its start, to the left of its first lane's centre."""
    off = np.zeros_like(tau)
    vel = np.zeros_like(tau)
    acc = np.zeros_like(tau)
    lc = kind == LANE_CHANGE
    if lc.any():
        o, v, a = _raised_cosine(tau[lc], duration[lc], LANE_WIDTH)
        off[lc], vel[lc], acc[lc] = side[lc] * o, side[lc] * v, side[lc] * a
    fl = kind == FLICKER
    if fl.any():
        o, v, a = _flicker(tau[fl])
        off[fl], vel[fl], acc[fl] = side[fl] * o, side[fl] * v, side[fl] * a
    return off, vel, acc


def _raised_cosine(tau: F64, duration: F64 | float, distance: float) -> tuple[F64, F64, F64]:
    """A lateral move of ``distance`` m over ``duration`` s whose speed is a raised cosine,
    peak 2·distance/duration at mid-time: smooth in speed and acceleration (a bell)."""
    u = np.clip(tau / duration, 0.0, 1.0)
    inside = (tau > 0) & (tau < duration)
    w = 2 * np.pi * u
    off = distance * (u - np.sin(w) / (2 * np.pi))
    vel = np.where(inside, distance / duration * (1 - np.cos(w)), 0.0)
    acc = np.where(inside, distance / duration * (2 * np.pi / duration) * np.sin(w), 0.0)
    return off, vel, acc


def _flicker(tau: F64) -> tuple[F64, F64, F64]:
    """Drift to the marking (half a lane width), oscillate across it under a sin² window (so
    the speed is continuous), drift back."""
    half = LANE_WIDTH / 2
    o1, v1, a1 = _raised_cosine(tau, FLICKER_RAMP, half)
    back = tau - (FLICKER_RAMP + FLICKER_CYCLES * FLICKER_PERIOD)
    o2, v2, a2 = _raised_cosine(back, FLICKER_RAMP, half)
    span = FLICKER_CYCLES * FLICKER_PERIOD
    t = tau - FLICKER_RAMP
    on = (t > 0) & (t < span)
    om, ow = 2 * np.pi / FLICKER_PERIOD, np.pi / span
    sw, cw = np.sin(ow * t), np.cos(ow * t)
    so, co = np.sin(om * t), np.cos(om * t)
    amp = FLICKER_AMPLITUDE
    osc = np.where(on, amp * so * sw**2, 0.0)
    dosc = np.where(on, amp * (om * co * sw**2 + so * 2 * ow * sw * cw), 0.0)
    ddosc = np.where(on, amp * (-om**2 * so * sw**2 + 4 * om * ow * co * sw * cw
                                + so * 2 * ow**2 * (cw**2 - sw**2)), 0.0)
    return o1 - o2 + osc, v1 - v2 + dosc, a1 - a2 + ddosc


@dataclass(frozen=True)
class Simulated:
    """The recorded rows (every vehicle in every frame while its box is on the stretch),
    noise-free, ordered by step then vehicle index."""

    vehicle: I64
    """index into the fleet."""
    step: I64
    """simulation step (time = step · DT)."""
    s: F64
    d: F64
    vs: F64
    vd: F64
    a_s: F64
    a_d: F64
    started: F64
    """s, per fleet vehicle, when its manoeuvre started (inf: never)."""


def lane_of(d: F64) -> I64:
    """The lane index (0 the right-hand lane) the centre's d lies in."""
    return np.minimum(np.maximum(d // LANE_WIDTH, 0), LANES - 1).astype(np.int64)


ATTRIBUTES = ("direction", "lane", "length", "width", "desired", "kind", "m_trigger",
              "m_duration", "m_side")
"""The fleet's per-vehicle constants the steps use, gathered for the vehicles on the road
whenever that set changes (a few times a second), not at every step."""


def simulate(fleet: Fleet, steps: int, record_from: int,
             blocked: dict[tuple[int, int], list[tuple[float, float]]]) -> Simulated:
    """Run ``steps`` steps; record the rows of steps ``record_from`` … ``steps - 1``.

    ``blocked[(direction, lane)]``: time windows (s) in which no background vehicle enters the
    lane (the planted manoeuvres' room); a background vehicle due then is dropped.
    """
    f = fleet.arrays()
    n = f["lane"].size
    s = np.zeros(n)
    v = np.zeros(n)
    status = np.zeros(n, dtype=np.int8)  # 0 waiting, 1 on the road, 2 gone
    spawn_step = np.round(f["spawn_time"] / DT).astype(np.int64)
    planted = np.flatnonzero(~f["background"])
    planted_due = {int(k): planted[spawn_step[planted] == k]
                   for k in np.unique(spawn_step[planted])}
    queues = _background_queues(f)
    closed = _closed_steps(blocked, steps)
    started = np.full(n, np.inf)
    rows: list[tuple[np.ndarray, ...]] = []
    act = np.zeros(0, dtype=np.int64)
    a: dict[str, np.ndarray] = {}
    man = np.zeros(0, dtype=np.int64)
    changed = True

    def on_road() -> tuple[I64, dict[str, np.ndarray], I64]:
        act = np.flatnonzero(status == 1)
        a = {name: f[name][act] for name in ATTRIBUTES}
        a["base"] = (a["lane"] + 0.5) * LANE_WIDTH
        a["m_start"] = started[act]
        a["half"] = 0.5 * a["length"]
        return act, a, np.flatnonzero(a["kind"] != NO_MANOEUVRE)

    for k in range(steps):
        t = k * DT
        if k in planted_due:
            due = planted_due[k]
            s[due], v[due], status[due] = f["spawn_s"][due], f["spawn_v"][due], 1
            changed = True
        if changed:
            act, a, man = on_road()
            changed = False
        if _spawn_background(k, f, queues, closed, s, v, status, spawn_step, act, a):
            act, a, man = on_road()
        if act.size == 0:
            continue
        sa, va = s[act], v[act]
        d = a["base"].copy()
        vd = np.zeros(act.size)
        ad = np.zeros(act.size)
        if man.size:
            fresh = man[~np.isfinite(a["m_start"][man]) & (sa[man] >= a["m_trigger"][man])]
            if fresh.size:
                started[act[fresh]] = a["m_start"][fresh] = t
            tau = t - a["m_start"][man]
            tau[~np.isfinite(tau)] = -1.0  # (not started yet)
            off, vd[man], ad[man] = lateral(a["kind"][man], tau,
                                            a["m_duration"][man], a["m_side"][man])
            d[man] += off
        acc = _accelerations(a, sa, va, d, t)
        if k >= record_from:
            seen = np.flatnonzero((sa - a["half"] >= 0.0) & (sa + a["half"] <= STRETCH))
            if seen.size:
                rows.append((act[seen], np.full(seen.size, k), sa[seen], d[seen], va[seen],
                             vd[seen], acc[seen], ad[seen]))
        # ballistic step; a vehicle that would stop stops within the step
        v_new = np.maximum(va + acc * DT, 0.0)
        sa += va * DT + 0.5 * (v_new - va) * DT
        s[act], v[act] = sa, v_new
        gone = sa - a["half"] > STRETCH + EXIT
        if gone.any():
            status[act[gone]] = 2
            changed = True
    if not rows:
        empty = np.zeros(0)
        return Simulated(empty.astype(np.int64), empty.astype(np.int64), empty, empty, empty,
                         empty, empty, empty, started)
    cols = [np.concatenate(c) for c in zip(*rows, strict=True)]
    return Simulated(cols[0].astype(np.int64), cols[1].astype(np.int64), cols[2], cols[3],
                     cols[4], cols[5], cols[6], cols[7], started)


def _closed_steps(blocked: dict[tuple[int, int], list[tuple[float, float]]], steps: int
                  ) -> dict[tuple[int, int], np.ndarray]:
    """Per (direction, lane) whether each step lies in a blocked window."""
    out = {}
    for key, windows in blocked.items():
        closed = np.zeros(steps + 1, dtype=bool)
        for lo, hi in windows:
            closed[max(int(np.floor(lo / DT)), 0):max(int(np.ceil(hi / DT)) + 1, 0)] = True
        out[key] = closed
    return out


def _background_queues(f: dict[str, np.ndarray]) -> dict[tuple[int, int], list[int]]:
    """Per (direction, lane) the background vehicles in order of arrival."""
    queues: dict[tuple[int, int], list[int]] = {}
    for i in np.flatnonzero(f["background"]):
        key = (int(f["direction"][i]), int(f["lane"][i]))
        queues.setdefault(key, []).append(int(i))
    for q in queues.values():
        q.sort(key=lambda i: (float(f["spawn_time"][i]), i))
        q.reverse()  # (popped from the end)
    return queues


def _spawn_background(k: int, f: dict[str, np.ndarray], queues: dict[tuple[int, int], list[int]],
                      closed: dict[tuple[int, int], np.ndarray], s: F64, v: F64,
                      status: np.ndarray, spawn_step: I64, act: I64,
                      a: dict[str, np.ndarray]) -> bool:
    """Let the first waiting background vehicle of each lane enter at -ENTRY when it is due and
    the vehicle last in its lane is far enough ahead; it enters at its desired speed, or that
    vehicle's if it is near.  One due while its lane is closed (a planted manoeuvre's room) is
    dropped, so that it cannot enter later into that room either.  ``act``, ``a``: the
    vehicles on the road and their attributes (each lane takes at most one a step, so they need
    no update within it).  Whether any entered."""
    entered = False
    for key, q in queues.items():
        if not q or spawn_step[q[-1]] > k:
            continue
        if key in closed and closed[key][k]:
            while q and spawn_step[q[-1]] <= k:
                q.pop()
            continue
        direction, lane = key
        i = q[-1]
        mine = act[(a["direction"] == direction) & (a["lane"] == lane)]
        speed = float(f["desired"][i])
        front = -ENTRY + 0.5 * f["length"][i]
        if mine.size:
            j = mine[np.argmin(s[mine])]
            gap = s[j] - 0.5 * f["length"][j] - front
            if gap < IDM_GAP + IDM_HEADWAY * v[j]:
                continue  # (waits; the lane's traffic is dense here)
            if gap < 150.0:
                speed = min(speed, float(v[j]))
        q.pop()
        s[i], v[i], status[i] = -ENTRY, speed, 1
        entered = True
    return entered


def _accelerations(a: dict[str, np.ndarray], s: F64, v: F64, d: F64, t: float) -> F64:
    """The car-following law's acceleration of each vehicle on the road.

    A vehicle is a leader in the lane of its centre (its laneId's): a follower reacts to a
    vehicle cutting in when its centre crosses the marking, not before, which stands for the
    follower's time to see and react (and keeps its speed undisturbed at the cut-in's
    reference instant, which comes earlier).  A vehicle looks for its leader in its centre's
    lane and, during a lane change, also in the lane it moves into (so it keeps its distance
    to the vehicle ahead there); it follows the nearer of the two.
    """
    length, direction = a["length"], a["direction"]
    n = s.size
    centre = lane_of(d)
    # (only a manoeuvring vehicle's body can overlap a second lane)
    moving = np.flatnonzero(a["kind"] == LANE_CHANGE)
    lead_idx, lead_lane = np.arange(n), centre
    look_idx, look_lane = lead_idx, lead_lane
    if moving.size:
        # lookers: also the target lane of a lane change under way
        tau = t - a["m_start"][moving]
        target = a["lane"][moving] + np.rint(a["m_side"][moving]).astype(np.int64)
        extra = (tau >= 0) & (tau <= a["m_duration"][moving]) & (target != centre[moving])
        if extra.any():
            look_idx = np.concatenate([lead_idx, moving[extra]])
            look_lane = np.concatenate([lead_lane, target[extra]])
    span = STRETCH + ENTRY + EXIT + 10_000.0
    lead_key = (direction[lead_idx] * LANES + lead_lane) * span + s[lead_idx]
    order = np.argsort(lead_key, kind="stable")
    sorted_key = lead_key[order]
    look_key = lead_key if look_idx is lead_idx else (
        (direction[look_idx] * LANES + look_lane) * span + s[look_idx])
    # (the looker's own entry has the same key and is skipped by side="right")
    pos = np.searchsorted(sorted_key, look_key, side="right")
    has = pos < sorted_key.size
    cand = order[np.minimum(pos, sorted_key.size - 1)]
    leader = lead_idx[cand]
    has &= (lead_key[cand] - look_key < LOOK_AHEAD + 50.0) & (leader != look_idx)
    # (same direction and lane: the keys of two groups lie `span` apart)
    gap = s[leader] - s[look_idx] - 0.5 * (length[leader] + length[look_idx])
    has &= gap < LOOK_AHEAD
    acc_look = _idm(v[look_idx], a["desired"][look_idx], np.where(has, gap, np.inf),
                    np.where(has, v[look_idx] - v[leader], 0.0))
    if look_idx.size == n:
        acc = acc_look
    else:
        acc = np.full(n, np.inf)
        np.minimum.at(acc, look_idx, acc_look)
    return np.minimum(np.maximum(acc, -MAX_DECEL), IDM_ACCEL)


def _idm(v: F64, v0: F64, gap: F64, closing: F64) -> F64:
    """The Intelligent Driver Model's acceleration (m/s²) at speed ``v``, desired speed ``v0``,
    bumper gap ``gap`` (inf: none ahead) and closing speed ``closing`` = v - v_leader."""
    free = 1.0 - (v / np.maximum(v0, 0.1)) ** 4
    star = IDM_GAP + np.maximum(0.0, v * IDM_HEADWAY
                                + v * closing / (2 * np.sqrt(IDM_ACCEL * IDM_DECEL)))
    with np.errstate(divide="ignore", invalid="ignore"):
        inter = np.where(np.isfinite(gap), (star / np.maximum(gap, 0.1)) ** 2, 0.0)
    return np.asarray(IDM_ACCEL * (free - inter), dtype=np.float64)
