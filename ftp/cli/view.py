"""``ftp view DIR``: play a plan (and a failure) in a meshcat 3-D viewer."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from ..exceptions import FtpError
from .exit_codes import EXIT_OK
from .parser import Subparsers, add_trust_robot_files, parse_joint_at_time

__all__ = ["add_command", "run", "wait_for_interrupt"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp view`` to ``commands``."""
    view = commands.add_parser("view", help="play a plan (and a failure) in a meshcat 3-D viewer")
    view.add_argument("dir", type=Path, help="result directory written by ftp plan")
    view.add_argument(
        "--fail", default=None, metavar="JOINT@T", help="inject a lock of JOINT at time T [s]"
    )
    view.add_argument(
        "--html", type=Path, default=None, help="write a self-contained HTML page and exit"
    )
    add_trust_robot_files(view)
    view.set_defaults(func=run)


def wait_for_interrupt(url: str) -> None:
    """Keep the viewer at ``url`` serving until Ctrl-C."""
    print(f"meshcat viewer at {url} (Ctrl-C to stop)", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def run(args: argparse.Namespace) -> int:
    """Play the plan in ``args.dir`` (live, or into ``--html``).

    With ``--fail JOINT@T`` it plays ``saved.recovery(JOINT, T)`` (``ftp
    verify``'s run for that failure), the plan as a ghost, and prints the
    run's outcome (completes, or its first event).
    """
    from ..execution.control import JointReference
    from ..io import check_out_file
    from ..results import load_saved_plan
    from ..viz.viewer import Viewer

    if args.html is not None:
        check_out_file(args.html, "--html")  # before any work
    saved = load_saved_plan(args.dir, args.trust_robot_files)
    if saved.trajectory is None:
        raise FtpError(f"{args.dir}: the plan found no fault-tolerant trajectory to play")
    task = saved.task
    viewer = Viewer.from_problem(saved.problem)
    try:
        if args.fail is None:
            viewer.play(saved.times, saved.trajectory)
        else:
            names = list(viewer.robot.joint_names)
            joint, failure_time = parse_joint_at_time(args.fail, names, task.duration, "--fail")
            recovery = saved.recovery(joint, failure_time)
            viewer.play_recovery(recovery, JointReference(saved.times, saved.trajectory))
            print(f"{task.name}: {recovery.outcome}")
        if args.html is not None:
            viewer.save_html(args.html)
            print(f"{task.name}: scene and animation -> {args.html}")
        else:
            wait_for_interrupt(viewer.url())
    finally:
        viewer.close()
    return EXIT_OK
