"""The checks of :func:`~verify.falsify.search.falsify`'s arguments as a Python caller gives
them: numpy numbers are numbers, and anything else wrong is one :class:`InputError` line naming
the culprit, before anything is simulated (a raw TypeError from deep inside says neither what
nor where)."""

from __future__ import annotations

import math
import numbers
import operator
from collections.abc import Mapping

import numpy as np

from cases.errors import InputError
from verify.box import F64, Box

BOX_FORM = "a box is a mapping name -> (low, high), such as {'a': (0.0, 1.0), 'b': (-2, 2)}"
"""What every error about the box's shape repeats: the one form the falsifier takes."""

NAN_POLICIES = ("error", "worst")
"""What a NaN from a black box means: an error naming the point, or the worst value (+inf:
no verdict, never a falsification)."""


def _kind(value: object) -> str:
    return type(value).__name__


def whole(value: object, name: str, low: int, high: int | None, what: str) -> int:
    """A whole number from ``low`` to ``high`` (None: no upper limit) as a plain int: numpy's
    integers are whole numbers (``np.int64(50)``), a boolean or a float is none."""
    n: int | None = None
    if not isinstance(value, (bool, np.bool_)):
        try:
            n = operator.index(value)  # type: ignore[arg-type]
        except TypeError:
            n = None
    if n is None or n < low or (high is not None and n > high):
        raise InputError(f"{name}: {value!r} must be {what}")
    return int(n)


def real(value: object, name: str) -> float:
    """A finite number (numpy's included; a boolean is none) as a float."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise InputError(f"{name}: {value!r} ({_kind(value)}) must be a number")
    x = float(value)
    if not math.isfinite(x):
        raise InputError(f"{name}: {value!r} must be a finite number")
    return x


def ranges(box: object, *, fixed: bool) -> dict[str, tuple[float, float]]:
    """A box as parameter name → (low, high); ``fixed``: low may equal high (a case's
    parameter held at one value), else low must be below high."""
    if not isinstance(box, Mapping):
        raise InputError(f"box: got a {_kind(box)}; {BOX_FORM}")
    if not box:
        raise InputError(f"box: no parameters; {BOX_FORM}")
    out: dict[str, tuple[float, float]] = {}
    for name, bounds in box.items():
        if not isinstance(name, str) or not name:
            raise InputError(f"box: the parameter name {name!r} must be a non-empty string; "
                             f"{BOX_FORM}")
        out[name] = _bounds(name, bounds, fixed)
    return out


def _bounds(name: str, bounds: object, fixed: bool) -> tuple[float, float]:
    where = f"box {name!r}"
    if isinstance(bounds, (str, bytes, Mapping)) or not hasattr(bounds, "__len__"):
        raise InputError(f"{where}: got {bounds!r}; {BOX_FORM}")
    items = list(bounds)  # type: ignore[call-overload]
    if len(items) != 2:
        raise InputError(f"{where}: {bounds!r} has {len(items)} entries, not 2; {BOX_FORM}")
    low, high = real(items[0], f"{where} low"), real(items[1], f"{where} high")
    if not (low <= high if fixed else low < high):
        below = "at most" if fixed else "below"
        raise InputError(f"{where}: ({low!r}, {high!r}): low must be {below} high")
    return low, high


def black_box(box: object) -> Box:
    """A black box's box: every side of positive length (no parameter to hold fixed: the
    simulator sees only what is searched)."""
    return Box.from_mapping(ranges(box, fixed=False))


def start_point(start: object, box: Box, name: str = "start") -> F64:
    """A start point in display units, every searched parameter named (one the box holds at a
    single value may be left out), each inside the box; returned in the box's order."""
    if not isinstance(start, Mapping):
        raise InputError(f"{name}: got a {_kind(start)}; expected a mapping parameter name -> "
                         f"value, one for each of {', '.join(box.names)}")
    unknown = [k for k in start if k not in box.names]
    if unknown:
        raise InputError(f"{name}: unknown parameter {unknown[0]!r}; the box's are "
                         f"{', '.join(box.names)}")
    x = []
    for k, lo, hi in zip(box.names, box.lo.tolist(), box.hi.tolist()):
        if k not in start:
            if lo == hi:
                x.append(lo)
                continue
            raise InputError(f"{name}: no value for {k}; name every parameter of the box "
                             f"({', '.join(box.names)})")
        v = real(start[k], f"{name} {k}")
        if not lo <= v <= hi:
            raise InputError(f"{name} {k}={v!r}: outside the box [{lo!r}, {hi!r}]")
        x.append(v)
    return np.array(x, dtype=np.float64)


def scale(value: object) -> float:
    """The local search's initial step as a fraction of each box side, in (0, 1]."""
    s = real(value, "scale")
    if not 0.0 < s <= 1.0:
        raise InputError(f"scale: {value!r} must be a fraction of the box's side above 0 and "
                         "at most 1")
    return s


def nan_policy(value: object) -> str:
    if not isinstance(value, str) or value not in NAN_POLICIES:
        raise InputError(f"nan: {value!r} must be 'error' (stop with an error at the first "
                         "NaN) or 'worst' (record a NaN as +inf: no verdict)")
    return value
