"""Plots: one scenario's trajectories over time, and crash maps of a sweep."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.patches import Rectangle

from cases.base import Case
from models.base import LANE_WIDTH
from verify.report.files import atomic_path

TTC_DISPLAY_CAP = 6.0
"""s, colour scale of TTC maps (larger values, including infinity, share the top colour)."""


def plot_trace(trace: Any, measures: dict[str, Any], title: str, target: Path,
               index: int = 0, end_time: float | None = None) -> None:
    """Top view, speeds, ego acceleration, gaps and TTC over time for scenario ``index``;
    ``end_time``: where the run ended (the default profile stops at the first contact)."""
    keep = slice(None)
    if end_time is not None and np.isfinite(end_time):
        keep = slice(0, int(np.searchsorted(trace.time, end_time + 1e-9)) + 1)
    s = {k: v[:, keep] for k, v in trace.series.items()}
    t = trace.time[keep]
    n_others = sum(1 for k in s if k.endswith("_x") and k.startswith("other"))
    fig, axes = plt.subplots(3, 2, figsize=(12, 10), constrained_layout=True)
    fig.suptitle(title)
    contact_time = measures.get("contact_time", np.nan)
    first_unsafe = measures.get("first_unsafe_time", np.nan)

    def mark(ax: Any) -> None:
        if np.isfinite(contact_time):
            ax.axvline(contact_time, color="red", lw=1.5, label="first contact")
        if np.isfinite(first_unsafe):
            ax.axvline(first_unsafe, color="orange", ls="--", lw=1, label="first unsafe verdict")

    ax = axes[0, 0]
    for y in (-1.5 * LANE_WIDTH, -0.5 * LANE_WIDTH, 0.5 * LANE_WIDTH, 1.5 * LANE_WIDTH):
        ax.axhline(y, color="0.7", lw=0.8, ls="--")
    ax.plot(s["ego_x"][index], s["ego_y"][index], color="C0", label="ego")
    for i in range(n_others):
        ax.plot(s[f"other{i}_x"][index], s[f"other{i}_y"][index], color=f"C{i + 1}",
                label=f"other {i}")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="top view (lanes dashed)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[0, 1]
    ax.plot(t, s["ego_v"][index] * 3.6, color="C0", label="ego")
    for i in range(n_others):
        ax.plot(t, s[f"other{i}_v"][index] * 3.6, color=f"C{i + 1}", label=f"other {i}")
    mark(ax)
    ax.set(xlabel="t (s)", ylabel="speed (km/h)", title="longitudinal speed")
    ax.legend(loc="best", fontsize=8)

    ax = axes[1, 0]
    ax.plot(t, s["ego_a"][index], color="tab:blue")
    if "braking" in s:
        braking = s["braking"][index].astype(bool)
        ax.fill_between(t, 0, 1, where=braking, color="tab:red", alpha=0.15,
                        transform=ax.get_xaxis_transform(), label="braking")
    mark(ax)
    ax.set(xlabel="t (s)", ylabel="acceleration (m/s²)", title="ego acceleration")
    ax.legend(loc="best", fontsize=8)

    ax = axes[1, 1]
    for i in range(n_others):
        ax.plot(t, s[f"gap{i}"][index], label=f"bumper gap {i}")
        ax.plot(t, s[f"lat_gap{i}"][index], ls=":", label=f"lateral gap {i}")
    ax.axhline(0, color="k", lw=0.8)
    mark(ax)
    ax.set(xlabel="t (s)", ylabel="m", title="gaps (negative = overlap)")
    ax.legend(loc="best", fontsize=8)

    ax = axes[2, 0]
    for i in range(n_others):
        ttc = np.where(np.isfinite(s[f"ttc{i}"][index]), s[f"ttc{i}"][index], np.nan)
        ax.plot(t, ttc, label=f"TTC {i} (in path)")
    mark(ax)
    ax.set(xlabel="t (s)", ylabel="s", title="TTC to vehicles in the ego's path",
           ylim=(0, 10), xlim=(t[0], t[-1]))
    ax.legend(loc="best", fontsize=8)

    ax = axes[2, 1]
    ax.axis("off")
    lines = [f"{k}: {_fmt(v)}" for k, v in measures.items()
             if k in ("contact", "contact_time", "crash_type", "impact_speed", "robustness",
                      "min_ttc", "min_ttc_2d", "max_deceleration", "max_jerk",
                      "first_unsafe_time")]
    ax.text(0.0, 1.0, "\n".join(lines), va="top", family="monospace", fontsize=10)
    _save(fig, target)


def _fmt(v: Any) -> str:
    if isinstance(v, (bool, np.bool_)):
        return str(bool(v))
    if isinstance(v, (float, np.floating)):
        return f"{float(v):.3f}"
    return str(v)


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
        xs, ys = np.unique(params[x_name][sel]), np.unique(params[y_name][sel])
        xi = np.searchsorted(xs, params[x_name][sel])
        yi = np.searchsorted(ys, params[y_name][sel])
        count = np.zeros((ys.size, xs.size))
        np.add.at(count, (yi, xi), 1.0)
        ttc_sum = np.zeros_like(count)
        np.add.at(ttc_sum, (yi, xi), shown_ttc[sel])
        crash = np.zeros_like(count)
        np.add.at(crash, (yi, xi), contact[sel].astype(float))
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
    _save(fig, target)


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
    _save(fig, target)


def _save(fig: Any, target: Path) -> None:
    with atomic_path(target) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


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
    _save(fig, target)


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


MPC_RUN_SCENARIO = {"v_ego": 70.0, "v_cut": 10.0, "dx0": 29.0, "v_lat": 1.0,
                    "dx_adj": -10.0, "v_adj": 150.0}
"""cut_in_traffic: a slow cut-in 29 m ahead while a vehicle at 150 km/h comes up 10 m behind
in the escape lane.  The MPC brakes in lane first and changes lane once the fast vehicle has
passed: both options show in one run."""


def plot_mpc_run(target: Path, case_name: str = "cut_in_traffic",
                 scenario: dict[str, float] | None = None, every: int = 5,
                 until: float = 12.0) -> None:
    """One closed-loop run of the MPC: executed ego motion with the plan of every ``every``-th
    decision drawn from where it was made (position relative to the cut-in vehicle, speed),
    the top view and the option chosen at each control step."""
    from mpc.planner import MPC, OPTION_NAMES
    from verify.api.simulate import simulate

    scenario = scenario or MPC_RUN_SCENARIO
    model = MPC()
    model.telemetry.record = True
    res = simulate(case_name, model, {k: np.array([v]) for k, v in scenario.items()},
                   trace=True)
    assert res.trace is not None
    # The first ``until`` seconds: the interaction (afterwards the ego cruises).
    keep = res.trace.time <= until + 1e-9
    s = {k: v[0][keep] for k, v in res.trace.series.items()}
    t = res.trace.time[keep]
    plans = [rec for rec in model.telemetry.plans if rec.step < t.size]
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), constrained_layout=True)
    fig.suptitle(f"{case_name}, MPC closed loop: "
                 + ", ".join(f"{k}={v:g}" for k, v in scenario.items()))
    ax = axes[0, 0]
    ax.plot(t, s["gap0"], color="C0", lw=2, label="executed bumper gap to the cut-in")
    ax.axhline(0, color="k", lw=0.8)
    for rec in plans[::every]:
        t0 = t[rec.step]
        # The cut-in keeps its speed in the prediction: planned gap = predicted - ego shift.
        other = s["other0_v"][rec.step] * rec.times
        planned_gap = s["gap0"][rec.step] + other - rec.positions
        ax.plot(t0 + rec.times, planned_gap, color="0.5", lw=0.8, alpha=0.7)
    ax.plot([], [], color="0.5", lw=0.8, label="planned at a decision")
    ax.set(xlabel="t (s)", ylabel="m", title="gap to the cut-in: executed and planned",
           ylim=(min(-2.0, float(np.nanmin(s["gap0"])) - 2), float(np.nanmax(s["gap0"])) + 10))
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    ax.plot(t, s["ego_v"] * 3.6, color="C0", lw=2, label="ego, executed")
    ax.plot(t, s["other0_v"] * 3.6, color="C1", label="cut-in")
    for rec in plans[::every]:
        ax.plot(t[rec.step] + rec.times, rec.speeds * 3.6, color="0.5", lw=0.8, alpha=0.7)
    ax.plot([], [], color="0.5", lw=0.8, label="planned speed")
    ax.set(xlabel="t (s)", ylabel="km/h", title="speed: executed and planned")
    ax.legend(fontsize=8)
    ax = axes[1, 0]
    for y in (-1.5 * LANE_WIDTH, -0.5 * LANE_WIDTH, 0.5 * LANE_WIDTH):
        ax.axhline(y, color="0.7", lw=0.8, ls="--")
    ax.plot(s["ego_x"], s["ego_y"], color="C0", label="ego")
    n_others = sum(1 for k in s if k.startswith("other") and k.endswith("_x"))
    for i in range(n_others):
        ax.plot(s[f"other{i}_x"], s[f"other{i}_y"], color=f"C{i + 1}", label=f"other {i}")
    ax.set(xlabel="x (m)", ylabel="y (m)", title="top view (lanes dashed)")
    ax.legend(fontsize=8)
    ax = axes[1, 1]
    codes = {-2: "fallback (max. braking)", **dict(enumerate(OPTION_NAMES))}
    steps = np.array([rec.step for rec in plans])
    chosen = np.array([rec.option for rec in plans])
    ax.step(t[steps], chosen, where="post", color="C3")
    ax.set_yticks(list(codes), list(codes.values()))
    lc_time = float(res.measures["lane_change_time"][0])
    if np.isfinite(lc_time):
        for a in (axes[0, 0], axes[0, 1], ax):
            a.axvline(lc_time, color="C2", ls="--", lw=1, label="lane change starts")
        ax.text(lc_time, 0.3, " then 'keep': following the lane change under way",
                fontsize=8, color="C2")
    for a in (axes[0, 0], axes[0, 1], ax):
        a.set_xlim(0.0, until)
    ax2 = ax.twinx()
    ax2.plot(t, s["ego_a"], color="C0", alpha=0.6)
    ax2.set_ylabel("ego acceleration (m/s²)", color="C0")
    ax.set(xlabel="t (s)", title="option chosen at each control step (red)")
    _save(fig, target)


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
    _save(fig, target)


def _edges(values: np.ndarray) -> np.ndarray:
    """Cell edges around sorted distinct values (midpoints; uneven steps allowed)."""
    if values.size == 1:
        return np.array([values[0] - 0.5, values[0] + 0.5])
    mid = (values[1:] + values[:-1]) / 2
    return np.concatenate([[2 * values[0] - mid[0]], mid, [2 * values[-1] - mid[-1]]])


def plot_falsification(result: Any, target: Path) -> None:
    """A falsification run: every evaluation's value by simulation number, coloured by the
    stage that asked for it, the best so far, and the threshold."""
    values = np.asarray(result.history.values, dtype=np.float64)
    stages = np.asarray(result.history.stages)
    sims = np.arange(1, values.size + 1)
    fig, ax = plt.subplots(figsize=(8, 4.5))
    shown = np.clip(values, None, np.nanpercentile(values[np.isfinite(values)], 95)
                    if np.isfinite(values).any() else None)
    for stage in dict.fromkeys(stages.tolist()):
        sel = stages == stage
        ax.scatter(sims[sel], shown[sel], s=9, label=stage, alpha=0.7)
    ax.step(sims, np.minimum.accumulate(values), where="post", color="k", lw=1.5,
            label="best so far")
    ax.axhline(result.threshold, color="r", ls="--", lw=1, label="threshold")
    if result.first_falsification:
        ax.axvline(result.first_falsification, color="r", ls=":", lw=1,
                   label=f"first falsification ({result.first_falsification})")
    ax.set_xlabel("simulations")
    ax.set_ylabel(f"{result.objective} ({OBJECTIVE_UNITS.get(result.objective, '')})")
    ax.set_title(f"{result.case}, {result.model}: {result.method}, seed {result.seed}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    _save(fig, target)


OBJECTIVE_UNITS = {"robustness": "m", "avoidable": "m", "impact": "m/s", "ttc": "s"}


def plot_falsify_bench(rows: list[dict[str, Any]], budget: int, target: Path) -> None:
    """Median simulations to the first falsification, auto against random, per model and
    case (log scale; a missing bar: no run falsified)."""
    sel = [r for r in rows if r["budget"] == budget and r["objective"] == "robustness"]
    keys = list(dict.fromkeys((r["case"], r["model"]) for r in sel))
    methods = list(dict.fromkeys(r["method"] for r in sel))
    fig, ax = plt.subplots(figsize=(max(8, 0.45 * len(keys)), 4.5))
    width = 0.8 / max(1, len(methods))
    for j, method in enumerate(methods):
        vals = []
        for key in keys:
            row = next((r for r in sel if (r["case"], r["model"]) == key
                        and r["method"] == method), None)
            vals.append(np.nan if row is None or row["median_sims"] is None
                        else row["median_sims"])
        ax.bar(np.arange(len(keys)) + j * width, vals, width, label=method)
    ax.set_yscale("log")
    ax.set_xticks(np.arange(len(keys)) + width * (len(methods) - 1) / 2)
    ax.set_xticklabels([f"{m}\n{c}" for c, m in keys], rotation=90, fontsize=7)
    ax.set_ylabel("median simulations to first falsification")
    ax.set_title(f"falsification cost at budget {budget}")
    ax.legend()
    fig.tight_layout()
    _save(fig, target)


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
    _save(fig, target)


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
    _save(fig, target)
