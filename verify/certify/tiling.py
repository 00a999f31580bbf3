"""Do a certificate's boxes tile its root box exactly?  In O(n log n), with no pairwise test.

Take every box half-open, ``[lo, hi)``.  The boxes tile the root (every point of the root in
exactly one box, no point outside the root in any) iff ``Σ_i 1[lo_i, hi_i) = 1[root)`` at every
point.  In one dimension ``1[a, b)(x) = H(x − a) − H(x − b)`` (H the unit step), so a box's
indicator is the sum over its 2^d corners ``c`` of ``±Π_k H(x_k − c_k)``, the sign ``(−1)`` to
the number of coordinates taken from ``hi``.  The functions ``Π_k H(x_k − c_k)`` of distinct
corners ``c`` are linearly independent (order the corners lexicographically: each has a point
where it is 1 and every later one 0), so the identity holds iff at every corner the signs of
the boxes (and the opposite signs of the root's corners) add up to zero: the multiset of
positive corners equals the multiset of negative ones.  Both are sorted and compared.

The comparison is exact: coordinates are replaced by their rank among the distinct values of
their dimension (exact float equality, which is what a bisection produces: a parent's midpoint
is both children's bound), and a corner is a tuple of ranks, packed into one int64 when the
ranks fit in 62 bits and compared as rows otherwise.  Corners are handled in groups of at most
:data:`CORNERS_PER_GROUP` per side, so the memory stays bounded whatever the number of boxes.

A dimension where the root has zero width has no corners: a box must equal the root there.  A
box of zero width in a dimension where the root has some covers nothing; it is refused rather
than counted (zero volume proves nothing), and so is a box not inside the root.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

CORNERS_PER_GROUP = 2**22
"""Corners per side sorted at once (32 MB of int64 keys): a certificate with more corners is
checked in groups (a corner's group is a function of the corner, so the two multisets agree iff
they agree in every group)."""

PACKED_BITS = 62
"""Rank bits of a packed corner key (an int64 keeps its sign bit clear, so keys sort as ranks
do, lexicographically)."""


@dataclass
class Tiling:
    """What :func:`check_tiling` found; boxes are named by their row index."""

    outside: np.ndarray
    """Boxes not inside the root box (or with low > high); where the root has zero width, a
    box inside it equals it."""
    flat: np.ndarray
    """Boxes of zero width in a dimension where the root has a positive one."""
    corner: tuple[float, ...] | None = None
    """The first corner (lexicographic, display units, every dimension) where the signed
    corners of the valid boxes and the root do not cancel; None when they all do."""
    weight: int = 0
    """The net sign at :attr:`corner` (its boxes' corners minus the root's)."""
    at_corner: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Valid boxes that have :attr:`corner` as one of their corners."""
    duplicates: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), dtype=np.int64))
    """Pairs (earlier, later) of valid boxes with the very same bounds."""

    @property
    def exact(self) -> bool:
        """Every box valid, and together they tile the root exactly."""
        return self.corner is None and not self.outside.size and not self.flat.size


def check_tiling(lo: np.ndarray, hi: np.ndarray, root_lo: np.ndarray, root_hi: np.ndarray
                 ) -> Tiling:
    """Whether the boxes ``lo[i] ≤ x < hi[i]`` (arrays (n, d), finite) tile the root box."""
    varying = root_hi > root_lo
    inside = np.all((lo >= root_lo) & (hi <= root_hi) & (lo <= hi), axis=1)
    # (inside the root, a box equals it where the root has zero width)
    flat = inside & np.any((hi <= lo) & varying, axis=1)
    valid = inside & ~flat
    result = Tiling(np.flatnonzero(~inside), np.flatnonzero(flat))
    rows = np.flatnonzero(valid)
    ranks = _Ranks(lo[rows][:, varying], hi[rows][:, varying], root_lo[varying],
                   root_hi[varying])
    corner = ranks.first_unbalanced()
    if corner is not None:
        values = root_lo.astype(np.float64).copy()
        values[varying] = [ranks.values[k][c] for k, c in enumerate(corner)]
        result.corner = tuple(float(v) for v in values)
        result.weight = ranks.weight(corner)
        result.at_corner = rows[ranks.boxes_at(corner)]
        result.duplicates = rows[ranks.duplicates()]
    return result


class _Ranks:
    """The boxes' bounds as ranks among the distinct values of each dimension; the root's
    bounds are the last row of :attr:`lo` and :attr:`hi`."""

    def __init__(self, lo: np.ndarray, hi: np.ndarray, root_lo: np.ndarray,
                 root_hi: np.ndarray) -> None:
        self.n, self.d = lo.shape
        lo = np.concatenate([lo, root_lo[None, :]])
        hi = np.concatenate([hi, root_hi[None, :]])
        self.values = [np.unique(np.concatenate([lo[:, k], hi[:, k]])) for k in range(self.d)]
        self.lo = self._rank(lo)
        self.hi = self._rank(hi)
        bits = [max(1, (len(v) - 1).bit_length()) for v in self.values]
        self.packed = sum(bits) <= PACKED_BITS
        # dimension 0 in the highest bits: packed keys sort as rank tuples do
        self.shifts = [sum(bits[k + 1:]) for k in range(self.d)]
        per_side = (self.n + 1) * 2 ** max(self.d - 1, 0)
        self.groups = 1
        while per_side > self.groups * CORNERS_PER_GROUP:
            self.groups *= 2
        if self.packed:  # each column shifted to its place once, not once per corner
            self._lo_part = [self.lo[:, k] << s for k, s in enumerate(self.shifts)]
            self._hi_part = [self.hi[:, k] << s for k, s in enumerate(self.shifts)]

    def _rank(self, x: np.ndarray) -> np.ndarray:
        out = np.empty(x.shape, dtype=np.int64)
        for k, v in enumerate(self.values):
            out[:, k] = np.searchsorted(v, x[:, k])
        return out

    # --- corners -------------------------------------------------------------------------

    def _corner_keys(self, mask: int) -> np.ndarray:
        """The corner of every box (and of the root, last) that takes ``hi`` in the dimensions
        of ``mask``'s bits: packed int64 keys (n + 1,) when they fit, else rank rows."""
        take_hi = [(mask >> k) & 1 == 1 for k in range(self.d)]
        if self.packed:
            keys = np.zeros(self.n + 1, dtype=np.int64)
            for k, use_hi in enumerate(take_hi):
                keys += self._hi_part[k] if use_hi else self._lo_part[k]
            return keys
        return np.where(np.array(take_hi, dtype=bool), self.hi, self.lo)

    def _group(self, keys: np.ndarray) -> np.ndarray:
        ranks = keys if keys.ndim == 1 else keys.sum(axis=1)
        return ranks & (self.groups - 1)

    def _sides(self, group: int) -> tuple[np.ndarray, np.ndarray]:
        """The sorted corners of each sign in a group: a box's corner with an even number of
        ``hi`` coordinates is positive, the root's corners have the opposite sign."""
        sides: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])
        for mask in range(2 ** self.d):
            keys = self._corner_keys(mask)
            if self.groups > 1:
                keep = self._group(keys) == group
            else:
                keep = np.ones(keys.shape[0], dtype=bool)
            odd = bin(mask).count("1") % 2
            sides[odd].append(keys[:-1][keep[:-1]])
            sides[1 - odd].append(keys[-1:][keep[-1:]])
        return self._sorted(np.concatenate(sides[0])), self._sorted(np.concatenate(sides[1]))

    def _sorted(self, keys: np.ndarray) -> np.ndarray:
        if keys.ndim == 1:
            keys.sort()
            return keys
        return keys[np.lexsort(keys.T[::-1])]

    def first_unbalanced(self) -> tuple[int, ...] | None:
        """The smallest corner (rank tuple) whose signs do not cancel, or None."""
        found: list[tuple[int, ...]] = []
        for group in range(self.groups):
            plus, minus = self._sides(group)
            # Before the first index where the sorted sides differ they agree, so the smaller
            # key there is more often on one side; the sides of a group can differ in length
            # only when they do not cancel (the longer one's next key, then).
            common = min(plus.shape[0], minus.shape[0])
            differ = plus[:common] != minus[:common]
            if differ.ndim == 2:
                differ = differ.any(axis=1)
            where = np.flatnonzero(differ)
            if where.size:
                i = where[0]
                found.append(min(self._ranks_of(plus[i]), self._ranks_of(minus[i])))
            elif plus.shape[0] != minus.shape[0]:
                longer = plus if plus.shape[0] > common else minus
                found.append(self._ranks_of(longer[common]))
        return min(found) if found else None

    def _ranks_of(self, key: np.ndarray) -> tuple[int, ...]:
        if not self.packed:
            return tuple(int(r) for r in key)
        out = []
        rest = int(key)
        for shift in self.shifts:
            out.append(rest >> shift)
            rest -= out[-1] << shift
        return tuple(out)

    # --- diagnostics (only when the corners do not cancel) --------------------------------

    def weight(self, corner: tuple[int, ...]) -> int:
        """Net sign at ``corner``: the boxes' corners there minus the root's."""
        c = np.array(corner, dtype=np.int64)
        at_lo, at_hi = self.lo == c, self.hi == c
        meets = np.all(at_lo | at_hi, axis=1)
        # (no valid box and not the root has a zero-width side: a corner is lo or hi, not both)
        signs = (-1) ** at_hi[meets].sum(axis=1)
        return int(signs[:-1].sum() - signs[-1]) if meets[-1] else int(signs.sum())

    def boxes_at(self, corner: tuple[int, ...]) -> np.ndarray:
        c = np.array(corner, dtype=np.int64)
        return np.flatnonzero(np.all((self.lo[:-1] == c) | (self.hi[:-1] == c), axis=1))

    def duplicates(self) -> np.ndarray:
        """(earlier, later) pairs of boxes with equal bounds, sorted by the later one."""
        if self.n < 2:
            return np.zeros((0, 2), dtype=np.int64)
        if self.d == 0:  # a root of zero width in every dimension: every box is the root
            return np.stack([np.zeros(self.n - 1, dtype=np.int64), np.arange(1, self.n)],
                            axis=1)
        both = np.concatenate([self.lo[:-1], self.hi[:-1]], axis=1)
        order = np.lexsort(both.T[::-1])
        same = np.all(both[order[1:]] == both[order[:-1]], axis=1)
        pairs = np.stack([order[:-1][same], order[1:][same]], axis=1)
        pairs.sort(axis=1)
        return pairs[np.argsort(pairs[:, 1], kind="stable")]
