"""``ftp info TASK``: describe a task (robot, n, m, r, path, obstacles, structure)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from .exit_codes import EXIT_OK
from .parser import Subparsers, add_trust_robot_files, trusting

__all__ = ["add_command", "run"]


def add_command(commands: Subparsers) -> None:
    """Add ``ftp info`` to ``commands``."""  # its last line: the estimated work and time
    info = commands.add_parser(
        "info",
        help="describe a task: robot, n, m, r, method, work, path, obstacles (2: unplannable)",
    )
    info.add_argument("task", type=Path)
    add_trust_robot_files(info)
    info.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the task's description; exit 2 (an error) unless it is plannable."""
    from ..planner.budget import estimate, estimate_text
    from ..planner.problem import check_failure_rates, check_redundancy, check_start
    from ..task import load_task

    task = trusting(load_task(args.task), args)
    robot = task.build_robot()
    check_redundancy(task, robot)  # as ftp plan: r outside {1, 2} is refused, exit 2
    check_failure_rates(task, robot)
    check_start(task, robot)  # as ftp plan: a start posture off the first point is refused
    lines = [
        f"task        {task.name}  ({task.file})",
        f"robot       {robot.name}  [{task.robot.source}: {task.robot.location}]",
        f"tip frame   {robot.tip}",
        f"joints      n = {robot.n}: {', '.join(robot.joint_names)}" + _continuous(robot),
        f"task space  {robot.space.describe()}",
        f"redundancy  r = {robot.r}: plannable by the {task.settings.method_for(robot.r)} method "
        f'([planner] method = "{task.settings.method}"; exact: r = 1 or 2, sampled: any r)',
        f"work        {_work_line(task, robot)}",
        f"path        {type(task.path).__name__}, length {task.path.length:.4f} m, "
        + (
            'duration "shortest" (set after planning), '
            if task.duration_shortest
            else f"duration {task.duration:g} s, "
        )
        + f"P = {task.steps} steps",
        "velocity    " + _limits_text(robot.joint_names, robot.velocity_limit, "deg/s"),
        "acceleration "
        + (
            _limits_text(robot.joint_names, robot.acceleration_limit, "deg/s^2")
            if np.isfinite(robot.acceleration_limit).any()
            else "none (a URDF has none: [limits] acceleration_deg_s2 sets them)"
        ),
        *_start_line(task),
        f"obstacles   {len(task.obstacles)}"
        + "".join(f"\n  - {o.name}: {o.kind} {o.params}" for o in task.obstacles),
        f"self-collision: {len(robot.world.self_collision_pairs)} pairs "
        f"{robot.world.self_pairs_origin}",
        _structural_line(robot),
        "estimate    "
        + estimate_text(
            estimate(robot.n, robot.m, task.steps, task.duration, task.settings, task.controller)
        ),
    ]
    print("\n".join(lines))
    return EXIT_OK


def _continuous(robot: Any) -> str:
    """The joints line's note on the continuous joints (no limits), or nothing."""
    names = robot.continuous_joints
    if not names:
        return ""
    return f"\n            continuous (no limits, angles wrap): {', '.join(names)}"


def _start_line(task: Any) -> list[str]:
    """``ftp info``'s line on the start posture (checked), none without one."""
    from ..planner.problem import degrees_text

    if task.start is None:
        return []
    return [f"start       {degrees_text(task.start)} (on the path's first point)"]


def _limits_text(names: list[str], limits_rad: np.ndarray, unit: str) -> str:
    """``joint 180.5, other none deg/s (limits)``: per joint in degrees, ``none`` when infinite."""
    values = ", ".join(
        f"{name} {np.rad2deg(v):.4g}" if np.isfinite(v) else f"{name} none"
        for name, v in zip(names, limits_rad, strict=True)
    )
    return f"{values} {unit} (limits)"


def _structural_line(robot: Any) -> str:
    """``ftp info``'s line on joints whose failure no path can tolerate."""
    from ..planner.structure import POSTURES, structural_losses
    from ..planner.verdict import structural_message

    losses = structural_losses(robot)
    if not losses:
        return (
            f"structure   no joint's failure is structurally intolerable in {robot.space.name} "
            f"(each reduced arm has full rank at some of {POSTURES} random postures)"
        )
    return "structure   " + structural_message(losses).replace("\n", "\n            ")


def _work_line(task: Any, robot: Any) -> str:
    """``ftp info``'s line on the chosen method's size: samples per step, alternate runs."""
    from ..planner.budget import estimate

    size = estimate(robot.n, robot.m, task.steps, task.duration, task.settings, task.controller)
    if task.settings.method_for(robot.r) == "sampled":
        runs = robot.n * task.settings.samples * task.steps * (task.steps - 1) / 2
        return (
            f"N = {task.settings.samples} postures per step; F_j by simulation: at most "
            f"n N P(P-1)/2 = {runs:.3g} alternate-trajectory steps; "
            f"~{size.evaluations:.2g} posture evaluations in all"
        )
    return (
        f"~{size.samples_per_step:.3g} preimage samples per step at spacing_deg = "
        f"{task.settings.spacing_deg:g}; ~{size.evaluations:.2g} posture evaluations in all"
    )
