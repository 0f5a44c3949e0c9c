"""``ftp sweep FILE``: plan and certify a grid of tasks on Dask; a table and a map."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .exit_codes import EXIT_OK, EXIT_SOME_POINT_NOT_RUN
from .parser import Subparsers, add_quiet

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp sweep`` to ``commands``."""
    sweep = commands.add_parser(
        "sweep",
        help="plan and certify a grid of tasks (placements, designs) on Dask; a table and a map",
        description="Plan and certify every point of the sweep file's grid on Dask; write "
        "DIR/sweep.csv (one row per point), DIR/<id>/ (each point's result files) and "
        "DIR/map.png. Re-running skips the points already done. Exit 0 when every point ran, "
        "whatever the verdicts; 2 for a bad sweep file (nothing is run); 1 when some point "
        "could not be run (re-run to retry it).",
    )
    sweep.add_argument("sweep", type=Path, help="the sweep file (TOML)")
    sweep.add_argument("--out", type=Path, required=True, help="result directory")
    sweep.add_argument(
        "--workers", type=int, default=None, help="local worker processes (default: one per core)"
    )
    sweep.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run on a running Dask cluster (dask scheduler / dask worker) instead",
    )
    add_quiet(sweep)
    sweep.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run the sweep into ``--out``; print the counts and the points' errors; the exit code."""
    from ..io import check_out_dir
    from ..progress import progress_bar
    from ..study import load_sweep, run_sweep
    from ..study.engine import check_cluster

    check_out_dir(args.out)  # before any work
    check_cluster(args.workers, args.scheduler)
    sweep = load_sweep(args.sweep)
    points = sweep.points()  # every point's task validated before anything runs (exit 2)
    progress, close = progress_bar(not args.quiet)
    clock = time.perf_counter()
    try:
        result = run_sweep(
            sweep,
            args.out,
            args.workers,
            args.scheduler,
            progress,
            lambda m: print(m, flush=True),
            points=points,
        )
    finally:
        close()
    rows = [r for r in result.rows if r is not None]
    counts = {
        "certified": sum(bool(r.fault_tolerant) for r in rows),
        "candidates not certified": sum(bool(r.found and not r.certified) for r in rows),
        "no fault-tolerant trajectory": sum(r.found is False for r in rows),
        "error": sum(r.found is None for r in rows),
    }
    print(
        f"{len(rows)} of {len(result.points)} points: "
        + ", ".join(f"{n} {what}" for what, n in counts.items() if n)
        + f"; {time.perf_counter() - clock:.1f} s -> {args.out / 'sweep.csv'}, "
        f"{args.out / 'map.png'}"
    )
    for point, row in zip(result.points, result.rows):
        if row is not None and row.error:
            print(f"{args.sweep}: {point.id}: {row.error}", file=sys.stderr)
    for point_id, message in result.failures:
        print(f"{args.sweep}: {point_id} could not be run: {message}", file=sys.stderr)
    return EXIT_SOME_POINT_NOT_RUN if result.failures else EXIT_OK
