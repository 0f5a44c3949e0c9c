"""The README's velocity table: the largest |theta_dot| / limit, nominal and after failure.

Plans and certifies each task named on the command line (all shipped tasks by
default), verifies the plan at the task's rate and prints one JSON line per
task: the verdict, ``verify.json``'s ``velocity`` entry and the shortest
duration for the trajectory found (:func:`ftp.execution.velocity.shortest_duration`).

    .venv/bin/python bench/velocity_limits.py ur5_axis rmms_circle
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import ftp
from ftp.execution.velocity import shortest_duration

TASKS = Path(__file__).resolve().parent.parent / "tasks"


def measure(name: str) -> dict[str, object]:
    """One task's line."""
    clock = time.perf_counter()
    task = ftp.load_task(TASKS / f"{name}.toml")
    plan = ftp.plan(task)
    line: dict[str, object] = {"task": name, "certified": plan.certified}
    if plan.trajectory is not None:
        velocity = ftp.verify(plan).summary()["velocity"]
        limit = plan.problem.robot.velocity_limit
        line.update(
            nominal=velocity["nominal"],
            after_failure=velocity["after_failure"],
            limits_deg_s=velocity["limits_deg_s"],
            shortest_duration_s=shortest_duration(plan.times, plan.trajectory, limit),
            duration_s=plan.problem.task.duration,
        )
    line["elapsed_s"] = round(time.perf_counter() - clock, 1)
    return line


if __name__ == "__main__":
    names = sys.argv[1:] or sorted(p.stem for p in TASKS.glob("*.toml"))
    for task_name in names:
        print(json.dumps(measure(task_name)), flush=True)
