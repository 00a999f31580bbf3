"""Saved runs of the hard suite (``--out DIR``, ``--resume``), and the digest each is keyed by.

A saved run is reused only under the code its values depend on, which differs per method:

- our methods (``auto``, ``cmaes``, ``random``, ``sobol`` and the ablation variants): the
  whole project's source and numeric packages (:func:`verify.bench.falsify.source_digest`),
  as in ``cutin bench falsify``;
- an anchor: its own module, the harness it runs through (the counter, and for psy-taliro
  the child script), the problem's definition and the anchor's versions — not the rest of
  the verifier, so that rewriting ``auto`` does not void hours of saved anchor runs;
- a problem's definition: this package's problems module and numpy/scipy's versions, and
  for a case box the simulator's code (cases, models, the planner, the verifier without its
  search methods, benches, reports and CLI) and the loaded plug-ins.
"""

from __future__ import annotations

import hashlib
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from cases import InputError
from verify.bench.falsify import NUMERIC_PACKAGES, content_digest, source_digest
from verify.bench.hard import problems as problems_module
from verify.bench.hard.anchors import counting
from verify.bench.hard.problems import CaseBox, Problem
from verify.inputs import load_json_object, shown
from verify.report.files import write_json
from verify.sources import package_sources, update

RUN_FORMAT, DENSE_FORMAT = "cutin-bench-hard-run/1", "cutin-bench-hard-dense/1"
RUN_KEYS = ("format", "task", "digest", "values_hex", "simulations", "seconds",
            "optimiser_seconds", "versions", "content_sha256")
"""values_hex: the run's values up to its first falsification; simulations: how many it
made (more when the last batch went past it)."""
DENSE_KEYS = ("format", "task", "digest", "fraction", "min", "seconds", "content_sha256")

HardTask = tuple[str, str, int, int]
"""(problem, method, budget, seed)."""
DenseTask = tuple[str, int]
"""(case-box problem, points)."""

SIMULATOR_EXCLUDED = ("verify/bench/", "verify/cli/", "verify/report/", "verify/certify/")
SIMULATOR_FALSIFY = ("verify/falsify/simulator.py", "verify/falsify/objectives.py")
"""Of verify/falsify/, only what a case box's values depend on (not the search methods)."""


def _versions(h: Any, names: tuple[str, ...]) -> None:
    from importlib import metadata

    for name in names:
        try:
            h.update(f"{name}=={metadata.version(name)};".encode())
        except metadata.PackageNotFoundError:
            h.update(f"{name} absent;".encode())


def simulator_sources() -> list[tuple[str, Path]]:
    """The source files a case box's values depend on: cases, models, the planner and the
    verifier without its search methods, benches, reports and CLI."""
    import cases
    import models
    import mpc
    import verify

    files = [f for pkg in (cases, models, mpc) for f in package_sources(pkg)]
    return files + [(rel, p) for rel, p in package_sources(verify)
                    if not rel.startswith(SIMULATOR_EXCLUDED)
                    and (not rel.startswith("verify/falsify/") or rel in SIMULATOR_FALSIFY)]


def problem_digest(problem: Problem) -> str:
    """SHA-256 of what a problem's values depend on (module docstring)."""
    from verify import plugins

    h = hashlib.sha256()
    _versions(h, ("numpy", "scipy"))
    update(h, [("problems.py", Path(str(problems_module.__file__)))])
    if isinstance(problem, CaseBox):
        _versions(h, NUMERIC_PACKAGES)
        update(h, simulator_sources())
        h.update(plugins.loaded_digest().encode())
    return h.hexdigest()


def anchor_digest(problem: Problem, module_files: list[Path], versions: dict[str, str]
                  ) -> str:
    h = hashlib.sha256(problem_digest(problem).encode())
    update(h, [(p.name, p) for p in [Path(counting.__file__), *module_files]])
    h.update(json.dumps(versions, sort_keys=True).encode())
    return h.hexdigest()


def ours_digest(problem: Problem) -> str:
    return hashlib.sha256((source_digest() + problem_digest(problem)).encode()).hexdigest()


class HardStore:
    """One JSON file per finished run or dense scan under ``folder``; ``digests`` maps each
    (problem, method) — (problem, "dense") for a scan — to the digest its files must carry."""

    def __init__(self, folder: Path, digests: dict[tuple[str, str], str]) -> None:
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise InputError(f"--out: {shown(folder)} (the saved runs) is a symbolic link or "
                             "not a folder; move it away or choose another folder")
        self.folder, self.digests = folder, digests

    def _path(self, task: tuple[Any, ...]) -> Path:
        kind = "run" if len(task) == 4 else "dense"
        # (a variant's name has a slash: auto/no-restarts)
        return self.folder / ("_".join([kind, *(str(t).replace("/", "+") for t in task)])
                              + ".json")

    def digest(self, task: tuple[Any, ...]) -> str:
        return self.digests[(task[0], task[1] if len(task) == 4 else "dense")]

    def save(self, task: tuple[Any, ...], result: dict[str, Any],
             fresh_digest: str) -> None:
        """Saves ``result`` unless the code changed while it ran (``fresh_digest``, computed
        again after the run, differs from the bench's)."""
        if fresh_digest != self.digest(task):
            print(f"  not saved (the source changed during the bench): {task}",
                  file=sys.stderr, flush=True)
            return
        doc: dict[str, Any] = {"task": list(task), "digest": self.digest(task),
                               "seconds": float(result["seconds"]).hex()}
        if len(task) == 4:
            doc |= {"format": RUN_FORMAT,
                    "values_hex": [float(v).hex() for v in result["values"]],
                    "simulations": int(result["simulations"]),
                    "optimiser_seconds": float(result["optimiser_seconds"]).hex(),
                    "versions": result["versions"]}
        else:
            doc |= {"format": DENSE_FORMAT, "fraction": float(result["fraction"]).hex(),
                    "min": float(result["min"]).hex()}
        doc["content_sha256"] = content_digest(doc)
        self.folder.mkdir(parents=True, exist_ok=True)
        write_json(self._path(task), doc)

    def load(self, task: tuple[Any, ...], threshold: float) -> dict[str, Any] | None:
        """The saved result of ``task`` if valid in full and made by the same code; else
        None, with a note on stderr naming the file and why."""
        path = self._path(task)
        if not path.exists():
            return None
        try:
            return self._valid(load_json_object(path), task, threshold)
        except InputError as err:
            print(f"  {shown(path)}: not reused ({err}); computed again", file=sys.stderr,
                  flush=True)
            return None

    def _valid(self, doc: dict[str, Any], task: tuple[Any, ...], threshold: float
               ) -> dict[str, Any]:
        run = len(task) == 4
        keys = RUN_KEYS if run else DENSE_KEYS
        if doc.get("format") != (RUN_FORMAT if run else DENSE_FORMAT):
            raise InputError("an unknown format")
        if sorted(doc) != sorted(keys):
            raise InputError(f"its keys are not {', '.join(keys)}")
        if doc["task"] != list(task):
            raise InputError(f"its task is {doc['task']}, not {list(task)}")
        if doc["digest"] != self.digest(task):
            raise InputError("made by other code (its digest differs)")
        if doc["content_sha256"] != content_digest(doc):
            raise InputError("its content does not match its digest (edited or damaged)")
        seconds = _hex(doc["seconds"], "seconds")
        if not run:
            fraction = _hex(doc["fraction"], "fraction")
            if not 0 <= fraction <= 1 or round(fraction * task[1]) / task[1] != fraction:
                raise InputError(f"fraction: {fraction!r} is no count of {task[1]} points")
            return {"fraction": fraction, "min": _hex(doc["min"], "min"), "seconds": seconds}
        hexes = doc["values_hex"]
        if not isinstance(hexes, list) or not 1 <= len(hexes) <= task[2]:
            raise InputError(f"values_hex: must hold 1 to {task[2]} values")
        values = np.array([_hex(v, "values_hex") for v in hexes])
        # A run ends at its first falsification or at its budget: nothing else is a run.
        fails = np.flatnonzero(values < threshold)
        if (fails.size and fails[0] != len(values) - 1) or (
                not fails.size and len(values) != task[2]):
            raise InputError("values_hex: does not end at its first falsification or budget")
        sims = doc["simulations"]
        if not isinstance(sims, int) or not len(values) <= sims <= task[2]:
            raise InputError(f"simulations: {sims!r} is not from {len(values)} to {task[2]}")
        if not isinstance(doc["versions"], dict):
            raise InputError("versions: must be an object")
        return {"values": values, "seconds": seconds, "simulations": sims,
                "optimiser_seconds": _hex(doc["optimiser_seconds"], "optimiser_seconds"),
                "versions": {str(k): str(v) for k, v in doc["versions"].items()}}


def _hex(v: Any, field: str) -> float:
    try:
        if isinstance(v, str) and len(v) <= 40:
            return float.fromhex(v)
    except (ValueError, OverflowError):
        pass
    raise InputError(f"{field}: {str(v)[:40]!r} is no hexadecimal float")
