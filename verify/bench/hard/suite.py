"""``cutin bench falsify --suite hard``: every (problem, method) of the hard suite under the
ARCH-COMP protocol — ``seeds`` runs at one budget, each ending at its first falsification —
our methods and the anchors side by side.

A task is one run (problem, method, budget, seed); tasks run in a process pool, and with
``--out`` each is saved as it finishes and reused by ``--resume`` (:mod:`.store` says under
which code)."""

from __future__ import annotations

import functools
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify.bench.hard import protocol
from verify.bench.hard.anchors import counting, scipy_da, scipy_de, taliro
from verify.bench.hard.problems import PROBLEMS, CaseBox, Problem, Synthetic, get_problem
from verify.bench.hard.store import (
    DenseTask,
    HardStore,
    HardTask,
    anchor_digest,
    ours_digest,
    problem_digest,
)
from verify.box import F64, case_box
from verify.inputs import name_list
from verify.pools import pin_blas_threads, start_pool

OURS = ("auto", "cmaes", "random", "sobol")
ANCHORS = ("taliro-da", "taliro-ur", "scipy-da", "scipy-de")
DEFAULT_METHODS = (*OURS, *ANCHORS)
BUDGET = 1500
THRESHOLD = 0.0
"""Falsified iff f < 0 (the synthetic problems and the robustness objective alike)."""


def variants() -> dict[str, Any]:
    """The ablation variants of ``auto`` the verifier offers (none until it has them)."""
    from verify.falsify import methods

    return dict(getattr(methods, "VARIANTS", {}))


def method_list(spec: str | None, ablation: bool) -> list[str]:
    known = [*DEFAULT_METHODS, *variants()]
    names = (list(DEFAULT_METHODS) if spec is None
             else name_list(spec, known, "--methods", "method"))
    return names + [v for v in variants() if ablation and v not in names]


def problem_list(spec: str | None) -> list[str]:
    return list(PROBLEMS) if spec is None else name_list(spec, PROBLEMS, "--problems",
                                                         "problem")


def _bounds(problem: Problem) -> tuple[F64, F64, Callable[[F64], F64]]:
    """The search box (lows, highs) and the function an anchor evaluates there."""
    if isinstance(problem, Synthetic):
        return np.zeros(problem.dimension), np.ones(problem.dimension), problem.f
    from verify.falsify.simulator import CaseSimulator
    from verify.registry import get_case

    c = get_case(problem.case)
    b = case_box(c, problem.box)
    return b.lo, b.hi, CaseSimulator(c, problem.model, problem.objective, b)


def dimension(problem: Problem) -> int:
    if isinstance(problem, Synthetic):
        return problem.dimension
    from verify.registry import get_case

    return len(case_box(get_case(problem.case), problem.box).names)


def _ours(problem: Problem, method: str, budget: int, seed: int) -> dict[str, Any]:
    # Loaded before the run is timed: a one-time cost of the process (1-3 s here), which
    # would otherwise count as the first run's optimiser time per evaluation.
    import cma  # noqa: F401
    import scipy.stats  # noqa: F401

    from verify.falsify.search import falsify

    if isinstance(problem, Synthetic):
        box = {f"x{i + 1}": (0.0, 1.0) for i in range(problem.dimension)}
        r = falsify(None, simulator=problem.f, box=box, budget=budget, seed=seed,
                    method=method, threshold=THRESHOLD, stop_at=THRESHOLD, replay=False)
    else:
        r = falsify(problem.case, problem.model, problem.box, problem.objective, budget, seed,
                    method, stop_at=THRESHOLD, replay=False)
    values = np.asarray(r.history.values)
    if r.first_falsification is not None:
        values = values[:r.first_falsification]
    return {"values": values, "simulations": r.simulations,
            "optimiser_seconds": r.optimiser_seconds, "versions": {}}


def _anchor(problem: Problem, method: str, budget: int, seed: int,
            anchor_python: Path) -> dict[str, Any]:
    lo, hi, f = _bounds(problem)
    counter = counting.Counter(f, budget, THRESHOLD)
    t0 = time.perf_counter()
    if method in taliro.OPTIMIZERS:
        versions = taliro.run(counter, lo, hi, seed, method, anchor_python)
    else:
        module = scipy_da if method == "scipy-da" else scipy_de
        module.run(counter, lo, hi, seed)
        versions = module.versions()
    total = time.perf_counter() - t0
    return {"values": np.array(counter.values), "simulations": len(counter.values),
            "optimiser_seconds": max(0.0, total - counter.sim_seconds),
            "versions": versions}


def run_task(task: HardTask, anchor_python: Path, store: HardStore | None = None
             ) -> dict[str, Any]:
    name, method, budget, seed = task
    problem = get_problem(name)
    t0 = time.perf_counter()
    out = (_anchor(problem, method, budget, seed, anchor_python) if method in ANCHORS
           else _ours(problem, method, budget, seed))
    out["seconds"] = time.perf_counter() - t0
    if store is not None:
        store.save(task, out, task_digest(problem, method, out["versions"]))
    return out


def dense_task(task: DenseTask, store: HardStore | None = None) -> dict[str, Any]:
    from verify.bench.falsify import dense_scan

    name, n = task
    problem = get_problem(name)
    assert isinstance(problem, CaseBox)
    t0 = time.perf_counter()
    _, values, sim = dense_scan(problem.case, problem.model, problem.objective, n,
                                problem.box)
    out = {"fraction": float(np.mean(values < sim.objective.threshold)),
           "min": float(values.min()), "seconds": time.perf_counter() - t0}
    if store is not None:
        store.save(task, out, problem_digest(problem))
    return out


def anchor_files(method: str) -> list[Path]:
    if method in taliro.OPTIMIZERS:
        return [Path(taliro.__file__), taliro.CHILD]
    return [Path(str((scipy_da if method == "scipy-da" else scipy_de).__file__))]


def task_digest(problem: Problem, method: str, versions: dict[str, str]) -> str:
    return (anchor_digest(problem, anchor_files(method), versions) if method in ANCHORS
            else ours_digest(problem))


def anchor_versions(methods: list[str], anchor_python: Path
                    ) -> tuple[dict[str, dict[str, str]], list[dict[str, str]]]:
    """The versions of each anchor among ``methods``; and the skipped ones, each said loudly
    on stderr (the bench runs the rest)."""
    found: dict[str, dict[str, str]] = {}
    skipped: list[dict[str, str]] = []
    probe: dict[str, str] | str | None = None
    for m in methods:
        if m in taliro.OPTIMIZERS:
            if probe is None:
                try:
                    probe = taliro.versions(anchor_python)
                except taliro.AnchorUnavailableError as err:
                    probe = str(err)
            if isinstance(probe, str):
                print(f"SKIPPED anchor {m}: {probe}", file=sys.stderr, flush=True)
                skipped.append({"method": m, "reason": probe})
            else:
                found[m] = probe
        elif m in ("scipy-da", "scipy-de"):
            found[m] = (scipy_da if m == "scipy-da" else scipy_de).versions()
    return found, skipped


def _map(fn: Callable[..., dict[str, Any]], tasks: list[Any], processes: int, label: str,
         store: HardStore | None, resume: bool) -> Iterable[dict[str, Any]]:
    """``fn`` over ``tasks`` in order, saved ones read back with ``resume``; progress on
    stderr."""
    saved = {}
    if store is not None and resume:
        saved = {t: r for t in tasks if (r := store.load(t, THRESHOLD)) is not None}
        print(f"  {label}: {len(saved)} of {len(tasks)} reused from {store.folder}",
              file=sys.stderr, flush=True)
    todo = [t for t in tasks if t not in saved]
    work = functools.partial(fn, store=store)
    pool = start_pool(processes) if processes > 1 and len(todo) > 1 else None
    computed = iter(pool.imap(work, todo) if pool is not None else map(work, todo))
    try:
        for i, t in enumerate(tasks):
            r = saved.get(t)
            if r is None:
                r = next(computed)
                print(f"  {label}: {i + 1}/{len(tasks)} {' '.join(map(str, t))}: {_said(r)}, "
                      f"{r['seconds']:.1f} s", file=sys.stderr, flush=True)
            yield r
    finally:
        if pool is not None:
            pool.terminate()


def _said(result: dict[str, Any]) -> str:
    """A finished task in a few words: a run's first falsification, a scan's fraction."""
    if "values" not in result:
        return f"failure fraction {result['fraction']:.3g}"
    first = protocol.first_falsification(result["values"], THRESHOLD)
    return f"first falsification {first}" if first else "none"


def bench(names: list[str], methods: list[str], seeds: int, budget: int, dense: int,
          processes: int, anchor_python: Path, out: Path | None = None,
          resume: bool = False) -> dict[str, Any]:
    t0 = time.perf_counter()
    pin_blas_threads()  # (the pool's workers pin themselves; this is for --processes 1)
    found, skipped = anchor_versions(methods, anchor_python)
    methods = [m for m in methods if m not in {s["method"] for s in skipped}]
    store = None
    if out is not None:
        digests = {(p, m): task_digest(get_problem(p), m, found.get(m, {}))
                   for p in names for m in methods}
        digests |= {(p, "dense"): problem_digest(get_problem(p)) for p in names}
        store = HardStore(out / "runs", digests)
    # The case boxes' runs are the long ones (batch-1 simulations for dual annealing): last,
    # so that the black boxes' rows come early.
    tasks = [(p, m, budget, s) for p in names for m in methods for s in range(seeds)]
    runs = dict(zip(tasks, _map(functools.partial(run_task, anchor_python=anchor_python),
                                tasks, processes, "hard suite", store, resume)))
    dense_tasks = [(p, dense) for p in names if isinstance(get_problem(p), CaseBox)]
    scans = dict(zip(dense_tasks, _map(dense_task, dense_tasks, processes, "dense scans",
                                       store, resume)))
    rows = []
    for p in names:
        problem = get_problem(p)
        for m in methods:
            rs = [runs[(p, m, budget, s)] for s in range(seeds)]
            rows.append(_row(problem, m, budget, dimension(problem), rs,
                             scans.get((p, dense)), dense, found.get(m)))
    for row in rows:
        base = next((b for b in rows if b["method"] == "random"
                     and b["problem"] == row["problem"]), None)
        row["median_sims_ratio_vs_random"] = (
            row["median_sims"] / base["median_sims"]
            if row["method"] != "random" and base is not None and base["median_sims"]
            and row["median_sims"] else None)
    return {"rows": rows, "skipped": skipped, "anchors": found,
            "seconds": time.perf_counter() - t0, "seeds": seeds, "budget": budget}


def _row(problem: Problem, method: str, budget: int, d: int, runs: list[dict[str, Any]],
         scan: dict[str, Any] | None, dense: int, versions: dict[str, str] | None
         ) -> dict[str, Any]:
    where: dict[str, Any]
    if isinstance(problem, Synthetic):
        where = {"case": problem.name, "model": problem.kind, "objective": "f",
                 "kind": problem.kind, "box": None,
                 "dense_failure_fraction": problem.fraction, "dense_points": None,
                 "dense_min": None, "failure_fraction_exact": True}
    else:
        assert scan is not None
        where = {"case": f"{problem.case} {problem.spec}", "model": problem.model,
                 "objective": problem.objective, "kind": "case box", "box": problem.spec,
                 "dense_failure_fraction": scan["fraction"], "dense_points": dense,
                 "dense_min": scan["min"], "failure_fraction_exact": False}
    figures = protocol.figures(runs, budget, THRESHOLD)
    # (as in cutin bench falsify: runs whose best is within 0.1 of the dense minimum; the
    # black boxes have no dense minimum)
    dmin = where["dense_min"]
    within = (None if dmin is None else
              sum(float(np.min(r["values"])) <= dmin + 0.1 for r in runs))
    return {"problem": problem.name, "method": method, "dimension": d, "budget": budget,
            **where, **figures, "within_0_1": within, "versions": versions or None}


def check_budget(budget: int) -> None:
    from verify.limits import MAX_BUDGET

    if not 1 <= budget <= MAX_BUDGET:
        raise InputError(f"--budget: {budget:,} must be from 1 to the limit of "
                         f"{MAX_BUDGET:,} simulations")
