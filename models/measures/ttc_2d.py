"""The 2-D TTC: max(TTC_lon, TTC_lat), uncapped in default, the reference's capped one in jrc."""

from __future__ import annotations

import numpy as np

from models.base import EgoObs, TargetObs
from models.measures.base import F64, Accumulator, Freeze, MeasureInfo, Sample
from models.ops import Value, minimum_of

REFERENCE_MAX_TTC = 4.0
"""s, the reference's cap of both halves of its 2-D TTC."""


def reference_lateral_ttc(lat_gap: F64, toward: F64, max_ttc: float = REFERENCE_MAX_TTC
                          ) -> F64:
    """The lateral half of the reference's 2-D TTC: min(headway / speed, 4), 0 on overlap,
    with exact zero speeds replaced by 0.001 (the reference's comparison_cut_in.py)."""
    speed = np.where(toward == 0, 0.001, toward)
    with np.errstate(divide="ignore", invalid="ignore"):
        ttc = np.minimum(lat_gap / speed, max_ttc)
    return np.where(lat_gap < 0, 0.0, ttc)


def reference_ttc_2d(ego: EgoObs, t: TargetObs, rel_lon: Value, rel_lat: Value) -> Value:
    """The reference's capped 2-D TTC at one sample: the longitudinal half forced to 4 s when
    opening, 10 s once the vehicles have passed each other, 0 while they overlap
    longitudinally; the lateral half precomputed by the world where it has it."""
    max_ttc = REFERENCE_MAX_TTC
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


class MinTTC2D(Accumulator):
    info = MeasureInfo("min_ttc_2d", "s", "lower", "minimum 2-D TTC max(TTC_lon, TTC_lat)")
    freeze = Freeze.IF_STOP_AT_CONTACT
    initial = np.nan

    def on_sample(self, s: Sample) -> None:
        ego = s.ego
        values = []
        with np.errstate(divide="ignore", invalid="ignore"):
            for t in s.targets:
                rel_lon = ego.speed - t.speed
                rel_lat = t.lat_speed_toward
                if self.run.profile.ttc2d_capped:
                    values.append(reference_ttc_2d(ego, t, rel_lon, rel_lat))
                else:
                    closing = rel_lon * (1.0 - 2.0 * t.ego_ahead)
                    lon = np.where(t.lon_sep <= 0, 0.0,
                                   np.where(closing > 0, t.lon_sep / closing, np.inf))
                    lat = np.where(t.lat_gap <= 0, 0.0,
                                   np.where(rel_lat > 0, t.lat_gap / rel_lat, np.inf))
                    values.append(np.maximum(lon, lat))
                if t.tested is not True:
                    values[-1] = np.where(t.tested, values[-1], np.nan)
        # fmin: a NaN (an untested vehicle) leaves the minimum as it is.
        np.fmin(self.value, minimum_of(self.run.ops, values), out=self.value)
