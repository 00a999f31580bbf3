"""Example plug-ins for cutin-verifier, one per protocol of ``models.base`` (docs/plugins.md):

- :class:`cutin_examples.acc.ACC`, a :class:`~models.base.SafetyRule`: a constant-time-gap
  check whose unsafe verdict starts the common reaction (latch, delay, jerk-limited braking),
  with the one certification claim it can make (:class:`~models.invariants.CertificationLemmas`);
- :class:`cutin_examples.gap_keeper.GapKeeper`, a :class:`~models.base.DirectController`: it
  sets the ego's acceleration itself at every step.

Both are written against ``models.ops`` only (``ops.where``, never a Python ``if`` on a
scenario value), so they run under numpy, CasADi and interval arithmetic: they can be
falsified with gradients, and the ACC certified.  The modules import their siblings by full
path and this file imports nothing, so that loading one plug-in loads only what it needs.
"""
