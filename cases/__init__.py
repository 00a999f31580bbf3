"""Logical scenarios: parameter spaces, named grids, worlds per profile."""

from __future__ import annotations

from cases import car_following, cut_in, cut_in_brake, cut_in_traffic, cut_out
from cases.base import Case, InputError

CASES: dict[str, Case] = {
    cut_in.CASE.name: cut_in.CASE,
    cut_in_brake.CASE.name: cut_in_brake.CASE,
    cut_in_traffic.CASE.name: cut_in_traffic.CASE,
    cut_out.CASE.name: cut_out.CASE,
    car_following.CASE.name: car_following.CASE,
}
"""Every case by name."""

__all__ = ["CASES", "Case", "InputError"]
