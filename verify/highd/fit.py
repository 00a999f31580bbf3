"""The distribution of real cut-ins: a fitted joint density of the ``cut_in`` case's four
parameters, truncated to a box, and seeded samples of it (docs/highd-fit.md).

Two methods, one module each behind one small interface (:class:`Sampler`):

- ``copula`` (:mod:`verify.highd.fit_copula`, the default): a Gaussian copula on normal scores
  of the ranks, each marginal a one-dimensional kernel density;
- ``kde`` (:mod:`verify.highd.fit_kde`): one four-dimensional kernel density.

This module holds what both share: the checks of the data (enough events, no constant column),
the truncation to the box by rejection (its acceptance rate measured and refused when tiny), and
the goodness of fit (two-sample Kolmogorov-Smirnov statistics per parameter, the rank
correlations of the events and of the fit).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from cases.errors import InputError

F64 = NDArray[np.float64]

PARAMETERS = ("v_ego", "v_cut", "dx0", "v_lat")
"""The ``cut_in`` case's parameters, the columns of a fit (km/h, km/h, m, m/s)."""

MIN_EVENTS = 30
"""Events below which no fit is made: the standard error of a rank correlation is about
1/sqrt(n - 3), 0.19 at 30 events, as large as the correlations one would fit; and a 1-D
kernel density of fewer points is mostly kernel."""

MIN_ACCEPTANCE = 0.01
"""The smallest share of the fitted mass inside the box that truncation by rejection accepts:
below it the box cuts away nearly all of the fitted distribution (the box and the events
disagree) and the truncated law is a thin tail the events say little about."""

ACCEPTANCE_DRAWS = 20_000
"""Draws of the untruncated fit that measure the acceptance rate (its standard error at the
1% floor is 0.07 percentage points)."""

CHECK_SAMPLES = 20_000
"""Truncated samples the goodness-of-fit statistics compare with the events."""


class Sampler(Protocol):
    """A fitted, untruncated distribution of the parameters (columns in ``PARAMETERS``'s
    order, display units)."""

    @property
    def method(self) -> str: ...

    @property
    def description(self) -> str:
        """What was fitted, in words (the bandwidth rule included)."""
        ...

    def draw(self, rng: np.random.Generator, n: int) -> F64:
        """n samples, shape (n, 4), untruncated."""
        ...


Box = Mapping[str, tuple[float, float]]


@dataclass(frozen=True)
class Fit:
    """A fitted distribution truncated to ``box`` and what was measured of it."""

    sampler: Sampler
    box: dict[str, tuple[float, float]]
    events: int
    """Events the fit was made of."""
    events_in_box: int
    acceptance: float
    """Share of the untruncated fit's draws inside the box."""
    ks: dict[str, float]
    """Two-sample KS statistic per parameter: the events inside the box against
    ``CHECK_SAMPLES`` truncated samples."""
    ks_pvalue: dict[str, float]
    """Its p-value (small: the events are unlikely under the fit's marginal)."""
    rank_correlation_events: list[list[float]]
    rank_correlation_fit: list[list[float]]
    """Spearman's rho matrices (``PARAMETERS``'s order) of the events in the box and of the
    truncated check samples."""

    def sample(self, n: int, seed: int) -> dict[str, F64]:
        """n samples of the truncated fit, by rejection; the same seed gives the same
        samples."""
        return dict(zip(PARAMETERS, truncated_draw(self.sampler, self.box, n,
                                                   np.random.default_rng(seed)).T))

    def summary(self) -> dict[str, Any]:
        return {"method": self.sampler.method, "description": self.sampler.description,
                "events": self.events, "events_in_box": self.events_in_box,
                "box": {k: list(v) for k, v in self.box.items()},
                "acceptance": self.acceptance, "ks": self.ks, "ks_pvalue": self.ks_pvalue,
                "rank_correlation_events": self.rank_correlation_events,
                "rank_correlation_fit": self.rank_correlation_fit}


def event_matrix(columns: Mapping[str, Any]) -> F64:
    """The four parameters as an (n, 4) array, checked: equal lengths, finite, at least
    ``MIN_EVENTS`` rows and no constant column (InputError naming the culprit)."""
    missing = [p for p in PARAMETERS if p not in columns]
    if missing:
        raise InputError(f"fit: missing parameter {missing[0]!r}")
    cols = [np.asarray(columns[p], dtype=np.float64).ravel() for p in PARAMETERS]
    if len({c.size for c in cols}) != 1:
        raise InputError("fit: the parameters' arrays differ in length")
    data = np.stack(cols, axis=1)
    bad = ~np.isfinite(data)
    if bad.any():
        raise InputError(f"fit: {PARAMETERS[int(np.nonzero(bad.any(axis=0))[0][0])]} holds a "
                         "value that is not a finite number")
    if data.shape[0] < MIN_EVENTS:
        raise InputError(f"fit: {data.shape[0]} events, at least {MIN_EVENTS} are needed to "
                         "fit a distribution")
    for j, p in enumerate(PARAMETERS):
        if np.ptp(data[:, j]) == 0:
            raise InputError(f"fit: {p} is the same in every event ({data[0, j]:g}): "
                             "a constant column has no distribution to fit")
    # (a 4-D density needs four dimensions: a parameter that is a linear function of the
    # others leaves the kernel's covariance, and the copula's, singular)
    if np.linalg.eigvalsh(np.corrcoef(data, rowvar=False)).min() < 1e-9:
        raise InputError("fit: one parameter is a linear function of the others in every "
                         "event (a degenerate, lower-dimensional set)")
    return data


def in_box(x: F64, box: Box) -> NDArray[np.bool_]:
    """Rows of x (n, 4) inside the closed box."""
    lo = np.array([box[p][0] for p in PARAMETERS])
    hi = np.array([box[p][1] for p in PARAMETERS])
    return np.all((x >= lo) & (x <= hi), axis=1)


def truncated_draw(sampler: Sampler, box: Box, n: int, rng: np.random.Generator) -> F64:
    """n draws inside the box by rejection, in batches sized by the acceptance seen so far
    (the caller has checked that it is at least ``MIN_ACCEPTANCE``)."""
    kept: list[F64] = []
    have, drawn, accepted = 0, 0, 0
    while have < n:
        if drawn > 100 * n / MIN_ACCEPTANCE + 10 * ACCEPTANCE_DRAWS:
            raise RuntimeError(f"truncated_draw: {accepted:,} of {drawn:,} draws in the box, "
                               "far below the acceptance the fit measured")
        rate = max(accepted / drawn, MIN_ACCEPTANCE / 2) if drawn else 1.0
        # (batches of at most a million draws: some 100 MB of temporaries)
        batch = int(min(max((n - have) / rate * 1.1 + 64, 256), 1_000_000))
        x = sampler.draw(rng, batch)
        inside = x[in_box(x, box)]
        drawn, accepted = drawn + batch, accepted + inside.shape[0]
        kept.append(inside[: n - have])
        have += kept[-1].shape[0]
    return np.concatenate(kept) if kept else np.empty((0, len(PARAMETERS)))


def spearman(x: F64) -> list[list[float]]:
    """Spearman's rho matrix of the columns of x (average ranks for ties)."""
    from scipy.stats import rankdata

    r = np.corrcoef(rankdata(x, axis=0), rowvar=False)
    return [[float(v) for v in row] for row in np.atleast_2d(r)]


Method = Callable[[F64], Sampler]


def methods() -> dict[str, Method]:
    """The fitting methods by name (each module loads when asked for)."""
    from verify.highd.fit_copula import fit_copula
    from verify.highd.fit_kde import fit_kde

    return {"copula": fit_copula, "kde": fit_kde}


def fit(columns: Mapping[str, Any], box: Box, method: str = "copula", seed: int = 0) -> Fit:
    """Fit ``method`` to the events' parameters (``columns``: ``PARAMETERS`` → arrays, display
    units) and truncate it to ``box``; ``seed`` fixes the draws that measure the acceptance
    rate and the goodness of fit."""
    from scipy.stats import ks_2samp

    table = methods()
    if method not in table:
        raise InputError(f"fit: unknown method {method!r}; expected one of {', '.join(table)}")
    data = event_matrix(columns)
    box = {p: (float(box[p][0]), float(box[p][1])) for p in PARAMETERS}
    sampler = table[method](data)
    # Its own stream of the seed: the Monte Carlo samples of the same seed are other draws.
    rng = np.random.default_rng([seed, 1])
    acceptance = float(in_box(sampler.draw(rng, ACCEPTANCE_DRAWS), box).mean())
    if acceptance < MIN_ACCEPTANCE:
        raise InputError(f"fit: only {100 * acceptance:.2f}% of the fitted distribution lies "
                         f"in the box (at least {100 * MIN_ACCEPTANCE:g}% is needed): the box "
                         "and the events disagree")
    inside = data[in_box(data, box)]
    if inside.shape[0] < 2:
        raise InputError(f"fit: {inside.shape[0]} of the {data.shape[0]} events lie in the "
                         "box; nothing to check the truncated fit against")
    check = truncated_draw(sampler, box, CHECK_SAMPLES, rng)
    tests = [ks_2samp(inside[:, j], check[:, j]) for j in range(len(PARAMETERS))]
    ks = {p: float(t.statistic) for p, t in zip(PARAMETERS, tests)}
    ks_pvalue = {p: float(t.pvalue) for p, t in zip(PARAMETERS, tests)}
    return Fit(sampler=sampler, box=box, events=data.shape[0], events_in_box=inside.shape[0],
               acceptance=acceptance, ks=ks, ks_pvalue=ks_pvalue,
               rank_correlation_events=spearman(inside), rank_correlation_fit=spearman(check))
