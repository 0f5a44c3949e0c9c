"""Bounding boxes of the preimages (Lewis & Maciejewski, the paper's ref. [7]).

For every path point ("critical task point") the joint-wise bounding box of
its preimage within the joint limits is taken; a posture inside the
intersection of all boxes is held inside it by a null-space pull toward the
box centre, scaled by the box's half-widths. The paper's Figure 14 shows why
this cannot guarantee path following after a failure.
"""

from __future__ import annotations

import numpy as np

from ..planner.problem import PlanningProblem
from ..planner.sweep import compute_preimages
from ..preimage import wrap
from ..task import Task
from .integrate import follow_path

__all__ = ["preimage_box", "bounding_box"]


def preimage_box(problem: PlanningProblem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The intersection of the preimages' bounding boxes, and the first preimage.

    Returns:
        ``(lower (n,), upper (n,), first preimage postures within limits (K, n))``
        [rad]; lower > upper in some joint when the boxes do not intersect.
    """
    lower = np.full(problem.robot.n, -np.inf)
    upper = np.full(problem.robot.n, np.inf)
    first = None
    for pre in compute_preimages(problem):
        postures = wrap(pre.postures)
        inside = postures[problem.robot.within_limits(postures)]
        if len(inside) == 0:
            return np.full(problem.robot.n, np.inf), np.full(problem.robot.n, -np.inf), inside
        lower = np.maximum(lower, inside.min(axis=0))
        upper = np.minimum(upper, inside.max(axis=0))
        first = inside if first is None else first
    assert first is not None
    return lower, upper, first


def bounding_box(task: Task, gain: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory of the bounding-box method, and its start posture.

    The start is the first preimage's posture inside the box nearest its
    centre (or nearest the box when none is inside).

    Returns:
        ``(postures (P, n) [rad], start (n,) [rad])``.
    """
    problem = PlanningProblem.from_task(task)
    lower, upper, first = preimage_box(problem)
    centre = (lower + upper) / 2
    half = np.maximum((upper - lower) / 2, 1e-3)
    outside = np.maximum(lower - first, 0) + np.maximum(first - upper, 0)
    score = np.linalg.norm(outside, axis=1) * 1e3 + np.linalg.norm((first - centre) / half, axis=1)
    start = first[int(np.argmin(score))]

    def drive(q: np.ndarray) -> np.ndarray:
        return np.asarray((centre - wrap(q)) / half**2)

    return follow_path(task, start, drive, gain), start
