"""The ``cutin`` command line.

Every command accepts ``--json`` and then prints exactly one JSON object to stdout (progress
goes to stderr).  The JSON keys are a contract: keys may be added, never renamed.
Bad input gets a one-line error naming the culprit and exit code 2.  SIGINT and SIGTERM end a
command with one line and exit code 130 or 143, a stdout closed by its reader quietly with
141; whatever ends a command, its temporary files go and its output folders keep either the
earlier run's files or all of its own (docs/cli.md).
"""

from __future__ import annotations

import argparse
import io
import os
import signal
import sys
import threading
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from types import FrameType

from verify.cli.exits import (
    EXIT_BAD_INPUT,
    EXIT_BROKEN_PIPE,
    EXIT_SIGINT,
    EXIT_SIGTERM,
    Terminated,
)


def build_parser() -> argparse.ArgumentParser:
    from verify.cli import (
        bench,
        certify,
        falsify,
        highd,
        listing,
        predictor,
        risk,
        run,
        sensitivity,
        simulate,
        sweep,
    )
    from verify.cli.common import Parser

    parser = Parser(prog="cutin", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in (simulate, sweep, run, bench, falsify, certify, risk, sensitivity, highd,
                  predictor, listing):
        group.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Runs one command; its exit code.  ``argv`` None: the process's own arguments, and the
    command is the process (the ``cutin`` script, ``python -m verify.cli``): a signal that
    arrives once it has ended is then ignored, since its files and output are complete, rather
    than killing the interpreter on its way out (exit -15 instead of the command's code)."""
    with _sigterm_raises(final=argv is None):
        if sys.stdout is None:
            # (descriptor 1 closed, ``cutin list >&-``: the results have nowhere to go, and
            # the next file opened, a lock or a worker's pipe, would take its number)
            return _fail("cutin: error: stdout: closed; give the command an output "
                         "(>/dev/null to discard it)", EXIT_BAD_INPUT)
        try:
            return _command(argv)
        except KeyboardInterrupt:
            return _fail("cutin: interrupted", EXIT_SIGINT)
        except Terminated:
            return _fail("cutin: terminated", EXIT_SIGTERM)
        except BrokenPipeError:
            _quiet_stdout()
            return EXIT_BROKEN_PIPE
        except OSError as err:  # (files name theirs; this is stdout, stderr or a path)
            where = f"{os.fsdecode(err.filename)}: " if err.filename else ""
            text = f"{where}{err.strerror or err}".encode("utf-8", "backslashreplace")
            return _fail(f"cutin: error: {text.decode()}", EXIT_BAD_INPUT)


def _command(argv: list[str] | None) -> int:
    # Loaded here, once SIGTERM raises: a signal while the tool loads gets its one line too.
    from cases import InputError
    from verify.report.outputs import command_outputs

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # a refused option (one line, exit 2), or --help (0)
        return stop.code if isinstance(stop.code, int) else EXIT_BAD_INPUT
    # The arguments as typed: the benchmarks write them above the tables they measured.
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        with command_outputs(), _paths_print_escaped():
            code: int = args.handler(args)
        return code
    except InputError as err:
        return _fail(f"cutin: error: {err}", EXIT_BAD_INPUT)


_STOPPING: list[bool] = [False]
"""Whether the command is stopping already: only the first signal raises."""


def _stop(signum: int, frame: FrameType | None) -> None:
    """SIGINT raises KeyboardInterrupt and SIGTERM :class:`Terminated`, once: a signal that
    follows (a second Ctrl-C, SIGINT after SIGTERM) while the first unwinds or its line is
    printed is swallowed, since any bytecode on the way out, the ending's own included, could
    otherwise be cut by a second exception (a traceback, or death by the signal)."""
    if _STOPPING[0]:
        return
    _STOPPING[0] = True
    raise KeyboardInterrupt if signum == signal.SIGINT else Terminated


_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextmanager
def _sigterm_raises(final: bool = False) -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` during the command and SIGINT KeyboardInterrupt,
    the first of them only (:func:`_stop`); the handlers are restored at its end.  A SIGTERM
    that the caller ignores stays ignored.  ``final``: main() is the process's own command (the
    ``cutin`` script), so both signals are ignored from its end on: restored, a second Ctrl-C
    while the interpreter shuts down would kill the process by SIGINT after its one line, or
    print a traceback from an exit handler."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.getsignal(s) for s in _SIGNALS}
    _STOPPING[0] = False
    if previous[signal.SIGTERM] == signal.SIG_DFL:
        signal.signal(signal.SIGTERM, _stop)
    if previous[signal.SIGINT] is signal.default_int_handler:
        signal.signal(signal.SIGINT, _stop)
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, signal.SIG_IGN if final else
                          signal.SIG_DFL if handler is None else handler)


def _fail(message: str, code: int) -> int:
    """One line on stderr; the exit code.  A second signal meanwhile is ignored: the command
    is ending already."""
    if threading.current_thread() is threading.main_thread():
        for s in _SIGNALS:
            signal.signal(s, signal.SIG_IGN)
    with suppress(OSError):
        # (on a terminal, a progress bar's unfinished line is cleared first)
        erase = "\r\033[K" if sys.stderr.isatty() else ""
        print(erase + message, file=sys.stderr, flush=True)
    return code


def _quiet_stdout() -> None:
    """Points a closed stdout at /dev/null, so that the interpreter's flush at exit has
    nowhere to fail (it would print "Exception ignored … BrokenPipeError")."""
    stream = sys.stdout
    if stream is not sys.__stdout__ or stream is None:
        return  # (stdout replaced by a caller, e.g. a test capturing it)
    with suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stream.fileno())
        os.close(devnull)


@contextmanager
def _paths_print_escaped() -> Iterator[None]:
    """A path's bytes that are not UTF-8 (which Python keeps as surrogate escapes) print
    escaped (``\\udcff``, as the one-line errors show them) where printing the path would
    otherwise fail."""
    stream = sys.stdout
    if not isinstance(stream, io.TextIOWrapper) or stream.errors != "strict":
        yield
        return
    stream.reconfigure(errors="backslashreplace")
    try:
        yield
    finally:
        with suppress(OSError, ValueError):
            stream.reconfigure(errors="strict")
