"""The causal limit over a scenario family (mpc.causal_limit) against hand-worked truth."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from cases import CASES
from cases.cut_in import LATERAL_ACCEL
from models.base import VehicleShape
from models.ops import NUMPY, Ops
from models.profile import DEFAULT
from models.world import ScriptedVehicle
from mpc.causal_limit import _samples, family_limit, same_start_family, shared_steps
from mpc.oracle import oracle
from verify.registry import MODELS


def _cut_in(pts: dict[str, np.ndarray]) -> Any:
    c = CASES["cut_in"]
    return c.build(NUMPY, DEFAULT, MODELS["RSS"](), c.space.to_si(pts), None, 10.0, 360)


def test_one_scenario_is_saved_iff_the_oracle_finds_it_avoidable() -> None:
    rng = np.random.default_rng(11)
    checked = 0
    while checked < 12:
        pts = {"v_ego": rng.choice([90.0, 110.0, 130.0], 1), "v_cut": rng.choice([10.0, 40.0], 1),
               "dx0": rng.uniform(1, 60, 1), "v_lat": rng.uniform(0.3, 1.7, 1)}
        world = _cut_in(pts)
        margin = float(oracle(world).margin[0])
        # Away from the 1 cm tolerance and the LP's 9.5 mm discretisation.
        if not (0.05 < abs(margin) < 3.0):
            continue
        assert (family_limit(world).saved == 1) == (margin > 0)
        checked += 1


def test_controls_are_shared_until_the_lateral_speed_stops_growing() -> None:
    point = {"v_ego": 130.0, "v_cut": 10.0, "dx0": 50.0, "v_lat": 1.0}
    world, v_lat = same_start_family(CASES["cut_in"], point, "v_lat", np.array([0.6, 1.5]),
                                     "dx0")
    assert list(v_lat) == [0.6, 1.0, 1.5]
    # One start: the same initial gap (dx0, the gap at the lane crossing, adjusted) and speeds.
    gap0 = np.asarray(world.others[0].front(NUMPY, 0.0))
    np.testing.assert_allclose(gap0, gap0[0], rtol=0, atol=1e-9)
    own = float(np.asarray(_cut_in({k: np.array([v]) for k, v in point.items()})
                           .others[0].front(NUMPY, 0.0)).reshape(-1)[0])
    assert abs(gap0[0] - own) < 1e-9
    shared = shared_steps(*_samples(world))
    # The cut-in's lateral speed grows at 1.5 m/s² from rest: v_lat = 0.6 and 1.0 look the
    # same up to t = 0.4 s (sample 4, where 0.6 is reached), 1.0 and 1.5 up to 0.667 s.
    saturation = v_lat / LATERAL_ACCEL
    expected_first_difference = np.floor(saturation / 0.1 + 1e-9).astype(int) + 1
    assert list(expected_first_difference) == [5, 7, 11]
    assert shared[0, 1] == shared[0, 2] == 5 and shared[1, 2] == 7
    assert shared[0, 0] == world.n_steps + 1
    result = family_limit(world)
    for r in range(3):
        for s in range(r + 1, 3):
            k = int(min(shared[r, s], result.accel.shape[1]))
            np.testing.assert_allclose(result.accel[r, :k], result.accel[s, :k], atol=1e-6)


def _fork(follower: np.ndarray) -> Any:
    """A car in the next lane, stopped 30 m ahead of an ego at 20 m/s, moves into the ego's
    lane at t = 1 s — or (``follower``) a car at 20 m/s appears in the ego's lane at t = 1 s
    with its front 1.4 m behind the ego's rear.  Behind the stopped car, only braking from
    t = 0 stops the ego in time; ahead of the follower, the ego may not lose more than 1.4 m
    to its plan.  Up to t = 1 s the two look the same."""
    n = follower.size

    def front(ops: Ops, t: float) -> Any:
        return np.where((t >= 1.0 - 1e-9) & follower, -(2 * 4.3) - 1.4, 30.0 - 20.0 * t)

    def lateral(ops: Ops, t: float) -> Any:
        return np.full(n, 3.5 if t < 1.0 - 1e-9 else 0.0)

    car = ScriptedVehicle(front=front, speed=lambda ops, t: np.zeros(n), lateral=lateral,
                          lateral_speed=lambda ops, t: np.zeros(n))
    return SimpleNamespace(ego_speed0=np.full(n, 20.0), plan_speed=np.full(n, 20.0), freq=10.0,
                           n_steps=40, others=[car], ego_shape=VehicleShape(), escape_lanes=())


def test_a_fork_in_the_future_costs_one_of_two_scenarios() -> None:
    stop_short, stay_ahead = _fork(np.array([False])), _fork(np.array([True]))
    # Each alone is avoidable (by the oracle and by the family bound)...
    assert oracle(stop_short).margin[0] > 1.0 and oracle(stay_ahead).margin[0] > 1.0
    assert family_limit(stop_short).saved == 1 and family_limit(stay_ahead).saved == 1
    # ...but they look the same for the first second, and need opposite controls in it.
    both = family_limit(_fork(np.array([False, True])))
    assert both.scenarios == 2 and both.saved == 1 and both.forced_collisions == 1
    # Told apart from the start (initial gaps 1 mm apart), both are saved.
    apart = _fork(np.array([False, True]))
    car = apart.others[0]
    apart.others[0] = ScriptedVehicle(
        front=lambda ops, t: car.front(ops, t) + np.array([0.0, 1e-3]), speed=car.speed,
        lateral=car.lateral, lateral_speed=car.lateral_speed)
    assert family_limit(apart).saved == 2
