"""The problems of ``cutin bench falsify --suite hard``: black boxes where failures are rare,
deceptive or hidden behind flat regions, and narrow boxes of our cases where collisions are
rare.

Every synthetic problem is a vectorised black box ``f(X: (n, d)) -> (n,)`` on the unit cube,
falsified iff ``f < 0``, with its failure fraction in closed form (the volume of its failing
region, which lies inside the cube).  The constants are fixed here, never seeded or tuned: a
suite tuned to a method would void the comparison.  A case box is searched as our case
(``falsify(case, model, box=...)``, objective robustness); its failure fraction is that of a
dense scrambled-Sobol scan (the bench's dense reference).
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from verify.box import F64

BlackBox = Callable[[F64], F64]


def ball_volume(d: int, r: float) -> float:
    """V_d(r) = π^{d/2} / Γ(d/2 + 1) · r^d, the volume of a d-ball of radius r."""
    return math.pi ** (d / 2) / math.gamma(d / 2 + 1) * r ** d


@dataclass(frozen=True)
class Synthetic:
    """A black box on [0, 1]^dimension; ``fraction`` is exact (closed form)."""

    name: str
    kind: str
    dimension: int
    fraction: float
    f: BlackBox = field(repr=False, compare=False)
    witness: tuple[float, ...] = ()
    """A failing point (the failing region's centre): f < 0 there."""

    @property
    def formula(self) -> str:
        return (self.f.__doc__ or "").strip()


@dataclass(frozen=True)
class CaseBox:
    """A narrow box of one of our cases (the other parameters: the case's first named box)."""

    name: str
    case: str
    model: str
    box: dict[str, tuple[float, float]]
    objective: str = "robustness"

    @property
    def spec(self) -> str:
        return ",".join(f"{k}={a:g}:{b:g}" for k, (a, b) in self.box.items())


Problem = Synthetic | CaseBox


# --- the black boxes ----------------------------------------------------------------------------
# Each factory returns f with its formula as its docstring (the docs' table prints it).

def deceptive(d: int = 8, a: float = 0.25, c: float = 0.65, rho: float = 0.33) -> BlackBox:
    def f(x: F64) -> F64:
        """min(0.05 + ‖x − a‖², ‖x − c‖/ρ − 1 where ‖x − c‖ < 1.5ρ, else ∞), a = 0.25·1,
        c = 0.65·1, ρ = 0.33: a broad basin that stays ≥ 0.05 and a narrow failing well"""
        basin = 0.05 + ((x - a) ** 2).sum(1)
        r = np.linalg.norm(x - c, axis=1)
        return np.minimum(basin, np.where(r < 1.5 * rho, r / rho - 1, np.inf))
    return f


def steps(target: tuple[int, ...], levels: int, reach: int = 6) -> BlackBox:
    t = np.array(target, dtype=np.float64)

    def f(x: F64) -> F64:
        """k = min(⌊L·x⌋, L − 1) per coordinate, l = ‖k − t‖₁; f = 1 if l > 6 else
        (l − 0.5)/L: piecewise constant, one failing cell (discrete decisions)"""
        k = np.minimum(np.floor(x * levels), levels - 1)
        l1 = np.abs(k - t).sum(1)
        return np.where(l1 > reach, 1.0, (l1 - 0.5) / levels)
    return f


@functools.cache
def rotation(d: int, seed: int = 22) -> F64:
    """A fixed rotation of R^d: scipy's Haar-random orthogonal matrix of ``seed`` (made on
    first use: scipy.stats is slow to import, and the CLI lists the problems)."""
    from scipy.stats import special_ortho_group

    return np.asarray(special_ortho_group.rvs(d, random_state=seed))


def ellipsoid(axes: tuple[float, ...]) -> BlackBox:
    s = np.array(axes)

    def f(x: F64) -> F64:
        """‖diag(1/s)·Q·(x − 0.5·1)‖ − 1, Q a fixed rotation (scipy special_ortho_group,
        seed 22): a thin rotated ellipsoid of semi-axes s at the centre, its thin axes not
        aligned with the coordinates"""
        q = rotation(len(axes))
        return np.asarray(np.linalg.norm((x - 0.5) @ q.T / s, axis=1) - 1)
    return f


def needle(c: tuple[float, ...] = (0.8, 0.2, 0.7, 0.35), w: float = 0.2,
           rho: float = 0.04) -> BlackBox:
    centre = np.array(c)
    d = len(c)

    def f(x: F64) -> F64:
        """1 outside ‖x − c‖∞ ≤ 0.2; inside, 0.9·(r − ρ)/(0.2·√d − ρ) with r = ‖x − c‖,
        c = (0.8, 0.2, 0.7, 0.35), ρ = 0.04: a small ball behind a flat plateau"""
        inside = np.abs(x - centre).max(1) <= w
        r = np.linalg.norm(x - centre, axis=1)
        return np.where(inside, 0.9 * (r - rho) / (w * math.sqrt(d) - rho), 1.0)
    return f


def disc(c: tuple[float, ...], rho: float) -> BlackBox:
    centre = np.array(c)

    def f(x: F64) -> F64:
        """‖x − c‖/ρ − 1: a small ball (c and ρ in the table)"""
        return np.asarray(np.linalg.norm(x - centre, axis=1) / rho - 1)
    return f


def two_basins(a: float = 0.3, c: float = 0.75) -> BlackBox:
    def f(x: F64) -> F64:
        """min(0.1 + ‖x − a‖², 1.5·‖x − c‖² − 0.1), a = 0.3·1, c = 0.75·1: a broad basin
        that stays ≥ 0.1 and a second, failing one"""
        return np.minimum(0.1 + ((x - a) ** 2).sum(1), 1.5 * ((x - c) ** 2).sum(1) - 0.1)
    return f


def _ellipsoid_fraction(axes: tuple[float, ...]) -> float:
    return ball_volume(len(axes), 1.0) * math.prod(axes)


SYNTHETIC: dict[str, Synthetic] = {p.name: p for p in (
    Synthetic("deceptive-8d", "deceptive basin", 8, ball_volume(8, 0.33), deceptive(),
              (0.65,) * 8),
    Synthetic("steps-4d", "step function (12 levels)", 4, 12.0 ** -4,
              steps((8, 3, 10, 5), 12), tuple((k + 0.5) / 12 for k in (8, 3, 10, 5))),
    Synthetic("ellipsoid-6d", "thin rotated region", 6,
              _ellipsoid_fraction((0.35,) + (0.1,) * 5), ellipsoid((0.35,) + (0.1,) * 5),
              (0.5,) * 6),
    Synthetic("needle-4d", "needle behind a plateau", 4, ball_volume(4, 0.04), needle(),
              (0.8, 0.2, 0.7, 0.35)),
    Synthetic("disc-2d", "small disc", 2, ball_volume(2, 0.01), disc((0.63, 0.29), 0.01),
              (0.63, 0.29)),
    Synthetic("two-basins-12d", "deceptive basin", 12, ball_volume(12, math.sqrt(0.1 / 1.5)),
              two_basins(), (0.75,) * 12),
    # Dimension coverage (2 to 12): the same kinds at other dimensions.
    Synthetic("disc-3d", "small disc", 3, ball_volume(3, 0.05),
              disc((0.63, 0.29, 0.71), 0.05), (0.63, 0.29, 0.71)),
    Synthetic("ellipsoid-2d", "thin rotated region", 2, _ellipsoid_fraction((0.35, 0.002)),
              ellipsoid((0.35, 0.002)), (0.5, 0.5)),
    Synthetic("ellipsoid-12d", "thin rotated region", 12,
              _ellipsoid_fraction((0.35,) + (0.2,) * 11), ellipsoid((0.35,) + (0.2,) * 11),
              (0.5,) * 12),
    Synthetic("steps-6d", "step function (6 levels)", 6, 6.0 ** -6,
              steps((4, 1, 5, 2, 0, 3), 6),
              tuple((k + 0.5) / 6 for k in (4, 1, 5, 2, 0, 3))),
)}
"""The black boxes, by name.  The steps' target cells: (8, 3, 10, 5) of 12 levels and
(4, 1, 5, 2, 0, 3) of 6; the 3-D disc: c = (0.63, 0.29, 0.71), ρ = 0.05; the 2-D disc:
c = (0.63, 0.29), ρ = 0.01; the ellipsoids' semi-axes: (0.35, 0.1×5), (0.35, 0.002),
(0.35, 0.2×11)."""

CASE_BOXES: dict[str, CaseBox] = {p.name: p for p in (
    CaseBox("cut_in-rss-4d", "cut_in", "RSS", {"v_cut": (40.0, 100.0), "dx0": (60.0, 119.0)}),
    CaseBox("cut_in_brake-rss-6d", "cut_in_brake", "RSS",
            {"dx0": (60.0, 80.0), "v_cut": (40.0, 100.0)}),
    CaseBox("cut_in_traffic-rss-8d", "cut_in_traffic", "RSS",
            {"dx0": (60.0, 100.0), "v_cut": (40.0, 100.0)}),
)}
"""Narrow boxes of our cases in which about 1 in 2,000 to 1 in 9,000 scenarios collides
(found by dense scans: raise the dx0 and v_cut floors of the case's first box until
collisions thin out; their failing regions are not at a corner of the box)."""

PROBLEMS: dict[str, Problem] = {**SYNTHETIC, **CASE_BOXES}


def get_problem(name: str) -> Problem:
    from cases import InputError

    if name not in PROBLEMS:
        raise InputError(f"unknown problem {name!r}; expected one of {', '.join(PROBLEMS)}")
    return PROBLEMS[name]
