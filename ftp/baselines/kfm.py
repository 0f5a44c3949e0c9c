"""Local maximisation of the failure-tolerance measure kfm (the paper's eq. 10).

.. math::

    k_{fm}(\\theta) = \\min_f \\sigma_{min}\\big({}^f J(\\theta)\\big),

the smallest singular value over the Jacobians with one column f removed: how
far the worst single-joint failure leaves the arm from a singularity. Its
gradient is taken by central finite differences (2n batched kinematic
evaluations, cheaper here than the SVD derivative for n <= 7), and climbed in
the null space of the task Jacobian.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..execution.control import Executor, JointReference
from ..linalg import reduced_smallest_singular_values
from ..planner.problem import PlanningProblem
from ..preimage import KinematicMap

__all__ = ["kfm", "kfm_gradient", "kfm_ascent"]


def kfm(kmap: KinematicMap, q_batch: np.ndarray, target: np.ndarray) -> np.ndarray:
    """:math:`k_{fm}` of each posture (N,) [m/rad]."""
    _, jac = kmap.error_and_jacobian(np.atleast_2d(q_batch), target)
    return np.asarray(reduced_smallest_singular_values(jac).min(axis=0))


def kfm_gradient(
    kmap: KinematicMap, q: np.ndarray, target: np.ndarray, step: float = 1e-5
) -> np.ndarray:
    """:math:`\\nabla k_{fm}` by central differences [m/rad^2].

    .. math::

        \\partial k_{fm} / \\partial \\theta_i \\approx
        (k_{fm}(\\theta + h e_i) - k_{fm}(\\theta - h e_i)) / 2h

    Args:
        kmap: The forward map.
        q: One posture (n,) or a batch (B, n) [rad].
        target: Any task point (the Jacobian does not depend on it).
        step: h [rad].

    Returns:
        The gradient, shaped like ``q``.
    """
    q = np.asarray(q, dtype=float)
    batch = np.atleast_2d(q)
    n = kmap.n
    offsets = np.eye(n) * step
    probes = np.concatenate([batch[:, None] + offsets, batch[:, None] - offsets], axis=1)
    values = kfm(kmap, probes.reshape(-1, n), target).reshape(len(batch), 2 * n)
    gradient = (values[:, :n] - values[:, n:]) / (2 * step)
    return np.asarray(gradient.reshape(q.shape))


def kfm_ascent(problem: PlanningProblem, start: np.ndarray, gain: float = 20.0) -> np.ndarray:
    """The trajectory kfm ascent makes from ``start`` (P, n) [rad].

    The executor runs eq. (8) with the null-space drive
    :math:`z(\\theta) = \\nabla k_{fm}(\\theta)` and :math:`\\beta` = ``gain``:

    .. math::

        \\dot\\theta = J^*(\\dot p + \\alpha (p - x))
            + \\beta (I - J^* J) \\nabla k_{fm}(\\theta).

    Args:
        problem: The task and its robot.
        start: Start posture (n,) on the preimage of the first path point.
        gain: Null-space gain :math:`\\beta` on the gradient [1/s per m/rad^2].

    Returns:
        Postures (P, n) [rad] at the task's steps.
    """
    kmap = problem.kmap
    target = np.asarray(problem.targets[0])  # the Jacobian does not depend on it

    def drive(q: np.ndarray) -> np.ndarray:
        return kfm_gradient(kmap, q, target)

    law = replace(problem.resolution, nullspace_gain=gain)
    executor = Executor(
        problem.robot, problem.path, law, problem.controller.rate_hz, check_collisions=False
    )
    run = executor.run(None, start=np.asarray(start, dtype=float), drive=drive)
    return JointReference(run.times, run.postures[0]).at(problem.times)
