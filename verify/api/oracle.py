"""The avoidability oracle's columns of a sweep (mpc.oracle on the default-profile world)."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from cases import Case
from models.ops import NUMPY
from models.profile import Profile
from models.simulate import steps_for
from verify.api.simulate import CHUNK
from verify.registry import get_model


def oracle_columns(case: Case, model: str, display: Mapping[str, np.ndarray], profile: Profile,
                   freq: float, horizon: float | None) -> dict[str, np.ndarray]:
    """Per scenario, the avoidability oracle's columns (default-profile world, mpc.oracle):
    ``oracle_margin`` (m, the best margin any admissible control keeps; the physical limit),
    ``oracle_avoidable`` (margin >= 0), ``oracle_keep_margin`` (m, the best without a lane
    change) and ``oracle_margin_causal`` (m, the same for a controller that sees the scene one
    control step late: what a controller that does not act before a cut-in moves can at best
    do; one that brakes for every slower car in the next lane can do more, see
    mpc.causal_limit)."""
    from mpc.oracle import OracleParams, oracle

    m = get_model(model, case, profile)
    n_steps = steps_for(horizon or case.horizon, freq)
    causal = OracleParams(blind_time=1.0 / freq)
    parts: dict[str, list[np.ndarray]] = {"oracle_margin": [], "oracle_keep_margin": [],
                                          "oracle_margin_causal": []}
    n = next(iter(display.values())).shape[0]
    for start in range(0, n, CHUNK):
        disp = {k: v[start:start + CHUNK] for k, v in display.items()}
        world = case.build(NUMPY, profile, m, case.space.to_si(disp), disp, freq, n_steps)
        best = oracle(world)
        parts["oracle_margin"].append(best.margin)
        parts["oracle_keep_margin"].append(best.keep_margin)
        parts["oracle_margin_causal"].append(oracle(world, causal).margin)
    out = {k: np.concatenate(v) for k, v in parts.items()}
    out["oracle_avoidable"] = out["oracle_margin"] >= 0
    return out
