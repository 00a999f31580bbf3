"""A sweep's crash maps, the models side by side, and the crash rates of a comparison."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.patches import Rectangle

from cases.base import Case
from verify.report.plots.figure import plt, save

TTC_DISPLAY_CAP = 6.0
"""s, colour scale of TTC maps (larger values, including infinity, share the top colour)."""

def plot_crash_maps(case: Case, params: dict[str, np.ndarray], measures: dict[str, np.ndarray],
                    ttc: np.ndarray, title: str, target: Path) -> None:
    """One panel per (v_ego, v_cut) pair (or per value of the other parameters of small cases):
    x × y coloured by the minimum TTC, crashes drawn in red.  Parameters beyond the panels and
    axes are aggregated: the cell shows the mean TTC and the crash share (red's opacity)."""
    x_name, y_name = case.map_axes
    panel_names = _panel_names(case)
    keys = np.stack([params[n] for n in panel_names], axis=1) if panel_names else np.zeros((
        len(params[x_name]), 0))
    panels = crash_map_panels(case, params)
    if panels is None:
        raise ValueError("too scattered for a crash map")
    n = len(panels)
    cols = min(4, n)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols + 1.2, 3.0 * rows + 0.8),
                             squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    cmap = plt.get_cmap("viridis").copy()
    contact = np.asarray(measures["contact"], dtype=bool)
    shown_ttc = np.minimum(np.where(np.isfinite(ttc), ttc, TTC_DISPLAY_CAP), TTC_DISPLAY_CAP)
    image = None
    for ax, panel in zip(axes.ravel(), panels):
        sel = np.all(keys == np.asarray(panel), axis=1) if panel_names else np.ones(
            len(contact), bool)
        image = draw_crash_panel(ax, params[x_name][sel], params[y_name][sel], contact[sel],
                                 shown_ttc[sel], cmap)
        pct = 100.0 * contact[sel].mean() if sel.any() else 0.0
        label = ", ".join(f"{nm}={v:g} {case.space[nm].unit}" for nm, v in zip(panel_names,
                                                                               panel))
        ax.set_title(f"{label}\ncrashes {pct:.1f}%", fontsize=9)
        ax.set_xlabel(f"{x_name} ({case.space[x_name].unit})")
        ax.set_ylabel(f"{y_name} ({case.space[y_name].unit})")
    for ax in axes.ravel()[n:]:
        ax.axis("off")
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.8)
        bar.set_label(f"minimum TTC (s, ≥ {TTC_DISPLAY_CAP:g} shown as {TTC_DISPLAY_CAP:g}); "
                      "red = crash (opacity: share of crashing scenarios in the cell)")
    save(fig, target)


def draw_crash_panel(ax: Any, x: np.ndarray, y: np.ndarray, contact: np.ndarray,
                     shown_ttc: np.ndarray, cmap: Any) -> Any:
    """One crash-map panel on ``ax``: the cells of the grid values of x × y coloured by the
    mean of ``shown_ttc`` (capped TTC), crashes in red (opacity: the crash share); the
    image, for a colour bar."""
    xs, ys = np.unique(x), np.unique(y)
    xi, yi = np.searchsorted(xs, x), np.searchsorted(ys, y)
    count = np.zeros((ys.size, xs.size))
    np.add.at(count, (yi, xi), 1.0)
    ttc_sum = np.zeros_like(count)
    np.add.at(ttc_sum, (yi, xi), shown_ttc)
    crash = np.zeros_like(count)
    np.add.at(crash, (yi, xi), contact.astype(float))
    with np.errstate(invalid="ignore", divide="ignore"):
        grid = np.where(count > 0, ttc_sum / count, np.nan)
        share = np.where(count > 0, crash / count, 0.0)
    extent = _extent(xs, ys)
    image = ax.imshow(grid, origin="lower", aspect="auto", extent=extent, cmap=cmap,
                      vmin=0, vmax=TTC_DISPLAY_CAP, interpolation="nearest")
    red = np.zeros((ys.size, xs.size, 4))
    red[..., 0], red[..., 1], red[..., 2] = 0.84, 0.15, 0.16
    red[..., 3] = share
    ax.imshow(red, origin="lower", aspect="auto", extent=extent, interpolation="nearest")
    return image


def _extent(xs: np.ndarray, ys: np.ndarray) -> tuple[float, float, float, float]:
    def edges(v: np.ndarray) -> tuple[float, float]:
        if v.size == 1:
            return float(v[0]) - 0.5, float(v[0]) + 0.5
        step = float(np.min(np.diff(v)))
        return float(v[0]) - step / 2, float(v[-1]) + step / 2

    x0, x1 = edges(xs)
    y0, y1 = edges(ys)
    return x0, x1, y0, y1


def plot_comparison_bars(summary: dict[str, dict[str, dict[str, Any]]], target: Path) -> None:
    """Crash percentage per model and grid, side by side."""
    grids = list(summary)
    models = list(next(iter(summary.values())))
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    width = 0.8 / max(1, len(grids))
    for j, g in enumerate(grids):
        vals = [summary[g][m]["crash_pct"] for m in models]
        ax.bar(np.arange(len(models)) + j * width, vals, width, label=g)
    ax.set_xticks(np.arange(len(models)) + width * (len(grids) - 1) / 2, models)
    ax.set_ylabel("crashes (% of scenarios)")
    ax.legend()
    ax.set_title("crash rate per model")
    save(fig, target)


def plot_model_comparison(case: Case, params: dict[str, np.ndarray],
                          measures: dict[str, dict[str, np.ndarray]],
                          ttc: dict[str, np.ndarray], title: str, target: Path) -> None:
    """Crash rate and mean minimum TTC against ego speed and cut-in speed, one line a model."""
    axes_params = [p for p in ("v_ego", "v_cut") if p in params]
    fig, axes = plt.subplots(2, len(axes_params), figsize=(6.5 * len(axes_params), 8),
                             squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    for j, name in enumerate(axes_params):
        values = np.unique(params[name])
        for i, (model, m) in enumerate(measures.items()):
            contact = np.asarray(m["contact"], dtype=bool)
            rate = [100.0 * contact[params[name] == v].mean() for v in values]
            finite_ttc = np.where(np.isfinite(ttc[model]), ttc[model], np.nan)
            mean_ttc = [np.nanmean(finite_ttc[params[name] == v])
                        if np.isfinite(finite_ttc[params[name] == v]).any() else np.nan
                        for v in values]
            style = {"marker": "os^vD<>p*"[i % 9], "color": f"C{i}", "label": model}
            axes[0, j].plot(values, rate, **style)
            axes[1, j].plot(values, mean_ttc, **style)
        unit = case.space[name].unit
        axes[0, j].set(xlabel=f"{name} ({unit})", ylabel="crashes (%)",
                       title=f"crash rate against {name}")
        axes[1, j].set(xlabel=f"{name} ({unit})", ylabel="mean minimum TTC (s, finite)",
                       title=f"minimum TTC against {name}")
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    save(fig, target)


MAX_PANELS = 64
MAX_CELLS = 400


def crash_map_panels(case: Case, params: dict[str, np.ndarray]) -> list[tuple[float, ...]] | None:
    """The panels of a crash map, or None when the points are too scattered to draw one
    (e.g. random samples in a box: every point would be a panel of its own)."""
    x_name, y_name = case.map_axes
    panel_names = _panel_names(case)
    if np.unique(params[x_name]).size > MAX_CELLS or np.unique(params[y_name]).size > MAX_CELLS:
        return None
    if not panel_names:
        return [()]
    keys = np.stack([params[n] for n in panel_names], axis=1)
    panels = [tuple(r) for r in np.unique(keys, axis=0)]
    return panels if len(panels) <= MAX_PANELS else None


def _panel_names(case: Case) -> list[str]:
    x_name, y_name = case.map_axes
    names = [n for n in case.space.names if n not in (x_name, y_name)]
    if len(names) > 2:
        names = [n for n in ("v_ego", "v_cut") if n in names] or names[:2]
    return names


def plot_avoidability_maps(case: Case, params: dict[str, np.ndarray],
                           measures: dict[str, dict[str, np.ndarray]], title: str,
                           target: Path) -> None:
    """One panel per model: crash share over initial gap × closing speed (aggregated over the
    other parameters); cells holding scenarios the oracle finds unavoidable for every
    admissible control are hatched and outlined (grey, darker where more of the cell is)."""
    dx0 = np.asarray(params["dx0"])
    closing = np.asarray(params["v_ego"]) - np.asarray(params["v_cut"])
    xs, ys = np.unique(dx0), np.unique(closing)
    xi, yi = np.searchsorted(xs, dx0), np.searchsorted(ys, closing)
    count = np.zeros((ys.size, xs.size))
    np.add.at(count, (yi, xi), 1.0)
    x_edges, y_edges = _edges(xs), _edges(ys)
    fig, axes = plt.subplots(1, len(measures), figsize=(5.5 * len(measures) + 1, 4.6),
                             squeeze=False, constrained_layout=True)
    fig.suptitle(title)
    image = None
    for ax, (name, m) in zip(axes[0], measures.items()):
        crash = np.zeros_like(count)
        np.add.at(crash, (yi, xi), np.asarray(m["contact"], dtype=float))
        unavoidable = np.zeros_like(count)
        np.add.at(unavoidable, (yi, xi), (np.asarray(m["oracle_margin"]) < 0).astype(float))
        with np.errstate(invalid="ignore", divide="ignore"):
            share = np.where(count > 0, crash / count, np.nan)
            shade = np.where(count > 0, unavoidable / count, 0.0)
        image = ax.pcolormesh(x_edges, y_edges, np.ma.masked_invalid(share), cmap="Reds",
                              vmin=0, vmax=1)
        for j, i in zip(*np.nonzero(shade > 0)):
            ax.add_patch(Rectangle((x_edges[i], y_edges[j]), x_edges[i + 1] - x_edges[i],
                                   y_edges[j + 1] - y_edges[j], hatch="////", lw=0.4,
                                   facecolor=(0.3, 0.3, 0.3, 0.25 + 0.6 * shade[j, i]),
                                   edgecolor="0.15"))
        c = np.asarray(m["contact"], dtype=bool)
        avoidable = np.asarray(m["oracle_margin"]) >= 0
        ax.set_title(f"{name}: {int(c.sum())} crashes of {c.size}, {int(np.sum(c & avoidable))} "
                     f"avoidable; {int(np.sum(~avoidable))} unavoidable scenarios (hatched)",
                     fontsize=9)
        ax.set_xlabel("initial gap dx0 (m)")
        ax.set_ylabel("closing speed v_ego - v_cut (km/h)")
    if image is not None:
        bar = fig.colorbar(image, ax=axes.ravel().tolist(), shrink=0.85)
        bar.set_label("share of crashing scenarios in the cell")
    save(fig, target)


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted distinct values (midpoints; uneven steps allowed)."""
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = (values[1:] + values[:-1]) / 2
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])
