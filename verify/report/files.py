"""Writing results: atomically (a temporary file renamed into place), so a failed run leaves
no partial file and never destroys what an earlier run wrote.

Temporary files are the tool's own recognisable, locked entries (:mod:`verify.report.temps`);
several files that belong together go through a :class:`Stage`, and files for an output
folder the command claimed (:mod:`verify.report.outputs`) appear together when it succeeds.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from cases.base import InputError
from verify.inputs import shown
from verify.report.outputs import claimed_for
from verify.report.temps import Temp, deferred_signals

IMAGE_FORMATS = {".png": "png", ".pdf": "pdf", ".svg": "svg"}
"""The formats a plot is written in, by the extension of its file name."""

_TARGET_OF: dict[Path, Path] = {}
"""Staged paths and the files they become: an error names the file the user asked for."""


def _named(path: Path) -> Path:
    return _TARGET_OF.get(path, path)


@contextmanager
def atomic_path(target: Path) -> Iterator[Path]:
    """Yields a temporary path next to ``target``; renames it over ``target`` on success.
    An OSError while writing (a full disk, a name too long) becomes a one-line InputError
    naming ``target``."""
    try:
        temp = Temp(target.parent)
    except OSError as err:
        raise InputError(f"{shown(_named(target))}: cannot write ({err.strerror})") from None
    try:
        try:
            yield temp.path
            with deferred_signals():
                os.replace(temp.path, target)
                temp.kept()
        except OSError as err:
            raise InputError(f"{shown(_named(target))}: cannot write ({err.strerror})"
                             ) from None
    finally:
        temp.remove()


class Stage:
    """Several output files that appear together or not at all: each is written to a
    temporary folder next to its target, and all are renamed into place at the end.  Files
    inside an output folder the command claimed wait for the command's end instead (with
    every other file of that folder)."""

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []
        self._folders: dict[Path, Temp] = {}

    def path(self, target: Path) -> Path:
        claimed = claimed_for(target)
        if claimed is not None:
            tmp = claimed.stage(target)
        else:
            folder = self._folders.get(target.parent)
            if folder is None:
                try:
                    folder = self._folders[target.parent] = Temp(target.parent, is_dir=True)
                except OSError as err:
                    raise InputError(f"{shown(target)}: cannot write ({err.strerror})"
                                     ) from None
            tmp = folder.path / target.name
            self._pending.append((tmp, target))
        _TARGET_OF[tmp] = target
        return tmp

    def commit(self) -> None:
        with deferred_signals():
            for tmp, target in self._pending:
                try:
                    os.replace(tmp, target)
                except OSError as err:
                    raise InputError(f"{shown(target)}: cannot write ({err.strerror})"
                                     ) from None
            self._pending.clear()

    def discard(self) -> None:
        for folder in self._folders.values():
            folder.remove()
        self._folders.clear()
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
    if os.path.lexists(folder) and not folder.is_dir():
        raise InputError(f"{what} {shown(folder)}: exists and is not a folder")
    try:
        Temp(folder).remove()
    except OSError as err:
        raise InputError(f"{what} {shown(folder)}: cannot write there ({err.strerror})"
                         ) from None


def check_file_target(target: Path, what: str) -> None:
    """Fails early if ``target`` cannot be written as a file: its folder must take files, its
    name must fit the file system, and an existing ``target`` must be a regular file (a
    device such as /dev/full, a fifo or a folder is never replaced)."""
    if not target.name or target.name in (".", ".."):
        raise InputError(f"{what} {shown(target)}: expected a file name")
    if os.path.lexists(target) and not target.is_file():
        kind = " (a folder)" if target.is_dir() else ""
        raise InputError(f"{what} {shown(target)}: exists and is not a regular file{kind}")
    folder = target.parent
    check_writable(folder, what)
    try:
        longest = os.pathconf(folder, "PC_NAME_MAX")
    except (OSError, ValueError):
        longest = 255
    if len(os.fsencode(target.name)) > longest:
        raise InputError(f"{what} {shown(target)}: file name longer than {longest} bytes")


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
        # (a file object: pyarrow cannot encode a path whose bytes are not UTF-8)
        with atomic_path(target) as tmp, tmp.open("wb") as fh:
            pq.write_table(table, fh)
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
