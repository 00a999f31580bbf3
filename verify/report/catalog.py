"""``cutin list``: the cases (parameters, grids, boxes), models, planners, variants and
profiles the tool knows."""

from __future__ import annotations

from typing import Any

from verify.registry import CASES, MODELS, PLANNERS, PROFILES, VARIANTS


def catalog() -> dict[str, Any]:
    """What ``cutin list --json`` prints."""
    return {
        "cases": {c.name: {
            "description": c.description,
            "parameters": {p.name: {"unit": p.unit, "low": p.low, "high": p.high,
                                    "description": p.description, "default": p.default}
                           for p in c.space.parameters},
            "grids": {g.name: g.size for g in c.grids.values()},
            "boxes": c.boxes,
            "models": list(c.supported_models or MODELS),
        } for c in CASES.values()},
        "models": list(MODELS),
        "planners": list(PLANNERS),
        "variants": list(VARIANTS),
        "profiles": list(PROFILES),
    }


def print_catalog() -> None:
    for case in CASES.values():
        print(f"case {case.name}: {case.description}")
        for p in case.space.parameters:
            default = "" if p.default is None else f" (default {p.default:g})"
            print(f"  {p.name:<9} {p.unit:<5} [{p.low:g}, {p.high:g}]  {p.description}{default}")
        for g in case.grids.values():
            print(f"  grid {g.name}: {g.size:,} scenarios  {g.description}")
        for b in case.boxes:
            print(f"  box {b}: " + ", ".join(f"{k}={lo:g}:{hi:g}"
                                            for k, (lo, hi) in case.boxes[b].items()))
        if case.supported_models:
            print(f"  models: {', '.join(case.supported_models)}")
    print(f"models: {', '.join(MODELS)}; planners: {', '.join(PLANNERS)}; variants: "
          f"{', '.join(VARIANTS)}")
    print(f"profiles: {', '.join(PROFILES)}")
