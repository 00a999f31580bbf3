"""docs/results.md is written by commands, never typed: a benchmark given ``--results FILE``
replaces its own marked sections (``<!-- results:NAME -->`` … ``<!-- /results:NAME -->``) with
the tables it has just measured, under the command that made them and the machine they ran on.

The file is checked before anything is measured (a bench of hours must not end with nowhere to
write) and rewritten atomically, so an interrupted write leaves the old file whole.
"""

from __future__ import annotations

import math
import os
import platform
import re
import shlex
import sys
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

from cases.base import InputError
from verify.inputs import read_bounded
from verify.report.files import atomic_path

MINUS = "\u2212"
"""The tables print negative numbers with a minus sign, not a hyphen (as typeset text does)."""


def machine() -> str:
    """The machine in one line: cores, memory, architecture, OS and Python."""
    cores = os.cpu_count() or 1
    try:
        memory = f", {os.sysconf('SC_PHYS_PAGES') * os.sysconf('SC_PAGE_SIZE') / 2**30:.0f} GiB"
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        memory = ""
    return (f"{cores} cores{memory}, {platform.machine()}, {platform.system()}, "
            f"Python {platform.python_version()}")


def command_line(argv: Sequence[str] | None = None) -> str:
    """The command as it was typed (``cutin`` and its arguments, shell-quoted)."""
    args = list(sys.argv[1:] if argv is None else argv)
    return "cutin " + " ".join(shlex.quote(a) for a in args)


def markdown_table(header: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines)


def number(x: float, decimals: int) -> str:
    """``x`` with ``decimals`` decimals, thousands separated by commas, a minus sign if < 0."""
    text = f"{x:,.{decimals}f}"
    return MINUS + text[1:] if text.startswith("-") else text


def significant(x: float) -> str:
    """``x`` to three significant figures but never fewer than no decimals, at most two
    (121, 10.5, 1.70, 0.05): how the tables print scenario parameters."""
    if x == 0 or not math.isfinite(x):
        return number(x, 2) if x == 0 else str(x)
    decimals = min(2, max(0, 2 - math.floor(math.log10(abs(x)))))
    text = number(x, decimals)
    # Rounding may carry into one more digit (99.96 → 100.0): print that with one decimal less.
    if decimals and len(text.lstrip(MINUS).split(".")[0].replace(",", "")) > 3 - decimals:
        text = number(x, decimals - 1)
    return text


def _markers(name: str) -> tuple[str, str]:
    return f"<!-- results:{name} -->", f"<!-- /results:{name} -->"


def check_results_file(path: Path, names: Sequence[str]) -> str:
    """The file's text; InputError (one line) unless it can be read and holds exactly one
    section of each of ``names``."""
    try:
        text = read_bounded(path).decode("utf-8")
    except InputError as err:
        raise InputError(f"--results {err}") from None
    except UnicodeDecodeError:
        raise InputError(f"--results {path}: not a UTF-8 text file") from None
    for name in names:
        start, end = _markers(name)
        lines = text.splitlines()
        if (lines.count(start) != 1 or lines.count(end) != 1
                or lines.index(start) > lines.index(end)):
            raise InputError(f"--results {path}: needs exactly one section {start} … {end}")
    return text


def replace_sections(text: str, sections: Mapping[str, str], command: str,
                     where: str | None) -> str:
    """``text`` with each named section's content replaced by a line naming ``command`` (and
    the machine ``where``, None for tables no machine measured) and the section's body."""
    for name, body in sections.items():
        start, end = _markers(name)
        ran = f"`{command}`" + (f" on {where}" if where else "")
        block = f"{start}\n{ran}:\n\n{body.strip()}\n{end}"
        pattern = "^" + re.escape(start) + "$.*?^" + re.escape(end) + "$"
        # (a function, so that backslashes in the block are not read as group references)
        text = re.sub(pattern, _literal(block), text, count=1, flags=re.S | re.M)
    return text


def _literal(text: str) -> Callable[[re.Match[str]], str]:
    return lambda _: text


def update_results(path: Path, sections: Mapping[str, str], argv: Sequence[str] | None,
                   measured: bool = True) -> None:
    """Replaces ``sections`` (name → markdown) of ``path`` atomically, under the command
    ``argv`` and (if ``measured``) this machine."""
    text = check_results_file(path, list(sections))
    new = replace_sections(text, sections, command_line(argv), machine() if measured else None)
    with atomic_path(path) as tmp:
        tmp.write_text(new, encoding="utf-8")
