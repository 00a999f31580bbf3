"""Model equations against hand-worked values and closed forms (docs/models.md)."""

from __future__ import annotations

import numpy as np
import pytest

from models.base import EgoObs, TargetObs, VehicleShape
from models.cc_human_driver import CCHumanDriver, CCParams
from models.controller import default_hold_steps, reference_hold_steps
from models.fsm import FSMParams, critical_metric, proactive_metric
from models.ops import NUMPY
from models.profile import DEFAULT, JRC
from models.reg157 import Reg157
from models.rss import RSS, RSSParams, lateral_safe_distance, longitudinal_safe_distance


def rss_paper(v_rear: float, v_front: float, rho: float = 0.75, a_acc: float = 3.0,
              b_min: float = 6.0, b_max: float = 6.0) -> float:
    """RSS Definition 1 written as its kinematic derivation: what the rear car covers while it
    accelerates for rho and then brakes at b_min, minus what the front car needs to stop."""
    v_after = v_rear + rho * a_acc
    rear = (v_rear + v_after) / 2 * rho + v_after**2 / (2 * b_min)
    front = v_front**2 / (2 * b_max)
    return max(rear - front, 0.0)


@pytest.mark.parametrize("v_rear,v_front", [(30.0, 20.0), (20.0, 20.0), (0.0, 35.0),
                                           (36.1, 2.7), (12.5, 12.5)])
def test_rss_longitudinal_distance_matches_the_paper(v_rear: float, v_front: float) -> None:
    got = longitudinal_safe_distance(np.array([v_rear]), np.array([v_front]))[0]
    assert got == pytest.approx(rss_paper(v_rear, v_front), rel=1e-12, abs=1e-12)


def test_rss_distance_hand_worked() -> None:
    # 30 m/s behind 20 m/s: 22.5 + 0.84375 + 32.25²/12 − 20²/12 = 76.682291666...
    assert longitudinal_safe_distance(30.0, 20.0) == pytest.approx(76.68229166666667)
    # Arrays in, arrays out; raw (jrc) value may be negative, the default clamps at 0.
    raw = longitudinal_safe_distance(np.array([0.0, 10.0]), np.array([35.0, 0.0]), clamp=False)
    assert raw.shape == (2,) and raw[0] < 0 < raw[1]
    assert longitudinal_safe_distance(0.0, 35.0) == 0.0


def test_rss_lateral_distance_at_rest_is_0_8625() -> None:
    # μ + (ρ a_lat) ρ / 2 + (ρ a_lat)² / (2 a_lat) = 0.3 + 0.28125 + 0.28125
    assert lateral_safe_distance(0.0) == pytest.approx(0.8625)


def _obs(gap: float, v_ego: float, v_other: float, lat_gap: float = -1.9,
         toward: float = 0.0, accel: float = 0.0) -> tuple[EgoObs, TargetObs]:
    shape = VehicleShape()
    ego = EgoObs(np.array([v_ego]), np.array([accel]), np.array([0.0]), shape,
                 plan_speed=np.array([v_ego]))
    centre = gap + shape.length
    target = TargetObs(gap=np.array([gap]), centre_distance=np.array([centre]),
                       lon_sep=np.array([gap]), lat_gap=np.array([lat_gap]),
                       speed=np.array([v_other]), lat_speed_toward=np.array([toward]),
                       ego_ahead=np.array([centre < 0]), lateral=np.array([lat_gap + 1.9]),
                       visible=True, shape=shape)
    return ego, target


def test_rss_check_flips_at_the_safe_distance() -> None:
    d = float(longitudinal_safe_distance(30.0, 20.0))
    model = RSS()
    for gap, unsafe in ((d - 1e-6, True), (d + 1e-6, False)):
        ego, t = _obs(gap, 30.0, 20.0)
        assert bool(model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]) is unsafe
    # Laterally beyond d_lat: safe whatever the gap.
    ego, t = _obs(1.0, 30.0, 20.0, lat_gap=0.9)
    assert not model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]


def test_fsm_proactive_metric_hand_worked() -> None:
    p = FSMParams()
    # v_e 20, v_c 10: d_safe = 15 + 50 − 100/14 + 2, d_unsafe = 15 + 400/12 − 100/14;
    # PFS uses gap − 2.
    d_safe = 15 + 50 - 100 / 14 + 2
    d_unsafe = 15 + 400 / 12 - 100 / 14
    for gap, expected in ((d_safe + 2.001, 0.0), (d_unsafe + 1.999, 1.0),
                          ((d_safe + d_unsafe) / 2 + 2, 0.5)):
        got = proactive_metric(NUMPY, np.array([gap]), np.array([20.0]), np.array([10.0]), p)
        assert got[0] == pytest.approx(expected)


def test_fsm_critical_metric_hand_worked() -> None:
    p = FSMParams()
    cfs = lambda gap, ve, vc, a: critical_metric(  # noqa: E731
        NUMPY, np.array([gap]), np.array([ve]), np.array([vc]), np.array([a]), p)[0]
    # a_e = 0: d_safe = 10·0.75 + 10²/8 = 20, d_unsafe = 7.5 + 100/12.
    assert cfs(20.001, 20, 10, 0) == 0.0
    assert cfs((20 + 7.5 + 100 / 12) / 2, 20, 10, 0) == pytest.approx(0.5)
    assert cfs(15.0, 20, 10, 0) == 1.0
    # Harder than b_min counts as b_min: u = 20 − 3 = 17, d_safe = 8.5·0.75 + 49/8 = 12.5.
    assert cfs(12.49, 20, 10, -8) > 0 and cfs(12.51, 20, 10, -8) == 0.0
    # u < v_c: 1 iff gap < (v_e − v_c)² / |2 a_e| = 4/8.
    assert cfs(0.49, 12, 10, -4) == 1.0 and cfs(0.51, 12, 10, -4) == 0.0
    # Not closing: 0.
    assert cfs(0.1, 10, 10, 0) == 0.0


def test_cc_reaction_distance_is_0_505() -> None:
    assert CCParams().reaction_distance() == pytest.approx(0.505)


def test_cc_default_reacts_at_ttc_two_seconds_once_perceived() -> None:
    model = CCHumanDriver()
    for gap, lat, unsafe in ((19.9, 0.5, True), (20.1, 0.5, False), (19.9, 0.51, False),
                             (-0.1, 0.4, True)):
        ego, t = _obs(gap, 20.0, 10.0, lat_gap=lat)  # closing at 10 m/s: TTC = gap / 10
        assert bool(model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]) is unsafe, (gap, lat)
    # Opening gap: no reaction.
    ego, t = _obs(5.0, 10.0, 20.0, lat_gap=0.0)
    assert not model.assess(NUMPY, DEFAULT, ego, t).unsafe[0]


def test_reg157_criterion_flips_at_the_threshold() -> None:
    # Δv = 12 m/s: TTC threshold 12/12 + 0.35 + 0.1 = 1.45 s → gap 17.4 m.
    model = Reg157()
    for profile in (DEFAULT, JRC):
        for gap, unsafe in ((17.39, True), (17.41, False)):
            ego, t = _obs(gap, 22.0, 10.0, lat_gap=0.5)
            assert bool(model.assess(NUMPY, profile, ego, t).unsafe[0]) is unsafe
        ego, t = _obs(1.0, 22.0, 10.0, lat_gap=0.51)
        assert not model.assess(NUMPY, profile, ego, t).unsafe[0]


def test_reaction_delays() -> None:
    # The reference's float counter holds 8 unsafe steps for 0.75 s and 4 for 0.35 s.
    assert reference_hold_steps(0.75, 10) == 8
    assert reference_hold_steps(0.35, 10) == 4
    assert default_hold_steps(0.75, 10) == 8
    assert default_hold_steps(0.35, 10) == 4
    assert default_hold_steps(0.75, 20) == 15


def test_ego_ahead_is_safe_for_every_model() -> None:
    from verify.registry import MODELS

    for name, make in MODELS.items():
        model = make()
        if model.direct:
            continue
        ego, t = _obs(-8.0, 30.0, 20.0, lat_gap=-1.9)  # centre 3.7 m behind the ego's
        assert bool(t.ego_ahead[0])
        for profile in (DEFAULT, JRC):
            a = model.assess(NUMPY, profile, ego, t)
            assert not np.any(a.unsafe), (name, profile.name)


def test_following_distances() -> None:
    v = 20.0
    assert CCHumanDriver().following_distance(v, DEFAULT) == pytest.approx(40.0)
    assert RSS().following_distance(v, DEFAULT) == pytest.approx(rss_paper(v, v))
    # The reference's RSS_distance: leader slowed by ρ·b during the reaction (JRC models.py).
    p = RSSParams()
    slowed = v - 0.75 * 6
    expected = (v * 0.75 + 3 * 0.75**2 / 2 + (v + 2.25) ** 2 / 12 - slowed**2 / 12
                + 0.5 * 6 * 0.75**2)
    assert RSS(p).following_distance(v, JRC) == pytest.approx(expected)


def test_every_model_declares_the_profiles_it_runs_in() -> None:
    """Only the reference's four models run in jrc; asking any other for jrc is refused."""
    from cases import CASES
    from verify.registry import (
        MODELS,
        PLANNERS,
        REFERENCE_MODELS,
        VARIANTS,
        get_model,
        get_profile,
        model_names,
    )

    everything = {**MODELS, **VARIANTS, **PLANNERS}
    for name, make in everything.items():
        expected = ("default", "jrc") if name in REFERENCE_MODELS else ("default",)
        assert tuple(make().profiles) == expected, name
    case = CASES["cut_in"]
    assert model_names("all", case, get_profile("jrc")) == list(REFERENCE_MODELS)
    with pytest.raises(Exception, match="TTC_rule"):
        get_model("TTC_rule", case, get_profile("jrc"))
