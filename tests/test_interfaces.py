"""The typed interfaces: the model protocols, the world a case builds, the measures' registry."""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pytest

from cases import CASES, InputError
from models.base import (
    Assessment,
    DirectController,
    EgoObs,
    FollowingDistance,
    ReactionParams,
    SafetyModel,
    SafetyRule,
    TargetObs,
)
from models.controller import Controller
from models.invariants import CertificationLemmas
from models.measures import MEASURES, REGISTRY
from models.ops import NUMPY, Ops
from models.profile import DEFAULT, JRC, Profile
from models.reference_world import ReferenceWorld
from models.rss import RSS
from models.simulate import run_world, steps_for
from models.world import ExactWorld
from verify.registry import MODELS, PLANNERS, VARIANTS

EVERY_MODEL = {**MODELS, **VARIANTS, **PLANNERS}


@pytest.mark.parametrize("name", list(EVERY_MODEL))
def test_every_model_is_a_rule_or_a_direct_controller(name: str) -> None:
    model = EVERY_MODEL[name]()
    assert isinstance(model, SafetyModel)
    assert isinstance(model, SafetyRule) != isinstance(model, DirectController), name
    assert model.direct == isinstance(model, DirectController)
    assert model.direct == (name in ("IDM", "MPC"))
    # Every rule-based model claims what certification's "passed" exit needs.
    assert isinstance(model, CertificationLemmas) == (not model.direct)
    assert not model.direct or not isinstance(model, CertificationLemmas)


def test_lemmas_and_following_distances_where_declared() -> None:
    with_invariants = {n for n, m in MODELS.items() if isinstance(m(), CertificationLemmas)
                       and m().lateral_holds(np.zeros(1)) is not None}
    assert with_invariants == {"RSS", "Reg157", "TTC_rule"}
    followers = {n for n, m in MODELS.items() if isinstance(m(), FollowingDistance)}
    assert followers == {"RSS", "FSM", "CC_human_driver"}
    for case in CASES.values():
        assert case.supported_models is None or set(case.supported_models) <= followers


def test_a_case_needing_a_following_distance_refuses_a_model_without_one() -> None:
    case = CASES["car_following"]
    theta = case.space.to_si({"v_ego": np.array([100.0]), "decel": np.array([0.5])})
    with pytest.raises(InputError, match="Reg157 does not define"):
        case.build(NUMPY, DEFAULT, MODELS["Reg157"](), theta, None, 10.0, 10)


def _points(case_name: str, n: int = 3) -> dict[str, np.ndarray]:
    space = CASES[case_name].space
    return {p.name: np.linspace(p.low + 0.3 * (p.high - p.low), p.low + 0.6 * (p.high - p.low),
                                n) for p in space.parameters}


@pytest.mark.parametrize("case_name", list(CASES))
@pytest.mark.parametrize("profile", [DEFAULT, JRC])
def test_a_case_builds_its_world_complete(case_name: str, profile: Profile) -> None:
    """Nothing is attached to a world after its construction: its attributes are its fields,
    and compaction (``take``) needs nothing more."""
    case = CASES[case_name]
    display = _points(case_name)
    model = RSS()
    try:
        world = case.build(NUMPY, profile, model, case.space.to_si(display), display, 10.0, 50)
    except InputError:
        assert profile is JRC  # the case has no jrc profile
        return
    kind = ExactWorld if profile is DEFAULT else ReferenceWorld
    assert type(world) is kind
    assert set(vars(world)) == {f.name for f in dataclasses.fields(world)}
    keep = np.array([True, False, True])
    sub = world.take(keep)
    assert set(vars(sub)) == set(vars(world))
    measures, _ = run_world(world, Controller(model, profile, 10.0), profile, retire=False)
    part, _ = run_world(sub, Controller(model, profile, 10.0), profile, retire=False)
    for key, values in part.items():
        np.testing.assert_array_equal(values, measures[key][keep], err_msg=key)


def test_the_results_follow_the_registry() -> None:
    assert [m.info.key for m in REGISTRY] == list(MEASURES)
    assert all(info.unit and info.description and info.worse in ("lower", "higher")
               for info in MEASURES.values())
    case = CASES["cut_in"]
    display = _points("cut_in")
    world = case.build(NUMPY, DEFAULT, RSS(), case.space.to_si(display), display, 10.0, 30)
    measures, _ = run_world(world, Controller(RSS(), DEFAULT, 10.0), DEFAULT)
    assert list(measures) == [*MEASURES, "steps"]


class GapRule:
    """A plug-in rule that subclasses nothing: unsafe below a fixed gap to a vehicle ahead in
    the ego's lane, then brakes at 5 m/s² after 0.5 s."""

    name = "gap_rule"
    profiles = ("default",)
    direct = False
    numeric_only = False
    changes_lanes = False
    diagnostics: tuple[str, ...] = ()
    stays_safe_receding = False

    @property
    def reaction(self) -> ReactionParams:
        return ReactionParams(0.5, 0.0, float("inf"), 5.0)

    def assess(self, ops: Ops, profile: Profile, ego: EgoObs, target: TargetObs) -> Assessment:
        near = ops.logical_and(target.gap < 30.0, target.lat_gap < 0.5)
        return Assessment(unsafe=ops.logical_and(near, ops.logical_not(target.ego_ahead)),
                          demand=5.0)

    def stops_runs(self, profile: Profile) -> bool:
        return False

    def lane_change_request(self, ops: Ops, profile: Profile, ego: EgoObs,
                            targets: list[TargetObs], assessments: list[Assessment],
                            lane: int) -> Any:
        return False


def test_a_rule_that_only_follows_the_protocol_runs() -> None:
    rule = GapRule()
    assert isinstance(rule, SafetyRule) and not isinstance(rule, DirectController)
    case = CASES["cut_in"]
    display = {"v_ego": np.array([100.0, 100.0]), "v_cut": np.array([60.0, 60.0]),
               "dx0": np.array([40.0, 60.0]), "v_lat": np.array([1.0, 1.0])}
    n_steps = steps_for(case.horizon, 10.0)
    world = case.build(NUMPY, DEFAULT, rule, case.space.to_si(display), display, 10.0, n_steps)
    measures, _ = run_world(world, Controller(rule, DEFAULT, 10.0), DEFAULT)
    assert np.all(np.isfinite(measures["first_unsafe_time"])) and not measures["contact"].any()
    np.testing.assert_array_equal(measures["max_deceleration"], [5.0, 5.0])
