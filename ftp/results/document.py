"""What a plan is as files: the task as a table, the sets as arrays, every file as bytes.

:func:`plan_files` is pure: it makes every file of a saved plan (name ->
bytes, in write order, ``manifest.json`` last) and writes nothing, so a sweep
point can ship them to the client and :func:`ftp.results.save_plan` write
them.
"""

from __future__ import annotations

import copy
from dataclasses import asdict
from typing import Any

import numpy as np

from ..bounded import read_bounded
from ..exceptions import FtpError
from ..io import csv_bytes, json_bytes, npz_bytes
from ..model.self_collision import MAX_SRDF_BYTES
from ..planner import Plan
from ..preimage.base import stack_plan_arrays
from ..task import Task
from .manifest import manifest_bytes
from .names import MANIFEST, PLAN_FIGURES, PLAN_FILES

__all__ = ["PLAN_FILES", "task_document", "plan_arrays", "plan_files"]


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
    if task.robot.package_dirs:
        doc["robot"]["package_dirs"] = list(task.robot.package_dirs)
    if task.robot.srdf:
        doc["robot"]["srdf"] = task.robot.srdf
    if task.robot.args:
        doc["robot"]["args"] = dict(task.robot.args)
    if task.robot.trusted:  # a record only: reloading trusts by --trust-robot-files alone
        doc["robot"]["trusted"] = True
    doc.setdefault("task", {})["steps"] = task.steps
    doc["planner"] = asdict(task.settings)
    doc["controller"] = asdict(task.controller)
    doc.pop("failures", None)
    if task.failure_rates is not None:
        doc["failures"] = {"rate": list(task.failure_rates)}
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
        "found": np.array(plan.found),
    }
    # the preimages' own: alpha (r = 1), or triangles indexing the stacked
    # postures and their triangle_offsets (r = 2)
    arrays.update(stack_plan_arrays([s.preimage for s in sets], step_offsets))
    if plan.trajectory is not None:
        arrays["trajectory"] = plan.trajectory
    if plan.region_path is not None:
        arrays["region_path"] = np.array(plan.region_path, dtype=int)
    return arrays


def plan_files(plan: Plan, *, figures: bool = True) -> dict[str, bytes]:
    """Every file of the saved plan: name -> bytes, in write order, ``manifest.json`` last.

    Files: ``trajectory.csv`` (when one was found), ``plan.npz``, the PNG
    figures (with ``figures``), ``task.json``, ``robot.urdf`` and
    ``robot.srdf`` (for a task parsed from a table), ``summary.json`` and
    ``manifest.json`` with the digest of each.

    Raises:
        FtpError: If the task's SRDF cannot be read (or is too large).
    """
    files: dict[str, bytes] = {}
    if plan.trajectory is not None:
        rows = np.column_stack([plan.times, plan.trajectory])
        files["trajectory.csv"] = csv_bytes(["t", *plan.joint_names], rows)
    files["plan.npz"] = npz_bytes(**plan_arrays(plan))
    if figures:
        from ..viz.figures import plan_figures

        figures_made = plan_figures(plan)
        unknown = sorted(set(figures_made) - set(PLAN_FIGURES))
        if unknown:  # a name no reader or writer of result directories would accept
            raise FtpError(f"figure {unknown[0]!r} is not one of PLAN_FIGURES")
        files.update(figures_made)
    if plan.task.document is not None:
        files["task.json"] = json_bytes(task_document(plan.task))
        urdf_text = plan.problem.robot.urdf_text
        if urdf_text:
            files["robot.urdf"] = urdf_text.encode()
        if plan.task.robot.srdf:  # the self pairs' source travels with the URDF
            files["robot.srdf"] = read_bounded(plan.task.robot.srdf, MAX_SRDF_BYTES, "an SRDF")
    files["summary.json"] = json_bytes(plan.summary())
    files[MANIFEST] = manifest_bytes(files)
    return files
