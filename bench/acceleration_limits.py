"""The export tutorial's acceleration figures: the executor's accelerations against the plan's.

Plans each task named on the command line (``planar3r_paredis`` and
``rmms_circle`` by default, without certification), and prints one JSON line per
task and control rate: the largest :math:`|\\ddot\\theta_j|` [rad/s^2] per joint
of the planned trajectory's second differences at its instants, and of the
executor's nominal run at the rate (the changes of its held velocities,
:func:`ftp.execution.acceleration.held_accelerations`).

    .venv/bin/python bench/acceleration_limits.py planar3r_paredis
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

import ftp
from ftp.execution.acceleration import held_accelerations
from ftp.execution.control import Executor, JointReference
from ftp.execution.resolution import DampedLeastSquares

TASKS = Path(__file__).resolve().parent.parent / "tasks"


def measure(name: str, rates: tuple[float, ...] = (150.0, 300.0, 600.0)) -> list[dict[str, object]]:
    """One task's lines, one per rate [Hz]."""
    task = ftp.load_task(TASKS / f"{name}.toml")
    problem = ftp.PlanningProblem.from_task(task)
    plan = ftp.solve(problem)
    if plan.trajectory is None:
        return [{"task": name, "found": False}]
    planned = np.abs(held_accelerations(plan.times, plan.trajectory)).max(axis=0)
    lines: list[dict[str, object]] = []
    for rate in rates:
        controller = task.controller.updated(rate_hz=rate)
        law = DampedLeastSquares.from_settings(task.settings, controller)
        executor = Executor(problem.robot, task.path, law, controller.rate_hz)
        run = executor.run(JointReference(plan.times, plan.trajectory), [None])
        executed = np.abs(held_accelerations(run.times, run.postures[0])).max(axis=0)
        lines.append(
            {
                "task": name,
                "rate_hz": rate,
                "planned_rad_s2": [round(float(a), 2) for a in planned],
                "executor_rad_s2": [round(float(a), 2) for a in executed],
                "ratio": round(float((executed / planned).max()), 2),
            }
        )
    return lines


if __name__ == "__main__":
    for task_name in sys.argv[1:] or ["planar3r_paredis", "rmms_circle"]:
        for line in measure(task_name):
            print(json.dumps(line), flush=True)
