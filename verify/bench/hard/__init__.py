"""``cutin bench falsify --suite hard``: the hard problems, the ARCH-COMP protocol and the
anchors (docs/falsification.md, "The hard suite")."""
