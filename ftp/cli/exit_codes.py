"""The exit codes of the ``ftp`` command (the package's docstring says when each is returned)."""

from __future__ import annotations

__all__ = [
    "EXIT_OK",
    "EXIT_SOME_POINT_NOT_RUN",
    "EXIT_BAD_INPUT",
    "EXIT_NO_SOLUTION",
    "EXIT_NOT_TOLERATED",
    "EXIT_INTERRUPTED",
]

#: Success: a certified fault-tolerant trajectory; every injected failure tolerated.
EXIT_OK = 0
#: ``ftp sweep``: some point could not be run (re-run to retry it).
EXIT_SOME_POINT_NOT_RUN = 1
#: Bad input: one line on standard error, no traceback.
EXIT_BAD_INPUT = 2
#: No fault-tolerant trajectory exists (the reason on standard error).
EXIT_NO_SOLUTION = 3
#: Some injected failure was not tolerated (``ftp plan``: the trajectory is not certified).
EXIT_NOT_TOLERATED = 4
#: Interrupted by Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_INTERRUPTED = 130
