"""``auto``'s surrogate: a least-squares quadratic response surface over every evaluated point,
and each point's standardised leave-one-out residual — how much better the point is than the
smooth trend of all the others predicts.

A local search finds the bottom of the basin it starts in; what it cannot see is a second,
narrow basin whose values are no better than the first basin's but far better than their
surroundings (a near-miss basin beside a narrow failing one, a small cell of a plateau).  Such
points stand out as large negative residuals of a smooth global fit, while the points of a
broad basin, which the quadratic follows, do not: the residual, not the value, says where
an unexplored basin is.  The leave-one-out residual e_i / (1 − h_ii) (h the hat matrix) is
exact for least squares and costs one QR factorisation: O(n p²) for n points and p terms,
well below a millisecond per refit at the sizes used here.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import solve_triangular

from verify.box import F64

CLIP_QUANTILE = 0.9
"""Values above this quantile are clipped before the fit: a plateau of "no event" values or a
few huge ones would otherwise pull the trend and hide the residuals that matter."""


RIDGE = 1e-10
"""Relative ridge on the normal equations' diagonal: keeps the Cholesky factor defined when
points repeat or sit on a face of the cube (CMA-ES's bound handling puts many there), and
moves the residuals by far less than they are compared at."""


def quadratic_features(x: F64) -> F64:
    """1, x_i and x_i·x_j (i ≤ j): the terms of a full quadratic in d variables."""
    n, d = x.shape
    iu = np.triu_indices(d)
    cross = (x[:, :, None] * x[:, None, :])[:, iu[0], iu[1]]
    return np.concatenate([np.ones((n, 1)), x, cross], axis=1)


def surprise(x: F64, values: F64, clip: float = CLIP_QUANTILE) -> F64:
    """Standardised leave-one-out residuals of a least-squares quadratic fit (linear while
    there are fewer than twice as many points as quadratic terms): negative where a point is
    better than the others' trend predicts.  ``x`` (n, d) unit-cube points, ``values`` (n,)
    finite."""
    n = x.shape[0]
    features = quadratic_features(x)
    if 2 * features.shape[1] >= n:
        features = np.concatenate([np.ones((n, 1)), x], axis=1)
    y = np.minimum(values, np.quantile(values, clip))
    # Normal equations with a Cholesky factor rather than a QR factorisation: the same
    # residuals to rounding, and one matrix product of n·p² rather than LAPACK's QR, which
    # is several times slower and far slower still when BLAS threads compete for the cores.
    gram = features.T @ features
    gram[np.diag_indices_from(gram)] += RIDGE * np.trace(gram) / gram.shape[0]
    lower = np.linalg.cholesky(gram)
    whitened = solve_triangular(lower, features.T, lower=True)  # L⁻¹ Fᵀ: hᵢᵢ = ‖column i‖²
    leverage = np.einsum("ij,ij->j", whitened, whitened)
    fitted = whitened.T @ (whitened @ y)
    residual = (y - fitted) / np.maximum(1.0 - leverage, 1e-6)
    return residual / (np.std(residual) + 1e-12)
