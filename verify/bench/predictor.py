"""``cutin bench predictor``: the learned cut-in/TTC predictor beside its baselines on
generated recordings (docs/predictor.md).

Generates ``recordings`` recordings of ``minutes`` minutes with the traffic generator (one seed;
the recordings differ by their number, which the generator's streams include), draws ``test``
of them to evaluate on and trains on the others (a split by recording), and returns the
evaluation table with the sizes and timings.  The labels are the extractor's events, as on
real data; the generator's planted labels are not used.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from verify.highd.generate import Settings, generate, write
from verify.highd.predictor import data, evaluate, model


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def bench_predictor(recordings: int, minutes: float, test: int, seed: int,
                    false_alarms: float, out: Path | None = None) -> dict[str, Any]:
    """The evaluation (module docstring); the recordings are written to a temporary folder,
    the trained model to ``out``/model.json if ``out`` is given (a claimed output folder)."""
    with tempfile.TemporaryDirectory(prefix="cutin-bench-predictor-") as tmp:
        folder = Path(tmp)
        clock = time.perf_counter()
        numbers = list(range(1, recordings + 1))
        for n in numbers:
            _progress(f"generating recording {n:02d} of {recordings} ({minutes:g} min)")
            write(folder, generate(Settings(minutes=minutes, seed=seed), n))
        generated = time.perf_counter() - clock
        train_on, test_on = data.split(numbers, test, seed)
        clock = time.perf_counter()
        train = data.dataset(folder, train_on, progress=_progress)
        predictor = model.train(train.samples, train.targets, seed,
                                {"recordings": train.recordings}, _progress)
        trained = time.perf_counter() - clock
        if out is not None:
            model.save(predictor, out / "model.json")
        tested = data.dataset(folder, test_on, progress=_progress)
        rows = evaluate.evaluate(tested.samples, tested.targets,
                                 predictor.predict(tested.samples), false_alarms)
    return {"recordings": recordings, "minutes": minutes, "seed": seed,
            "train_recordings": train_on, "test_recordings": test_on,
            "train_samples": train.samples.size, "test_samples": tested.samples.size,
            "train_events": train.events, "test_events": tested.events,
            "false_alarms_per_hour": false_alarms,
            "generate_seconds": generated, "train_seconds": trained,
            "model": str(out / "model.json") if out is not None else None, "rows": rows}


def results_section(found: dict[str, Any]) -> dict[str, str]:
    """The ``predictor`` section of docs/results.md: the table and what it was measured on."""
    from verify.report.results import markdown_table

    header, cells = evaluate.table(found["rows"])
    recs = ", ".join(f"{n:02d}" for n in found["test_recordings"])
    body = (markdown_table(header, cells) + "\n\n"
            f"{found['recordings']} generated recordings of {found['minutes']:g} min (seed "
            f"{found['seed']}); trained on {len(found['train_recordings'])} "
            f"({found['train_samples']:,} samples, {found['train_events']} cut-ins), evaluated "
            f"on recordings {recs} ({found['test_samples']:,} samples, "
            f"{found['test_events']} cut-ins); detected and lead time at "
            f"{found['false_alarms_per_hour']:g} false alarms per hour of driving; training "
            f"took {found['train_seconds']:.0f} s.  Generated traffic: no claim about real "
            "traffic.")
    return {"predictor": body}
