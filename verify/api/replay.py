"""Recorded cut-ins through every model: the ``recorded_cut_in`` case on every event of a set,
each as recorded (no perturbation), and per model the crashes among the events with the crash
rate's exact (Clopper-Pearson) 95 % interval (docs/replay.md).

The interval is over the events as a sample of cut-ins: it says how well the events pin the
rate down, not how representative they are of traffic (generated events are no claim about
real traffic at all).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from cases.recorded import RecordedEvent
from cases.recorded_cut_in import CASE as RECORDED
from verify.api.simulate import simulate
from verify.bench.hard.protocol import clopper_pearson

EVENT_COLUMNS = ("recording", "cut_in_id", "follower_id", "frame", "v_ego", "v_cut", "dx0",
                 "v_lat")
"""Each event's identity and ``cut_in`` parameters (km/h, m, m/s), as the events file's."""

MEASURE_COLUMNS = ("contact", "contact_time", "impact_speed", "min_ttc", "robustness",
                   "max_deceleration")
"""The outcome per event and model (s, m/s, s, m, m/s²; the simulator's measures)."""


@dataclass
class ReplayResult:
    events: list[RecordedEvent]
    models: list[str]
    measures: dict[str, dict[str, np.ndarray]]
    """Per model: :data:`MEASURE_COLUMNS`, one value per event."""
    seconds: dict[str, float]

    def summary(self, name: str) -> dict[str, Any]:
        """Crashes among the events, the crash rate and its 95 % interval."""
        contact = np.asarray(self.measures[name]["contact"], dtype=bool)
        crashes, n = int(contact.sum()), int(contact.size)
        low, high = clopper_pearson(crashes, n)
        return {"crashes": crashes, "rate": crashes / n, "ci95": [low, high],
                "seconds": self.seconds[name]}

    def rows(self) -> dict[str, np.ndarray]:
        """One row per (event, model): the event's identity and parameters, the outcome."""
        n = len(self.events)
        cols: dict[str, list[np.ndarray]] = {"event": [], "model": []}
        for c in (*EVENT_COLUMNS, *MEASURE_COLUMNS):
            cols[c] = []
        for name in self.models:
            cols["event"].append(np.arange(n))
            cols["model"].append(np.full(n, name, dtype=object))
            for c in EVENT_COLUMNS:
                cols[c].append(np.array([getattr(e, c) for e in self.events]))
            for c in MEASURE_COLUMNS:
                cols[c].append(np.asarray(self.measures[name][c]))
        return {k: np.concatenate(v) for k, v in cols.items()}

    def document(self) -> dict[str, Any]:
        """``{"events", "models": {name: {"crashes", "rate", "ci95", "seconds"}},
        "per_event": [...]}`` (the JSON of ``cutin highd replay``)."""
        per_event = []
        for i, e in enumerate(self.events):
            row: dict[str, Any] = {"event": i, **{c: getattr(e, c) for c in EVENT_COLUMNS}}
            row["contact"] = {m: bool(self.measures[m]["contact"][i]) for m in self.models}
            row["min_ttc"] = {m: float(self.measures[m]["min_ttc"][i]) for m in self.models}
            per_event.append(row)
        return {"events": len(self.events),
                "models": {m: self.summary(m) for m in self.models},
                "per_event": per_event}


def replay_events(events: Sequence[RecordedEvent], models: Sequence[str], *,
                  freq: float = 10.0, horizon: float | None = None,
                  progress: Callable[[str, int, int], None] | None = None) -> ReplayResult:
    """Every event as recorded through every model (names, the MPC included)."""
    case = RECORDED.with_events(events)
    points = {"event": np.arange(len(events), dtype=np.float64)}
    measures: dict[str, dict[str, np.ndarray]] = {}
    seconds: dict[str, float] = {}
    for name in models:
        t0 = time.perf_counter()
        step = None if progress is None else (
            lambda done, total, name=name: progress(name, done, total))
        res = simulate(case, name, points, freq=freq, horizon=horizon, progress=step)
        seconds[name] = time.perf_counter() - t0
        measures[name] = {c: res.measures[c] for c in MEASURE_COLUMNS}
    return ReplayResult(events=list(events), models=list(models), measures=measures,
                        seconds=seconds)
