"""Per-scenario measures, accumulated inside the time loop (no trace is stored for them).

Robustness (DESIGN.md §4; the same number is used by the falsifier and the certifier):

    robustness = min over samples k (up to and including the first contact)
                 and over other vehicles of  max(lon_sep_k, lat_gap_k)

where ``lon_sep`` is the signed longitudinal separation of the two rectangles (bumper to bumper,
whichever is ahead; negative = overlap) and ``lat_gap`` the signed lateral one.  The rectangles
overlap (contact) iff both are negative, i.e. iff ``max(lon_sep, lat_gap) < 0``: robustness is
negative exactly when some sample has contact.  Touching (a zero gap) is not contact.

Measures are taken up to the first contact (what follows a crash is not physics); the ``jrc``
profile's own outputs (the capped 2-D TTC and FSM's maxima) follow the reference over the
whole run.

TTC-based measures concern vehicles in the ego's path (lateral overlap of the bodies):
``ttc = lon_sep / closing speed`` while closing (0 at contact, inf otherwise); ``DHW`` is the gap
to a vehicle ahead in the path, ``THW = DHW / v_ego``, ``ITTC = 1/TTC``.  The 2-D TTC (the
reference's) is ``max(TTC_lon, TTC_lat)`` over all samples, the lateral part being
``lat_gap / lateral closing speed``; it is uncapped in ``default`` and capped at 4 s with the
reference's forcing rules in ``jrc``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from models.base import LANE_WIDTH, EgoObs, TargetObs
from models.ops import Bool, Ops, Value, maximum_of, minimum_of
from models.profile import Profile
from models.reference_world import reference_lateral_ttc


@dataclass(frozen=True)
class MeasureInfo:
    unit: str
    worse: str  # "lower" or "higher": the direction in which the value is more critical
    description: str


MEASURES: dict[str, MeasureInfo] = {
    "contact": MeasureInfo("-", "higher", "the rectangles overlapped at some sample"),
    "contact_time": MeasureInfo("s", "lower", "time of the first contact (NaN without contact)"),
    "crash_type": MeasureInfo(
        "-", "higher", "0 none, 1 ego centre ahead of the other's at first contact, 2 behind"
    ),
    "impact_speed": MeasureInfo("m/s", "higher", "|v_ego - v_other| at first contact"),
    "robustness": MeasureInfo("m", "lower", "min over samples of max(lon_sep, lat_gap)"),
    "min_ttc": MeasureInfo("s", "lower", "minimum 1-D TTC to vehicles in the ego's path"),
    "min_ttc_2d": MeasureInfo("s", "lower", "minimum 2-D TTC max(TTC_lon, TTC_lat)"),
    "min_dhw": MeasureInfo("m", "lower", "minimum distance headway to a vehicle ahead in path"),
    "min_thw": MeasureInfo("s", "lower", "minimum time headway DHW / v_ego"),
    "max_ittc": MeasureInfo("1/s", "higher", "maximum inverse TTC"),
    "max_deceleration": MeasureInfo("m/s²", "higher", "largest deceleration of the ego"),
    "max_jerk": MeasureInfo("m/s³", "higher", "largest |jerk| of the ego"),
    "first_unsafe_time": MeasureInfo(
        "s", "lower", "time of the model's first unsafe verdict (NaN if never)"
    ),
    "max_pfs": MeasureInfo("-", "higher", "FSM: maximum proactive fuzzy safety metric"),
    "max_cfs": MeasureInfo("-", "higher", "FSM: maximum critical fuzzy safety metric"),
    "lane_change": MeasureInfo("-", "higher", "the ego started an evasive lane change"),
    "lane_change_time": MeasureInfo("s", "lower", "start of the lane change (NaN if none)"),
    "lane_change_crash": MeasureInfo(
        "-", "higher", "first contact, after the lane change started, with a vehicle in the "
        "escape lane (a crash the lane change caused)"),
    "contact_vehicle": MeasureInfo("-", "higher", "index of the vehicle first hit (-1: none)"),
}

_BIG = 1.0e12  # stands for "no such sample" in min/max accumulators (kept finite: 0 * inf = nan)
_EPS = 1.0e-12

# Measures that freeze at the first contact (or at the reference CC's early stop); with
# ``stop_at_contact`` (default profile) every measure does.
_GENERIC = ("robustness", "max_ittc", "min_dhw", "min_thw", "max_deceleration", "max_jerk")
_REFERENCE_OWN = ("min_ttc_2d", "max_pfs", "max_cfs", "first_unsafe")


class Recorder:
    """Accumulates the measures of a batch of scenarios, step by step.

    With the numeric backend every measure is kept; the scenarios whose run is over are
    finalised with :meth:`finalize` and the caller stores their values (their later values are
    ignored), so the hot loop needs no masked updates.  With the symbolic and interval backends
    only contact and robustness are kept, and updates after a contact are masked with ``where``.
    """

    def __init__(self, ops: Ops, profile: Profile, freq: float, like: Value) -> None:
        self.ops = ops
        self.profile = profile
        self.freq = freq
        self.numeric = ops.exact
        self.contact: Bool = ops.full(like, 0.0) > 1.0
        self.robustness: Value = ops.full(like, _BIG)
        if not self.numeric:
            return
        n = np.shape(like)[0]
        self.closed = np.zeros(n, dtype=bool)  # generic measures frozen (contact or stop)
        self.contact_time = np.full(n, np.nan)
        self.crash_type = np.zeros(n, dtype=np.int8)
        self.impact_speed = np.full(n, np.nan)
        self.max_ittc = np.zeros(n)
        self.min_dhw = np.full(n, _BIG)
        self.min_thw = np.full(n, _BIG)
        self.min_ttc_2d = np.full(n, np.nan)
        self.max_deceleration = np.zeros(n)
        self.max_jerk = np.zeros(n)
        self.prev_accel = np.zeros(n)
        self.first_unsafe = np.full(n, np.nan)
        self.max_pfs = np.zeros(n)
        self.max_cfs = np.zeros(n)
        self.lane_change_time = np.full(n, np.nan)
        self.lane_change_crash = np.zeros(n, dtype=bool)
        self.contact_vehicle = np.full(n, -1, dtype=np.int16)
        self.frozen = _GENERIC + (_REFERENCE_OWN if profile.stop_at_contact else ())
        self.snapshot = {name: np.zeros(n) for name in self.frozen}

    _BATCH = ("closed", "contact", "robustness", "contact_time", "crash_type", "impact_speed",
              "max_ittc", "min_dhw", "min_thw", "min_ttc_2d", "max_deceleration", "max_jerk",
              "prev_accel", "first_unsafe", "max_pfs", "max_cfs", "lane_change_time",
              "lane_change_crash", "contact_vehicle")

    def take(self, keep: np.ndarray) -> None:
        """Keep only the scenarios ``keep`` (numeric backend; the batch is being compacted)."""
        for name in self._BATCH:
            setattr(self, name, getattr(self, name)[keep])
        self.snapshot = {name: arr[keep] for name, arr in self.snapshot.items()}

    # -- per sample ---------------------------------------------------------------------------
    def sample(self, k: int, ego: EgoObs, targets: list[TargetObs],
               untested: Value | None = None) -> None:
        """Sample k.  ``untested``: scenarios whose sample k is outside the tested run
        (the reference never tests its last sample); only the 2-D TTC takes those."""
        ops = self.ops
        if self.numeric:
            self._ttc_2d(ego, targets)
        seps = [ops.maximum(t.lon_sep, t.lat_gap) if t.tested is True
                else ops.where(t.tested, ops.maximum(t.lon_sep, t.lat_gap), _BIG)
                for t in targets]
        sep = minimum_of(ops, seps)
        contact_now = sep < 0
        if not self.numeric:
            alive = ops.logical_not(self.contact)
            self.robustness = ops.where(alive, ops.minimum(self.robustness, sep), self.robustness)
            self.contact = ops.logical_or(self.contact, contact_now)
            return
        np.minimum(self.robustness, sep, out=self.robustness)
        self._headways(ego, targets)
        if ego.changing_lane is not False:
            started = np.asarray(ego.changing_lane) & np.isnan(self.lane_change_time) \
                & ~self.closed
            if started.any():
                self.lane_change_time[started] = k / self.freq
        new = contact_now & ~self.closed
        if untested is not None:
            new &= ~untested
        if new.any():
            self._record_contact(k, new, ego, targets)

    def _record_contact(self, k: int, new: np.ndarray, ego: EgoObs,
                        targets: list[TargetObs]) -> None:
        t = k / self.freq
        self.contact_time[new] = t
        # The first vehicle found in contact decides type and impact speed.
        hit = np.zeros_like(new)
        changing = np.broadcast_to(ego.changing_lane, new.shape)
        for i, target in enumerate(targets):
            now = new & ~hit & (np.maximum(target.lon_sep, target.lat_gap) < 0) & target.tested
            ahead = np.broadcast_to(target.ego_ahead, new.shape)
            self.crash_type[now] = np.where(ahead[now], 1, 2)
            rel = np.abs(np.broadcast_to(ego.speed - target.speed, new.shape))
            self.impact_speed[now] = rel[now]
            self.contact_vehicle[now] = i
            if ego.escape_lanes:
                escape_y = ego.escape_lanes[0] * LANE_WIDTH
                in_escape = np.abs(np.broadcast_to(target.lateral, new.shape) - escape_y) \
                    < LANE_WIDTH / 2
                self.lane_change_crash[now] = (changing & in_escape)[now]
            hit |= now
        self.contact = self.contact | new
        self.close(new)

    def close(self, mask: np.ndarray) -> None:
        """Freeze the generic measures of ``mask`` (contact, or the reference CC's stop)."""
        fresh = mask & ~self.closed
        if not fresh.any():
            return
        for name in self.frozen:
            self.snapshot[name][fresh] = getattr(self, name)[fresh]
        self.closed |= fresh

    def _headways(self, ego: EgoObs, targets: list[TargetObs]) -> None:
        inv, dhw, thw = [], [], []
        speed = np.maximum(ego.speed, _EPS)
        for t in targets:
            in_path = t.lat_gap < 0
            if t.tested is not True:
                in_path = in_path & t.tested
            # Rate at which the longitudinal separation shrinks (sign flips when ego is ahead).
            closing = (ego.speed - t.speed) * (1.0 - 2.0 * t.ego_ahead)
            inv.append(in_path * np.maximum(closing, 0.0) / np.maximum(t.lon_sep, _EPS))
            # "No vehicle ahead in the path" adds _BIG (kept finite: 0 * inf would be nan).
            absent = (1.0 - (in_path & ~np.asarray(t.ego_ahead))) * _BIG
            dhw.append(t.gap + absent)
            thw.append(t.gap / speed + absent)
        np.maximum(self.max_ittc, maximum_of(self.ops, inv), out=self.max_ittc)
        np.minimum(self.min_dhw, minimum_of(self.ops, dhw), out=self.min_dhw)
        np.minimum(self.min_thw, minimum_of(self.ops, thw), out=self.min_thw)

    def _ttc_2d(self, ego: EgoObs, targets: list[TargetObs]) -> None:
        values = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in targets:
                rel_lon = ego.speed - t.speed
                rel_lat = t.lat_speed_toward
                if self.profile.ttc2d_capped:
                    values.append(_reference_ttc_2d(ego, t, rel_lon, rel_lat))
                else:
                    closing = rel_lon * (1.0 - 2.0 * t.ego_ahead)
                    lon = np.where(t.lon_sep <= 0, 0.0,
                                   np.where(closing > 0, t.lon_sep / closing, np.inf))
                    lat = np.where(t.lat_gap <= 0, 0.0,
                                   np.where(rel_lat > 0, t.lat_gap / rel_lat, np.inf))
                    values.append(np.maximum(lon, lat))
                if t.tested is not True:
                    values[-1] = np.where(t.tested, values[-1], np.nan)
        np.fmin(self.min_ttc_2d, minimum_of(self.ops, values), out=self.min_ttc_2d)

    # -- per step -----------------------------------------------------------------------------
    def command(self, k: int, unsafe: Bool, was_latched: Bool, pfs: Value | None,
                cfs: Value | None) -> None:
        if not self.numeric:
            return
        first = unsafe & ~was_latched & ~self.closed
        if first.any():
            self.first_unsafe[first] = k / self.freq
        if pfs is not None:
            np.maximum(self.max_pfs, pfs, out=self.max_pfs)
        if cfs is not None:
            np.maximum(self.max_cfs, cfs, out=self.max_cfs)

    def applied(self, accel: Value) -> None:
        """The ego's mean acceleration over the step just taken (m/s²)."""
        if not self.numeric:
            return
        np.maximum(self.max_deceleration, -accel, out=self.max_deceleration)
        jerk = np.abs(accel - self.prev_accel) * self.freq
        np.maximum(self.max_jerk, jerk, out=self.max_jerk)
        self.prev_accel = np.asarray(accel, dtype=np.float64)

    # -- results ------------------------------------------------------------------------------
    def finalize(self, idx: np.ndarray | slice | None = None) -> dict[str, Value]:
        """Measures of the scenarios ``idx`` (all by default)."""
        if not self.numeric:
            return {"contact": self.contact, "robustness": self.robustness}
        sel = slice(None) if idx is None else idx

        def generic(name: str) -> np.ndarray:
            running = getattr(self, name)[sel]
            if name not in self.frozen:
                return running.copy()
            return np.where(self.closed[sel], self.snapshot[name][sel], running)

        contact = self.contact[sel]
        max_ittc = generic("max_ittc")
        with np.errstate(divide="ignore"):
            min_ttc = np.where(contact, 0.0, 1.0 / max_ittc)
        dhw = generic("min_dhw")
        thw = generic("min_thw")
        out: dict[str, Value] = {
            "contact": contact.copy(),
            "contact_time": self.contact_time[sel].copy(),
            "crash_type": self.crash_type[sel].copy(),
            "impact_speed": self.impact_speed[sel].copy(),
            "robustness": generic("robustness"),
            "min_ttc": min_ttc,
            "min_ttc_2d": generic("min_ttc_2d"),
            "min_dhw": np.where(dhw >= _BIG / 10, np.inf, dhw),
            "min_thw": np.where(thw >= _BIG / 10, np.inf, thw),
            "max_ittc": np.where(contact, np.inf, max_ittc),
            "max_deceleration": generic("max_deceleration"),
            "max_jerk": generic("max_jerk"),
            "first_unsafe_time": generic("first_unsafe"),
            "max_pfs": generic("max_pfs"),
            "max_cfs": generic("max_cfs"),
            "lane_change": ~np.isnan(self.lane_change_time[sel]),
            "lane_change_time": self.lane_change_time[sel].copy(),
            "lane_change_crash": self.lane_change_crash[sel].copy(),
            "contact_vehicle": self.contact_vehicle[sel].copy(),
        }
        return out


def _reference_ttc_2d(ego: EgoObs, t: TargetObs, rel_lon: Value, rel_lat: Value) -> Value:
    """The reference's capped 2-D TTC at one sample (spec/jrc-profile.md item 12)."""
    max_ttc = 4.0
    headway = t.gap
    overlap_len = -ego.shape.length - t.shape.length
    ttc_lon = np.minimum(headway / rel_lon, max_ttc)
    ttc_lon[rel_lon < 0] = max_ttc
    ttc_lon[headway < overlap_len] = 10.0
    ttc_lon[(headway > overlap_len) & (headway <= 0)] = 0.0
    ttc_lat = t.ttc_lat
    if ttc_lat is None:
        ttc_lat = reference_lateral_ttc(t.lat_gap, rel_lat, max_ttc)
    return np.maximum(ttc_lon, ttc_lat)

