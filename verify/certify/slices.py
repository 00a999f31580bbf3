"""The slices of a certificate's map: the plane of the last two parameters at a few values of
the first two, with the crash points a numeric sweep of each slice finds."""

from __future__ import annotations

import numpy as np

from verify.certify.certificate import Certificate
from verify.certify.spot_check import simulate_points
from verify.registry import get_case, make_model


def certificate_slices(cert: Certificate, per_axis: int = 3) -> list[tuple[float, float]]:
    """(first, second) parameter values of the map's slices: quarter points of the root box."""
    lo, hi = cert.root.lo, cert.root.hi
    fr = (np.arange(per_axis) + 0.5) / per_axis
    return [(float(lo[0] + a * (hi[0] - lo[0])), float(lo[1] + b * (hi[1] - lo[1])))
            for a in fr for b in fr]


def slice_crashes(cert: Certificate, slices: list[tuple[float, float]],
                  n: tuple[int, int] = (80, 40)) -> list[np.ndarray]:
    """The sweep of each map slice: a grid over the last two parameters at the slice's first
    two values, simulated numerically; the crash points of each slice."""
    case = get_case(cert.case)
    model = make_model(cert.model_spec, cert.model_params)
    g2 = np.linspace(cert.root.lo[2], cert.root.hi[2], n[0])
    g3 = np.linspace(cert.root.lo[3], cert.root.hi[3], n[1])
    m2, m3 = np.meshgrid(g2, g3, indexing="ij")
    per = m2.size
    pts = np.zeros((per * len(slices), len(cert.names)))
    for i, (a, b) in enumerate(slices):
        block = pts[i * per:(i + 1) * per]
        block[:, 0], block[:, 1] = a, b
        block[:, 2], block[:, 3] = m2.ravel(), m3.ravel()
        if len(cert.names) > 4:  # further parameters: the box's centre
            block[:, 4:] = 0.5 * (cert.root.lo[4:] + cert.root.hi[4:])
    contact = simulate_points(case, model, pts, cert.settings)
    return [pts[i * per:(i + 1) * per][contact[i * per:(i + 1) * per]][:, 2:4]
            for i in range(len(slices))]
