"""A Gaussian copula with kernel-density marginals (the ``copula`` method of
:mod:`verify.highd.fit`; docs/highd-fit.md says why it is the default).

The dependence: each column's ranks r (1..n, average ranks for ties) become normal scores
z = Φ⁻¹(r/(n+1)) and the copula's correlation matrix is the correlation of the scores (the van
der Waerden estimator; it keeps the rank correlations of the events whatever the marginals).
Each marginal: a one-dimensional Gaussian kernel density with Silverman's rule
h = 0.9 min(σ, IQR/1.349) n^(-1/5) (the IQR guards against the skewed gaps of real
cut-ins), inverted numerically on a fine grid.  A sample: z ~ N(0, R), u = Φ(z),
x_j = F_j⁻¹(u_j).

This module imports nothing of ``verify``: :mod:`verify.highd.fit` calls it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.special import ndtr, ndtri
from scipy.stats import rankdata

from cases.errors import InputError

F64 = NDArray[np.float64]

GRID_POINTS = 2048
"""Points of each marginal's CDF table: a step of (range + 12 h)/2048, some 1-2% of the
kernel's width h for a few hundred events, where the CDF is nearly linear: the interpolated
quantile is off by a small fraction of that step."""

TAIL_BANDWIDTHS = 6.0
"""The CDF table reaches this many bandwidths beyond the extreme events (Φ(-6) ≈ 1e-9 of
the mass is left out, clipped to the ends)."""


def silverman_bandwidth(x: F64) -> float:
    """Silverman's rule of thumb for a 1-D Gaussian kernel (the data's units)."""
    q75, q25 = np.percentile(x, [75, 25])
    spread = min(float(np.std(x, ddof=1)), float(q75 - q25) / 1.349)
    if spread <= 0:  # (more than half the events share one value: fall back on σ)
        spread = float(np.std(x, ddof=1))
    return 0.9 * spread * x.shape[0] ** -0.2


@dataclass(frozen=True)
class KernelMarginal:
    """A 1-D Gaussian kernel density's CDF as a table, and its quantile function."""

    bandwidth: float
    grid: F64
    cdf: F64

    @staticmethod
    def of(x: F64) -> KernelMarginal:
        h = silverman_bandwidth(x)
        grid = np.linspace(x.min() - TAIL_BANDWIDTHS * h, x.max() + TAIL_BANDWIDTHS * h,
                           GRID_POINTS)
        # Chunked over the events so that a large file costs GRID_POINTS × chunk floats at a time.
        cdf = np.zeros(GRID_POINTS)
        for start in range(0, x.shape[0], 2048):
            cdf += ndtr((grid[:, None] - x[None, start:start + 2048]) / h).sum(axis=1)
        cdf /= x.shape[0]
        return KernelMarginal(h, grid, cdf)

    def quantile(self, u: F64) -> F64:
        # The table is non-decreasing; flat stretches (far tails) interpolate to their start.
        return np.interp(u, self.cdf, self.grid)


@dataclass(frozen=True)
class GaussianCopula:
    """The fitted copula: ``correlation`` (4 × 4, of the normal scores) and the marginals."""

    correlation: F64
    marginals: tuple[KernelMarginal, ...]
    method: str = "copula"

    @property
    def description(self) -> str:
        return ("Gaussian copula (correlation of the normal scores of the ranks), marginals "
                "1-D Gaussian kernel densities, Silverman's rule bandwidths "
                + ", ".join(f"{m.bandwidth:.3g}" for m in self.marginals))

    def draw(self, rng: np.random.Generator, n: int) -> F64:
        chol = np.linalg.cholesky(self.correlation)
        z = rng.standard_normal((n, chol.shape[0])) @ chol.T
        u = ndtr(z)
        return np.stack([m.quantile(u[:, j]) for j, m in enumerate(self.marginals)], axis=1)


def normal_scores(data: F64) -> F64:
    """Φ⁻¹(rank / (n + 1)) per column."""
    return ndtri(rankdata(data, axis=0) / (data.shape[0] + 1))


def fit_copula(data: F64) -> GaussianCopula:
    """The copula of ``data`` (n, d), columns already checked (enough rows, none constant)."""
    corr = np.atleast_2d(np.corrcoef(normal_scores(data), rowvar=False))
    try:
        np.linalg.cholesky(corr)
    except np.linalg.LinAlgError:
        raise InputError("fit: the events' normal scores are linearly dependent (one "
                         "parameter is a function of the others); no copula to fit") from None
    return GaussianCopula(corr, tuple(KernelMarginal.of(data[:, j])
                                      for j in range(data.shape[1])))
