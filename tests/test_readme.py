"""The README's examples are run, so they cannot drift."""

from __future__ import annotations

import json
import os
import re
import shlex
from pathlib import Path

import pytest

from tests.conftest import ROOT
from verify.cli import main

README = (ROOT / "README.md").read_text()


def _blocks(lang: str) -> list[str]:
    return re.findall(rf"```{lang}\n(.*?)```", README, flags=re.S)


BLOCKS = [[line[2:].strip() for line in block.splitlines() if line.startswith("$ ")]
          for block in _blocks("console")]
BLOCKS = [b for b in BLOCKS if b]
COMMANDS = [c for b in BLOCKS for c in b]


def test_readme_has_examples_and_the_two_commands() -> None:
    assert len(COMMANDS) >= 6
    assert "make run" in README and "make test" in README


@pytest.mark.parametrize("commands", BLOCKS, ids=[b[0][:40] for b in BLOCKS])
def test_readme_block(commands: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str],
                      monkeypatch: pytest.MonkeyPatch) -> None:
    """A block's commands run in order in one folder (a later one may read what an earlier
    one wrote, as a reader following the README would)."""
    monkeypatch.chdir(tmp_path)
    for command in commands:
        _check(command, capsys)


def _check(command: str, capsys: pytest.CaptureFixture[str]) -> None:
    argv = shlex.split(command)
    assert argv[0] == "cutin"
    assert main(argv[1:]) == 0, command
    out, _ = capsys.readouterr()
    if "--json" in argv:
        data = json.loads(out)
        assert isinstance(data, dict)
    for flag in ("--plot", "--out"):
        if flag in argv:
            target = Path(argv[argv.index(flag) + 1])
            assert target.exists()


@pytest.mark.parametrize("block", _blocks("python"))
def test_readme_python(block: str, tmp_path: Path) -> None:
    from verify.api import SimResult, package_version
    from verify.falsify import FalsifyResult

    cwd = os.getcwd()
    namespace: dict[str, object] = {}
    try:
        os.chdir(tmp_path)
        exec(compile(block, "README.md", "exec"), namespace)
    finally:
        os.chdir(cwd)
    results = [v for v in namespace.values() if isinstance(v, SimResult)]
    searches = [v for v in namespace.values() if isinstance(v, FalsifyResult)]
    assert results or searches, "the README's Python example makes no result"
    for found in searches:
        # What the README says of a search: every evaluation is in the history, within the
        # budget, and "falsified" means a value below the threshold was found.
        assert len(found.history) == found.simulations <= found.budget
        assert found.falsified == (min(found.history.values) < found.threshold)
    for res in results:
        # What the README says of them: one row per scenario given, robustness negative
        # exactly when there is contact, and the version in the provenance.
        n = next(iter(res.params.values())).shape[0]
        assert all(len(v) == n for v in res.measures.values())
        assert list(res.measures["robustness"] < 0) == list(res.measures["contact"])
        assert res.provenance["version"] == package_version()
