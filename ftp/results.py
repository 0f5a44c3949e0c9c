"""Plan results on disk: trajectory CSV, summary JSON, sets NPZ and figures."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .io import csv_bytes, json_bytes, npz_bytes, write_files
from .planner import Plan

__all__ = ["plan_arrays", "save_plan", "load_plan_arrays"]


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
        "alpha": np.concatenate([s.preimage.alpha for s in sets]),
        "component": np.concatenate([s.preimage.component_of for s in sets]),
        "in_s": np.hstack([s.in_s for s in sets]),
        "tolerance": np.hstack([s.tolerance for s in sets]),
        "acceptable": np.concatenate([s.acceptable for s in sets]),
        "regions": np.array(regions, dtype=int).reshape(-1, 6),
        "edges": np.array(edges, dtype=int).reshape(-1, 3),
        "fault_tolerant": np.array(plan.fault_tolerant),
    }
    if plan.trajectory is not None:
        arrays["trajectory"] = plan.trajectory
    if plan.region_path is not None:
        arrays["region_path"] = np.array(plan.region_path, dtype=int)
    return arrays


def save_plan(plan: Plan, out_dir: str | Path, figures: bool = True) -> list[Path]:
    """Write the plan's result files into ``out_dir``, atomically.

    Files: ``trajectory.csv`` (when one was found), ``summary.json``,
    ``plan.npz`` and the PNG figures.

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
    files["summary.json"] = json_bytes(plan.summary())
    return write_files(out_dir, files)


def load_plan_arrays(out_dir: str | Path) -> dict[str, np.ndarray]:
    """Read back ``plan.npz`` from a result directory."""
    with np.load(Path(out_dir) / "plan.npz", allow_pickle=False) as data:
        return {k: data[k] for k in data.files}
