"""The ``ftp`` command line: ``ftp info TASK`` and ``ftp plan TASK --out DIR``.

Exit codes: 0 success (a fault-tolerant trajectory was found), 2 bad input
(one line on standard error, no traceback), 3 no fault-tolerant trajectory
exists (the reason on standard error).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from .exceptions import FtpError

__all__ = ["main"]

EXIT_OK, EXIT_BAD_INPUT, EXIT_NO_SOLUTION = 0, 2, 3


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"ftp: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ftp", description="Fault-tolerant trajectory planning.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    info = sub.add_parser("info", help="describe a task: robot, n, m, r, path, obstacles")
    info.add_argument("task", type=Path)
    plan = sub.add_parser("plan", help="plan a fault-tolerant trajectory")
    plan.add_argument("task", type=Path)
    plan.add_argument(
        "--out", type=Path, default=None, help="result directory (default out/<task>)"
    )
    plan.add_argument("--steps", type=int, default=None, help="path samples P (overrides the task)")
    plan.add_argument("--spacing", type=float, default=None, help="preimage spacing [deg]")
    plan.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    plan.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    return parser


def _info(args: argparse.Namespace) -> int:
    from .task import load_task

    task = load_task(args.task)
    robot = task.build_robot()
    lines = [
        f"task        {task.name}  ({task.file})",
        f"robot       {robot.name}  [{task.robot.source}: {task.robot.location}]",
        f"tip frame   {robot.tip}",
        f"joints      n = {robot.n}: {', '.join(robot.joint_names)}",
        f"task space  {robot.space.name}  (m = {robot.m})",
        f"redundancy  r = {robot.r}",
        f"path        {type(task.path).__name__}, length {task.path.length:.4f} m, "
        f"duration {task.duration:g} s, P = {task.steps} steps",
        f"obstacles   {len(task.obstacles)}"
        + "".join(f"\n  - {o.name}: {o.kind} {o.params}" for o in task.obstacles),
    ]
    print("\n".join(lines))
    return EXIT_OK


def _plan(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from .planner import plan as run_plan
    from .progress import progress_bar
    from .results import save_plan
    from .task import load_task

    task = load_task(args.task)
    if args.steps is not None:
        if args.steps < 3:
            raise FtpError("--steps must be at least 3")
        task = replace(task, steps=args.steps)
    settings = task.settings
    if args.spacing is not None:
        if args.spacing <= 0:
            raise FtpError("--spacing must be positive [deg]")
        settings = settings.updated(spacing_deg=args.spacing)
    out = args.out or Path("out") / args.task.stem
    progress, close = progress_bar(not args.quiet)
    try:
        result = run_plan(task, settings, progress)
    finally:
        close()
    save_plan(result, out, figures=not args.no_figures)
    regions = result.regions_per_step
    print(
        f"{task.name}: fault_tolerant = {str(result.fault_tolerant).lower()}, "
        f"P = {len(result.times)}, max regions per step = {max(regions) if regions else 0}, "
        f"{result.alternate_steps} alternate-trajectory steps, {result.elapsed_s:.2f} s "
        f"-> {out}"
    )
    if not result.fault_tolerant:
        assert result.blocking is not None
        print(result.blocking.message, file=sys.stderr)
        return EXIT_NO_SOLUTION
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``ftp`` command."""
    args = _parser().parse_args(argv)
    try:
        if args.command == "info":
            return _info(args)
        return _plan(args)
    except FtpError as exc:
        print(f"ftp: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("ftp: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
