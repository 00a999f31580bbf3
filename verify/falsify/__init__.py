"""Falsification: find a model's worst case in a logical scenario with few simulations.

``falsify(case, model, box, objective, budget, seed, method)`` searches the box (display units,
as everywhere at the edges) for the parameter vector that minimises an objective; a value below
the objective's threshold is a *falsification* (a counterexample).  The result carries its
evidence: every evaluation (parameters and value), the number of simulations to the first
falsification, the time split into simulation and optimiser, and the numeric replay of the best
point.

Cost is counted in **simulations**: one per model evaluation at one parameter vector, whatever
the arithmetic — a numeric run, a CasADi evaluation of the unrolled closed loop, or a CasADi
gradient evaluation (which also yields the value) each count one; the numeric simulation of
a gradient stage's best point counts one more.  The final numeric replay of the reported point
is not counted: it repeats an evaluation already counted (for a CasADi evaluation, the model's
own code in the other arithmetic, equal to 1e-9).  The avoidability oracle of the ``avoidable``
objective is not a run of the model and is not counted (its time is in the simulation time).

Objectives (lower is worse for the model; falsified iff value < threshold):

- ``robustness``: the minimum signed separation (m; < 0 is contact; see docs/profiles.md).
- ``avoidable``: max(robustness, m − oracle margin): negative exactly when the model collides
  in a scenario the oracle finds avoidable with a margin above m (default 0.5 m) — a collision
  the model causes although it was preventable.
- ``impact``: −(closing speed at contact) (m/s) where the model collides (its robustness if
  that is lower), its robustness where it does not; minimising it finds the hardest impact.
- ``ttc``: the smallest 1-D TTC (s, capped at 10 s; 0 at contact); threshold 1 s by default.

Methods (all seeded and reproducible):

- ``random``: uniform points, the baseline;  ``sobol``: scrambled Sobol points;
- ``cmaes``: CMA-ES (the ``cma`` package, Hansen's reference implementation) in the unit cube
  with restarts of doubled population (IPOP);
- ``gradient``: the closed loop unrolled as one CasADi expression in the parameters (the
  model's own code under the symbolic backend), minimised by IPOPT with exact gradients from
  several Sobol starts; ``smooth`` replaces each ``where`` on a comparison by a sigmoid blend for
  the gradient (the value recorded is always the exact one); the best point is replayed by the
  numeric simulator;
- ``auto`` (default): the physics prior's most critical points (our cases), a Sobol batch,
  gradient starts from the best points where the model and the objective allow it, then a
  portfolio of local CMA-ES runs (scored by their progress, closed when it dies out) and
  global Sobol points, with new runs where a surrogate finds an unexplored basin
  (:mod:`verify.falsify.portfolio`); ``auto/...`` names its ablation variants.

Black-box use: pass ``simulator=f`` with ``f(X) -> values``, ``X`` an (n, d) array of parameter
vectors in the box's order, to falsify any batch simulator (``case`` and ``model`` are then
labels only, and the gradient method is not available).  Such a run stops at its first
falsification unless ``stop_at`` says otherwise, refuses a NaN unless ``nan="worst"``, and may
start from a point (``start``) with a local step (``scale``); see docs/falsification.md.  This
package loads neither the cases nor the models nor CasADi until a case is falsified.
"""

from verify.falsify.search import FalsifyResult, falsify

__all__ = ["FalsifyResult", "falsify"]
