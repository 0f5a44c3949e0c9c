"""``ftp batch TASK...``: plan, certify and verify many tasks; one summary table."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..exceptions import FtpError
from .exit_codes import EXIT_BAD_INPUT, EXIT_NO_SOLUTION, EXIT_NOT_TOLERATED, EXIT_OK
from .parser import Subparsers, add_max_memory, add_quiet, budget

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp batch`` to ``commands``."""
    batch = commands.add_parser(
        "batch",
        help="plan and verify many tasks; one summary table",
        description="Plan, certify and verify every task; write OUT/batch.csv and OUT/batch.md. "
        "A task that cannot be read or is refused is a row with its error, and the run goes on. "
        "Exit 4 when any planned trajectory is not certified or fails verification, else 2 when "
        "any task file was bad, else 3 when a task has no fault-tolerant trajectory, else 0.",
    )
    batch.add_argument("tasks", nargs="+", help="task files or glob patterns")
    batch.add_argument("--out", type=Path, required=True, help="result directory")
    batch.add_argument("--steps", type=int, default=None, help="cap on every task's steps P")
    batch.add_argument(
        "--spacing-scale", type=float, default=1.0, help="factor on every task's spacing"
    )
    batch.add_argument("--figures", action="store_true", help="also write each plan's figures")
    batch.add_argument(
        "--no-refine",
        action="store_true",
        help="do not re-check a 'none' verdict at a refined resolution (as ftp plan --no-refine)",
    )
    add_quiet(batch)
    add_max_memory(batch)
    batch.add_argument(
        "--workers",
        type=int,
        default=None,
        help="run the tasks on a local Dask cluster of N worker processes (default: one by one)",
    )
    batch.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the tasks on a running Dask cluster (it must see the task files and --out)",
    )
    batch.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the batch into ``--out``; print the table and each task's error; the exit code."""
    from ..io import check_out_dir
    from ..progress import progress_bar
    from ..study.batch import expand_task_paths, run_batch, table_markdown
    from ..study.engine import check_cluster

    check_out_dir(args.out)  # before any work
    if args.steps is not None and args.steps < 3:
        raise FtpError("--steps must be at least 3")
    if not (math.isfinite(args.spacing_scale) and args.spacing_scale > 0):
        raise FtpError(f"--spacing-scale must be a positive number (got {args.spacing_scale})")
    check_cluster(args.workers, args.scheduler)
    paths = expand_task_paths(args.tasks)
    progress, close = progress_bar(not args.quiet)
    try:
        rows = run_batch(
            paths,
            args.out,
            args.steps,
            args.spacing_scale,
            args.figures,
            progress,
            budget(args),
            args.workers,
            args.scheduler,
            refine=not args.no_refine,
        )
    finally:
        close()
    print(table_markdown(rows).decode(), end="")
    print(f"-> {args.out / 'batch.csv'}, {args.out / 'batch.md'}")
    for row in rows:
        if row.error:  # a task file's error names the file already
            named = row.error.startswith(str(row.file))
            print(row.error if named else f"{row.file}: {row.error}", file=sys.stderr)
    if any(r.failed_verification for r in rows):
        return EXIT_NOT_TOLERATED
    if any(r.bad_input for r in rows):
        return EXIT_BAD_INPUT
    if any(r.found is False for r in rows):
        return EXIT_NO_SOLUTION
    return EXIT_OK
