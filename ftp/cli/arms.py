"""``ftp arms``: the example-robot-data arms, their joints, tips and plannable task spaces."""

from __future__ import annotations

import argparse
import json
from typing import Any

from .exit_codes import EXIT_OK
from .parser import Subparsers

__all__ = ["add_command", "arm_line", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp arms`` to ``commands``."""
    arms = commands.add_parser(
        "arms",
        help="list the example-robot-data arms: joints, tip frames, task spaces with r = 1 or 2",
    )
    arms.add_argument(
        "models", nargs="*", metavar="MODEL", help="only these models (default: every one)"
    )
    arms.add_argument("--json", action="store_true", help="one JSON document, for scripts")
    arms.set_defaults(func=run)


def arm_line(arm: Any, width: int = 0) -> str:
    """One line for an arm (:class:`~ftp.model.catalog.ExampleArm`), its name padded to width."""
    head = f"{arm.model:<{width}}  n = {arm.joints}  tips: {', '.join(arm.tips)}"
    if arm.refused is not None:
        return f"{head}  not taken today: {arm.refused}"
    if not arm.spaces:
        return f"{head}  no task space gives r = 1 or 2"
    spaces = ", ".join(f"{name} (r = {r})" for name, r in arm.spaces)
    return f"{head}  plannable: {spaces}"


def run(args: argparse.Namespace) -> int:
    """Print the arms (one line each, then a footer on the models skipped), or JSON."""
    from ..model.catalog import example_arms

    catalog = example_arms(args.models or None)
    if args.json:
        print(json.dumps(catalog.as_dict(), indent=2))
        return EXIT_OK
    width = max((len(arm.model) for arm in catalog.arms), default=0)
    for arm in catalog.arms:
        print(arm_line(arm, width))
    if catalog.skipped:
        print(
            f"({len(catalog.skipped)} models skipped: not arms (a floating base, a hand, "
            "a torso or a mobile base); --json says why each)"
        )
    return EXIT_OK
