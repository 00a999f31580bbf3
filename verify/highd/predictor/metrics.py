"""The predictor's metrics, in numpy: ranking, calibration, and alarms per hour of driving.

- **ROC-AUC**: the probability that a positive sample scores above a negative one, ties
  counting one half (the Mann-Whitney statistic from average ranks).
- **PR-AUC**: the average precision, sum over the distinct score thresholds of precision ×
  the recall gained there (the step-wise area, no interpolation; ties form one step).
- **Brier score**: the mean squared difference of the predicted probability and the 0/1
  outcome (a rule's hard 0/1 prediction gives its error rate).
- **False alarms per hour**: a sample is alarmed when its score is at least the threshold; an
  *alarm* is a run of alarmed samples of one vehicle and side at consecutive sample times; it
  is *false* when none of its samples is positive (no cut-in on that side within the horizon
  of any of them).  The hours are the driving time sampled: distinct (recording, vehicle,
  sample time) × the sample step.  The threshold at a target rate is the lowest of at most
  ``THRESHOLDS`` candidate scores (ranks spaced geometrically from the top) whose rate is
  within it: the most detections the false-alarm budget allows.
- **Lead time**: for each cut-in whose last sample before its lane crossing exists (at most
  one sample step before it), the time from the start of the alarm that is on at that sample
  to the crossing; a cut-in with no alarm on then is missed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy.stats import rankdata

F64 = npt.NDArray[np.float64]
B = npt.NDArray[np.bool_]
I64 = npt.NDArray[np.int64]

THRESHOLDS = 400
"""Candidate alarm thresholds searched for a false-alarm rate (at most)."""


def roc_auc(y: B, score: F64) -> float:
    """ROC-AUC (module docstring); NaN without both classes."""
    y = np.asarray(y, dtype=bool)
    pos, neg = int(y.sum()), int((~y).sum())
    if not pos or not neg:
        return float("nan")
    ranks = rankdata(score)  # average ranks: a tie counts one half
    return float((ranks[y].sum() - pos * (pos + 1) / 2) / (pos * neg))


def average_precision(y: B, score: F64) -> float:
    """PR-AUC as average precision (module docstring); NaN without a positive."""
    y = np.asarray(y, dtype=bool)
    if not y.any():
        return float("nan")
    order = np.argsort(-np.asarray(score, dtype=np.float64), kind="stable")
    s, hits = np.asarray(score)[order], y[order]
    last = np.flatnonzero(np.r_[s[1:] != s[:-1], True])  # the last sample of each tie group
    tp = np.cumsum(hits)[last]
    precision = tp / (last + 1)
    recall = tp / tp[-1]
    return float(np.sum(np.diff(recall, prepend=0.0) * precision))


def brier(y: B, p: F64) -> float:
    """Mean of (p − y)²; NaN over no sample."""
    if not np.size(y):
        return float("nan")
    return float(np.mean((np.asarray(p, dtype=np.float64) - np.asarray(y, dtype=float)) ** 2))


def rmse(truth: F64, predicted: F64) -> float:
    """Root mean squared error; NaN over no value."""
    if not np.size(truth):
        return float("nan")
    return float(np.sqrt(np.mean((np.asarray(predicted) - np.asarray(truth)) ** 2)))


@dataclass(frozen=True)
class SampleOrder:
    """How samples follow each other: ``start[i]`` when sample i does not continue sample i − 1
    (another recording, vehicle or side, or a gap in time)."""

    start: B
    hours: float
    """The driving time sampled, h."""


def sample_order(recording: I64, vehicle: I64, side: I64, frame: I64, step_frames: int,
             step_seconds: float) -> SampleOrder:
    """Samples in the order :func:`verify.highd.predictor.features.samples` gives them."""
    same = ((recording[1:] == recording[:-1]) & (vehicle[1:] == vehicle[:-1])
            & (side[1:] == side[:-1]) & (frame[1:] - frame[:-1] == step_frames))
    start = np.r_[True, ~same] if recording.size else np.zeros(0, dtype=bool)
    instants = np.unique(np.stack([recording, vehicle, frame]), axis=1).shape[1]
    return SampleOrder(start, instants * step_seconds / 3600.0)


def _alarms(alarm: B, seq: SampleOrder) -> I64:
    """The alarm each sample belongs to (0, 1, …), -1 where not alarmed."""
    begins = alarm & (seq.start | ~np.r_[False, alarm[:-1]])
    ids = np.cumsum(begins) - 1
    return np.where(alarm, ids, -1)


def false_alarm_rate(alarm: B, positive: B, seq: SampleOrder) -> float:
    """False alarms per hour of driving (module docstring)."""
    ids = _alarms(alarm, seq)
    n = int(ids.max(initial=-1)) + 1
    if not n:
        return 0.0
    true = np.zeros(n, dtype=bool)
    true[ids[alarm & positive]] = True
    return float((~true).sum() / seq.hours) if seq.hours else float("inf")


def threshold_at_rate(score: F64, positive: B, seq: SampleOrder, rate: float) -> float:
    """The lowest candidate threshold whose false-alarm rate is at most ``rate`` (module
    docstring); +inf if none is."""
    desc = np.sort(score[np.isfinite(score)])[::-1]
    if not desc.size:
        return float("inf")
    # Candidates by rank, geometrically spaced from the top score: cut-ins are rare (about
    # 0.1% of the samples), so the thresholds that matter lie among the highest scores, which
    # evenly spaced quantiles would step over.
    ranks = np.unique(np.round(np.geomspace(1, desc.size, THRESHOLDS)).astype(np.int64))
    chosen = float("inf")
    for c in np.unique(desc[ranks - 1])[::-1]:
        if false_alarm_rate(score >= c, positive, seq) <= rate:
            chosen = float(c)
    return chosen


@dataclass(frozen=True)
class LeadTimes:
    cut_ins: int
    """Cut-ins with a sample at most one step before their crossing."""
    detected: int
    lead: F64
    """s, the detected ones' lead times."""


def lead_times(alarm: B, time_to_crossing: F64, seq: SampleOrder, frame: I64, frame_rate: float,
               step_seconds: float) -> LeadTimes:
    """Lead times of the cut-ins (module docstring)."""
    last = (time_to_crossing > 0) & (time_to_crossing <= step_seconds + 0.5 / frame_rate)
    ids = _alarms(alarm, seq)
    first_frame = np.full(int(ids.max(initial=-1)) + 1, 0, dtype=np.int64)
    begins = (ids >= 0) & np.r_[True, ids[1:] != ids[:-1]]
    first_frame[ids[begins]] = frame[begins]
    hit = last & alarm
    lead = time_to_crossing[hit] + (frame[hit] - first_frame[ids[hit]]) / frame_rate
    return LeadTimes(int(last.sum()), int(hit.sum()), np.asarray(lead, dtype=np.float64))
