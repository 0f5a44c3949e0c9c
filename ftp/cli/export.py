"""``ftp export DIR --rate HZ --out FILE``: the trajectory at a controller's rate, for a stack.

Without ``--after-failure`` the file holds the planned trajectory on the path
(:class:`~ftp.execution.dense.PathReference`: the posture eq. (8) rests on,
through every planned posture) at ``HZ``, the step instants merged in. With
``--after-failure JOINT@T`` (``ftp verify --show``'s syntax: a joint name or a
number from 1) it holds the executor's run at ``HZ`` with that joint locking
at T (:func:`~ftp.execution.recovery.recover`: ``ftp verify``'s run for that
failure); the command exits 4 when that run does not complete.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from ..exceptions import FtpError
from .exit_codes import EXIT_NOT_TOLERATED, EXIT_OK
from .parser import Subparsers, add_trust_robot_files, parse_joint_at_time

__all__ = ["add_command", "run"]

FORMATS = ("json", "csv", "yaml")


def add_command(commands: Subparsers) -> None:
    """Add ``ftp export`` to ``commands``."""
    export = commands.add_parser(
        "export", help="write the trajectory (or a recovery run) at a controller's rate"
    )
    export.add_argument("dir", type=Path, help="result directory written by ftp plan")
    export.add_argument("--rate", type=float, required=True, metavar="HZ", help="sample rate [Hz]")
    export.add_argument("--out", type=Path, required=True, metavar="FILE", help="file to write")
    export.add_argument(
        "--format",
        choices=FORMATS,
        default=None,
        help="json/yaml: a ROS 2 trajectory_msgs/JointTrajectory; csv: t, positions, "
        "velocities (default: from FILE's suffix, else json)",
    )
    export.add_argument(
        "--after-failure",
        default=None,
        metavar="JOINT@T",
        help="the run when JOINT (name or number from 1) locks at T [s]",
    )
    add_trust_robot_files(export)
    export.set_defaults(func=run)


def _format(args: argparse.Namespace) -> str:
    """``--format``, else the suffix of ``--out`` when it names one, else json."""
    if args.format is not None:
        return str(args.format)
    suffix = args.out.suffix.lower().lstrip(".")
    return {"yml": "yaml"}.get(suffix, suffix) if suffix in (*FORMATS, "yml") else "json"


def run(args: argparse.Namespace) -> int:
    """Write the export; the exit code (4 when the recovery run does not complete)."""
    import numpy as np

    from ..execution.control import JointReference
    from ..execution.dense import PathReference
    from ..execution.resolution import DampedLeastSquares
    from ..io import check_out_file, write_file
    from ..results import load_saved_plan
    from ..results.export import export_bytes

    out = check_out_file(args.out, "--out")  # before any work
    if not (math.isfinite(args.rate) and args.rate > 0):
        raise FtpError(f"--rate must be a positive finite number [Hz] (got {args.rate})")
    kind = _format(args)
    saved = load_saved_plan(args.dir, args.trust_robot_files)
    if saved.trajectory is None:
        raise FtpError(f"{args.dir}: the plan found no trajectory to export")
    task, robot = saved.task, saved.problem.robot
    names = list(robot.joint_names)
    code = EXIT_OK
    if args.after_failure is None:
        law = DampedLeastSquares.from_settings(task.settings, task.controller)
        reference = PathReference(
            robot, task.path, JointReference(saved.times, saved.trajectory), law
        )
        samples = reference.sample(args.rate)
        times, positions, velocities = samples.times, samples.positions, samples.velocities
        error = float(samples.position_error.max())
        what = "the planned trajectory on the path"
    else:
        joint, t = parse_joint_at_time(
            args.after_failure, names, task.duration, option="--after-failure"
        )
        controller = task.controller.updated(rate_hz=args.rate)
        recovery = saved.recovery(joint, t, controller)
        times, positions, velocities = recovery.times, recovery.postures, recovery.velocities
        error = recovery.max_position_error
        what = f"the run with {names[joint]} locked from {t:g} s"
        if not recovery.completes:
            assert recovery.event is not None
            e = recovery.event
            print(
                f"the run does not complete: t = {e.time:.3f} s: {e.kind}: {e.detail}",
                file=sys.stderr,
            )
            code = EXIT_NOT_TOLERATED
    write_file(out, export_bytes(kind, names, times, positions, velocities))
    limits = np.asarray(robot.model.velocityLimit, dtype=float)
    ratio = np.abs(velocities) / np.where(limits > 0, limits, np.inf)
    worst = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    print(
        f"{task.name}: {what}, {len(times)} points at {args.rate:g} Hz, "
        f"max position error {error:.3e} m (tolerance {task.controller.position_tolerance:g} m), "
        f"max |velocity| / URDF limit {ratio.max():.3f} ({names[worst[1]]} at "
        f"{times[worst[0]]:.3f} s) -> {out} ({kind})"
    )
    return code
