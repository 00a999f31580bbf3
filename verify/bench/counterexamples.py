"""``cutin bench counterexamples``: the worst case per model and case, read from counterexample
files (tests/data/counterexamples by default), with the avoidability oracle's margins.

Nothing is searched: each file is read and checked as ``cutin replay`` checks it (a file that
does not verify is refused), and the oracle is run once on its scenario, so the table takes
seconds and follows the files exactly.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify import plugins
from verify.api.oracle import oracle_columns
from verify.falsify import counterexample as cx
from verify.inputs import shown
from verify.registry import CASES, MODELS, PLANNERS, get_model, model_for_file

DIRECTORY = Path("tests") / "data" / "counterexamples"
"""Relative to the working directory: the command is run from the repository's root, as the
results file's own path is."""


def rows(folder: Path, objective: str) -> list[dict[str, Any]]:
    """One row per counterexample file of ``objective`` in ``folder`` (the models in the
    registry's order, within each case in the files' order)."""
    if not folder.is_dir():
        raise InputError(f"--dir {folder}: not a folder")
    docs = [_read(p) for p in sorted(folder.glob("*.json"))]
    docs = [(d, got) for d, got in docs if got.objective == objective]
    if not docs:
        raise InputError(f"--dir {folder}: no counterexample files of objective {objective!r}")
    order = {m: i for i, m in enumerate([*MODELS, *PLANNERS])}
    cases = {c: i for i, c in enumerate(CASES)}
    docs.sort(key=lambda dg: (cases.get(dg[1].case.name, len(cases)), dg[1].case.name,
                              order.get(dg[0]["model"], len(order)), dg[0]["model"]))
    out = []
    for d, got in docs:
        case = got.case
        display = {p.name: np.array([got.params[p.name]]) for p in case.space.parameters}
        oracle = oracle_columns(case, d["model"], display, got.profile, got.freq,
                                None if got.steps is None else got.steps * got.dt)
        out.append({"model": d["model"], "case": case.name,
                    "params": [got.params[p.name] for p in case.space.parameters],
                    "robustness": got.measures["robustness"],
                    "contact_time": got.measures["contact_time"],
                    "impact_speed": got.measures["impact_speed"],
                    "oracle_margin": float(oracle["oracle_margin"][0]),
                    "oracle_margin_causal": float(oracle["oracle_margin_causal"][0])})
    return out


def _read(path: Path) -> tuple[dict[str, Any], cx.Reading]:
    """A counterexample file checked as ``cutin replay`` checks it before simulating (every
    field, each decimal against its hex, dt against the rate, the model's parameters in
    full); a file that does not verify cannot be used for the table (one line, exit 2)."""
    where = shown(path)
    doc = cx.load(path)
    got = cx.check(doc, where)
    name = model_for_file(plugins.recorded(doc["provenance"]), None, doc["model"], where)
    problems = got.problems + cx.model_param_problems(
        doc["model_params"], get_model(name, got.case, got.profile), where)
    if problems:
        raise InputError(f"{where}: does not verify ({problems[0]}; cutin replay lists "
                         "every problem)")
    return doc, got
