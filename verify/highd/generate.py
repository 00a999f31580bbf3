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
- ``enter_mid``, ``leave_mid``: a lane change whose laneId switches 0.4 s after the vehicle
  enters the recording or 0.4 s before it leaves (a follower behind): no stable lane before or
  after within the recording.

Each group gets room (``verify.highd.plant``): the planted vehicles are placed so that nobody
of another group comes within ``plant.SEPARATION`` of them while they matter, and no
background vehicle enters their lanes for a while before and after (so none is ahead or behind
within reach).  The room is planned with constant speeds; the noise-free simulation is then
checked against the rule for every planted group (``_check``), and a group that does not come
out as planned (a background vehicle too near, a follower that braked its gap away) loses its
manoeuvre and the traffic is simulated again, so every lane change of a recording is a
planted, checked event.

The labels (``PlantedEvent``) come from the noise-free simulation: for a cut-in the reference
instant of ``verify.highd.instant`` applied to C's lateral speed toward F's lane over the
manoeuvre, and F's speed, C's speed and the bumper gap at that frame.  Measurement noise
(``Noise``) is added to what is written only.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from verify.highd import instant, rule, traffic, writer
from verify.highd.plant import KINDS, NEGATIVES, STABLE, Group, fleet_of, schedule
from verify.highd.traffic import DT, FRAME_RATE, Fleet
from verify.highd.writer import Rows

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

EVENTS_FILE = "plantedEvents"
"""``NN_plantedEvents.csv``: the labels, our own file beside the recording (not highD's)."""

EVENT_COLUMNS = ("kind", "vehicle_id", "follower_id", "frame", "v_ego", "v_cut", "dx0", "v_lat")

WARM_UP = 40.0
"""s simulated before the first frame, so that the stretch is full of traffic at frame 1."""


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the measurement noise added to the written values (independent
    per row, Gaussian); highD's own values come from smoothed tracks, so keep them modest."""

    position: float = 0.05
    """m, on x and y."""
    velocity: float = 0.02
    """m/s, on xVelocity and yVelocity.  Smaller than the position's: highD's velocities are
    derivatives of smoothed tracks, and independent noise of 0.05 m/s on the bell of a slow
    lane change (0.3-0.5 m/s peak) moves its reference instant by about a second."""
    acceleration: float = 0.05
    """m/s², on xAcceleration and yAcceleration."""


NO_NOISE = Noise(0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Settings:
    minutes: float = 17.0
    """min recorded (highD's recordings last about 17)."""
    seed: int = 0
    noise: Noise = field(default_factory=Noise)
    flow: float = 3_000.0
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


def _check(group: Group, ids: I64, view: _View, frame_of: Callable[[float], int]) -> str:
    """Why the group did not come out as planned, by the rule's own terms (noise-free); ""
    if it did."""
    fps = FRAME_RATE
    stable = round(STABLE * fps)
    vid = int(ids[group.fleet_index[group.mover]])
    fid = int(ids[group.fleet_index[group.follower]]) if group.follower >= 0 else 0
    if vid == 0 or (group.follower >= 0 and fid == 0):
        return "a vehicle never recorded"
    if not math.isfinite(group.started):
        return "the manoeuvre never started"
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
    edge = 0.8 * rule.MIN_STABLE * fps  # (planned: EDGE)
    if kind == "enter_mid":
        return "" if 1 <= n_before <= edge and n_after >= stable else "not mid-manoeuvre"
    if kind == "leave_mid":
        if n_before < stable or not 1 <= n_after <= edge:
            return "not mid-manoeuvre"
        return "" if view.at(fid, change) >= 0 else "follower not recorded at the change"
    if n_before < stable or n_after < stable:
        return "lane not stable"
    m = group.members[group.mover]
    start, end = frame_of(group.started), frame_of(group.started + m.duration)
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
    # (from before the manoeuvre, so also at the reference instant, to after the change)
    if view.at(fid, start - stable) < 0 or view.at(fid, max(end, change + stable)) < 0:
        return "follower not recorded around the manoeuvre"
    if np.any(rows.lane[fr] != new_lane):
        return "follower not in the lane"
    rf, rc = view.at(fid, change), view.at(vid, change)
    if view.id_at("precedingId", rf) != vid or view.id_at("followingId", rc) != fid:
        return "not mutual neighbours"
    gap = (rows.s[rc] - rows.length[rc] / 2) - (rows.s[rf] + rows.length[rf] / 2)
    return "" if 2.0 <= gap <= 0.8 * rule.MAX_GAP else f"gap {gap:.1f} m"


def _label(group: Group, ids: I64, view: _View, frame_of: Callable[[float], int]
           ) -> PlantedEvent:
    vid = int(ids[group.fleet_index[group.mover]])
    fid = int(ids[group.fleet_index[group.follower]]) if group.follower >= 0 else 0
    m = group.members[group.mover]
    start = frame_of(group.started)
    if group.kind != "cut_in":
        return PlantedEvent(group.kind, vid, fid, start)
    end = frame_of(group.started + m.duration)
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
    groups = schedule(settings.cut_ins, settings.spacing, rng, start + 1.0, end - 1.0)
    background_rng = np.random.default_rng(rng.integers(2**63))
    fleet, blocked = fleet_of(groups, background_rng, settings.flow, end)
    if not fleet.lane:
        # (an empty recording is of no use, and a reader would find no vehicle in it)
        raise ValueError(f"no vehicles to simulate: {settings.flow:g} vehicles/h over "
                         f"{settings.minutes:g} min bring none and no planted event fits; "
                         "give more --minutes or --flow")

    def frame_of(t: float) -> int:
        return round(t / DT) - record_from + 1

    live = list(groups)
    dropped = 0
    # each round drops at least one group or ends: this ends (at worst with no group left)
    for round_ in range(len(groups) + 1):
        sim = traffic.simulate(fleet, steps, record_from, blocked)
        rows, ids, truck = _rows(sim, fleet, record_from)
        view = _View.of(rows)
        for g in live:
            g.started = float(sim.started[g.fleet_index[g.mover]])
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
        raise AssertionError("unreachable: the last round has no group left to fail")
    events = tuple(sorted((_label(g, ids, view, frame_of) for g in live),
                          key=lambda e: (e.frame, e.vehicle_id)))
    manoeuvres = {}
    for g in live:
        m = g.members[g.mover]
        manoeuvres[int(ids[g.fleet_index[g.mover]])] = (
            frame_of(g.started), frame_of(g.started + m.duration))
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
           "generate", "overlaps", "read_events", "segments", "write"]
