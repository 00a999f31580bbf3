"""Recordings to a data set: each recording read, its cut-ins extracted, sampled and labelled,
and identified by the sha256 of its files.

The data set is always whole recordings: the train/test split is by recording, never by frame
(neighbouring samples of one vehicle are near copies, so a split by frame would test on the
training data).  :func:`split` is the one split the bench uses, and ``predictor evaluate``
refuses a recording whose digest is among the model's training recordings.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cases.errors import InputError
from verify.highd.predictor import features, labels
from verify.highd.predictor.labels import CutInEvent
from verify.highd.reader import Recording, read_recording, recording_paths
from verify.inputs import shown
from verify.limits import MAX_PREDICTOR_SAMPLES

Events = Callable[[Recording], Sequence[CutInEvent]]


def extracted_events(rec: Recording) -> Sequence[CutInEvent]:
    """The extractor's cut-in events of ``rec`` (the labels on real data: nothing else says
    which lane changes are cut-ins)."""
    from verify.highd.extract import extract

    return extract(rec).events


@dataclass(frozen=True)
class DataSet:
    samples: features.Samples
    targets: labels.Targets
    recordings: list[dict[str, object]]
    """{"recording": number, "sha256": digest of its files} in the order read."""
    events: int
    """Cut-in events found in the recordings."""


def dataset(folder: str | Path, numbers: Sequence[int], events: Events = extracted_events,
            progress: Callable[[str], None] | None = None) -> DataSet:
    """Samples and targets of recordings ``numbers`` of ``folder``."""
    parts, targets, recordings, found = [], [], [], 0
    total = 0
    for i, n in enumerate(numbers, 1):
        digest = recording_digest(folder, n)
        rec = read_recording(folder, n)
        evs = list(events(rec))
        s = features.samples(rec)
        total += s.size
        if total > MAX_PREDICTOR_SAMPLES:
            raise InputError(f"{folder}: more than {MAX_PREDICTOR_SAMPLES:,} samples in "
                             f"recordings {', '.join(f'{m:02d}' for m in numbers[:i])} (the "
                             "limit); give fewer with --recordings")
        parts.append(s)
        targets.append(labels.targets(rec, s, evs))
        recordings.append({"recording": n, "sha256": digest})
        found += len(evs)
        if progress:
            progress(f"recording {n:02d} ({i}/{len(numbers)}): {s.size:,} samples, "
                     f"{len(evs)} cut-ins")
    return DataSet(features.concatenate(parts), labels.concatenate(targets), recordings, found)


def recording_digest(folder: str | Path, number: int) -> str:
    """sha256 of a recording's three files, in the order the reader reads them: the
    recording's identity (a copy in another folder is the same recording)."""
    h = hashlib.sha256()
    for p in recording_paths(folder, number):
        try:
            with p.open("rb") as fh:
                for chunk in iter(lambda: fh.read(2**20), b""):
                    h.update(chunk)
        except OSError as err:
            raise InputError(f"{shown(p)}: cannot read ({err.strerror})") from None
    return h.hexdigest()


def split(numbers: Sequence[int], test: int, seed: int) -> tuple[list[int], list[int]]:
    """(train, test) recordings: ``test`` of ``numbers`` drawn at random, the others to train
    on; each recording in exactly one."""
    if not 1 <= test < len(numbers):
        raise InputError(f"{test} test recordings of {len(numbers)}: at least one each is "
                         "needed for training and testing")
    chosen = set(np.random.default_rng(seed).choice(np.asarray(numbers), test, replace=False)
                 .tolist())
    return [n for n in numbers if n not in chosen], [n for n in numbers if n in chosen]


def overlap(trained: Sequence[dict[str, object]], tested: Sequence[dict[str, object]]
            ) -> list[int]:
    """The tested recordings whose files are byte for byte one the model was trained on."""
    seen = {r["sha256"] for r in trained}
    return [int(str(r["recording"])) for r in tested if r["sha256"] in seen]
