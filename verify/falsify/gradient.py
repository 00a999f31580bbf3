"""``gradient``: the closed loop unrolled as one CasADi expression in the parameters (the
model's own code under the symbolic backend), minimised by IPOPT with exact gradients from
Sobol starts; the best point is replayed by the numeric simulator."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from verify.box import F64, Box
from verify.falsify.evaluator import Evaluator
from verify.falsify.optimiser import Problem
from verify.falsify.sobol import next_sobol

if TYPE_CHECKING:  # (types only: auto on a black box imports this module, not the models)
    from cases import Case
    from models.base import SafetyModel
    from verify.falsify.simulator import CaseSimulator

GRADIENT_STARTS = 8
"""gradient: IPOPT starts per round (Sobol points); rounds repeat until the budget is spent."""
GRADIENT_SIMULATIONS = 40
"""gradient: simulations per start."""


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


def replay_best(ev: Evaluator) -> None:
    """A numeric simulation of the best symbolic evaluation, counted as one simulation, so
    that the next stage starts from a numerically verified point (the unit-cube round trip
    may move it by an ulp; the reported point is replayed exactly at the end)."""
    i = ev.best_index()
    if ev.history.stages[i] != "gradient" or ev.left <= 0:
        return
    ev(ev.box.to_unit(ev.history.params[i])[None, :], "replay")


def descend(ev: Evaluator, sim: CaseSimulator, smooth: float | None, starts: F64,
            max_iter: int = 60, per_start: int | None = None) -> None:
    """IPOPT on the simulator's closed loop from each start (see :func:`_gradient`)."""
    symb = symbolic_robustness(sim.case, sim.model, sim.box, sim.freq, sim.n_steps, smooth)
    _gradient(ev, symb, starts, max_iter=max_iter, per_start=per_start)


def search(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
    """Sobol starts, a fixed number of simulations each, until the budget is spent (a fixed
    per-start limit keeps a smaller budget's run a prefix of a larger one's)."""
    from scipy.stats import qmc

    sim = problem.simulator
    assert sim is not None and problem.symbolic  # falsify() refuses the method otherwise
    symb = symbolic_robustness(sim.case, sim.model, sim.box, sim.freq, sim.n_steps,
                               problem.smooth)
    sampler = qmc.Sobol(d=ev.box.dim, scramble=True, seed=rng)
    while not ev.done:
        before = len(ev.history)
        _gradient(ev, symb, next_sobol(sampler, GRADIENT_STARTS), per_start=GRADIENT_SIMULATIONS)
        if len(ev.history) == before:  # IPOPT evaluated nothing new: stop
            break
    replay_best(ev)
