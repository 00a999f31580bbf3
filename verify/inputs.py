"""User-defined grids (and boxes, see :mod:`verify.box`): inline at the CLI or in a TOML file.

Inline values: ``"v_ego=70,90;v_cut=40;dx0=1:59:2;v_lat=0:1.7:0.1"`` — a list, a single value,
or ``start:stop:step`` with ``stop`` included.

TOML (a grid and/or a box; values in the case's display units)::

    [grid]
    name = "my-grid"
    v_ego = [70, 90]
    v_cut = 40
    dx0 = { start = 1, stop = 59, step = 2 }
    v_lat = [0.5, 1.0]

    [box]
    v_ego = [70, 130]
    dx0 = [1, 60]
"""

from __future__ import annotations

import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from cases.base import (
    Case,
    Grid,
    InputError,
    ParameterSpace,
    grid_from_values,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def name_list(spec: str, known: Iterable[str], flag: str, what: str) -> list[str]:
    """A comma-separated list of names (blanks and repeats dropped), each one of ``known``;
    ``flag`` and ``what`` name the option and the kind of name in the error."""
    names = list(dict.fromkeys(s.strip() for s in spec.split(",") if s.strip()))
    choices = list(known)
    unknown = [name for name in names if name not in choices]
    if unknown or not names:
        raise InputError(f"{flag}: unknown {what} {', '.join(unknown) or repr(spec)} "
                         f"(expected one of {', '.join(choices)})")
    return names


def inclusive_range(start: float, stop: float, step: float, where: str) -> list[float]:
    if not (np.isfinite(start) and np.isfinite(stop) and np.isfinite(step)):
        raise InputError(f"{where}: range bounds must be finite numbers")
    if step <= 0:
        raise InputError(f"{where}: step must be positive")
    if stop < start:
        raise InputError(f"{where}: stop below start")
    count = int(np.floor((stop - start) / step + 1e-9)) + 1
    if count > 10_000_000:
        raise InputError(f"{where}: too many values ({count})")
    return [float(start + i * step) for i in range(count)]


def _numbers(texts: list[str], where: str) -> list[float]:
    try:
        return [float(t) for t in texts]
    except ValueError:
        raise InputError(f"{where}: values must be numbers") from None


def parse_values(text: str, space: ParameterSpace, name: str = "custom") -> Grid:
    values: dict[str, list[float]] = {}
    items = [s.strip() for s in text.split(";") if s.strip()]
    if not items:
        raise InputError("--values: empty grid")
    for item in items:
        key, sep, rhs = item.partition("=")
        key = key.strip()
        if not sep:
            raise InputError(f"grid values {item!r}: expected NAME=VALUES")
        space[key]  # unknown names fail here, with the list of valid ones
        if key in values:
            raise InputError(f"grid values: {key} is given twice")
        where = f"grid values {item!r}"
        if ":" in rhs:
            parts = _numbers(rhs.split(":"), where)
            if len(parts) != 3:
                raise InputError(f"{where}: a range is start:stop:step")
            values[key] = inclusive_range(parts[0], parts[1], parts[2], where=key)
        else:
            values[key] = _numbers([v for v in rhs.split(",") if v.strip()], where)
    return grid_from_values(name, values, space)


def toml_values(raw: Any, key: str) -> list[float]:
    if isinstance(raw, bool):
        raise InputError(f"{key}: expected numbers, got a boolean")
    if isinstance(raw, (int, float)):
        return [float(raw)]
    if isinstance(raw, list):
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in raw):
            raise InputError(f"{key}: every value must be a number")
        return [float(v) for v in raw]
    if isinstance(raw, dict):
        missing = [k for k in ("start", "stop", "step") if k not in raw]
        if missing:
            raise InputError(f"{key}: a range needs start, stop and step ({missing[0]} missing)")
        try:
            bounds = [float(raw[k]) for k in ("start", "stop", "step")]
        except (TypeError, ValueError):
            raise InputError(f"{key}: start, stop and step must be numbers") from None
        return inclusive_range(bounds[0], bounds[1], bounds[2], key)
    raise InputError(f"{key}: expected a number, a list or {{start, stop, step}}")


def load_toml(path: str) -> dict[str, Any]:
    p = Path(path)
    try:
        with p.open("rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{path}: malformed TOML ({err})") from None
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a UTF-8 text file") from None
    except OSError as err:
        raise InputError(f"{path}: cannot read ({err.strerror})") from None


def load_json_object(path: str | Path) -> dict[str, Any]:
    """A JSON object from a file (counterexamples, certificates); one-line errors."""
    p = Path(path)
    try:
        doc = json.loads(p.read_text())
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{p}: cannot read ({err})") from None
    except json.JSONDecodeError as err:
        raise InputError(f"{p}: not JSON ({err.msg} at line {err.lineno})") from None
    if not isinstance(doc, dict):
        raise InputError(f"{p}: expected a JSON object")
    return doc


def grid_from_toml(path: str, case: Case) -> Grid:
    doc = load_toml(path)
    table = doc.get("grid")
    if not isinstance(table, dict):
        raise InputError(f"{path}: no [grid] table")
    name = table.get("name", Path(path).stem)
    if not isinstance(name, str):
        raise InputError(f"{path}: grid name must be a string")
    values = {k: toml_values(v, f"{path}: grid.{k}") for k, v in table.items() if k != "name"}
    return grid_from_values(name, values, case.space)
