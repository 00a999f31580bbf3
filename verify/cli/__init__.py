"""The ``cutin`` command line.

Every command accepts ``--json`` and then prints exactly one JSON object to stdout (progress
goes to stderr).  The JSON keys are a contract: keys may be added, never renamed.
Bad input gets a one-line error naming the culprit and exit code 2.
"""

from __future__ import annotations

import argparse
import sys

from cases import InputError
from verify.cli import bench, certify, falsify, listing, run, simulate, sweep
from verify.cli.common import EXIT_BAD_INPUT, Parser


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="cutin", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=Parser)
    for group in (simulate, sweep, run, bench, falsify, certify, listing):
        group.add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as stop:  # a refused option (one line, exit 2), or --help (0)
        return stop.code if isinstance(stop.code, int) else EXIT_BAD_INPUT
    # The arguments as typed: the benchmarks write them above the tables they measured.
    args.argv = list(sys.argv[1:] if argv is None else argv)
    try:
        code: int = args.handler(args)
        return code
    except InputError as err:
        print(f"cutin: error: {err}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("cutin: interrupted", file=sys.stderr)
        return 130
