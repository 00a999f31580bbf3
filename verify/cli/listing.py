"""``cutin list``: what the tool knows."""

from __future__ import annotations

import argparse
from typing import Any

from verify.cli.common import finish, respond
from verify.report.catalog import catalog, print_catalog


def add_parsers(sub: Any) -> None:
    ls = sub.add_parser("list", help="cases, grids, boxes, models and profiles")
    finish(ls, cmd_list)


def cmd_list(args: argparse.Namespace) -> int:
    return respond(args.json, catalog() if args.json else None, print_catalog)
