"""The numeric batch simulator of a case, a model and an objective: parameter vectors in,
objective values out (the avoidability oracle's margin where the objective needs it)."""

from __future__ import annotations

from typing import Any

import numpy as np

from cases import Case, InputError
from models.ops import NUMPY
from models.profile import Profile
from models.simulate import steps_for
from models.world_interface import World
from verify.api.simulate import SimResult, simulate
from verify.box import F64, Box
from verify.falsify.objectives import get_objective, objective_values
from verify.registry import get_model, get_profile


class CaseSimulator:
    """The numeric batch simulator of (case, model, objective) as a :data:`Simulator`."""

    def __init__(self, case: Case, model: str, objective: str, box: Box, *,
                 profile: str | Profile = "default", freq: float = 10.0,
                 horizon: float | None = None, margin: float = 0.5) -> None:
        self.case = case
        self.model = get_model(model, case, get_profile(profile))
        self.objective = get_objective(objective)
        self.box = box
        self.profile = get_profile(profile)
        if objective == "avoidable" and self.profile.world != "exact":
            raise InputError("the avoidable objective needs the default profile (the oracle's)")
        self.freq = freq
        self.horizon = horizon
        self.margin = margin

    def points(self, x: F64) -> dict[str, F64]:
        return {k: np.ascontiguousarray(x[:, i]) for i, k in enumerate(self.box.names)}

    def measures(self, x: F64, trace: bool = False) -> SimResult:
        return simulate(self.case, self.model, self.points(x), profile=self.profile,
                            freq=self.freq, horizon=self.horizon, trace=trace)

    @property
    def n_steps(self) -> int:
        return steps_for(self.horizon or self.case.horizon, self.freq)

    def world(self, x: F64) -> World[Any]:
        """The numeric world of the points (what the oracle reads)."""
        pts = self.points(x)
        return self.case.build(NUMPY, self.profile, self.model, self.case.space.to_si(pts),
                               pts, self.freq, self.n_steps)

    def oracle_margin(self, x: F64, enough: F64 | None = None) -> F64:
        """m, the avoidability oracle's margin at the points (the sweeps' ``oracle_margin``:
        the same world and oracle, without the causal variant the objective does not use);
        with ``enough``, exact only where below it (see :func:`mpc.oracle.oracle`)."""
        from mpc.oracle import oracle

        return np.asarray(oracle(self.world(x), enough=enough).margin, dtype=np.float64)

    def values_of(self, res: SimResult, x: F64) -> F64:
        margin = None
        if self.objective.name == "avoidable":
            # max(robustness, m − margin) is the robustness wherever the margin reaches
            # m − robustness: the oracle stops searching there (its LPs are most of the
            # objective's time).  Its margin is then a lower bound, exact below that level.
            # In floating point m − (m − robustness) may exceed the robustness by an ulp:
            # where the bound does not settle the value, the margin is computed exactly, so
            # the value is the exact margin's (tested).
            rob = np.asarray(res.measures["robustness"], dtype=np.float64)
            enough = self.margin - rob
            margin = self.oracle_margin(x, enough=enough)
            redo = (margin >= enough) & (self.margin - margin > rob)
            if redo.any():
                margin[redo] = self.oracle_margin(x[redo])
        return objective_values(self.objective.name, res.measures, margin, self.margin)

    def __call__(self, x: F64) -> F64:
        x = np.atleast_2d(np.asarray(x, dtype=np.float64))
        return self.values_of(self.measures(x), x)
