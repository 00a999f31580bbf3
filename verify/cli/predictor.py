"""``cutin predictor train|evaluate``: the learned cut-in and TTC predictor on highD-format
recordings (docs/predictor.md)."""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from cases import InputError
from verify.cli.common import file_name, finish, respond
from verify.cli.highd import recording_list
from verify.cli.options import SEED, real
from verify.highd.predictor.evaluate import FALSE_ALARMS_PER_HOUR

MAX_FALSE_ALARMS = 3_600.0
"""Per hour: one a second (a rate above that is an alarm always on)."""


def add_parsers(sub: Any) -> None:
    p = sub.add_parser("predictor", help="the learned cut-in and TTC predictor on highD-format "
                                         "recordings, beside its baselines")
    psub = p.add_subparsers(dest="predictor_command", required=True, parser_class=type(p))
    t = psub.add_parser("train", help="train the predictor on recordings, save it as JSON")
    _data_arguments(t)
    t.add_argument("--out", required=True, help="the model file to write (JSON)")
    t.add_argument("--seed", type=SEED, default=0, help="LightGBM's seed (default 0)")
    finish(t, cmd_predictor_train)
    e = psub.add_parser("evaluate", help="evaluate a saved predictor and the baselines on "
                                         "recordings it was not trained on")
    e.add_argument("model", help="a model file written by 'predictor train'")
    _data_arguments(e)
    e.add_argument("--false-alarms", type=real(0.0, MAX_FALSE_ALARMS, " per hour", above=True),
                   default=FALSE_ALARMS_PER_HOUR,
                   help="false alarms per hour of driving at which the lead time is measured "
                        f"(default {FALSE_ALARMS_PER_HOUR:g})")
    finish(e, cmd_predictor_evaluate)


def _data_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("dir", help="folder holding the recordings (NN_recordingMeta.csv, "
                               "NN_tracksMeta.csv, NN_tracks.csv)")
    p.add_argument("--recordings", type=recording_list,
                   help="recording numbers, e.g. 01,02 (default every one in DIR)")


def _numbers(args: argparse.Namespace) -> list[int]:
    from verify.highd.reader import recordings_in

    numbers = args.recordings if args.recordings is not None else recordings_in(args.dir)
    if not numbers:
        raise InputError(f"{args.dir}: no NN_recordingMeta.csv in the folder")
    return list(numbers)


def _progress(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def cmd_predictor_train(args: argparse.Namespace) -> int:
    from verify.highd.predictor import data, model
    from verify.report.files import check_file_target

    out = file_name(args.out, "--out")
    check_file_target(out, "--out")
    numbers = _numbers(args)
    start = time.perf_counter()
    found = data.dataset(args.dir, numbers, progress=_progress)
    predictor = model.train(found.samples, found.targets, args.seed,
                            {"recordings": found.recordings}, _progress)
    model.save(predictor, out)
    payload = {"model": str(out), "recordings": found.recordings,
               "samples": found.samples.size, "events": found.events,
               "cut_ins": {f"{h:g}": int(found.targets.cut[:, i].sum())
                           for i, h in enumerate(found.targets.horizons)},
               "data_sha256": predictor.training["data_sha256"],
               "seconds": time.perf_counter() - start}

    def show() -> None:
        print(f"trained on {len(numbers)} recording(s), {payload['samples']:,} samples, "
              f"{found.events} cut-in events; saved {out}")

    return respond(args.json, payload, show)


def cmd_predictor_evaluate(args: argparse.Namespace) -> int:
    from verify.highd.predictor import data, evaluate, model

    predictor = model.load(args.model)
    numbers = _numbers(args)
    tested = [{"recording": n, "sha256": data.recording_digest(args.dir, n)} for n in numbers]
    clash = data.overlap(predictor.training["recordings"], tested)
    if clash:
        raise InputError(f"recording {clash[0]:02d} of {args.dir} is one {args.model} was "
                         "trained on (the same files): evaluate on other recordings")
    found = data.dataset(args.dir, numbers, progress=_progress)
    rows = evaluate.evaluate(found.samples, found.targets, predictor.predict(found.samples),
                             args.false_alarms)
    payload = {"model": str(args.model), "recordings": found.recordings,
               "samples": found.samples.size, "events": found.events,
               "false_alarms_per_hour": args.false_alarms, "rows": rows}
    return respond(args.json, payload, lambda: print_table(rows, args.false_alarms))


def print_table(rows: list[dict[str, Any]], false_alarms: float) -> None:
    from verify.highd.predictor.evaluate import table

    header, cells = table(rows)
    widths = [max(len(h), *(len(c[i]) for c in cells)) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for c in cells:
        print("  ".join(x.ljust(w) for x, w in zip(c, widths)))
    print(f"(detected and lead time at {false_alarms:g} false alarms per hour of driving)")

