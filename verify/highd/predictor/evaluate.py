"""The evaluation table: the learned predictor beside the two baselines, per horizon.

One row per method and horizon.  Cut-in columns (``roc_auc``, ``pr_auc``, ``brier``, the alarm
threshold at ``false_alarms`` per hour, ``detected`` and ``lead_median``) come from the learned
classifier and the TTLC rule; TTC columns (``ttc_rmse`` over the samples whose true TTC at the
horizon is finite, an infinite prediction counted as ``TTC_CAP``; ``finite_accuracy`` of the
finite/infinite call over the samples whose TTC is known; ``ttc_coverage``, the learned
model's share of finite TTCs inside its 16-84% interval, 68% if the spread is calibrated) from
the learned models and the constant-velocity rule.  A column a method does not predict is
None.  Definitions:
:mod:`verify.highd.predictor.metrics`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt

from verify.highd.predictor import baselines, metrics
from verify.highd.predictor.features import STEP, Samples, frames
from verify.highd.predictor.labels import TTC_CAP, Targets
from verify.highd.predictor.model import Prediction

F64 = npt.NDArray[np.float64]

FALSE_ALARMS_PER_HOUR = 10.0
"""The default false-alarm rate the lead time is measured at (per hour of sampled driving)."""

METHODS = ("learned", "ttlc", "constant velocity")


def evaluate(s: Samples, y: Targets, learned: Prediction,
             false_alarms: float = FALSE_ALARMS_PER_HOUR) -> list[dict[str, Any]]:
    """The table's rows (module docstring)."""
    # (the step actually taken: whole frames, 0.2 s at highD's 25 Hz)
    step = frames(STEP, s.frame_rate)
    seq = metrics.sample_order(s.recording, s.vehicle, s.side, s.frame, step,
                               step / s.frame_rate)
    ttlc = baselines.ttlc(s)
    rows = []
    for i, h in enumerate(y.horizons):
        cut = y.cut[:, i]
        cv = baselines.constant_velocity_ttc(s, h)
        cases: dict[str, tuple[Any, Any, Any]] = {
            # (score, probability, (ttc, finite call)) of each method
            "learned": (learned.p_cut[:, i], learned.p_cut[:, i],
                        (learned.ttc[:, i], learned.p_finite[:, i] >= 0.5,
                         (learned.ttc_lo[:, i], learned.ttc_hi[:, i]))),
            "ttlc": (-ttlc, (ttlc <= h).astype(np.float64), None),
            "constant velocity": (None, None, (cv, np.isfinite(cv), None)),
        }
        for method in METHODS:
            score, prob, ttc = cases[method]
            row: dict[str, Any] = {"method": method, "horizon": h, "samples": s.size,
                                   "cut_ins": int(cut.sum())}
            row.update(_cut_columns(score, prob, cut, y, s, seq, false_alarms))
            row.update(_ttc_columns(ttc, y.ttc[:, i]))
            rows.append(row)
    return rows


def _cut_columns(score: F64 | None, prob: F64 | None, cut: npt.NDArray[np.bool_], y: Targets,
                 s: Samples, seq: metrics.SampleOrder, rate: float) -> dict[str, Any]:
    keys = ("roc_auc", "pr_auc", "brier", "threshold", "false_alarms_per_hour", "cut_ins_seen",
            "detected", "lead_median")
    if score is None or prob is None:
        return dict.fromkeys(keys)
    threshold = metrics.threshold_at_rate(score, cut, seq, rate)
    alarm = score >= threshold
    lead = metrics.lead_times(alarm, y.time_to_crossing, seq, s.frame, s.frame_rate,
                              frames(STEP, s.frame_rate) / s.frame_rate)
    return {"roc_auc": _or_none(metrics.roc_auc(cut, score)),
            "pr_auc": _or_none(metrics.average_precision(cut, score)),
            "brier": _or_none(metrics.brier(cut, prob)),
            "threshold": _or_none(threshold),
            "false_alarms_per_hour": metrics.false_alarm_rate(alarm, cut, seq),
            "cut_ins_seen": lead.cut_ins, "detected": lead.detected,
            "lead_median": float(np.median(lead.lead)) if lead.lead.size else None}


def _ttc_columns(pred: tuple[F64, Any, Any] | None, truth: F64) -> dict[str, Any]:
    keys = ("finite", "ttc_rmse", "finite_accuracy", "ttc_coverage")
    known = ~np.isnan(truth)
    finite = np.isfinite(truth)
    if pred is None:
        return {**dict.fromkeys(keys), "finite": int(finite.sum())}
    ttc, call, spread = pred
    shown = np.where(np.isfinite(ttc), ttc, TTC_CAP)
    coverage = None
    if spread is not None and finite.any():
        # the share of finite TTCs inside the predicted 16-84% interval: 68% if calibrated
        lo, hi = spread
        coverage = float(np.mean((lo[finite] <= truth[finite]) & (truth[finite] <= hi[finite])))
    return {"finite": int(finite.sum()),
            "ttc_rmse": _or_none(metrics.rmse(truth[finite], shown[finite])),
            "finite_accuracy": (float(np.mean(call[known] == finite[known]))
                                if known.any() else None),
            "ttc_coverage": coverage}


def _or_none(x: float) -> float | None:
    return x if np.isfinite(x) else None


def table(rows: list[dict[str, Any]]) -> tuple[list[str], list[list[str]]]:
    """The rows as a text table (header, cells), '—' where a method has no value."""
    header = ["method", "h (s)", "ROC-AUC", "PR-AUC", "Brier", "FA/h", "detected",
              "lead (s)", "TTC RMSE (s)", "in 16-84%", "finite acc."]

    def f(x: Any, fmt: str) -> str:
        return "—" if x is None else format(x, fmt)

    cells = []
    for r in rows:
        detected = ("—" if r["detected"] is None
                    else f"{r['detected']}/{r['cut_ins_seen']}")
        cells.append([r["method"], f"{r['horizon']:g}", f(r["roc_auc"], ".3f"),
                      f(r["pr_auc"], ".3f"), f(r["brier"], ".4f"),
                      f(r["false_alarms_per_hour"], ".1f"), detected,
                      f(r["lead_median"], ".2f"), f(r["ttc_rmse"], ".2f"),
                      f(r["ttc_coverage"], ".0%"), f(r["finite_accuracy"], ".3f")])
    return header, cells
