"""The hard suite of ``cutin bench falsify --suite hard``: its problems' failure fractions,
the protocol's interval, the anchors' exact cap and prefix property, and the command's JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from verify.bench.hard import protocol, store, suite
from verify.bench.hard.anchors import counting, scipy_da, scipy_de, taliro
from verify.bench.hard.problems import CASE_BOXES, SYNTHETIC, Synthetic
from verify.cli import main

ROOT = Path(__file__).resolve().parent.parent
ANCHOR_PYTHON = ROOT / taliro.DEFAULT_PYTHON


@pytest.mark.parametrize("problem", SYNTHETIC.values(), ids=list(SYNTHETIC))
def test_exact_failure_fraction_agrees_with_a_dense_scan(problem: Synthetic) -> None:
    from scipy.stats import qmc

    n = 2**17
    u = qmc.Sobol(problem.dimension, seed=7).random_base2(17)
    hits = int(np.sum(problem.f(u) < 0))
    mean = problem.fraction * n
    # A binomial tolerance (five standard deviations, plus one point for the rarest):
    # scrambled Sobol points are no less even than independent ones.
    assert abs(hits - mean) <= 5 * math.sqrt(mean * (1 - problem.fraction)) + 1, (hits, mean)
    # The failing region is inside the cube: its centre fails, and so the closed form (the
    # region's whole volume) is the fraction.
    assert problem.f(np.array([problem.witness]))[0] < 0
    assert len(problem.witness) == problem.dimension
    assert np.all((np.array(problem.witness) > 0) & (np.array(problem.witness) < 1))


def test_suite_covers_the_kinds_and_dimensions() -> None:
    dims = {p.dimension for p in SYNTHETIC.values()}
    assert {2, 12} <= dims
    assert {"deceptive basin", "thin rotated region"} <= {p.kind for p in SYNTHETIC.values()}
    assert any("plateau" in p.kind for p in SYNTHETIC.values())
    assert any("step" in p.kind for p in SYNTHETIC.values())
    assert {c.case for c in CASE_BOXES.values()} >= {"cut_in", "cut_in_brake"}


@pytest.mark.parametrize("k,n", [(0, 20), (1, 20), (13, 20), (19, 20), (20, 20), (3, 7)])
def test_clopper_pearson_is_the_exact_interval(k: int, n: int) -> None:
    from scipy.stats import binomtest

    want = binomtest(k, n).proportion_ci(confidence_level=0.95, method="exact")
    assert protocol.clopper_pearson(k, n) == pytest.approx((want.low, want.high), abs=1e-12)


def test_figures_count_a_miss_as_the_budget() -> None:
    runs = [{"values": np.array([1.0, -1.0]), "simulations": 64, "optimiser_seconds": 0.064,
             "seconds": 1.0},
            {"values": np.ones(10), "simulations": 10, "optimiser_seconds": 0.0,
             "seconds": 1.0}]
    got = protocol.figures(runs, 10, 0.0)
    assert (got["falsified"], got["median_sims"], got["mean_sims_all"]) == (1, 2.0, 6.0)
    assert got["optimiser_ms_per_eval"] == pytest.approx(0.5)  # (1 ms and 0 ms per eval)


def _anchor_run(method: str, budget: int, threshold: float) -> tuple[np.ndarray, np.ndarray]:
    """One anchor run on deceptive-8d: the points it asked for and the values counted."""
    problem = SYNTHETIC["deceptive-8d"]
    asked: list[np.ndarray] = []

    def f(x: np.ndarray) -> np.ndarray:
        asked.extend(np.atleast_2d(x))
        return problem.f(x)

    counter = counting.Counter(f, budget, threshold)
    lo, hi = np.zeros(8), np.ones(8)
    if method in taliro.OPTIMIZERS:
        taliro.run(counter, lo, hi, 5, method, ANCHOR_PYTHON)
    else:
        (scipy_da if method == "scipy-da" else scipy_de).run(counter, lo, hi, 5)
    return np.array(asked), np.array(counter.values)


def _taliro_or_skip() -> None:
    try:
        taliro.versions(ANCHOR_PYTHON)
    except taliro.AnchorUnavailableError as err:
        pytest.skip(f"psy-taliro's environment is not there (`make anchors`): {err}")


@pytest.mark.parametrize("method", suite.ANCHORS)
def test_anchor_cap_is_exact_and_a_smaller_budget_is_a_prefix(method: str) -> None:
    if method in taliro.OPTIMIZERS:
        _taliro_or_skip()
    large_x, large = _anchor_run(method, 200, -math.inf)
    assert len(large) == 200  # (never falsified: the cap alone ends it)
    # A run of budget 70 that ends at its first falsification, the first value at or
    # below the best of the large run's first 70: the large run's prefix, up to that value.
    low = float(large[:70].min())
    small_x, small = _anchor_run(method, 70, float(np.nextafter(low, math.inf)))
    k = int(np.argmin(large[:70])) + 1
    np.testing.assert_array_equal(small, large[:k])
    np.testing.assert_array_equal(small_x[:k], large_x[:k])
    if method == "taliro-ur":
        # psy-taliro draws rng.uniform per coordinate, ours rng.uniform((64, d)): the same
        # stream on the unit cube, a check that values cross the pipe both ways exactly.
        ours = suite.run_task(("deceptive-8d", "random", 200, 5), ANCHOR_PYTHON)["values"]
        np.testing.assert_array_equal(large, ours)


def test_anchor_digest_does_not_follow_the_search_methods() -> None:
    """A case box's saved anchor runs outlive a rewrite of auto: the digest covers the
    simulator's code but not the search methods."""
    files = [rel for rel, _ in store.simulator_sources()]
    assert "verify/falsify/simulator.py" in files and "models/rss.py" in files
    assert not [f for f in files if f.startswith(("verify/falsify/auto", "verify/falsify/cma",
                                                  "verify/bench/"))]


def _hard(argv: list[str], capsys: Any) -> tuple[int, dict[str, Any], str]:
    code = main(["bench", "falsify", "--suite", "hard", "--problems", "disc-2d", "--seeds",
                 "2", "--budget", "50", "--json", *argv])
    out, err = capsys.readouterr()
    return code, json.loads(out) if code == 0 else {}, err


def test_json_rows(capsys: Any, tmp_path: Path) -> None:
    code, doc, err = _hard(["--methods", "random,sobol", "--out", str(tmp_path / "o")],
                           capsys)
    assert code == 0, err
    assert set(doc) >= {"rows", "skipped", "anchors", "seconds"}
    assert [r["method"] for r in doc["rows"]] == ["random", "sobol"]
    row = doc["rows"][0]
    assert set(row) >= {"model", "case", "budget", "runs", "falsified", "median_sims",
                        "mean_sims", "median_sims_all", "mean_sims_all", "fr_interval",
                        "dimension", "dense_failure_fraction", "optimiser_ms_per_eval"}
    assert (row["case"], row["dimension"], row["budget"], row["runs"]) == ("disc-2d", 2, 50, 2)
    assert row["dense_failure_fraction"] == SYNTHETIC["disc-2d"].fraction
    low, high = row["fr_interval"]
    assert 0 <= low <= row["falsified"] / row["runs"] <= high <= 1
    # --resume reads the runs back: the same rows.
    code, again, err = _hard(["--methods", "random,sobol", "--out", str(tmp_path / "o"),
                              "--resume"], capsys)
    assert code == 0 and "4 of 4 reused" in err
    assert [r["median_sims_all"] for r in again["rows"]] == [
        r["median_sims_all"] for r in doc["rows"]]


def test_missing_anchor_is_skipped_loudly(capsys: Any, tmp_path: Path) -> None:
    missing = tmp_path / "no-python"
    results = tmp_path / "results.md"
    results.write_text((ROOT / "docs" / "results.md").read_text())
    code, doc, err = _hard(["--methods", "random,taliro-da", "--anchor-python", str(missing),
                            "--results", str(results)], capsys)
    assert code == 0
    assert f"SKIPPED anchor taliro-da: no interpreter {missing}" in err
    assert doc["skipped"] == [{"method": "taliro-da", "reason": doc["skipped"][0]["reason"]}]
    assert [r["method"] for r in doc["rows"]] == ["random"]
    # The results section says it too, beside the row that ran.
    section = results.read_text().split("<!-- results:falsify-hard -->")[1]
    assert "SKIPPED anchor taliro-da" in section and "| `disc-2d` |" in section


def test_case_box_dense_reference(capsys: Any) -> None:
    """A case box's row: its case and box named, its failure fraction the dense scan's."""
    code, doc, err = _hard(["--problems", "cut_in-rss-4d", "--methods", "random", "--seeds",
                            "1", "--budget", "5", "--dense", "256"], capsys)
    assert code == 0, err
    row = doc["rows"][0]
    assert row["case"] == "cut_in v_cut=40:100,dx0=60:119" and row["model"] == "RSS"
    assert (row["dimension"], row["dense_points"]) == (4, 256)
    assert row["dense_failure_fraction"] * 256 == round(row["dense_failure_fraction"] * 256)
    assert "dense scans: 1/1" in err


def test_hard_options_need_the_suite(capsys: Any) -> None:
    assert main(["bench", "falsify", "--budget", "50"]) == 2
    assert main(["bench", "falsify", "--suite", "hard", "--problems", "nope"]) == 2
    err = capsys.readouterr().err
    assert "--budget: only with --suite hard" in err and "nope" in err
