"""recorded_cut_in: a recorded cut-in replayed with the ego in the follower's place.

"What would this model have done here": every recorded vehicle around the event (the cut-in
vehicle and the others of :class:`cases.recorded.RecordedEvent`) follows its recorded track,
linearly interpolated between frames, with its recorded length and width (trucks too); the
follower's own track is not a vehicle of the replay, the ego takes its place, driven by the
chosen model.  Events are data (:mod:`cases.recorded`); a case holds one bound event set:
:data:`CASE` a small built-in one (:func:`default_events`, cut-ins sampled from the ``cut_in``
case's closed form, no recording), :meth:`RecordedCutIn.with_events` any other (the CLI's
``--events FILE``).

Parameters (a scenario is an event and a perturbation of it):

- ``event``: the index of the event in the bound set, a number in [-0.5, n - 0.5] for n events
  rounded half up (and clipped) to an integer, so that a search over a box may treat it as a
  number and every event k, the interval [k - 0.5, k + 0.5), has the same weight in a random,
  Sobol or CMA-ES search (a range [0, n - 1] would give the first and last half the others');
  ``event=k`` is event k;
- ``lat_scale``: the cut-in's lateral motion time-scaled about the reference instant t = 0, its
  lateral position at t being the recorded one at ``lat_scale``·t: > 1 faster, its lateral
  speeds ``lat_scale`` times the recorded ones; 1 as recorded;
- ``dx_shift`` (m): the cut-in's longitudinal position shifted forward (the gap grows by it);
- ``dv_ego`` (km/h): added to the follower's recorded initial speed.

The run starts ``v_lat``/1.5 s before the reference instant, as the ``cut_in`` case's does (its
lateral ramp at 1.5 m/s² to ``v_lat`` ends at the reference instant), or at the follower's first
recorded frame if that is later.  The ego starts there with the follower's recorded speed (plus
``dv_ego``) as its initial and planned speed, its front bumper at the follower's front bumper
(so the recorded bumper gaps are kept), in the follower's lane's centre (lateral 0; the
follower's own lateral motion is not replayed); it has the default car's shape (4.3 m x 1.9 m,
as in every case) and no escape lane.

A vehicle whose recording ends before the horizon continues at its last speed with its last
lateral position (lateral speed 0): in its last lane; before its first frame it is extrapolated
the same way backward.  Events of one batch have different numbers of vehicles: the vehicle
slots of a batch are as many as its largest event has, and a slot an event has no vehicle for
is masked: invisible, 1 km to the side, 10 km ahead, at the ego's planned speed.

Recorded vehicles cannot react to the ego: contact with one (other than the cut-in vehicle)
whose centre starts behind the ego's does not count, nor is it in the TTC and headway
measures: it would run into the ego only because the ego is slower than the follower was (a
vehicle that follows the follower, or overtakes it).  Contact with the cut-in vehicle and with
every vehicle that starts ahead counts, as in the ``cut_in`` case.

Recorded motion guarantees nothing: every vehicle's ``never_accelerates``, ``constant_speed``,
``lateral_monotone`` and ``approach_monotone`` are False, and it is ``lateral_settled`` only
once its recording has ended (then its lateral speed is 0 for good).  ``default`` profile,
numeric backend only (the tracks are tables, not closed forms an interval or symbolic backend
could evaluate).
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from cases.base import Case, Grid, Parameter, ParameterSpace, Rebuild
from cases.cut_in import LATERAL_ACCEL, cut_in_vehicle
from cases.errors import InputError
from cases.recorded import RecordedEvent, RecordedTrack
from models.base import SafetyModel, VehicleShape
from models.ops import NUMPY, Ops
from models.world import ExactWorld, ScriptedVehicle

F64 = NDArray[np.float64]
I64 = NDArray[np.int64]

MASK_AHEAD = 10_000.0
"""m, bumper gap of a masked vehicle slot (far ahead: never a leader within any horizon)."""

MASK_LATERAL = 1_000.0
"""m, lateral position of a masked vehicle slot (never overlapping the ego's lane)."""

SAMPLE_TOLERANCE = 1e-6
"""Relative deviation of a track's sample spacing from 1/frame_rate still taken as uniform."""

DEFAULT_FRAME_RATE = 25.0
"""Hz, the built-in events' sample rate (highD's)."""

HORIZON = 20.0
"""s, the case's default simulated time (a recorded event is a few seconds long; the rest is
the vehicles' extrapolation)."""


# -- the bound events as flat tables ----------------------------------------------------------

@dataclass(frozen=True)
class Tracks:
    """Every track of an event set in flat arrays, so that a batch gathers its samples with
    one index per scenario and vehicle (no padding of tracks to a common length)."""

    t0: F64
    """s, each track's first sample time (from its event's reference instant)."""
    dt: F64
    """s, each track's sample spacing."""
    count: I64
    """samples of each track."""
    offset: I64
    """index of each track's first sample in the flat arrays."""
    s: F64
    d: F64
    vs: F64
    vd: F64
    length: F64
    width: F64


@dataclass(frozen=True)
class EventTable:
    """An event set as tables: its tracks and, per event, which track fills which slot."""

    tracks: Tracks
    slots: I64
    """(events, slots): track index of each vehicle slot (slot 0 the cut-in; -1: no vehicle)."""
    follower: I64
    """(events,): the follower's track index."""
    start: F64
    """(events,) s: the replay's start, from the reference instant (see the module)."""


def _check_track(track: RecordedTrack, rate: float, where: str) -> None:
    t = np.asarray(track.t, dtype=np.float64)
    cols = [t, *(np.asarray(getattr(track, c), dtype=np.float64) for c in ("s", "d", "vs", "vd"))]
    if t.ndim != 1 or t.size == 0 or any(c.shape != t.shape for c in cols):
        raise InputError(f"{where}: t, s, d, vs and vd must be non-empty and of one length")
    if not all(np.isfinite(c).all() for c in cols):
        raise InputError(f"{where}: samples must be finite numbers")
    if t.size > 1 and np.any(np.abs(np.diff(t) * rate - 1.0) > SAMPLE_TOLERANCE):
        raise InputError(f"{where}: samples must be one frame (1/{rate:g} s) apart")
    if not (np.isfinite(track.length) and track.length > 0
            and np.isfinite(track.width) and track.width > 0):
        raise InputError(f"{where}: length and width must be positive numbers")


def event_table(events: Sequence[RecordedEvent]) -> EventTable:
    """The tables of ``events`` (each validated: InputError naming the event and vehicle)."""
    if not events:
        raise InputError("recorded_cut_in: no events to replay")
    tracks: list[RecordedTrack] = []
    slots: list[list[int]] = []
    followers, starts = [], []
    rates: list[float] = []
    for e, ev in enumerate(events):
        rate = float(ev.frame_rate)
        if not (np.isfinite(rate) and rate > 0):
            raise InputError(f"event {e}: frame_rate must be a positive number")
        if not (np.isfinite(ev.v_lat) and ev.v_lat >= 0):
            raise InputError(f"event {e}: v_lat must be a number >= 0")
        row = []
        for track in (ev.follower, ev.cut_in, *ev.others):
            _check_track(track, rate, f"event {e}, vehicle {track.vehicle_id}")
            tracks.append(track)
            rates.append(rate)
            row.append(len(tracks) - 1)
        followers.append(row[0])
        slots.append(row[1:])
        starts.append(max(-ev.v_lat / LATERAL_ACCEL, float(ev.follower.t[0])))
    width = max(len(r) for r in slots)
    slot_arr = np.full((len(events), width), -1, dtype=np.int64)
    for e, r in enumerate(slots):
        slot_arr[e, :len(r)] = r
    count = np.array([tr.t.size for tr in tracks], dtype=np.int64)

    def flat(col: str) -> F64:
        return np.concatenate([np.asarray(getattr(tr, col), dtype=np.float64) for tr in tracks])

    table = Tracks(
        t0=np.array([tr.t[0] for tr in tracks], dtype=np.float64),
        dt=1.0 / np.array(rates, dtype=np.float64),
        count=count,
        offset=np.concatenate([[0], np.cumsum(count)[:-1]]).astype(np.int64),
        s=flat("s"), d=flat("d"), vs=flat("vs"), vd=flat("vd"),
        length=np.array([tr.length for tr in tracks], dtype=np.float64),
        width=np.array([tr.width for tr in tracks], dtype=np.float64),
    )
    return EventTable(tracks=table, slots=slot_arr, follower=np.array(followers, np.int64),
                      start=np.array(starts, dtype=np.float64))


@dataclass(frozen=True)
class Sample:
    """Tracks at query times (arrays of the queries' shape)."""

    s: F64
    d: F64
    vs: F64
    vd: F64
    ended: Any
    """The query is after the track's last sample (extrapolated: lateral motion over)."""


def sample(tracks: Tracks, index: I64, t: F64) -> Sample:
    """The tracks ``index`` at times ``t`` (s from their events' reference instants): linear
    interpolation between samples, constant speed and lateral position outside them."""
    count, t0, dt, off = (tracks.count[index], tracks.t0[index], tracks.dt[index],
                          tracks.offset[index])
    last = count - 1
    u = (t - t0) / dt  # the query in samples since the first
    i = np.clip(np.floor(u), 0, np.maximum(last - 1, 0)).astype(np.int64)
    j = np.minimum(i + 1, last)
    w = np.clip(u - i, 0.0, 1.0)
    w = np.where(j > i, w, 0.0)  # a single-sample track
    a, b = off + i, off + j

    def lerp(col: F64) -> F64:
        return np.asarray((1.0 - w) * col[a] + w * col[b])

    vs = lerp(tracks.vs)
    # Outside the samples the track moves on at its end's speed, laterally still: the
    # distance beyond the end (before the start: negative) at that speed.
    beyond = np.where(u > last, (u - last) * dt, np.minimum(u, 0.0) * dt)
    s = lerp(tracks.s) + vs * beyond
    outside = (u < 0) | (u > last)
    return Sample(s=s, d=lerp(tracks.d), vs=vs, vd=np.where(outside, 0.0, lerp(tracks.vd)),
                  ended=u > last)


# -- the world of a batch ---------------------------------------------------------------------

@dataclass
class Replay:
    """One batch's recorded vehicles as functions of the world's time t (s since the start):
    every slot's values at t computed at once (cached for the last t: the world asks for
    gap, speed and lateral state of each vehicle at the same t)."""

    tracks: Tracks
    slot_tracks: I64
    """(slots, n): track per slot and scenario (clipped to a valid one where masked)."""
    present: NDArray[np.bool_]
    """(slots, n): the scenario's event has a vehicle in the slot."""
    start: F64
    """(n,) s: the replay's start from the reference instant."""
    lat_scale: F64
    dx_shift: F64
    ego_front0: F64
    """(n,) m: the ego's front bumper at the start (the follower's), in the event's frame."""
    plan_speed: F64
    _cache: tuple[float, dict[str, F64]] | None = None

    def at(self, t: float) -> dict[str, F64]:
        if self._cache is not None and self._cache[0] == t:
            return self._cache[1]
        n_slots, n = self.present.shape
        tau = np.broadcast_to(self.start + t, (n_slots, n))
        # Slot 0 is the cut-in: its lateral motion runs lat_scale times faster about t = 0.
        scale = np.ones((n_slots, n))
        scale[0] = self.lat_scale
        lon = sample(self.tracks, self.slot_tracks, tau)
        lat = sample(self.tracks, self.slot_tracks, scale * tau)
        shift = np.zeros((n_slots, n))
        shift[0] = self.dx_shift
        half = self.tracks.length[self.slot_tracks] / 2
        front = lon.s + shift - half - self.ego_front0 - self.plan_speed * t
        values = {
            "front": np.where(self.present, front, MASK_AHEAD),
            "speed": np.where(self.present, lon.vs, self.plan_speed),
            "lateral": np.where(self.present, lat.d, MASK_LATERAL),
            "lateral_speed": np.where(self.present, scale * lat.vd, 0.0),
            "settled": ~self.present | lat.ended,
        }
        self._cache = (t, values)
        return values


def _slot_shape(tracks: Tracks, index: I64, present: NDArray[np.bool_]) -> VehicleShape:
    """The slot's recorded shapes: one number where the batch's vehicles share it (one
    scenario, or one event), else one per scenario (arrays: every use of a shape is
    arithmetic, and the batch axis is the arrays' first)."""
    default = VehicleShape()
    length = np.where(present, tracks.length[index], default.length)
    width = np.where(present, tracks.width[index], default.width)
    if length.size == 0:  # (an empty batch: compaction once every scenario is done)
        return default
    if np.ptp(length) == 0 and np.ptp(width) == 0:
        return VehicleShape(length=float(length[0]), width=float(width[0]))
    return VehicleShape(length=cast(float, length), width=cast(float, width))


def _vehicle(replay: Replay, slot: int, shape: VehicleShape) -> ScriptedVehicle:
    def value(key: str) -> Any:
        return lambda ops_, t: replay.at(t)[key][slot]

    present = replay.present[slot]
    # A recorded vehicle that started behind the ego only replays what it did behind the
    # follower: if it runs into an ego slower than the follower was, the model is not
    # answerable for it (the cut-in vehicle always is, as in the cut_in case).
    half = (VehicleShape().length + replay.tracks.length[replay.slot_tracks[slot]]) / 2
    counted = replay.at(0.0)["front"][slot] + half > 0
    return ScriptedVehicle(
        front=value("front"), speed=value("speed"), lateral=value("lateral"),
        lateral_speed=value("lateral_speed"), shape=shape,
        visible=lambda ops_, t: present,
        lateral_settled=value("settled"),
        never_accelerates=False, constant_speed=False,
        lateral_monotone=False, approach_monotone=False,
        tested=None if slot == 0 else (lambda ops_, t: counted),
        name="cut_in" if slot == 0 else f"recorded{slot}",
    )


# -- the case ---------------------------------------------------------------------------------

def event_index(value: Any, n_events: int) -> I64:
    """The events ``value`` (the ``event`` parameter, in [-0.5, n - 0.5]) stands for: rounded
    half up, then clipped to [0, n - 1] (only the range's top, n - 0.5, needs the clip)."""
    x = np.floor(np.asarray(value, dtype=np.float64) + 0.5)
    return np.clip(x, 0, n_events - 1).astype(np.int64)


def _space(n_events: int) -> ParameterSpace:
    return ParameterSpace((
        Parameter("event", "", -0.5, n_events - 0.5,
                  "index of the recorded event (rounded half up to an integer)", default=0.0),
        Parameter("lat_scale", "", 0.25, 4.0,
                  "time-scaling of the cut-in's lateral motion (>1 faster; 1 as recorded)",
                  default=1.0),
        Parameter("dx_shift", "m", -100.0, 100.0, "shift of the cut-in's longitudinal position",
                  default=0.0),
        Parameter("dv_ego", "km/h", -100.0, 100.0, "change of the follower's initial speed",
                  default=0.0),
    ))


def _grids(n_events: int) -> dict[str, Grid]:
    every = tuple(float(e) for e in range(n_events))
    return {"events": Grid("events", (("event", every), ("lat_scale", (1.0,)),
                                      ("dx_shift", (0.0,)), ("dv_ego", (0.0,))),
                           description="every event as recorded")}


def _boxes(n_events: int) -> dict[str, dict[str, tuple[float, float]]]:
    return {"perturb": {"event": (-0.5, n_events - 0.5), "lat_scale": (0.5, 2.0),
                        "dx_shift": (-10.0, 10.0), "dv_ego": (-20.0, 20.0)}}


@dataclass
class RecordedCutIn(Case):
    events: tuple[RecordedEvent, ...] = ()
    events_sha256: str | None = None
    """The sha256 digest (hex) of the events file the events were read from; None for the
    built-in events (or events given as data).  A counterexample records it, so that its
    replay can insist on the same file."""

    @functools.cached_property
    def table(self) -> EventTable:
        return event_table(self.events)

    def with_events(self, events: Sequence[RecordedEvent], sha256: str | None = None
                    ) -> RecordedCutIn:
        """The case with ``events`` bound (validated now: InputError naming the event);
        ``sha256``: the digest of the file they were read from."""
        bound = dataclasses.replace(self, events=tuple(events), space=_space(len(events)),
                                    grids=_grids(len(events)), boxes=_boxes(len(events)),
                                    events_sha256=sha256)
        bound.table  # noqa: B018 (validates the events before anything runs)
        return bound

    def build_default(self, ops: Ops, model: SafetyModel, theta: dict[str, Any],
                      freq: float, n_steps: int, rebuild: Rebuild | None) -> ExactWorld:
        if ops is not NUMPY:  # (numeric_only: the callers refuse other backends first)
            raise InputError(f"case {self.name} runs with the numpy backend only (recorded "
                             "tracks are tables)")
        table = self.table
        event = event_index(theta["event"], len(self.events))
        slots = table.slots[event].T  # (slots, n)
        # As many slots as the batch's largest event has vehicles (slot 0, the cut-in, always).
        slots = slots[(slots >= 0).any(axis=1) | (np.arange(slots.shape[0]) == 0)]
        present = slots >= 0
        slot_tracks = np.where(present, slots, table.follower[event][None, :])
        start = table.start[event]
        fol = table.follower[event]
        follower = sample(table.tracks, fol, start)
        speed0 = np.maximum(follower.vs + theta["dv_ego"], 0.0)
        replay = Replay(
            tracks=table.tracks, slot_tracks=slot_tracks, present=present, start=start,
            lat_scale=np.asarray(theta["lat_scale"], dtype=np.float64),
            dx_shift=np.asarray(theta["dx_shift"], dtype=np.float64),
            ego_front0=follower.s + table.tracks.length[fol] / 2, plan_speed=speed0)
        others = [_vehicle(replay, j, _slot_shape(table.tracks, slot_tracks[j], present[j]))
                  for j in range(slots.shape[0])]
        return ExactWorld(ego_speed0=speed0, plan_speed=speed0, others=others,
                          n_steps=n_steps, freq=freq, rebuild=rebuild)


# -- the built-in events: the cut_in case's closed form, sampled ------------------------------

def closed_form_event(v_ego: float, v_cut: float, dx0: float, v_lat: float, *,
                      frame_rate: float = DEFAULT_FRAME_RATE, before: float = 1.0,
                      after: float = HORIZON, cut_in_shape: VehicleShape | None = None,
                      others: Sequence[RecordedTrack] = (), vehicle_id: int = 2
                      ) -> RecordedEvent:
    """The ``cut_in`` case's scenario (km/h, m, m/s) as a recorded event: its closed form
    (:func:`cases.cut_in.cut_in_vehicle`) sampled at ``frame_rate`` from ``before`` s
    before the case's start (v_lat/1.5 s before the reference instant) to ``after`` s
    after the reference instant; the follower at constant v_ego in its lane's centre."""
    if v_lat <= 0:
        raise InputError("closed_form_event: v_lat must be > 0 (a cut-in)")
    shape = cut_in_shape or VehicleShape()
    follower_shape = VehicleShape()
    t_ref = v_lat / LATERAL_ACCEL  # the reference instant in the case's time
    first = int(np.floor(-(t_ref + before) * frame_rate))
    t = np.arange(first, int(np.ceil(after * frame_rate)) + 1) / frame_rate
    ve, vc = v_ego / 3.6, v_cut / 3.6
    theta = {"v_ego": np.array([ve]), "v_cut": np.array([vc]), "dx0": np.array([dx0]),
             "v_lat": np.array([v_lat])}
    closed = cut_in_vehicle(NUMPY, theta)
    # Before the case's start the closed form's lateral ramp is extrapolated backward:
    # there the vehicle still keeps its lane (t_case < 0 is clipped to 0).
    t_case = np.maximum(t + t_ref, 0.0)
    lat = np.array([float(closed.lateral(NUMPY, float(tc))[0]) for tc in t_case])
    vlat = np.array([float(np.asarray(closed.lateral_speed(NUMPY, float(tc)))[0])
                     for tc in t_case])
    s_f = ve * t
    # front(t) is the bumper gap to the plan-following ego, here the follower itself.
    gap = dx0 - (ve - vc) * t
    s_c = s_f + follower_shape.length / 2 + gap + shape.length / 2
    follower = RecordedTrack(1, follower_shape.length, follower_shape.width, t, s_f,
                             np.zeros_like(t), np.full_like(t, ve), np.zeros_like(t))
    cut = RecordedTrack(vehicle_id, shape.length, shape.width, t, s_c, lat,
                        np.full_like(t, vc), vlat)
    return RecordedEvent(recording=0, cut_in_id=vehicle_id, follower_id=1, frame=-first,
                         frame_rate=frame_rate, direction=2, lane_from=3, lane_to=2,
                         v_ego=v_ego, v_cut=v_cut, dx0=dx0, v_lat=v_lat,
                         follower=follower, cut_in=cut, others=tuple(others))


def default_events() -> tuple[RecordedEvent, ...]:
    """The built-in event set: four ``cut_in`` scenarios sampled at 25 Hz (no recording;
    figures on them say nothing about real traffic): a close cut-in, a truck cutting in, a
    slow lateral drift, and a cut-in with a truck ahead in the ego lane."""
    truck = VehicleShape(length=12.0, width=2.5)
    lead = closed_form_event(100.0, 80.0, 60.0, 1.0)  # (a leader 60 m ahead at 80 km/h)
    ahead = dataclasses.replace(lead.cut_in, vehicle_id=3, length=truck.length,
                                width=truck.width, d=np.zeros_like(lead.cut_in.d),
                                vd=np.zeros_like(lead.cut_in.vd),
                                s=lead.cut_in.s + (truck.length - VehicleShape().length) / 2)
    return (
        closed_form_event(100.0, 70.0, 8.0, 1.0),
        closed_form_event(90.0, 75.0, 15.0, 0.8, cut_in_shape=truck),
        closed_form_event(120.0, 100.0, 20.0, 0.4),
        closed_form_event(100.0, 90.0, 25.0, 1.2, others=(ahead,)),
    )


_BUILT_IN = default_events()

CASE = RecordedCutIn(
    name="recorded_cut_in",
    description="a recorded cut-in replayed with the ego in the follower's place",
    space=_space(len(_BUILT_IN)),
    grids=_grids(len(_BUILT_IN)),
    boxes=_boxes(len(_BUILT_IN)),
    horizon=HORIZON,
    map_axes=("event", "dx_shift"),
    numeric_only=True,
    events=_BUILT_IN,
)

__all__ = ["CASE", "RecordedCutIn", "closed_form_event", "default_events", "event_index",
           "event_table", "sample"]
