"""Plain (damped) pseudo-inverse control: least-norm motion, no planning."""

from __future__ import annotations

import numpy as np

from ..planner.problem import PlanningProblem
from ..verification import pseudo_inverse_trajectory

__all__ = ["pseudo_inverse"]


def pseudo_inverse(problem: PlanningProblem, start: np.ndarray) -> np.ndarray:
    """The trajectory least-norm control makes from ``start`` (P, n) [rad].

    The executor's own law without its null-space term
    (:func:`ftp.verification.pseudo_inverse_trajectory`), sampled at the
    task's steps.
    """
    return pseudo_inverse_trajectory(problem, start)
