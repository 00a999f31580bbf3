"""Recorded cut-in events over a model's crash maps of the JRC grids (``cutin highd fit
--plot``; docs/highd-fit.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from cases.base import Case
from verify.report.plots.figure import plt, save
from verify.report.plots.maps import TTC_DISPLAY_CAP, draw_crash_panel


def nearest_panel(panels: np.ndarray, v_ego: np.ndarray, v_cut: np.ndarray) -> np.ndarray:
    """Index into ``panels`` ((k, 2) grid pairs of v_ego, v_cut in km/h) of the pair nearest
    to each event (Euclidean in km/h): where a recorded cut-in is drawn."""
    d = (v_ego[:, None] - panels[None, :, 0]) ** 2 + (v_cut[:, None] - panels[None, :, 1]) ** 2
    return np.argmin(d, axis=1)


def plot_events_on_crash_maps(case: Case, grid: dict[str, np.ndarray], contact: np.ndarray,
                              ttc: np.ndarray, events: dict[str, np.ndarray],
                              event_contact: np.ndarray, title: str, target: Path) -> None:
    """One panel per (v_ego, v_cut) pair of ``grid`` that is the nearest pair of at least one
    event: the model's crash map over (dx0, v_lat) (mean minimum TTC, crashes in red), and the
    events drawn there as markers, filled where the model crashes at the event's own
    parameters (triangles: cut-ins no slower than the ego, outside the JRC grids' filter)."""
    x_name, y_name = case.map_axes
    pairs = np.unique(np.stack([grid["v_ego"], grid["v_cut"]], axis=1), axis=0)
    where = nearest_panel(pairs, events["v_ego"], events["v_cut"])
    used = np.unique(where)
    cols = min(4, used.size)
    rows = int(np.ceil(used.size / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.8 * cols + 1.2, 3.2 * rows + 0.9),
                             squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    cmap = plt.get_cmap("viridis").copy()
    shown = np.minimum(np.where(np.isfinite(ttc), ttc, TTC_DISPLAY_CAP), TTC_DISPLAY_CAP)
    image = None
    for ax, k in zip(axes.ravel(), used):
        v_ego, v_cut = pairs[k]
        sel = (grid["v_ego"] == v_ego) & (grid["v_cut"] == v_cut)
        image = draw_crash_panel(ax, grid[x_name][sel], grid[y_name][sel], contact[sel],
                                 shown[sel], cmap)
        mine = where == k
        hit = mine & event_contact
        # Triangles: cut-ins no slower than the ego, which the JRC grids leave out (their
        # keep filter), drawn in the nearest panel all the same.
        faster = events["v_cut"] >= events["v_ego"]
        for shape, group in (("o", ~faster), ("^", faster)):
            for crashed, face, edge in ((False, "white", "black"), (True, "black", "white")):
                sel_ev = mine & group & (event_contact == crashed)
                ax.scatter(events[x_name][sel_ev], events[y_name][sel_ev], s=20, marker=shape,
                           facecolors=face, edgecolors=edge, linewidths=0.7, zorder=3)
        ax.set_title(f"v_ego≈{v_ego:g}, v_cut≈{v_cut:g} km/h: {int(mine.sum())} events "
                     f"({int(hit.sum())} crash)\ngrid crashes {100 * contact[sel].mean():.1f}%",
                     fontsize=8)
        ax.set_xlabel(f"{x_name} ({case.space[x_name].unit})")
        ax.set_ylabel(f"{y_name} ({case.space[y_name].unit})")
    for ax in axes.ravel()[used.size:]:
        ax.axis("off")
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8)
        bar.set_label(f"minimum TTC (s, capped at {TTC_DISPLAY_CAP:g}); red: crash")
    marks = [plt.Line2D([], [], ls="", marker=m, mfc=f, mec=e, label=t) for m, f, e, t in (
        ("o", "white", "black", "event: no crash at its own parameters"),
        ("o", "black", "white", "event: crash at its own parameters"),
        ("^", "0.6", "black", "event with v_cut ≥ v_ego (no such JRC panel)"))]
    fig.legend(handles=marks, loc="outside lower center", ncols=3, fontsize=8)
    save(fig, target)
