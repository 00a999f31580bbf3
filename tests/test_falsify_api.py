"""The black-box interface as a user meets it (docs/falsification.md, "Falsifying your own
simulator"): numpy numbers are numbers, a box or a simulator's answer of the wrong shape is one
line naming it, a NaN is an error unless the caller says it is the worst value, a black box
stops at its first falsification unless told otherwise, a start point is simulated first and
a scale reaches the method, and ``import verify.falsify`` loads neither the models nor CasADi.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cases import InputError
from verify.cli import main
from verify.falsify import counterexample as cx
from verify.falsify import falsify
from verify.falsify.evaluator import Evaluator
from verify.falsify.methods import METHODS
from verify.falsify.optimiser import Problem

ROOT = Path(__file__).resolve().parent.parent
BOX = {"a": (0.0, 1.0), "b": (-2.0, 2.0)}


def _disc(x: np.ndarray) -> np.ndarray:
    """Negative in a disc of radius 0.3 around (0.6, 0.5): about 1 point in 11 fails."""
    return np.hypot(x[:, 0] - 0.6, (x[:, 1] - 0.5) / 4.0) - 0.3


def _one_line(err: pytest.ExceptionInfo[InputError]) -> str:
    text = str(err.value)
    assert "\n" not in text
    return text


# 1. numpy integers are whole numbers; booleans and floats are not


def test_a_numpy_integer_budget_and_seed_run_and_come_back_plain() -> None:
    res = falsify(None, simulator=_disc, box=BOX, budget=np.int64(50), seed=np.uint8(3),
                  method="random", stop_at=None)
    assert res.simulations == len(res.history) == 50
    assert type(res.budget) is int and res.budget == 50
    assert type(res.seed) is int and res.seed == 3
    json.dumps(res.summary())  # plain numbers: a numpy integer would not serialise
    same = falsify(None, simulator=_disc, box=BOX, budget=50, seed=3, method="random",
                   stop_at=None)
    assert same.history.values == res.history.values


@pytest.mark.parametrize(("name", "value"), [("budget", True), ("budget", 50.0),
                                             ("budget", np.float64(50)), ("budget", "50"),
                                             ("budget", 0), ("seed", False), ("seed", 1.5),
                                             ("seed", -1), ("seed", np.bool_(True))])
def test_a_budget_or_seed_that_is_no_whole_number_is_refused(name: str, value: Any) -> None:
    kwargs = {"budget": 10, "seed": 0, name: value}
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box=BOX, method="random", **kwargs)
    assert _one_line(err).startswith(f"{name}: {value!r} must be a whole number")


# 2. the box: a mapping name -> (low, high), or one line naming what is wrong


@pytest.mark.parametrize(("box", "says"), [
    ([(0, 1), (0, 1)], "box: got a list"),
    ((("a", (0, 1)),), "box: got a tuple"),
    ({}, "box: no parameters"),
    ({"a": "01"}, "box 'a': got '01'"),
    ({"a": 1.0}, "box 'a': got 1.0"),
    ({"a": (0, 1, 2)}, "box 'a': (0, 1, 2) has 3 entries, not 2"),
    ({"a": (0, 1), 3: (0, 1)}, "box: the parameter name 3 must be a non-empty string"),
])
def test_a_box_of_the_wrong_shape_is_one_line_that_says_the_form(box: Any, says: str) -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box=box, budget=5)
    text = _one_line(err)
    assert text.startswith(says), text
    assert "a box is a mapping name -> (low, high)" in text


@pytest.mark.parametrize(("bounds", "says"), [
    (("x", 1.0), "box 'b' low: 'x' (str) must be a number"),
    ((0.0, None), "box 'b' high: None (NoneType) must be a number"),
    ((True, 1.0), "box 'b' low: True (bool) must be a number"),
    ((1.0, 1.0), "box 'b': (1.0, 1.0): low must be below high"),
    ((2.0, 1.0), "box 'b': (2.0, 1.0): low must be below high"),
    ((float("nan"), 1.0), "box 'b' low: nan must be a finite number"),
    ((0.0, np.inf), "box 'b' high: inf must be a finite number"),
])
def test_a_bad_entry_of_the_box_is_named(bounds: tuple[Any, Any], says: str) -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box={"a": (0.0, 1.0), "b": bounds}, budget=5)
    assert _one_line(err) == says


def test_numpy_bounds_are_numbers_and_a_case_s_box_is_checked_alike() -> None:
    res = falsify(None, simulator=_disc, box={"a": np.array([0.0, 1.0]),
                                              "b": (np.int32(-2), np.float32(2))}, budget=5)
    assert list(res.box.lo) == [0.0, -2.0] and list(res.box.hi) == [1.0, 2.0]
    with pytest.raises(InputError) as err:
        falsify("cut_in", "RSS", [("v_ego", (70, 130))], budget=5)  # type: ignore[arg-type]
    assert _one_line(err).startswith("box: got a list; a box is a mapping")


# 3. what the simulator returns: numbers, one per vector; NaN only where allowed


def _nan_right(x: np.ndarray, seen: list[np.ndarray]) -> np.ndarray:
    """``_disc`` but NaN wherever a > 0.8; ``seen`` collects the rows answered NaN."""
    y = _disc(x)
    y[x[:, 0] > 0.8] = np.nan
    seen.extend(x[x[:, 0] > 0.8])
    return y


@pytest.mark.parametrize("stop_at", [None, 0.0])
def test_a_nan_is_an_error_that_names_its_parameter_vector(stop_at: float | None) -> None:
    seen: list[np.ndarray] = []
    with pytest.raises(InputError) as err:
        falsify(None, simulator=lambda x: _nan_right(x, seen), box=BOX, budget=200, seed=1,
                method="random", stop_at=stop_at)
    text = _one_line(err)
    a, b = seen[0].tolist()
    assert f"NaN at a={a!r}, b={b!r}" in text
    assert "nan='worst'" in text


def test_nan_worst_records_plus_infinity_counts_them_and_never_falsifies() -> None:
    seen: list[np.ndarray] = []
    res = falsify(None, simulator=lambda x: _nan_right(x, seen), box=BOX, budget=200, seed=1,
                  method="random", stop_at=None, nan="worst")
    values = np.array(res.history.values)
    assert res.nan_evaluations == len(seen) == int(np.isinf(values).sum()) > 0
    assert res.summary()["nan_evaluations"] == res.nan_evaluations
    assert np.all(values[np.isinf(values)] > 0)
    params = np.array(res.history.params)
    assert np.array_equal(np.isinf(values), params[:, 0] > 0.8)
    assert res.falsified and res.best_value < 0  # found elsewhere, as without the NaNs


def test_nan_takes_two_words_only() -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box=BOX, budget=5, nan="ignore")
    assert _one_line(err).startswith("nan: 'ignore' must be 'error'")


@pytest.mark.parametrize(("answer", "says"), [
    (lambda x: None, "the simulator returned None for"),
    (lambda x: [str(v) for v in x[:, 0]], "the simulator returned an array of <U"),
    (lambda x: _disc(x) < 0, "the simulator returned an array of bool"),
    (lambda x: [[1.0], [2.0, 3.0]], "the simulator returned a list for"),
    (lambda x: np.zeros((2, len(x) // 2)), "the simulator returned an array of shape (2, "),
    (lambda x: np.zeros(len(x) + 1), "the simulator returned 65 values for 64 parameter"),
])
def test_an_answer_that_is_no_value_per_vector_is_one_line(answer: Any, says: str) -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=answer, box=BOX, budget=64, method="random", stop_at=None)
    assert _one_line(err).startswith(says), str(err.value)


def test_a_column_or_a_row_of_values_is_one_value_per_vector() -> None:
    flat = falsify(None, simulator=_disc, box=BOX, budget=64, method="random", stop_at=None)
    for shape in ((-1, 1), (1, -1)):
        res = falsify(None, simulator=lambda x, s=shape: _disc(x).reshape(s), box=BOX,
                      budget=64, method="random", stop_at=None)
        assert res.history.values == flat.history.values


# 4. a black box stops at its first falsification unless told otherwise


@pytest.mark.parametrize("method", ["random", "sobol", "cmaes", "auto"])
def test_a_black_box_stops_at_its_first_falsification_by_default(method: str) -> None:
    calls: list[int] = []

    def counted(x: np.ndarray) -> np.ndarray:
        calls.append(len(x))
        return _disc(x)

    res = falsify(None, simulator=counted, box=BOX, budget=300, seed=2, method=method)
    assert res.falsified and res.first_falsification is not None
    # It ends with the batch that holds the first falsification; every point of it counted.
    assert res.first_falsification <= res.simulations == sum(calls) < 300
    assert res.simulations - res.first_falsification < calls[-1]
    first = res.first_falsification - 1
    assert res.history.values[first] < 0 <= min(res.history.values[:first], default=0.0)
    full = falsify(None, simulator=_disc, box=BOX, budget=300, seed=2, method=method,
                   stop_at=None)
    assert full.simulations == 300
    # The same run up to the stop: stopping changes nothing before it.
    assert full.history.values[: res.simulations] == res.history.values
    assert full.first_falsification == res.first_falsification


def test_stop_at_a_number_stops_below_it() -> None:
    res = falsify(None, simulator=_disc, box=BOX, budget=300, seed=2, method="random",
                  stop_at=-0.2)
    values = np.array(res.history.values)
    below = np.flatnonzero(values < -0.2)
    # It ends with the batch (of 64) that holds the first value below -0.2.
    assert below.size and res.simulations < 300 and res.simulations - below[0] <= 64
    assert res.simulations % 64 == 0 or res.simulations == 300
    assert res.first_falsification is not None and res.first_falsification <= below[0] + 1


def test_our_cases_still_spend_the_budget_by_default() -> None:
    res = falsify("cut_in", "RSS", None, budget=20, seed=1, method="random", replay=False)
    assert res.first_falsification is not None and res.first_falsification < 20
    assert res.simulations == 20


# 5. a start point and a scale


@pytest.mark.parametrize("method", ["random", "sobol", "cmaes"])
def test_the_start_point_is_the_first_evaluation_exactly(method: str) -> None:
    start = {"a": 0.1, "b": -1.7}  # (not exact through the unit cube of [-2, 2])
    res = falsify(None, simulator=_disc, box=BOX, budget=40, seed=4, method=method,
                  start=start, stop_at=None)
    assert res.history.stages[0] == "start" and res.history.stages.count("start") == 1
    assert res.history.params[0].tolist() == [0.1, -1.7]
    assert res.history.values[0] == _disc(np.array([[0.1, -1.7]]))[0]
    assert res.simulations == 40
    if method != "cmaes":  # (cmaes may centre its search on it)
        base = falsify(None, simulator=_disc, box=BOX, budget=39, seed=4, method=method,
                       stop_at=None)
        assert res.history.values[1:] == base.history.values


def test_a_falsifying_start_ends_a_black_box_s_run_at_once() -> None:
    res = falsify(None, simulator=_disc, box=BOX, budget=40, method="auto",
                  start={"a": 0.6, "b": 0.5})
    assert res.simulations == res.first_falsification == 1
    assert res.best_params == {"a": 0.6, "b": 0.5}


def test_the_method_sees_the_start_in_the_unit_cube_and_the_scale(
        monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[Problem] = []

    def spy(ev: Evaluator, rng: np.random.Generator, problem: Problem) -> None:
        seen.append(problem)
        ev(np.full((1, ev.box.dim), 0.5), "spy")

    monkeypatch.setitem(METHODS, "random", spy)
    falsify(None, simulator=_disc, box=BOX, budget=5, method="random",
            start={"a": 0.25, "b": 1.0}, scale=0.1)
    assert seen[0].start is not None and seen[0].start.tolist() == [0.25, 0.75]
    assert seen[0].scale == 0.1
    falsify(None, simulator=_disc, box=BOX, budget=5, method="random")
    assert seen[1].start is None and seen[1].scale is None


@pytest.mark.parametrize(("start", "says"), [
    ([0.1, 0.2], "start: got a list; expected a mapping parameter name -> value, one for "
                    "each of a, b"),
    ({"a": 0.1}, "start: no value for b; name every parameter of the box (a, b)"),
    ({"a": 0.1, "b": 0.0, "c": 1.0}, "start: unknown parameter 'c'; the box's are a, b"),
    ({"a": 1.5, "b": 0.0}, "start a=1.5: outside the box [0.0, 1.0]"),
    ({"a": "x", "b": 0.0}, "start a: 'x' (str) must be a number"),
    ({"a": float("nan"), "b": 0.0}, "start a: nan must be a finite number"),
])
def test_a_bad_start_is_one_line(start: Any, says: str) -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box=BOX, budget=5, start=start)
    assert _one_line(err) == says


@pytest.mark.parametrize("scale", [0, 0.0, -0.1, 1.01, float("nan"), True, "0.2"])
def test_a_scale_outside_zero_to_one_is_refused(scale: Any) -> None:
    with pytest.raises(InputError) as err:
        falsify(None, simulator=_disc, box=BOX, budget=5, scale=scale)
    assert _one_line(err).startswith("scale: ")


def test_a_case_s_start_and_scale_are_in_its_provenance_and_it_still_replays() -> None:
    start = {"v_ego": 100.0, "v_cut": 40.0, "dx0": 20.0, "v_lat": 1.0}
    res = falsify("cut_in", "TTC_rule", None, budget=4, seed=1, method="random",
                  start=start, scale=0.2, horizon=6.0)
    assert res.history.stages[0] == "start"
    assert [res.history.params[0][res.box.names.index(k)] for k in start] == list(start.values())
    doc = json.loads(json.dumps(cx.document(res)))
    assert doc["provenance"]["start"] == start and doc["provenance"]["scale"] == 0.2
    assert cx.replay(doc)[1]["identical"]
    plain = falsify("cut_in", "TTC_rule", None, budget=4, seed=1, method="random",
                    horizon=6.0)
    assert "start" not in plain.provenance and "scale" not in plain.provenance


@pytest.mark.parametrize(("argv", "says"), [
    (["--start", "v_ego"], "argument --start: 'v_ego' is not NAME=VALUE"),
    (["--start", "v_ego=1,v_ego=2"], "argument --start: v_ego is given twice"),
    (["--start", "v_ego=fast"], "argument --start: v_ego=fast: not a number"),
    (["--start", "v_ego=inf"], "argument --start: v_ego=inf: not a finite number"),
    (["--start", "v_ego=100"], "--start: no value for v_cut"),
    (["--start", "v_ego=500,v_cut=40,dx0=20,v_lat=1"], "--start v_ego=500.0: outside the box"),
    (["--scale", "0"], "argument --scale: 0 is not a number above 0 to 1"),
    (["--scale", "2"], "argument --scale: 2 is not a number above 0 to 1"),
])
def test_the_cli_s_start_and_scale_errors_name_the_option(
        argv: list[str], says: str, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["falsify", "cut_in", "--model", "RSS", "--budget", "3", *argv])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and says in err, err


# 6. a black-box user's import is light


def test_import_and_a_black_box_run_load_neither_models_nor_casadi() -> None:
    script = textwrap.dedent("""
        import sys
        import numpy as np

        HEAVY = ("casadi", "models", "models.ops", "models.rss", "cases.base", "cases.cut_in",
                 "verify.registry", "verify.api", "verify.falsify.simulator", "mpc", "scipy")

        def loaded():
            return [m for m in HEAVY if m in sys.modules]

        import verify.falsify
        assert not loaded(), loaded()
        res = verify.falsify.falsify(
            None, simulator=lambda x: x[:, 0] - 0.5, box={"a": (0.0, 1.0)}, budget=20,
            method="random")
        assert res.falsified, res.summary()
        assert not loaded(), loaded()
        from cases import CASES  # (the cases still load on first use)
        assert "cut_in" in CASES and "casadi" in sys.modules
        print("light")
    """)
    out = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.strip() == "light", out.stderr


# Found in review: one dimension, a simulator that writes into its argument, labels.


@pytest.mark.parametrize("method", ["auto", "cmaes", "auto/single-cmaes"])
def test_a_one_parameter_box_is_searched(method: str) -> None:
    """cma 4.x failed in one dimension when it clipped its step to the bounds."""
    def f(x: np.ndarray) -> np.ndarray:
        return np.abs(x[:, 0] - 0.37) - 0.001

    for seed in (0, 14):
        res = falsify(None, simulator=f, box={"a": (0.0, 1.0)}, budget=400, seed=seed,
                      method=method, scale=1.0)
        assert res.falsified and abs(res.best_params["a"] - 0.37) < 0.001


def test_a_simulator_that_writes_into_its_argument_does_not_change_the_record() -> None:
    def f(x: np.ndarray) -> np.ndarray:
        x *= 10.0
        return np.hypot(x[:, 0] - 3, x[:, 1] - 7) - 0.5

    res = falsify(None, simulator=f, box={"a": (0.0, 1.0), "b": (0.0, 1.0)}, budget=300,
                  seed=1)
    assert all(0.0 <= v <= 1.0 for p in res.history.params for v in p)
    assert res.falsified and np.hypot(res.best_params["a"] - 0.3,
                                      res.best_params["b"] - 0.7) < 0.05


def test_a_black_box_s_objective_is_a_label_and_its_threshold_is_zero() -> None:
    res = falsify(None, simulator=lambda x: x[:, 0] + 0.5, box={"a": (0.0, 1.0)}, budget=20,
                  objective="ttc")
    assert res.threshold == 0.0 and not res.falsified


def test_auto_without_its_global_arm_still_spends_the_budget_on_a_plateau() -> None:
    res = falsify(None, simulator=lambda x: np.ones(len(x)), box={"a": (0.0, 1.0),
                  "b": (0.0, 1.0)}, budget=500, seed=3, method="auto/no-global")
    assert res.simulations == 500


@pytest.mark.parametrize("kw,culprit", [({"margin": "0.5"}, "margin"),
                                         ({"smooth": "0.1"}, "smooth"),
                                         ({"method": ["auto"]}, "method"),
                                         ({"progress": 5}, "progress")])
def test_more_bad_arguments_are_one_line(kw: dict[str, object], culprit: str) -> None:
    with pytest.raises(InputError, match=culprit):
        falsify(None, simulator=lambda x: x[:, 0], box={"a": (0.0, 1.0)}, budget=10,
                **kw)  # type: ignore[arg-type]
