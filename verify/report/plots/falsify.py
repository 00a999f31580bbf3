"""A falsification's progress, and the falsification benchmark's cost."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from verify.report.plots.figure import plt, save


def plot_falsification(result: Any, target: Path) -> None:
    """A falsification run: every evaluation's value by simulation number, coloured by the
    stage that asked for it, the best so far, and the threshold."""
    values = np.asarray(result.history.values, dtype=np.float64)
    stages = np.asarray(result.history.stages)
    sims = np.arange(1, values.size + 1)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    shown = np.clip(values, None, np.nanpercentile(values[np.isfinite(values)], 95)
                    if np.isfinite(values).any() else None)
    for stage in dict.fromkeys(stages.tolist()):
        sel = stages == stage
        ax.scatter(sims[sel], shown[sel], s=9, label=stage, alpha=0.7)
    ax.step(sims, np.minimum.accumulate(values), where="post", color="k", lw=1.5,
            label="best so far")
    ax.axhline(result.threshold, color="r", ls="--", lw=1, label="threshold")
    if result.first_falsification:
        ax.axvline(result.first_falsification, color="r", ls=":", lw=1,
                   label=f"first falsification ({result.first_falsification})")
    ax.set_xlabel("simulations")
    ax.set_ylabel(f"{result.objective} ({OBJECTIVE_UNITS.get(result.objective, '')})")
    ax.set_title(f"{result.case}, {result.model}: {result.method}, seed {result.seed}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, target)


OBJECTIVE_UNITS = {"robustness": "m", "avoidable": "m", "impact": "m/s", "ttc": "s"}


def plot_falsify_bench(rows: list[dict[str, Any]], budget: int, target: Path) -> None:
    """Median simulations to the first falsification, auto against random, per model and
    case (log scale; a missing bar: no run falsified)."""
    sel = [r for r in rows if r["budget"] == budget and r["objective"] == "robustness"]
    keys = list(dict.fromkeys((r["case"], r["model"]) for r in sel))
    methods = list(dict.fromkeys(r["method"] for r in sel))
    fig, ax = plt.subplots(figsize=(max(8, 0.45 * len(keys)), 4.5))
    width = 0.8 / max(1, len(methods))
    for j, method in enumerate(methods):
        vals = []
        for key in keys:
            row = next((r for r in sel if (r["case"], r["model"]) == key
                        and r["method"] == method), None)
            vals.append(np.nan if row is None or row["median_sims"] is None
                        else row["median_sims"])
        ax.bar(np.arange(len(keys)) + j * width, vals, width, label=method)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(keys)) + width * (len(methods) - 1) / 2)
    ax.set_xticklabels([f"{m}\n{c}" for c, m in keys], rotation=90, fontsize=7)
    ax.set_ylabel("median simulations to first falsification")
    ax.set_title(f"falsification cost at budget {budget}")
    ax.legend()
    fig.tight_layout()
    save(fig, target)
