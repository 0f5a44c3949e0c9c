"""Plain (damped) pseudo-inverse control: least-norm motion, no planning.

.. math::

    \\dot\\theta = J^*(\\dot p + \\alpha (p - x)),

eq. (8) without its null-space term, run by the
:class:`~ftp.execution.control.Executor` from a start posture. This is the baseline the
planner is there to beat.
"""

from __future__ import annotations

import numpy as np

from ..execution.control import Executor, JointReference
from ..planner.problem import PlanningProblem

__all__ = ["pseudo_inverse"]


def pseudo_inverse(
    problem: PlanningProblem, start: np.ndarray, times: np.ndarray | None = None
) -> np.ndarray:
    """The trajectory least-norm control makes from ``start``.

    The executor runs the problem's law with no reference and no drive (so no
    null-space term) along the path, at the controller's rate, without
    collision checks (the trajectory is judged afterwards); its postures are
    sampled at ``times``.

    Args:
        problem: The task and its robot.
        start: Start posture (n,) [rad] on the preimage of the path's first point.
        times: Sample times (P,) [s]; the task's steps by default.

    Returns:
        Postures (P, n) [rad].
    """
    executor = Executor(
        problem.robot,
        problem.path,
        problem.resolution,
        problem.controller.rate_hz,
        check_collisions=False,
    )
    run = executor.run(None, start=np.asarray(start, dtype=float))
    times = problem.times if times is None else np.asarray(times, dtype=float)
    return JointReference(run.times, run.postures[0]).at(times)
