"""What ``cutin certify`` and ``cutin check-certificate`` write and print."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cases import Case
from verify.certify.certificate import Certificate, CheckReport, write_certificate
from verify.certify.slices import certificate_slices, slice_crashes
from verify.report.files import staged, write_json


def write_outputs(cert: Certificate, out: Path, summary: dict[str, Any]) -> dict[str, str]:
    """certificate.json, summary.json, map.png and progress.png in ``out`` (all or none)."""
    from verify.report.plots.certify import plot_certificate_map, plot_certify_progress

    slices = certificate_slices(cert)
    crashes = slice_crashes(cert, slices)
    with staged() as stage:
        write_certificate(stage.path(out / "certificate.json"), cert)
        write_json(stage.path(out / "summary.json"), summary)
        plot_certificate_map(cert, stage.path(out / "map.png"), crashes, slices)
        plot_certify_progress([cert], stage.path(out / "progress.png"))
    return {"certificate": str(out / "certificate.json"), "summary": str(out / "summary.json"),
            "map": str(out / "map.png"), "progress_plot": str(out / "progress.png")}


def print_certification(cert: Certificate, summary: dict[str, Any], case: Case,
                        files: dict[str, str]) -> None:
    vol, cnt = summary["volume"], summary["boxes"]
    print(f"{case.name} / {cert.model}: {vol['safe'] + vol['unsafe']:.2%} of the box decided "
          f"in {cert.seconds:.1f} s ({cert.evaluations:,} box evaluations)")
    for v in ("safe", "unsafe", "undecided"):
        print(f"  {v:9s} {vol[v]:8.3%} of the volume, {cnt[v]:,} boxes")
    print("  box: " + ", ".join(f"{k}={a:g}:{b:g} {case.space[k].unit}"
                                for k, (a, b) in cert.root.as_dict().items()))
    for k, v in files.items():
        print(f"  {k}: {v}")


def print_check(file: str, report: CheckReport, seconds: float) -> None:
    n_safe, n_unsafe = report.checked.get("safe", 0), report.checked.get("unsafe", 0)
    if report.ok:
        print(f"{file}: accepted: {n_safe:,} safe and {n_unsafe:,} unsafe boxes "
              f"re-proven ({report.volume['safe']:.3%} safe, {report.volume['unsafe']:.3%} "
              f"unsafe of the volume), {seconds:.1f} s")
    else:  # the verdict first, then every problem, one a line
        print(f"REJECTED: {file}: the certificate does not verify "
              f"({len(report.problems)} problem{'s' if len(report.problems) > 1 else ''})")
        for problem in report.problems:
            print(f"  {problem}")
