"""The MPC's QP written plainly in cvxpy: the readable reference of :mod:`mpc.qp`.

The same problem as :class:`mpc.qp.CachedQP` (see the :mod:`mpc.qp` docstring), stated with
cvxpy expressions and solved from scratch by an interior-point solver (Clarabel);
``tests/test_mpc.py`` checks that the cached, warm-started OSQP solve equals this fresh solve
on random states.
"""

from __future__ import annotations

from dataclasses import dataclass

import cvxpy as cp
import numpy as np
from numpy.typing import NDArray

from mpc.params import MPCParams
from mpc.qp import FEASIBILITY_WEIGHT, MARGIN_LIMIT, ROWS, Layout, Prediction, row_coefficients

F64 = NDArray[np.float64]


@dataclass
class ReferencePlan:
    objective: float
    """The objective without the constant Σ w_v v_ref² (as OSQP reports it)."""
    slack: float
    jerk0: float
    positions: F64
    speeds: F64


def solve_reference(p: MPCParams, vehicles: int, pred: Prediction,
                    slack_max: float = np.inf, feasibility: bool = False) -> ReferencePlan:
    lay = Layout(p.steps, vehicles)
    N = p.steps
    h = np.array(p.step_lengths())
    x = cp.Variable(N + 1)
    v = cp.Variable(N + 1)
    a = cp.Variable(N + 1)
    u = cp.Variable(N)
    s = cp.Variable()  # safety slack (m)
    hw = cp.Variable()  # headway slack (m)
    cons = [x[0] == 0, v[0] == pred.speed, a[0] == pred.accel,
            # the acceleration a_{k+1} reached is held over step k (as the simulator does)
            a[1:] == a[:-1] + cp.multiply(h, u),
            v[1:] == v[:-1] + cp.multiply(h, a[1:]),
            x[1:] == x[:-1] + cp.multiply(h, v[:-1]) + cp.multiply(h * h / 2, a[1:]),
            v[1:] >= 0, v[1:] <= p.max_speed,
            a[1:] >= -p.max_decel, a[1:] <= p.max_accel,
            cp.abs(u) <= p.max_jerk, hw >= 0]
    cons.append(s >= (-MARGIN_LIMIT if feasibility else 0.0))
    if np.isfinite(slack_max):
        cons.append(s <= slack_max)
    cx, cv = row_coefficients(p)
    slack_of = [s, hw, s, s, s]
    lower = pred.lower
    for i in range(vehicles):
        for k in range(1, N + 1):
            first = lay.gap_row(i, k) - lay.first_gap_row
            for r in range(ROWS):
                bound = lower[first + r]
                if np.isfinite(bound):
                    cons.append(cx[r] * x[k] + cv[r] * v[k] + slack_of[r] >= bound)
    ref = np.broadcast_to(np.asarray(pred.speed_ref, dtype=np.float64), (N,))
    comfort = (p.w_speed * cp.sum_squares(v[1:] - ref)
               + p.w_accel * cp.sum_squares(a[1:]) + p.w_jerk * cp.sum_squares(u)
               + p.w_slack * s + p.w_slack_quadratic * cp.square(s)
               + p.w_headway * hw + p.w_headway_quadratic * cp.square(hw))
    objective = s + FEASIBILITY_WEIGHT * (comfort - p.w_slack * s) if feasibility else comfort
    problem = cp.Problem(cp.Minimize(objective), cons)
    problem.solve(solver=cp.CLARABEL)
    if problem.status not in ("optimal", "optimal_inaccurate"):
        raise RuntimeError(f"reference QP: {problem.status}")
    # OSQP's objective drops the constant Σ w_v v_ref² of the speed term.
    constant = p.w_speed * float(np.sum(ref**2)) * (FEASIBILITY_WEIGHT if feasibility else 1.0)
    assert s.value is not None and u.value is not None
    return ReferencePlan(objective=float(problem.value) - constant, slack=float(s.value),
                         jerk0=float(u.value[0]), positions=np.asarray(x.value),
                         speeds=np.asarray(v.value))
