"""The seed paper's models (RBA, IDM, TTC rule) and the evasive lane change, against
hand-worked values and physical behaviour."""

from __future__ import annotations

import numpy as np
import pytest

from cases import CASES
from models.base import EgoObs, TargetObs, VehicleShape
from models.idm import IDM
from models.ops import NUMPY
from models.profile import DEFAULT
from models.rba import RBA, RBAParams, r157_time_gap
from verify.api import simulate


def _obs(gap: float, v_ego: float, v_other: float, lat_gap: float = 0.0,
         speed_error: float = 0.0) -> tuple[EgoObs, TargetObs]:
    shape = VehicleShape()
    ego = EgoObs(np.array([v_ego]), np.array([0.0]), np.array([speed_error]), shape,
                 plan_speed=np.array([v_ego - speed_error]))
    centre = gap + shape.length
    target = TargetObs(gap=np.array([gap]), centre_distance=np.array([centre]),
                       lon_sep=np.array([gap]), lat_gap=np.array([lat_gap]),
                       speed=np.array([v_other]), lat_speed_toward=np.array([0.0]),
                       ego_ahead=np.array([centre < 0]), lateral=np.array([lat_gap + 1.9]),
                       visible=True, shape=shape)
    return ego, target


def test_r157_time_gap_table() -> None:
    kmh = np.array([0.0, 7.2, 10.0, 20.0, 30.0, 40.0, 50.0, 60.0, 130.0])
    expected = [1.0, 1.0, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.6]
    np.testing.assert_allclose(r157_time_gap(NUMPY, kmh / 3.6), expected, atol=1e-12)


def test_rba_check_flips_on_the_ttc_margin() -> None:
    # Δv = 10 m/s: eq. 1's margin is 10 (10/12 + 0.35 + 0.1) = 12.8333 m (< D_safe = 32 m).
    model = RBA()
    for gap, unsafe in ((12.83, True), (12.84, False)):
        ego, t = _obs(gap, 20.0, 10.0)
        assert bool(model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]) is unsafe
    # Beyond D_lat,safe = 0.5 m: safe at any gap.
    ego, t = _obs(1.0, 20.0, 10.0, lat_gap=0.51)
    assert not model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]


def test_rba_check_flips_on_d_safe() -> None:
    # Δv = 30 m/s: the margin 30 (30/12 + 0.45) = 88.5 m exceeds D_safe(30 m/s) = 1.6·30 = 48 m.
    model = RBA()
    for gap, unsafe in ((47.99, True), (48.01, False)):
        ego, t = _obs(gap, 30.0, 0.0)
        assert bool(model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]) is unsafe


def test_rba_eq2_delta_v_at_one_step() -> None:
    # v_e 20, v_c 10, gap 20: (D_safe + buffer − gap)/(D_safe + buffer) = (32 + 2 − 20)/34,
    # (TTC_safe − TTC)/TTC_safe = (3 − 2)/3; ΔV = max(...) · A_max / f = 14/34 · 6 / 10.
    ego, t = _obs(20.0, 20.0, 10.0)
    demand = RBA().assess(NUMPY, DEFAULT, ego, t).demand[0]
    assert demand / 10 == pytest.approx(14 / 34 * 6 / 10)
    # The TTC term wins when the gap is large but closing fast: gap 33, Δv 30 → TTC 1.1 s.
    ego, t = _obs(33.0, 30.0, 0.0)
    assert RBA().assess(NUMPY, DEFAULT, ego, t).demand[0] == pytest.approx((3 - 1.1) / 3 * 6)


def test_rba_reaction_in_a_simulation() -> None:
    """After T_react (4 samples) the speed falls by the eq.-2 demand, step by step."""
    res = simulate("cut_in", "RBA", {"v_ego": [72.0], "v_cut": [36.0], "dx0": [25.0],
                                     "v_lat": [1.5]}, trace=True)
    assert res.trace is not None
    a = res.trace["ego_a"][0]
    first = round(res.measures["first_unsafe_time"][0] * 10)
    assert np.all(a[: first + 5] == 0.0) and a[first + 5] < 0
    assert -a.min() <= 6.0 + 1e-12


def test_idm_free_road_acceleration() -> None:
    model = IDM()
    ego, _ = _obs(1e9, 25.0, 25.0, speed_error=0.0)
    accel, _ = model.acceleration(NUMPY, DEFAULT, ego, [])
    assert accel[0] == pytest.approx(0.0)
    ego, _ = _obs(1e9, 12.5, 25.0, speed_error=-12.5)  # half the desired speed
    accel, _ = model.acceleration(NUMPY, DEFAULT, ego, [])
    assert accel[0] == pytest.approx(1.5 * (1 - 0.5**4))


def test_idm_stops_about_s0_behind_a_stopped_leader() -> None:
    """A stopped car cuts in 60 m ahead; IDM brakes smoothly and stops ~2 m behind it."""
    res = simulate("cut_in", "IDM", {"v_ego": [50.0], "v_cut": [0.0], "dx0": [60.0],
                                     "v_lat": [3.0]}, trace=True)
    m = res.row()
    assert not m["contact"]
    assert res.trace is not None
    final_gap = res.trace["gap0"][0, -1]
    assert res.trace["ego_v"][0, -1] == pytest.approx(0.0, abs=1e-3)
    assert 1.5 < final_gap < 3.0  # s0 = 2 m
    assert m["max_deceleration"] < 4.0


def test_ttc_rule_brakes_exactly_when_ttc_crosses_its_threshold() -> None:
    res = simulate("cut_in", "TTC_rule", {"v_ego": [100.0], "v_cut": [40.0], "dx0": [60.0],
                                          "v_lat": [1.0]}, trace=True)
    assert res.trace is not None
    s = res.trace.series
    closing = s["ego_v"][0] - s["other0_v"][0]
    below = (s["lat_gap0"][0] <= 0.5) & (s["gap0"][0] < 2.0 * closing)
    first_below = int(np.argmax(below))
    assert below.any() and not below[:first_below].any()
    assert res.measures["first_unsafe_time"][0] == pytest.approx(first_below / 10)
    # Braking starts 0.35 s later (4 samples, ceil(0.35 / 0.1)).
    assert s["ego_a"][0, first_below + 4] == 0.0 and s["ego_a"][0, first_below + 5] < 0


SCENE = {"v_ego": [110.0], "v_cut": [10.0], "dx0": [55.0], "v_lat": [1.5]}


def test_lane_change_into_a_vehicle_approaching_from_behind_is_refused() -> None:
    approaching = {**SCENE, "dx_adj": [-40.0], "v_adj": [150.0]}  # 40 m behind, faster
    blind = simulate("cut_in_traffic", RBA(RBAParams(check_rear=False)), approaching).row()
    # Without looking back, the ego changes lane and the faster car runs into it ...
    assert blind["lane_change"] and blind["lane_change_crash"] and blind["contact_vehicle"] == 1
    # ... RBA's Step 1 refuses that lane change.
    checked = simulate("cut_in_traffic", "RBA", approaching).row()
    assert not checked["lane_change"] and not checked["lane_change_crash"]
    # With the lane free, the same escape avoids the collision that braking alone cannot.
    free = {**SCENE, "dx_adj": [-250.0], "v_adj": [60.0]}
    assert simulate("cut_in_traffic", "RBA_brake", free).row()["contact"]
    escaped = simulate("cut_in_traffic", "RBA", free).row()
    assert escaped["lane_change"] and not escaped["contact"]


def test_rba_lane_changes_reduce_crashes_on_a_free_escape_lane() -> None:
    case = CASES["cut_in_traffic"]
    free = case.grids["free"].points()
    with_lc = simulate(case, "RBA", free).measures
    brake = simulate(case, "RBA_brake", free).measures
    assert with_lc["contact"].sum() < brake["contact"].sum()
    assert with_lc["lane_change"].sum() > 0 and brake["lane_change"].sum() == 0
    rear = case.grids["rear-approach"].points()
    m = simulate(case, "RBA", rear).measures
    assert m["lane_change_crash"].sum() == 0
    assert not np.any(m["contact_vehicle"] == 1)


def test_cut_in_brake_closed_form() -> None:
    """Once in lane the cut-in brakes at a_brake for t_brake: its speed drops by a·t."""
    res = simulate("cut_in_brake", "RSS", {"v_ego": [36.0], "v_cut": [72.0], "dx0": [50.0],
                                          "v_lat": [1.0], "a_brake": [4.0], "t_brake": [2.0]},
                   trace=True)
    assert res.trace is not None
    v = res.trace["other0_v"][0]
    t = res.trace.time
    arrive = 1.0 / 3.0 + 3.5 / 1.0  # v_lat/(2a) + 3.5/v_lat
    expected = 20.0 - 4.0 * np.clip(t - arrive, 0.0, 2.0)
    np.testing.assert_allclose(v, expected, atol=1e-9)
