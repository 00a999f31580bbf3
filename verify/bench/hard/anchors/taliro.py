"""Anchors ``taliro-da`` and ``taliro-ur``: psy-taliro's DualAnnealing and UniformRandom, run
in their own environment (``make anchors``: psy-taliro is outside our lock) by
:mod:`taliro_child <verify.bench.hard.anchors.taliro_child>` through a JSON-lines pipe; this
side evaluates the points it asks for with the problem's own simulator."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np

from verify.bench.hard.anchors.counting import Counter, RunEndedError
from verify.box import F64

CHILD = Path(__file__).with_name("taliro_child.py")
DEFAULT_PYTHON = Path(".venv-anchors/bin/python")
OPTIMIZERS = {"taliro-da": "dual_annealing", "taliro-ur": "uniform_random"}
PROBE_SECONDS = 60.0
"""The versions probe imports psy-taliro (≈ 1 s warm; a first import compiles)."""


class AnchorUnavailableError(Exception):
    """The anchor environment cannot run psy-taliro (the message says why)."""


def versions(python: Path) -> dict[str, str]:
    """The versions the anchor environment runs; :class:`AnchorUnavailableError` if it cannot."""
    if not python.exists():
        raise AnchorUnavailableError(f"no interpreter {python} (run `make anchors`, or give "
                          "--anchor-python)")
    try:
        out = subprocess.run([str(python), str(CHILD), "--versions"], capture_output=True,
                             text=True, timeout=PROBE_SECONDS, check=False)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise AnchorUnavailableError(f"{python}: {err}") from None
    if out.returncode != 0:
        last = (out.stderr.strip().splitlines() or ["no message"])[-1]
        raise AnchorUnavailableError(f"{python}: `import staliro` failed: {last}")
    try:
        found = json.loads(out.stdout)
    except json.JSONDecodeError:
        raise AnchorUnavailableError(f"{python}: printed no versions") from None
    return {str(k): str(v) for k, v in found.items()}


def run(counter: Counter, lo: F64, hi: F64, seed: int, method: str,
        python: Path) -> dict[str, str]:
    """One run through the pipe; the versions the child reports.  The child counts and caps;
    :class:`Counter` counts the same values here, and the two counts must agree."""
    child = subprocess.Popen([str(python), str(CHILD)], stdin=subprocess.PIPE,
                             stdout=subprocess.PIPE, text=True, bufsize=1)
    assert child.stdin is not None and child.stdout is not None
    try:
        request = {"optimizer": OPTIMIZERS[method], "bounds": np.stack([lo, hi], 1).tolist(),
                   "budget": counter.budget, "seed": seed, "threshold": counter.threshold}
        child.stdin.write(json.dumps(request) + "\n")
        child.stdin.flush()
        stopped = False
        while True:
            line = child.stdout.readline()
            if not line:
                raise RuntimeError(f"{method}: the anchor process ended without a result "
                                   f"(exit code {child.wait()})")
            msg = json.loads(line)
            if msg.get("done"):
                break
            x = np.array(msg["x"], dtype=np.float64)
            if stopped:
                raise RuntimeError(f"{method}: asked for points after the cap")
            n = len(counter.values)
            try:
                counter.batch(x)
            except RunEndedError:
                stopped = True
            # (the values of the points the counter evaluated; it stops at the first
            # falsification, after which the child counts nothing either)
            y = counter.values[n:] + [np.inf] * (x.shape[0] - (len(counter.values) - n))
            child.stdin.write(json.dumps({"y": y}) + "\n")
            child.stdin.flush()
        child.wait()
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    if msg["evaluations"] != len(counter.values):
        raise RuntimeError(f"{method}: the child counted {msg['evaluations']} evaluations, "
                           f"this side {len(counter.values)}")
    return {str(k): str(v) for k, v in msg["versions"].items()}
