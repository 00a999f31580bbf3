"""A sweep of 10⁶ scenarios keeps only per-scenario summaries: under 2 GB peak RSS."""

from __future__ import annotations

import json
import subprocess
import sys

SCRIPT = """
import json, resource
from cases import CASES
from verify.box import sample_box
from verify.api import simulate
pts = sample_box(CASES["cut_in"].boxes["jrc"], 1_000_000, seed=1)
m = simulate("cut_in", "RSS", pts).measures
print(json.dumps({"n": int(m["contact"].shape[0]), "crashes": int(m["contact"].sum()),
                  "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def test_a_million_scenarios_stay_under_two_gigabytes() -> None:
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          check=True, timeout=600)
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    assert result["n"] == 1_000_000
    assert 0 < result["crashes"] < result["n"]
    assert result["peak_mb"] < 2048, result
