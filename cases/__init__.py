"""Logical scenarios: parameter spaces, named grids, worlds per profile."""

from __future__ import annotations

from cases import cut_in
from cases.base import Case, InputError

CASES: dict[str, Case] = {
    cut_in.CASE.name: cut_in.CASE,
}
"""Every case by name."""

__all__ = ["CASES", "Case", "InputError"]
