"""The source files a result depends on, and their digest: what evidence records of a plug-in
and what a saved benchmark run is keyed by, so that neither outlives the code that made it."""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path
from types import ModuleType


def package_sources(module: ModuleType) -> list[tuple[str, Path]]:
    """(path relative to the package's parent, file) of every .py file of the module's
    top-level package in path order, or the module's own file when it is a top-level module."""
    top = sys.modules.get(module.__name__.split(".")[0], module)
    roots = list(getattr(top, "__path__", []) or [])
    if roots:
        files = []
        for root in map(Path, roots):
            files += [(f.relative_to(root.parent).as_posix(), f) for f in root.rglob("*.py")]
        return sorted(files)
    path = getattr(top, "__file__", None)
    return [(Path(path).name, Path(path))] if path else []


def update(h: hashlib._Hash, files: list[tuple[str, Path]]) -> None:
    """Feeds ``files`` to ``h``: for each, its relative path, a NUL, its size, a NUL, its bytes
    (the sizes keep one file's end from passing for the next one's name)."""
    for rel, path in files:
        data = path.read_bytes()
        h.update(f"{rel}\0{len(data)}\0".encode())
        h.update(data)
