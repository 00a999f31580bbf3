"""The numeric soundness spot check of a certificate: points simulated inside its SAFE and
UNSAFE boxes must agree with the verdicts (the interval proofs are about the model's real-number
semantics; the numeric simulator computes the same operations in floats)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cases.base import Case
from models.base import SafetyModel
from models.controller import Controller
from models.ops import NUMPY
from models.profile import DEFAULT
from models.simulate import run_world
from verify.certify.certificate import Certificate, box_volumes
from verify.certify.kernel import ProofSettings
from verify.registry import get_case, make_model


def simulate_points(case: Case, model: SafetyModel, points: np.ndarray,
                    settings: ProofSettings, chunk: int = 200_000) -> np.ndarray:
    """Numeric contact flag of each parameter point (display units, one row each)."""
    out = np.zeros(points.shape[0], dtype=bool)
    for start in range(0, points.shape[0], chunk):
        part = points[start:start + chunk]
        display = {k: part[:, i] for i, k in enumerate(case.space.names)}
        world = case.build(NUMPY, DEFAULT, model, case.space.to_si(display), display,
                           settings.freq, settings.n_steps)
        measures, _ = run_world(world, Controller(model, DEFAULT, settings.freq), DEFAULT)
        out[start:start + chunk] = measures["contact"]
    return out


def sample_in(rows: np.ndarray, n: int, rng: np.random.Generator,
              faces: float = 0.25) -> np.ndarray:
    """``n`` points in the boxes ``rows`` (each box equally likely); a share ``faces`` of them
    on the boxes' faces and corners (each coordinate at LOW or HIGH with probability ½)."""
    pick = rng.integers(0, rows.shape[0], n)
    lo, hi = rows[pick, 0], rows[pick, 1]
    u = rng.uniform(0, 1, lo.shape)
    on_face = rng.uniform(0, 1, n) < faces
    snap = rng.uniform(0, 1, lo.shape) < 0.5
    u = np.where(on_face[:, None] & snap, np.round(u), u)
    return np.where(u >= 1.0, hi, np.where(u <= 0.0, lo, lo + u * (hi - lo)))


def spot_check(cert: Certificate, n_points: int, seed: int = 0,
               boundary_boxes: int = 5000) -> dict[str, Any]:
    """Simulates ``n_points`` numerically inside the SAFE and UNSAFE boxes (half of each
    verdict's share in its smallest ``boundary_boxes`` boxes, the ones along the decision
    boundary): no SAFE point may collide, every UNSAFE point must."""
    case = get_case(cert.case)
    model = make_model(cert.model_spec, cert.model_params)
    rng = np.random.default_rng(seed)
    out: dict[str, Any] = {"points": 0}
    for verdict, want in (("safe", False), ("unsafe", True)):
        rows = cert.boxes[verdict]
        if rows.shape[0] == 0:
            out[verdict] = {"points": 0, "violations": 0}
            continue
        n = n_points // 2
        size = box_volumes(rows, cert.root)
        small = rows[np.argsort(size, kind="stable")[:boundary_boxes]]
        pts = np.concatenate([sample_in(rows, n - n // 2, rng), sample_in(small, n // 2, rng)])
        contact = simulate_points(case, model, pts, cert.settings)
        bad = contact != want
        out[verdict] = {"points": int(pts.shape[0]), "violations": int(bad.sum()),
                        "first_violation": pts[bad][0].tolist() if bad.any() else None}
        out["points"] += int(pts.shape[0])
    out["sound"] = all(out[v]["violations"] == 0 for v in ("safe", "unsafe"))
    return out
