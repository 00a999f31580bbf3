"""Writing results: atomically (a temporary file renamed into place), so a failed run leaves
no partial file and never destroys what an earlier run wrote."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _temporary(target: Path) -> Path:
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    # mkstemp makes the file private (0600); results are ordinary files.
    os.chmod(tmp, 0o666 & ~_umask())
    return Path(tmp)


@contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yields a temporary path next to ``target``; renames it over ``target`` on success."""
    tmp_path = _temporary(target)
    try:
        yield tmp_path
        os.replace(tmp_path, target)
    finally:
        if tmp_path.exists():
            tmp_path.unlink()


class Stage:
    """Several output files that appear together or not at all: each is written to a
    temporary file next to its target, and all are renamed into place at the end."""

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path(self, target: Path) -> Path:
        tmp = _temporary(target)
        self._pending.append((tmp, target))
        return tmp

    def commit(self) -> None:
        for tmp, target in self._pending:
            os.replace(tmp, target)
        self._pending.clear()

    def discard(self) -> None:
        for tmp, _ in self._pending:
            if tmp.exists():
                tmp.unlink()
        self._pending.clear()


@contextmanager
def staged() -> Iterator[Stage]:
    stage = Stage()
    try:
        yield stage
        stage.commit()
    finally:
        stage.discard()


def check_writable(folder: Path, what: str) -> None:
    """Fails early (before any computation) if ``folder`` cannot take new files."""
    from cases.base import InputError

    if folder.exists() and not folder.is_dir():
        raise InputError(f"{what} {folder}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = _temporary(folder / ".write-test")
        probe.unlink()
    except OSError as err:
        raise InputError(f"{what} {folder}: cannot write there ({err.strerror})") from None


def json_ready(obj: Any) -> Any:
    """Plain JSON types; non-finite floats become null (JSON has no inf/NaN)."""
    if isinstance(obj, Mapping):
        return {str(k): json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_ready(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_ready(obj.tolist())
    if isinstance(obj, np.generic):
        return json_ready(obj.item())
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(target: Path, obj: Any) -> None:
    with atomic_path(target) as tmp:
        tmp.write_text(json.dumps(json_ready(obj), indent=2) + "\n")


def write_table(target: Path, columns: Mapping[str, np.ndarray], fmt: str) -> None:
    """One row per scenario, Parquet or CSV."""
    if fmt == "parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.table({k: np.asarray(v) for k, v in columns.items()})
        with atomic_path(target) as tmp:
            pq.write_table(table, tmp)
        return
    names = list(columns)
    arrays = [np.asarray(columns[n]) for n in names]
    n_rows = arrays[0].shape[0] if arrays else 0
    with atomic_path(target) as tmp, tmp.open("w") as fh:
        fh.write(",".join(names) + "\n")
        formatters = [_formatter(a) for a in arrays]
        for i in range(n_rows):
            fh.write(",".join(f(a[i]) for f, a in zip(formatters, arrays)) + "\n")


def _formatter(a: np.ndarray) -> Callable[[Any], str]:
    if a.dtype == np.bool_:
        return lambda x: "True" if x else "False"
    if np.issubdtype(a.dtype, np.floating):
        return lambda x: repr(float(x))
    return str
