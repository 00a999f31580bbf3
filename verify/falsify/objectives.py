"""What falsification minimises: the objectives (lower is worse for the model; falsified iff
the value is below the objective's threshold) and their values from a simulation's measures."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from cases import InputError
from verify.box import F64

TTC_CAP = 10.0
"""s: TTCs above this count as 10 s (a scenario that never closes has TTC ∞)."""


@dataclass(frozen=True)
class Objective:
    name: str
    unit: str
    threshold: float
    """Falsified iff value < threshold."""
    description: str
    symbolic: bool
    """Written in the model's arithmetic, so the gradient method can use it."""


OBJECTIVES: dict[str, Objective] = {
    "robustness": Objective("robustness", "m", 0.0,
                            "minimum signed separation (< 0: contact)", True),
    "avoidable": Objective("avoidable", "m", 0.0,
                           "max(robustness, m - oracle margin): a collision although the oracle "
                           "avoids it with a margin above m", False),
    "impact": Objective("impact", "m/s", 0.0,
                        "min(-(closing speed), robustness) at contact, else robustness (m)",
                        False),
    "ttc": Objective("ttc", "s", 1.0, "smallest 1-D TTC, capped at 10 s (0 at contact)", False),
}


def get_objective(name: str) -> Objective:
    if name not in OBJECTIVES:
        raise InputError(f"unknown objective {name!r}; expected one of {', '.join(OBJECTIVES)}")
    return OBJECTIVES[name]


def objective_values(name: str, measures: Mapping[str, np.ndarray],
                     oracle_margin: np.ndarray | None = None, margin: float = 0.5) -> F64:
    """The objective per scenario from the simulator's measures (numeric backend)."""
    rob = np.asarray(measures["robustness"], dtype=np.float64)
    contact = np.asarray(measures["contact"], dtype=bool)
    if name == "robustness":
        return rob
    if name == "avoidable":
        if oracle_margin is None:
            raise ValueError("the avoidable objective needs the oracle's margin")
        return np.maximum(rob, margin - np.asarray(oracle_margin, dtype=np.float64))
    if name == "impact":
        # At contact the lower of −(closing speed) and the robustness (< 0): a contact is
        # always below 0, also one without closing speed.
        impact = np.nan_to_num(np.asarray(measures["impact_speed"], dtype=np.float64), nan=0.0)
        return np.where(contact, np.minimum(-impact, rob), rob)
    if name == "ttc":
        return np.minimum(np.asarray(measures["min_ttc"], dtype=np.float64), TTC_CAP)
    raise InputError(f"unknown objective {name!r}")
