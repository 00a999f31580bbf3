"""The error of bad user input, in a module of its own: every layer raises it, and importing it
must not import the cases, the models or CasADi (a black-box falsification needs nothing else
of this package)."""

from __future__ import annotations


class InputError(Exception):
    """Bad user input: the message names the culprit (the CLI prints it on one line)."""
