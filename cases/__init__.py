"""Logical scenarios: parameter spaces, named grids, worlds per profile.

``CASES`` and ``Case`` load on first use (PEP 562): ``from cases import InputError`` alone, as
a black-box falsification needs, must not import every case and model and with them CasADi.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from cases.errors import InputError

if TYPE_CHECKING:
    from cases.base import Case

    CASES: dict[str, Case]
    """Every case by name."""


def __getattr__(name: str) -> Any:
    if name == "Case":
        from cases.base import Case

        return Case
    if name == "CASES":
        from cases import (
            car_following,
            cut_in,
            cut_in_brake,
            cut_in_traffic,
            cut_out,
            recorded_cut_in,
        )

        found = {c.CASE.name: c.CASE for c in (cut_in, cut_in_brake, cut_in_traffic, cut_out,
                                                car_following, recorded_cut_in)}
        globals()["CASES"] = found  # one dictionary for every caller, as before
        return found
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["CASES", "Case", "InputError"]
