"""What ``cutin falsify``, ``replay`` and ``export-xosc`` write and print."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from cases import Case
from verify.api.simulate import SimResult
from verify.falsify.counterexample import params_of, write
from verify.falsify.search import FalsifyResult
from verify.report.files import staged, write_json, write_table


def write_falsification(result: FalsifyResult, doc: dict[str, Any], summary: dict[str, Any],
                        out: Path) -> dict[str, str]:
    """The counterexample (or the best point), the history, the summary and two plots in
    ``out`` (all or none); the files by role."""
    from verify.report.plots.falsify import plot_falsification

    assert result.replay is not None
    name = "counterexample.json" if result.falsified else "best.json"
    with staged() as stage:
        write(stage.path(out / name), doc)
        hist = np.array(result.history.params)
        columns: dict[str, np.ndarray] = {
            "simulation": np.arange(1, len(result.history) + 1),
            "stage": np.array(result.history.stages),
            **{k: hist[:, i] for i, k in enumerate(result.box.names)},
            "value": np.array(result.history.values)}
        write_table(stage.path(out / "history.csv"), columns, "csv")
        write_json(stage.path(out / "summary.json"), summary)
        plot_falsification(result, stage.path(out / "progress.png"))
        plot_replay(result.replay, doc, stage.path(out / "best.png"))
    return {"counterexample" if result.falsified else "best": str(out / name),
            "history": str(out / "history.csv"), "summary": str(out / "summary.json"),
            "progress_plot": str(out / "progress.png"),
            "best_plot": str(out / "best.png")}


def print_falsification(result: FalsifyResult, summary: dict[str, Any], case: Case,
                        files: dict[str, str]) -> None:
    verdict = "FALSIFIED" if result.falsified else "not falsified"
    first = (f"first falsification after {result.first_falsification} simulations"
             if result.first_falsification else "no falsification")
    print(f"{case.name} / {result.model} / {result.objective} / {result.method}: {verdict} "
          f"({result.simulations} simulations, {first})")
    print("  best: " + ", ".join(f"{k}={v:.6g} {case.space[k].unit}"
                                 for k, v in result.best_params.items()))
    print(f"  {result.objective} = {result.best_value:.6g} (threshold {result.threshold:g}); "
          f"replayed: {result.replayed_value:.6g}")
    if summary.get("contact"):
        print(f"  contact at t = {summary['contact_time']:.1f} s, impact speed "
              f"{summary['impact_speed']:.2f} m/s")
    print(f"  time: simulation {result.sim_seconds:.2f} s, optimiser "
          f"{result.optimiser_seconds:.2f} s")
    for k, v in files.items():
        print(f"  {k}: {v}")


def _title(doc: dict[str, Any]) -> str:
    params = params_of(doc)
    return (f"{doc['case']}, {doc['model']}: "
            + ", ".join(f"{k}={v:.4g}" for k, v in params.items()))


def plot_replay(res: SimResult, doc: dict[str, Any], target: Path) -> None:
    from verify.report.plots.trace import plot_trace

    assert res.trace is not None
    row = res.row(0)
    plot_trace(res.trace, row, _title(doc), target,
               end_time=row["contact_time"] if row["contact"] else None)


def verdict(check: dict[str, Any]) -> str:
    """The verdict of a replay's check (``check["identical"]``: nothing at all is wrong)."""
    return "verified" if check["identical"] else "does not verify"


def replay_record(res: SimResult, check: dict[str, Any], plot: Path | None) -> dict[str, Any]:
    """What ``cutin replay --json`` prints."""
    row = res.row(0)
    return {"identical": check["identical"],
            "differences": {k: list(v) for k, v in check["differences"].items()},
            "objective": check["objective"], "contact": check["contact"],
            "contact_time": row["contact_time"], "impact_speed": row["impact_speed"],
            "robustness": row["robustness"], "plot": str(plot) if plot else None,
            "verdict": verdict(check), "problems": check["problems"]}


def print_replay(doc: dict[str, Any], check: dict[str, Any], plot: Path | None) -> None:
    """A verified file: one line.  One that does not verify: the verdict, then every problem
    on a line of its own."""
    if check["identical"]:
        print(f"{doc['case']} / {doc['model']}: replay bit-identical; "
              f"{doc['objective']['name']} = {check['objective']!r}, "
              f"contact {check['contact']}")
    else:
        print(_refusal(doc, check, "DOES NOT VERIFY"))
        for problem in check["problems"]:
            print(f"  {problem}")
    if plot is not None:
        print(f"  plot: {plot}")


def _refusal(doc: dict[str, Any], check: dict[str, Any], what: str) -> str:
    n = len(check["problems"])
    return (f"{doc['case']} / {doc['model']}: {what} ({n} problem{'s' * (n != 1)}"
            f"{'; replay DIFFERS' if check['differences'] else ''})")


def export_refused(check: dict[str, Any]) -> dict[str, Any]:
    """What ``cutin export-xosc --json`` prints for a file it refuses (nothing written): its
    keys, and the replay's verdict and problems."""
    return {"file": None, "valid": False, "vehicles": None, "samples": None,
            "replay_identical": False, "verdict": verdict(check),
            "differences": {k: list(v) for k, v in check["differences"].items()},
            "problems": check["problems"]}


def print_export_refused(doc: dict[str, Any], info: dict[str, Any], target: Path) -> None:
    print(_refusal(doc, info, f"DOES NOT VERIFY, {target} not written"))
    for problem in info["problems"]:
        print(f"  {problem}")


def print_export(target: Path, info: dict[str, Any]) -> None:
    print(f"{target}: OpenSCENARIO 1.2, {info['vehicles']} vehicles, {info['samples']} "
          "samples; valid against the schema scenariogeneration ships")
