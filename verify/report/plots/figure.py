"""The figures' common ground: matplotlib without a display, and saving a figure atomically
in the format its file name names."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display, and no GUI toolkit to find
import matplotlib.pyplot as plt

from verify.report.files import IMAGE_FORMATS, atomic_path

__all__ = ["plt", "save"]


def save(fig: Any, target: Path) -> None:
    """Writes ``fig`` at ``target`` (atomically) as a PNG, PDF or SVG by its extension, and
    closes it.  The format is passed explicitly: matplotlib would read it from the temporary
    file's name."""
    fmt = IMAGE_FORMATS.get(target.suffix.lower())
    try:
        if fmt is None:
            raise ValueError(f"{target}: a plot is a {', '.join(IMAGE_FORMATS)} file")
        with atomic_path(target) as tmp:
            fig.savefig(tmp, dpi=110, format=fmt)
    finally:
        plt.close(fig)
