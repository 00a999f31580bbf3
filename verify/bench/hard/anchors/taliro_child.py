"""The psy-taliro side of the ``taliro-*`` anchors: run by path with the anchor environment's
Python (``make anchors``), never imported by the project (whose environment has no
psy-taliro).  Standard library, numpy and psy-taliro only.

``--versions``: prints {"psy-taliro": ..., "numpy": ..., "scipy": ...} and exits.
Otherwise a JSON-lines pipe: line 1 in is {"optimizer": "dual_annealing" | "uniform_random",
"bounds": [[lo, hi], ...], "budget": N, "seed": S, "threshold": T}; then each request out is
{"x": [[...], ...]} (one point for dual annealing, up to 64 for uniform random), answered by
{"y": [...]}; the last line out is {"done": true, "evaluations": n, "versions": {...}}.

The cap is counted here, in eval_sample(s): at most N evaluations, none after the first
value below T (one value at one point = one evaluation).  The optimisers run without their own
min_cost, so the count alone ends a run, the same way for both.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
from collections.abc import Iterable
from importlib import metadata
from typing import Any

CHUNK = 64
"""Uniform random draws every sample before evaluating any: they go out in chunks (the same
values and count as one at a time; the batch simulator is cheaper per point)."""


def versions() -> dict[str, str]:
    return {p: metadata.version(p) for p in ("psy-taliro", "numpy", "scipy")}


class RunEndedError(Exception):
    """The budget is spent or a value falsified: the optimiser must stop."""


class Func:
    """psy-taliro's objective-function protocol (eval_sample / eval_samples), asking the
    parent for each value."""

    def __init__(self, budget: int, threshold: float) -> None:
        self.budget, self.threshold, self.n = budget, threshold, 0

    def _ask(self, points: list[list[float]]) -> list[float]:
        print(json.dumps({"x": points}), flush=True)
        ys = [float(v) for v in json.loads(sys.stdin.readline())["y"]]
        if len(ys) != len(points):
            raise SystemExit(f"expected {len(points)} values, got {len(ys)}")
        out = []
        for y in ys:
            self.n += 1
            if y < self.threshold or self.n >= self.budget:
                raise RunEndedError
            # scipy's dual annealing refuses non-finite values
            out.append(y if math.isfinite(y) else 1e30)
        return out

    def eval_sample(self, sample: Any) -> float:
        return self._ask([[float(v) for v in sample.values]])[0]

    def eval_samples(self, samples: Iterable[Any]) -> list[float]:
        out: list[float] = []
        chunk: list[list[float]] = []
        for s in samples:
            chunk.append([float(v) for v in s.values])
            if len(chunk) == CHUNK:  # (the samples are the budget's: _ask caps the count)
                out += self._ask(chunk)
                chunk = []
        if chunk:
            out += self._ask(chunk)
        return out


def main() -> None:
    if sys.argv[1:] == ["--versions"]:
        import staliro  # noqa: F401  (the import is what is checked)

        print(json.dumps(versions()), flush=True)
        return
    from staliro.optimizers import DualAnnealing, Optimizer, UniformRandom
    from staliro.signals import Interval

    req = json.loads(sys.stdin.readline())
    budget = int(req["budget"])
    func = Func(budget, float(req["threshold"]))
    opt = {"dual_annealing": DualAnnealing, "uniform_random": UniformRandom}[req["optimizer"]]()
    params = Optimizer.Params(seed=int(req["seed"]), budget=budget,
                              input_bounds=[Interval(lo, hi) for lo, hi in req["bounds"]])
    with contextlib.suppress(RunEndedError):
        opt.optimize(func, params)
    print(json.dumps({"done": True, "evaluations": func.n, "versions": versions()}),
          flush=True)


if __name__ == "__main__":
    main()
