"""Sound interval arrays with outward rounding.

An :class:`Interval` holds two float64 arrays ``lo <= hi`` (batch axis first, one element per box)
and encloses every real number the exact computation could produce for any point of the box.
After every rounded operation (``+ - * /``, ``sqrt``) the bounds are moved outward by at least
one ulp: IEEE round-to-nearest errs by at most half an ulp, so one ulp outward is a sound
enclosure of the exact result of the operation on the (exact) bounds.  The move is
``x ∓ (min(|x|, MAX)·2⁻⁵² + 2⁻¹⁰⁷⁴)`` rather than ``numpy.nextafter`` (plain arithmetic, cheaper):
for a normal x, ulp(x) ≤ |x|·2⁻⁵², and the subtraction itself rounds to nearest, which cannot
cross the representable x − ulp(x); 2⁻¹⁰⁷⁴ covers 0 and subnormals, the ``MAX`` clamp keeps
±inf exact (tested against ``nextafter`` over the whole float range).  Results known to be
exact stay exact: a sum or difference that is 0 or subnormal is exact (no 2⁻¹⁰⁷⁴), and so is a
product with a factor that is exactly 0, so an exact 0 (the speed error of an ego that has not
reacted) is not smeared into [−2⁻¹⁰⁷⁴, 2⁻¹⁰⁷⁴].  ``min``, ``max``, ``abs``, negation and
``where`` are exact in floating point and are not widened.

A comparison returns a :class:`BoolInterval`, a three-valued truth per element (``can_true``,
``can_false``); ``where`` on an undecided condition returns the hull of both branches.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

_NEG_INF = -np.inf
_POS_INF = np.inf


_ULP_FACTOR = 2.0**-52
_TINY = 2.0**-1074
_MAX = float(np.finfo(np.float64).max)


_NORMAL = 2.0**-1022


def _widening(x: FloatArray) -> FloatArray:
    w = np.minimum(np.abs(x), _MAX)
    w *= _ULP_FACTOR
    w += _TINY
    return w


def _down(x: FloatArray) -> FloatArray:
    """A float ≤ every real the rounded x may stand for (at least one ulp below x; an
    overflow to +inf stands for anything above MAX)."""
    return np.minimum(x - _widening(x), _MAX)


def _up(x: FloatArray) -> FloatArray:
    return np.maximum(x + _widening(x), -_MAX)


def _sum_widening(x: FloatArray) -> FloatArray:
    # A sum or difference that is zero or subnormal is exact (both operands are multiples of
    # 2⁻¹⁰⁷⁴): only normal results need |x|·2⁻⁵², and an exact 0 stays exactly 0.
    w = np.minimum(np.abs(x), _MAX)
    w *= _ULP_FACTOR
    return w


def _sum_down(x: FloatArray) -> FloatArray:
    return np.minimum(x - _sum_widening(x), _MAX)


def _sum_up(x: FloatArray) -> FloatArray:
    return np.maximum(x + _sum_widening(x), -_MAX)


def _product_widening(p: FloatArray, exact_zero: Any) -> FloatArray:
    # A product may underflow to a subnormal or to 0: widen those by 2⁻¹⁰⁷⁴, except a 0 that
    # comes from a factor that is exactly 0 (``exact_zero``: a callable giving those, called
    # only in the rare case that there are small products at all).
    a = np.abs(p)
    w = np.minimum(a, _MAX)
    w *= _ULP_FACTOR
    lowest = a.min() if a.size else _NORMAL
    if not lowest >= _NORMAL:  # rare: small products, or a nan (which hides the minimum)
        small = a < _NORMAL
        w = w + np.where(small & ~np.asarray(exact_zero(), dtype=bool), _TINY, 0.0)
    return w


def _product_down(p: FloatArray, exact_zero: Any) -> FloatArray:
    return np.minimum(p - _product_widening(p, exact_zero), _MAX)


def _product_up(p: FloatArray, exact_zero: Any) -> FloatArray:
    return np.maximum(p + _product_widening(p, exact_zero), -_MAX)


def _hull4(a: FloatArray, b: FloatArray, c: FloatArray, d: FloatArray
           ) -> tuple[FloatArray, FloatArray]:
    """Smallest and largest of four products or quotients; a nan (0·inf, 0/0 of a degenerate
    factor) counts as 0, which the true set then contains."""
    lo = np.minimum(np.minimum(a, b), np.minimum(c, d))
    hi = np.maximum(np.maximum(a, b), np.maximum(c, d))
    if np.isnan(lo).any() or np.isnan(hi).any():
        p = np.stack([a, b, c, d])
        p = np.where(np.isnan(p), 0.0, p)
        lo, hi = p.min(axis=0), p.max(axis=0)
    return lo, hi


def _make(lo: FloatArray, hi: FloatArray) -> Interval:
    """An Interval of fresh, same-shaped bound arrays (no copy, no broadcast)."""
    out = object.__new__(Interval)
    out.lo, out.hi = lo, hi
    return out


class Interval:
    """Elementwise closed intervals ``[lo, hi]``."""

    __slots__ = ("hi", "lo")
    # numpy functions must not see intervals: np.maximum(Interval, 0) would silently compare
    # objects; with __array_ufunc__ = None numpy raises TypeError (and defers operators to us).
    __array_ufunc__ = None

    def __bool__(self) -> bool:
        raise TypeError("an Interval has no truth value: use ops.where or its bounds")

    def __init__(self, lo: Any, hi: Any | None = None) -> None:
        # Own copies of the bounds (callers may reuse their arrays); broadcast only when the
        # shapes differ (the per-step hot path builds thousands of same-shaped intervals).
        lo_arr = np.array(lo, dtype=np.float64)
        hi_arr = lo_arr.copy() if hi is None else np.array(hi, dtype=np.float64)
        if lo_arr.shape != hi_arr.shape:
            lo_arr, hi_arr = (np.array(x) for x in np.broadcast_arrays(lo_arr, hi_arr))
        self.lo: FloatArray = lo_arr
        self.hi: FloatArray = hi_arr

    # -- construction helpers -------------------------------------------------------------
    @staticmethod
    def point(x: Any) -> Interval:
        """The degenerate interval [x, x]."""
        return Interval(x, x)

    @property
    def shape(self) -> tuple[int, ...]:
        return self.lo.shape

    @property
    def width(self) -> FloatArray:
        return self.hi - self.lo

    def contains(self, x: Any) -> BoolArray:
        x_arr = np.asarray(x, dtype=np.float64)
        return (self.lo <= x_arr) & (x_arr <= self.hi)

    def __repr__(self) -> str:
        return f"Interval(lo={self.lo!r}, hi={self.hi!r})"

    def __getitem__(self, key: Any) -> Interval:
        return Interval(self.lo[key], self.hi[key])

    # -- arithmetic -------------------------------------------------------------------------
    def __neg__(self) -> Interval:
        return Interval(-self.hi, -self.lo)

    def __add__(self, other: IntervalLike) -> Interval:
        o = as_interval(other)
        return _make(_sum_down(self.lo + o.lo), _sum_up(self.hi + o.hi))

    __radd__ = __add__

    def __sub__(self, other: IntervalLike) -> Interval:
        o = as_interval(other)
        return _make(_sum_down(self.lo - o.hi), _sum_up(self.hi - o.lo))

    def __rsub__(self, other: IntervalLike) -> Interval:
        return as_interval(other) - self

    def __mul__(self, other: IntervalLike) -> Interval:
        if not isinstance(other, Interval) and np.ndim(other) == 0:
            c = float(other)  # a constant factor: the common case, two products
            if c == 0.0 and np.isfinite(self.lo).all() and np.isfinite(self.hi).all():
                zeros = np.zeros(np.broadcast(self.lo, self.hi).shape)
                return _make(zeros, zeros.copy())
            if c > 0.0 or c < 0.0:
                a, b = (self.lo, self.hi) if c > 0.0 else (self.hi, self.lo)
                return _make(_product_down(a * c, lambda: a == 0.0),
                             _product_up(b * c, lambda: b == 0.0))
        o = as_interval(other)

        def zero() -> BoolArray:  # a factor that is exactly the point 0: every product is 0
            return ((self.lo == 0.0) & (self.hi == 0.0)) | ((o.lo == 0.0) & (o.hi == 0.0))

        # Both factors nonnegative (speeds, distances, times: the common case): the bounds
        # are the products of the bounds, two products instead of four and their hull.
        if (self.lo.min(initial=np.inf) >= 0.0) and (o.lo.min(initial=np.inf) >= 0.0):
            with np.errstate(invalid="ignore"):
                lo, hi = self.lo * o.lo, self.hi * o.hi
            if not (np.isnan(lo).any() or np.isnan(hi).any()):  # 0·inf: the general path
                return _make(_product_down(lo, zero), _product_up(hi, zero))
        with np.errstate(invalid="ignore"):
            lo, hi = _hull4(self.lo * o.lo, self.lo * o.hi, self.hi * o.lo, self.hi * o.hi)
        return _make(_product_down(lo, zero), _product_up(hi, zero))

    __rmul__ = __mul__

    def __truediv__(self, other: IntervalLike) -> Interval:
        if not isinstance(other, Interval) and np.ndim(other) == 0:
            k = float(other)  # a constant divisor: two quotients
            if k > 0.0 or k < 0.0:
                a, b = (self.lo, self.hi) if k > 0.0 else (self.hi, self.lo)
                with np.errstate(over="ignore", under="ignore"):
                    qa, qb = a / k, b / k
                return _make(_product_down(qa, lambda: a == 0.0),
                             _product_up(qb, lambda: b == 0.0))
        o = as_interval(other)
        spans_zero = (o.lo <= 0.0) & (o.hi >= 0.0)
        safe_lo = np.where(spans_zero, 1.0, o.lo)
        safe_hi = np.where(spans_zero, 1.0, o.hi)
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            q_lo, q_hi = _hull4(self.lo / safe_lo, self.lo / safe_hi, self.hi / safe_lo,
                                self.hi / safe_hi)
        lo = np.where(spans_zero, _NEG_INF, _down(q_lo))
        hi = np.where(spans_zero, _POS_INF, _up(q_hi))
        return Interval(lo, hi)

    def __rtruediv__(self, other: IntervalLike) -> Interval:
        return as_interval(other) / self

    def square(self) -> Interval:
        """x**2 with the dependency handled (tighter than x*x)."""
        a = self.lo * self.lo
        b = self.hi * self.hi
        straddles = (self.lo < 0.0) & (self.hi > 0.0)
        lo = np.where(straddles, 0.0, _down(np.minimum(a, b)))
        lo = np.maximum(lo, 0.0)
        return Interval(lo, _up(np.maximum(a, b)))

    def sqrt(self) -> Interval:
        lo = np.maximum(self.lo, 0.0)
        hi = np.maximum(self.hi, 0.0)
        return Interval(np.maximum(_down(np.sqrt(lo)), 0.0), _up(np.sqrt(hi)))

    # -- comparisons: three-valued ------------------------------------------------------------
    def __lt__(self, other: IntervalLike) -> BoolInterval:
        o = as_interval(other)
        return BoolInterval(self.lo < o.hi, self.hi >= o.lo)

    def __le__(self, other: IntervalLike) -> BoolInterval:
        o = as_interval(other)
        return BoolInterval(self.lo <= o.hi, self.hi > o.lo)

    def __gt__(self, other: IntervalLike) -> BoolInterval:
        return as_interval(other) < self

    def __ge__(self, other: IntervalLike) -> BoolInterval:
        return as_interval(other) <= self


IntervalLike = Interval | float | int | np.floating | FloatArray


def as_interval(x: Any) -> Interval:
    if isinstance(x, Interval):
        return x
    if isinstance(x, BoolInterval):
        raise TypeError("a BoolInterval is not a number")
    return Interval.point(x)


class BoolInterval:
    """Three-valued booleans: an element is certainly true, certainly false, or undecided."""

    __slots__ = ("can_false", "can_true")
    __array_ufunc__ = None

    def __bool__(self) -> bool:
        raise TypeError("a BoolInterval has no single truth value: use ops.where, "
                        "certainly_true or certainly_false")

    def __init__(self, can_true: Any, can_false: Any) -> None:
        ct, cf = np.array(can_true, dtype=bool), np.array(can_false, dtype=bool)
        if ct.shape != cf.shape:
            ct, cf = (np.array(x) for x in np.broadcast_arrays(ct, cf))
        self.can_true: BoolArray = ct
        self.can_false: BoolArray = cf

    @staticmethod
    def exact(b: Any) -> BoolInterval:
        arr = np.asarray(b, dtype=bool)
        return BoolInterval(arr, ~arr)

    @property
    def certainly_true(self) -> BoolArray:
        return self.can_true & ~self.can_false

    @property
    def certainly_false(self) -> BoolArray:
        return self.can_false & ~self.can_true

    @property
    def undecided(self) -> BoolArray:
        return self.can_true & self.can_false

    def __and__(self, other: BoolLike) -> BoolInterval:
        o = as_bool_interval(other)
        return BoolInterval(self.can_true & o.can_true, self.can_false | o.can_false)

    __rand__ = __and__

    def __or__(self, other: BoolLike) -> BoolInterval:
        o = as_bool_interval(other)
        return BoolInterval(self.can_true | o.can_true, self.can_false & o.can_false)

    __ror__ = __or__

    def __invert__(self) -> BoolInterval:
        return BoolInterval(self.can_false, self.can_true)

    def __getitem__(self, key: Any) -> BoolInterval:
        return BoolInterval(self.can_true[key], self.can_false[key])

    def __repr__(self) -> str:
        return f"BoolInterval(can_true={self.can_true!r}, can_false={self.can_false!r})"


BoolLike = BoolInterval | bool | BoolArray


def as_bool_interval(x: Any) -> BoolInterval:
    if isinstance(x, BoolInterval):
        return x
    return BoolInterval.exact(x)


def where(cond: Any, a: Any, b: Any) -> Any:
    """Hull of the branches the condition allows (values or booleans)."""
    c = as_bool_interval(cond)
    if isinstance(a, BoolInterval) or isinstance(b, BoolInterval) or _is_bool(a) or _is_bool(b):
        ba, bb = as_bool_interval(a), as_bool_interval(b)
        can_true = (c.can_true & ba.can_true) | (c.can_false & bb.can_true)
        can_false = (c.can_true & ba.can_false) | (c.can_false & bb.can_false)
        return BoolInterval(can_true, can_false)
    ia, ib = as_interval(a), as_interval(b)
    only_a = c.certainly_true
    only_b = c.certainly_false
    lo = np.where(only_a, ia.lo, np.where(only_b, ib.lo, np.minimum(ia.lo, ib.lo)))
    hi = np.where(only_a, ia.hi, np.where(only_b, ib.hi, np.maximum(ia.hi, ib.hi)))
    return _make(lo, hi)


def _is_bool(x: Any) -> bool:
    return isinstance(x, (bool, np.bool_)) or (
        isinstance(x, np.ndarray) and x.dtype == np.bool_
    )


def minimum(a: Any, b: Any) -> Interval:
    ia, ib = as_interval(a), as_interval(b)
    return _make(np.asarray(np.minimum(ia.lo, ib.lo)), np.asarray(np.minimum(ia.hi, ib.hi)))


def maximum(a: Any, b: Any) -> Interval:
    ia, ib = as_interval(a), as_interval(b)
    return _make(np.asarray(np.maximum(ia.lo, ib.lo)), np.asarray(np.maximum(ia.hi, ib.hi)))


def absolute(a: Any) -> Interval:
    ia = as_interval(a)
    lo = np.where(ia.lo >= 0, ia.lo, np.where(ia.hi <= 0, -ia.hi, 0.0))
    hi = np.maximum(-ia.lo, ia.hi)
    return Interval(lo, hi)


def hull(a: Interval, b: Interval) -> Interval:
    return Interval(np.minimum(a.lo, b.lo), np.maximum(a.hi, b.hi))
