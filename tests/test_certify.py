"""Certification (docs/certification.md): sound outward rounding, SAFE/UNSAFE boxes checked
against the numeric simulator at 10⁶ points, certificates re-proven and tampering rejected."""

from __future__ import annotations

import copy
import dataclasses
import json
import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cases import CASES, InputError
from models import interval as iv
from models.profile import DEFAULT as DEFAULT_PROFILE
from verify.box import case_box, certify_box
from verify.certify.certificate import FORMAT, Certificate, check, document
from verify.certify.kernel import REASONS, UNDECIDED, UNSAFE, prove, settings_for
from verify.certify.search import _split, certify
from verify.certify.spot_check import sample_in, simulate_points, spot_check
from verify.cli import main
from verify.registry import make_model

CASE = CASES["cut_in"]


# --- outward rounding -------------------------------------------------------------------------

EDGE = np.array([0.0, -0.0, 5e-324, -5e-324, 2.0**-1022, 2.0**-1023, 1.0, -1.0, 3.0, 1e300,
                 -1e300, 1.7976931348623157e308, -1.7976931348623157e308, np.inf, -np.inf])


@pytest.mark.filterwarnings("ignore:overflow")
def test_widening_moves_at_least_one_ulp_over_the_whole_range() -> None:
    rng = np.random.default_rng(0)
    x = np.concatenate([EDGE, rng.standard_normal(10_000) * 10.0 ** rng.integers(
        -320, 308, 10_000)])
    x = x[np.isfinite(x) | np.isinf(x)]
    assert np.all(iv._down(x) <= np.nextafter(x, -np.inf))
    assert np.all(iv._up(x) >= np.nextafter(x, np.inf))
    assert iv._down(np.array([-np.inf]))[0] == -np.inf and iv._up(np.array([np.inf]))[0] == np.inf
    # Sums: normal results move at least one ulp; 0 (exact) does not move, subnormals (exact)
    # by at most one ulp.
    normal = np.abs(x) >= 2.0**-1022
    assert np.all(iv._sum_down(x)[normal] <= np.nextafter(x, -np.inf)[normal])
    assert np.all(iv._sum_up(x)[normal] >= np.nextafter(x, np.inf)[normal])
    assert np.all(np.abs(iv._sum_down(x)[~normal] - x[~normal]) <= 5e-324)
    assert iv._sum_down(np.zeros(1))[0] == 0.0 and iv._sum_up(np.zeros(1))[0] == 0.0


finite = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False, allow_subnormal=True)


def _encloses(result: iv.Interval, exact: Fraction) -> bool:
    lo, hi = float(result.lo), float(result.hi)
    return ((lo == -math.inf or Fraction(lo) <= exact)
            and (hi == math.inf or exact <= Fraction(hi)))


@settings(max_examples=400, deadline=None)
@given(finite, finite, finite, finite)
def test_operations_enclose_the_exact_rational_result(a: float, b: float, c: float,
                                                      d: float) -> None:
    x = iv.Interval(min(a, b), max(a, b))
    y = iv.Interval(min(c, d), max(c, d))
    for pa in (x.lo, x.hi):
        for pb in (y.lo, y.hi):
            fa, fb = Fraction(float(pa)), Fraction(float(pb))
            assert _encloses(x + y, fa + fb)
            assert _encloses(x - y, fa - fb)
            assert _encloses(x * y, fa * fb)
            assert _encloses(x * float(pb), fa * fb)
            if y.lo > 0 or y.hi < 0:
                assert _encloses(x / y, fa / fb)
            if fb != 0:
                assert _encloses(x / float(pb), fa / fb)


def test_an_exact_zero_stays_exact() -> None:
    zero = iv.Interval(np.zeros(3))
    out = zero * 0.1 + zero - zero * iv.Interval(np.array([-2.0, 1.0, 3.0]), 4.0)
    assert np.all(out.lo == 0.0) and np.all(out.hi == 0.0)
    tiny = iv.Interval(np.array([1e-300]))
    assert (tiny * 1e-100).lo[0] < 0.0 < (tiny * 1e-100).hi[0]  # underflow is widened


# --- one short certification run, checked numerically at 10⁶ points ----------------------------
# Every search here runs under an evaluation budget, not a time limit: the same boxes on a
# loaded machine as on an idle one, so the counts asserted cannot depend on the load.


@pytest.fixture(scope="module")
def rss_certificate() -> Certificate:
    # Fast ego, slow cut-in, short gaps: the region with both verdicts and their boundary.
    return certify(CASE, "RSS", {"v_ego": (90.0, 130.0), "v_cut": (10.0, 70.0),
                                    "dx0": (1.0, 60.0)}, max_evaluations=12000, workers=1)


def test_rss_certificate_is_sound_at_a_million_points(rss_certificate: Certificate) -> None:
    cert = rss_certificate
    # A real partition with all three verdicts, SAFE proven by every argument.
    assert abs(sum(cert.volume(v) for v in ("safe", "unsafe", "undecided")) - 1) < 1e-12
    assert cert.count("safe") > 100 and cert.count("unsafe") > 10
    reasons = {REASONS[r] for r in cert.reasons["safe"]}
    assert {"invariant", "passed"} <= reasons, reasons
    spot = spot_check(cert, 1_000_000, seed=7)
    assert spot["points"] == 1_000_000
    assert spot["safe"]["violations"] == 0, spot["safe"]
    assert spot["unsafe"]["violations"] == 0, spot["unsafe"]


def test_boxes_of_each_proof_argument_hold_numerically(rss_certificate: Certificate) -> None:
    """Every argument (horizon, receding, passed, the invariants, contact, crossing)
    checked apart: 2,000 points in the boxes each one decided, faces and corners included."""
    cert = rss_certificate
    rng = np.random.default_rng(11)
    model = make_model("RSS")
    for verdict, want in (("safe", False), ("unsafe", True)):
        for code in np.unique(cert.reasons[verdict]):
            rows = cert.boxes[verdict][cert.reasons[verdict] == code]
            pts = sample_in(rows, 2000, rng, faces=0.5)
            contact = simulate_points(CASE, model, pts, cert.settings)
            assert np.all(contact == want), (verdict, REASONS[code])


def test_other_models_certify_soundly() -> None:
    rng = np.random.default_rng(4)
    for name in ("FSM", "TTC_rule", "Reg157", "RBA"):
        cert = certify(CASE, name, max_evaluations=256, workers=1)
        assert cert.volume("safe") + cert.volume("unsafe") > 0.05, name
        reasons = {REASONS[r] for r in cert.reasons["safe"]}
        assert "receding" in reasons
        spot = spot_check(cert, 60_000, seed=2)
        assert spot["sound"], (name, spot)
        if name == "TTC_rule":  # its invariants, checked apart at 20,000 points
            assert "invariant" in reasons
            rows = cert.boxes["safe"][cert.reasons["safe"] == REASONS.index("invariant")]
            pts = sample_in(rows, 20_000, rng, faces=0.5)
            assert not simulate_points(CASE, make_model(name), pts, cert.settings).any()


def test_bisection_covers_the_parent_exactly() -> None:
    rng = np.random.default_rng(0)
    lo = rng.uniform(0, 1, (50, 4))
    hi = lo + rng.uniform(0, 1, (50, 4))
    a, b, c, d, axis = _split(lo, hi, np.ones(4), np.array([1.0, 0.5, 2.0, 1.0]))
    rows = np.arange(50)
    assert np.all(b[rows, axis] == c[rows, axis])  # the shared face
    assert np.all(a == lo) and np.all(d == hi)
    vol = np.prod(b - a, axis=1) + np.prod(d - c, axis=1)
    np.testing.assert_allclose(vol, np.prod(hi - lo, axis=1), rtol=1e-12)


def test_the_kernel_agrees_with_the_simulator_on_point_boxes() -> None:
    """Degenerate boxes are single scenarios: the verdict is the simulator's contact flag."""
    rng = np.random.default_rng(5)
    box = certify_box(CASE, None)
    pts = box.lo + rng.uniform(0, 1, (400, 4)) * (box.hi - box.lo)
    verdict, _ = prove(CASE, make_model("RSS"), pts, pts)
    contact = simulate_points(CASE, make_model("RSS"), pts, settings_for(CASE))
    decided = verdict != UNDECIDED
    assert decided.mean() > 0.97
    assert np.all((verdict[decided] == UNSAFE) == contact[decided])
    assert 0 < contact.sum() < 400


def test_a_verdict_does_not_depend_on_the_batch() -> None:
    """The checker re-proves boxes in other batches than the search made them in: a box's
    verdict must depend on the box alone (branching, merging and retirement are per box)."""
    rng = np.random.default_rng(21)
    box = certify_box(CASE, None)
    width = (box.hi - box.lo) / 32
    lo = box.lo + rng.uniform(0, 1, (240, 4)) * (box.hi - box.lo - width)
    hi = lo + width
    # Two boxes whose verdicts depend on each other if merging crosses boxes: the second has
    # two latched branches, which the first's branching would merge.
    pair = np.array([[[60.0, 10.0, 67.9375, 0.3], [61.09375, 13.75, 69.796875, 0.35]],
                     [[121.25, 85.0, 23.3125, 0.3], [122.34375, 88.75, 25.171875, 0.325]]])
    lo, hi = np.concatenate([pair[:, 0], lo[2:]]), np.concatenate([pair[:, 1], hi[2:]])
    model = make_model("RSS")
    together, _ = prove(CASE, model, lo, hi)
    order = rng.permutation(240)
    shuffled = np.empty_like(together)
    for part in np.array_split(order, 7):
        shuffled[part], _ = prove(CASE, model, lo[part], hi[part])
    assert np.array_equal(together, shuffled)
    assert 0 < (together == UNDECIDED).sum() < 240


# --- certificates and the checker -------------------------------------------------------------


@pytest.fixture(scope="module")
def small_doc() -> dict:
    cert = certify(CASE, "RSS", {"v_ego": (100.0, 130.0), "v_cut": (10.0, 40.0),
                                    "dx0": (1.0, 60.0)}, max_evaluations=2500, workers=1)
    doc = json.loads(json.dumps(document(cert)))  # through JSON: floats round-trip
    assert doc["boxes"]["safe"] and doc["boxes"]["unsafe"]
    return doc


def test_checker_accepts_the_certificate(small_doc: dict) -> None:
    report = check(small_doc)
    assert report.ok, report.problems
    assert report.checked["safe"] == len(small_doc["boxes"]["safe"])
    assert report.checked["unsafe"] == len(small_doc["boxes"]["unsafe"])


def test_checker_rejects_a_swapped_verdict(small_doc: dict) -> None:
    doc = copy.deepcopy(small_doc)
    doc["boxes"]["safe"].append(doc["boxes"]["unsafe"].pop(0))
    report = check(doc)
    assert not report.ok
    assert any("safe box(es) not re-proven" in p for p in report.problems), report.problems


def test_checker_rejects_a_tampered_bound(small_doc: dict) -> None:
    doc = copy.deepcopy(small_doc)
    # Widen one SAFE box to take in an UNSAFE box: it now holds points that collide, so no
    # sound checker can prove it.
    box, bad = doc["boxes"]["safe"][0], doc["boxes"]["unsafe"][0]
    box[0] = [min(a, b) for a, b in zip(box[0], bad[0])]
    box[1] = [max(a, b) for a, b in zip(box[1], bad[1])]
    report = check(doc)
    assert not report.ok
    assert any("not re-proven" in p for p in report.problems), report.problems
    assert report.failed["safe"] == [0]


def test_checker_rejects_a_changed_model_parameter_and_version(small_doc: dict) -> None:
    doc = copy.deepcopy(small_doc)
    doc["model_params"]["response_time"] = 0.5
    report = check(doc)
    assert not report.ok
    assert any("model parameter response_time" in p for p in report.problems)
    doc = copy.deepcopy(small_doc)
    doc["version"] = "0.0.0"
    assert any("version" in p for p in check(doc).problems)


@pytest.mark.parametrize("field, value, culprit", [
    ("latch_block", 0, "latch_block"),  # would merge branches across boxes
    ("latch_block", 0.5, "latch_block"),
    ("freq", 1e-3, "freq"),
])
def test_checker_refuses_settings_that_prove_nothing(small_doc: dict, field: str, value: float,
                                                     culprit: str) -> None:
    doc = copy.deepcopy(small_doc)
    doc["settings"][field] = value
    with pytest.raises(InputError, match=culprit):
        check(doc)


def test_the_budget_is_recorded_only_when_set(small_doc: dict,
                                              rss_certificate: Certificate) -> None:
    assert small_doc["max_evaluations"] == 2500 and small_doc["evaluations"] == 2500
    unbounded = document(dataclasses.replace(rss_certificate, max_evaluations=None))
    assert "max_evaluations" not in unbounded


@pytest.mark.parametrize("value, culprit", [
    (0, "max_evaluations"), (10**9 + 1, "max_evaluations"), (True, "max_evaluations"),
    ("1000", "max_evaluations"), (1000.0, "max_evaluations"),
    (2499, "exceed max_evaluations"),  # fewer than the 2,500 evaluations it says it spent
])
def test_checker_refuses_a_malformed_budget(small_doc: dict, value: Any, culprit: str) -> None:
    doc = copy.deepcopy(small_doc)
    doc["max_evaluations"] = value
    with pytest.raises(InputError, match=culprit):
        check(doc)


def test_a_budgeted_run_is_deterministic() -> None:
    """Under ``max_evaluations`` the rounds do not follow the measured rate or the number of
    workers: one worker and two give the same certificate, box for box, and spend exactly the
    budget while boxes remain (700 is no sum of the schedule's rounds 256, 512, …: the last
    round is cut to the evaluations left)."""
    box = {"v_ego": (110.0, 130.0), "v_cut": (10.0, 30.0), "dx0": (20.0, 60.0)}
    one = certify(CASE, "TTC_rule", box, max_evaluations=700, workers=1)
    two = certify(CASE, "TTC_rule", box, max_evaluations=700, workers=2)
    assert one.evaluations == two.evaluations == 700
    assert one.count("undecided") > 0 and one.count("safe") > 0
    a, b = document(one), document(two)
    for doc in (a, b):
        del doc["seconds"], doc["sha256"]  # (the digest covers the seconds too)
    assert a == b
    assert [h[1:] for h in one.history] == [h[1:] for h in two.history]
    assert len(one.history) > 1


def test_checker_refuses_boxes_outside_the_case(small_doc: dict) -> None:
    """Outside the parameter space (negative speeds) the monotone closed forms prove nothing:
    a box there would come out SAFE although half its points collide."""
    doc = copy.deepcopy(small_doc)
    doc["root"]["lo"][0] = -40.0
    with pytest.raises(InputError, match="outside the case's bounds"):
        check(doc)
    doc = copy.deepcopy(small_doc)
    doc["steps"] = 100
    with pytest.raises(InputError, match="steps"):
        check(doc)


def test_certify_and_check_at_the_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]
                                      ) -> None:
    out = tmp_path / "run"
    code = main(["certify", "cut_in", "--model", "TTC_rule", "--box",
                 "v_ego=100:130,v_cut=10:40,dx0=1:60", "--max-evaluations", "1500",
                 "--workers", "1", "--out", str(out), "--json"])
    assert code == 0
    summary = json.loads(capsys.readouterr().out)
    assert set(summary) >= {"case", "model", "volume", "boxes", "seconds", "certificate"}
    assert summary["evaluations"] == 1500 and summary["boxes"]["undecided"] > 0
    assert math.isclose(sum(summary["volume"].values()), 1.0, rel_tol=1e-12)
    assert {p.name for p in out.iterdir()} == {"certificate.json", "summary.json", "map.png",
                                               "progress.png", ".cutin-manifest.json"}
    assert main(["check-certificate", summary["certificate"]]) == 0
    doc = json.loads(Path(summary["certificate"]).read_text())
    assert doc["max_evaluations"] == 1500 and doc["evaluations"] == 1500
    doc["boxes"]["unsafe"], doc["boxes"]["safe"] = doc["boxes"]["safe"], doc["boxes"]["unsafe"]
    tampered = tmp_path / "tampered.json"
    tampered.write_text(json.dumps(doc))
    capsys.readouterr()
    assert main(["check-certificate", str(tampered)]) == 1
    assert "REJECTED" in capsys.readouterr().out


@pytest.mark.parametrize("argv, culprit", [
    (["certify", "cut_in", "--model", "RSS", "--time-limit", "-1"], "--time-limit"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "0"], "--max-evaluations"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "-3"], "--max-evaluations"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "1000000001"],
     "--max-evaluations"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "2.5"], "--max-evaluations"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "many"], "--max-evaluations"),
    (["certify", "cut_in", "--model", "RSS", "--max-evaluations", "100", "--time-limit",
      "nan"], "--time-limit"),
    (["certify", "cut_in", "--model", "MPC"], "MPC"),
    (["certify", "cut_in", "--model", "nope"], "nope"),
    (["certify", "cut_in", "--model", "RSS", "--box", "v_ego=10:500"], "v_ego"),
    (["check-certificate", "/nonexistent/cert.json"], "no such file"),
])
def test_bad_input_is_one_line(argv: list[str], culprit: str, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    try:  # argparse's own refusals (a value that is no number) exit from inside main
        code = main(argv + (["--out", str(tmp_path / "x")] if argv[0] == "certify" else []))
    except SystemExit as stop:
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and culprit in err[0], err
    assert not (tmp_path / "x").exists()


def test_a_malformed_certificate_is_bad_input(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": FORMAT, "case": "cut_in"}))
    assert main(["check-certificate", str(bad)]) == 2
    assert "certificate" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["RSS", "FSM", "CC_human_driver", "Reg157", "TTC_rule", "RBA"])
def test_the_reaction_never_accelerates(name: str) -> None:
    """The receding argument's premise: an ego that starts on its plan never accelerates
    (tracking at zero speed error, then braking or holding: every demand is ≥ 0)."""
    from models.controller import Controller
    from models.ops import NUMPY
    from models.profile import DEFAULT
    from models.simulate import run_world

    rng = np.random.default_rng(3)
    box = certify_box(CASE, None)
    pts = box.lo + rng.uniform(0, 1, (1500, 4)) * (box.hi - box.lo)
    display = {k: pts[:, i] for i, k in enumerate(CASE.space.names)}
    model = make_model(name)
    world = CASE.build(NUMPY, DEFAULT, model, CASE.space.to_si(display), None, 10.0, 360)
    _, trace = run_world(world, Controller(model, DEFAULT, 10.0), DEFAULT, record=True)
    assert trace is not None
    assert trace["ego_a"].max() <= 0.0
    assert trace["ego_a"].min() < -1.0  # it does brake


@pytest.mark.parametrize("name", ["RSS", "FSM", "CC_human_driver", "Reg157", "TTC_rule", "RBA"])
def test_a_vehicle_behind_the_ego_is_judged_safe(name: str) -> None:
    """The passed argument's premise (``safe_when_ahead``): with the ego certainly ahead, the
    verdict is certainly safe for every observation in a wide interval box (so for every
    point in it), hazard flag and lateral motion included."""
    from models.base import EgoObs, TargetObs, VehicleShape
    from models.ops import INTERVAL
    from models.profile import DEFAULT

    model = make_model(name)
    assert model.safe_when_ahead
    n = 64
    rng = np.random.default_rng(7)

    def wide(a: float, b: float) -> iv.Interval:
        cut = np.sort(rng.uniform(a, b, (2, n)), axis=0)
        cut[:, 0] = a, b  # the first row spans the whole range
        return iv.Interval(cut[0], cut[1])

    either = iv.BoolInterval(np.ones(n, dtype=bool), np.ones(n, dtype=bool))
    yes = iv.BoolInterval(np.ones(n, dtype=bool), np.zeros(n, dtype=bool))
    gap = wide(-1000.0, 1000.0)
    ego = EgoObs(speed=wide(0.0, 70.0), accel=wide(-10.0, 5.0), speed_error=wide(-30.0, 30.0),
                 shape=VehicleShape(), plan_speed=wide(0.0, 70.0))
    target = TargetObs(gap=gap, centre_distance=gap + 4.3, lon_sep=wide(-10.0, 1000.0),
                       lat_gap=wide(-3.0, 10.0), speed=wide(0.0, 70.0),
                       lat_speed_toward=wide(-5.0, 5.0), ego_ahead=yes, lateral=wide(-5.0, 5.0),
                       visible=True, shape=VehicleShape(), lateral_speed=wide(-5.0, 5.0),
                       hazard=either)
    with np.errstate(all="ignore"):
        verdict = iv.as_bool_interval(model.assess(INTERVAL, DEFAULT, ego, target).unsafe)
    assert verdict.certainly_false.all()
    # ... and the claim is not vacuous: the same box with the ego behind can be unsafe.
    behind = dataclasses.replace(target, ego_ahead=iv.BoolInterval(np.zeros(n, dtype=bool),
                                                                   np.ones(n, dtype=bool)))
    with np.errstate(all="ignore"):
        verdict = iv.as_bool_interval(model.assess(INTERVAL, DEFAULT, ego, behind).unsafe)
    assert verdict.can_true.any()


@pytest.mark.parametrize("case_name", ["cut_in", "cut_in_brake"])
def test_the_cut_in_vehicle_approaches_monotonically(case_name: str) -> None:
    """The flags the lateral lemmas rest on (``lateral_monotone``, ``approach_monotone``),
    checked on the closed forms at 5,000 points and every sample: the lateral gap never
    grows, the lateral speed toward the ego never falls while the vehicle moves, and once it
    stops it sits at the lane's centre (lateral gap −(w_ego + w_other)/2, speed 0)."""
    from models.ops import NUMPY

    case = CASES[case_name]
    rng = np.random.default_rng(5)
    box = certify_box(case, None) if "certify" in case.boxes else case_box(case, None)
    pts = box.lo + rng.uniform(0, 1, (5000, box.dim)) * (box.hi - box.lo)
    display = {k: pts[:, i] for i, k in enumerate(box.names)}
    world = case.build(NUMPY, DEFAULT_PROFILE, make_model("RSS"), case.space.to_si(display),
                       None, 10.0, 360)
    other = world.others[0]
    assert other.lateral_monotone and other.approach_monotone
    side = (world.ego_shape.width + other.shape.width) / 2
    state = world.initial(NUMPY)
    previous = None
    both_seen = False  # a sample with vehicles on their way and vehicles at the centre
    for k in range(361):
        _, targets = world.observe(NUMPY, state, k)
        lat_gap, toward = targets[0].lat_gap, targets[0].lat_speed_toward
        at_centre = np.asarray(targets[0].lateral) == 0.0
        assert np.all(toward[at_centre] == 0.0) and np.all(lat_gap[at_centre] == -side)
        if previous is not None:
            moving = ~at_centre
            assert np.all(lat_gap <= previous[0])
            assert np.all(toward[moving] >= previous[1][moving])
            assert np.all(at_centre[previous[2]])  # it stays there
        previous = (lat_gap, toward, at_centre)
        both_seen |= bool(at_centre.any() and (~at_centre).any())
    assert both_seen


def test_the_passed_bound_follows_the_reaction() -> None:
    """``_passed``'s lowest reachable speed: a latched ego loses hold_decel·dt per delay step
    left (CC releases at 0.4 m/s²), an unlatched one can slow down to its plan only, and the
    other vehicle must be behind the ego's rear."""
    from types import SimpleNamespace

    from models.base import VehicleShape
    from verify.certify.kernel import _Run

    n = 1
    run = object.__new__(_Run)
    run.model, run.dt = make_model("CC_human_driver"), 0.1
    assert run.model.reaction.hold_decel == pytest.approx(0.4)
    shape = VehicleShape()
    world = SimpleNamespace(ego_shape=shape, others=[SimpleNamespace(shape=shape)],
                            plan_speed=iv.Interval(20.0 * np.ones(n)))

    def passed(speed: float, other_speed: float, gap: float, latched: bool, left: float) -> bool:
        ego = SimpleNamespace(speed=iv.Interval(speed * np.ones(n)))
        tgt = SimpleNamespace(gap=iv.Interval(gap * np.ones(n)),
                              speed=iv.Interval(other_speed * np.ones(n)))
        latch = iv.BoolInterval(np.full(n, latched), np.full(n, not latched))
        return bool(run._passed(world, ego, [tgt], latch, np.full(n, left))[0])

    assert passed(25.0, 24.0, -9.0, True, 0.0)
    assert passed(25.0, 24.0, -9.0, True, 20.0)  # 0.8 m/s lost at most: still above 24
    assert not passed(25.0, 24.9, -9.0, True, 20.0)  # ... but not above 24.9
    assert not passed(25.0, 24.0, -8.0, True, 0.0)  # overlapping the other's length still
    assert passed(25.0, 19.5, -9.0, False, 0.0)  # tracking slows to the plan, 20 m/s
    assert not passed(25.0, 21.0, -9.0, False, 0.0)


def test_the_previous_sample_follows_its_rows(monkeypatch: pytest.MonkeyPatch) -> None:
    """The kernel carries the previous sample's lateral gap and approach speed (the cruise
    lemma's "held at k − 1") through retirement, forks and merges: at every step each row's
    values bound the closed form at t − dt of that row's box."""
    from models.ops import INTERVAL
    from verify.certify import kernel as pv

    seen = {"steps": 0, "forked": 0}
    forever = pv._Run._forever

    def checked(self: Any, world: Any, state: Any, cstate: Any, ego: Any, targets: Any,
                k: int, hold_steps: int, before: np.ndarray) -> Any:
        if k > 0:
            other = world.others[0]
            t = (k - 1) / self.settings.freq
            side = (world.ego_shape.width + other.shape.width) / 2
            lat = iv.absolute(other.lateral(INTERVAL, t)) - side
            toward = -iv.as_interval(other.lateral_speed(INTERVAL, t))  # moving toward y = 0
            assert np.all(before[0] >= lat.hi - 1e-9)
            assert np.all(before[1] <= toward.lo + 1e-9)
            seen["steps"] += 1
            seen["forked"] = max(seen["forked"], self.origin.shape[0] - np.unique(
                self.origin).shape[0])
        return forever(self, world, state, cstate, ego, targets, k, hold_steps, before)

    monkeypatch.setattr(pv._Run, "_forever", checked)
    rng = np.random.default_rng(9)
    box = certify_box(CASE, None)
    width = (box.hi - box.lo) / 16
    lo = box.lo + rng.uniform(0, 1, (400, 4)) * (box.hi - box.lo - width)
    with np.errstate(all="ignore"):
        prove(CASE, make_model("RSS"), lo, lo + width, settings_for(CASE))
    assert seen["steps"] > 20 and seen["forked"] > 0
