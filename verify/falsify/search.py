"""``falsify()``: a search of a box for a model's worst case, and its result with the evidence."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from cases import Case, InputError
from verify.api.simulate import SimResult
from verify.box import Box, case_box
from verify.falsify.evaluator import Evaluator, History, Simulator
from verify.falsify.methods import METHODS, VARIANTS
from verify.falsify.objectives import OBJECTIVES, Objective
from verify.falsify.optimiser import Problem
from verify.falsify.simulator import CaseSimulator
from verify.limits import MAX_BUDGET
from verify.registry import get_case


@dataclass
class FalsifyResult:
    """A falsification run with its evidence."""

    case: str
    model: str
    objective: str
    method: str
    budget: int
    seed: int
    threshold: float
    box: Box
    best_params: dict[str, float]
    best_value: float
    falsified: bool
    first_falsification: int | None
    """Simulations up to and including the first falsifying one (None: none falsified)."""
    simulations: int
    history: History
    sim_seconds: float
    optimiser_seconds: float
    """Everything but the simulations (the physics prior's oracle included)."""
    prior_seconds: float = 0.0
    """Of the optimiser's time, the oracle's ranking of candidates (auto)."""
    replay: SimResult | None = None
    """The numeric simulator's result at the best point (with its trace if asked)."""
    replayed_value: float | None = None
    freq: float = 10.0
    """Hz, the control and sample rate of the runs."""
    provenance: dict[str, Any] = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "case": self.case, "model": self.model, "objective": self.objective,
            "method": self.method, "budget": self.budget, "seed": self.seed,
            "threshold": self.threshold, "box": self.box.as_dict(),
            "best_params": self.best_params, "best_value": self.best_value,
            "falsified": self.falsified, "first_falsification": self.first_falsification,
            "simulations": self.simulations, "sim_seconds": self.sim_seconds,
            "optimiser_seconds": self.optimiser_seconds, "prior_seconds": self.prior_seconds,
            "replayed_value": self.replayed_value,
        }
        if self.replay is not None:
            row = self.replay.row(0)
            out["contact"] = bool(row["contact"])
            out["contact_time"] = row["contact_time"]
            out["robustness"] = row["robustness"]
            out["impact_speed"] = row["impact_speed"]
        return out


def falsify(
    case: str | Case | None,
    model: str | None = None,
    box: Mapping[str, tuple[float, float]] | None = None,
    objective: str = "robustness",
    budget: int = 300,
    seed: int = 0,
    method: str = "auto",
    *,
    simulator: Simulator | None = None,
    threshold: float | None = None,
    stop_at: float | None = None,
    margin: float = 0.5,
    profile: str = "default",
    freq: float = 10.0,
    horizon: float | None = None,
    smooth: float | None = None,
    prior: bool = True,
    replay: bool = True,
    progress: Callable[[int, int, float], None] | None = None,
) -> FalsifyResult:
    """Searches ``box`` for the minimum of ``objective`` with at most ``budget`` simulations.

    ``stop_at``: end the run as soon as a value below it is found (None: spend the budget).
    ``threshold``: falsified iff value < threshold (the objective's default if None).
    ``prior``: ``auto`` first simulates the oracle's most critical points (our cases only).
    """
    if method not in METHODS and method not in VARIANTS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if not isinstance(budget, int) or not 1 <= budget <= MAX_BUDGET:
        raise InputError(f"budget: {budget!r} must be a whole number of simulations from 1 "
                         f"to the limit of {MAX_BUDGET:,}")
    if seed < 0:
        raise InputError(f"seed: {seed} must be 0 or more")
    if smooth is not None and not (math.isfinite(smooth) and smooth > 0):
        raise InputError(f"smooth: {smooth!r} must be a positive number")
    if not (math.isfinite(margin) and margin >= 0):
        raise InputError(f"margin: {margin!r} m must be a number >= 0")
    for name, v in (("threshold", threshold), ("stop_at", stop_at)):
        if v is not None and not math.isfinite(v):
            raise InputError(f"{name}: {v!r} must be a finite number")
    c: Case | None = None
    if simulator is None:
        if case is None or model is None:
            raise InputError("falsify needs a case and a model, or a simulator")
        c = get_case(case)
        b = case_box(c, box)
        sim = CaseSimulator(c, model, objective, b, profile=profile, freq=freq,
                            horizon=horizon, margin=margin)
        obj = sim.objective
        simulator_fn: Simulator = sim
        model_name = sim.model.name
        symbolic_ok = (obj.symbolic and not sim.model.numeric_only
                       and sim.profile.world == "exact")
    else:
        if box is None:
            raise InputError("falsify with a simulator needs a box")
        b = Box.from_mapping(box)
        obj = OBJECTIVES.get(objective, Objective(objective, "", 0.0, "user objective", False))
        simulator_fn = simulator
        model_name = str(model or "black-box")
        symbolic_ok = False
        sim = None
    if method == "gradient" and not symbolic_ok:
        why = ("a black-box simulator has no symbolic form" if simulator is not None
               else f"model {model_name} runs with the numpy backend only"
               if sim is not None and sim.model.numeric_only
               else f"the {obj.name} objective is not written in the model's arithmetic"
               if not obj.symbolic else "the jrc profile is numeric only")
        raise InputError(f"method gradient: {why}; use auto, cmaes, sobol or random")
    thr = obj.threshold if threshold is None else float(threshold)
    ev = Evaluator(simulator_fn, b, budget, thr, stop_at, progress)
    rng = np.random.default_rng(seed)
    t_start = time.perf_counter()
    {**METHODS, **VARIANTS}[method](ev, rng, Problem(sim, symbolic_ok, smooth, prior))
    total = time.perf_counter() - t_start
    i = ev.best_index()
    best_x = ev.history.params[i]
    best_params = {k: float(v) for k, v in zip(b.names, best_x)}
    result = FalsifyResult(
        case=c.name if c is not None else str(case or "black-box"), model=model_name,
        objective=obj.name, method=method, budget=budget, seed=seed, threshold=thr, box=b,
        best_params=best_params, best_value=ev.history.values[i],
        falsified=ev.history.values[i] < thr, first_falsification=ev.first,
        simulations=len(ev.history), history=ev.history, sim_seconds=ev.sim_seconds,
        optimiser_seconds=max(0.0, total - ev.sim_seconds),
        prior_seconds=ev.prior_seconds, freq=freq,
    )
    if sim is not None:
        # The reported point is replayed by the numeric simulator (not counted: it repeats a
        # simulation already made) and must give the recorded value.
        res = sim.measures(best_x[None, :], trace=replay)
        value = float(sim.values_of(res, best_x[None, :])[0])
        result.replay = res
        result.replayed_value = value
        result.falsified = value < thr
        if not result.falsified:
            # The best point is the minimum: if its numeric replay is no falsification, a
            # symbolic value below the threshold (they agree to 1e-9) was none either.
            result.first_falsification = None
        result.provenance = {**res.provenance, "seed": seed, "method": method,
                             "budget": budget, "objective": obj.name, "margin": margin,
                             "smooth": smooth, "box": b.as_dict()}
    return result
