"""Forward-invariant sets of the common reaction logic, for certification (interval backend).

After its first unsafe verdict and the reaction delay, a model with the common reaction
(:mod:`models.controller`, hold deceleration 0, demand = its maximum deceleration b_max) does one
of two things per step: an unsafe verdict brakes at min(b + j·dt, b_max) from the deceleration
state b (which never decreases), a safe verdict holds the speed.  With one other vehicle ahead at
a constant speed v_f ≥ 0, closing speed w = v_e − v_f, w⁺ = max(w, 0), and n(b) ≥ the braking
steps before the deceleration reaches b_max (⌊(b_max − b)/(j·dt)⌋ + 1; 1 for j = inf):

    φ_b(w) = w⁺·dt·(1 + n(b) + h) + (w⁺)²/(2 b_max)

(h: reaction-delay steps still left, during which the speed is held).  The set
P = {gap > φ_b(w) + ε} is forward-invariant if the model's safe verdict — its lateral
condition holding for good — implies gap − w·dt > φ_b(w) + ε for w > 0 and gap > ε for w ≤ 0
(the model's lemma, next to its equations), and gap > ε > 0 … ≥ 0 means no contact at any later
sample.  The other cases need no model:
- during the delay (h > 0) the speed is held and the gap shrinks by w⁺·dt a step;
- unsafe (h = 0), braking at a ≥ b' = min(b + j·dt, b_max), w' = w − a·dt ≥ 0:
  gap' = gap − w·dt + a·dt²/2 > n(b)·dt·w + w²/(2b_max) + ε + a·dt²/2.  If b' < b_max, then
  n(b') ≤ n(b) − 1 and φ_b'(w') = (1 + n(b'))·dt·w' + w'²/(2b_max) ≤ n(b)·dt·w + w²/(2b_max).
  If b' = b_max (a = b_max, n(b') = 1 ≤ n(b)), then φ_b'(w') = 2·dt·(w − b_max·dt)
  + (w − b_max·dt)²/(2b_max) = w²/(2b_max) + w·dt − 1.5·b_max·dt² ≤ n(b)·dt·w + w²/(2b_max).
  Either way gap' > φ_b'(w') + ε;
- the closing speed reaches 0 within the step (or the ego stops): gap' ≥ gap − w²/(2a) > ε, as
  w²/(2a) < w·dt/2 < φ_b(w) (w < a·dt).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from models import interval as iv
from models.base import ReactionParams
from models.interval import BoolArray
from models.ops import Value


def ramp_steps(reaction: ReactionParams, decel_low: Any, dt: float) -> np.ndarray:
    """n(b): an upper bound on the braking steps before full braking, per row."""
    b_low = np.asarray(iv.as_interval(decel_low).lo, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        steps = np.maximum(reaction.max_decel - b_low, 0.0) / (reaction.brake_jerk * dt)
    # Nudged up before the floor: a quotient rounded down onto an integer must not undercount.
    return np.floor(np.nan_to_num(steps, nan=0.0) * (1 + 1e-9)) + 1.0


def braking_bound(reaction: ReactionParams, closing_speed: Any, ramp: np.ndarray, dt: float,
                  hold_left: Any = 0.0) -> iv.Interval:
    """φ_b(w) of the module docstring, as an interval (its upper bound is the one used)."""
    w = iv.maximum(closing_speed, 0.0)
    steps = iv.Interval(1.0 + ramp + np.asarray(hold_left, dtype=np.float64))  # integers
    return w * (steps * dt) + w.square() / (2 * reaction.max_decel)


def in_invariant_set(reaction: ReactionParams, gap: Any, closing_speed: Any, decel_low: Any,
                     dt: float, hold_left: Any, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows certainly in P (gap > φ_b(w) + margin), and n(b) per row (for the model's lemma)."""
    ramp = ramp_steps(reaction, decel_low, dt)
    phi = braking_bound(reaction, closing_speed, ramp, dt, hold_left) + margin
    return iv.as_interval(gap).lo > phi.hi, ramp


@runtime_checkable
class CertificationLemmas(Protocol):
    """The claims and lemmas certification's exits rest on (the set P above; used by
    verify/certify/kernel.py), for rules with the common reaction; every member may be left at its
    default, which proves nothing.  The arguments are interval enclosures (or their bounds)
    of a batch of parameter boxes, batch axis first; the answers are boolean arrays, one per
    row, true where the claim certainly holds for every point of the row.  Kept small on
    purpose: it grows with the certification of every model."""

    @property
    def safe_when_ahead(self) -> bool:
        """A target certainly behind the ego (``ego_ahead``: its centre behind the ego's) is
        judged safe whatever else is observed of it (the ``passed`` exit); each rule masks
        its verdict with "not ego_ahead", tested under intervals on a wide observation box."""
        return False

    def lateral_holds(self, lat_gap_high: Any, toward_low: Any = None) -> BoolArray | None:
        """Rows whose check's lateral condition holds at every lateral gap ≤ ``lat_gap_high``
        (m), at every lateral speed toward the ego ≥ ``toward_low`` (m/s; None: any speed
        ≥ 0), and at the ego lane's centre; None: the model has no invariant."""
        return None

    def reacted_invariant(self, gap: Value, closing_speed: Value, decel_low: Value, dt: float,
                          hold_left: Any) -> BoolArray | None:
        """Rows certainly in a forward-invariant set without contact (latched ego, one vehicle
        ahead at constant speed, the lateral condition holding for good): ``gap`` (m) and
        ``closing_speed`` (m/s) intervals, ``decel_low`` the reaction's deceleration state's
        lower bound (m/s²), ``dt`` (s), ``hold_left`` the reaction-delay steps left per row."""
        return None

    def cruise_invariant(self, ego_speed: Value, leader_speed: Value, dt: float,
                         hold_steps: int) -> BoolArray | None:
        """Rows of a not-yet-latched ego cruising at ``ego_speed`` behind a leader at
        ``leader_speed`` (m/s intervals) that enter that set when they latch, with the whole
        delay of ``hold_steps`` steps still ahead; None: no such lemma."""
        return None
