"""The command line's argument parser and the options several commands share.

:class:`CliParser` turns an argument error into ``ftp: error: ...`` and exit 2;
the ``add_*`` functions declare the shared options and :func:`budget`,
:func:`trusting` and :func:`parse_joint_at_time` read their values.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any, TypeAlias

from ..exceptions import FtpError
from .exit_codes import EXIT_BAD_INPUT

__all__ = [
    "DEFAULT_GB",
    "MAX_MEMORY_HELP",
    "CliParser",
    "Subparsers",
    "add_max_memory",
    "add_quiet",
    "add_trust_robot_files",
    "budget",
    "parse_joint_at_time",
    "trusting",
]

#: ``--max-memory``'s default [GB]: the planner's ``DEFAULT_MAX_MEMORY_BYTES`` (a test
#: checks; not imported, so that ``ftp --help`` does not load the planner).
DEFAULT_GB = 4.0
MAX_MEMORY_HELP = (
    f"refuse a task whose estimated memory exceeds this [GB] (default {DEFAULT_GB:g}), "
    "before planning"
)

#: The ``add_subparsers`` object each command module adds its sub-parser to.
Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


class CliParser(argparse.ArgumentParser):
    """An argument parser whose errors are the usage and one ``ftp: error:`` line, exit 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        """Print the usage and ``ftp: error: MESSAGE`` on standard error; exit 2."""
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"ftp: error: {message}\n")


def add_quiet(parser: argparse.ArgumentParser) -> None:
    """``-q``/``--quiet``: no progress bar."""
    parser.add_argument("-q", "--quiet", action="store_true", help="no progress bar")


def add_max_memory(parser: argparse.ArgumentParser) -> None:
    """``--max-memory GB``: the planning budget (read by :func:`budget`)."""
    parser.add_argument(
        "--max-memory", type=float, default=DEFAULT_GB, metavar="GB", help=MAX_MEMORY_HELP
    )


def add_trust_robot_files(parser: argparse.ArgumentParser) -> None:
    """``--trust-robot-files``: full xacro and files anywhere (read by :func:`trusting`)."""
    parser.add_argument(
        "--trust-robot-files",
        action="store_true",
        help="expand the robot's xacro with full xacro (Python) and allow files anywhere; "
        "only for your own robot files",
    )


def budget(args: argparse.Namespace) -> Any:
    """The planning budget of ``--max-memory``.

    Raises:
        FtpError: ``--max-memory`` is not a positive number.
    """
    from ..planner import Budget

    if not (math.isfinite(args.max_memory) and args.max_memory > 0):
        raise FtpError(f"--max-memory must be a positive number [GB] (got {args.max_memory})")
    return Budget(max_memory_bytes=args.max_memory * 1e9)


def trusting(task: Any, args: argparse.Namespace) -> Any:
    """``task`` with its robot files trusted when ``--trust-robot-files`` was given."""
    from dataclasses import replace

    if not args.trust_robot_files:
        return task
    return replace(task, robot=replace(task.robot, trusted=True))


def parse_joint_at_time(
    text: str | None, joint_names: list[str], duration: float, option: str = "--show"
) -> tuple[int, float]:
    """``JOINT@T`` (joint name or 1-based number) -> (index, time).

    Args:
        text: The option's value; ``None`` is the last joint at mid-path.
        joint_names: The arm's joint names.
        duration: The path's duration [s].
        option: The option's name, for the messages.

    Raises:
        FtpError: A malformed value, a time outside the path or an unknown joint.
    """
    if text is None:
        return len(joint_names) - 1, duration / 2
    joint, sep, time_text = text.partition("@")
    try:
        t = float(time_text)
    except ValueError:
        t = float("nan")
    if not sep or not 0 <= t <= duration:
        raise FtpError(f"{option} must be JOINT@T with 0 <= T <= {duration:g} (got {text!r})")
    if joint in joint_names:
        return joint_names.index(joint), t
    if joint.isdigit() and 1 <= int(joint) <= len(joint_names):
        return int(joint) - 1, t
    raise FtpError(
        f"{option}: unknown joint {joint!r} "
        f"(valid: {', '.join(joint_names)} or 1..{len(joint_names)})"
    )
