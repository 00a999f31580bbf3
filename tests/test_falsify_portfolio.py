"""auto's portfolio: its surrogate's leave-one-out residuals, its runs' progress score, and
what it is for — leaving a near-miss basin that the earlier single CMA-ES run never left."""

from __future__ import annotations

import math

import numpy as np
import pytest

from verify.falsify import falsify
from verify.falsify.localrun import LocalRun
from verify.falsify.surprise import quadratic_features, surprise


def test_leave_one_out_residuals_equal_refits_without_the_point() -> None:
    """The closed form e_i / (1 − h_ii) against n explicit least-squares refits."""
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 1, (40, 3))
    y = np.sin(3 * x[:, 0]) + x[:, 1] * x[:, 2] + 0.1 * rng.normal(size=40)
    features = quadratic_features(x)
    assert features.shape[1] == 1 + 3 + 6
    brute = np.empty(40)
    ycl = np.minimum(y, np.quantile(y, 0.9))
    for i in range(40):
        keep = np.arange(40) != i
        coef, *_ = np.linalg.lstsq(features[keep], ycl[keep], rcond=None)
        brute[i] = ycl[i] - features[i] @ coef
    z = surprise(x, y)
    assert np.allclose(z, brute / np.std(brute), atol=1e-8)


def test_a_point_far_below_the_trend_is_the_most_surprising_and_the_trend_is_not() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 1, (80, 4))
    y = ((x - 0.3) ** 2).sum(axis=1)  # a broad quadratic basin: no residual at all ...
    z = surprise(x, y)
    assert np.max(np.abs(z[y <= np.quantile(y, 0.9)])) < 1e-3 * 1e12  # standardised: tiny
    y[17] -= 0.5  # ... except one point well below it
    z = surprise(x, y)
    assert int(np.argmin(z)) == 17 and z[17] < -4


def test_a_run_s_progress_is_the_fraction_of_its_gap_closed() -> None:
    run = LocalRun(np.full(2, 0.5), 0.1, 6, seed=1, score=1.0)
    pts = run.ask()
    run.tell(pts, np.array([4.0, 5, 6, 7, 8, 9]), threshold=0.0)
    assert run.best == 4.0 and run.score == 1.0  # the first generation sets the best only
    pts = run.ask()
    run.tell(pts, np.array([3.0, 5, 6, 7, 8, 9]), threshold=0.0)
    assert run.score == pytest.approx(0.7 * 1.0 + 0.3 * (4.0 - 3.0) / 4.0)
    assert np.array_equal(run.best_x, pts[0])
    pts = run.ask()
    run.tell(pts, np.full(6, 9.0), threshold=1.0)  # no progress: the score decays
    assert run.score == pytest.approx(0.7 * (0.7 + 0.075))


def _deceptive(x: np.ndarray) -> np.ndarray:
    """A broad basin whose floor (0.05) stays above 0 and, away from it, a narrow well whose
    centre falls below 0 (4-D)."""
    basin = 0.05 + ((x - 0.25) ** 2).sum(axis=1)
    r = np.linalg.norm(x - 0.7, axis=1)
    return np.minimum(basin, np.where(r < 0.3, r / 0.15 - 1, math.inf))


def test_auto_leaves_a_near_miss_basin_that_one_cma_es_run_never_leaves() -> None:
    box = {f"x{i}": (0.0, 1.0) for i in range(4)}
    runs = {m: [falsify(None, simulator=_deceptive, box=box, budget=600, seed=s, method=m,
                        stop_at=0.0) for s in range(6)]
            for m in ("auto", "auto/single-cmaes")}
    assert all(r.falsified for r in runs["auto"])
    assert sum(r.falsified for r in runs["auto/single-cmaes"]) <= 2
    assert {"global", "cmaes"} <= set(runs["auto"][0].history.stages)


def test_auto_on_a_black_box_is_reproducible_and_a_smaller_budget_is_a_prefix() -> None:
    box = {f"x{i}": (0.0, 1.0) for i in range(4)}
    small = falsify(None, simulator=_deceptive, box=box, budget=200, seed=7, threshold=-9.0,
                    stop_at=None)
    large = falsify(None, simulator=_deceptive, box=box, budget=500, seed=7, threshold=-9.0,
                    stop_at=None)
    again = falsify(None, simulator=_deceptive, box=box, budget=500, seed=7, threshold=-9.0,
                    stop_at=None)
    assert large.history.values == again.history.values
    assert small.history.values == large.history.values[:200]
    assert small.history.stages == large.history.stages[:200]
    assert "hill-valley" in large.history.stages or "global" in large.history.stages


def test_the_variant_names_are_auto_s_variants() -> None:
    from verify.falsify import auto, methods

    assert tuple(methods.VARIANTS) == tuple(auto.VARIANTS) == methods.VARIANT_NAMES


@pytest.mark.parametrize("method", ["auto", "cmaes"])
def test_the_local_search_starts_at_the_start_point_with_the_scale(method: str) -> None:
    """The first CMA-ES generation is drawn around ``start`` with step ``scale`` (the best
    early point lies elsewhere: the start is on the basin's far side)."""
    box = {f"x{i}": (0.0, 1.0) for i in range(4)}
    start = {f"x{i}": 0.9 for i in range(4)}
    res = falsify(None, simulator=_deceptive, box=box, budget=60, seed=3, method=method,
                  start=start, scale=0.01, stop_at=None, threshold=-9.0)
    first = [p for p, s in zip(res.history.params, res.history.stages) if s == "cmaes"][:6]
    assert len(first) == 6
    assert np.max(np.abs(np.array(first) - 0.9)) < 0.06


def test_auto_on_a_case_is_a_prefix_of_a_larger_budget_through_the_portfolio() -> None:
    """A rule-based model in a narrow box of cut_in where collisions are rare: past the
    prior, the Sobol batch and the gradient stage into the portfolio's global steps."""
    box = {"v_cut": (40.0, 100.0), "dx0": (60.0, 119.0)}
    small = falsify("cut_in", "RSS", box, budget=150, seed=3, replay=False)
    large = falsify("cut_in", "RSS", box, budget=260, seed=3, replay=False)
    assert small.history.values == large.history.values[:150]
    assert small.history.stages == large.history.stages[:150]
    assert {"prior", "sobol", "gradient", "cmaes", "global"} <= set(large.history.stages)
