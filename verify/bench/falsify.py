"""``cutin bench falsify``: falsification rate and cost of ``auto`` against ``random``, per
model and case, beside a dense reference of the true minimum over the box (the ARCH-COMP
falsification report's rows).

Per (model, case, objective, method): ``seeds`` runs at the largest budget; a smaller budget's
figures are those of the runs' first ``budget`` simulations — every method's first n
evaluations do not depend on the budget (tested), so a run at 1,500 contains the run at 300.
The dense reference simulates ``dense`` scrambled-Sobol points of the box with the vectorised
simulator and keeps the minimum.

With ``--out``, every run and dense reference is saved the moment it finishes (``DIR/runs/``),
so a long bench (the MPC's 20 seeds take hours) survives an interruption: ``--resume`` reuses
the saved ones and computes only the rest. A saved result carries a digest of the source of
the models, cases, planner and verifier; one made by other code is computed again, never
mixed into the rows.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import os
import sys
import time
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify import plugins
from verify.box import case_box, sample_box
from verify.falsify import counterexample as cx
from verify.falsify.objectives import get_objective
from verify.falsify.search import falsify
from verify.falsify.simulator import CaseSimulator
from verify.inputs import load_json_object, name_list, shown
from verify.pools import start_pool
from verify.registry import MODELS, PLANNERS, get_case, get_model, with_plugins
from verify.report.files import json_ready, write_json
from verify.sources import package_sources, update

CASES = ("cut_in", "cut_in_brake", "cut_in_traffic")
METHODS = ("auto", "random")
DENSE = 2**20
"""Points of the dense reference (≥ 10⁶)."""
MPC_SEEDS, MPC_DENSE = 3, 2**11
"""The MPC solves QPs at every step, per scenario (far costlier than a rule's vectorised step):
its runs and its dense reference are scaled down (the rows say how many)."""


RunTask = tuple[str, str, str, str, int, int]
"""(case, model, objective, method, budget, seed)."""
DenseTask = tuple[str, str, str, int]
"""(case, model, objective, points)."""


NUMERIC_PACKAGES = ("numpy", "scipy", "osqp", "casadi", "cma")
"""Installed packages whose versions a run's values depend on (solvers, samplers)."""


def source_digest() -> str:
    """SHA-256 of the source files of the packages a run's values depend on (models, cases,
    the planner, the verifier) and of the numeric packages' versions: saved runs are reused
    only under the code that made them."""
    from importlib import metadata

    import cases
    import models
    import mpc
    import verify

    h = hashlib.sha256()
    for name in NUMERIC_PACKAGES:
        try:
            h.update(f"{name}=={metadata.version(name)};".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name} absent;".encode())
    for pkg in (cases, models, mpc, verify):
        update(h, package_sources(pkg))
    # The plug-ins this process runs, by spec and source digest ("" without any, so that the
    # digest of the built-in models' runs stays as it was).
    h.update(plugins.loaded_digest().encode())
    return h.hexdigest()


RUN_FORMAT, DENSE_FORMAT = "cutin-bench-run/2", "cutin-bench-dense/2"
RUN_KEYS = ("format", "task", "source_digest", "seconds", "threshold", "values_hex",
            "counterexample", "content_sha256")
DENSE_KEYS = ("format", "task", "source_digest", "min", "argmin", "fraction", "seconds",
              "content_sha256")
"""Every key of a saved run and of a saved dense reference (no more, no fewer)."""
BEST_TOLERANCE = 1e-6
"""A saved run's best value against its counterexample's objective (the best point replayed
alone by the numeric simulator), relative above 1: ``auto``'s gradient stage evaluates with
CasADi, which agrees with numpy to about 1e-9.  Not checked for the MPC, whose scenarios of a
batch share solvers (millimetres, docs/falsification.md)."""


class RunStore:
    """One JSON file per finished run or dense reference under ``folder``, written atomically;
    every number exact (a hex float: the values and the minimum may be infinite, which JSON
    cannot hold), with a digest of the content.

    A saved file is reused only when it is valid in full (:meth:`load`): anything else is
    computed again, with a note on stderr naming the file and why."""

    def __init__(self, folder: Path, digest: str) -> None:
        # Checked before any run: the store is written as the bench goes, and through a link
        # it would be written outside --out.
        if folder.is_symlink() or (os.path.lexists(folder) and not folder.is_dir()):
            kind = "a symbolic link" if folder.is_symlink() else "not a folder"
            raise InputError(f"--out {shown(folder.parent)}: {shown(folder)} (the saved runs) "
                             f"is {kind}; move it away or choose another folder")
        self.folder, self.digest = folder, digest

    def _path(self, task: tuple[Any, ...]) -> Path:
        kind = "run" if len(task) == 6 else "dense"
        return self.folder / ("_".join([kind, *map(str, task)]) + ".json")

    def save(self, task: tuple[Any, ...], result: dict[str, Any]) -> None:
        """Saves ``result`` unless the source changed since the bench began (a worker imports
        modules as it needs them: its result may come from either version)."""
        if source_digest() != self.digest:
            print(f"  not saved (the source changed during the bench): {task}",
                  file=sys.stderr, flush=True)
            return
        doc: dict[str, Any] = {"task": list(task), "source_digest": self.digest,
                               "seconds": cx.exact(result["seconds"])}
        if len(task) == 6:
            doc |= {"format": RUN_FORMAT, "threshold": cx.exact(result["threshold"]),
                    "values_hex": [float(v).hex() for v in result["values"]],
                    "counterexample": result["counterexample"]}
        else:
            doc |= {"format": DENSE_FORMAT, "min": cx.exact(result["min"]),
                    "argmin": [cx.exact(v) for v in result["argmin"]],
                    "fraction": cx.exact(result["fraction"])}
        doc = json_ready(doc)
        doc["content_sha256"] = content_digest(doc)
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json(self._path(task), doc)

    def load(self, task: tuple[Any, ...]) -> dict[str, Any] | None:
        """The saved result of ``task`` if the same code made it and the file is valid in
        full (every key, its type, lengths, each decimal against its hex, the content's
        digest); else None, with a note on stderr naming the file and why."""
        path = self._path(task)
        if not path.exists() and not path.is_symlink():
            return None
        try:
            doc = load_json_object(path)  # bounded in size and depth
            return (_valid_run(doc, task, self.digest) if len(task) == 6
                    else _valid_dense(doc, task, self.digest))
        except InputError as err:
            why = str(err).removeprefix(f"{shown(path)}: ")
            print(f"  {shown(path)}: not reused ({why}); computed again", file=sys.stderr,
                  flush=True)
            return None


def content_digest(doc: dict[str, Any]) -> str:
    """SHA-256 of a saved file's content (its canonical JSON, the digest itself left out).
    It names accidental edits and damaged files; being unkeyed it stops no forger (what
    stops a wrong row is the check of every field, and the runs are the user's own)."""
    body = {k: v for k, v in doc.items() if k != "content_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def _common(doc: dict[str, Any], task: tuple[Any, ...], digest: str, fmt: str,
            keys: tuple[str, ...]) -> cx.FieldReader:
    """What both kinds of saved file share: the format, exactly their keys, the task, the
    source and the content digests."""
    r = cx.FieldReader("saved result")
    if doc.get("format") != fmt:
        raise InputError(f"format: expected {fmt!r}")
    missing = [k for k in keys if k not in doc]
    extra = [k for k in doc if k not in keys]
    if missing or extra:
        raise InputError(f"{'missing' if missing else 'unexpected'} key "
                         f"{(missing or extra)[0]!r}")
    if json.dumps(doc["task"]) != json.dumps(list(task)):
        raise InputError(f"task: {cx.short(doc['task'])}, not {cx.short(list(task))}")
    if doc["source_digest"] != digest:
        raise InputError("made by other code (its source digest differs)")
    if doc["content_sha256"] != content_digest(doc):
        raise InputError("its content does not match its digest (edited or damaged)")
    return r


def _exact_number(r: cx.FieldReader, entry: Any, field: str, low: float = -math.inf,
                  high: float = math.inf) -> float:
    """A saved exact number, its decimal its hex's, inside [low, high]."""
    x = r.exact(entry, field)
    if r.problems:
        raise InputError(r.problems[0])
    if not low <= x <= high:
        raise InputError(f"{field}: {x!r} is outside [{low:g}, {high:g}]")
    return x


def _valid_run(doc: dict[str, Any], task: tuple[Any, ...], digest: str) -> dict[str, Any]:
    """A saved falsification run, checked in full; InputError says what is wrong."""
    case, model, objective, method, budget, seed = task
    r = _common(doc, task, digest, RUN_FORMAT, RUN_KEYS)
    seconds = _exact_number(r, doc["seconds"], "seconds", 0.0)
    threshold = _exact_number(r, doc["threshold"], "threshold")
    hexes = doc["values_hex"]
    if not isinstance(hexes, list) or not all(isinstance(h, str) and len(h) <= 40
                                              for h in hexes):
        raise InputError("values_hex: must be a list of hexadecimal floats")
    if not 1 <= len(hexes) <= budget:
        raise InputError(f"values_hex: {len(hexes)} values for a budget of {budget}")
    try:
        values = np.array([float.fromhex(h) for h in hexes])
    except (ValueError, OverflowError):
        raise InputError("values_hex: a value is no hexadecimal float") from None
    ce = doc["counterexample"]
    if not isinstance(ce, dict):
        raise InputError("counterexample: must be an object")
    reading = cx.check(ce, "counterexample")
    problems = list(reading.problems)
    prov = ce["provenance"]
    for field, got, want in (("case", ce["case"], case), ("objective", reading.objective,
                                                          objective),
                             ("method", prov["method"], method),
                             ("budget", prov["budget"], budget), ("seed", prov["seed"], seed),
                             ("simulations", prov["simulations"], len(values)),
                             ("threshold", reading.threshold, threshold)):
        if not cx.same_data(got, want):
            problems.append(f"counterexample: its {field} is {cx.short(got)}, the run's "
                            f"{cx.short(want)}")
    problems += cx.model_param_problems(ce["model_params"],
                                        get_model(model, get_case(case), reading.profile),
                                        "counterexample")
    best = float(values.min())
    if model not in PLANNERS and not abs(best - reading.value) <= BEST_TOLERANCE * max(
            1.0, abs(best)):
        problems.append(f"values_hex: the best value {best!r} is not its counterexample's "
                        f"objective {reading.value!r}")
    if problems:
        raise InputError(problems[0])
    return {"task": task, "values": values, "seconds": seconds, "threshold": threshold,
            "counterexample": ce}


def _valid_dense(doc: dict[str, Any], task: tuple[Any, ...], digest: str) -> dict[str, Any]:
    """A saved dense reference, checked in full: what can be recomputed from the saved hex
    values is (the failure fraction is a count over the points; the minimum is below the
    threshold iff some point fails; its point lies in the box, and is simulated again to
    give the minimum, except for the MPC, whose batch shares solvers)."""
    case, model, objective, n = task
    r = _common(doc, task, digest, DENSE_FORMAT, DENSE_KEYS)
    seconds = _exact_number(r, doc["seconds"], "seconds", 0.0)
    low_value = _exact_number(r, doc["min"], "min")
    fraction = _exact_number(r, doc["fraction"], "fraction", 0.0, 1.0)
    if round(fraction * n) / n != fraction:  # (np.mean of n booleans: an exact count / n)
        raise InputError(f"fraction: {fraction!r} is no count of {n} points")
    if (fraction > 0) != (low_value < get_objective(objective).threshold):
        raise InputError(f"min: {low_value!r} and the failure fraction {fraction!r} "
                         "disagree")
    box = case_box(get_case(case), None)
    argmin = doc["argmin"]
    if not isinstance(argmin, list) or len(argmin) != len(box.names):
        raise InputError(f"argmin: must hold {len(box.names)} numbers "
                         f"({', '.join(box.names)})")
    point = [_exact_number(r, v, f"argmin.{k}", lo, hi)
             for v, k, (lo, hi) in zip(argmin, box.names, box.ranges().values())]
    if model not in PLANNERS:  # one simulation: a rule's batch and a lone run agree bit for bit
        again = float(CaseSimulator(get_case(case), model, objective, box)(
            np.array([point]))[0])
        if not (again == low_value or (math.isnan(again) and math.isnan(low_value))):
            raise InputError(f"min: {low_value!r} is not the objective at argmin "
                             f"({again!r})")
    return {"task": task, "min": low_value, "argmin": point, "fraction": fraction,
            "seconds": seconds}


def _run(task: RunTask, store: RunStore | None = None) -> dict[str, Any]:
    case, model, objective, method, budget, seed = task
    t0 = time.perf_counter()
    r = falsify(case, model, None, objective, budget, seed, method, replay=False)
    # The run's best point is already replayed (without a trace): its counterexample file.
    out = {"task": task, "values": np.asarray(r.history.values),
           "seconds": time.perf_counter() - t0,
           "threshold": r.threshold, "counterexample": cx.document(r)}
    if store is not None:
        store.save(task, out)
    return out


def dense_scan(case: str, model: str, objective: str, n: int,
               box: dict[str, tuple[float, float]] | None = None
               ) -> tuple[np.ndarray, np.ndarray, CaseSimulator]:
    """The points (n, d), values and simulator of the dense reference: ``n`` scrambled-Sobol
    points of the case's first box (``box``'s entries replacing its ranges), simulated in
    vectorised chunks."""
    c = get_case(case)
    b = case_box(c, box)
    pts = sample_box(b.ranges(), n, seed=12345)
    x = np.stack([pts[k] for k in b.names], axis=1)
    sim = CaseSimulator(c, model, objective, b)
    values = np.concatenate([sim(x[i:i + 65536]) for i in range(0, n, 65536)])
    return x, values, sim


def _dense(task: DenseTask, store: RunStore | None = None) -> dict[str, Any]:
    case, model, objective, n = task
    t0 = time.perf_counter()
    x, values, sim = dense_scan(case, model, objective, n)
    i = int(np.argmin(values))
    out = {"task": task, "min": float(values[i]), "argmin": x[i].tolist(),
           "fraction": float(np.mean(values < sim.objective.threshold)),
           "seconds": time.perf_counter() - t0}
    if store is not None:
        store.save(task, out)
    return out


def _rows(runs: list[dict[str, Any]], dense: dict[tuple[str, str, str], dict[str, Any]],
          budgets: list[int]) -> list[dict[str, Any]]:
    groups: dict[tuple[str, str, str, str], list[dict[str, Any]]] = {}
    for r in runs:
        case, model, objective, method, _, _ = r["task"]
        groups.setdefault((model, case, objective, method), []).append(r)
    rows = []
    for (model, case, objective, method), rs in groups.items():
        ref = dense.get((case, model, objective), {})
        for budget in budgets:
            firsts, bests = [], []
            for r in rs:
                v = r["values"][:budget]
                hit = np.flatnonzero(v < r["threshold"])
                if hit.size:
                    firsts.append(int(hit[0]) + 1)
                bests.append(float(v.min()))
            dmin = ref.get("min")
            rows.append({
                "model": model, "case": case, "objective": objective, "method": method,
                "budget": budget, "runs": len(rs), "falsified": len(firsts),
                "median_sims": float(np.median(firsts)) if firsts else None,
                "mean_sims": float(np.mean(firsts)) if firsts else None,
                "best": min(bests), "worst_best": max(bests),
                "median_best": float(np.median(bests)),
                "within_0_1": (sum(b <= dmin + 0.1 for b in bests) if dmin is not None
                               else None),
                "dense_min": dmin, "dense_points": ref.get("points"),
                "dense_failure_fraction": ref.get("fraction"),
            })
    for row in rows:
        if row["method"] == "random":
            continue
        base = next((b for b in rows if b["method"] == "random" and all(
            b[k] == row[k] for k in ("model", "case", "objective", "budget"))), None)
        if base is not None and base["median_sims"] and row["median_sims"]:
            row["median_sims_ratio_vs_random"] = (float(row["median_sims"])
                                                  / float(base["median_sims"]))
    return rows


def model_list(spec: str) -> list[str]:
    """``--models``: ``all`` (every model and the MPC) or a comma-separated list (plug-ins
    too)."""
    if spec == "all":
        return [*MODELS, *PLANNERS]
    return name_list(spec, with_plugins(spec, {**MODELS, **PLANNERS}), "--models", "model")


def positive_ints(text: str, what: str) -> list[int]:
    try:
        vals = sorted({int(s) for s in text.split(",") if s.strip()})
    except ValueError:
        raise InputError(f"{what} {text!r}: expected whole numbers") from None
    if not vals or vals[0] < 1:
        raise InputError(f"{what} {text!r}: expected positive whole numbers")
    return vals


def _map(fn: Any, tasks: list[Any], processes: int, label: str,
         store: RunStore | None, resume: bool) -> Iterable[Any]:
    """``fn`` over ``tasks`` in order; with ``resume``, a task whose result ``store`` holds is
    read back instead of computed. Each computed result is saved by the worker itself, as it
    finishes."""
    saved = {}
    if store is not None and resume:
        saved = {t: r for t in tasks if (r := store.load(t)) is not None}
        print(f"  {label}: {len(saved)} of {len(tasks)} reused from {store.folder}",
              file=sys.stderr, flush=True)
    todo = [t for t in tasks if t not in saved]
    work = functools.partial(fn, store=store)
    if processes == 1 or len(todo) <= 1:
        computed: Iterable[Any] = map(work, todo)
        pool = None
    else:
        pool = start_pool(processes)
        computed = pool.imap(work, todo)
    try:
        done = iter(computed)
        for i, t in enumerate(tasks):
            r = saved.get(t)
            if r is None:
                r = next(done)
                print(f"  {label}: {i + 1}/{len(tasks)}", file=sys.stderr, flush=True)
            yield r
    finally:
        if pool is not None:
            pool.terminate()


def bench(models: list[str], cases: list[str], objectives: list[str], seeds: int,
          budgets: list[int], dense: int, mpc_seeds: int, mpc_dense: int,
          processes: int, store: RunStore | None = None, resume: bool = False
          ) -> dict[str, Any]:
    for c in cases:
        get_case(c)
    for o in objectives:
        get_objective(o)
    top = max(budgets)
    run_tasks, dense_tasks = [], []
    for case in cases:
        for model in models:
            for objective in objectives:
                n_seeds = mpc_seeds if model == "MPC" else seeds
                for method in METHODS:
                    run_tasks += [(case, model, objective, method, top, s)
                                  for s in range(n_seeds)]
                dense_tasks.append((case, model, objective, mpc_dense if model == "MPC"
                                    else dense))
    t0 = time.perf_counter()
    # The MPC's tasks are the long ones: start them first so the pool stays busy.
    run_tasks.sort(key=lambda t: t[1] != "MPC")
    dense_tasks.sort(key=lambda t: t[1] != "MPC")
    runs = list(_map(_run, run_tasks, processes, "falsification runs", store, resume))
    dense_out = {}
    for d in _map(_dense, dense_tasks, processes, "dense references", store, resume):
        case, model, objective, n = d["task"]
        dense_out[(case, model, objective)] = {"min": d["min"], "points": n,
                                               "argmin": d["argmin"],
                                               "fraction": d["fraction"]}
    rows = _rows(runs, dense_out, budgets)
    return {"rows": rows, "seconds": time.perf_counter() - t0,
            "runs": runs, "dense": dense_out}


def summary(result: dict[str, Any], seeds: int, mpc_seeds: int, budgets: list[int]
            ) -> dict[str, Any]:
    """What ``cutin bench falsify`` prints as JSON (its files added by the caller)."""
    return {"rows": result["rows"], "seconds": result["seconds"], "seeds": seeds,
            "mpc_seeds": mpc_seeds, "budgets": budgets}
