"""``falsify()``: a search of a box for a model's worst case, and its result with the evidence.

What only a case needs — the cases' simulator, the registry, the numeric replay, and with them
every model and CasADi — is imported when a case is falsified: a black box's run loads none of
it (tested)."""

from __future__ import annotations

import enum
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from cases.errors import InputError
from verify.box import Box
from verify.falsify import arguments
from verify.falsify.evaluator import Evaluator, History, Simulator
from verify.falsify.methods import METHODS, VARIANTS
from verify.falsify.objectives import Objective
from verify.falsify.optimiser import Problem
from verify.limits import MAX_BUDGET

if TYPE_CHECKING:
    from cases import Case
    from verify.api.simulate import SimResult
    from verify.falsify.simulator import CaseSimulator


class StopAt(enum.Enum):
    """``stop_at``'s default, :data:`STOP_DEFAULT`: the threshold for a black box (a user
    falsifying a simulator wants the first counterexample, and its simulations may be
    costly), None — spend the budget — for our cases (the benchmarks' runs, whose smaller
    budgets are the prefixes of larger ones)."""

    DEFAULT = "default"

    def __repr__(self) -> str:
        return "STOP_DEFAULT"


STOP_DEFAULT = StopAt.DEFAULT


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
    nan_evaluations: int = 0
    """Evaluations whose value was NaN, recorded as +inf (a black box with ``nan="worst"``)."""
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
            "replayed_value": self.replayed_value, "nan_evaluations": self.nan_evaluations,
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
    stop_at: float | StopAt | None = STOP_DEFAULT,
    nan: str = "error",
    start: Mapping[str, float] | None = None,
    scale: float | None = None,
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

    ``simulator``: a black box ``f(X) -> values``, ``X`` an (n, d) array of parameter vectors
    in the box's order, one objective value per row back (lower is worse); ``box`` is then a
    mapping name -> (low, high) with low < high, and ``case`` and ``model`` are labels.
    ``budget`` and ``seed``: whole numbers (numpy's integers too).
    ``threshold``: falsified iff value < threshold (None: the objective's default for our
    cases, 0 for a black box, whose ``objective`` is a label).
    ``stop_at``: end the run at the first value below it; None: spend the whole budget.  The
    default is the threshold for a black box (stop at the first falsification: the run ends
    after the batch that holds it, every point of it counted) and None for our cases.
    ``nan``: what a NaN from a black box means: ``"error"``, an InputError naming the
    parameter vector; ``"worst"``, no verdict: recorded as +inf (never a falsification) and
    counted in the result's ``nan_evaluations``.  (Our cases' simulators give no NaN; one would
    be recorded as +inf, as ``"worst"``.)
    ``start``: a point of the box (display units, name -> value, every searched parameter
    named), simulated first (stage ``start``, one counted simulation) whatever the method;
    ``auto`` and ``cmaes`` may centre their local search on it.
    ``scale``: the local search's initial step as a fraction of each box side, in (0, 1]
    (None: the method's own); ``random`` and ``sobol`` have no local search.
    ``prior``: ``auto`` first simulates the oracle's most critical points (our cases only).
    """
    if not isinstance(method, str) or (method not in METHODS and method not in VARIANTS):
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    budget = arguments.whole(budget, "budget", 1, MAX_BUDGET,
                             f"a whole number of simulations from 1 to the limit of "
                             f"{MAX_BUDGET:,}")
    seed = arguments.whole(seed, "seed", 0, None, "a whole number, 0 or more")
    nan = arguments.nan_policy(nan)
    step = None if scale is None else arguments.scale(scale)
    if smooth is not None and not arguments.real(smooth, "smooth") > 0:
        raise InputError(f"smooth: {smooth!r} must be a positive number")
    if not arguments.real(margin, "margin") >= 0:
        raise InputError(f"margin: {margin!r} m must be a number >= 0")
    if progress is not None and not callable(progress):
        raise InputError(f"progress: {progress!r} must be a function (done, budget, best) or "
                         "None")
    thr_given = None if threshold is None else arguments.real(threshold, "threshold")
    stop_given = (stop_at if stop_at is None or stop_at is STOP_DEFAULT
                  else arguments.real(stop_at, "stop_at"))
    c: Case | None = None
    sim: CaseSimulator | None = None
    if simulator is None:
        if case is None or model is None:
            raise InputError("falsify needs a case and a model, or a simulator")
        sim = _case_simulator(case, model, box, objective, profile, freq, horizon, margin)
        c, b, obj = sim.case, sim.box, sim.objective
        simulator_fn: Simulator = sim
        model_name = sim.model.name
        symbolic_ok = (obj.symbolic and not sim.model.numeric_only
                       and not c.numeric_only and sim.profile.world == "exact")
    else:
        if not callable(simulator):
            raise InputError(f"simulator: got a {type(simulator).__name__}; expected a function "
                             "f(X) -> values, X an (n, d) array of parameter vectors")
        if box is None:
            raise InputError(f"falsify with a simulator needs a box; {arguments.BOX_FORM}")
        b = arguments.black_box(box)
        # A black box's objective is its own, whatever its label: threshold 0 unless given.
        obj = Objective(str(objective), "", 0.0, "user objective", False)
        simulator_fn = simulator
        model_name = str(model or "black-box")
        symbolic_ok = False
    if method == "gradient" and not symbolic_ok:
        why = ("a black-box simulator has no symbolic form" if simulator is not None
               else f"model {model_name} runs with the numpy backend only"
               if sim is not None and sim.model.numeric_only
               else f"case {sim.case.name} runs with the numpy backend only"
               if sim is not None and sim.case.numeric_only
               else f"the {obj.name} objective is not written in the model's arithmetic"
               if not obj.symbolic else "the jrc profile is numeric only")
        raise InputError(f"method gradient: {why}; use auto, cmaes, sobol or random")
    x0 = None if start is None else arguments.start_point(start, b)
    thr = obj.threshold if thr_given is None else thr_given
    stop = (thr if sim is None else None) if stop_given is STOP_DEFAULT else stop_given
    assert not isinstance(stop, StopAt)
    ev = Evaluator(simulator_fn, b, budget, thr, stop, progress,
                   nan=nan if sim is None else "worst")
    rng = np.random.default_rng(seed)
    u0 = None if x0 is None else np.clip(b.to_unit(x0), 0.0, 1.0)
    t_start = time.perf_counter()
    if x0 is not None:
        # The user's point first, exactly as given (not through the unit cube, whose round
        # trip may move it by an ulp), whatever the method; then the method, if not done.
        ev.at_params(x0[None, :], "start")
    if not ev.done:
        {**METHODS, **VARIANTS}[method](ev, rng, Problem(sim, symbolic_ok, smooth, prior,
                                                         start=u0, scale=step))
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
        prior_seconds=ev.prior_seconds, nan_evaluations=ev.nan_evaluations, freq=freq,
    )
    if sim is not None:
        _replay(result, sim, best_x, replay, margin, smooth)
        # How the run was started, where the user said (absent otherwise, so the files of
        # every other run keep their keys; the reader ignores provenance keys it does not
        # know, and these prove nothing about the counterexample).
        if x0 is not None:
            result.provenance["start"] = {k: float(v) for k, v in zip(b.names, x0)}
        if step is not None:
            result.provenance["scale"] = step
    return result


def _case_simulator(case: str | Case, model: str, box: object, objective: str, profile: str,
                    freq: float, horizon: float | None, margin: float) -> CaseSimulator:
    from verify.box import case_box
    from verify.falsify.simulator import CaseSimulator
    from verify.registry import get_case

    c = get_case(case)
    b = case_box(c, None if box is None else arguments.ranges(box, fixed=True))
    return CaseSimulator(c, model, objective, b, profile=profile, freq=freq, horizon=horizon,
                         margin=margin)


def _replay(result: FalsifyResult, sim: CaseSimulator, best_x: Any, trace: bool,
            margin: float, smooth: float | None) -> None:
    """The reported point replayed by the numeric simulator (not counted: it repeats a
    simulation already made), which must give the recorded value."""
    res = sim.measures(best_x[None, :], trace=trace)
    value = float(sim.values_of(res, best_x[None, :])[0])
    result.replay = res
    result.replayed_value = value
    result.falsified = value < result.threshold
    if not result.falsified:
        # The best point is the minimum: if its numeric replay is no falsification, a
        # symbolic value below the threshold (they agree to 1e-9) was none either.
        result.first_falsification = None
    result.provenance = {**res.provenance, "seed": result.seed, "method": result.method,
                         "budget": result.budget, "objective": result.objective,
                         "margin": margin, "smooth": smooth, "box": result.box.as_dict()}
