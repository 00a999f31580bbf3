"""Counterexamples of the recorded_cut_in case found with ``--events``: the file records the
events file's digest, and replay and export-xosc insist on that file (docs/replay.md)."""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from cases import InputError
from cases.recorded_cut_in import CASE, closed_form_event, event_index
from verify.cli import main
from verify.cli.common import events_case, file_sha256
from verify.falsify import counterexample as cx
from verify.falsify.search import falsify
from verify.highd.events import write_events

POINTS = [  # (v_ego km/h, v_cut km/h, dx0 m, v_lat m/s)
    (100.0, 60.0, 10.0, 1.0), (120.0, 80.0, 30.0, 1.5), (80.0, 70.0, 5.0, 0.8),
    (130.0, 60.0, 40.0, 1.2), (60.0, 30.0, 3.0, 0.5), (110.0, 95.0, 12.0, 0.3),
]
BUILT_IN = Path(__file__).parent / "data" / "counterexamples" / "cut_in_IDM_avoidable.json"


@pytest.fixture(scope="module")
def found(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A falsification with an events file of six events (more than the four built-in: an
    event index the built-in set has not), and another events file."""
    tmp = tmp_path_factory.mktemp("recorded")
    events = tmp / "events.parquet"
    write_events(events, [closed_form_event(*p) for p in POINTS])
    other = tmp / "other.parquet"
    write_events(other, [closed_form_event(*p) for p in POINTS[1:]])
    # What ``cutin falsify recorded_cut_in --events FILE --out DIR`` writes, without its
    # plots (seconds of matplotlib): the case as the CLI binds the file, the search, the file.
    case = events_case(str(events))
    result = falsify(case, "IDM", {"event": (4.0, 5.5)}, "robustness", 8, 1, "random")
    ce = tmp / "counterexample.json"
    cx.write(ce, cx.document(result, case))
    return {"events": events, "other": other, "ce": ce}


def test_the_counterexample_records_the_events_file_and_replays_only_with_it(
        found: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    doc = json.loads(found["ce"].read_text())
    assert doc["events"] == {"sha256": file_sha256(str(found["events"])), "count": len(POINTS)}
    assert cx.params_of(doc)["event"] >= 4  # (index 4 or 5: not a built-in event)
    ce = str(found["ce"])
    assert main(["replay", ce, "--events", str(found["events"])]) == 0
    assert "bit-identical" in capsys.readouterr().out
    assert main(["replay", ce]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "give that file with --events" in err[0]
    assert main(["replay", ce, "--events", str(found["other"])]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "another events file" in err[0]
    # export-xosc replays the case: the same rule
    assert main(["export-xosc", ce, "--out", str(found["ce"].with_suffix(".xosc"))]) == 2
    assert "give that file with --events" in capsys.readouterr().err


def test_a_file_of_the_built_in_events_refuses_events(
        found: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    capsys.readouterr()
    assert main(["replay", str(BUILT_IN), "--events", str(found["events"])]) == 2
    assert "leave --events out" in capsys.readouterr().err


@pytest.mark.parametrize("change, message", [
    ({"sha256": "ab" * 31}, "events.sha256: must be 64 lowercase hexadecimal"),
    ({"sha256": "g" * 64}, "events.sha256: must be 64 lowercase hexadecimal"),
    ({"sha256": 7}, "events.sha256: must be a name"),
    ({"count": 0}, "events.count: must be between"),
    ({"count": 2.5}, "events.count: must be a whole number"),
    ({"note": "x"}, "events.note: not a field of events"),
])
def test_the_events_field_is_validated(found: dict[str, Path], change: dict[str, Any],
                                       message: str) -> None:
    doc = json.loads(found["ce"].read_text())
    doc["events"] |= change
    bound = CASE.with_events(CASE.events, sha256=doc["events"]["sha256"])
    with pytest.raises(InputError, match=message):
        cx.check(doc, bound=bound)


def test_the_events_field_is_no_field_of_another_case(found: dict[str, Path]) -> None:
    doc = json.loads(BUILT_IN.read_text())
    doc["events"] = copy.deepcopy(json.loads(found["ce"].read_text())["events"])
    with pytest.raises(InputError, match="case cut_in replays no events file"):
        cx.check(doc)


@pytest.mark.parametrize("n", [1, 4, 7])
def test_every_event_has_the_same_weight(n: int) -> None:
    case = CASE.with_events([closed_form_event(*POINTS[i % len(POINTS)]) for i in range(n)])
    p = case.space["event"]
    assert case.boxes["perturb"]["event"] == (p.low, p.high)
    cells = 64 * n  # a uniform grid over the range: the cells' midpoints
    x = p.low + (np.arange(cells) + 0.5) * (p.high - p.low) / cells
    assert np.bincount(event_index(x, n), minlength=n).tolist() == [64] * n
    # the range's ends belong to the first and last event, event=k is event k
    assert event_index(np.array([p.low, p.high]), n).tolist() == [0, n - 1]
    assert event_index(np.arange(n, dtype=float), n).tolist() == list(range(n))
