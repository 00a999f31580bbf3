"""Counterexamples that cannot lie (issue 21, point 2): every field of a counterexample file
tampered with, the file fuzzed, sizes that would hang a replay or an export, an export over
its own input, and the saved runs of ``bench falsify --resume`` damaged.

The promises (docs/falsification.md, "What replay checks"): a file that cannot be used exits
2 with one line naming the field, before any simulation; a well-formed file that does not
verify exits 1, the verdict first and then every problem; nothing tampered ever exits 0 or
gives a traceback; a saved run that is not valid in full is computed again, never reused.
Everything runs in-process, on a run of 12 simulations with a 6 s horizon."""

from __future__ import annotations

import copy
import json
import math
import os
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cases import InputError
from verify.bench import falsify as fb
from verify.cli import main
from verify.falsify import counterexample as cx
from verify.falsify import falsify
from verify.registry import get_case
from verify.report.files import json_ready

Path_ = tuple[Any, ...]


@pytest.fixture(scope="module")
def genuine() -> dict[str, Any]:
    """A falsified counterexample of TTC_rule on cut_in (a replay takes ~20 ms)."""
    res = falsify("cut_in", "TTC_rule", None, "robustness", budget=12, seed=1,
                  method="sobol", horizon=6.0)
    doc = json.loads(json.dumps(cx.document(res)))
    assert doc["falsified"] and cx.replay(doc)[1]["identical"]
    return doc


def paths(node: Any, prefix: Path_ = ()) -> Iterator[Path_]:
    """Every path in a JSON document, the inner ones first."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield (*prefix, k)
            yield from paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield (*prefix, i)
            yield from paths(v, (*prefix, i))


def at(doc: Any, path: Path_) -> Any:
    for key in path:
        doc = doc[key]
    return doc


def changed(doc: dict[str, Any], path: Path_, value: Any = None, delete: bool = False
            ) -> dict[str, Any]:
    out = copy.deepcopy(doc)
    parent = at(out, path[:-1])
    if delete:
        del parent[path[-1]]
    else:
        parent[path[-1]] = value
    return out


def is_exact(node: Any) -> bool:
    return isinstance(node, dict) and "hex" in node and "value" in node


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def assert_outcome(doc: dict[str, Any], expected: int, culprit: str, tmp: Path,
                   capsys: pytest.CaptureFixture[str], export: bool = True) -> None:
    """replay and export-xosc of ``doc``: the exit code, the culprit named (the one line of
    exit 2; a problem line of exit 1), no traceback, nothing exported but a verified file."""
    file = tmp / "ce.json"
    file.write_text(json.dumps(doc))
    target = tmp / "ce.xosc"
    commands = [["replay", str(file)]]
    if export:
        commands.append(["export-xosc", str(file), "--out", str(target)])
    for argv in commands:
        code, out, err = run_cli(argv, capsys)
        assert code == expected, (argv, out, err)
        assert "Traceback" not in out + err
        if expected == 2:
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith("cutin: error: ") \
                and culprit in lines[0], lines
            assert not out
        elif expected == 1:
            lines = out.splitlines()
            assert "DOES NOT VERIFY" in lines[0]
            assert any(line.startswith(f"  {culprit}") for line in lines[1:]), lines
    assert expected == 0 or not target.exists()
    if target.exists():
        target.unlink()


# -- every field, tampered -------------------------------------------------------------------

OPTIONAL = {("freq",)}
"""Deleting the rate is no tampering: files of the first writer have none (rate 1/dt)."""
FREE_OUT_OF_RANGE = {("objective", "threshold")}
"""A threshold far above the objective keeps ``falsified: true`` true (tested with one far
below instead)."""


def _wrong_type(value: Any) -> Any:
    return 7 if isinstance(value, str) else "x"


def _out_of_range(value: Any, path: Path_) -> Any:
    if path in FREE_OUT_OF_RANGE:
        return -1e300
    return 10**30 if isinstance(value, int) and not isinstance(value, bool) else 1e300


def _expected(path: Path_, how: str) -> int:
    """The exit code of a tampering: 2 where the file cannot be used, 1 where it is
    well-formed but does not verify."""
    if path[0] == "model_params" and len(path) > 1:
        # A missing parameter makes the file unusable; any other change does not verify.
        return 2 if how == "deleted" and len(path) == 2 else 1
    if how == "deleted":
        return 0 if path in OPTIONAL else 2
    if how == "wrong type":
        return 2
    # out of range
    repeated = {("provenance", "dt"), ("provenance", "margin"), ("objective", "threshold")}
    return 1 if path[-1] == "value" or path in repeated else 2


def _culprit(path: Path_, code: int = 2) -> str:
    """The field a message names: a decimal or a hex is named by its number's field."""
    if code == 1 and path == ("objective", "threshold"):
        return "falsified"  # (its problem: falsified is no longer what the value says)
    names = [str(k) for k in path]
    if path[0] == "model_params" and len(path) > 1:
        return "model_params"
    if names[-1] in ("value", "hex") and len(names) > 1:
        names = names[:-1]
    if path[:2] == ("provenance", "box"):
        names = names[:3]
    return ".".join(names)


def _leaves(doc: dict[str, Any]) -> list[Path_]:
    return [p for p in paths(doc) if not isinstance(at(doc, p), (dict, list))]


def test_every_field_deleted_of_wrong_type_or_out_of_range(
        genuine: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Each field of the file (the inner ones too: a whole block deleted or replaced), one at
    a time; the export is checked on every field's first tampering."""
    tried = 0
    for path in paths(genuine):
        value = at(genuine, path)
        hows = [("deleted", None, True), ("wrong type", _wrong_type(value), False)]
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            hows.append(("out of range", _out_of_range(value, path), False))
        for i, (how, new, delete) in enumerate(hows):
            code = _expected(path, how)
            if isinstance(value, (dict, list)):
                code = 2 if path[0] != "model_params" or len(path) == 1 else 1
                if path in OPTIONAL or (how == "deleted" and len(path) == 2
                                        and path[0] == "model_params"):
                    code = _expected(path, how)
            assert_outcome(changed(genuine, path, new, delete), code,
                           "" if code == 0 else _culprit(path, code), tmp_path, capsys,
                           export=i == 0)
            tried += 1
    assert tried > 150


def test_every_decimal_changed_beside_its_hex_and_every_hex_changed(
        genuine: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A decimal that is not its hex does not verify (the replay reads the hex); a hex changed
    with its decimal (a consistent forgery of the number) is caught by the replay."""
    exact = [p for p in paths(genuine) if is_exact(at(genuine, p))]
    assert len(exact) == 4 + 1 + 5  # the parameters, the objective, the measures
    case = get_case(genuine["case"])
    for path in exact:
        entry = at(genuine, path)
        x = float.fromhex(entry["hex"])
        if math.isfinite(x):
            decimal = changed(genuine, (*path, "value"), math.nextafter(x, math.inf))
            assert_outcome(decimal, 1, _culprit(path), tmp_path, capsys)
            assert_outcome(changed(genuine, (*path, "value"), None), 1, _culprit(path),
                           tmp_path, capsys, export=False)
        else:  # a non-finite number is written as null: any decimal beside it is a lie
            assert_outcome(changed(genuine, (*path, "value"), 1.0), 1, _culprit(path),
                           tmp_path, capsys)
        if path[0] == "params":  # moved to the far end of the searched box
            p = case.space[path[1]]
            lo, hi = genuine["provenance"]["box"][path[1]]
            y = lo if x - lo > hi - x else hi
            assert p.low <= y <= p.high
            culprit = ""  # the replay differs (in whichever measures it changes)
        else:
            y = x + 0.5 if math.isfinite(x) else 1.0
            culprit = "objective" if path == ("objective",) else ".".join(path[1:])
        forged = changed(genuine, path, {**entry, **cx.exact(y)})
        assert_outcome(forged, 1, culprit, tmp_path, capsys)
        bad_hex = changed(genuine, (*path, "hex"), "0x1.zzp+3")
        assert_outcome(bad_hex, 2, f"{_culprit(path)}.hex", tmp_path, capsys, export=False)


def test_dt_that_is_not_one_over_freq_and_inconsistent_steps_do_not_verify(
        genuine: dict[str, Any], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    # dt 0.05 beside freq 10: the run used 10 Hz, whatever the replay of its numbers says.
    doc = {**genuine, "dt": 0.05, "provenance": {**genuine["provenance"], "dt": 0.05}}
    assert_outcome(doc, 1, "dt: 0.05 s is not 1/freq", tmp_path, capsys)
    # a rate whose inverse is not dt (the writer's 1/freq)
    doc = {**genuine, "freq": 10.000001}
    assert_outcome(doc, 1, "dt: 0.1 s is not 1/freq", tmp_path, capsys)


@pytest.mark.parametrize("change, culprit", [
    ({"freq": 1e9}, "freq"),
    ({"freq": 1e-9}, "freq"),
    ({"dt": 1e-9}, "dt"),
    ({"steps": 10**30}, "steps"),
    ({"steps": 600_000}, "steps"),  # at dt 0.1: 60,000 s, beyond the longest horizon
    ({"provenance": {"steps": 10**30}}, "provenance.steps"),
    ({"provenance": {"budget": 10**30}}, "provenance.budget"),
])
def test_sizes_that_would_hang_are_refused_at_once(
        change: dict[str, Any], culprit: str, genuine: dict[str, Any], tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    doc = copy.deepcopy(genuine)
    for k, v in change.items():
        if isinstance(v, dict):
            doc[k].update(v)
        else:
            doc[k] = v
    t0 = time.perf_counter()
    assert_outcome(doc, 2, culprit, tmp_path, capsys)
    assert time.perf_counter() - t0 < 1.0


def test_model_parameters_in_full(genuine: dict[str, Any], tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    assert_outcome({**genuine, "model_params": {}}, 2, "model_params: missing", tmp_path,
                   capsys)
    extra = {**genuine, "model_params": {**genuine["model_params"], "gain": 2}}
    assert_outcome(extra, 1, "model_params: 'gain' is no parameter", tmp_path, capsys)
    # A boolean is no number (JSON's true is not 1).
    first = next(iter(genuine["model_params"]))
    typed = changed(genuine, ("model_params", first), True)
    assert_outcome(typed, 1, f"model_params.{first}", tmp_path, capsys)


def test_verdict_first_then_every_problem_and_json_keys(
        genuine: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = changed(genuine, ("params", "v_ego", "value"), 1.0)
    doc = changed(doc, ("measures", "robustness"), cx.exact(3.0))
    doc["falsified"] = False
    file = tmp_path / "ce.json"
    file.write_text(json.dumps(doc))
    code, out, _ = run_cli(["replay", str(file)], capsys)
    lines = out.splitlines()
    assert code == 1 and lines[0] == ("cut_in / TTC_rule: DOES NOT VERIFY (3 problems; "
                                      "replay DIFFERS)")
    assert [line.split(":")[0].strip() for line in lines[1:]] == [
        "params.v_ego", "falsified", "robustness"]
    code, out, _ = run_cli(["replay", str(file), "--json"], capsys)
    data = json.loads(out)
    assert code == 1 and {"identical", "differences", "objective", "contact",
                          "contact_time", "impact_speed", "robustness", "plot", "verdict",
                          "problems"} <= set(data)
    assert not data["identical"] and data["verdict"] == "does not verify"
    assert len(data["problems"]) == 3 and list(data["differences"]) == ["robustness"]
    code, out, _ = run_cli(["export-xosc", str(file), "--json"], capsys)
    data = json.loads(out)
    assert code == 1 and data["replay_identical"] is False and len(data["problems"]) == 3
    assert data["file"] is None and not file.with_suffix(".xosc").exists()
    # The genuine file: identical, no problem, exported.
    file.write_text(json.dumps(genuine))
    code, out, _ = run_cli(["replay", str(file), "--json"], capsys)
    assert code == 0 and json.loads(out)["problems"] == []
    code, out, _ = run_cli(["export-xosc", str(file), "--json"], capsys)
    data = json.loads(out)
    assert code == 0 and data["replay_identical"] and data["valid"] and data["problems"] == []
    assert Path(data["file"]).exists()


# -- fuzzing ---------------------------------------------------------------------------------

JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-10**20, 10**20)
    | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner,
                                                                  max_size=3),
    max_leaves=6)

INFORMATIONAL = {("provenance", k) for k in cx.INFORMATIONAL}


def _may_stay_identical(doc: dict[str, Any], path: Path_, value: Any) -> bool:
    """A change that tells no lie: the same data, a note on how the file was found, a
    threshold the objective is still below, or a searched box that still holds the point."""
    old = at(doc, path) if _exists(doc, path) else object()
    if cx.same_data(old, value) or path[:2] in INFORMATIONAL:
        return True
    if path == ("objective", "threshold"):
        return True  # checked against falsified by the checker itself
    return path[:2] == ("provenance", "box")


def _exists(doc: Any, path: Path_) -> bool:
    try:
        at(doc, path)
    except (KeyError, IndexError, TypeError):
        return False
    return True


@settings(max_examples=100, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture,
                                 HealthCheck.too_slow])
@given(data=st.data())
def test_fuzzed_documents_are_refused_or_do_not_verify(genuine: dict[str, Any],
                                                       data: st.DataObject) -> None:
    """Random JSON values at random places (or a place deleted): load and replay raise
    InputError, or the replay does not verify, or the change tells no lie."""
    all_paths = list(paths(genuine))
    path = data.draw(st.sampled_from(all_paths))
    old = at(genuine, path)
    delete = data.draw(st.booleans())
    if delete:
        value = None
    elif isinstance(old, float) and data.draw(st.booleans()):  # a near miss
        value = data.draw(st.sampled_from([math.nextafter(old, math.inf), old * 1.001,
                                           old + 1.0, -old, int(old)]))
    else:
        value = data.draw(JSON_VALUES)
    doc = changed(genuine, path, value, delete)
    with tempfile.TemporaryDirectory() as folder:
        file = Path(folder) / "ce.json"
        file.write_text(json.dumps(doc))
        try:
            check = cx.replay(cx.load(file))[1]
        except InputError as err:
            assert "\n" not in str(err)
            return
    if check["identical"]:
        assert (delete and path in OPTIONAL) or (
            not delete and _may_stay_identical(genuine, path, value)), (path, value)
    else:
        assert check["problems"] and all("\n" not in line for line in check["problems"])


@settings(max_examples=60, deadline=None)
@given(data=st.binary(max_size=200) | st.text(max_size=200).map(str.encode))
def test_fuzzed_bytes_are_refused_in_one_line(data: bytes) -> None:
    with tempfile.TemporaryDirectory() as folder:
        file = Path(folder) / "ce.json"
        file.write_bytes(data)
        with pytest.raises(InputError) as err:
            cx.load(file)
        assert "\n" not in str(err.value)


# -- export-xosc never overwrites its input --------------------------------------------------

def test_export_never_overwrites_its_input(genuine: dict[str, Any], tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str],
                                           monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    source = tmp_path / "ce.xosc"  # a counterexample named .xosc: the default target
    text = json.dumps(genuine)
    source.write_text(text)
    (tmp_path / "sub").mkdir()
    os.link(source, tmp_path / "hard.xosc")
    (tmp_path / "soft.xosc").symlink_to(source)
    for argv in (["export-xosc", "ce.xosc"],
                 ["export-xosc", "ce.xosc", "--out", "ce.xosc"],
                 ["export-xosc", "ce.xosc", "--out", "sub/../ce.xosc"],
                 ["export-xosc", "ce.xosc", "--out", str(source)],
                 ["export-xosc", "ce.xosc", "--out", "hard.xosc"],
                 ["export-xosc", "ce.xosc", "--out", "soft.xosc"]):
        code, _, err = run_cli(argv, capsys)
        assert code == 2 and "--out" in err and len(err.strip().splitlines()) == 1, argv
        assert source.read_text() == text and (tmp_path / "hard.xosc").read_text() == text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ce.xosc", "hard.xosc",
                                                          "soft.xosc", "sub"]


# -- bench falsify's saved runs --------------------------------------------------------------

RUN = ("cut_in", "TTC_rule", "robustness", "random", 8, 0)
DENSE = ("cut_in", "TTC_rule", "robustness", 64)


@pytest.fixture(scope="module")
def store_files(tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[fb.RunStore, dict[str, Any], dict[str, Any]]:
    store = fb.RunStore(tmp_path_factory.mktemp("runs"), fb.source_digest())
    run = fb._run(RUN, store)
    dense = fb._dense(DENSE, store)
    return store, run, dense


def _same_result(a: dict[str, Any], b: dict[str, Any]) -> bool:
    def plain(x: Any) -> Any:
        return json.loads(json.dumps(json_ready(x)))

    return (a.keys() == b.keys() and all(
        np.array_equal(a[k], b[k]) if k == "values" else plain(a[k]) == plain(b[k])
        for k in a))


def _reseal(doc: dict[str, Any]) -> dict[str, Any]:
    """A forger's edit: the content digest computed again (the checks behind it hold)."""
    return {**doc, "content_sha256": fb.content_digest(doc)}


def _tampered_runs(run: dict[str, Any]) -> list[tuple[str, Any, str]]:
    values = run["values_hex"]
    return [
        ("shortened values_hex", {**run, "values_hex": values[:-1]}, "simulations"),
        ("a value changed", {**run, "values_hex": [(-7.25).hex(), *values[1:]]},
         "best value"),
        ("values_hex empty", {**run, "values_hex": []}, "values_hex"),
        ("values_hex longer than the budget", {**run, "values_hex": values * 2},
         "values_hex"),
        ("values_hex not hex", {**run, "values_hex": ["x", *values[1:]]}, "values_hex"),
        ("values_hex not a list", {**run, "values_hex": "0x1p+0"}, "values_hex"),
        ("threshold decimal changed", {**run, "threshold": {**run["threshold"], "value": 1.0}},
         "threshold"),
        ("threshold of wrong type", {**run, "threshold": "x"}, "threshold"),
        ("seconds negative", {**run, "seconds": cx.exact(-1.0)}, "seconds"),
        ("counterexample decimal changed",
         changed(run, ("counterexample", "params", "v_ego", "value"), 1.0), "params.v_ego"),
        ("counterexample of another seed",
         changed(run, ("counterexample", "provenance", "seed"), 3), "seed"),
        ("counterexample without its measures",
         changed(run, ("counterexample", "measures"), delete=True), "measures"),
        ("counterexample model parameters changed",
         changed(run, ("counterexample", "model_params", "ttc_threshold"), 9.0),
         "model_params"),
        ("counterexample not an object", {**run, "counterexample": []}, "counterexample"),
        ("a key missing", {k: v for k, v in run.items() if k != "seconds"}, "seconds"),
        ("a key added", {**run, "min": cx.exact(0.0)}, "min"),
        ("another task", {**run, "task": [*run["task"][:-1], True]}, "task"),
        ("another format", {**run, "format": "cutin-bench-run/1"}, "format"),
        ("other code", {**run, "source_digest": "0" * 64}, "other code"),
    ]


def _tampered_dense(dense: dict[str, Any]) -> list[tuple[str, Any, str]]:
    low = float.fromhex(dense["min"]["hex"])
    return [
        ("min changed with its hex", {**dense, "min": cx.exact(low - 1.0)},
         "not the objective at argmin"),
        ("min decimal changed", {**dense, "min": {**dense["min"], "value": low - 1.0}},
         "min"),
        ("min above the threshold although points fail",
         {**dense, "min": cx.exact(5.0)}, "disagree"),
        ("fraction no count", {**dense, "fraction": cx.exact(0.3333)}, "fraction"),
        ("fraction above 1", {**dense, "fraction": cx.exact(1.5)}, "fraction"),
        ("argmin outside the box",
         {**dense, "argmin": [cx.exact(1e6), *dense["argmin"][1:]]}, "argmin"),
        ("argmin shortened", {**dense, "argmin": dense["argmin"][:-1]}, "argmin"),
        ("min of wrong type", {**dense, "min": 1.0}, "min"),
        ("a key missing", {k: v for k, v in dense.items() if k != "argmin"}, "argmin"),
    ]


def test_saved_runs_read_back_exactly(
        store_files: tuple[fb.RunStore, dict[str, Any], dict[str, Any]]) -> None:
    store, run, dense = store_files
    assert _same_result(store.load(RUN) or {}, run)
    assert _same_result(store.load(DENSE) or {}, dense)


@pytest.mark.parametrize("kind", ["run", "dense"])
def test_tampered_saved_runs_are_never_reused(
        kind: str, store_files: tuple[fb.RunStore, dict[str, Any], dict[str, Any]],
        capsys: pytest.CaptureFixture[str]) -> None:
    store, _, _ = store_files
    task = RUN if kind == "run" else DENSE
    path = store._path(task)
    original = path.read_bytes()
    saved = json.loads(original)
    cases = _tampered_runs(saved) if kind == "run" else _tampered_dense(saved)
    try:
        for what, doc, reason in cases:
            # As edited (the content digest notices), and resealed by a forger (the field's
            # own check does).
            for sealed in (False, True):
                path.write_text(json.dumps(_reseal(doc) if sealed else doc))
                assert store.load(task) is None, (what, sealed)
                err = capsys.readouterr().err
                assert f"{path}: not reused (" in err and "computed again" in err, what
                if sealed and reason is not None:
                    assert reason in err, (what, err)
        for garbage in (b"", b"\x00\xff", b"[1, 2]", b"{" * 100, b'{"format": 1}',
                        b"not json", json.dumps(saved).encode()[:-10]):
            path.write_bytes(garbage)
            assert store.load(task) is None
            assert f"{path}" in capsys.readouterr().err
        path.unlink()
        path.mkdir()  # not a file at all
        assert store.load(task) is None and "not reused" in capsys.readouterr().err
        path.rmdir()
    finally:
        path.write_bytes(original)
    assert store.load(task) is not None


def test_a_tampered_saved_run_is_computed_again(
        store_files: tuple[fb.RunStore, dict[str, Any], dict[str, Any]],
        capsys: pytest.CaptureFixture[str]) -> None:
    """Through the bench's own reuse path: the shortened run is recomputed (and saved again,
    valid), the valid one is reused."""
    store, run, _ = store_files
    path = store._path(RUN)
    saved = json.loads(path.read_text())
    path.write_text(json.dumps(_reseal({**saved, "values_hex": saved["values_hex"][:3]})))
    other = ("cut_in", "TTC_rule", "robustness", "random", 8, 1)
    fb._run(other, store)
    results = list(fb._map(fb._run, [RUN, other], 1, "runs", store, resume=True))
    err = capsys.readouterr().err
    assert "1 of 2 reused" in err and f"{path}: not reused" in err
    assert np.array_equal(results[0]["values"], run["values"])
    assert _same_result(store.load(RUN) or {}, {**run, "seconds": results[0]["seconds"]})


def test_export_refuses_a_folder_as_its_target(genuine: dict[str, Any], tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    source = tmp_path / "ce.json"
    source.write_text(json.dumps(genuine))
    (tmp_path / "x.xosc").mkdir()
    code, _, err = run_cli(["export-xosc", str(source), "--out", str(tmp_path / "x.xosc")],
                           capsys)
    assert code == 2 and "--out" in err and "folder" in err


def test_bench_counterexamples_refuses_a_file_that_does_not_verify(
        data_dir: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    doc = json.loads((data_dir / "counterexamples" / "cut_in_RSS_avoidable.json").read_text())
    doc["measures"]["impact_speed"]["value"] = 1.0  # the table would show it
    (tmp_path / "ce.json").write_text(json.dumps(doc))
    code, out, err = run_cli(["bench", "counterexamples", "--dir", str(tmp_path)], capsys)
    lines = err.strip().splitlines()
    assert code == 2 and not out and len(lines) == 1
    assert "ce.json: does not verify (measures.impact_speed: value 1.0" in lines[0]


def test_an_unknown_field_is_refused(genuine: dict[str, Any]) -> None:
    """As a certificate's: a field the reader does not know is a field nobody checked."""
    assert set(genuine) == set(cx.FIELDS)
    doc = json.loads(json.dumps(genuine)) | {"verified_by": "me"}
    with pytest.raises(InputError, match="verified_by: not a field of a counterexample"):
        cx.check(doc)
