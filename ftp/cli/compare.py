"""``ftp compare TASK``: the planner against the paper's baselines, by failure injection."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..exceptions import FtpError
from .exit_codes import EXIT_NO_SOLUTION, EXIT_NOT_TOLERATED, EXIT_OK
from .parser import Subparsers, add_quiet, add_trust_robot_files, trusting

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp compare`` to ``commands``."""
    versus = commands.add_parser(
        "compare", help="the planner against the paper's baselines, by failure injection"
    )
    versus.add_argument("task", type=Path)
    versus.add_argument("--out", type=Path, required=True, help="result directory")
    versus.add_argument(
        "--instants",
        type=int,
        default=None,
        help="failure instants, evenly spaced (default: ftp verify's: every planner step and "
        "two between each pair)",
    )
    add_quiet(versus)
    add_trust_robot_files(versus)
    versus.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Compare, write ``compare.md``, ``.csv`` and ``.png``; the planner's exit code."""
    from ..io import check_out_dir, write_files

    if args.instants is not None and args.instants < 1:
        raise FtpError("--instants must be at least 1")
    check_out_dir(args.out)  # before any work (and the imports below)
    import numpy as np

    from ..pipeline import build_problem
    from ..progress import progress_bar
    from ..study.compare import compare, comparison_csv, comparison_markdown
    from ..task import load_task
    from ..viz.figures import figure_png
    from ..viz.verification import figure_comparison

    task = trusting(load_task(args.task), args)
    problem = build_problem(task)  # the one robot build of this command
    names = list(problem.robot.joint_names)
    progress, close = progress_bar(not args.quiet)
    try:
        instants = None
        if args.instants is not None:
            instants = np.linspace(0.0, task.duration, args.instants)
        results = compare(problem, progress, failure_times=instants)
    finally:
        close()
    table = comparison_markdown(results, names)
    files = {
        "compare.md": f"# {task.name}\n\n{table}".encode(),
        "compare.csv": comparison_csv(results, names).encode(),
        "compare.png": figure_png(figure_comparison(results, names)),
    }
    write_files(args.out, files)
    print(table, end="")
    print(f"-> {args.out / 'compare.md'}, compare.csv, compare.png")
    planner = results[0]
    if planner.verification is None:
        return EXIT_NO_SOLUTION
    return EXIT_OK if planner.verification.all_tolerated else EXIT_NOT_TOLERATED
