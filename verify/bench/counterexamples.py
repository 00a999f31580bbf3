"""``cutin bench counterexamples``: the worst case per model and case, read from counterexample
files (tests/data/counterexamples by default), with the avoidability oracle's margins.

Nothing is searched: each file is read and checked as ``cutin replay`` checks it, and the
oracle is run once on its scenario, so the table takes seconds and follows the files exactly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify.api.oracle import oracle_columns
from verify.falsify import counterexample as cx
from verify.registry import CASES, MODELS, PLANNERS, get_case, get_profile

DIRECTORY = Path("tests") / "data" / "counterexamples"
"""Relative to the working directory: the command is run from the repository's root, as the
results file's own path is."""


def rows(folder: Path, objective: str) -> list[dict[str, Any]]:
    """One row per counterexample file of ``objective`` in ``folder`` (the models in the
    registry's order, within each case in the files' order)."""
    if not folder.is_dir():
        raise InputError(f"--dir {folder}: not a folder")
    docs = [cx.load(p) for p in sorted(folder.glob("*.json"))]
    docs = [d for d in docs if d["objective"]["name"] == objective]
    if not docs:
        raise InputError(f"--dir {folder}: no counterexample files of objective {objective!r}")
    order = {m: i for i, m in enumerate([*MODELS, *PLANNERS])}
    cases = {c: i for i, c in enumerate(CASES)}
    docs.sort(key=lambda d: (cases.get(d["case"], len(cases)), d["case"],
                             order.get(d["model"], len(order)), d["model"]))
    out = []
    for d in docs:
        case = get_case(d["case"])
        params = cx.params_of(d)
        display = {p.name: np.array([params[p.name]]) for p in case.space.parameters}
        dt = float(d["dt"])
        freq = float(d["freq"]) if isinstance(d.get("freq"), (int, float)) else 1.0 / dt
        steps = d.get("steps")
        oracle = oracle_columns(case, d["model"], display, get_profile(d["profile"]), freq,
                                None if steps is None else int(steps) * dt)
        measures = {k: _exact(v) for k, v in d["measures"].items()}
        out.append({"model": d["model"], "case": case.name,
                    "params": [params[p.name] for p in case.space.parameters],
                    "robustness": measures["robustness"],
                    "contact_time": measures["contact_time"],
                    "impact_speed": measures["impact_speed"],
                    "oracle_margin": float(oracle["oracle_margin"][0]),
                    "oracle_margin_causal": float(oracle["oracle_margin_causal"][0])})
    return out


def _exact(entry: Any) -> float:
    """A recorded number: its hexadecimal form where the file has one (exact), else its value
    (``cx.load`` has checked both)."""
    if isinstance(entry, dict):
        return float.fromhex(entry["hex"]) if "hex" in entry else float(entry["value"])
    return float(entry)
