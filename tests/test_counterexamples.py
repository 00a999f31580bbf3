"""The counterexamples the falsification benchmark found (tests/data/counterexamples; see
docs/falsification.md, "Evidence") replay bit for bit with the current code: a model change
that alters any of them shows here."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conftest import DATA
from verify.falsify import counterexample as cx

FILES = sorted((DATA / "counterexamples").glob("*.json"))


def test_there_are_counterexamples_to_replay() -> None:
    assert len(FILES) >= 8


@pytest.mark.parametrize("path", FILES, ids=[f.stem for f in FILES])
def test_counterexample_replays_bit_for_bit(path: Path) -> None:
    doc = cx.load(path)
    _, check = cx.replay(doc)
    assert check["identical"], check["differences"]
    # What the file claims: a falsification of its objective, and a contact.
    assert check["objective"] < doc["objective"]["threshold"]
    assert check["contact"]
