"""``cutin highd read``: read, validate and summarise highD-format recordings
(docs/highd.md); ``cutin highd generate`` is in ``highd_generate``."""

from __future__ import annotations

import argparse
import sys
from typing import Any

from cases import InputError
from verify.cli import highd_extract, highd_generate
from verify.cli.common import finish, respond
from verify.highd.reader import read_recording, recordings_in
from verify.highd.summary import summary

MAX_RECORDING = 99
"""highD names its recordings with two digits."""


def recording_list(text: str) -> list[int]:
    """``01,02``: recording numbers from 1 to ``MAX_RECORDING``, each once."""
    numbers = []
    for part in text.split(","):
        part = part.strip()
        if not part.isdigit() or not 1 <= int(part) <= MAX_RECORDING:
            raise argparse.ArgumentTypeError(f"{part!r} is not a recording number from 1 to "
                                             f"{MAX_RECORDING}")
        if int(part) in numbers:
            raise argparse.ArgumentTypeError(f"recording {part} named twice")
        numbers.append(int(part))
    return numbers


def add_parsers(sub: Any) -> None:
    h = sub.add_parser("highd", help="recordings in the highD format")
    hsub = h.add_subparsers(dest="highd_command", required=True, parser_class=type(h))
    r = hsub.add_parser("read", help="read and validate recordings, print a summary of each")
    r.add_argument("dir", help="folder holding NN_recordingMeta.csv, NN_tracksMeta.csv and "
                               "NN_tracks.csv")
    r.add_argument("--recordings", type=recording_list,
                   help="recording numbers, e.g. 01,02 (default every one in DIR)")
    finish(r, cmd_highd_read)
    highd_extract.add_parsers(hsub, recording_list)
    highd_generate.add_parser(hsub)


def cmd_highd_read(args: argparse.Namespace) -> int:
    numbers = args.recordings if args.recordings is not None else recordings_in(args.dir)
    if not numbers:
        raise InputError(f"{args.dir}: no NN_recordingMeta.csv in the folder")
    out = []
    for i, n in enumerate(numbers, 1):
        out.append(summary(read_recording(args.dir, n)))
        if len(numbers) > 1:  # (one recording reads in seconds; a bad one's error stays alone)
            print(f"read recording {n:02d} ({i}/{len(numbers)})", file=sys.stderr)

    def show() -> None:
        for s in out:
            print(f"recording {s['recording']:02d}: {s['vehicles']} vehicles, {s['rows']:,} "
                  f"rows, {s['frames']:,} frames at {s['frame_rate']:g} Hz "
                  f"({s['seconds']:.2f} s)")
            for direction, d in s["directions"].items():
                toward = "-x" if direction == "1" else "+x"
                lanes = ", ".join(map(str, d["lanes"]))
                trucks = f"{d['trucks']} truck{'' if d['trucks'] == 1 else 's'}"
                print(f"  direction {direction} (toward {toward}): {d['vehicles']} vehicles "
                      f"({trucks}), lanes {lanes} (right to left)")

    return respond(args.json, {"recordings": out}, show)
