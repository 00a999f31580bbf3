"""The verifier, built on models, cases and mpc.

``registry`` names the cases, models and profiles (``plugins`` finds and checks the users'
own; ``sources`` digests the code a result depends on); ``box`` is the parameter box; ``api``
simulates and sweeps; ``falsify`` searches for counterexamples; ``certify`` proves regions
safe or unsafe; ``bench`` measures; ``report`` writes and prints; ``job`` is ``cutin run``;
``cli`` parses the command line and dispatches (nothing imports it).
"""
