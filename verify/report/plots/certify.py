"""A certificate's map of slices, and the decided volume over time."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.patches import Rectangle

from verify.report.plots.figure import plt, save

VERDICT_COLOURS = {"safe": "#4caf50", "unsafe": "#e53935", "undecided": "#bdbdbd"}


def plot_certificate_map(cert: Any, target: Path, crashes: list[np.ndarray] | None = None,
                         slices: list[tuple[float, float]] | None = None) -> None:
    """Per (first, second) parameter slice (v_ego, v_cut for the cut-ins): the plane of the
    third and fourth (gap × lateral speed) with the boxes that contain the slice coloured by
    verdict, and the sweep's crash points of that slice on top (black)."""
    from matplotlib.collections import PatchCollection

    from verify.certify.slices import certificate_slices

    slices = slices or certificate_slices(cert)
    names, units = cert.names, cert.units
    n = len(slices)
    cols = int(np.ceil(np.sqrt(n)))
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.4 * rows), squeeze=False)
    for idx, (a, b) in enumerate(slices):
        ax = axes[idx // cols][idx % cols]
        for verdict in ("undecided", "safe", "unsafe"):
            rows_ = cert.boxes[verdict]
            sel = ((rows_[:, 0, 0] <= a) & (a <= rows_[:, 1, 0])
                   & (rows_[:, 0, 1] <= b) & (b <= rows_[:, 1, 1]))
            rects = [Rectangle((r[0, 2], r[0, 3]), r[1, 2] - r[0, 2], r[1, 3] - r[0, 3])
                     for r in rows_[sel]]
            ax.add_collection(PatchCollection(rects, facecolor=VERDICT_COLOURS[verdict],
                                              edgecolor="none"))
        if crashes is not None and crashes[idx].size:
            ax.scatter(crashes[idx][:, 0], crashes[idx][:, 1], s=2, c="k", marker=".",
                       label="sweep: crash")
        ax.set_xlim(cert.root.lo[2], cert.root.hi[2])
        ax.set_ylim(cert.root.lo[3], cert.root.hi[3])
        ax.set_title(f"{names[0]} = {a:.4g} {units[0]}, {names[1]} = {b:.4g} {units[1]}",
                     fontsize=9)
        ax.set_xlabel(f"{names[2]} ({units[2]})")
        ax.set_ylabel(f"{names[3]} ({units[3]})")
    for idx in range(n, rows * cols):
        axes[idx // cols][idx % cols].axis("off")
    handles: list[Any] = [Rectangle((0, 0), 1, 1, color=VERDICT_COLOURS[v])
                          for v in VERDICT_COLOURS]
    labels = [f"{v} (proven)" if v != "undecided" else v for v in VERDICT_COLOURS]
    if crashes is not None:
        handles.append(plt.Line2D([], [], marker=".", color="k", ls=""))
        labels.append("sweep: crash")
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=9)
    vol = {v: cert.volume(v) for v in ("safe", "unsafe", "undecided")}
    fig.suptitle(f"{cert.case}, {cert.model}: certified safe {vol['safe']:.1%}, unsafe "
                 f"{vol['unsafe']:.1%}, undecided {vol['undecided']:.1%} of the box "
                 f"({cert.seconds:.0f} s)", fontsize=11)
    fig.tight_layout(rect=(0, 0.05, 1, 0.96))
    save(fig, target)


def plot_certify_progress(certs: list[Any], target: Path) -> None:
    """Decided volume share over time, one line per certification run."""
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for cert in certs:
        h = np.array([(0.0, 0.0, 0.0)] + [e[:3] for e in cert.history])
        ax.plot(h[:, 0], 100 * (h[:, 1] + h[:, 2]), label=f"{cert.model} ({cert.case})")
    ax.set_xlabel("seconds")
    ax.set_ylabel("decided volume (%)")
    ax.set_ylim(0, 100)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    save(fig, target)
