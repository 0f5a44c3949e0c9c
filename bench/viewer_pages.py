"""Measure: the size of the saved viewer page (``ftp view DIR --html FILE``) per arm.

For every shipped task with a 3-D arm, and a UR10 (``tasks/ur5_axis.toml`` with
``model = "ur10"``), the page of a motion of the task's duration is saved as
``ftp view`` saves it: the arm alone, and with ``--fail`` (the ghost arm that
keeps to the plan and the failure marker). The page's size depends on the
meshes and the number of frames (30 per second of the task), not on the
postures, so a stand-in motion (neutral posture to the limits' midpoint) needs
no planning. Prints one line per task: size [MB], triangles sent.

Run: ``.venv/bin/python bench/viewer_pages.py [TASK.toml ...]``.
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from common import TASKS  # (imports ftp first: OMP_WAIT_POLICY)

# isort: split
import numpy as np
import pinocchio as pin

import ftp
from ftp.viz.viewer import Viewer

#: The shipped tasks of 3-D arms with meshes (the planar ones draw primitives).
SHIPPED = ["ur5_axis", "panda_axis", "panda_pose", "panda_radial", "xarm7_pose", "rmms_circle"]


def ur10_task(directory: Path) -> Path:
    """``tasks/ur5_axis.toml`` with the UR10 of example-robot-data, written into ``directory``."""
    text = (TASKS / "ur5_axis.toml").read_text().replace('model = "ur5"', 'model = "ur10"')
    path = directory / "ur10_axis.toml"
    path.write_text(text.replace('name = "ur5-axis"', 'name = "ur10-axis"'))
    return path


def page_bytes(problem: ftp.PlanningProblem, fail: bool) -> int:
    """Bytes of the saved page of a stand-in motion over the task's duration."""
    robot = problem.robot
    start = pin.neutral(robot.model)
    end = np.where(np.isfinite(robot.lower + robot.upper), (robot.lower + robot.upper) / 2, 0.5)
    times = problem.times
    s = (times / times[-1])[:, None]
    postures = (1 - s) * start + s * end
    with Viewer.from_problem(problem) as viewer:
        if fail:
            viewer.play(times, postures, 1, float(times[-1]) / 2, ghost=postures)
        else:
            viewer.play(times, postures)
        return len(viewer.static_html().encode())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("tasks", nargs="*", type=Path, help="task files (default: the list above)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        paths = args.tasks or [TASKS / f"{name}.toml" for name in SHIPPED] + [ur10_task(Path(tmp))]
        print("| task | arm | page [MB] | with --fail [MB] |")
        print("| --- | --- | --- | --- |")
        for path in paths:
            task = ftp.load_task(path)
            problem = ftp.PlanningProblem.from_task(task)
            alone, failing = (page_bytes(problem, fail) / 1e6 for fail in (False, True))
            arm = Path(task.robot.location).name
            print(f"| {path.stem} | {arm} | {alone:.2f} | {failing:.2f} |", flush=True)


if __name__ == "__main__":
    main()
