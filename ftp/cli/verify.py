"""``ftp verify DIR``: inject every single-joint failure into a planned trajectory."""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from ..exceptions import FtpError
from .exit_codes import EXIT_NOT_TOLERATED, EXIT_OK
from .parser import Subparsers, add_quiet, add_trust_robot_files, parse_joint_at_time

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp verify`` to ``commands``."""
    check = commands.add_parser(
        "verify", help="inject every single-joint failure into a planned trajectory"
    )
    check.add_argument("dir", type=Path, help="result directory written by ftp plan")
    check.add_argument(
        "--instants",
        type=int,
        default=None,
        help="failure instants, evenly spaced (default: the certification's: every planner "
        "step and two between each pair)",
    )
    check.add_argument(
        "--rate",
        type=float,
        default=None,
        help="control rate [Hz] (default: the task's [controller] rate_hz)",
    )
    check.add_argument("--tolerance", type=float, default=None, help="position tolerance [m]")
    check.add_argument(
        "--show",
        default=None,
        metavar="JOINT@T",
        help="failure drawn in failure_joints.png, failure_velocities.png and failure_error.png "
        "(default: last joint at mid-path)",
    )
    check.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    add_quiet(check)
    add_trust_robot_files(check)
    check.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Verify the plan in ``args.dir``, write ``verify.json`` and figures; the exit code."""
    from ..io import dir_lock

    with dir_lock(args.dir, create=False):  # from reading the plan to writing verify.json
        return _verify_locked(args)


def _check_options(args: argparse.Namespace) -> None:
    """Refuse ``--instants`` below 1 and a ``--rate`` or ``--tolerance`` not positive."""
    if args.instants is not None and args.instants < 1:
        raise FtpError("--instants must be at least 1")
    for name in ("rate", "tolerance"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise FtpError(f"--{name} must be a positive finite number (got {value})")


def _verify_locked(args: argparse.Namespace) -> int:
    """``ftp verify`` with the result directory locked."""
    import numpy as np

    from ..certification import certification_instants
    from ..execution.verification import verify
    from ..progress import progress_bar
    from ..results import load_saved_plan, save_verification

    # the one robot build of this command; trajectory.csv. A `trusted` in the
    # directory's task.json is ignored (the directory may come from anyone).
    saved = load_saved_plan(args.dir, args.trust_robot_files)
    task = saved.task
    if saved.trajectory is None:
        raise FtpError(f"{args.dir}: the plan found no fault-tolerant trajectory to verify")
    _check_options(args)
    controller = task.controller.updated(rate_hz=args.rate, position_tolerance=args.tolerance)
    instants = certification_instants(saved.times)  # the instants the plan was certified at
    if args.instants is not None:
        instants = np.linspace(0.0, task.duration, args.instants)
    names = list(saved.problem.robot.joint_names)
    show = parse_joint_at_time(args.show, names, task.duration)
    progress, close = progress_bar(not args.quiet)
    try:
        result = verify(saved, instants, controller, progress)
    finally:
        close()
    figures: dict[str, bytes] = {}
    if not args.no_figures:
        figures = _figures(saved, result, show, controller)
    summary = _summary(saved, result, names)
    save_verification(args.dir, summary, figures, saved.manifest_sha256)
    return _report(args, saved, result, names)


def _figures(saved: Any, result: Any, show: tuple[int, float], controller: Any) -> dict[str, bytes]:
    """The verification's figures, the failure ``show`` (joint index, time [s]) drawn.

    The failure drawn is ``saved.recovery``: the verification's own run for it.
    """
    from ..viz.verification import verification_figures

    joint, failure_time = show
    return verification_figures(result, saved.recovery(joint, failure_time, controller))


def _summary(saved: Any, result: Any, names: list[str]) -> dict[str, Any]:
    """``verify.json``'s content: the verification, the shares and any prediction."""
    summary = result.summary()
    rates = saved.problem.failure_rates
    summary["tolerated_share"] = result.share_summary(rates)
    predicted = saved.predicted_tolerated
    if predicted is not None:
        summary["predicted_tolerated"] = {
            "overall": predicted.overall,
            "per_joint": dict(zip(names, predicted.per_joint)),
        }
    return summary


def _report(args: argparse.Namespace, saved: Any, result: Any, names: list[str]) -> int:
    """Print the verification's lines (the failures on standard error); the exit code."""
    predicted = saved.predicted_tolerated
    rates = saved.problem.failure_rates
    ok = int(result.tolerated.sum())
    print(
        f"{saved.task.name}: {ok} of {result.tolerated.size} injected failures tolerated "
        f"({len(names)} joints x {len(result.failure_times)} instants), "
        f"max position error {result.max_error:.3e} m at {result.rate_hz:g} Hz, "
        f"{result.elapsed_s:.2f} s -> {args.dir / 'verify.json'}"
    )
    if predicted is not None:
        print(
            f"best effort: {100 * result.tolerated_share(rates):.1f}% of failures tolerated "
            f"(weighted by the failure rates), {100 * predicted.overall:.1f}% predicted"
        )
    if not result.all_tolerated:
        lines = result.event_lines()
        for line in lines[:10]:
            print(line, file=sys.stderr)
        if len(lines) > 10:
            print(f"... and {len(lines) - 10} more (see verify.json)", file=sys.stderr)
        return EXIT_NOT_TOLERATED
    return EXIT_OK
