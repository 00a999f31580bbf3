"""What every command shares: the parser that fails in one line, the flags' checks, and the
one JSON object of ``--json``."""

from __future__ import annotations

import argparse
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from cases import InputError
from verify.registry import CASES
from verify.report.files import check_writable, json_ready

EXIT_FAILED = 1
"""Well-formed evidence that does not verify (a replay that differs, a certificate that does
not re-prove): the first line gives the verdict, then every problem, one a line."""
EXIT_BAD_INPUT = 2
"""The input cannot be used: one line naming the culprit."""
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


class Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


MIN_DT, MAX_DT = 0.001, 0.1
"""s.  Contact is tested at the samples: at 0.1 s and the cases' speed bounds (250 km/h) the
relative motion per step stays below 7 m, less than two vehicle lengths (8.6 m), so no contact
falls between two samples; below 1 ms the runs get needlessly long."""


def freq_from_dt(dt: float) -> float:
    """``--dt`` as a rate (Hz), within [MIN_DT, MAX_DT]."""
    if not (np.isfinite(dt) and MIN_DT <= dt <= MAX_DT):
        raise InputError(f"--dt: {dt!r} s must be between {MIN_DT:g} and {MAX_DT:g} s "
                         "(larger steps could jump over a contact)")
    return 1.0 / dt


def out_path(path: str, what: str = "--out") -> Path:
    """An output folder that can take files (checked before any computation)."""
    if not path.strip():
        raise InputError(f"{what}: empty folder name")
    p = Path(path)
    check_writable(p, what)
    return p


def optional_out(path: str | None) -> Path | None:
    """``--out`` if given (see :func:`out_path`)."""
    return out_path(path) if path else None


def plot_path(path: str | None) -> Path | None:
    if path is None:
        return None
    if not path.strip() or Path(path).is_dir():
        raise InputError(f"--plot {path!r}: expected a PNG file name")
    target = Path(path)
    check_writable(target.parent if str(target.parent) else Path("."), "--plot")
    return target


def all_parameters() -> dict[str, str]:
    """Every case's parameters (name → description and unit): ``simulate``'s flags."""
    names: dict[str, str] = {}
    for case in CASES.values():
        for p in case.space.parameters:
            names.setdefault(p.name, f"{p.description} ({p.unit})")
    return names


PLUGIN_HELP = "package.module:Name or a cutin.models entry point (a plug-in)"
"""How a plug-in is named, in the help of every flag that takes a model."""

FILE_PLUGIN_HELP = ("the plug-in (package.module:Name) a file made with one records; its source "
                    "is checked against the file's digest")
"""``--model`` of the commands that read a file (code named in a file is never imported)."""


Handler = Callable[[argparse.Namespace], int]


def finish(parser: argparse.ArgumentParser, handler: Handler) -> None:
    """Every command's last flag, ``--json``, and the function that runs it."""
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(handler=handler)


def respond(as_json: bool, payload: Any, show: Callable[[], None], code: int = 0) -> int:
    """One JSON object on stdout with ``--json``, else the text ``show`` prints; the exit
    code."""
    if as_json:
        print(json.dumps(json_ready(payload)))
    else:
        show()
    return code
