"""The array-operations namespace every model and case is written against.

One model definition runs under three arithmetics:

=========  ===========================================  =========================================
backend    values are                                   used for
=========  ===========================================  =========================================
numeric    float64 numpy arrays, batch axis first       simulation, sweeps, random search, replay
symbolic   CasADi SX expressions                        constraint encoding, gradients
interval   :class:`models.interval.Interval` arrays     certification (sound enclosures)
=========  ===========================================  =========================================

Models use only the arithmetic operators, comparisons and the methods below; a branch on a
scenario value is always ``ops.where(cond, a, b)``, never a Python ``if``.

``monotone(fn, args, signs)`` is the one non-elementary primitive: the caller declares that
``fn`` is non-decreasing (+1) or non-increasing (-1) in each argument over the whole domain.
Numeric and symbolic backends just call ``fn``; the interval backend evaluates ``fn`` at the two
extreme corners of the box (with point intervals, so the corner values themselves are enclosed
soundly) and returns their hull.  This removes the dependency problem of naive interval
evaluation for closed forms such as the stopping displacement or the lateral ramp.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi
import numpy as np

from models import interval as iv

Value = Any  # a numpy array, a CasADi SX, an Interval, or a Python float
Bool = Any  # a numpy bool array, a CasADi SX (0/1), a BoolInterval, or a Python bool


class NumpyOps:
    """float64 numpy arrays, one element per concrete scenario."""

    name = "numpy"
    exact = True  # values are concrete numbers (the simulator may retire finished scenarios)

    @staticmethod
    def where(cond: Bool, a: Value, b: Value) -> Value:
        return np.where(cond, a, b)

    @staticmethod
    def minimum(a: Value, b: Value) -> Value:
        return np.minimum(a, b)

    @staticmethod
    def maximum(a: Value, b: Value) -> Value:
        return np.maximum(a, b)

    @staticmethod
    def abs(a: Value) -> Value:
        return np.abs(a)

    @staticmethod
    def clip(a: Value, lo: Value, hi: Value) -> Value:
        return np.minimum(np.maximum(a, lo), hi)

    @staticmethod
    def sqrt(a: Value) -> Value:
        return np.sqrt(a)

    @staticmethod
    def floor(a: Value) -> Value:
        return np.floor(a)

    @staticmethod
    def square(a: Value) -> Value:
        return a * a

    @staticmethod
    def logical_and(a: Bool, b: Bool) -> Bool:
        return np.logical_and(a, b)

    @staticmethod
    def logical_or(a: Bool, b: Bool) -> Bool:
        return np.logical_or(a, b)

    @staticmethod
    def logical_not(a: Bool) -> Bool:
        return np.logical_not(a)

    @staticmethod
    def monotone(fn: Callable[..., Value], args: Sequence[Value], signs: Sequence[int]) -> Value:
        return fn(*args)

    @staticmethod
    def full(like: Value, value: float) -> Value:
        return np.full(np.shape(like), value, dtype=np.float64)


class CasadiOps:
    """CasADi SX expressions: ``where`` becomes ``if_else``, ``minimum`` becomes ``fmin``."""

    name = "casadi"
    exact = False

    @staticmethod
    def where(cond: Bool, a: Value, b: Value) -> Value:
        return casadi.if_else(cond, a, b)

    @staticmethod
    def minimum(a: Value, b: Value) -> Value:
        return casadi.fmin(a, b)

    @staticmethod
    def maximum(a: Value, b: Value) -> Value:
        return casadi.fmax(a, b)

    @staticmethod
    def abs(a: Value) -> Value:
        return casadi.fabs(a)

    @staticmethod
    def clip(a: Value, lo: Value, hi: Value) -> Value:
        return casadi.fmin(casadi.fmax(a, lo), hi)

    @staticmethod
    def sqrt(a: Value) -> Value:
        return casadi.sqrt(a)

    @staticmethod
    def floor(a: Value) -> Value:
        return casadi.floor(a)

    @staticmethod
    def square(a: Value) -> Value:
        return a * a

    @staticmethod
    def logical_and(a: Bool, b: Bool) -> Bool:
        return casadi.logic_and(a, b)

    @staticmethod
    def logical_or(a: Bool, b: Bool) -> Bool:
        return casadi.logic_or(a, b)

    @staticmethod
    def logical_not(a: Bool) -> Bool:
        return casadi.logic_not(a)

    @staticmethod
    def monotone(fn: Callable[..., Value], args: Sequence[Value], signs: Sequence[int]) -> Value:
        return fn(*args)

    @staticmethod
    def full(like: Value, value: float) -> Value:
        # One scenario per expression: constants broadcast.
        return casadi.SX(value)


class SmoothCasadiOps(CasadiOps):
    """CasADi with each ``where`` on a comparison blended by a sigmoid: for gradients only.

    ``where(a < b, x, y)`` becomes ``s·x + (1 − s)·y`` with ``s = σ((b − a)/scale)`` (and, or,
    not of comparisons as product, probabilistic sum, complement), so that the gradient sees a
    decision that is about to flip.  The blended model is not the model: the falsifier records
    and reports the exact value only.  ``scale`` is in the units of the compared quantities
    (metres, seconds, m/s alike; 0.1 is a tenth of each).
    """

    name = "casadi-smooth"

    def __init__(self, scale: float) -> None:
        self.scale = scale
        # Soft value per condition node: latches are ORs of their previous value, so without
        # sharing the blended graph would grow with the square of the steps.
        self._memo: dict[int, tuple[Any, Value]] = {}

    def _soft(self, cond: Bool) -> Value:
        if not isinstance(cond, casadi.SX) or cond.numel() != 1 or cond.is_constant():
            return cond
        key = cond.element_hash()
        if key in self._memo:
            return self._memo[key][1]
        if cond.is_op(casadi.OP_LT) or cond.is_op(casadi.OP_LE):
            # σ((b − a)/scale) as tanh: saturates without overflow (exp would give inf·0).
            out = 0.5 + 0.5 * casadi.tanh((cond.dep(1) - cond.dep(0)) / (2 * self.scale))
        elif cond.is_op(casadi.OP_AND):
            out = self._soft(cond.dep(0)) * self._soft(cond.dep(1))
        elif cond.is_op(casadi.OP_OR):
            p, q = self._soft(cond.dep(0)), self._soft(cond.dep(1))
            out = p + q - p * q
        elif cond.is_op(casadi.OP_NOT):
            out = 1.0 - self._soft(cond.dep(0))
        else:
            out = cond
        self._memo[key] = (cond, out)  # the node is kept alive, so its hash stays unique
        return out

    def where(self, cond: Bool, a: Value, b: Value) -> Value:  # type: ignore[override]
        s = self._soft(cond)
        return s * a + (1 - s) * b


class IntervalOps:
    """Sound interval arithmetic with outward rounding (see :mod:`models.interval`)."""

    name = "interval"
    exact = False

    @staticmethod
    def where(cond: Bool, a: Value, b: Value) -> Value:
        return iv.where(cond, a, b)

    @staticmethod
    def minimum(a: Value, b: Value) -> Value:
        return iv.minimum(a, b)

    @staticmethod
    def maximum(a: Value, b: Value) -> Value:
        return iv.maximum(a, b)

    @staticmethod
    def abs(a: Value) -> Value:
        return iv.absolute(a)

    @staticmethod
    def clip(a: Value, lo: Value, hi: Value) -> Value:
        return iv.minimum(iv.maximum(a, lo), hi)

    @staticmethod
    def sqrt(a: Value) -> Value:
        return iv.as_interval(a).sqrt()

    @staticmethod
    def floor(a: Value) -> Value:
        b = iv.as_interval(a)  # floor is monotone and exact on floats
        return iv.Interval(np.floor(b.lo), np.floor(b.hi))

    @staticmethod
    def square(a: Value) -> Value:
        return iv.as_interval(a).square()

    @staticmethod
    def logical_and(a: Bool, b: Bool) -> Bool:
        return iv.as_bool_interval(a) & b

    @staticmethod
    def logical_or(a: Bool, b: Bool) -> Bool:
        return iv.as_bool_interval(a) | b

    @staticmethod
    def logical_not(a: Bool) -> Bool:
        return ~iv.as_bool_interval(a)

    @staticmethod
    def monotone(fn: Callable[..., Value], args: Sequence[Value], signs: Sequence[int]) -> Value:
        boxes = [iv.as_interval(a) for a in args]
        low_corner = [iv.Interval.point(b.lo if s > 0 else b.hi) for b, s in zip(boxes, signs)]
        high_corner = [iv.Interval.point(b.hi if s > 0 else b.lo) for b, s in zip(boxes, signs)]
        f_low = iv.as_interval(fn(*low_corner))
        f_high = iv.as_interval(fn(*high_corner))
        return iv.Interval(f_low.lo, f_high.hi)

    @staticmethod
    def full(like: Value, value: float) -> Value:
        return iv.Interval.point(np.full(iv.as_interval(like).shape, value))


NUMPY = NumpyOps()
CASADI = CasadiOps()
INTERVAL = IntervalOps()

Ops = NumpyOps | CasadiOps | SmoothCasadiOps | IntervalOps

BACKENDS: dict[str, Ops] = {"numpy": NUMPY, "casadi": CASADI, "interval": INTERVAL}


def minimum_of(ops: Ops, values: Sequence[Value]) -> Value:
    """Elementwise minimum of several values."""
    out = values[0]
    for v in values[1:]:
        out = ops.minimum(out, v)
    return out


def maximum_of(ops: Ops, values: Sequence[Value]) -> Value:
    out = values[0]
    for v in values[1:]:
        out = ops.maximum(out, v)
    return out


def any_of(ops: Ops, values: Sequence[Bool]) -> Bool:
    out = values[0]
    for v in values[1:]:
        out = ops.logical_or(out, v)
    return out
