"""One four-dimensional Gaussian kernel density (the ``kde`` method of :mod:`verify.highd.fit`;
docs/highd-fit.md compares it with the copula).

scipy's ``gaussian_kde``: the kernel's covariance is the events' covariance times f², with
Scott's rule f = n^(-1/(d+4)) (d = 4: f = n^(-1/8), 0.49 at 300 events).  A sample is an event
drawn at random plus kernel noise of the events' own covariance shape, so the correlations
are kept but every variance grows by the factor 1 + f² (1.24 at 300 events) and every
marginal is blurred toward the kernel's Gaussian shape, its mass spilling over the bounds
(dx0 and v_lat near 0): the price of smoothing in four dimensions with few events.

This module imports nothing of ``verify``: :mod:`verify.highd.fit` calls it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import gaussian_kde

from cases.errors import InputError

F64 = NDArray[np.float64]


@dataclass(frozen=True)
class KernelDensity:
    kde: gaussian_kde
    method: str = "kde"

    @property
    def description(self) -> str:
        return (f"4-D Gaussian kernel density, kernel covariance the events' times f² with "
                f"Scott's rule f = n^(-1/8) = {float(self.kde.factor):.3g}")

    def draw(self, rng: np.random.Generator, n: int) -> F64:
        return np.asarray(self.kde.resample(n, seed=rng), dtype=np.float64).T


def fit_kde(data: F64) -> KernelDensity:
    """The kernel density of ``data`` (n, d), columns already checked."""
    try:
        return KernelDensity(gaussian_kde(data.T, bw_method="scott"))
    except np.linalg.LinAlgError:
        raise InputError("fit: the events' covariance is singular (one parameter is a linear "
                         "function of the others); no kernel density to fit") from None
