"""The extraction's speed and memory measurement (``cutin bench highd``, docs/highd.md).

A full-size recording is written to a temporary folder, then ``cutin highd extract`` runs on
it in a child process: its wall time and peak resident memory are the whole command's
(interpreter, imports, reading, validation, extraction and the JSON output).  A second child
times reading and extraction apart and scores the events against the planted labels, which
the generated recording brings.
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

WHOLE_SIZE_ROWS = 1_500_000
"""A full-size highD recording's track rows (the issue's target: < 10 s and < 1.5 GB)."""


def _child(args: list[str]) -> tuple[str, float]:
    """Runs ``python -m ARGS``; (stdout, wall seconds).  A failure is a RuntimeError with the
    child's last line."""
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True,
                          check=False)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["no output"])[-1]
        raise RuntimeError(f"python -m {' '.join(args[:3])} failed: {last}")
    return done.stdout, seconds


def time_parts(folder: Path, number: int = 1) -> dict[str, Any]:
    """Read and extract recording ``number`` once, timing each, and score the events if the
    recording has labels (the child process of ``bench_extract``)."""
    from verify.highd.extract import extract
    from verify.highd.reader import read_recording
    from verify.highd.score import check_labels, labels_path, read_labels, score

    start = time.perf_counter()
    rec = read_recording(folder, number)
    read = time.perf_counter() - start
    start = time.perf_counter()
    found = extract(rec)
    extracted = time.perf_counter() - start
    out: dict[str, Any] = {"rows": rec.rows, "read_seconds": read, "extract_seconds": extracted,
                           "lane_changes": found.lane_changes, "events": len(found.events)}
    labels = labels_path(folder, number)
    if labels.is_file():
        planted = read_labels(labels)
        check_labels(labels, planted, rec.vehicles)
        s = score(found.events, planted, rec.meta.frame_rate)
        out["score"] = {"planted": s.planted, "matched": s.matched, "within": s.within,
                        "precision": s.precision, "recall": s.recall,
                        "max_errors": {k: v["max_abs"] for k, v in s.errors.items()}}
    return out


def measure(folder: Path) -> dict[str, Any]:
    """The whole ``cutin highd extract`` command on recording 01 of ``folder``, then its
    parts."""
    stdout, wall = _child(["verify.cli", "highd", "extract", str(folder), "--recordings", "01",
                           "--json"])
    # (the largest resident set of the children waited for so far: the command alone, as it is
    # the first)
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    peak_mb = usage.ru_maxrss / 1024
    # (CPU time: what the command costs, whatever else the machine runs; pyarrow's reader
    # uses several threads, so it can exceed the wall time on an idle machine)
    cpu = usage.ru_utime + usage.ru_stime
    events = len(json.loads(stdout)["events"])
    parts, _ = _child(["verify.highd.extract_bench", str(folder)])
    size = (folder / "01_tracks.csv").stat().st_size
    out = {"tracks_bytes": size, "command_seconds": wall, "command_cpu_seconds": cpu,
           "command_peak_rss_mb": peak_mb,
           "command_events": events, **json.loads(parts)}
    out["rows_per_second"] = out["rows"] / wall
    return out


def main(argv: list[str]) -> int:
    """``python -m verify.highd.extract_bench DIR``: time recording 01 of DIR's parts, print
    them as JSON (the child process of ``measure``)."""
    print(json.dumps(time_parts(Path(argv[0]))))
    return 0


def bench_generated(minutes: float, flow: float, seed: int) -> dict[str, Any]:
    """``measure`` on a recording of the traffic generator (with its default measurement
    noise), written to a temporary folder."""
    from verify.highd.generate import Settings, generate, write

    with tempfile.TemporaryDirectory(prefix="highd-extract-bench-") as tmp:
        start = time.perf_counter()
        g = generate(Settings(minutes=minutes, seed=seed, flow=flow), 1)
        write(Path(tmp), g)
        written = time.perf_counter() - start
        planted = sum(e.kind == "cut_in" for e in g.events)
        return {"source": "generated", "minutes": minutes, "flow": flow, "seed": seed,
                "rows_written": g.rows, "planted_cut_ins": planted, "write_seconds": written,
                **measure(Path(tmp))}


def bench_synthetic(vehicles: int) -> dict[str, Any]:
    """``measure`` on a synthetic recording of ``verify.highd.bench`` (no lane changes)."""
    from verify.highd.bench import write_recording

    with tempfile.TemporaryDirectory(prefix="highd-extract-bench-") as tmp:
        start = time.perf_counter()
        rows = write_recording(Path(tmp), 1, vehicles)
        written = time.perf_counter() - start
        return {"source": "synthetic", "rows_written": rows, "write_seconds": written,
                **measure(Path(tmp))}


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
