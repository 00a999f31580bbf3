"""The box: ranges of a case's parameters (display units) that falsification searches,
certification partitions and a sweep samples.  Every way to name one ends here.

A box is given by name (one of the case's), by ``NAME=LOW:HIGH,...`` at the command line or in
a TOML file's ``[box]`` table; parameters it does not name take the case's defaults
(:func:`case_box`, :func:`certify_box`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from cases.errors import InputError

if TYPE_CHECKING:
    from cases.base import Case

# The cases' modules (and with them the models and CasADi) load only where a case's box is
# read: a black-box falsification uses Box alone.

F64 = NDArray[np.float64]

Ranges = dict[str, tuple[float, float]]
"""Parameter name → (low, high), display units."""


@dataclass(frozen=True)
class Box:
    """Parameter ranges in display units; the search runs in the unit cube."""

    names: tuple[str, ...]
    lo: F64
    hi: F64

    @classmethod
    def from_mapping(cls, box: Mapping[str, tuple[float, float]]) -> Box:
        names = tuple(box)
        lo = np.array([float(box[k][0]) for k in names])
        hi = np.array([float(box[k][1]) for k in names])
        bad = [k for k, a, b in zip(names, lo, hi)
               if not (math.isfinite(a) and math.isfinite(b) and a <= b)]
        if bad:
            raise InputError(f"box {bad[0]}: expected finite LOW <= HIGH")
        return cls(names, lo, hi)

    @property
    def dim(self) -> int:
        return len(self.names)

    def to_params(self, u: F64) -> F64:
        """Unit cube → parameters; exact at the corners (u = 0 gives lo, u = 1 gives hi)."""
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0)
        x = self.lo + u * (self.hi - self.lo)
        return np.clip(np.where(u >= 1.0, self.hi, x), self.lo, self.hi)

    def to_unit(self, x: F64) -> F64:
        return (np.asarray(x, dtype=np.float64) - self.lo) / np.where(
            self.hi > self.lo, self.hi - self.lo, 1.0)

    def as_dict(self) -> dict[str, list[float]]:
        return {k: [float(a), float(b)] for k, a, b in zip(self.names, self.lo, self.hi)}

    def ranges(self) -> Ranges:
        return {k: (float(a), float(b)) for k, a, b in zip(self.names, self.lo, self.hi)}


def case_box(case: Case, box: Mapping[str, tuple[float, float]] | None) -> Box:
    """The case's first named box, with the entries of ``box`` replacing its ranges; a
    parameter with neither is fixed at its default (LOW = HIGH), or is an error."""
    base: Ranges = dict(next(iter(case.boxes.values()), {}))
    for k, v in (box or {}).items():
        case.space[k]  # raises on an unknown name
        base[k] = (float(v[0]), float(v[1]))
    for p in case.space.parameters:
        if p.name not in base:
            if p.default is None:
                raise InputError(f"box: no range for {p.name} of case {case.name}")
            base[p.name] = (p.default, p.default)
        lo, hi = base[p.name]
        if not (p.low <= lo <= hi <= p.high):
            raise InputError(f"box {p.name}={lo:g}:{hi:g}: outside the case's bounds "
                             f"[{p.low:g}, {p.high:g}] {p.unit} or LOW > HIGH")
    return Box.from_mapping({p.name: base[p.name] for p in case.space.parameters})


def certify_box(case: Case, box: Ranges | None) -> Box:
    """The box to certify: the case's ``certify`` box (else its first), entries replaced."""
    named = case.boxes.get("certify")
    if named is not None:
        merged = dict(named)
        merged.update(box or {})
        box = merged
    return case_box(case, box)


def resolve_box(spec: str, case: Case) -> Ranges:
    """A named box of the case, or ``NAME=LOW:HIGH,...`` (the rest keep the case's bounds)."""
    from cases.base import parse_box

    if spec in case.boxes:
        return dict(case.boxes[spec])
    if "=" not in spec:
        raise InputError(
            f"unknown box {spec!r} for case {case.name}; named boxes: "
            f"{', '.join(case.boxes) or 'none'}, or give NAME=LOW:HIGH,..."
        )
    return parse_box(spec, case.space)


def box_option(spec: str | None, case: Case) -> Ranges | None:
    """A ``--box`` of falsification and certification: a named box, or the entries of
    ``NAME=LOW:HIGH,...`` only (:func:`case_box` or :func:`certify_box` fill in the others)."""
    if spec is None:
        return None
    box = resolve_box(spec, case)  # a named box, or every parameter (the rest: its bounds)
    if spec in case.boxes:
        return box
    given = {item.partition("=")[0].strip() for item in spec.split(",") if item.strip()}
    return {k: v for k, v in box.items() if k in given}


def box_from_toml(path: str, case: Case) -> Ranges:
    """The ``[box]`` table of a TOML file: ``NAME = [LOW, HIGH]`` per parameter."""
    from cases.base import parse_box
    from verify.inputs import load_toml, toml_values

    doc = load_toml(path)
    table = doc.get("box")
    if not isinstance(table, dict):
        raise InputError(f"{path}: no [box] table")
    text = []
    for key, raw in table.items():
        vals = toml_values(raw, f"{path}: box.{key}")
        if len(vals) != 2:
            raise InputError(f"{path}: box.{key} must be [low, high]")
        text.append(f"{key}={vals[0]!r}:{vals[1]!r}")
    return parse_box(",".join(text), case.space)


def sample_box(box: Mapping[str, tuple[float, float]], n: int, seed: int
               ) -> dict[str, np.ndarray]:
    """``n`` scrambled-Sobol points in the box (display units), reproducible by ``seed``."""
    from scipy.stats import qmc

    from cases.base import MAX_SCENARIOS

    if n <= 0:
        raise InputError(f"--samples: {n} must be positive")
    if n > MAX_SCENARIOS:
        raise InputError(f"--samples: {n:,} is more than {MAX_SCENARIOS:,} scenarios")
    if seed < 0:
        raise InputError(f"--seed: {seed} must be 0 or more")
    names = list(box)
    lo = np.array([box[k][0] for k in names])
    hi = np.array([box[k][1] for k in names])
    sampler = qmc.Sobol(d=len(names), scramble=True, seed=seed)
    m = int(np.ceil(np.log2(n)))
    u = sampler.random_base2(m)[:n]
    pts = lo + u * (hi - lo)
    return {k: pts[:, i] for i, k in enumerate(names)}
