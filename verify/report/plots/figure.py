"""The figures' common ground: matplotlib without a display, and saving a figure atomically."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only: no display, and no GUI toolkit to find
import matplotlib.pyplot as plt

from verify.report.files import atomic_path

__all__ = ["plt", "save"]


def save(fig: Any, target: Path) -> None:
    """Writes ``fig`` as a PNG at ``target`` (atomically) and closes it."""
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)
