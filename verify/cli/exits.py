"""The exit codes, and the exception SIGTERM raises.  Nothing heavy is imported here: the
command line installs its signal handlers before it loads the rest of the tool."""

from __future__ import annotations

EXIT_FAILED = 1
"""Well-formed evidence that does not verify (a replay that differs, a certificate that does
not re-prove): the first line gives the verdict, then every problem, one a line."""
EXIT_BAD_INPUT = 2
"""The input cannot be used: one line naming the culprit."""
EXIT_SIGINT = 130
EXIT_SIGTERM = 143
EXIT_BROKEN_PIPE = 141
"""stdout was closed by its reader (``cutin list | head``): the command ends quietly with the
code of a program killed by SIGPIPE (128 + 13), as other programs in a pipeline do."""


class Terminated(BaseException):
    """SIGTERM, raised as KeyboardInterrupt is for SIGINT (a BaseException, which no
    ``except Exception`` swallows), so that every clean-up on the way out runs."""
