"""What every command shares: the parser that fails in one line, the flags' checks, and the
one JSON object of ``--json``."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from cases import InputError

# The exit codes are defined where the command line finds them before loading anything heavy.
from verify.cli.exits import EXIT_BAD_INPUT as EXIT_BAD_INPUT
from verify.cli.exits import EXIT_BROKEN_PIPE as EXIT_BROKEN_PIPE
from verify.cli.exits import EXIT_FAILED as EXIT_FAILED
from verify.cli.exits import EXIT_SIGINT as EXIT_SIGINT
from verify.cli.exits import EXIT_SIGTERM as EXIT_SIGTERM
from verify.inputs import shown
from verify.limits import MAX_DT, MIN_DT
from verify.registry import CASES
from verify.report.files import IMAGE_FORMATS, check_file_target, json_ready
from verify.report.outputs import claim, commit_outputs


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def freq_from_dt(dt: float) -> float:
    """``--dt`` as a rate (Hz), within [MIN_DT, MAX_DT]."""
    if not (np.isfinite(dt) and MIN_DT <= dt <= MAX_DT):
        raise InputError(f"--dt: {dt!r} s must be between {MIN_DT:g} and {MAX_DT:g} s "
                         "(larger steps could jump over a contact)")
    return 1.0 / dt


def out_path(path: str, what: str = "--out") -> Path:
    """An output folder, claimed for this command before any computation: it can take files,
    no other run writes there, and its manifest (if any) is valid
    (:mod:`verify.report.outputs`)."""
    if not path.strip():
        raise InputError(f"{what}: empty folder name")
    p = Path(path)
    claim(p, what)
    return p


def optional_out(path: str | None) -> Path | None:
    """``--out`` if given (see :func:`out_path`; an empty name is an error, not absent)."""
    return None if path is None else out_path(path)


def file_name(path: str, what: str) -> Path:
    """A file to write, as typed: not empty, and not a folder's name (``y.pdf/``, which Path
    would quietly read as ``y.pdf``)."""
    if not path.strip():
        raise InputError(f"{what} {path!r}: expected a file name")
    if path.endswith(("/", os.sep)):
        raise InputError(f"{what} {path!r}: names a folder (it ends with a slash), expected "
                         "a file name")
    return Path(path)


def plot_path(path: str | None, what: str = "--plot") -> Path | None:
    """An image file to write: PNG, PDF or SVG by its extension (any other is refused), in
    a folder that takes files."""
    if path is None:
        return None
    target = file_name(path, what)
    if target.suffix.lower() not in IMAGE_FORMATS:
        raise InputError(f"{what} {path!r}: expected a file name ending in "
                         f"{', '.join(IMAGE_FORMATS)}")
    check_file_target(target, what)
    return target


def all_parameters() -> dict[str, str]:
    """Every case's parameters (name → description and unit): ``simulate``'s flags."""
    names: dict[str, str] = {}
    for case in CASES.values():
        for p in case.space.parameters:
            names.setdefault(p.name, f"{p.description} ({p.unit})")
    return names


def given_parameters(args: argparse.Namespace, case: Any) -> dict[str, float]:
    """The scenario parameters given as flags (``simulate``'s), each one of ``case``'s (a
    parameter of another case is refused, naming its flag)."""
    given = {n: getattr(args, n) for n in all_parameters() if getattr(args, n) is not None}
    foreign = [n for n in given if n not in case.space.names]
    if foreign:
        raise InputError(f"--{foreign[0].replace('_', '-')} is not a parameter of {case.name} "
                         f"(its parameters: {', '.join(case.space.names)})")
    return given


PLUGIN_HELP = "package.module:Name or a cutin.models entry point (a plug-in)"
"""How a plug-in is named, in the help of every flag that takes a model."""

FILE_PLUGIN_HELP = ("the plug-in (package.module:Name) a file made with one records; its source "
                    "is checked against the file's digest")
"""``--model`` of the commands that read a file (code named in a file is never imported)."""


Handler = Callable[[argparse.Namespace], int]


def once(names: list[str], spec: str) -> list[str]:
    """``names`` (from ``--model spec``) unless one is named twice: the same model run twice
    would count its events twice."""
    seen: set[str] = set()
    for n in names:
        if n in seen:
            raise InputError(f"--model {spec!r}: {n} is in the list twice")
        seen.add(n)
    return names


def finish(parser: argparse.ArgumentParser, handler: Handler) -> None:
    """Every command's last flag, ``--json``, and the function that runs it."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(handler=handler)


def respond(as_json: bool, payload: Any, show: Callable[[], None], code: int = 0) -> int:
    """Every command's end: its output folders' files moved into place, then one JSON object
    on stdout with ``--json``, else the text ``show`` prints; the exit code."""
    commit_outputs()
    try:
        if as_json:
            print(json.dumps(json_ready(payload)))
        else:
            show()
        sys.stdout.flush()
    except BrokenPipeError:
        raise
    except OSError as err:  # (``show`` only prints)
        raise InputError(f"stdout: cannot write ({err.strerror})") from None
    return code


EVENTS_HELP = ("recorded_cut_in: the events file to replay (cutin highd extract --out; default "
               "the case's built-in events)")
"""``--events`` of the commands that run a case."""


def add_events_option(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--events", help=EVENTS_HELP)


def case_with_events(args: argparse.Namespace) -> Any:
    """The case named by ``args.case``, with the events of ``--events`` bound when given (only
    ``recorded_cut_in`` replays events)."""
    from cases.recorded_cut_in import RecordedCutIn
    from verify.registry import get_case

    case = get_case(args.case)
    path = getattr(args, "events", None)
    if path is None:
        return case
    if not isinstance(case, RecordedCutIn):
        raise InputError(f"--events: case {case.name} replays no events (recorded_cut_in "
                         "does)")
    return events_case(path)


def events_case(path: str) -> Any:
    """The ``recorded_cut_in`` case with the events file ``path`` bound, and the file's sha256
    digest (a counterexample records it: its replay must be given the same file)."""
    from cases.recorded_cut_in import CASE
    from verify.highd.events import read_events

    before = _identity(path)
    events = read_events(path)  # (its own one-line errors: no such file, malformed...)
    digest = file_sha256(path)
    # The digest must be that of the bytes the events came from: a file rewritten between
    # the read and the hashing is refused, not recorded under another file's digest.
    if before is None or _identity(path) != before:
        raise InputError(f"--events {shown(Path(path))}: the file changed while it was read")
    return CASE.with_events(events, sha256=digest)


def _identity(path: str) -> tuple[int, int, int, int] | None:
    """The file's device, inode, size and modification time (ns); None if it has none."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns


def file_sha256(path: str) -> str:
    """The sha256 digest (hex) of a file's bytes (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
    except OSError as err:
        raise InputError(f"--events {shown(Path(path))}: cannot read ({err.strerror})"
                         ) from None
    return digest.hexdigest()
