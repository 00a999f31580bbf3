"""One closed-loop run of the MPC with its plans and options."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from models.base import LANE_WIDTH
from verify.report.plots.figure import plt, save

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
    save(fig, target)
