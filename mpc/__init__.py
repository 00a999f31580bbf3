"""The MPC planner and the avoidability oracle.

``planner`` (the MPC controller and its decision), ``prediction`` (the other vehicles' predicted
motion), ``options`` (the options, their safety rows and least slack), ``qp`` (the cached OSQP
problem of one option), ``reference`` (the same QP in cvxpy, for tests), ``params`` (the
planner's parameters), ``oracle`` (was a collision avoidable at all?) and ``causal_limit``
(what no causal controller can avoid over a scenario family).
"""
