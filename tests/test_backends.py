"""One model definition, three arithmetics: CasADi equals numpy; intervals enclose numpy and
are tight."""

from __future__ import annotations

import casadi
import numpy as np
import pytest

from cases import CASES
from models.controller import Controller
from models.interval import BoolInterval, Interval
from models.ops import CASADI, INTERVAL, NUMPY
from models.profile import DEFAULT
from models.simulate import run_world
from verify.registry import MODELS

CASE = CASES["cut_in"]
NAMES = CASE.space.names
BOX = CASE.boxes["jrc"]  # the logical scenario of the reference comparison (display units)
N_STEPS = 360
MODEL_NAMES = list(MODELS)
# IDM is a continuous feedback law: plain interval arithmetic of its closed loop suffers the
# wrapping effect (widths grow by a factor > 1 per step even from a point), so its enclosures
# are sound (tested) but not tight; the tightness tests cover the rule-based models.
RULE_BASED = [m for m in MODEL_NAMES if not MODELS[m]().direct]


def _numeric(model_name: str, display: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    model = MODELS[model_name]()
    world = CASE.build(NUMPY, DEFAULT, model, CASE.space.to_si(display), None, 10.0, N_STEPS)
    measures, _ = run_world(world, Controller(model, DEFAULT, 10.0), DEFAULT)
    return measures


def _random_points(n: int, seed: int) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    return {k: rng.uniform(*BOX[k], n) for k in NAMES}


@pytest.mark.parametrize("model_name", MODEL_NAMES)
def test_casadi_equals_numpy_at_1000_points(model_name: str) -> None:
    model = MODELS[model_name]()
    x = casadi.SX.sym("theta", len(NAMES))
    theta = {k: x[i] for i, k in enumerate(NAMES)}
    world = CASE.build(CASADI, DEFAULT, model, theta, None, 10.0, N_STEPS)
    measures, _ = run_world(world, Controller(model, DEFAULT, 10.0), DEFAULT, ops=CASADI,
                            like=x[0])
    f = casadi.Function("cut_in", [x], [measures["robustness"], measures["contact"]])
    display = _random_points(1000, seed=11)
    si = CASE.space.to_si(display)
    rob, contact = f.map(1000)(np.stack([si[k] for k in NAMES]))
    expected = _numeric(model_name, display)
    np.testing.assert_allclose(np.asarray(rob).ravel(), expected["robustness"], rtol=0,
                               atol=1e-9)
    assert np.array_equal(np.asarray(contact).ravel() > 0.5, expected["contact"])
    # Not a vacuous comparison: the sample has both outcomes.
    assert 0 < expected["contact"].sum() < 1000


def _boxes(n_boxes: int, frac: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo = np.array([BOX[k][0] for k in NAMES])
    hi = np.array([BOX[k][1] for k in NAMES])
    width = (hi - lo) * frac
    corner = lo + rng.uniform(0, 1, (n_boxes, len(NAMES))) * (hi - lo - width)
    return corner, corner + width


def _interval(model_name: str, lo: np.ndarray, hi: np.ndarray) -> dict[str, object]:
    model = MODELS[model_name]()
    # km/h → m/s is a rounded division: widen each bound by one ulp to keep the box sound.
    theta = {}
    for i, k in enumerate(NAMES):
        p = CASE.space[k]
        theta[k] = Interval(np.nextafter(p.to_si(lo[:, i]), -np.inf),
                            np.nextafter(p.to_si(hi[:, i]), np.inf))
    world = CASE.build(INTERVAL, DEFAULT, model, theta, None, 10.0, N_STEPS)
    measures, _ = run_world(world, Controller(model, DEFAULT, 10.0), DEFAULT, ops=INTERVAL,
                            like=theta["v_ego"])
    return measures


def _inside(lo: np.ndarray, hi: np.ndarray, per_box: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    u = rng.uniform(0, 1, (lo.shape[0], per_box, lo.shape[1]))
    return lo[:, None, :] + u * (hi - lo)[:, None, :]


@pytest.mark.parametrize("model_name", MODEL_NAMES)
def test_intervals_enclose_numeric_results(model_name: str) -> None:
    lo, hi = _boxes(100, 0.01, seed=5)
    result = _interval(model_name, lo, hi)
    rob, contact = result["robustness"], result["contact"]
    assert isinstance(rob, Interval) and isinstance(contact, BoolInterval)
    pts = _inside(lo, hi, 12, seed=6)  # 1,200 points
    numeric = _numeric(model_name, {k: pts[:, :, i].ravel() for i, k in enumerate(NAMES)})
    r = numeric["robustness"].reshape(lo.shape[0], -1)
    c = numeric["contact"].reshape(lo.shape[0], -1)
    assert np.all(r >= rob.lo[:, None]) and np.all(r <= rob.hi[:, None])
    assert np.all(np.where(c, contact.can_true[:, None], contact.can_false[:, None]))
    assert c.any() and (~c).any()


@pytest.mark.parametrize("model_name", RULE_BASED)
def test_point_interval_gives_the_numeric_value(model_name: str) -> None:
    display = _random_points(200, seed=8)
    lo = np.stack([display[k] for k in NAMES], axis=1)
    result = _interval(model_name, lo, lo)
    numeric = _numeric(model_name, display)
    rob = result["robustness"]
    assert np.all(rob.lo <= numeric["robustness"]) and np.all(numeric["robustness"] <= rob.hi)
    # Tight up to rounding (a handful of ulps widened outward each step) ...
    assert np.median(rob.hi - rob.lo) < 1e-9
    decided = ~result["contact"].undecided
    # ... and the crash verdict decided, except on exact float ties.
    assert decided.mean() > 0.98
    assert np.array_equal(result["contact"].can_true[decided], numeric["contact"][decided])


@pytest.mark.parametrize("model_name", RULE_BASED)
def test_enclosure_is_useful_on_small_boxes(model_name: str) -> None:
    """Boxes 0.1% of each range wide: median of enclosure width / sampled range <= 3."""
    lo, hi = _boxes(200, 0.001, seed=9)
    rob = _interval(model_name, lo, hi)["robustness"]
    pts = _inside(lo, hi, 20, seed=10)
    numeric = _numeric(model_name, {k: pts[:, :, i].ravel() for i, k in enumerate(NAMES)})
    r = numeric["robustness"].reshape(lo.shape[0], -1)
    sampled = r.max(axis=1) - r.min(axis=1)
    moving = sampled > 1e-9  # boxes where the minimum gap varies at all
    ratio = (rob.hi - rob.lo)[moving] / sampled[moving]
    assert moving.sum() > 100
    assert np.median(ratio) <= 3.0, np.median(ratio)


def test_idm_point_interval_encloses_but_widens() -> None:
    """The documented limitation: sound, and exact at first, but a feedback law widens."""
    display = _random_points(100, seed=12)
    lo = np.stack([display[k] for k in NAMES], axis=1)
    rob = _interval("IDM", lo, lo)["robustness"]
    numeric = _numeric("IDM", display)["robustness"]
    assert np.all(rob.lo <= numeric) and np.all(numeric <= rob.hi)
    assert np.median(rob.hi - rob.lo) < 1e-6


TRAFFIC = CASES["cut_in_traffic"]
TRAFFIC_NAMES = TRAFFIC.space.names
TRAFFIC_BOX = TRAFFIC.boxes["default"]


@pytest.mark.parametrize("model_name", ["RBA", "TTC_rule"])
def test_lane_change_world_under_all_backends(model_name: str) -> None:
    """Adjacent traffic and the ego's lane change (RBA) under CasADi and intervals."""
    model = MODELS[model_name]()
    rng = np.random.default_rng(21)
    n = 1000
    display = {k: rng.uniform(*TRAFFIC_BOX[k], n) for k in TRAFFIC_NAMES}
    si = TRAFFIC.space.to_si(display)
    world = TRAFFIC.build(NUMPY, DEFAULT, model, si, None, 10.0, N_STEPS)
    numeric, _ = run_world(world, Controller(model, DEFAULT, 10.0), DEFAULT)
    x = casadi.SX.sym("theta", len(TRAFFIC_NAMES))
    theta = {k: x[i] for i, k in enumerate(TRAFFIC_NAMES)}
    sym_world = TRAFFIC.build(CASADI, DEFAULT, model, theta, None, 10.0, N_STEPS)
    measures, _ = run_world(sym_world, Controller(model, DEFAULT, 10.0), DEFAULT, ops=CASADI,
                            like=x[0])
    f = casadi.Function("traffic", [x], [measures["robustness"], measures["contact"]])
    rob, contact = f.map(n)(np.stack([si[k] for k in TRAFFIC_NAMES]))
    np.testing.assert_allclose(np.asarray(rob).ravel(), numeric["robustness"], atol=1e-9)
    assert np.array_equal(np.asarray(contact).ravel() > 0.5, numeric["contact"])
    if model_name == "RBA":
        assert 0 < numeric["lane_change"].sum() < n
    # Intervals: 100 boxes of 1% of the ranges, 10 points in each.
    lo = np.array([TRAFFIC_BOX[k][0] for k in TRAFFIC_NAMES])
    hi = np.array([TRAFFIC_BOX[k][1] for k in TRAFFIC_NAMES])
    width = (hi - lo) * 0.01
    corner = lo + rng.uniform(0, 1, (100, len(lo))) * (hi - lo - width)
    box = {k: Interval(np.nextafter(TRAFFIC.space[k].to_si(corner[:, i]), -np.inf),
                       np.nextafter(TRAFFIC.space[k].to_si(corner[:, i] + width[i]), np.inf))
           for i, k in enumerate(TRAFFIC_NAMES)}
    iv_world = TRAFFIC.build(INTERVAL, DEFAULT, model, box, None, 10.0, N_STEPS)
    enclosed, _ = run_world(iv_world, Controller(model, DEFAULT, 10.0), DEFAULT, ops=INTERVAL,
                            like=box["v_ego"])
    pts = corner[:, None, :] + rng.uniform(0, 1, (100, 10, len(lo))) * width
    inside = {k: pts[:, :, i].ravel() for i, k in enumerate(TRAFFIC_NAMES)}
    w2 = TRAFFIC.build(NUMPY, DEFAULT, model, TRAFFIC.space.to_si(inside), None, 10.0, N_STEPS)
    num2, _ = run_world(w2, Controller(model, DEFAULT, 10.0), DEFAULT)
    r = num2["robustness"].reshape(100, 10)
    c = num2["contact"].reshape(100, 10)
    iv_rob, iv_contact = enclosed["robustness"], enclosed["contact"]
    assert np.all(r >= iv_rob.lo[:, None]) and np.all(r <= iv_rob.hi[:, None])
    assert np.all(np.where(c, iv_contact.can_true[:, None], iv_contact.can_false[:, None]))
