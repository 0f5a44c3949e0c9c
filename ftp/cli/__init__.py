"""The ``ftp`` command line: info, plan, verify, export, compare, batch, sweep, view and arms.

``ftp info TASK`` describes a task, ``ftp plan TASK --out DIR`` plans it and
certifies the trajectory by failure injection (``--no-certify`` skips that),
``ftp verify DIR`` injects every single-joint failure into the trajectory
file of a result directory, and ``ftp arms`` lists the example-robot-data
arms (joints, tip frames, plannable task spaces).

Exit codes (``ftp batch --help`` too): 0 success (a certified fault-tolerant trajectory, or with
``--no-certify`` a candidate, not certified and so not called fault tolerant; every injected
failure was tolerated), 2 bad input (one line on standard error, no
traceback), 3 no fault-tolerant trajectory exists (the reason on standard
error), 4 some injected failure was not tolerated (for ``ftp plan``: a
trajectory was found but could not be certified). ``ftp batch`` returns 4
when any planned trajectory is not certified or fails its verification, else 2 when a task file
could not be read, else 3 when a task has no fault-tolerant trajectory.
``ftp sweep`` returns 0 when every point ran, whatever the verdicts, 2 for a
bad sweep file (nothing is run), 1 when some point could not be run.

One module per command (``info``, ``plan``, ``verify``, ``compare``, ``batch``,
``sweep``, ``view``, ``arms``): its ``add_command`` adds the sub-parser and registers its
``run`` with ``set_defaults(func=...)``. They import the heavy libraries only in
``run``, so that ``ftp --help`` stays fast.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from ..exceptions import FtpError
from . import arms, batch, compare, export, info, plan, sweep, verify, view
from .exit_codes import (
    EXIT_BAD_INPUT,
    EXIT_INTERRUPTED,
    EXIT_NO_SOLUTION,
    EXIT_NOT_TOLERATED,
    EXIT_OK,
    EXIT_SOME_POINT_NOT_RUN,
)
from .parser import CliParser

__all__ = [
    "EXIT_BAD_INPUT",
    "EXIT_INTERRUPTED",
    "EXIT_NO_SOLUTION",
    "EXIT_NOT_TOLERATED",
    "EXIT_OK",
    "EXIT_SOME_POINT_NOT_RUN",
    "build_parser",
    "main",
]

#: The commands, in the order ``ftp --help`` lists them.
COMMANDS = (info, plan, verify, export, compare, batch, sweep, view, arms)


def build_parser() -> argparse.ArgumentParser:
    """The ``ftp`` parser: ``--version`` and one sub-parser per command."""
    from importlib.metadata import version

    parser = CliParser(prog="ftp", description="Fault-tolerant trajectory planning.")
    parser.add_argument("--version", action="version", version=f"ftp {version('ftp')}")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=CliParser)
    for command in COMMANDS:
        command.add_command(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftp`` command.

    Args:
        argv: The arguments (default: ``sys.argv[1:]``).

    Returns:
        The exit code (the package's docstring lists them).
    """
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
        return code
    except FtpError as exc:
        print(f"ftp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ftp: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except BrokenPipeError:  # output piped into `head` and the like
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:  # a result file that cannot be written, and the like
        print(f"ftp: error: {exc.strerror or exc}: {exc.filename or ''}".rstrip(), file=sys.stderr)
        return EXIT_BAD_INPUT
