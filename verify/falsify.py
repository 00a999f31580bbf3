"""Falsification: find a model's worst case in a logical scenario with few simulations.

``falsify(case, model, box, objective, budget, seed, method)`` searches the box (display units,
as everywhere at the edges) for the parameter vector that minimises an objective; a value below
the objective's threshold is a *falsification* (a counterexample).  The result carries its
evidence: every evaluation (parameters and value), the number of simulations to the first
falsification, the time split into simulation and optimiser, and the numeric replay of the best
point.

Cost is counted in **simulations**: one per model evaluation at one parameter vector, whatever
the arithmetic — a numeric run, a CasADi evaluation of the unrolled closed loop, or a CasADi
gradient evaluation (which also yields the value) each count one; the numeric simulation of
a gradient stage's best point counts one more.  The final numeric replay of the reported point
is not counted: it repeats an evaluation already counted (for a CasADi evaluation, the model's
own code in the other arithmetic, equal to 1e-9).  The avoidability oracle of the ``avoidable``
objective is not a run of the model and is not counted (its time is in the simulation time).

Objectives (lower is worse for the model; falsified iff value < threshold):

- ``robustness``: the minimum signed separation (m; < 0 is contact; see the README).
- ``avoidable``: max(robustness, m − oracle margin): negative exactly when the model collides
  in a scenario the oracle finds avoidable with a margin above m (default 0.5 m) — a collision
  the model causes although it was preventable.
- ``impact``: −(closing speed at contact) (m/s) where the model collides (its robustness if
  that is lower), its robustness where it does not; minimising it finds the hardest impact.
- ``ttc``: the smallest 1-D TTC (s, capped at 10 s; 0 at contact); threshold 1 s by default.

Methods (all seeded and reproducible):

- ``random``: uniform points, the baseline;  ``sobol``: scrambled Sobol points;
- ``cmaes``: CMA-ES (the ``cma`` package, Hansen's reference implementation) in the unit cube
  with restarts of doubled population (IPOP);
- ``gradient``: the closed loop unrolled as one CasADi expression in the parameters (the
  model's own code under the symbolic backend), minimised by IPOPT with exact gradients from
  several Sobol starts; ``smooth`` replaces each ``where`` on a comparison by a sigmoid blend for
  the gradient (the value recorded is always the exact one); the best point is replayed by the
  numeric simulator;
- ``auto`` (default): a Sobol batch, then refinement of the most promising points: gradient
  starts from the best points where the model and the objective allow it, then CMA-ES around
  the best point until the budget is spent.

Black-box use: pass ``simulator=f`` with ``f(X) -> values``, ``X`` an (n, d) array of parameter
vectors in the box's order, to falsify any batch simulator (``case`` and ``model`` are then
labels only, and the gradient method is not available).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cases import Case, InputError
from models.base import SafetyModel
from models.profile import Profile
from models.world_interface import World

F64 = NDArray[np.float64]
Simulator = Callable[[F64], F64]
"""A batch simulator: (n, d) parameter vectors in → (n,) objective values out."""

METHODS = ("auto", "random", "sobol", "cmaes", "gradient")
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


# --- the box -------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Box:
    """Parameter ranges in display units; the search runs in the unit cube."""

    names: tuple[str, ...]
    lo: F64
    hi: F64

    @classmethod
    def from_mapping(cls, box: Mapping[str, tuple[float, float]]) -> Box:
        names = tuple(box)
        lo = np.array([float(box[k][0]) for k in names])
        hi = np.array([float(box[k][1]) for k in names])
        bad = [k for k, a, b in zip(names, lo, hi)
               if not (math.isfinite(a) and math.isfinite(b) and a <= b)]
        if bad:
            raise InputError(f"box {bad[0]}: expected finite LOW <= HIGH")
        return cls(names, lo, hi)

    @property
    def dim(self) -> int:
        return len(self.names)

    def to_params(self, u: F64) -> F64:
        """Unit cube → parameters; exact at the corners (u = 0 gives lo, u = 1 gives hi)."""
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        x = self.lo + u * (self.hi - self.lo)
        return np.clip(np.where(u >= 1.0, self.hi, x), self.lo, self.hi)

    def to_unit(self, x: F64) -> F64:
        return (np.asarray(x, dtype=np.float64) - self.lo) / np.where(
            self.hi > self.lo, self.hi - self.lo, 1.0)

    def as_dict(self) -> dict[str, list[float]]:
        return {k: [float(a), float(b)] for k, a, b in zip(self.names, self.lo, self.hi)}


def case_box(case: Case, box: Mapping[str, tuple[float, float]] | None) -> Box:
    """The case's first named box, with the entries of ``box`` replacing its ranges; a
    parameter with neither is fixed at its default (LOW = HIGH), or is an error."""
    base: dict[str, tuple[float, float]] = dict(next(iter(case.boxes.values()), {}))
    for k, v in (box or {}).items():
        case.space[k]  # raises on an unknown name
        base[k] = (float(v[0]), float(v[1]))
    for p in case.space.parameters:
        if p.name not in base:
            if p.default is None:
                raise InputError(f"box: no range for {p.name} of case {case.name}")
            base[p.name] = (p.default, p.default)
        lo, hi = base[p.name]
        if not (p.low <= lo <= hi <= p.high):
            raise InputError(f"box {p.name}={lo:g}:{hi:g}: outside the case's bounds "
                             f"[{p.low:g}, {p.high:g}] {p.unit} or LOW > HIGH")
    return Box.from_mapping({p.name: base[p.name] for p in case.space.parameters})


# --- the simulator of a case and model -----------------------------------------------------------


class CaseSimulator:
    """The numeric batch simulator of (case, model, objective) as a :data:`Simulator`."""

    def __init__(self, case: Case, model: str, objective: str, box: Box, *,
                 profile: str | Profile = "default", freq: float = 10.0,
                 horizon: float | None = None, margin: float = 0.5) -> None:
        from verify import run as api

        self.case = case
        self.model = api.get_model(model, case, api.get_profile(profile))
        self.objective = get_objective(objective)
        self.box = box
        self.profile = api.get_profile(profile)
        if objective == "avoidable" and self.profile.world != "exact":
            raise InputError("the avoidable objective needs the default profile (the oracle's)")
        self.freq = freq
        self.horizon = horizon
        self.margin = margin

    def points(self, x: F64) -> dict[str, F64]:
        return {k: np.ascontiguousarray(x[:, i]) for i, k in enumerate(self.box.names)}

    def measures(self, x: F64, trace: bool = False) -> Any:
        from verify import run as api

        return api.simulate(self.case, self.model, self.points(x), profile=self.profile,
                            freq=self.freq, horizon=self.horizon, trace=trace)

    @property
    def n_steps(self) -> int:
        from models.simulate import steps_for

        return steps_for(self.horizon or self.case.horizon, self.freq)

    def world(self, x: F64) -> World[Any]:
        """The numeric world of the points (what the oracle reads)."""
        from models.ops import NUMPY

        pts = self.points(x)
        return self.case.build(NUMPY, self.profile, self.model, self.case.space.to_si(pts),
                               pts, self.freq, self.n_steps)

    def oracle_margin(self, x: F64, enough: F64 | None = None) -> F64:
        """m, the avoidability oracle's margin at the points (the sweeps' ``oracle_margin``:
        the same world and oracle, without the causal variant the objective does not use);
        with ``enough``, exact only where below it (see :func:`mpc.oracle.oracle`)."""
        from mpc.oracle import oracle

        return np.asarray(oracle(self.world(x), enough=enough).margin, dtype=np.float64)

    def values_of(self, res: Any, x: F64) -> F64:
        margin = None
        if self.objective.name == "avoidable":
            # max(robustness, m − margin) is the robustness wherever the margin reaches
            # m − robustness: the oracle stops searching there (its LPs are most of the
            # objective's time).  Its margin is then a lower bound, exact below that level.
            # In floating point m − (m − robustness) may exceed the robustness by an ulp:
            # where the bound does not settle the value, the margin is computed exactly, so
            # the value is the exact margin's (tested).
            rob = np.asarray(res.measures["robustness"], dtype=np.float64)
            enough = self.margin - rob
            margin = self.oracle_margin(x, enough=enough)
            redo = (margin >= enough) & (self.margin - margin > rob)
            if redo.any():
                margin[redo] = self.oracle_margin(x[redo])
        return objective_values(self.objective.name, res.measures, margin, self.margin)

    def __call__(self, x: F64) -> F64:
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        return self.values_of(self.measures(x), x)


# --- the record of a run -------------------------------------------------------------------------


@dataclass
class History:
    """Every evaluation of a run in order: parameters, value, and which stage asked for it."""

    params: list[F64] = field(default_factory=list)
    values: list[float] = field(default_factory=list)
    stages: list[str] = field(default_factory=list)

    def __len__(self) -> int:
        return len(self.values)


class Evaluator:
    """Counts, records and times the evaluations of one run; enforces the budget."""

    def __init__(self, simulator: Simulator, box: Box, budget: int, threshold: float,
                 stop_at: float | None, progress: Callable[[int, int, float], None] | None
                 ) -> None:
        self.simulator = simulator
        self.box = box
        self.budget = budget
        self.threshold = threshold
        self.stop_at = stop_at
        self.progress = progress
        self.history = History()
        self.sim_seconds = 0.0
        self.best = math.inf
        self.first: int | None = None

    @property
    def left(self) -> int:
        return self.budget - len(self.history)

    @property
    def done(self) -> bool:
        return self.left <= 0 or (self.stop_at is not None and self.best < self.stop_at)

    def __call__(self, u: F64, stage: str) -> F64:
        """Evaluates the unit-cube points ``u`` (at most the budget left) by simulation."""
        u = np.atleast_2d(np.asarray(u, dtype=np.float64))[: max(self.left, 0)]
        if u.shape[0] == 0:
            return np.zeros(0)
        x = self.box.to_params(u)
        t0 = time.perf_counter()
        y = np.asarray(self.simulator(x), dtype=np.float64).reshape(-1)
        self.sim_seconds += time.perf_counter() - t0
        if y.shape[0] != x.shape[0]:
            raise InputError(f"the simulator returned {y.shape[0]} values for {x.shape[0]} "
                             "parameter vectors")
        self.record(x, y, stage)
        return y

    def record(self, x: F64, y: F64, stage: str) -> None:
        for xi, yi in zip(np.atleast_2d(x), np.atleast_1d(y)):
            value = math.inf if np.isnan(yi) else float(yi)  # NaN: no verdict; -inf stays
            self.history.params.append(np.array(xi, dtype=np.float64))
            self.history.values.append(value)
            self.history.stages.append(stage)
            if value < self.best:
                self.best = value
            if self.first is None and value < self.threshold:
                self.first = len(self.history)
        if self.progress is not None:
            self.progress(len(self.history), self.budget, self.best)

    def best_index(self) -> int:
        return int(np.argmin(self.history.values))


# --- methods -------------------------------------------------------------------------------------

BATCH = 64
"""Points per simulator call of the space-filling stages (the simulator is vectorised)."""
GRADIENT_STARTS = 8
"""gradient: IPOPT starts per round (Sobol points); rounds repeat until the budget is spent."""
GRADIENT_SIMULATIONS = 40
"""gradient: simulations per start."""
AUTO_PRIOR = 4
"""auto: the oracle's most critical candidates simulated first (see :func:`physics_prior`)."""
AUTO_SOBOL = 16
"""auto: the quasi-random batch before refinement (small: refinement is what saves runs)."""
AUTO_GRADIENT_STARTS = 2
AUTO_GRADIENT_ITERATIONS = 20
"""auto: IPOPT iterations per gradient start."""
AUTO_GRADIENT_SIMULATIONS = 30
"""auto: simulations per gradient start (IPOPT's line search may take several per
iteration)."""
AUTO_SIGMA = 0.15
"""auto: CMA-ES's initial step around the best point (unit cube)."""


def _random(ev: Evaluator, rng: np.random.Generator) -> None:
    while not ev.done:
        ev(rng.uniform(0.0, 1.0, (min(BATCH, ev.left), ev.box.dim)), "random")


def _next_sobol(sampler: Any, k: int) -> F64:
    """The next k points of a scrambled Sobol sequence (any k: a prefix of the sequence is
    what a budget allows, so scipy's power-of-two warning does not apply)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        return np.asarray(sampler.random(k), dtype=np.float64)


def _sobol(ev: Evaluator, rng: np.random.Generator, n: int | None = None) -> None:
    from scipy.stats import qmc

    todo = ev.left if n is None else min(n, ev.left)
    sampler = qmc.Sobol(d=ev.box.dim, scramble=True, seed=rng)
    while todo > 0 and not ev.done:
        k = min(BATCH, todo)
        ev(_next_sobol(sampler, k), "sobol")
        todo -= k


def physics_prior(sim: CaseSimulator, rng: np.random.Generator, n: int = 4096) -> F64:
    """Candidate points ranked by the avoidability oracle, most critical first — no model
    simulation: the oracle is the case's physics (the best any admissible control could do),
    the same for every model.

    Returns unit-cube points, most critical first.  For the ``avoidable`` objective the
    candidates are the scenarios the oracle avoids with a margin above m, tightest first (a
    model must be nearly optimal there); for the others every scenario, the smallest margin
    first (where the physical limit is closest to contact or beyond it).  A model that does
    not change lanes is ranked by the margin without a lane change (except for ``avoidable``,
    whose margin counts a lane change).  A model that changes lanes is ranked by the margin
    of the best *immediate* escape, keeping the lane or changing it at once: where neither
    saves it, only a lane change timed for a gap that opens later does, and that is where a
    lane-changing controller fails (ranked by the margin with a lane change at any time, the
    MPC's failures on cut_in_traffic were not among the 16 most critical points of three
    seeds; by the immediate escape, in two).  The fast path of the
    oracle is used (for two vehicles a lower bound of the margin): a ranking, not a proof.
    """
    from scipy.stats import qmc

    from mpc.oracle import OracleParams, oracle

    u = qmc.Sobol(d=sim.box.dim, scramble=True, seed=rng).random_base2(
        int(math.log2(n)))
    world = sim.world(sim.box.to_params(u))
    if sim.objective.name == "avoidable":
        # The objective's own margin (a lane change counts, whether the model makes one or
        # not: a collision a lane change avoids was preventable).
        best = oracle(world, use_lp=False)
        key = np.where(best.margin > sim.margin, best.margin, np.inf)
    elif sim.model.changes_lanes:
        key = oracle(world, OracleParams(lane_change_latest=0.0), use_lp=False).margin
    else:
        key = oracle(world, use_lp=False).keep_margin
    order = np.argsort(key, kind="stable")
    return u[order[np.isfinite(key[order])]]


def _cmaes(ev: Evaluator, rng: np.random.Generator, x0: F64 | None = None,
           sigma0: float = 0.3) -> None:
    """CMA-ES in the unit cube with IPOP restarts (each restart from the best point so far, or
    a random one, with twice the population)."""
    import cma

    popsize = 4 + int(3 * math.log(ev.box.dim))
    start = rng.uniform(0, 1, ev.box.dim) if x0 is None else np.clip(x0, 0, 1)
    while not ev.done:
        opts = {"bounds": [0.0, 1.0], "popsize": popsize, "seed": int(rng.integers(1, 2**31)),
                "verbose": -9, "tolfun": 1e-9, "tolx": 1e-9}
        es = cma.CMAEvolutionStrategy(list(start), sigma0, opts)
        while not es.stop() and not ev.done:
            cand = np.asarray(es.ask(), dtype=np.float64)
            y = ev(cand, "cmaes")
            if y.shape[0] < cand.shape[0]:
                return
            es.tell(list(cand), [float(v) if np.isfinite(v) else 1e30 for v in y])
        popsize *= 2
        start = rng.uniform(0, 1, ev.box.dim)


@dataclass
class _Symbolic:
    """The closed loop of (case, model) as CasADi functions of the unit-cube point."""

    value_and_grad: Any
    """u -> (the value the optimiser sees, its gradient, the exact robustness)."""


_SYMBOLIC_CACHE: dict[tuple[Any, ...], _Symbolic] = {}


def symbolic_robustness(case: Case, model: SafetyModel, box: Box, freq: float, n_steps: int,
                        smooth: float | None) -> _Symbolic:
    """The robustness of the closed loop under the CasADi backend, as a function of u."""
    import casadi

    from models.controller import Controller
    from models.ops import CASADI, SmoothCasadiOps
    from models.profile import DEFAULT
    from models.simulate import run_world

    key = (case.name, model.name, repr(getattr(model, "params", None)), box.names,
           tuple(box.lo), tuple(box.hi), freq, n_steps, smooth)
    if key in _SYMBOLIC_CACHE:
        return _SYMBOLIC_CACHE[key]
    u = casadi.SX.sym("u", box.dim)

    def robustness(ops: Any) -> Any:
        display = {k: box.lo[i] + u[i] * (box.hi[i] - box.lo[i])
                   for i, k in enumerate(box.names)}
        theta = {k: case.space[k].to_si(v) for k, v in display.items()}
        world = case.build(ops, DEFAULT, model, theta, None, freq, n_steps)
        measures, _ = run_world(world, Controller(model, DEFAULT, freq), DEFAULT, ops=ops,
                                like=u[0])
        return measures["robustness"]

    exact = robustness(CASADI)
    soft = exact if smooth is None else robustness(SmoothCasadiOps(smooth))
    sym = _Symbolic(
        value_and_grad=casadi.Function("value_and_grad", [u],
                                       [soft, casadi.gradient(soft, u), exact]),
    )
    _SYMBOLIC_CACHE[key] = sym
    return sym


def _gradient(ev: Evaluator, sym: _Symbolic, starts: F64, max_iter: int = 60,
              per_start: int | None = None) -> None:
    """IPOPT from each start (unit cube), exact gradients; every function and gradient
    evaluation is counted and recorded (with the exact value); at most ``per_start``
    simulations per start (None: the budget)."""
    import casadi

    d = ev.box.dim
    seen: dict[bytes, tuple[float, F64]] = {}
    used = [0]

    def spent() -> bool:
        return ev.done or (per_start is not None and used[0] >= per_start)

    def evaluate(u: F64) -> tuple[float, F64] | None:
        """(smoothed value, its gradient) at u: one simulation per new point (value and
        gradient come from one evaluation and are cached: IPOPT asks for both at a point);
        None once the budget is spent."""
        key = u.tobytes()
        if key not in seen:
            if spent():
                return None
            used[0] += 1
            t0 = time.perf_counter()
            soft, grad, exact = sym.value_and_grad(u)
            ev.sim_seconds += time.perf_counter() - t0  # a model evaluation: simulation time
            ev.record(ev.box.to_params(u[None, :]), np.array([float(exact)]), "gradient")
            seen[key] = (float(soft), np.asarray(grad, dtype=np.float64).reshape(-1))
        return seen[key]

    class Gradient(casadi.Callback):
        def __init__(self, name: str, opts: Any) -> None:
            casadi.Callback.__init__(self)
            self.construct(name, opts)

        def get_n_in(self) -> int:
            return 2

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return casadi.Sparsity.dense(d, 1) if i == 0 else casadi.Sparsity.dense(1, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return casadi.Sparsity.dense(1, d)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            got = evaluate(np.asarray(arg[0], dtype=np.float64).reshape(-1))
            if got is None:  # out of budget: no more simulations; the stop hook ends IPOPT
                return [casadi.DM.nan(1, d)]
            return [casadi.DM(got[1].reshape(1, d))]

    class Value(casadi.Callback):
        def __init__(self) -> None:
            casadi.Callback.__init__(self)
            self.construct("falsify_objective", {"enable_fd": False})

        def get_n_in(self) -> int:
            return 1

        def get_n_out(self) -> int:
            return 1

        def get_sparsity_in(self, i: int) -> Any:
            return casadi.Sparsity.dense(d, 1)

        def get_sparsity_out(self, i: int) -> Any:
            return casadi.Sparsity.dense(1, 1)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            got = evaluate(np.asarray(arg[0], dtype=np.float64).reshape(-1))
            return [casadi.DM.nan(1, 1) if got is None else casadi.DM(got[0])]

        def has_jacobian(self) -> bool:
            return True

        def get_jacobian(self, name: str, inames: Any, onames: Any, opts: Any) -> Any:
            self._jacobian = Gradient(name, opts)  # keep it alive: CasADi holds a weak ref
            return self._jacobian

    class Stop(casadi.Callback):
        """IPOPT's per-iteration hook: a non-zero return ends the solve (budget spent)."""

        def __init__(self) -> None:
            casadi.Callback.__init__(self)
            self.construct("falsify_stop", {})

        def get_n_in(self) -> int:
            return int(casadi.nlpsol_n_out())

        def get_n_out(self) -> int:
            return 1

        def get_name_in(self, i: int) -> str:
            return str(casadi.nlpsol_out(i))

        def get_name_out(self, i: int) -> str:
            return "ret"

        def get_sparsity_in(self, i: int) -> Any:
            name = casadi.nlpsol_out(i)
            if name in ("f",):
                return casadi.Sparsity.dense(1, 1)
            if name in ("x", "lam_x"):
                return casadi.Sparsity.dense(d, 1)
            return casadi.Sparsity(0, 0)

        def eval(self, arg: Sequence[Any]) -> list[Any]:
            return [casadi.DM(1 if spent() else 0)]

    objective = Value()
    stop = Stop()
    x = casadi.MX.sym("u", d)
    nlp: dict[str, Any] = {"x": x, "f": objective(x)}
    opts: dict[str, Any] = {"ipopt.print_level": 0, "print_time": False, "ipopt.sb": "yes",
            "ipopt.hessian_approximation": "limited-memory", "ipopt.max_iter": max_iter,
            "ipopt.bound_relax_factor": 0.0, "ipopt.honor_original_bounds": "yes",
            "ipopt.tol": 1e-6, "error_on_fail": False, "show_eval_warnings": False,
            "iteration_callback": stop}
    solver = casadi.nlpsol("falsify", "ipopt", nlp, opts)
    for u0 in starts:
        if ev.done:
            return
        used[0] = 0
        solver(x0=u0, lbx=np.zeros(d), ubx=np.ones(d))


def _replay_best(ev: Evaluator) -> None:
    """A numeric simulation of the best symbolic evaluation, counted as one simulation, so
    that the next stage starts from a numerically verified point (the unit-cube round trip
    may move it by an ulp; the reported point is replayed exactly at the end)."""
    i = ev.best_index()
    if ev.history.stages[i] != "gradient" or ev.left <= 0:
        return
    ev(ev.box.to_unit(ev.history.params[i])[None, :], "replay")


# --- the result ----------------------------------------------------------------------------------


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
    replay: Any = None
    """The numeric simulator's :class:`verify.run.SimResult` of the best point, with trace."""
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
    from verify import run as api

    if method not in METHODS:
        raise InputError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    if not isinstance(budget, int) or budget < 1:
        raise InputError(f"budget: {budget!r} must be a positive whole number of simulations")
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
        c = api.get_case(case)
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
    prior_seconds = 0.0
    if method == "random":
        _random(ev, rng)
    elif method == "sobol":
        _sobol(ev, rng)
    elif method == "cmaes":
        _cmaes(ev, rng)
    else:
        n_steps = sim.n_steps if sim is not None else 0
        if method == "gradient" and sim is not None:  # (symbolic_ok: never a black box)
            symb = symbolic_robustness(sim.case, sim.model, b, freq, n_steps, smooth)
            from scipy.stats import qmc

            # Sobol starts, a fixed number of simulations each, until the budget is spent (a
            # fixed per-start limit keeps a smaller budget's run a prefix of a larger one's).
            sampler = qmc.Sobol(d=b.dim, scramble=True, seed=rng)
            while not ev.done:
                before = len(ev.history)
                _gradient(ev, symb, _next_sobol(sampler, GRADIENT_STARTS),
                          per_start=GRADIENT_SIMULATIONS)
                if len(ev.history) == before:  # IPOPT evaluated nothing new: stop
                    break
            _replay_best(ev)
        else:  # auto
            if prior and sim is not None and sim.profile.world == "exact":
                t0 = time.perf_counter()
                candidates = physics_prior(sim, rng)
                prior_seconds = time.perf_counter() - t0
                for u0 in candidates[:AUTO_PRIOR]:
                    if ev.done:
                        break
                    ev(u0[None, :], "prior")
            _sobol(ev, rng, AUTO_SOBOL)
            if symbolic_ok and sim is not None and not ev.done:
                symb = symbolic_robustness(sim.case, sim.model, b, freq, n_steps, smooth)
                order = np.argsort(ev.history.values)[:AUTO_GRADIENT_STARTS]
                starts = np.array([b.to_unit(ev.history.params[i]) for i in order])
                _gradient(ev, symb, starts, max_iter=AUTO_GRADIENT_ITERATIONS,
                          per_start=AUTO_GRADIENT_SIMULATIONS)
                _replay_best(ev)
            if not ev.done:
                _cmaes(ev, rng, b.to_unit(ev.history.params[ev.best_index()]),
                       sigma0=AUTO_SIGMA)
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
        prior_seconds=prior_seconds, freq=freq,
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
