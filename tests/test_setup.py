"""The set-up cannot drift: every dependency is locked within its declared range, offline."""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest
from packaging.markers import default_environment
from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parent.parent
LOCK = ROOT / "requirements.txt"


def _lock_pins(text: str) -> dict[str, list[tuple[Version, str]]]:
    """name → [(version, marker text)]: a universal lock may pin one name per Python range."""
    pins: dict[str, list[tuple[Version, str]]] = {}
    for line in text.splitlines():
        m = re.match(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)\s*(?:;\s*([^\\]+?))?\s*\\?$",
                     line)
        if m:
            name, version, marker = m.groups()
            pins.setdefault(canonicalize_name(name), []).append((Version(version), marker or ""))
    return pins


def _declared() -> list[Requirement]:
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    reqs = [Requirement(r) for r in project["dependencies"]]
    for extra in project.get("optional-dependencies", {}).values():
        reqs += [Requirement(r) for r in extra]
    bootstrap = [line.strip() for line in (ROOT / "requirements.in").read_text().splitlines()]
    reqs += [Requirement(r) for r in bootstrap if r and not r.startswith("#")]
    return reqs


PYTHONS = ("3.10", "3.11", "3.12", "3.13")


def _environment(python: str) -> dict[str, str]:
    env = dict(default_environment())
    env.update(python_version=python, python_full_version=python + ".0",
               sys_platform="linux", platform_system="Linux", implementation_name="cpython",
               platform_python_implementation="CPython")
    return env


def _pin_for(pins: list[tuple[Version, str]], env: dict[str, str]) -> Version | None:
    from packaging.markers import Marker

    chosen = [v for v, marker in pins if not marker or Marker(marker).evaluate(env)]
    assert len(chosen) <= 1, f"two pins apply at once: {chosen}"
    return chosen[0] if chosen else None


@pytest.mark.parametrize("python", PYTHONS)
def test_every_declared_package_is_locked_within_its_range(python: str) -> None:
    pins = _lock_pins(LOCK.read_text())
    env = _environment(python)
    problems = []
    for req in _declared():
        if req.marker is not None and not req.marker.evaluate(env):
            continue
        name = canonicalize_name(req.name)
        version = _pin_for(pins.get(name, []), env)
        if version is None:
            problems.append(f"{req.name}: not in the lock for Python {python}")
        elif not req.specifier.contains(version, prereleases=True):
            problems.append(f"{req.name}=={version} outside {req.specifier}")
    assert not problems, problems


def test_every_lock_entry_has_hashes_and_an_exact_version() -> None:
    text = LOCK.read_text()
    entries = re.split(r"\n(?=[A-Za-z0-9])", text.split("\n", 2)[2])
    assert len(entries) > 20
    for entry in entries:
        head = entry.splitlines()[0]
        assert "==" in head, head
        assert "--hash=sha256:" in entry, head


def test_the_checker_notices_a_missing_or_out_of_range_pin() -> None:
    pins = _lock_pins("numpy==1.20.0 \\\n    --hash=sha256:00\n")
    env = _environment("3.11")
    version = _pin_for(pins["numpy"], env)
    assert version == Version("1.20.0")
    assert not Requirement("numpy>=1.26").specifier.contains(version)
    assert _pin_for(pins.get("scipy", []), env) is None


def test_the_installed_versions_are_the_locked_ones() -> None:
    from importlib import metadata

    pins = _lock_pins(LOCK.read_text())
    env = dict(default_environment())
    for name in ("numpy", "scipy", "casadi", "cvxpy", "osqp", "mypy", "ruff", "pytest"):
        assert metadata.version(name) == str(_pin_for(pins[name], env)), name
