"""Bounding boxes of the preimages (Lewis & Maciejewski, the paper's ref. [7]).

For every path point ("critical task point") the joint-wise bounding box of
its preimage within the joint limits is taken; a posture inside the
intersection of all boxes is held inside it by a null-space pull toward the
box centre, scaled by the box's half-widths. The paper's Figure 14 shows why
this cannot guarantee path following after a failure.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from ..angles import wrap
from ..execution.control import Executor, Failure, JointReference, resolve_joint
from ..execution.verification import Event, first_event
from ..planner.problem import PlanningProblem
from ..planner.sweep import compute_preimages

__all__ = [
    "BoxCounterexample",
    "BoxTrajectory",
    "PreimageBox",
    "preimage_box",
    "bounding_box",
    "figure14_search",
]


class PreimageBox(NamedTuple):
    """The intersection of the preimages' joint-wise bounding boxes.

    .. math::

        [l, u] = \\bigcap_k [\\min \\Sigma_k, \\max \\Sigma_k]

    over the critical steps k, with :math:`\\Sigma_k` the postures of the
    preimage of :math:`p_k` within the joint limits (wrapped to
    :math:`(-\\pi, \\pi]`).

    Attributes:
        lower: :math:`l` (n,) [rad]; above ``upper`` in some joint when the
            boxes do not intersect.
        upper: :math:`u` (n,) [rad].
        first_postures: The first critical step's preimage postures within
            the limits (K, n) [rad].
    """

    lower: np.ndarray
    upper: np.ndarray
    first_postures: np.ndarray


class BoxTrajectory(NamedTuple):
    """The bounding-box method's trajectory.

    Attributes:
        trajectory: Postures (P, n) [rad] at the task's steps.
        start: Its start posture (n,) [rad].
    """

    trajectory: np.ndarray
    start: np.ndarray


def preimage_box(problem: PlanningProblem, critical: list[int] | None = None) -> PreimageBox:
    """The intersection of the preimages' bounding boxes, and the first preimage.

    Args:
        problem: The planning problem.
        critical: The steps whose points are the critical task points (all
            steps by default).

    Returns:
        The :class:`PreimageBox`; an empty box (lower = +inf, upper = -inf)
        when some critical preimage has no posture within the limits.
    """
    n = problem.robot.n
    lower = np.full(n, -np.inf)
    upper = np.full(n, np.inf)
    first = None
    preimages = compute_preimages(problem)
    for k in range(len(preimages)) if critical is None else critical:
        postures = wrap(preimages[k].postures)
        inside = postures[problem.robot.within_limits(postures)]
        if k == (0 if critical is None else critical[0]):
            first = inside
        if len(inside) == 0:
            return PreimageBox(np.full(n, np.inf), np.full(n, -np.inf), inside)
        lower = np.maximum(lower, inside.min(axis=0))
        upper = np.minimum(upper, inside.max(axis=0))
    assert first is not None
    return PreimageBox(lower, upper, first)


def bounding_box(problem: PlanningProblem, gain: float = 5.0) -> BoxTrajectory:
    """The trajectory of the bounding-box method, and its start posture.

    The start is the first preimage's posture inside the box nearest its
    centre c (or nearest the box when none is inside). The executor then runs
    eq. (8) with the null-space drive toward c, scaled by the box's
    half-widths h:

    .. math::

        z_i(\\theta) = (c_i - \\operatorname{wrap}(\\theta_i)) / h_i^2,
        \\qquad \\beta = \\text{gain}.

    Args:
        problem: The task and its robot.
        gain: Null-space gain :math:`\\beta` [1/s rad^2].

    Returns:
        The :class:`BoxTrajectory`.
    """
    lower, upper, first = preimage_box(problem)
    centre = (lower + upper) / 2
    half = np.maximum((upper - lower) / 2, 1e-3)
    outside = np.maximum(lower - first, 0) + np.maximum(first - upper, 0)
    score = np.linalg.norm(outside, axis=1) * 1e3 + np.linalg.norm((first - centre) / half, axis=1)
    start = first[int(np.argmin(score))]

    def drive(q: np.ndarray) -> np.ndarray:
        return np.asarray((centre - wrap(q)) / half**2)

    law = replace(problem.resolution, nullspace_gain=gain)
    executor = Executor(
        problem.robot, problem.path, law, problem.controller.rate_hz, check_collisions=False
    )
    run = executor.run(None, start=start, drive=drive)
    trajectory = JointReference(run.times, run.postures[0]).at(problem.times)
    return BoxTrajectory(trajectory, start)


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
    problem: PlanningProblem,
    target: np.ndarray,
    joint: int | str = 0,
    samples: int = 200,
    all_points: bool = False,
) -> list[BoxCounterexample]:
    """Postures inside the boxes from which a lock of ``joint`` loses the path before ``target``.

    The paper's Figure 14: the posture at the path's first point lies inside
    the intersection of the preimages' bounding boxes, the joint locks there,
    and the reduced arm follows the path (eq. 8, least norm while locked)
    until the path reaches ``target``. A start counts as a counterexample
    when it does not get there within the position tolerance, or hits a
    limit, a collision or the singularity margin on the way.

    Args:
        problem: The task and its robot; the path's first point is p1.
        target: p2, a later point of the path.
        joint: The joint that locks, by index from 0 or name (0: joint 1, as
            in the paper).
        samples: Start postures to try at most.
        all_points: Boxes of every path step's preimage; by default only p1
            and p2 are the critical task points, as in the paper.

    Returns:
        One entry per start posture tried (up to ``samples``, spread along
        the part of the first preimage inside the box).
    """
    robot, path, controller = problem.robot, problem.path, problem.controller
    index = resolve_joint(joint, robot.joint_names)
    times = np.linspace(0.0, path.duration, 2001)
    t_target = float(times[np.argmin(np.linalg.norm(path.position(times) - target, axis=1))])
    k_target = int(np.argmin(np.abs(problem.times - t_target)))
    lower, upper, first = preimage_box(problem, None if all_points else [0, k_target])
    inside = first[np.all((first >= lower) & (first <= upper), axis=1)]
    if len(inside) == 0:
        return []
    picks = inside[np.unique(np.linspace(0, len(inside) - 1, samples).astype(int))]
    executor = Executor(robot, path, problem.resolution, controller.rate_hz)
    run = executor.run(None, [Failure(index, 0.0)] * len(picks), t_target, start=picks)
    tol = controller.position_tolerance
    out = []
    for b, q in enumerate(picks):
        event = first_event(run, b, tol, problem.settings.sigma_min, robot)
        error = float(run.position_error[b, -1])
        out.append(BoxCounterexample(q, float(q[index]), event is None, error, event))
    return out
