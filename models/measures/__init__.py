"""Per-scenario measures, accumulated inside the time loop (no trace is stored for them).

One module per family of measures, one accumulator per measure, each with its key, unit and
description; :mod:`models.measures.recorder` holds the registry (in output order) and the
recorder that feeds every accumulator of it.

Robustness (the same number is used by the falsifier and the certifier):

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

from models.measures.base import MeasureInfo
from models.measures.recorder import MEASURES, REGISTRY, Recorder

__all__ = ["MEASURES", "REGISTRY", "MeasureInfo", "Recorder"]
