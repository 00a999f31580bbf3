"""Certificates that cannot lie: forged, tampered and fuzzed certificates are refused.

A certificate is refused with exit 2 and one line naming the field when it cannot be used, and
rejected with exit 1 (the verdict first, then every problem) when it does not verify: its boxes
do not tile the root box exactly, a stated volume is not the boxes', a SAFE or UNSAFE box does
not re-prove, or its content does not match its digest.  The forgers below recompute the digest
(anyone can): the cover check and the re-proof stop them.
"""

from __future__ import annotations

import copy
import itertools
import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cases.base import InputError
from verify.certify import certificate as certificate_module
from verify.certify import schema, tiling
from verify.certify.certificate import check, document, parse
from verify.certify.schema import FORMAT, content_digest
from verify.certify.search import certify
from verify.certify.tiling import check_tiling
from verify.cli import main
from verify.registry import get_case

ISSUE_BOX = {"v_ego": (90.0, 110.0), "v_cut": (30.0, 60.0), "dx0": (1.0, 60.0),
             "v_lat": (0.5, 1.5)}
"""The box of the issue's forgery (its genuine certificate: 66.7% safe, 17.5% unsafe)."""


@pytest.fixture(scope="module")
def genuine() -> dict[str, Any]:
    """A genuine certificate of the issue's box, through JSON (a second's search)."""
    cert = certify(get_case("cut_in"), "RSS", ISSUE_BOX, max_evaluations=600, workers=1)
    doc: dict[str, Any] = json.loads(json.dumps(document(cert)))
    assert all(doc["boxes"][v] for v in ("safe", "unsafe", "undecided"))
    return doc


@pytest.fixture(scope="module")
def quick() -> dict[str, Any]:
    """A genuine certificate that re-proves in milliseconds (the cut-in vehicle is faster:
    every box is SAFE by 'receding' within a few steps), for the tests that check hundreds."""
    box = {"v_ego": (60.0, 70.0), "v_cut": (100.0, 130.0), "dx0": (30.0, 60.0)}
    cert = certify(get_case("cut_in"), "RSS", box, max_evaluations=256, workers=1)
    doc: dict[str, Any] = json.loads(json.dumps(document(cert)))
    assert check(doc).ok and len(doc["boxes"]["safe"]) == 256
    return doc


def resign(doc: dict[str, Any]) -> dict[str, Any]:
    """What any forger can do: state the volumes of the forged boxes and recompute the digest
    (unkeyed), so that only the cover check and the re-proof stand in the way."""
    parsed = parse(doc)
    shares = {v: math.fsum(certificate_module.box_volumes(parsed.boxes[v], parsed.root))
              for v in parsed.boxes}
    doc["volume"] = shares
    doc["sha256"] = content_digest(doc, parsed.boxes, parsed.reasons)
    return doc


def run_check(doc: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str],
              *extra: str) -> tuple[int, str, str]:
    path = tmp_path / "certificate.json"
    path.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    code = main(["check-certificate", str(path), *extra])
    out, err = capsys.readouterr()
    assert "Traceback" not in out + err
    return code, out, err


def rejected(doc: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]
             ) -> list[str]:
    """The problems of a certificate that must be rejected (exit 1, the verdict first)."""
    code, out, err = run_check(doc, tmp_path, capsys)
    assert code == 1, (out, err)
    lines = out.splitlines()
    assert lines[0].startswith("REJECTED: ") and "does not verify" in lines[0]
    assert len(lines) > 1
    return [line.strip() for line in lines[1:]]


def refused(doc: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> str:
    """The one-line error of a certificate that cannot be used (exit 2)."""
    code, out, err = run_check(doc, tmp_path, capsys)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("cutin: error: "), err
    return lines[0]


def test_the_genuine_certificate_is_accepted(genuine: dict[str, Any], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_check(genuine, tmp_path, capsys, "--json")
    assert code == 0
    report = json.loads(out)
    assert {"ok", "problems", "checked", "failed", "volume", "seconds", "file"} <= set(report)
    assert report["ok"] and report["tiling"] and report["sha256"] == genuine["sha256"]
    assert report["volume"] == pytest.approx(genuine["volume"], abs=1e-15)


# --- the issue's forgeries ----------------------------------------------------------------------


def largest_safe(doc: dict[str, Any]) -> list[Any]:
    def volume(row: list[Any]) -> float:
        return math.prod(b - a for a, b in zip(row[0], row[1]))
    return max(doc["boxes"]["safe"], key=volume)


def test_copies_of_the_largest_safe_box_are_rejected(genuine: dict[str, Any], tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    """The issue's forgery: every box replaced by the largest SAFE box, a safe volume of 1.
    Every copy re-proves, so only the cover check can reject it."""
    doc = copy.deepcopy(genuine)
    best = largest_safe(doc)
    n = sum(len(rows) for rows in doc["boxes"].values())
    doc["boxes"] = {"safe": [copy.deepcopy(best) for _ in range(n)], "unsafe": [],
                    "undecided": []}
    resign(doc)
    doc["volume"] = {"safe": 1.0, "unsafe": 0.0, "undecided": 0.0}
    doc["sha256"] = content_digest(doc, parse(doc).boxes, parse(doc).reasons)
    problems = rejected(doc, tmp_path, capsys)
    assert any(f"{n - 1:,} duplicated box(es)" in p for p in problems), problems
    assert any("do not tile the root box: they overlap" in p for p in problems), problems
    assert any("stated safe volume 1.0" in p for p in problems), problems
    assert not any("not re-proven" in p for p in problems)  # each copy is a sound box


def test_undecided_boxes_replaced_by_safe_copies_are_rejected(
        genuine: dict[str, Any], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The issue's second forgery: each undecided box replaced by a SAFE box of the same shape
    (from elsewhere in the root box), the volumes restated: it claimed 78.4% safe."""
    doc = copy.deepcopy(genuine)
    by_shape = {tuple(b - a for a, b in zip(r[0], r[1])): r for r in doc["boxes"]["safe"]}
    kept, moved = [], 0
    for row in doc["boxes"]["undecided"]:
        twin = by_shape.get(tuple(b - a for a, b in zip(row[0], row[1])))
        if twin is None:
            kept.append(row)
        else:
            doc["boxes"]["safe"].append(copy.deepcopy(twin))
            moved += 1
    assert moved > 10
    doc["boxes"]["undecided"] = kept
    problems = rejected(resign(doc), tmp_path, capsys)
    assert any("duplicated box(es)" in p for p in problems), problems
    assert any("do not tile the root box" in p for p in problems), problems
    assert any("first corner where the boxes' corners do not cancel: v_ego=" in p
               for p in problems), problems


def edit(doc: dict[str, Any], how: str) -> dict[str, Any]:
    doc = copy.deepcopy(doc)
    boxes = doc["boxes"]
    if how == "duplicate":
        boxes["safe"].append(copy.deepcopy(boxes["safe"][3]))
    elif how == "remove":
        del boxes["undecided"][5]
    elif how == "shift":  # moved by its own width along v_ego, past the root's high end
        row = boxes["undecided"][0]
        row[0][0], row[1][0] = 110.0, 110.0 + (row[1][0] - row[0][0])
    elif how == "volume":
        doc["volume"]["safe"] = 0.5
    elif how == "flip":
        boxes["safe"].append(boxes["unsafe"].pop(0))
    elif how == "widen":  # a SAFE box grown over its neighbours
        boxes["safe"][0][1] = list(doc["root"]["hi"])
    return doc


@pytest.mark.parametrize("how, expected", [
    ("duplicate", ["1 duplicated box(es) (first: safe #100 is safe #3 again)",
                   "do not tile the root box: they overlap"]),
    ("remove", ["do not tile the root box: they leave a gap"]),
    ("shift", ["1 box(es) not inside the root box (first: undecided #0 v_ego=110.0:",
               "do not tile the root box: they leave a gap"]),
    ("volume", ["stated safe volume 0.5 is not the boxes'"]),
    ("flip", ["1 safe box(es) not re-proven (first: safe #100)",
              "safe box(es) with a reason that is no SAFE one's"]),
    ("widen", ["do not tile the root box: they overlap", "safe box(es) not re-proven"]),
])
def test_each_forgery_is_rejected_with_its_problem(genuine: dict[str, Any], how: str,
                                                   expected: list[str], tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]
                                                   ) -> None:
    doc = edit(genuine, how)
    assert content_digest(doc, parse(doc).boxes, parse(doc).reasons) != doc["sha256"]
    forged = resign(doc)
    if how == "volume":
        forged["volume"]["safe"] = 0.5
        forged["sha256"] = content_digest(forged, parse(forged).boxes, parse(forged).reasons)
    problems = rejected(forged, tmp_path, capsys)
    assert not any("digest" in p for p in problems)
    for text in expected:
        assert any(text in p for p in problems), (text, problems)


def test_an_edit_is_named_by_the_digest(quick: dict[str, Any], tmp_path: Path,
                                        capsys: pytest.CaptureFixture[str]) -> None:
    """Accidental edits (here the stated seconds) are named; a forger recomputes the digest."""
    doc = copy.deepcopy(quick)
    doc["seconds"] += 1.0
    assert rejected(doc, tmp_path, capsys) == [
        "the content does not match its digest (edited since it was written): sha256 "
        f"{content_digest(doc, parse(doc).boxes, parse(doc).reasons)[:16]}..., the file "
        f"states {quick['sha256'][:16]}..."]


def test_an_old_certificate_without_a_digest_is_refused(genuine: dict[str, Any],
                                                       tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    doc = copy.deepcopy(genuine)
    doc["format"] = "cutin-certificate/1"
    del doc["sha256"]
    assert "certify again" in refused(doc, tmp_path, capsys)


# --- every field tampered: deleted, of a wrong type, out of range -------------------------------


def paths(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    """Every path into the document's header, and into the first box row of each verdict."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for key, value in doc.items():
            if prefix == () and key == "boxes":
                out.append(("boxes",))
                for v in value:
                    out.append(("boxes", v))
                    out += paths(value[v][0], ("boxes", v, 0)) if value[v] else []
            else:
                out += paths(value, (*prefix, key))
    elif isinstance(doc, list):
        for i, value in enumerate(doc):
            out += paths(value, (*prefix, i))
    return out


def at(doc: Any, path: tuple[Any, ...]) -> Any:
    for key in path:
        doc = doc[key]
    return doc


def wrong_type(value: Any) -> Any:
    if isinstance(value, bool):
        return 1
    if isinstance(value, (int, float)):
        return str(value)
    if isinstance(value, str):
        return 7
    if isinstance(value, list):
        return {"0": value}
    if isinstance(value, dict):
        return list(value.values())
    return True


def out_of_range(value: Any) -> Any:
    if isinstance(value, bool):
        return not value
    if isinstance(value, int):
        return -(10**30)
    if isinstance(value, float):
        return -1e300
    if isinstance(value, str):
        return value + "x"
    if isinstance(value, list):
        return value + value[:1] if value else [0]
    if isinstance(value, dict):
        return {**value, "extra": 0}
    return 0


@pytest.mark.parametrize("change", ["delete", "type", "range"])
def test_every_field_tampered_is_refused_or_rejected(quick: dict[str, Any], change: str,
                                                     tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]
                                                     ) -> None:
    """Exit 2 with one line naming the field, or exit 1 naming the problem: never a traceback,
    never accepted."""
    seen = 0
    for path in paths(quick):
        doc = copy.deepcopy(quick)
        parent, key = at(doc, path[:-1]), path[-1]
        if change == "delete":
            del parent[key]
        else:
            parent[key] = (wrong_type if change == "type" else out_of_range)(parent[key])
        code, out, err = run_check(doc, tmp_path, capsys)
        name = str(path[1] if path[0] == "boxes" and len(path) > 1 else path[0])
        if code == 2:
            assert len(err.strip().splitlines()) == 1
            assert name in err or path[0] == "format", (path, err)
        else:
            assert code == 1, (path, change, out)
            assert out.startswith("REJECTED: ")
            problems = out.splitlines()[1:]
            # (an edit the schema allows still changes the content: its digest names it)
            assert any("digest" in p or name in p for p in problems), (path, problems)
        seen += 1
    assert seen > 50


@pytest.mark.parametrize("path, value, culprit", [
    (("model_params", "response_time"), "0.75", "model_params.response_time"),
    (("model_params", "response_time"), [0.75], "model_params.response_time"),
    (("model_params", "response_time"), True, "model_params.response_time"),
    (("model_params", "extra"), 1.0, "model_params.extra"),
    (("boxes", "safe", 0, 0, 1), "30.0", "boxes.safe[0][0][1]"),
    (("boxes", "safe", 0, 0, 1), True, "boxes.safe[0][0][1]"),
    (("boxes", "safe", 0, 1, 1), 10**400, "boxes.safe[0][1][1]"),
    (("boxes", "safe", 0, 2), 7, "boxes.safe[0][2]"),
    (("boxes", "safe", 0, 2), 1.0, "boxes.safe[0][2]"),
    (("boxes", "unsafe", 0, 0), [1.0, 2.0], "boxes.unsafe[0][0]"),
    (("settings", "n_steps"), True, "settings.n_steps"),
    (("settings", "fork"), 1, "settings.fork"),
    (("settings", "n_steps"), 10**30, "settings.n_steps"),
    (("plugin",), {"spec": "x"}, "plugin"),
    (("dt",), 0.05, "dt"),
    (("horizon",), 35.9, "horizon"),
    (("root", "hi", 0), 1e300, "root"),
    (("seconds",), -1.0, "seconds"),
    (("evaluations",), -1, "evaluations"),
    (("volume", "safe"), "1", "volume.safe"),
    (("reasons",), ["none"], "reasons"),
    (("surprise",), 1, "surprise"),
])
def test_wrong_types_inside_are_one_line(genuine: dict[str, Any], path: tuple[Any, ...],
                                         value: Any, culprit: str, tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    doc = copy.deepcopy(genuine)
    at(doc, path[:-1])[path[-1]] = value
    assert culprit in refused(doc, tmp_path, capsys)


def test_sizes_over_their_limits_are_refused(genuine: dict[str, Any], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str],
                                             monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(schema, "MAX_CERTIFICATE_BOXES", 100)
    assert "more than the limit of 100" in refused(genuine, tmp_path, capsys)
    monkeypatch.undo()
    from verify.cli import certify as cli_certify
    monkeypatch.setattr(cli_certify, "MAX_CERTIFICATE_BYTES", 1000)
    assert "larger than the limit of 1,000 bytes" in refused(genuine, tmp_path, capsys)
    assert "nested deeper" in refused("[" * 100 + "]" * 100, tmp_path, capsys)


# --- fuzzing: random JSON values at random paths --------------------------------------------------

JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-(10**20), 10**20)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=5),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=4), inner,
                                                                 max_size=4),
    max_leaves=8)


def every_path(doc: Any, prefix: tuple[Any, ...] = ()) -> list[tuple[Any, ...]]:
    out = [prefix] if prefix else []
    items = doc.items() if isinstance(doc, dict) else enumerate(doc) \
        if isinstance(doc, list) else ()
    for key, value in items:
        out += every_path(value, (*prefix, key))
    return out


_PATHS: dict[str, list[tuple[Any, ...]]] = {}


def mutate(doc: dict[str, Any], data: st.DataObject) -> dict[str, Any]:
    """One random path: deleted, or a random JSON value there (paths into every box row)."""
    every = _PATHS.setdefault(doc["sha256"], every_path(doc))
    doc = json.loads(json.dumps(doc))  # (a faster deep copy)
    path = every[data.draw(st.integers(0, len(every) - 1))]
    parent, key = at(doc, path[:-1]), path[-1]
    if data.draw(st.booleans(), "delete") and not isinstance(parent, list):
        del parent[key]
    else:
        parent[key] = data.draw(JSON, "value")
    return doc


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_parse_of_a_mutated_document_refuses_or_reads(quick: dict[str, Any],
                                                      data: st.DataObject) -> None:
    doc = mutate(quick, data)
    try:
        parsed = parse(doc)
    except InputError as err:
        assert "\n" not in str(err) and str(err).startswith("certificate: ")
        return
    assert parsed.boxes["safe"].dtype == np.float64  # typed, whatever was substituted


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data())
def test_check_of_a_mutated_document_never_accepts_a_change(quick: dict[str, Any],
                                                            data: st.DataObject) -> None:
    doc = mutate(quick, data)
    try:
        report = check(doc)
    except InputError as err:
        assert "\n" not in str(err)
        return
    assert not report.ok or doc == quick, report.problems


# --- the tiling checker against brute force -------------------------------------------------------


def brute_force_tiles(lo: np.ndarray, hi: np.ndarray, root_lo: np.ndarray,
                      root_hi: np.ndarray) -> bool:
    """Every box inside the root box with a positive width where the root has one, equal to it
    where it has none, and every cell of the grid of all bounds in exactly one box."""
    span = root_hi > root_lo
    if not np.all((lo >= root_lo) & (hi <= root_hi)):
        return False
    if not np.all(np.where(span, hi > lo, (lo == root_lo) & (hi == root_hi))):
        return False
    dims = np.flatnonzero(span)
    grids = [np.unique(np.concatenate([lo[:, k], hi[:, k], [root_lo[k], root_hi[k]]]))
             for k in dims]
    for cell in itertools.product(*[range(len(g) - 1) for g in grids]):
        point = np.array([0.5 * (g[c] + g[c + 1]) for g, c in zip(grids, cell)])
        inside = np.all((lo[:, dims] <= point) & (point < hi[:, dims]), axis=1)
        if inside.sum() != 1:
            return False
    return True


@st.composite
def tilings(draw: st.DrawFn) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A guillotine tiling of a small box (some sides of zero width), then maybe corrupted."""
    d = draw(st.integers(1, 3))
    root_lo = np.array(draw(st.lists(st.sampled_from([0.0, 1.0, -2.5]), min_size=d,
                                     max_size=d)))
    width = np.array(draw(st.lists(st.sampled_from([0.0, 1.0, 4.0]), min_size=d, max_size=d)))
    width[draw(st.integers(0, d - 1))] = 2.0  # (at least one side spans)
    root_hi = root_lo + width
    boxes = [(root_lo.copy(), root_hi.copy())]
    for _ in range(draw(st.integers(0, 7))):
        i = draw(st.integers(0, len(boxes) - 1))
        a, b = boxes.pop(i)
        k = draw(st.sampled_from(list(np.flatnonzero(width > 0))))
        cut = a[k] + (b[k] - a[k]) * draw(st.sampled_from([0.25, 0.5, 0.75]))
        upper, lower = b.copy(), a.copy()
        upper[k], lower[k] = cut, cut
        boxes += [(a, upper), (lower, b)]
    lo, hi = np.array([x for x, _ in boxes]), np.array([y for _, y in boxes])
    how = draw(st.sampled_from(["none", "drop", "duplicate", "shift", "flatten", "grow"]))
    j, k = draw(st.integers(0, len(boxes) - 1)), draw(st.integers(0, d - 1))
    if how == "drop" and len(boxes) > 1:
        lo, hi = np.delete(lo, j, axis=0), np.delete(hi, j, axis=0)
    elif how == "duplicate":
        lo, hi = np.concatenate([lo, lo[j:j + 1]]), np.concatenate([hi, hi[j:j + 1]])
    elif how == "shift":
        step = draw(st.sampled_from([-1.0, -0.5, 0.5, 1.0]))
        lo[j, k] += step
        hi[j, k] += step
    elif how == "flatten":
        hi[j, k] = lo[j, k]
    elif how == "grow":
        hi[j, k] += draw(st.sampled_from([0.5, 1.0]))
    return lo, hi, root_lo, root_hi


@pytest.mark.parametrize("mode", ["packed", "rows", "groups"])
@settings(max_examples=150, deadline=None)
@given(case=tilings())
def test_the_tiling_check_agrees_with_brute_force(
        case: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray], mode: str) -> None:
    lo, hi, root_lo, root_hi = case
    with pytest.MonkeyPatch.context() as patch:
        if mode == "rows":  # ranks that do not fit in one int64 are compared as rows
            patch.setattr(tiling, "PACKED_BITS", 0)
        if mode == "groups":  # a certificate too large to sort at once, in groups
            patch.setattr(tiling, "CORNERS_PER_GROUP", 1)
        found = check_tiling(lo, hi, root_lo, root_hi)
    assert found.exact == brute_force_tiles(lo, hi, root_lo, root_hi)
    if found.corner is not None:
        assert found.weight != 0
        # the boxes that have that corner are the boxes whose bounds contain it
        span = root_hi > root_lo
        c = np.array(found.corner)
        meets = np.all(((lo == c) | (hi == c)) | ~span, axis=1)
        assert set(found.at_corner.tolist()) <= set(np.flatnonzero(meets).tolist())


def test_a_fixed_parameter_is_the_root_s_in_every_box(tmp_path: Path,
                                                      capsys: pytest.CaptureFixture[str]
                                                      ) -> None:
    box = {"v_ego": (60.0, 70.0), "v_cut": (100.0, 130.0), "dx0": (30.0, 60.0),
           "v_lat": (1.0, 1.0)}
    cert = certify(get_case("cut_in"), "RSS", box, max_evaluations=256, workers=1)
    doc: dict[str, Any] = json.loads(json.dumps(document(cert)))
    assert check(doc).ok
    doc["boxes"]["safe"][0][1][3] = 1.25  # v_lat 1:1.25 in a root of v_lat 1:1
    problems = rejected(resign(doc), tmp_path, capsys)
    assert problems[0].startswith("1 box(es) not inside the root box (first: safe #0 ")
    doc["boxes"]["safe"][0][1][3] = 1.0
    doc["boxes"]["safe"][1][1][0] = doc["boxes"]["safe"][1][0][0]  # zero width in v_ego
    problems = rejected(resign(doc), tmp_path, capsys)
    assert problems[0].startswith("1 box(es) of zero width in a parameter the root box spans")
    assert any("they leave a gap" in p for p in problems)


def test_a_root_of_zero_width_is_tiled_by_itself_alone() -> None:
    point = np.array([1.0, 2.0])
    one = check_tiling(point[None, :], point[None, :], point, point)
    assert one.exact
    two = check_tiling(np.stack([point, point]), np.stack([point, point]), point, point)
    assert not two.exact and two.weight == 1 and two.duplicates.tolist() == [[0, 1]]
    other = check_tiling(point[None, :] + 1, point[None, :] + 1, point, point)
    assert not other.exact and other.outside.tolist() == [0] and other.weight == -1


def test_the_digest_covers_every_number(genuine: dict[str, Any]) -> None:
    """1 and 1.0 as a bound read as the same number and hash alike; any other change does not
    (the digest is of the numbers, not the text)."""
    doc = copy.deepcopy(genuine)
    row = doc["boxes"]["safe"][0]
    row[0][2] = int(row[0][2]) if float(row[0][2]).is_integer() else row[0][2]
    parsed = parse(doc)
    assert content_digest(doc, parsed.boxes, parsed.reasons) == genuine["sha256"]
    row[0][2] = math.nextafter(float(row[0][2]), math.inf)
    parsed = parse(doc)
    assert content_digest(doc, parsed.boxes, parsed.reasons) != genuine["sha256"]
    assert FORMAT == "cutin-certificate/2"
