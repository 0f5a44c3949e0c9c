"""Bounding boxes of the preimages (Lewis & Maciejewski, the paper's ref. [7]).

For every path point ("critical task point") the joint-wise bounding box of
its preimage within the joint limits is taken; a posture inside the
intersection of all boxes is held inside it by a null-space pull toward the
box centre, scaled by the box's half-widths. The paper's Figure 14 shows why
this cannot guarantee path following after a failure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..planner.problem import PlanningProblem
from ..planner.sweep import compute_preimages
from ..preimage import wrap
from ..task import Task
from ..verification import Event
from .integrate import follow_path

__all__ = ["BoxCounterexample", "preimage_box", "bounding_box", "figure14_search"]


def preimage_box(
    problem: PlanningProblem, critical: list[int] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The intersection of the preimages' bounding boxes, and the first preimage.

    Args:
        problem: The planning problem.
        critical: The steps whose points are the critical task points (all
            steps by default).

    Returns:
        ``(lower (n,), upper (n,), first preimage postures within limits (K, n))``
        [rad]; lower > upper in some joint when the boxes do not intersect.
    """
    lower = np.full(problem.robot.n, -np.inf)
    upper = np.full(problem.robot.n, np.inf)
    first = None
    preimages = compute_preimages(problem)
    for k in range(len(preimages)) if critical is None else critical:
        postures = wrap(preimages[k].postures)
        inside = postures[problem.robot.within_limits(postures)]
        if k == (0 if critical is None else critical[0]):
            first = inside
        if len(inside) == 0:
            return np.full(problem.robot.n, np.inf), np.full(problem.robot.n, -np.inf), inside
        lower = np.maximum(lower, inside.min(axis=0))
        upper = np.minimum(upper, inside.max(axis=0))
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


@dataclass(frozen=True)
class BoxCounterexample:
    """Figure 14's test of the bounding-box method, on one start posture.

    Attributes:
        posture: Start posture on the preimage of p1, inside the box [rad].
        locked_angle: The locked joint's angle [rad].
        reached: Whether path following reached p2 with the joint locked.
        error_at_target: Position error when the path reaches p2 [m].
        event: The first offending event on the way, or ``None``.
    """

    posture: np.ndarray
    locked_angle: float
    reached: bool
    error_at_target: float
    event: Event | None


def figure14_search(
    task: Task,
    target: np.ndarray,
    joint: int = 0,
    samples: int = 200,
    all_points: bool = False,
) -> list[BoxCounterexample]:
    """Postures inside the boxes from which a lock of ``joint`` loses the path before ``target``.

    The paper's Figure 14: the posture at the path's first point lies inside
    the intersection of the preimages' bounding boxes, the joint locks there,
    and the reduced arm follows the path (eq. 8) until the path reaches
    ``target``. A start counts as a counterexample when it does not get there
    within the position tolerance, or hits a limit, a collision or the
    singularity margin on the way.

    Args:
        task: The task; its path's first point is p1.
        target: p2, a later point of the path.
        joint: The joint that locks (0: joint 1, as in the paper).
        samples: Start postures to try at most.
        all_points: Boxes of every path step's preimage; by default only p1
            and p2 are the critical task points, as in the paper.

    Returns:
        One entry per start posture tried (up to ``samples``, spread along
        the part of the first preimage inside the box).
    """
    from ..control import Executor, Failure, JointReference
    from ..resolution import DampedLeastSquares
    from ..verification import _first_event

    problem = PlanningProblem.from_task(task)
    times = np.linspace(0.0, task.duration, 2001)
    t_target = float(times[np.argmin(np.linalg.norm(task.path.position(times) - target, axis=1))])
    k_target = int(np.argmin(np.abs(problem.times - t_target)))
    lower, upper, first = preimage_box(problem, None if all_points else [0, k_target])
    inside = first[np.all((first >= lower) & (first <= upper), axis=1)]
    if len(inside) == 0:
        return []
    picks = inside[np.unique(np.linspace(0, len(inside) - 1, samples).astype(int))]
    law = DampedLeastSquares.from_settings(task.settings, task.controller)
    executor = Executor(problem.robot, task.path, law, task.controller.rate_hz)
    still = JointReference(np.array([0.0, 1.0]), np.array([picks[0], picks[0]]))
    run = executor.run(still, [Failure(joint, 0.0)] * len(picks), t_target, start=picks)
    tol = task.controller.position_tolerance
    out = []
    for b, q in enumerate(picks):
        event = _first_event(run, b, tol, task.settings.sigma_min, problem.robot.joint_names)
        error = float(run.position_error[b, -1])
        out.append(BoxCounterexample(q, float(q[joint]), event is None, error, event))
    return out
