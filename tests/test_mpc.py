"""The MPC planner (mpc.planner, mpc.qp) and the avoidability oracle (mpc.oracle): the cached
OSQP solve against a fresh cvxpy solve, closed forms against fine integration, the oracle's
fast path against its LP and against a hand-worked case, and the planner's behaviour."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from cases import CASES
from models import kinematics
from models.base import GRAVITY, LANE_WIDTH, EgoObs, TargetObs, VehicleShape
from models.ops import NUMPY
from models.profile import DEFAULT
from mpc.options import Option, later_rungs, least_slack
from mpc.oracle import OracleParams, lp_margin, oracle
from mpc.params import MPCParams
from mpc.planner import MPC
from mpc.prediction import predict
from mpc.qp import (
    FEASIBILITY_WEIGHT,
    ROWS,
    CachedQP,
    Prediction,
    extremal,
    matrices,
    row_values,
)
from mpc.reference import solve_reference
from verify.api import simulate
from verify.registry import MODELS

P = MPCParams()


def _world(case: str, pts: dict[str, np.ndarray], horizon: float) -> object:
    c = CASES[case]
    return c.build(NUMPY, DEFAULT, MODELS["RSS"](), c.space.to_si(pts), None, 10.0,
                   round(horizon * 10))


def _random_rows(rng: np.random.Generator, vehicles: int, speed: float,
                 feasible: bool) -> np.ndarray:
    """Gap-row bounds of random vehicles (ahead of the ego, or behind it), over a random
    stretch of the horizon; ``feasible``: loose enough for full braking to keep them."""
    t = np.asarray(P.times())
    lower = np.full((vehicles, P.steps, ROWS), -np.inf)
    for i in range(vehicles):
        first, last = sorted(rng.integers(0, P.steps, 2))
        on = (np.arange(P.steps) >= first) & (np.arange(P.steps) <= last)
        v_i = rng.uniform(0, 40)
        if i == 0 or rng.random() < 0.5:  # ahead: gap = g + v_i t − x
            g = rng.uniform(5, 80) + (speed * speed / (2 * P.max_decel) if feasible else 0)
            lower[i, on, 0] = (P.d_min - g - v_i * t - P.ttc * v_i)[on]
            lower[i, on, 1] = lower[i, on, 0]
            lower[i, on, 2] = (P.d_min - g - v_i * t)[on]
        else:  # behind: rear gap = r + x − v_i t
            r = rng.uniform(5, 60)
            lower[i, on, 3] = (P.d_min + P.ttc * v_i - r + v_i * t)[on]
            lower[i, on, 4] = (P.d_min - r + v_i * t)[on]
    return lower.reshape(-1)


@pytest.mark.parametrize("feasibility", [False, True])
def test_cached_osqp_equals_fresh_cvxpy(feasibility: bool) -> None:
    # One cached, warm-started OSQP problem updated from state to state, against cvxpy /
    # Clarabel solving every state from scratch.
    rng = np.random.default_rng(3 if feasibility else 4)
    vehicles = 2
    qp = CachedQP(P, vehicles)
    warm = None
    checked = unpolished = 0
    for i in range(40):
        speed = rng.uniform(5, 40)
        # (every other state with one speed reference per step, as behind a braking car)
        ref = rng.uniform(5, 40, P.steps if i % 2 else None)
        pred = Prediction(speed=speed, accel=rng.uniform(-3, 2), speed_ref=ref,
                          lower=_random_rows(rng, vehicles, speed, feasible=not feasibility))
        slack_max = np.inf if feasibility else 0.05
        res = qp.solve(pred, warm, slack_max=slack_max, feasibility=feasibility)
        if res.info.status != "solved":
            continue
        warm = (res.x, res.y)
        ref = solve_reference(P, vehicles, pred, slack_max=slack_max, feasibility=feasibility)
        lay = qp.layout
        assert res.info.obj_val == pytest.approx(ref.objective, rel=2e-3, abs=2e-2)
        # (2 cm where the planner decides, near 0; 0.1 % of a margin of tens of metres)
        assert res.x[lay.s] == pytest.approx(ref.slack, abs=2e-2, rel=1e-3)
        polished = res.info.status_polish == 1
        unpolished += not polished
        if not feasibility:
            # (the feasibility QP's plan is pinned down only by its faint comfort terms, within
            # OSQP's tolerance it is not unique: there, the value and the slack are compared)
            if polished:  # an exact active-set solve: the first jerk itself agrees
                assert res.x[lay.u(0)] == pytest.approx(ref.jerk0, abs=0.5)
            # (the coarse tail is weakly determined by the cost: looser than the first steps)
            speeds = res.x[lay.v(0): lay.v(lay.steps) + 1]
            # (unpolished: ADMM's eps = 1e-4 on an objective of ~10⁴ leaves a few cm/s)
            np.testing.assert_allclose(speeds[:11], ref.speeds[:11],
                                       atol=2e-2 if polished else 5e-2)
            np.testing.assert_allclose(speeds, ref.speeds, atol=0.1)
        checked += 1
    assert checked >= 30
    if not feasibility:  # the comfort QP's polish, an exact active-set solve, mostly succeeds
        assert unpolished <= 3


def test_extremal_motion_matches_fine_integration() -> None:
    rng = np.random.default_rng(5)
    n = 200
    speed = rng.uniform(0, 45, n)
    accel = rng.uniform(-7, 3, n)
    h = np.asarray(P.step_lengths())
    for sign in (-1.0, 1.0):
        ext = extremal(P, speed, accel, sign, 0.1)
        for i in range(0, n, 7):
            if sign > 0 and speed[i] - min(accel[i], 0) ** 2 / (2 * P.max_jerk) < 0:
                continue  # stops before the acceleration turns: approximated (see extremal)
            # The acceleration reached at the end of each step held over it (as the world
            # holds a command), 400 sub-steps per step.
            x, v = 0.0, speed[i]
            xs, vs = [0.0], [v]
            for k in range(P.steps):
                for _ in range(400):
                    tau = h[k] / 400
                    nv = min(max(v + ext.a[i, k + 1] * tau, 0.0), P.max_speed)
                    x += (v + nv) / 2 * tau
                    v = nv
                xs.append(x)
                vs.append(v)
            np.testing.assert_allclose(ext.x[i], xs, atol=2e-3)
            np.testing.assert_allclose(ext.v[i], vs, atol=1e-6)
        # The jerk bound and the limits hold; the first control step moves toward the limit.
        assert np.all(np.abs(np.diff(ext.a, axis=1)) <= P.max_jerk * h + 1e-9)
        assert np.all(ext.a >= -P.max_decel - 1e-12) and np.all(ext.a <= P.max_accel + 1e-12)
        assert np.all(np.abs(ext.first_accel - accel) <= P.max_jerk * 0.1 + 1e-12)
        # Its first step is the world's step under the command it applies (one dynamics
        # model for planner and simulator).
        # (not where full acceleration starts from a stop inside the step: approximated)
        same = (sign < 0) | (speed + ext.first_accel * 0.1 > 0)
        moved = kinematics.displacement(NUMPY, speed, ext.first_accel, 0.1)
        reached = kinematics.next_speed(NUMPY, speed, ext.first_accel, 0.1)
        assert same.sum() > n * 0.9
        np.testing.assert_allclose(ext.x[same, 1], moved[same], rtol=0, atol=1e-9)
        np.testing.assert_allclose(ext.v[same, 1], reached[same], rtol=0, atol=1e-9)


def test_closed_form_least_slack_equals_the_feasibility_qp() -> None:
    # One-sided rows: full braking (or full acceleration) attains the least slack.
    rng = np.random.default_rng(6)
    qp = CachedQP(P, 1)
    hessian, gap_matrix = matrices(P, qp.layout)[:2]
    compared = solved = 0
    for _trial in range(400):
        # Neither a stop nor v_max inside the 5 s horizon (where the closed form ends the
        # motion with an instant jerk the QP does not have): both models coincide.
        speed = rng.uniform(40, 50)
        accel = rng.uniform(-3, 2)
        lower = _random_rows(rng, 1, speed, feasible=False).reshape(1, 1, P.steps, ROWS)
        if _trial % 2:  # the same vehicle, to be kept behind the ego instead
            t = np.asarray(P.times())
            on = np.isfinite(lower[0, 0, :, 0])
            lower[0, 0, :, :3] = -np.inf
            lower[0, 0, on, 3] = (P.d_min + P.ttc * 30 - 10 + 30 * t)[on]
            lower[0, 0, on, 4] = (P.d_min - 10 + 30 * t)[on]
        brake = row_values(P, extremal(P, np.array([speed]), np.array([accel]), -1, 0.1))
        fast = row_values(P, extremal(P, np.array([speed]), np.array([accel]), +1, 0.1))
        least, exact, brake_side = least_slack(lower, brake, fast, P.slack_tolerance)
        assert exact[0]
        pred = Prediction(speed=speed, accel=accel, speed_ref=speed, lower=lower.reshape(-1))
        res = qp.solve(pred, None, feasibility=True)

        def feasibility_objective(z: np.ndarray, pred: Prediction = pred) -> float:
            q, _, _ = qp.vectors(pred)
            q = FEASIBILITY_WEIGHT * q
            q[qp.layout.s] = 1.0
            return float(0.5 * z @ (FEASIBILITY_WEIGHT * (hessian @ z)) + q @ z)

        if res.info.status != "solved":  # counted below: most solves must succeed
            continue
        solved += 1
        expected = float(least[0])
        if abs(expected) < 5:  # where the planner's decisions are made
            # The closed form is the exact least slack: the QP cannot beat it by more than
            # it violates its own rows (OSQP's eps on rows of ~100 m: cm).  Its faint comfort
            # terms (min s + ε·comfort) may keep it above (hence the planner's hard-row check
            # near 0, mpc.planner), but only where that buys comfort: its objective is no
            # worse than the closed-form plan's, which is feasible for it.
            found = float(res.x[qp.layout.s])
            _, lo, hi = qp.vectors(pred)
            lo[qp.layout.slack_row] = -np.inf  # (the feasibility QP's own slack bounds)
            ax = gap_matrix @ res.x
            violation = max(0.0, float(np.max(np.maximum(lo - ax, ax - hi))))
            assert violation < 0.05
            assert found >= expected - 1e-3 - violation
            ext = extremal(P, np.array([speed]), np.array([accel]),
                           -1.0 if bool(brake_side[0]) else 1.0, 0.1)
            lay = qp.layout
            plan = np.zeros(lay.n)
            plan[lay.x(0): lay.x(lay.steps) + 1] = ext.x[0]
            plan[lay.v(0): lay.v(lay.steps) + 1] = ext.v[0]
            plan[lay.a(0): lay.a(lay.steps) + 1] = ext.a[0]
            plan[lay.u(0): lay.u(lay.steps - 1) + 1] = np.diff(ext.a[0]) / np.asarray(
                P.step_lengths())
            plan[lay.s] = expected
            headway = lower[0, 0, :, 1] - row_values(P, ext)[0, :, 1]
            plan[lay.h] = max(0.0, float(np.max(headway)))
            assert feasibility_objective(res.x) <= feasibility_objective(plan) + 1e-2
            compared += 1
    assert compared >= 20 and solved >= 360


def test_oracle_fast_path_agrees_with_the_lp() -> None:
    # >= 1,000 random cut-ins: behind (full braking) and ahead (full acceleration), each
    # against the LP over piecewise-constant accelerations.
    rng = np.random.default_rng(7)
    n = 1000
    box = {"v_ego": (20, 130), "v_cut": (10, 100), "dx0": (1, 80), "v_lat": (0.3, 1.7)}
    pts = {k: rng.uniform(*b, n) for k, b in box.items()}
    world = _world("cut_in", pts, horizon=8.0)
    fast = oracle(world)
    lp = np.array([max(lp_margin(world, i, sides=[0]), lp_margin(world, i, sides=[1]))
                   for i in range(n)])
    both = np.isfinite(lp) & np.isfinite(fast.margin)
    assert np.array_equal(np.isfinite(lp), np.isfinite(fast.margin))
    assert both.sum() >= 900
    # The LP cannot stop inside a sampling step as the simulator does: within 2 cm.
    np.testing.assert_allclose(lp[both], fast.margin[both], atol=0.02)
    # Both verdicts present, and they agree wherever the margin is not within that 2 cm.
    clear = np.abs(fast.margin) > 0.02
    assert np.array_equal((lp >= 0)[clear], fast.avoidable[clear])
    assert 50 < fast.avoidable.sum() < n


def _hand_braking_margin(v_ego: float, v_cut: float, dx0: float, v_lat: float,
                         blind_steps: int = 0) -> float:
    """The cut-in's minimum gap under full braking (0.774 g, 50 m/s³) from t = 0, worked
    by hand: overlap once the cut-in's side passes the ego's (lateral gap 1.6 m, 1.5 m/s² up
    to v_lat), gaps at the 10 Hz samples."""
    v_e, v_c = v_ego / 3.6, v_cut / 3.6
    ramp = v_lat / 1.5
    travelled = lambda t: 0.75 * min(t, ramp) ** 2 + v_lat * max(t - ramp, 0.0)  # noqa: E731
    gap = dx0 + (v_e - v_c) * ramp  # dx0 is the gap at the end of the ramp
    v, a = v_e, 0.0
    best = np.inf
    for k in range(0, 400):
        t = k / 10
        if travelled(t) > 1.6:  # overlapping: the cut-in stays in the lane from then on
            best = min(best, gap)
        if k >= blind_steps:
            a = max(a - 5.0, -0.774 * GRAVITY)
        stop = v + a * 0.1 < 0
        moved = v * v / (-2 * a) if stop else v * 0.1 + a * 0.005
        v = 0.0 if stop else v + a * 0.1
        gap += v_c * 0.1 - moved
    return best


@pytest.mark.parametrize("scenario", [(100.0, 40.0, 5.0, 1.5), (130.0, 10.0, 60.0, 1.0),
                                      (60.0, 50.0, 2.0, 0.5)])
def test_oracle_braking_margin_hand_worked(scenario: tuple[float, float, float, float]
                                           ) -> None:
    pts = {k: np.array([v]) for k, v in zip(("v_ego", "v_cut", "dx0", "v_lat"), scenario)}
    world = _world("cut_in", pts, horizon=40.0)
    res = oracle(world)
    expected = _hand_braking_margin(*scenario)
    # The oracle's margin is the better of braking (this) and passing ahead.
    assert res.margin[0] >= expected - 1e-9
    if res.side[0] == 0:
        assert res.margin[0] == pytest.approx(expected, abs=1e-9)
    blind = oracle(world, OracleParams(blind_time=0.1))
    if blind.side[0] == 0:
        assert blind.margin[0] == pytest.approx(_hand_braking_margin(*scenario, 1), abs=1e-9)


def test_causal_oracle_never_beats_the_physical_limit() -> None:
    for case, grid in (("cut_in", "jrc-low"), ("cut_in_traffic", "rear-approach")):
        c = CASES[case]
        pts = {k: v[::3] for k, v in c.grids[grid].points().items()}
        world = _world(case, pts, horizon=c.horizon)
        instant = oracle(world)
        late = oracle(world, OracleParams(blind_time=0.1))
        finite = np.isfinite(instant.margin)
        assert np.all(late.margin[finite] <= instant.margin[finite] + 1e-9)
        assert np.all(instant.keep_margin <= instant.margin + 1e-12)
        # a stronger brake only helps
        strong = oracle(world, OracleParams(max_decel=1.0 * GRAVITY))
        assert np.all(strong.margin[finite] >= instant.margin[finite] - 1e-9)


def _scenarios(case: str, grid: str, keep: np.ndarray) -> dict[str, np.ndarray]:
    pts = CASES[case].grids[grid].points()
    return {k: v[keep] for k, v in pts.items()}


def test_mpc_changes_lane_where_braking_alone_cannot_avoid() -> None:
    # cut_in_traffic, free escape lane: where the oracle says braking (or passing in the
    # lane) cannot avoid the crash but a lane change can, the MPC changes lane and avoids it.
    c = CASES["cut_in_traffic"]
    pts = c.grids["free"].points()
    res = oracle(_world("cut_in_traffic", pts, horizon=c.horizon))
    need = np.flatnonzero((res.keep_margin < 0) & (res.margin >= 0.5))
    assert len(need) >= 5
    out = simulate("cut_in_traffic", "MPC", {k: v[need] for k, v in pts.items()}).measures
    assert out["lane_change"].all()
    assert not out["contact"].any()


def test_mpc_never_changes_lane_into_a_vehicle_from_behind() -> None:
    c = CASES["cut_in_traffic"]
    pts = c.grids["rear-approach"].points()
    # Every 30th scenario (78 closed loops, about 20 s): the suite's time budget; about 50 of
    # them change lanes, every one of which must end without a lane-change crash.
    sub = np.arange(0, len(pts["v_ego"]), 30)
    out = simulate("cut_in_traffic", "MPC", {k: v[sub] for k, v in pts.items()}).measures
    assert out["lane_change"].sum() > 40  # it does change lanes here, when that is safe
    assert not out["lane_change_crash"].any()


def test_mpc_lets_a_faster_car_pass_and_changes_lane_behind_it() -> None:
    # cut_in_traffic, a vehicle approaching from behind in the escape lane (150 or 160 km/h):
    # where neither braking in the lane nor a lane change at once keeps 0.5 m but a later lane
    # change does (the oracle's lane change starts 1.1-1.5 s later), the MPC brakes, lets it
    # pass and changes lane behind it.  A planner of lane changes started at once only
    # crashes in all of them.
    c = CASES["cut_in_traffic"]
    pts = c.grids["rear-approach"].points()
    world = _world("cut_in_traffic", pts, horizon=c.horizon)
    best, at_once = oracle(world), oracle(world, OracleParams(lane_change_latest=0.0))
    need = np.flatnonzero((best.keep_margin < 0.5) & (at_once.margin < 0.5)
                          & (best.margin >= 0.5))
    assert len(need) >= 10
    assert np.all(best.lane_change_time[need] > 0.5)
    mpc = MPC()
    out = simulate("cut_in_traffic", mpc, {k: v[need] for k, v in pts.items()}).measures
    assert not out["contact"].any()
    assert out["lane_change"].all() and not out["lane_change_crash"].any()
    assert np.all(out["lane_change_time"] > 0.0)  # it waited
    assert mpc.telemetry.delayed > 0


def test_a_lane_change_ahead_of_a_slow_car_is_not_blocked_by_a_car_ahead_in_the_own_lane(
        ) -> None:
    # The ego at 30 m/s, a 12 m/s car 20 m ahead in the escape lane: a lane change behind it
    # cannot keep the margins, one that passes it first can.  A slower car far ahead in the
    # ego's own lane (22 m/s, 70 m) must not block it: the ego overlaps that car until it has
    # left its lane, so it stays behind it.  (Rows to pass every slower car ahead would make
    # every such lane change infeasible.)
    shape = VehicleShape()

    def car(gap: float, speed: float, lateral: float) -> TargetObs:
        return TargetObs(gap=gap, centre_distance=gap + shape.length, lon_sep=gap,
                         lat_gap=abs(lateral) - shape.width, speed=speed, lat_speed_toward=0.0,
                         ego_ahead=False, lateral=lateral, visible=True, shape=shape)

    mpc = MPC()
    p = mpc.params
    ego = EgoObs(speed=np.array([30.0]), accel=0.0, speed_error=0.0, shape=shape,
                 plan_speed=30.0, escape_lanes=(-1,), changing_lane=False,
                 lane_change_elapsed=-1.0)
    brake = row_values(p, extremal(p, np.array([30.0]), np.array([0.0]), -1.0, 0.1))
    accel = row_values(p, extremal(p, np.array([30.0]), np.array([0.0]), 1.0, 0.1))
    slow = car(20.0, 12.0, -LANE_WIDTH)
    for targets in ([slow], [car(70.0, 22.0, 0.0), slow]):
        rates = np.zeros((1, len(targets)))
        times = np.asarray(p.times())
        later = later_rungs(p, times, ego, targets, -1, rates, rates, brake, accel,
                            predict(p, times, ego, targets, 1, rates, rates))
        least = {passing: min(float(later(k).slack[Option.LATER].value[0])
                              for k, (_, ps) in enumerate(p.later_lane_changes)
                              if ps == passing) for passing in (False, True)}
        assert least[False] > p.slack_tolerance  # behind the slow car: no
        assert least[True] < -5.0  # passing it first: yes, with metres to spare


def test_mpc_passes_a_slow_car_in_the_escape_lane_and_moves_over_in_front_of_it() -> None:
    # cut_in_traffic, a 10 km/h cut-in and a 40-50 km/h car 20-35 m ahead in the escape lane,
    # the ego at 110 or 130 km/h: braking cannot keep 0.5 m, nor can a lane change behind the
    # slow car; the oracle (one step late, too) passes both and changes lane in front of the
    # slow car.  So must the MPC.  Without that lane change (lane_change_ahead=False) it
    # crashes in most of them (the last assertion).
    names = ("v_ego", "v_cut", "dx0", "v_lat", "dx_adj", "v_adj", "a_brake", "t_brake")
    grid = list(itertools.product((110.0, 130.0), (10.0,), (15.0, 25.0), (1.5, 2.0),
                                  (20.0, 35.0), (40.0, 50.0), (0.0,), (0.0,)))
    pts = {k: np.array([g[i] for g in grid]) for i, k in enumerate(names)}
    world = _world("cut_in_traffic", pts, horizon=CASES["cut_in_traffic"].horizon)
    best, late = oracle(world), oracle(world, OracleParams(blind_time=0.1))
    ahead_of_it = (best.side & 2) > 0  # bit 1: the escape-lane car, passed
    need = np.flatnonzero((best.keep_margin < 0.5) & (late.margin >= 0.5) & ahead_of_it
                          & (best.option == 1))
    assert len(need) >= 15
    sub = {k: v[need] for k, v in pts.items()}
    mpc = MPC()
    out = simulate("cut_in_traffic", mpc, sub).measures
    assert not out["contact"].any()
    assert out["lane_change"].all() and not out["lane_change_crash"].any()
    assert mpc.telemetry.delayed > 0
    behind_only = MPC(params=dataclasses.replace(MPCParams(), lane_change_ahead=False))
    assert simulate("cut_in_traffic", behind_only, sub).measures["contact"].sum() > len(need) / 2


def test_mpc_does_not_pass_a_cut_in_on_sampled_rows_where_a_lane_change_is_safe() -> None:
    # An avoidable cut_in_traffic scenario: a cut-in 2.3 m ahead
    # of the ego at 129 km/h (lateral speed 1.9 m/s, braking at 9 m/s² from 1.22 s) and a
    # 41 km/h car 51 m ahead in the escape lane.  Passing the cut-in keeps the margins at the
    # 0.25 s samples and is cheaper than the lane change, which keeps them at the samples
    # around its overlaps too; but the cut-in's overlap begins between two samples: a graze
    # (pass_held_between_samples=False, the last assertion).  A
    # controller one step late escapes it with metres to spare.
    names = ("v_ego", "v_cut", "dx0", "v_lat", "dx_adj", "v_adj", "a_brake", "t_brake")
    pts = {k: np.full(3, v) for k, v in zip(names, (129.0, 0.0, 2.3, 1.9, 50.8, 40.9, 9.0,
                                                     1.22))}
    pts["v_cut"] = np.array([8.0, 11.6, 15.0])
    late = oracle(_world("cut_in_traffic", pts, horizon=CASES["cut_in_traffic"].horizon),
                  OracleParams(blind_time=0.1))
    assert np.all(late.margin > 5.0)
    out = simulate("cut_in_traffic", "MPC", pts).measures
    assert not out["contact"].any()
    assert out["lane_change"].all() and not out["lane_change_crash"].any()
    sampled = MPC(params=dataclasses.replace(MPCParams(), pass_held_between_samples=False))
    assert simulate("cut_in_traffic", sampled, pts).measures["contact"].all()


def test_mpc_hedge_keeps_passing_ahead_possible() -> None:
    # A slow cut-in (10 km/h) 37 m ahead of the ego at 110 km/h, lateral speed settling at
    # 0.8 m/s: only passing ahead avoids it (the oracle's margin is 11 m, 10.7 m for a
    # controller one step late).  While its lateral speed builds up, the cautious prediction
    # (up to 2 m/s) has every option collide: planning for that future alone brakes and
    # loses the speed passing needs; the hedge acts on the futures that can still be saved.
    pts = {"v_ego": np.array([110.0]), "v_cut": np.array([10.0]), "dx0": np.array([37.0]),
           "v_lat": np.array([0.8])}
    causal = oracle(_world("cut_in", pts, horizon=CASES["cut_in"].horizon),
                    OracleParams(blind_time=0.1))
    assert causal.margin[0] > 10.0
    hedged = MPC()
    assert not simulate("cut_in", hedged, pts).measures["contact"][0]
    assert hedged.telemetry.hedged > 0
    cautious = MPC(params=dataclasses.replace(MPCParams(), hedge_lateral_speeds=()))
    assert simulate("cut_in", cautious, pts).measures["contact"][0]


def test_mpc_avoids_the_slow_cut_ins_a_reactive_controller_avoids() -> None:
    # A 10 km/h cut-in ahead of the ego at 130 km/h: only passing ahead saves it, with 0.07 to
    # 0.55 m to spare for a controller that acts one step after the cut-in starts to move.
    # Each tests one way to lose it: braking on the 1.0 m/s future when the 0.8 m/s one can be
    # passed (57 m), a comfort plan where the mildest future has nothing to avoid (41 m),
    # and braking once alongside the cut-in, if it counts as in lane there (29 m).
    pts = {"v_ego": np.full(4, 130.0), "v_cut": np.full(4, 10.0),
           "dx0": np.array([29.0, 41.0, 47.0, 57.0]), "v_lat": np.array([1.2, 1.0, 0.9, 0.8])}
    late = oracle(_world("cut_in", pts, horizon=CASES["cut_in"].horizon),
                  OracleParams(blind_time=0.1))
    assert np.all(late.margin > 0.05)
    assert not simulate("cut_in", "MPC", pts).measures["contact"].any()


def test_mpc_lets_a_gentle_cut_in_in_without_harsh_braking() -> None:
    # A cut-in 40 m ahead, 10 km/h slower: the headway is restored gently.
    pts = {"v_ego": np.array([100.0]), "v_cut": np.array([90.0]), "dx0": np.array([40.0]),
           "v_lat": np.array([1.0])}
    out = simulate("cut_in", "MPC", pts).measures
    assert not out["contact"][0]
    assert out["max_deceleration"][0] < 2.0
    # d_min = 2 m is a hard margin once the cut-in is in lane.
    assert out["robustness"][0] > 2.0


def test_mpc_slows_early_for_a_drifting_cut_in_without_harsh_braking() -> None:
    # Slow cut-ins (10 km/h) drifting in at 0.1-0.7 m/s (jrc-low).  Braking 3.5-7.3 m/s² is
    # the optimum if the speed reference only comes down at the predicted entry (keep the
    # speed, then brake hard), or jumps to the follow speed at once; and closing in to d_min
    # leaves a QP with hard rows and a sliver of a feasible set, which OSQP can fail, and the
    # fallback brakes at 7.2 m/s² (30 km/h, 9 m).  So the reference comes down at
    # comfort_decel: no braking above 4 m/s² (the comparison's harsh threshold), and d_min
    # kept.
    pts = {"v_ego": np.array([60.0, 30.0, 20.0, 40.0, 60.0]), "v_cut": np.full(5, 10.0),
           "dx0": np.array([35.0, 9.0, 36.0, 13.0, 54.0]),
           "v_lat": np.array([0.5, 0.5, 0.1, 0.6, 0.7])}
    out = simulate("cut_in", "MPC", pts).measures
    assert np.all(out["max_deceleration"] < 4.0)
    assert np.all(out["robustness"] > MPCParams().d_min)


def test_mpc_follows_a_slower_car_at_the_headway_and_stops_behind_its_hard_braking() -> None:
    # A cut-in 40 m ahead at 70 km/h, at the lane centre after 3.8 s.  Steady following is
    # the headway row's equilibrium, gap = d_min + T_h v (the TTC term vanishes at equal
    # speeds): 2 + 0.5 s × 19.4 m/s = 11.7 m, not d_min = 2 m.
    # The second cut-in brakes at 9 m/s² from the lane centre on, harder than the ego can
    # (7.59 m/s²): predicted at constant speed it would be braked for too slowly and hit.
    p = MPCParams()
    pts = {"v_ego": np.array([100.0, 100.0]), "v_cut": np.array([70.0, 70.0]),
           "dx0": np.array([40.0, 40.0]), "v_lat": np.array([1.0, 1.0]),
           "a_brake": np.array([0.0, 9.0]), "t_brake": np.array([0.0, 5.0])}
    res = simulate("cut_in_brake", "MPC", pts, trace=True)
    assert not res.measures["contact"].any()
    time = np.asarray(res.trace.time)
    gap = np.asarray(res.trace.series["gap0"])
    v_cut = 70.0 / 3.6
    steady = p.d_min + p.time_headway * v_cut
    # (the close-up law's time constant is 1 / close_up_rate = 4 s: settled after 30 s)
    assert gap[0, -1] == pytest.approx(steady, abs=0.3)
    assert abs(np.asarray(res.trace.series["ego_v"])[0, -1] - v_cut) < 0.05
    assert np.all(gap[0, time > 10.0] > steady - 0.3)


def test_mpc_does_not_change_lane_only_to_keep_its_speed() -> None:
    # A cut-in 25 m ahead, 20 km/h slower, the escape lane free: braking gently behind it
    # keeps every margin, so the lane change (which passes it on the right) is not worth its
    # cost.  Compared against its own ACC reference (the cut-in's speed), keeping the lane
    # would look costly and the planner would change lane here.
    pts = {"v_ego": np.array([90.0]), "v_cut": np.array([70.0]), "dx0": np.array([25.0]),
           "v_lat": np.array([0.5]), "dx_adj": np.array([-250.0]), "v_adj": np.array([60.0])}
    out = simulate("cut_in_traffic", "MPC", pts).measures
    assert not out["contact"][0] and not out["lane_change"][0]
    assert out["max_deceleration"][0] < 4.0


def test_mpc_failed_solves_fall_back_to_maximum_braking() -> None:
    # An iteration limit of 1 makes every QP fail: the named fallback (full braking) acts and
    # is counted.
    model = MPC(params=dataclasses.replace(MPCParams(), max_iter=1, polish=False))
    pts = {"v_ego": np.array([100.0]), "v_cut": np.array([60.0]), "dx0": np.array([30.0]),
           "v_lat": np.array([1.0])}
    out = simulate("cut_in", model, pts, horizon=5.0).measures
    tel = model.telemetry
    assert tel.fallbacks > 0 and tel.failed_solves >= tel.fallbacks
    assert out["max_deceleration"][0] == pytest.approx(0.774 * GRAVITY)


def test_sweep_counts_crashes_in_avoidable_scenarios() -> None:
    from verify.api import sweep

    pts = CASES["cut_in"].grids["jrc-high"].points()
    sub = {k: v[::20] for k, v in pts.items()}
    res = sweep("cut_in", sub, ["RSS", "RBA"])
    margin = oracle(_world("cut_in", sub, horizon=CASES["cut_in"].horizon)).margin
    for name in ("RSS", "RBA"):
        m, s = res.measures[name], res.summary[name]
        np.testing.assert_array_equal(m["oracle_margin"], margin)
        assert s["avoidable_crashes"] == int(np.sum(m["contact"] & (margin >= 0)))
        assert s["avoidable_crashes_margin_0_5"] <= s["avoidable_crashes"] <= s["crashes"]
        assert np.all(m["oracle_margin_causal"] <= margin + 1e-9)
    # RBA reacts late to cut-ins the oracle avoids: some of its crashes were avoidable.
    assert res.summary["RBA"]["avoidable_crashes"] > 0
