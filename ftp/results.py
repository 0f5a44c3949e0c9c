"""Plan results on disk: trajectory CSV, summary JSON, sets NPZ and figures.

A result directory describes itself: ``task.json`` is the task as planned
(steps and settings filled in, robot file paths made absolute) and
``robot.urdf`` the exact URDF the planner loaded. ``ftp verify DIR`` rebuilds
the robot from the task's own robot file (so meshes next to it still
resolve) and refuses to go on if that file no longer expands to
``robot.urdf``.
"""

from __future__ import annotations

import copy
import json
import zipfile
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .exceptions import FtpError
from .io import csv_bytes, json_bytes, npz_bytes, write_files
from .planner import Plan, PlanningProblem
from .preimage.base import stack_plan_arrays
from .task import Task, parse_task

__all__ = ["SavedPlan", "plan_arrays", "save_plan", "load_plan_arrays", "load_saved_plan"]


VERIFY_FILES = (
    "verify.json",
    "verify_errors.png",
    "verify_tolerated.png",
    "failure_joints.png",
    "failure_error.png",
)


def task_document(task: Task) -> dict[str, Any]:
    """The task as a JSON-ready table that :func:`ftp.task.parse_task` reads back.

    Raises:
        FtpError: If the task was not parsed from a table (built in code).
    """
    if task.document is None:
        raise FtpError(f"task {task.name!r} was built in code; parse it from a table to save it")
    doc = copy.deepcopy(task.document)
    doc["name"] = task.name
    doc["robot"] = {task.robot.source: task.robot.location, "tip": task.robot.tip}
    doc.setdefault("task", {})["steps"] = task.steps
    doc["planner"] = asdict(task.settings)
    doc["controller"] = asdict(task.controller)
    return doc


def plan_arrays(plan: Plan) -> dict[str, np.ndarray]:
    """Every set of the plan as flat arrays (for ``plan.npz``).

    Samples of all steps are stacked; step ``k`` owns rows
    ``step_offsets[k]:step_offsets[k + 1]``.
    """
    sets = plan.sets
    step_offsets = np.concatenate([[0], np.cumsum([s.preimage.size for s in sets])])
    regions = [
        (r.step, r.index, r.component, int(r.samples[0]), r.size, int(r.whole_loop))
        for step in plan.regions
        for r in step
    ]
    edges = [(a[0], a[1], b[1]) for a, b in plan.graph.edges()]
    arrays: dict[str, np.ndarray] = {
        "times": plan.times,
        "targets": plan.targets,
        "joint_names": np.array(plan.joint_names),
        "step_offsets": step_offsets,
        "postures": np.vstack([s.preimage.postures for s in sets]),
        "component": np.concatenate([s.preimage.component_of for s in sets]),
        "in_s": np.hstack([s.in_s for s in sets]),
        "tolerance": np.hstack([s.tolerance for s in sets]),
        "acceptable": np.concatenate([s.acceptable for s in sets]),
        "regions": np.array(regions, dtype=int).reshape(-1, 6),
        "edges": np.array(edges, dtype=int).reshape(-1, 3),
        "fault_tolerant": np.array(plan.fault_tolerant),
    }
    # the preimages' own: alpha (r = 1), or triangles indexing the stacked
    # postures and their triangle_offsets (r = 2)
    arrays.update(stack_plan_arrays([s.preimage for s in sets], step_offsets))
    if plan.trajectory is not None:
        arrays["trajectory"] = plan.trajectory
    if plan.region_path is not None:
        arrays["region_path"] = np.array(plan.region_path, dtype=int)
    return arrays


def save_plan(plan: Plan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's result files into ``out_dir``, atomically.

    Files: ``trajectory.csv`` (when one was found), ``summary.json``,
    ``plan.npz``, ``task.json``, ``robot.urdf`` and the PNG figures.

    Returns:
        The files written.
    """
    files: dict[str, bytes] = {}
    if plan.trajectory is not None:
        rows = np.column_stack([plan.times, plan.trajectory])
        files["trajectory.csv"] = csv_bytes(["t", *plan.joint_names], rows)
    files["plan.npz"] = npz_bytes(**plan_arrays(plan))
    if figures:
        from .viz.figures import plan_figures

        files.update(plan_figures(plan))
    if plan.task.document is not None:
        files["task.json"] = json_bytes(task_document(plan.task))
        urdf_text = plan.problem.robot.urdf_text
        if urdf_text:
            files["robot.urdf"] = urdf_text.encode()
    files["summary.json"] = json_bytes(plan.summary())
    written = write_files(out_dir, files)
    own = ("trajectory.csv", "task.json", "robot.urdf")
    for stale in (*VERIFY_FILES, *(name for name in own if name not in files)):
        (Path(out_dir) / stale).unlink(missing_ok=True)  # left by an earlier plan here
    return written


def load_plan_arrays(out_dir: str | Path) -> dict[str, np.ndarray]:
    """Read back ``plan.npz`` from a result directory."""
    with np.load(Path(out_dir) / "plan.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


@dataclass(frozen=True)
class SavedPlan:
    """What a result directory holds for execution and verification.

    Attributes:
        problem: The task as planned and its robot, built once.
        times: Step times (P,) [s].
        trajectory: The fault-tolerant trajectory (P, n) [rad], or ``None``.
        fault_tolerant: The planner's verdict.
    """

    problem: PlanningProblem
    times: np.ndarray
    trajectory: np.ndarray | None
    fault_tolerant: bool

    @property
    def task(self) -> Task:
        """The task as planned."""
        return self.problem.task


def load_saved_plan(out_dir: str | Path) -> SavedPlan:
    """Read a result directory written by :func:`save_plan`.

    Raises:
        FtpError: If the directory, ``plan.npz`` or ``task.json`` is missing or
            unreadable.
    """
    out_dir = Path(out_dir)
    for name in ("plan.npz", "task.json"):
        if not (out_dir / name).is_file():
            raise FtpError(f"{out_dir}: no {name} here (valid: a directory written by ftp plan)")
    try:
        doc = json.loads((out_dir / "task.json").read_text())
        arrays = load_plan_arrays(out_dir)
        times, fault_tolerant = arrays["times"], bool(arrays["fault_tolerant"])
    except (OSError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise FtpError(f"{out_dir}: cannot read the plan: {exc}") from None
    task = parse_task(doc, str(out_dir / "task.json"), out_dir)
    robot = task.build_robot()
    saved_urdf = out_dir / "robot.urdf"
    if saved_urdf.is_file() and task.robot.source != "model":
        if robot.urdf_text != saved_urdf.read_text():
            raise FtpError(
                f"{out_dir}: the robot file {task.robot.location} changed since it was planned "
                "(its URDF differs from robot.urdf here); plan again"
            )
    problem = PlanningProblem.from_task(task, robot=robot)
    return SavedPlan(problem, times, arrays.get("trajectory"), fault_tolerant)
