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
import os
import re
import stat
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
from verify.limits import MAX_JSON_DEPTH, MAX_SMALL_FILE_BYTES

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
    span = np.floor((stop - start) / step + 1e-9)
    if not span < 10_000_000:  # (a subnormal step gives inf)
        raise InputError(f"{where}: too many values (more than 10,000,000)")
    count = int(span) + 1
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


def read_bounded(path: str | Path, limit: int = MAX_SMALL_FILE_BYTES) -> bytes:
    """A file's bytes, refused when it is not a regular file or larger than ``limit`` (checked
    before reading it all: ``/dev/zero`` or a fifo never hangs the tool)."""
    p = Path(path)
    try:
        # stat before open: opening a fifo would wait for a writer
        if not stat.S_ISREG(os.stat(p).st_mode):
            raise InputError(f"{shown(p)}: not a regular file")
        with p.open("rb") as fh:
            data = fh.read(limit + 1)
    except FileNotFoundError:
        raise InputError(f"{shown(p)}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{shown(p)}: is a folder, not a file") from None
    except OSError as err:
        raise InputError(f"{shown(p)}: cannot read ({err.strerror})") from None
    if len(data) > limit:
        raise InputError(f"{shown(p)}: larger than the limit of {limit:,} bytes")
    return data


def bounded_file(path: str | Path, limit: int) -> int:
    """The size of a file another library will read (pyarrow's CSV and Parquet readers),
    refused like :func:`read_bounded` when it is missing, not a regular file or larger than
    ``limit``."""
    p = Path(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise InputError(f"{shown(p)}: no such file") from None
    except OSError as err:
        raise InputError(f"{shown(p)}: cannot read ({err.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise InputError(f"{shown(p)}: not a regular file")
    if st.st_size > limit:
        raise InputError(f"{shown(p)}: larger than the limit of {limit:,} bytes")
    return st.st_size


def shown(p: Path | str) -> str:
    """A path as text whatever bytes it holds (invalid UTF-8 shown escaped)."""
    return str(p).encode("utf-8", "backslashreplace").decode("utf-8")


def load_toml(path: str) -> dict[str, Any]:
    data = read_bounded(path)
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError:
        raise InputError(f"{shown(Path(path))}: not a UTF-8 text file") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{shown(Path(path))}: malformed TOML ({err})") from None
    except RecursionError:
        raise InputError(f"{shown(Path(path))}: nested too deeply") from None


_STRING = re.compile(rb'"(?:[^"\\]|\\.)*"')
_NOT_BRACKET = bytes(b for b in range(256) if b not in b"[]{}")


def json_depth(data: bytes) -> int:
    """How deeply a JSON text nests arrays and objects (brackets inside strings ignored),
    without parsing it: the parser recurses, so depth is bounded before it runs."""
    brackets = _STRING.sub(b"", data).translate(None, _NOT_BRACKET)
    if not brackets:
        return 0
    # '[' (91) and '{' (123) open, ']' (93) and '}' (125) close
    step = np.where(np.isin(np.frombuffer(brackets, dtype=np.uint8), (91, 123)), 1, -1)
    return int(np.cumsum(step, dtype=np.int64).max())


def _no_constant(name: str) -> float:
    raise ValueError(f"{name} is not a JSON number")


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    doc = dict(pairs)
    if len(doc) != len(pairs):
        seen: set[str] = set()
        for key, _ in pairs:
            if key in seen:
                raise ValueError(f"key {key!r} appears twice")
            seen.add(key)
    return doc


def parse_json(data: bytes, where: str) -> Any:
    """Strict JSON: UTF-8, nesting at most ``MAX_JSON_DEPTH``, no NaN or Infinity, no
    repeated key (two readers could take different values)."""
    if json_depth(data) > MAX_JSON_DEPTH:
        raise InputError(f"{where}: nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{where}: not a UTF-8 text file") from None
    try:
        return json.loads(text, parse_constant=_no_constant, object_pairs_hook=_unique_keys)
    except json.JSONDecodeError as err:
        raise InputError(f"{where}: not JSON ({err.msg} at line {err.lineno})") from None
    except ValueError as err:
        raise InputError(f"{where}: not valid JSON ({err})") from None
    except RecursionError:  # pragma: no cover - the depth is bounded above
        raise InputError(f"{where}: nested too deeply") from None


def load_json_object(path: str | Path, limit: int = MAX_SMALL_FILE_BYTES) -> dict[str, Any]:
    """A JSON object from a file (counterexamples, certificates, saved runs): bounded in size
    and depth, strict (:func:`parse_json`); one-line errors name the file."""
    p = Path(path)
    doc = parse_json(read_bounded(p, limit), shown(p))
    if not isinstance(doc, dict):
        raise InputError(f"{shown(p)}: expected a JSON object")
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
