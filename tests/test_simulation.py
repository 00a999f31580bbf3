"""Physical behaviour of the simulator and its measures against closed forms."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cases import CASES
from cases.cut_in import JRC_LAT_SPEEDS, LATERAL_ACCEL, _reference_lateral
from models import kinematics
from models.controller import Command
from models.ops import NUMPY
from models.profile import DEFAULT as DEFAULT_PROFILE
from verify.api import simulate
from verify.registry import MODELS, REFERENCE_MODELS


def test_exact_kinematics() -> None:
    # No stop within the step: v dt + a dt² / 2.
    assert kinematics.displacement(NUMPY, np.array([10.0]), np.array([-5.0]), 0.1)[0] == \
        pytest.approx(0.975)
    # Stops within the step: the exact stopping distance v² / (2 |a|), speed 0, no creep.
    assert kinematics.displacement(NUMPY, np.array([0.2]), np.array([-5.0]), 0.1)[0] == \
        pytest.approx(0.004)
    assert kinematics.next_speed(NUMPY, np.array([0.2]), np.array([-5.0]), 0.1)[0] == 0.0
    assert kinematics.applied_accel(NUMPY, np.array([0.2]), np.array([-5.0]), 0.1)[0] == \
        pytest.approx(-2.0)


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 60.0), st.floats(0.0, 60.0), st.floats(-10.0, 5.0), st.floats(-10.0, 5.0),
       st.floats(0.0, 1.0), st.floats(0.0, 1.0))
def test_extra_displacement_is_monotone_and_enclosed(v1: float, v2: float, a1: float, a2: float,
                                                     u: float, w: float) -> None:
    """The certification's lag update relies on extra_displacement = displacement − v·dt being
    non-increasing in v and non-decreasing in a (its interval form evaluates the corners):
    checked against the displacement's closed form, and the corner interval encloses every
    point of the box."""
    from models import interval as iv
    from models.ops import INTERVAL

    dt = 0.1
    v_lo, v_hi = sorted((v1, v2))
    a_lo, a_hi = sorted((a1, a2))

    def extra(v: float, a: float) -> float:
        with np.errstate(all="ignore"):  # the branch `where` drops may overflow
            return float(kinematics.extra_displacement(NUMPY, np.array([v]), np.array([a]),
                                                       dt)[0])

    # The definition, and the signs of the monotonicity (a float tolerance for the rounding).
    with np.errstate(all="ignore"):  # (a subnormal deceleration overflows the dropped branch)
        moved = float(kinematics.displacement(NUMPY, np.array([v_lo]), np.array([a_lo]), dt)[0])
    assert extra(v_lo, a_lo) == pytest.approx(moved - v_lo * dt, abs=1e-12)
    assert extra(v_hi, a_lo) <= extra(v_lo, a_lo) + 1e-12
    assert extra(v_lo, a_lo) <= extra(v_lo, a_hi) + 1e-12
    with np.errstate(all="ignore"):
        box = kinematics.extra_displacement(INTERVAL, iv.Interval(v_lo, v_hi),
                                            iv.Interval(a_lo, a_hi), dt)
    # (clipped: lo + u·(hi − lo) can round past hi)
    v = min(max(v_lo + u * (v_hi - v_lo), v_lo), v_hi)
    a = min(max(a_lo + w * (a_hi - a_lo), a_lo), a_hi)
    # The enclosure is of the exact value (floats can underflow near 1e-300): rationals.
    fv, fa, fdt, fdt2 = Fraction(v), Fraction(a), Fraction(dt), Fraction(dt * dt)
    exact = (fv * fv / (2 * -fa) - fv * fdt) if fv + fa * fdt < 0 else fa * fdt2 / 2
    assert Fraction(float(box.lo[()])) <= exact <= Fraction(float(box.hi[()]))


def test_lag_is_the_plan_minus_the_travelled_distance() -> None:
    """The default world advances the lag as −speed_error·dt − extra: the same as plan·dt −
    displacement (to rounding) for an ego that brakes, stops and tracks its plan again."""
    world = CASES["cut_in"].build(NUMPY, DEFAULT_PROFILE, MODELS["RSS"](),
                                  {"v_ego": np.array([30.0]), "v_cut": np.array([10.0]),
                                   "dx0": np.array([20.0]), "v_lat": np.array([1.0])},
                                  None, 10.0, 100)
    state = world.initial(NUMPY)
    travelled = 0.0
    for k in range(100):
        accel = np.array([-7.0 if k < 60 else 1.0])
        travelled += float(kinematics.displacement(NUMPY, state.ego_speed, accel, 0.1)[0])
        state = world.advance(NUMPY, state, k, Command(accel, False, False, False, False, None,
                                                       None, None))
        assert float(state.lag[0]) == pytest.approx(30.0 * 0.1 * (k + 1) - travelled, abs=1e-9)
    assert float(state.ego_speed[0]) > 0.0  # it stopped, then tracked back up


def test_reference_lateral_profile_counts() -> None:
    """The jrc profile: main-profile samples and ramp lengths for k = 1..17."""
    durations, ramps = [], []
    for v in JRC_LAT_SPEEDS[1:]:
        _, vy, n_ramp = _reference_lateral(v, 350, 10)
        main = vy[n_ramp + 1:]
        durations.append(int(np.sum(main != 0)))
        ramps.append(int(n_ramp))
    assert durations == [350, 175, 117, 88, 71, 59, 50, 44, 39, 36, 32, 30, 27, 25, 24, 22, 21]
    assert ramps == [1, 2, 3, 3, 4, 5, 5, 6, 6, 7, 8, 9, 9, 10, 10, 11, 12]


@pytest.mark.parametrize("profile", ["default", "jrc"])
def test_no_cut_in_means_no_contact_and_the_lateral_gap_as_robustness(profile: str) -> None:
    pts = {"v_ego": [130.0, 70.0, 50.0], "v_cut": [10.0, 40.0, 40.0], "dx0": [5.0, 50.0, 1.0],
           "v_lat": [0.0, 0.0, 0.0]}
    for model in MODELS if profile == "default" else REFERENCE_MODELS:
        m = simulate("cut_in", model, pts, profile=profile).measures
        assert not m["contact"].any()
        # The ego passes the other car 1.6 m beside it (3.5 m lane offset − 1.9 m width).
        np.testing.assert_allclose(m["robustness"], 1.6, atol=1e-12)


def test_free_motion_before_any_reaction_is_exact() -> None:
    """Nobody reacts when the cut-in is far: gap(t) = dx0 − Δv (t − v_lat/a_lat)."""
    res = simulate("cut_in", "RSS", {"v_ego": [72.0], "v_cut": [36.0], "dx0": [200.0],
                                     "v_lat": [1.2]}, horizon=3.0, trace=True)
    assert res.trace is not None
    t = res.trace.time
    expected = 200.0 - (20.0 - 10.0) * (t - 1.2 / LATERAL_ACCEL)
    np.testing.assert_allclose(res.trace["gap0"][0], expected, atol=1e-9)
    # Lateral: a t²/2 during the ramp, then v_lat t − v_lat²/(2a) (from 3.5 m; gap 1.6 m).
    y = 3.5 - np.where(t < 0.8, 0.75 * t**2, 1.2 * t - 1.44 / 3.0)
    np.testing.assert_allclose(res.trace["lat_gap0"][0], np.abs(y) - 1.9, atol=1e-12)


def test_rss_braking_ramp() -> None:
    """RSS holds for ρ (8 samples after the first unsafe verdict), then builds the deceleration
    by 12.65 m/s³ · dt per step up to 0.774 g."""
    res = simulate("car_following", "RSS", {"v_ego": [100.0], "decel": [0.5]}, trace=True)
    assert res.trace is not None
    a = res.trace["ego_a"][0]
    first = round(res.measures["first_unsafe_time"][0] * 10)
    braking = np.flatnonzero(a < 0)
    assert braking[0] == first + 9  # accel of step k shows at sample k + 1
    ramp = -a[braking[0]:braking[0] + 7]
    np.testing.assert_allclose(ramp[:6], 1.265 * np.arange(1, 7), atol=1e-9)
    assert ramp[6] == pytest.approx(0.774 * 9.81)


@settings(max_examples=60, deadline=None)
@given(v=st.floats(1.0, 200.0), decel=st.floats(0.0, 6.0 / 9.81))
def test_rss_safe_start_never_collides_under_rss_reaction(v: float, decel: float) -> None:
    """At RSS's safe distance, a leader braking no harder than b_max is never hit."""
    m = simulate("car_following", "RSS", {"v_ego": [v], "decel": [decel]}).measures
    assert not m["contact"][0]
    assert m["robustness"][0] > 0


def test_rss_collides_when_the_leader_brakes_beyond_b_max() -> None:
    m = simulate("car_following", "RSS", {"v_ego": [120.0], "decel": [1.0]}).measures
    assert m["contact"][0]


@pytest.mark.parametrize("case_name", ["cut_in", "cut_out", "car_following"])
@pytest.mark.parametrize("profile", ["default", "jrc"])
def test_retiring_finished_scenarios_changes_no_result(case_name: str, profile: str) -> None:
    case = CASES[case_name]
    pts = next(iter(case.grids.values())).points()
    n = pts[case.space.names[0]].shape[0]
    take = np.random.default_rng(3).choice(n, min(n, 3000), replace=False)
    pts = {k: v[take] for k, v in pts.items()}
    for model in case.supported_models or (MODELS if profile == "default" else REFERENCE_MODELS):
        a = simulate(case, model, pts, profile=profile, retire=True).measures
        b = simulate(case, model, pts, profile=profile, retire=False).measures
        for k in a:
            if k == "steps":
                continue
            if a[k].dtype.kind == "f":
                # A retired scenario is final up to the rounding noise of the closed forms
                # (a stopped ego's gap is a difference of two terms growing with t).
                np.testing.assert_allclose(a[k], b[k], rtol=0, atol=1e-9,
                                           err_msg=f"{model} {k}")
            else:
                np.testing.assert_array_equal(a[k], b[k], err_msg=f"{model} {k}")


def test_robustness_sign_is_contact() -> None:
    """Robustness (the measure) against contact read off the trace at every sample."""
    pts = CASES["cut_in"].grids["jrc-low"].points()
    take = np.random.default_rng(4).choice(pts["v_ego"].shape[0], 400, replace=False)
    pts = {k: v[take] for k, v in pts.items()}
    for model in MODELS:
        res = simulate("cut_in", model, pts, trace=True)
        assert res.trace is not None
        s = res.trace.series
        lon = np.maximum(s["gap0"], -s["gap0"] - 8.6)
        sep = np.maximum(lon, s["lat_gap0"])
        contact = (sep < 0).any(axis=1)
        assert np.array_equal(contact, res.measures["contact"])
        assert np.array_equal(res.measures["robustness"] < 0, contact)
        first = np.where(contact, np.argmax(sep < 0, axis=1), sep.shape[1] - 1)
        expected = np.array([sep[i, : first[i] + 1].min() for i in range(sep.shape[0])])
        np.testing.assert_allclose(res.measures["robustness"], expected, atol=1e-9)
        assert contact.any() and not contact.all()


@pytest.mark.parametrize("model", ["RSS", "FSM", "CC_human_driver"])
def test_measures_at_constant_speeds(model: str) -> None:
    """A leader that never brakes (decel 0), at the model's own distance: nothing happens."""
    m = simulate("car_following", model, {"v_ego": [90.0], "decel": [0.0]},
                 horizon=5.0).measures
    if model == "CC_human_driver":
        assert m["min_dhw"][0] == pytest.approx(50.0)  # 2 s at 25 m/s
        assert m["min_thw"][0] == pytest.approx(2.0)
    assert m["min_thw"][0] == pytest.approx(m["min_dhw"][0] / 25.0)
    assert np.isinf(m["min_ttc"][0])
    assert m["max_ittc"][0] == 0.0
    assert m["max_deceleration"][0] == 0.0
    assert np.isnan(m["first_unsafe_time"][0])


def test_cc_reacts_at_once_to_a_braking_leader() -> None:
    """Brake lights: CC's delay starts at t = 0 although the TTC is still infinite."""
    m = simulate("car_following", "CC_human_driver", {"v_ego": [90.0], "decel": [0.3]},
                 horizon=5.0).measures
    assert m["first_unsafe_time"][0] == 0.0


def test_contact_time_type_and_impact_speed_agree_with_the_trace() -> None:
    """A stopped car cuts in 10 m ahead of an ego at 100 km/h: the first sample at which the
    rectangles overlap, and the closing speed there, read off the trace independently."""
    res = simulate("cut_in", "Reg157", {"v_ego": [100.0], "v_cut": [0.0], "dx0": [10.0],
                                        "v_lat": [1.7]}, trace=True)
    m = res.row()
    assert res.trace is not None
    s = res.trace.series
    overlap = (s["gap0"][0] < 0) & (s["gap0"][0] > -8.6) & (s["lat_gap0"][0] < 0)
    k = int(np.argmax(overlap))
    assert overlap.any() and m["contact"]
    assert m["contact_time"] == pytest.approx(res.trace.time[k])
    assert m["crash_type"] == 2  # the ego runs into the car's rear
    assert m["impact_speed"] == pytest.approx(s["ego_v"][0, k] - s["other0_v"][0, k])
    assert m["robustness"] == pytest.approx(np.max([s["gap0"][0, k], s["lat_gap0"][0, k]]))


def test_chunked_runs_equal_one_batch() -> None:
    pts = CASES["cut_in"].grids["jrc-low"].points()
    a = simulate("cut_in", "FSM", pts, chunk=997).measures
    b = simulate("cut_in", "FSM", pts).measures
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])


def test_cut_in_traffic_braking_parameters_default_and_match_cut_in_brake() -> None:
    """cut_in_traffic's a_brake and t_brake default to 0 (the cut-in keeps its speed), and with
    a far, slow escape-lane vehicle a braking cut-in is cut_in_brake's."""
    from verify.api import simulate

    base = {"v_ego": [90.0, 120.0, 70.0], "v_cut": [40.0, 60.0, 20.0],
            "dx0": [21.0, 35.0, 9.0], "v_lat": [1.0, 1.5, 0.6]}
    far = {"dx_adj": [-300.0] * 3, "v_adj": [0.0] * 3}
    left_out = simulate("cut_in_traffic", "FSM", {**base, **far})
    zero = simulate("cut_in_traffic", "FSM", {**base, **far, "a_brake": [0.0] * 3,
                                              "t_brake": [0.0] * 3})
    plain = simulate("cut_in", "FSM", base)
    for k in ("robustness", "contact", "min_ttc"):
        assert np.array_equal(left_out.measures[k], zero.measures[k])
        assert np.array_equal(left_out.measures[k], plain.measures[k])
    braking = {"a_brake": [6.0, 8.0, 3.0], "t_brake": [2.0, 3.0, 1.0]}
    traffic = simulate("cut_in_traffic", "FSM", {**base, **far, **braking})
    brake = simulate("cut_in_brake", "FSM", {**base, **braking})
    np.testing.assert_array_equal(traffic.measures["contact"], brake.measures["contact"])
    np.testing.assert_allclose(traffic.measures["robustness"], brake.measures["robustness"],
                               rtol=0, atol=1e-9)
    # Not vacuous: the braking changes the outcome of some scenario.
    assert not np.allclose(traffic.measures["robustness"], plain.measures["robustness"])
