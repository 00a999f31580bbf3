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


COMMANDS = [line[2:].strip() for block in _blocks("console") for line in block.splitlines()
            if line.startswith("$ ")]


def test_readme_has_examples_and_the_two_commands() -> None:
    assert len(COMMANDS) >= 6
    assert "make run" in README and "make test" in README


@pytest.mark.parametrize("command", COMMANDS)
def test_readme_command(command: str, tmp_path: Path, capsys: pytest.CaptureFixture[str],
                        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    argv = shlex.split(command)
    assert argv[0] == "cutin"
    assert main(argv[1:]) == 0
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
    from verify.run import SimResult, package_version

    cwd = os.getcwd()
    namespace: dict[str, object] = {}
    try:
        os.chdir(tmp_path)
        exec(compile(block, "README.md", "exec"), namespace)
    finally:
        os.chdir(cwd)
    results = [v for v in namespace.values() if isinstance(v, SimResult)]
    assert results, "the README's Python example makes no simulation result"
    for res in results:
        # What the README says of them: one row per scenario given, robustness negative
        # exactly when there is contact, and the version in the provenance.
        n = next(iter(res.params.values())).shape[0]
        assert all(len(v) == n for v in res.measures.values())
        assert list(res.measures["robustness"] < 0) == list(res.measures["contact"])
        assert res.provenance["version"] == package_version()
